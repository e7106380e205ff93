"""The torque displayed at the shaft of a wall contact, and its stiffness over loading and unloading.

The series ``tau_m`` is the motor torque as applied (after saturation and
the current loop); ``tau_b`` is only the brake's friction *limit* from kT.
:func:`brake_torque` gives the brake's signed torque at kT as the
simulator's Karnopp model applies it (:func:`stabkit.simulation.engine_numpy._substep`
and its numba twin): sliding, ``-sign(omega) tau_b - viscous omega``; at
rest, the holding torque ``-(tau_m + tau_z)`` if it is within the friction
limit (shared with the Coulomb friction in proportion to the limits),
else ``-sign(tau_m + tau_z) tau_b`` (breaking away). At rest the device's and
the operator's damping do not act, so ``tau_m + tau_z`` is the net torque
the friction sees. :func:`shaft_stiffness` fits the displayed torque
``tau_m + brake`` against the penetration (paper Fig. 9), loading and
unloading apart.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping

import numpy as np


def brake_torque(m: Mapping[str, np.ndarray], viscous: float = 0.0, coulomb: float = 0.0) -> np.ndarray:
    """The brake's signed torque on the shaft at each recorded sample [N m].

    Parameters
    ----------
    m : mapping of ndarray
        One member's series (``SimResult.member(i)``): ``omega``, ``tau_m``,
        ``tau_z`` and ``tau_b``.
    viscous : float
        The brake's viscous coefficient [N m s/rad] (``Brake.viscous``).
    coulomb : float
        The device's Coulomb friction [N m], which shares the holding torque.

    Returns
    -------
    ndarray
        Positive along +theta.
    """
    om, Fb = np.asarray(m["omega"], float), np.asarray(m["tau_b"], float)
    tnet = np.asarray(m["tau_m"], float) + np.asarray(m["tau_z"], float)
    Ff = Fb + coulomb
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(Ff > 0, Fb / np.where(Ff > 0, Ff, 1.0), 0.0)
    at_rest = np.where(np.abs(tnet) <= Ff, -tnet * share, -np.sign(tnet) * Fb)
    return np.where(om != 0, -np.sign(om) * Fb - viscous * om, at_rest)


@dataclasses.dataclass(frozen=True)
class ShaftFit:
    """Slopes [N m/rad] of resisting torque against penetration in the first wall contact.

    ``loading``: displayed torque (motor + brake), contact to the deepest
    point (or the brake's limit); ``motor`` and ``brake``: their parts from
    contact to motor saturation; ``brake_after_saturation``: the brake from
    motor saturation to the deepest point; ``unloading``: displayed torque
    while leaving with the motor below saturation. ``unloading_excess``: the
    largest displayed minus wall torque while leaving [N m]. ``n_unloading``:
    samples in the unloading fit; ``n_loading``: samples in the loading fit
    (contact to the deepest point or the brake's limit), ``n_brake`` in the brake's
    (contact to motor saturation, its reading in the wall). nan where a range is too short.
    """

    loading: float
    motor: float
    brake: float
    brake_after_saturation: float
    unloading: float
    unloading_excess: float
    n_unloading: int
    n_loading: int = 0
    n_brake: int = 0

    def as_dict(self) -> dict[str, float]:
        """The fit as a plain dictionary.

        Returns
        -------
        dict
            Field name to value.
        """
        return dataclasses.asdict(self)


def _slope(x: np.ndarray, y: np.ndarray, sel: np.ndarray) -> float:
    if np.count_nonzero(sel) < 3 or np.ptp(x[sel]) == 0:
        return math.nan
    return float(np.polyfit(x[sel], y[sel], 1)[0])


def answered_angle(theta_q: np.ndarray, T: float, delay: int = 0, current_lag: float = 0.0,
                   fractional_delay: float = 0.0) -> np.ndarray:
    """The angle a linear motor law's applied torque answers, sample by sample [rad].

    A command ``u(k) = c theta_q(k - delay)`` reaches the shaft ``fractional_delay``
    after ``kT`` (the previous command holds until then) and through the current
    loop ``1 / (current_lag s + 1)``; the applied torque sampled at ``kT`` is then
    ``c y(k)``, with ``y`` this function's output: the exact sampled response of
    that hold and lag to ``theta_q(k - delay)`` (zero-order hold, Franklin,
    Powell & Workman, Digital Control, sec. 4.3.4), started at rest on the
    first sample. Without a lag or a fractional delay it is ``theta_q(k - delay)``.

    Parameters
    ----------
    theta_q : ndarray
        The encoder's angle at each sample [rad].
    T : float
        Sampling period [s].
    delay : int
        Samples of computational delay.
    current_lag, fractional_delay : float
        The current loop's time constant and the fractional delay [s] (0: none).

    Returns
    -------
    ndarray
        Same shape as ``theta_q``.
    """
    th = np.asarray(theta_q, float)
    u = np.concatenate([np.full(delay, th[0]), th[:th.size - delay]]) if delay else th.copy()
    if current_lag <= 0.0:
        if fractional_delay <= 0.0:
            return u
        # a pure fractional delay: the torque at kT is still the previous command's
        return np.concatenate([u[:1], u[:-1]])
    a = 1.0 / current_lag
    e = math.exp(-a * T)
    g_new = 1.0 - math.exp(-a * (T - fractional_delay))  # the part of the sample under u(k)
    g_old = 1.0 - e - g_new                                 # the first t_f under u(k - 1)
    y = np.empty_like(u)
    y[0] = u[0]
    prev = u[0]
    for k in range(u.size - 1):
        y[k + 1] = e * y[k] + g_old * prev + g_new * u[k]
        prev = u[k]
    return y


def shaft_stiffness(m: Mapping[str, np.ndarray], side: float, theta_w: float, tau_max: float,
                    brake_tau_max: float | None = None, delay: int = 0, viscous: float = 0.0,
                    coulomb: float = 0.0, motor_reference: np.ndarray | None = None,
                    brake_delay: int | None = None) -> ShaftFit | None:
    """Fit the displayed torque of the first contact against the measured penetration.

    Parameters
    ----------
    m : mapping of ndarray
        One member's series (``SimResult.member(i)``).
    side : float
        +1 for a wall at theta > theta_w, -1 below.
    theta_w : float
        The wall's position [rad].
    tau_max : float
        The motor's torque limit [N m] (where it saturates).
    brake_tau_max : float, optional
        The brake's limit: the loading fits stop where the brake reaches it.
    delay : int
        Samples of computational delay: the torques at k answer the angle
        read at k - delay, and are fitted against it.
    viscous, coulomb : float
        As :func:`brake_torque`.
    motor_reference : ndarray, optional
        The angle the motor's applied torque is fitted against
        (:func:`answered_angle`); default the delayed encoder angle, as the
        other fits. The ranges are the penetration's in either case, and the
        motor's fit also keeps only samples whose reference is in the wall.
    brake_delay : int, optional
        Samples between the reading and the brake torque sampled at kT
        (default ``delay``; with a fractional delay the limit at kT is still the
        previous command's, ``delay + 1``): the brake's fits are against it.

    Returns
    -------
    ShaftFit or None
        None without contact. Loading and unloading are told apart by the
        sign of the true velocity (samples at rest, where the brake holds,
        are in neither).
    """
    th = np.asarray(m["theta_q"], float)
    if delay:
        th = np.concatenate([np.full(delay, th[0]), th[:-delay]])
    x = side * (th - theta_w)
    inside = np.nonzero(x > 0)[0]
    if inside.size == 0:
        return None
    i0 = int(inside[0])
    out = np.nonzero(x[i0:] <= 0)[0]
    i1 = i0 + int(out[0]) if out.size else x.size  # first contact: [i0, i1)
    i_deep = i0 + int(np.argmax(x[i0:i1]))
    tm = np.asarray(m["tau_m"], float)
    # the motor's torque answers the reference angle: its slope holds where that angle is in the wall too (the
    # first samples of a contact answer angles read before it: 23 loading samples of a 1 kHz, d = 2 handle
    # fitted 3954 for k_lim = 4000 with them, 3999 without)
    x_m = x if motor_reference is None else side * (np.asarray(motor_reference, float) - theta_w)
    y = -side * (tm + brake_torque(m, viscous, coulomb))
    yb = -side * brake_torque(m, viscous, coulomb)
    xb = x
    if brake_delay is not None and brake_delay != delay:
        raw = np.asarray(m["theta_q"], float)
        xb = side * ((np.concatenate([np.full(brake_delay, raw[0]), raw[:-brake_delay]]) if brake_delay else raw)
                     - theta_w)
    vin = side * np.asarray(m["omega"], float)
    idx = np.arange(x.size)
    load = (idx >= i0) & (idx <= i_deep) & (vin > 0)
    if brake_tau_max is not None:
        lim = np.nonzero(load & (np.asarray(m["tau_b"]) >= (1 - 1e-9) * brake_tau_max))[0]
        if lim.size:
            load &= idx < lim[0]
    sat = np.nonzero(load & (np.abs(tm) >= (1 - 1e-9) * tau_max))[0]
    i_s = int(sat[0]) if sat.size else i_deep + 1
    unload = (idx > i_deep) & (idx < i1) & (vin < 0)
    # the prediction's own condition: brake off (its commanded limit 0; a command from before the
    # reversal still acts for `delay` samples) and the motor unsaturated
    unl_fit = unload & (np.abs(tm) < (1 - 1e-9) * tau_max) & (np.asarray(m["tau_b"], float) == 0.0)
    wall = np.abs(np.asarray(m["tau_h"], float))
    if delay:
        wall = np.concatenate([np.zeros(delay), wall[:-delay]])  # the reference the torques at k answer
    return ShaftFit(
        loading=_slope(x, y, load),
        motor=_slope(x_m, -side * tm, load & (idx < i_s) & (x_m > 0)),
        brake=_slope(xb, yb, load & (idx < i_s) & (xb > 0)),
        brake_after_saturation=_slope(xb, yb, load & (idx >= i_s) & (xb > 0)),
        unloading=_slope(x, y, unl_fit),
        unloading_excess=float(np.max(y[unload] - wall[unload])) if unload.any() else math.nan,
        n_unloading=int(np.count_nonzero(unl_fit)),
        n_loading=int(np.count_nonzero(load)),
        n_brake=int(np.count_nonzero(load & (idx < i_s) & (xb > 0))),
    )
