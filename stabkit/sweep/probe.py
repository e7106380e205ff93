"""Imposed-motion passivity probe of the sampled wall: the energy a motion can extract.

A released device's free response only contains the loop's own frequencies,
so it cannot show the energy a sampled wall generates near the Nyquist
frequency (:mod:`stabkit.sweep.scenario`). This probe drives the interface's
port with *imposed* periodic motions instead, as a position-controlled
operator (a robot arm, a stiff grip) would, and adds up the work the
operator does on the device over whole periods:

    W_op = sum_k [ b dx_k^2 / T + f_c |dx_k| - tau_k dx_k ],   dx_k = x_{k+1} - x_k

with the motion linear between samples (constant velocity ``dx_k/T`` on
``[kT, (k+1)T)``): for given sample values that is the motion dissipating the
least in ``b`` (Cauchy-Schwarz), the worst case of Colgate & Schenkel's (1997)
proof, and over whole periods the kinetic energy returns to its start, so
the inertia drops out. ``tau_k`` is what the device's motor holds over the
sample: the wall ``-K (x*_j - theta_w) - B (x*_j - x*_{j-1})/T`` (paper eq. 1)
on the quantized position ``x*`` (the encoder's ``round`` or ``floor``),
``j = k - d`` (d samples of delay), clipped to ``+-tau_max``. A negative
``W_op`` means the motion took energy out of the interface: not passive.

Motions: ``x_k = theta_w + A cos(2 pi k / P)`` for P in :data:`PERIODS`
(2 = Nyquist, where the worst case of ``B > 0`` sits, down to 32 samples per
period, near the ``omega -> 0`` worst case of ``B < 0``) and the amplitudes
``A`` of :data:`AMPLITUDES` times the release distance of the scenario
(small motions see the linear wall, large ones the saturated motor). The
motion, its quantized samples and the held torques all repeat with period P,
so the work over one period (the samples before it taken from the periodic
motion: the delay line and the backward difference are in steady state)
is the work per period of any longer run. For the linear
wall (no quantization, no saturation) the probe at ``theta = 2 pi / P`` gives
``W_op / D = 1 - r(theta) / b`` with ``D = sum b dx_k^2/T`` and ``r`` the
Colgate-Schenkel ratio of :func:`stabkit.analysis.passivity.wall_passivity_expression`,
so it finds the analytic boundary up to the frequency grid (e.g. ``B < 0``:
``b >= K T/2 + |B| cos(2 pi/32)`` instead of ``+ |B|``).

This is a *necessary* condition (finitely many motions) like the free
response, but one that reaches the Nyquist frequency. With the encoder in the
loop it also sees quantization's energy (Abbott & Okamura 2005).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

__all__ = ["PERIODS", "AMPLITUDES", "imposed_motion_work", "probe_wall_work"]

#: samples per period of the imposed motions (2 = Nyquist)
PERIODS = (2, 3, 4, 6, 8, 12, 16, 32)
#: motion amplitudes as fractions of the scenario's release distance |theta0 - theta_w|
AMPLITUDES = (0.25, 0.5, 1.0)
#: relative tolerance on W_op / D (rounding of the sums)
RTOL = 1e-9


def _quantize(x: np.ndarray, q: float, mode: str) -> np.ndarray:
    if q <= 0:
        return x
    return q * (np.floor(x / q + 0.5) if mode == "round" else np.floor(x / q))


def imposed_motion_work(x: np.ndarray, K, B, b, tau_max, theta_w, T: float, delay: int, q: float = 0.0,
                        quantizer: str = "round", coulomb=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Operator work on the wall's port for imposed sample positions, linear motion in between.

    Parameters
    ----------
    x : ndarray (n, N + d + 2)
        True positions at the sample instants ``k = -d-1 .. N`` [rad], one row
        per point (the ``d + 1`` leading samples fill the backward difference
        and the delay line).
    K, B, b, tau_max, theta_w, coulomb : float or 1-D arrays (n,)
        Wall, device damping, motor saturation (<= 0 or inf: none), wall
        position, Coulomb friction [SI, module docstring].
    T : float
        Sampling period [s].
    delay : int
        Samples of delay d.
    q : float
        Encoder resolution [rad] (0: ideal).
    quantizer : {"round", "floor"}

    Returns
    -------
    W, D : ndarray (n,)
        Operator work over samples ``0 .. N`` [J] (``sum b dx^2/T + f_c |dx| - tau dx``;
        add the kinetic-energy change for a motion that is not periodic) and
        its viscous part ``D = sum b dx^2/T`` [J].
    """
    x = np.atleast_2d(np.asarray(x, float))
    n, width = x.shape
    N = width - delay - 2
    if N < 1:
        raise ValueError(f"x needs more than d + 2 = {delay + 2} samples per row, got {width}")
    col = lambda v: np.broadcast_to(np.asarray(v, float), (n,))[:, None]  # noqa: E731
    tmax = col(tau_max)
    tmax = np.where(tmax > 0, tmax, np.inf)
    thw = col(theta_w)
    xq = _quantize(x, q, quantizer)
    # u[:, j]: the wall at sample j - d (paper eq. 1 on the quantized position)
    u = -col(K) * (xq[:, 1:] - thw) - col(B) * (xq[:, 1:] - xq[:, :-1]) / T
    tau = np.clip(u[:, :N], -tmax, tmax)  # the motor holds the wall of sample k - d over [kT, (k+1)T)
    dx = np.diff(x[:, delay + 1:], axis=1)  # dx_k = x_{k+1} - x_k, k = 0 .. N-1
    D = np.sum(col(b) * dx * dx / T, axis=1)
    W = D + np.sum(col(coulomb) * np.abs(dx) - tau * dx, axis=1)
    return W, D


def probe_wall_work(params: Mapping[str, np.ndarray], T: float, delay: int, q: float = 0.0,
                    quantizer: str = "round", b_extra: float = 0.0,
                    amplitude_ref: np.ndarray | float | None = None) -> dict:
    """Worst normalised operator work over the probe motions, per point.

    Parameters
    ----------
    params : dict of 1-D arrays
        Per point: ``K`` [N m/rad], ``B`` [N m s/rad], ``b`` [N m s/rad],
        ``tau_max`` [N m] (<= 0 or inf: unsaturated), ``theta_w`` [rad];
        optional ``coulomb`` [N m] (default 0).
    T : float
        Sampling period [s].
    delay : int
        Samples of delay d.
    q : float
        Encoder resolution [rad] (0: ideal sensor).
    quantizer : {"round", "floor"}
    b_extra : float
        Extra viscous damping on the shaft (an off brake's viscous part) [N m s/rad].
    amplitude_ref : array or float
        Release distance per point [rad]; the amplitudes are
        :data:`AMPLITUDES` times it.

    Returns
    -------
    dict of 1-D arrays
        ``probe_margin``: min over motions of ``W_op / D`` (``D = sum b dx^2/T``,
        the dissipation of the motion; 1 = the wall adds nothing, < 0 = the
        motion extracted energy); ``probe_passive``: ``probe_margin >= -RTOL``;
        ``probe_period``, ``probe_amplitude``: the worst motion (samples per
        period, rad).
    """
    K = np.asarray(params["K"], float)
    n = K.size
    b = np.broadcast_to(np.asarray(params["b"], float), (n,)) + b_extra
    thw = np.broadcast_to(np.asarray(params["theta_w"], float), (n,))
    ref = np.broadcast_to(np.abs(np.asarray(1.0 if amplitude_ref is None else amplitude_ref, float)), (n,))
    best = np.full(n, np.inf)
    best_P = np.zeros(n, np.int64)
    best_A = np.zeros(n)
    for P in PERIODS:
        shape = np.cos(2 * np.pi * np.arange(-delay - 1, P + 1) / P)  # one period, k = 0 .. P-1
        for a in AMPLITUDES:
            A = a * ref
            x = thw[:, None] + A[:, None] * shape[None, :]
            W, D = imposed_motion_work(x, K, params["B"], b, params["tau_max"], thw, T, delay, q, quantizer,
                                       params.get("coulomb", 0.0))
            m = np.where(D > 0, W / np.where(D > 0, D, 1.0), np.where(W < 0, -np.inf, 1.0))
            worse = m < best
            best = np.where(worse, m, best)
            best_P = np.where(worse, P, best_P)
            best_A = np.where(worse, A, best_A)
    return {"probe_margin": best, "probe_passive": best >= -RTOL, "probe_period": best_P,
            "probe_amplitude": best_A}
