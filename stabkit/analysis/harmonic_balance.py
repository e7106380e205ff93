"""Limit cycles by multi-harmonic balance: the odd harmonics beyond the describing function's first.

The describing function (:mod:`stabkit.analysis.limit_cycles`) balances the
first harmonic only. Where the loop's phase crossover is set by a small
damping lead against a small delay lag (a stiff wall on a light, lightly
damped device), the third and fifth harmonics of a deeply saturated torque,
which the linear part attenuates about ``k^2`` in magnitude but lags much
more than the fundamental, shift the saturation's switching instants, hence
the fundamental's phase, hence the frequency and the amplitude
(``A ~ 4 tau_max / (pi J w^2)``). Harmonic balance with several harmonics
(Gelb & Vander Velde 1968, sec. 1.5 and ch. 6, "higher harmonics";
Nakhla & Vlach 1976, IEEE Trans. Circuit Theory 23(2), "A piecewise harmonic
balance technique"; Mees 1981, *Dynamics of Feedback Systems*, ch. 5) writes
the cycle as a truncated Fourier series with half-wave symmetry,

    x(phi) = sum_{k odd} Im(X_k e^{j k phi}),   phi = w t,

(the phasors of :mod:`stabkit.analysis.describing`: ``sin <-> 1``,
``cos <-> j``), applies each nonlinearity pointwise to the series, takes the
same harmonics of its output, ``Y_k = (j/pi) int_0^{2pi} y(phi) e^{-j k phi} dphi``,
and asks the linear part to return the series at every harmonic,
``X_k = -L_k Y_k``, a system of ``2 n`` real equations in ``w``, ``X_1 = A``
(real: the phase reference) and the complex ``X_3 .. X_{2n-1}``, solved by
``scipy.optimize.root`` from the describing function's solution. With the
first harmonic alone it is the describing function's equation.

A sampled loop keeps this form exactly: a memoryless nonlinearity maps the
samples ``x(w n T)`` to ``y(w n T)``, so the sampled output has the harmonics
``Y_k`` at ``e^{j k w n T}`` and the discrete linear part answers
``L(e^{j k w T})`` (aliased harmonics fold automatically, ``L`` being
periodic in ``w T``); only the truncation of the series is an approximation.

Where it holds. Taking the samples' phases as dense (the output's harmonics
are integrals over the phase) needs the nonlinearity's switching to be
resolved by the samples: a saturation whose linear zone spans several
samples. On the bench (T = 0.2 ms, no delay) at 85 N m/rad (cycle 63
samples, the linear zone about 2 samples) the harmonics 1..7 are 0.7 %
small against a brute-force loop (the first harmonic 12 %); at 2000 N m/rad
(130 x saturated, a sampled relay whose switching falls on a sample, the
period locked to whole samples) they are 12 % small (the first harmonic
24 %). Likewise a cycle of a few encoder counts is shaped by the quantizer's
sample-locked orbits (:mod:`stabkit.analysis.quantizer_orbits`), which the
``"round"`` harmonics of :func:`series_harmonics` do not capture.
Convergence in the number of harmonics is slow for a deep saturation (the
position's harmonics fall as ``1/k^3``): on analyses/voicecoil10k.toml's
motor-alone cycle, 0.00103 m (1), 0.00116 (1, 3), 0.00120 (..5), 0.001217
(..7), 0.001228 (..29), against 0.001228 simulated.

The nonlinearities' harmonics are computed exactly, not on a grid: the
crossings of the series with the breakpoints (``+-tau_max`` for the
saturation, 0 for the Coulomb friction's velocity) are bracketed on a phase
grid and bisected to round-off, and each piece (the series itself or a
constant) is integrated in closed form, so the residual is smooth in the
unknowns and the solver's finite-difference Jacobian is clean.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Sequence

import numpy as np
from scipy import optimize

from .._checks import as_float, nonnegative, positive
from ..errors import InputError
from ._result import Result
from .limit_cycles import LimitCycle, LoopModel, actuator_response
from .transfer import unit_circle_response, wall_tf

__all__ = ["HarmonicCycle", "saturation_balance", "coulomb_saturation_balance", "series_harmonics",
           "HARMONICS"]

#: Odd harmonics balanced by default.
HARMONICS = (1, 3, 5, 7)
_GRID_PER_HARMONIC = 64  # phase-grid points per unit of the highest harmonic, to bracket the crossings


@dataclasses.dataclass(frozen=True)
class HarmonicCycle(Result):
    """A multi-harmonic balance solution.

    Attributes
    ----------
    amplitude : float
        First-harmonic amplitude of the position [rad] (what
        :func:`~stabkit.validation.cycle_measure.measure_oscillation` measures).
    omega, frequency_hz : float
        Frequency [rad/s], [Hz].
    harmonics : tuple of int
        The odd harmonics balanced.
    position : ndarray of complex
        Phasors of the position per harmonic [rad] (the first one's phase is the reference).
    input_amplitude : float
        First-harmonic amplitude at the (first) nonlinearity's input: the commanded torque [N m].
    residual : float
        Largest ``|X_k + L_k Y_k| / A`` at the solution.
    start_amplitude, start_frequency_hz : float
        The first-harmonic (describing-function) solution it was continued from [rad], [Hz].
    """

    amplitude: float
    omega: float
    frequency_hz: float
    harmonics: tuple
    position: np.ndarray
    input_amplitude: float
    residual: float
    start_amplitude: float
    start_frequency_hz: float

    _units = {"amplitude": "rad", "omega": "rad/s", "frequency_hz": "Hz", "input_amplitude": "N m",
              "start_amplitude": "rad", "start_frequency_hz": "Hz"}


# --------------------------------------------------------------------------- exact harmonics
def _series(X: np.ndarray, ks: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """``sum_k Im(X_k e^{j k phi})`` at the phases ``phi``."""
    return np.imag(np.exp(1j * np.multiply.outer(phi, ks)) @ X)


def _crossings(X: np.ndarray, ks: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Phases in [0, 2 pi) where the series crosses any of ``levels``: grid brackets, then bisection to round-off."""
    n = _GRID_PER_HARMONIC * int(ks.max()) + 1
    grid = np.linspace(0.0, 2 * math.pi, n)
    s = _series(X, ks, grid)[None, :] - levels[:, None]
    li, gi = np.nonzero((s[:, :-1] < 0) != (s[:, 1:] < 0))
    lo, hi, slo, lv = grid[gi], grid[gi + 1], s[li, gi], levels[li]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        sm = _series(X, ks, mid) - lv
        left = (sm < 0) == (slo < 0)
        lo, slo = np.where(left, mid, lo), np.where(left, sm, slo)
        hi = np.where(left, hi, mid)
    return np.sort(np.mod(0.5 * (lo + hi), 2 * math.pi))


def _exp_integral(n: np.ndarray, a: float, b: float) -> np.ndarray:
    """``int_a^b e^{j n phi} dphi`` for integer arrays n."""
    out = np.full(n.shape, b - a, dtype=complex)
    nz = n != 0
    out[nz] = (np.exp(1j * n[nz] * b) - np.exp(1j * n[nz] * a)) / (1j * n[nz])
    return out


def _linear_piece(X: np.ndarray, ks: np.ndarray, a: float, b: float) -> np.ndarray:
    """Phasors ``(j/pi) int_a^b x e^{-j k phi} dphi`` of the series itself on one piece."""
    # x = sum_m (X_m e^{j m phi} - conj(X_m) e^{-j m phi}) / (2j)
    m, k = ks[None, :], ks[:, None]
    return (_exp_integral(m - k, a, b) @ X - _exp_integral(-m - k, a, b) @ np.conj(X)) / (2 * math.pi)


def series_harmonics(X: Any, harmonics: Sequence[int], kind: str, level: float = 1.0) -> np.ndarray:
    """Harmonics of a nonlinearity applied pointwise to an odd-harmonic series.

    Parameters
    ----------
    X : array_like of complex
        Phasors of the input ``x(phi) = sum_k Im(X_k e^{j k phi})``.
    harmonics : sequence of int
        The harmonics k of ``X`` (odd, increasing), and of the output returned.
    kind : {"saturation", "sign", "round"}
        ``clip(x, -level, level)``, ``level sgn(x)`` or the mid-tread quantizer
        ``level floor(x/level + 1/2)`` (the simulator's ``quantizer="round"``).
    level : float
        The saturation's limit, the sign's height or the quantum (> 0).

    Returns
    -------
    ndarray of complex
        ``Y_k = (j/pi) int_0^{2pi} y(phi) e^{-j k phi} dphi``, exact up to round-off
        (for one harmonic: the describing function times ``X_1``).
    """
    X = np.asarray(X, dtype=complex).ravel()
    ks = np.asarray(harmonics, dtype=int).ravel()
    if ks.size != X.size or ks.size == 0 or np.any(ks <= 0) or np.any(ks % 2 == 0):
        raise InputError("harmonics", f"expected one odd positive harmonic per phasor, got {list(ks)}")
    if kind not in ("saturation", "sign", "round"):
        raise InputError("kind", f"expected 'saturation', 'sign' or 'round', got {kind!r}")
    h = positive("level", level)
    if kind == "round":
        top = math.floor(float(np.sum(np.abs(X))) / h + 0.5)
        levels = (np.arange(-top, top) + 0.5) * h
    else:
        levels = np.array([h, -h] if kind == "saturation" else [0.0])
    cuts = _crossings(X, ks, levels)
    if cuts.size == 0:  # never crosses: wholly linear (saturation) or, impossibly for an odd series, of one sign
        cuts = np.array([0.0])
    a, b = cuts, np.append(cuts[1:], cuts[0] + 2 * math.pi)
    x_mid = _series(X, ks, 0.5 * (a + b))
    if kind == "round":
        const = h * np.floor(x_mid / h + 0.5)
    else:
        const = np.sign(x_mid) * h
    linear = (np.abs(x_mid) < h) if kind == "saturation" else np.zeros(a.size, bool)
    # constant pieces, all at once: (j/pi) c int_a^b e^{-j k phi} dphi
    ea, eb = np.exp(-1j * np.outer(ks, a[~linear])), np.exp(-1j * np.outer(ks, b[~linear]))
    Y = -((eb - ea) @ const[~linear]) / (math.pi * ks)
    for lo, hi in zip(a[linear], b[linear]):
        Y += _linear_piece(X, ks, lo, hi)
    return Y


# --------------------------------------------------------------------------- solver
def _balance(residual: Callable[[float, np.ndarray], np.ndarray], A0: float, w0: float,
             harmonics: Sequence[int]) -> tuple[float, float, np.ndarray, float]:
    """Solve ``residual(w, X) = 0`` (complex, one per harmonic, scaled by A) for ``(A, w, X)``.

    Unknowns ``ln A``, ``ln w`` and ``X_k / A`` for k > 1 (``X_1 = A`` real). Continuation: the
    harmonics are added one at a time, each solution starting the next with the new phasor 0.
    """
    ks = np.asarray(harmonics, dtype=int)
    x = np.array([math.log(A0), math.log(w0)])
    for n in range(1, ks.size + 1):
        sub = ks[:n]

        def F(z: np.ndarray, sub: np.ndarray = sub) -> np.ndarray:
            A, w = math.exp(min(z[0], 700.0)), math.exp(min(z[1], 700.0))
            X = A * np.concatenate([[1.0], z[2::2] + 1j * z[3::2]])
            r = residual(w, X, sub) / A
            return np.concatenate([[r[0].real, r[0].imag], np.column_stack([r[1:].real, r[1:].imag]).ravel()])

        x0 = np.concatenate([x, np.zeros(2 * n - x.size)])
        sol = optimize.root(F, x0, method="hybr", options={"xtol": 1e-12})
        if not np.all(np.isfinite(sol.x)):
            break
        x = sol.x
    A, w = math.exp(x[0]), math.exp(x[1])
    X = A * np.concatenate([[1.0], x[2::2] + 1j * x[3::2]])
    if X.size != ks.size:  # a stage left the solution non-finite: no balance of all the harmonics
        return A, w, X, math.inf
    return A, w, X, float(np.max(np.abs(residual(w, X, ks)))) / A


def _check_harmonics(harmonics: Sequence[int]) -> tuple[int, ...]:
    ks = tuple(int(k) for k in harmonics)
    if not ks or ks[0] != 1 or any(k % 2 == 0 or k <= p for p, k in zip((-1,) + ks, ks)):
        raise InputError("harmonics", f"expected increasing odd harmonics starting at 1, got {list(harmonics)}")
    return ks


def saturation_balance(loop: LoopModel, start: LimitCycle, harmonics: Sequence[int] = HARMONICS, *,
                       tol: float = 1e-8) -> HarmonicCycle | None:
    """Multi-harmonic balance of a sampled loop closed through a saturation.

    The loop of :func:`~stabkit.analysis.limit_cycles.wall_saturation_loop`:
    the commanded torque ``e`` (the saturation's input), the applied torque
    ``y = k clip(e, -a, a)`` and ``E_k = -L(e^{j k w T}) Y_k`` at every
    harmonic (module docstring); the position is ``G_d(e^{j k w T}) Y_k``
    (``loop.theta_per_output``).

    Parameters
    ----------
    loop : LoopModel
        With ``nonlinearity = "saturation"`` (``params`` limit a and slope k).
    start : LimitCycle
        The describing function's cycle to continue (from
        :func:`~stabkit.analysis.limit_cycles.predict_limit_cycles` on ``loop``).
    harmonics : sequence of int
        Odd harmonics, increasing, from 1.
    tol : float
        Largest scaled residual accepted.

    Returns
    -------
    HarmonicCycle or None
        None when the continuation does not converge to ``tol``.
    """
    if not isinstance(loop, LoopModel) or loop.nonlinearity != "saturation":
        raise InputError("loop", "expected a LoopModel with a saturation (wall_saturation_loop)")
    ks = _check_harmonics(harmonics)
    a, k = float(loop.params["limit"]), float(loop.params.get("slope", 1.0))

    def residual(w: float, E: np.ndarray, sub: np.ndarray) -> np.ndarray:
        Y = k * series_harmonics(E, sub, "saturation", a)
        return E + loop(sub * w) * Y

    A, w, E, res = _balance(residual, start.amplitude, start.omega, ks)
    if not (res < tol and (loop.T is None or w < math.pi / loop.T)):
        return None
    Y = k * series_harmonics(E, ks, "saturation", a)
    pos = loop.theta_per_output(np.asarray(ks) * w) * Y if loop.theta_per_output is not None else np.full(len(ks), np.nan)
    return HarmonicCycle(amplitude=float(abs(pos[0])), omega=w, frequency_hz=w / (2 * math.pi), harmonics=ks,
                         position=pos, input_amplitude=A, residual=res,
                         start_amplitude=float(start.position_amplitude), start_frequency_hz=float(start.frequency_hz))


def coulomb_saturation_balance(J: float, b: float, T: float, K: float, B: float, delay: int, coulomb: float,
                               tau_max: float, start: Any, harmonics: Sequence[int] = HARMONICS, *,
                               current_lag: float = 0.0, fractional_delay: float = 0.0,
                               quantum: float | None = None, tol: float = 1e-8) -> HarmonicCycle | None:
    """Multi-harmonic balance of a wall with a saturating motor and Coulomb friction on the shaft.

    The loop of :func:`~stabkit.analysis.coulomb_saturation.coulomb_saturation_cycles`
    with every odd harmonic up to ``max(harmonics)``: the position phasors
    ``X_k`` (unknowns), the commanded torque ``U_k = -H(e^{j k w T}) X*_k``
    on the sensed position ``X*`` (``X``, or with an encoder the harmonics of
    the mid-tread quantizer's output on ``X``, truncated to the same harmonics),
    the applied torque ``S = clip(u, +-tau_max)`` and the friction
    ``F = -f_c sgn(theta_dot)``, the velocity ``j k w X_k``, each taken
    pointwise on the series (module docstring), and the balance

        X_k = P(j k w) [Z_h(k w) Act(k w) S_k + F_k],   P = 1/(J s^2 + b s),

    with ``Z_h`` the hold and ``Act`` the current loop and fractional delay
    (:func:`~stabkit.analysis.limit_cycles.actuator_response`), the hold's
    images neglected as in the first-harmonic form (their share at the
    samples is of order ``(k w T / 2 pi)^2``). With ``harmonics = (1,)`` it
    is exactly ``coulomb_saturation_cycles``' equation ``G(A, w) = 0``.
    The friction is assumed to slide through each velocity reversal (no
    sticking), true on a saturation cycle whose torque exceeds ``f_c``.

    Parameters
    ----------
    J, b, T, K, B, delay
        Device and wall (SI, delay in samples); ``b`` includes any viscous drag.
    coulomb : float
        Coulomb torque f_c >= 0 [N m].
    tau_max : float
        Motor saturation [N m] > 0.
    start : CombinedCycle
        The first-harmonic cycle to continue (its ``amplitude``, ``omega``, ``frequency_hz``).
    harmonics : sequence of int
        Odd harmonics, increasing, from 1.
    current_lag, fractional_delay : float
        The motor's current loop and the delay below one sample [s].
    quantum : float, optional
        The encoder's resolution [rad] (None: an ideal sensor, the first-harmonic form's loop).
    tol : float
        Largest scaled residual accepted.

    Returns
    -------
    HarmonicCycle or None
        None when the continuation does not converge to ``tol``.
    """
    J, b, T = positive("J", J), nonnegative("b", b), positive("T", T)
    K, B, fc, tm = as_float("K", K), as_float("B", B), nonnegative("coulomb", coulomb), positive("tau_max", tau_max)
    ks = _check_harmonics(harmonics)
    q = None if quantum is None else positive("quantum", quantum)
    hn, hd = wall_tf(K, B, T, int(delay))

    def parts(w: float, sub: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        wk = sub * w
        s = 1j * wk
        Zh = (1.0 - np.exp(-s * T)) / (s * T) * actuator_response(wk, current_lag, fractional_delay)
        return 1.0 / (J * s * s + b * s), Zh, unit_circle_response(hn, hd, wk * T)

    def residual(w: float, X: np.ndarray, sub: np.ndarray) -> np.ndarray:
        P, Zh, H = parts(w, sub)
        sensed = X if q is None else series_harmonics(X, sub, "round", q)
        S = series_harmonics(-H * sensed, sub, "saturation", tm)
        F = -series_harmonics(1j * sub * w * X, sub, "sign", fc) if fc > 0 else 0.0
        return X - P * (Zh * S + F)

    A, w, X, res = _balance(residual, start.amplitude, start.omega, ks)
    if not (res < tol and w < math.pi / T):
        return None
    H1 = complex(parts(w, np.array([1]))[2][0])
    return HarmonicCycle(amplitude=A, omega=w, frequency_hz=w / (2 * math.pi), harmonics=ks, position=X,
                         input_amplitude=abs(H1) * A, residual=res, start_amplitude=float(start.amplitude),
                         start_frequency_hz=float(start.frequency_hz))
