"""Limit cycles of a wall with Coulomb friction on the shaft *and* a saturating motor.

Two nonlinearities at different places of the loop, solved together by
harmonic balance (Gelb & Vander Velde 1968, ch. 1; the Coulomb element as in
Diolaiti et al. 2006). The single-nonlinearity loops are in
:mod:`stabkit.analysis.limit_cycles`; this is the prediction that
:func:`stabkit.validation.limit_cycle_checks.coulomb_limit_cycle_verdicts`
compares with simulation.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import optimize

from .._checks import as_float, nonnegative, positive
from ._result import Result
from .describing import coulomb_df, saturation_df
from .limit_cycles import actuator_response, predict_limit_cycles, wall_coulomb_loop, wall_saturation_loop
from .transfer import unit_circle_response, wall_tf

__all__ = ["CombinedCycle", "coulomb_saturation_cycles"]


@dataclasses.dataclass(frozen=True)
class CombinedCycle(Result):
    """A harmonic-balance solution of the wall with Coulomb friction and motor saturation.

    Attributes
    ----------
    amplitude : float
        Position amplitude [rad].
    omega, frequency_hz : float
        Frequency [rad/s], [Hz].
    torque_amplitude : float
        Amplitude of the commanded torque ``|H(e^{jwT})| A`` [N m].
    stable : bool
        Generalised Loeb criterion (see :func:`coulomb_saturation_cycles`).
    residual : float
        ``|G(A, w)|`` at the solution.
    """

    amplitude: float
    omega: float
    frequency_hz: float
    torque_amplitude: float
    stable: bool
    residual: float

    _units = {"amplitude": "rad", "omega": "rad/s", "frequency_hz": "Hz", "torque_amplitude": "N m"}


def _clamp_log(x: float) -> float:
    """A log-amplitude whose exp is a positive, finite float (about 1e-304 to 1e304)."""
    return min(max(float(x), -700.0), 700.0) if math.isfinite(x) else 0.0


def _combined_G(J, b, T, K, B, d, fc, tau_max, lag=0.0, tf_=0.0):
    hn, hd = wall_tf(K, B, T, d)

    def G(A, w):
        s = 1j * w
        P = 1.0 / (J * s * s + b * s)
        Zh = (1.0 - np.exp(-s * T)) / (s * T) * complex(actuator_response(w, lag, tf_))
        H = complex(unit_circle_response(hn, hd, np.array([w * T]))[0])
        Ns = complex(np.ravel(saturation_df(abs(H) * A, tau_max))[0]) if tau_max is not None else 1.0
        Nc = complex(np.ravel(coulomb_df(A, fc))[0]) if fc > 0 else 0.0
        return 1.0 + P * (Zh * H * Ns + Nc), abs(H)

    return G


def coulomb_saturation_cycles(J: float, b: float, T: float, K: float, B: float = 0.0, delay: int = 0,
                              coulomb: float = 0.0, tau_max: float | None = None, *, current_lag: float = 0.0,
                              fractional_delay: float = 0.0) -> tuple[CombinedCycle, ...]:
    """Cycles of a wall with Coulomb friction on the shaft and a saturating motor.

    Two nonlinearities at different places of the loop; with the position
    ``theta = A sin(wt)`` as the common input their first harmonics add up
    (Gelb & Vander Velde 1968, ch. 1; the Coulomb element as in
    :func:`~stabkit.analysis.limit_cycles.wall_coulomb_loop`, Diolaiti et
    al. 2006)::

        G(A, w) = 1 + P(jw) [Z_h(w) H(e^{jwT}) N_s(|H| A) + N_c(A)] = 0,

    ``P = 1/(J s^2 + b s)``, ``Z_h = (1 - e^{-jwT})/(jwT)`` the hold's
    fundamental, ``N_s`` the saturation DF of the commanded torque (amplitude
    ``|H| A``), ``N_c = j 4 f_c/(pi A)``. Solutions are refined with
    ``scipy.optimize.root`` from the single-nonlinearity predictions (the
    Coulomb cycle of ``wall_coulomb_loop`` and the saturation cycle of
    ``wall_saturation_loop``). Stability: perturbing A, the root ``s`` of
    ``G(A, s) = 0`` moves by ``ds/dA = -G_A / G_s`` with ``G_s = -j G_w``, so
    the cycle is stable when ``Im(G_A / G_w) < 0`` (for one nonlinearity this
    is the Loeb criterion used by :func:`predict_limit_cycles`).

    Parameters
    ----------
    J, b, T, K, B, delay
        Device and wall (SI, delay in samples).
    coulomb : float
        Coulomb torque f_c >= 0 [N m].
    tau_max : float, optional
        Motor saturation [N m]; None: no saturation.
    current_lag, fractional_delay : float
        The motor's current loop and the delay below one sample [s]: they
        multiply ``Z_h`` by
        :func:`~stabkit.analysis.limit_cycles.actuator_response`.

    Returns
    -------
    tuple of CombinedCycle
        Sorted by amplitude.
    """
    J, b, T = positive("J", J), nonnegative("b", b), positive("T", T)
    K, B = as_float("K", K), as_float("B", B)
    fc = nonnegative("coulomb", coulomb)
    tm = None if tau_max is None else positive("tau_max", tau_max)
    d = int(delay)
    act = {"current_lag": current_lag, "fractional_delay": fractional_delay}
    G = _combined_G(J, b, T, K, B, d, fc, tm, current_lag, fractional_delay)
    guesses = []
    if fc > 0:
        guesses += [(c.amplitude, c.omega)
                    for c in predict_limit_cycles(wall_coulomb_loop(J, b, T, K, B, d, fc, **act)).cycles]
    if tm is not None:
        guesses += [(c.position_amplitude, c.omega)
                    for c in predict_limit_cycles(wall_saturation_loop(J, b, T, K, B, d, tm, **act)).cycles]
    out: list[CombinedCycle] = []
    for a0, w0 in guesses:
        def F(x):
            # the solver may step far in log space: keep A and w positive and finite
            v, _ = G(math.exp(_clamp_log(x[0])), math.exp(_clamp_log(x[1])))
            return [v.real, v.imag]

        sol = optimize.root(F, [math.log(a0), math.log(w0)], method="hybr", options={"xtol": 1e-13})
        A, w = math.exp(_clamp_log(sol.x[0])), math.exp(_clamp_log(sol.x[1]))
        v, Hm = G(A, w)
        if not (abs(v) < 1e-8 and 0 < w < math.pi / T):
            continue
        if any(abs(A - c.amplitude) < 1e-6 * A for c in out):
            continue
        ha, hw = 1e-6 * A, 1e-7 * w
        GA = (G(A + ha, w)[0] - G(A - ha, w)[0]) / (2 * ha)
        Gw = (G(A, w + hw)[0] - G(A, w - hw)[0]) / (2 * hw)
        out.append(CombinedCycle(amplitude=A, omega=w, frequency_hz=w / (2 * math.pi), torque_amplitude=Hm * A,
                                 stable=bool((GA / Gw).imag < 0), residual=abs(v)))
    return tuple(sorted(out, key=lambda c: c.amplitude))
