"""The sampled wall's energy balance over periodic motions, with the device's Coulomb friction.

Colgate & Schenkel (1997) ask whether *any* motion can take energy out of the
port; their bound (paper eq. 1: ``b > K T/2 + |B|``) is a statement about the
linear part, at every amplitude. Coulomb friction ``f_c`` dissipates
``f_c |dx|`` per sample, which grows like the amplitude A while the linear
wall's energy balance grows like A^2: a wall beyond the linear bound can still
be passive for motions up to some amplitude (Abbott & Okamura 2005 use the
same comparison for the quantizer's energy, ``K <= 2 f_c / Delta``; Diolaiti
et al. 2006 for the stability of a wall with friction). This module gives that
amplitude for the periodic motions of the imposed-motion probe
(:mod:`stabkit.sweep.probe`): sampled cosines ``x_k = A cos(2 pi k / P)``,
linear between samples.

Derivation. Over one period of such a motion, the operator's work on the port
(the probe's ``W_op``; the kinetic energy returns to its start) is

    W(A) = (Q_P A^2 / T) (b - r_P) + f_c S_P A,

with ``Q_P = sum_k (c_{k+1} - c_k)^2`` and ``S_P = sum_k |c_{k+1} - c_k|`` of
the unit cosine ``c_k`` over its P samples, and ``r_P`` the wall's ratio for
motions linear between samples at ``theta = 2 pi / P``: Parseval turns the sum
of ``(mean shaft torque) x dx`` over a period into the frequency response, and
the interval-mean torque of the held (delayed, lagged) command is
:mod:`stabkit.analysis.passivity_lag`'s ``U (1 + (e^{j theta} - 1) mu)``, so

    r = f_CS[G](theta) - T Re{G mu(theta)},   G = z^{-d} (K + B (1 - z^{-1}) / T),

``f_CS`` Colgate & Schenkel's function
(:func:`stabkit.analysis.passivity.passivity_function`; ``mu = 0`` for an ideal
torque source, where ``r`` is exactly their ratio). At the Nyquist period
(P = 2) the cosine is real and every term of the sum carries the same factor,
so the formula holds there too. Hence ``W(A) >= 0`` for every A when
``b >= r_P``, and otherwise up to

    A*_P = f_c S_P T / (Q_P (r_P - b)).

Over all frequencies. A sinusoid of any frequency and phase, ``theta`` not a
divisor of 2 pi, passes the samples at every phase: per sample, the mean of
``(c_{k+1} - c_k)^2`` is ``2 sin^2(theta/2)`` and that of ``|c_{k+1} - c_k|``
is ``(4/pi) sin(theta/2)``, so

    A*(theta) = 2 f_c T / (pi sin(theta/2) (r(theta) - b)),

and at the Nyquist frequency, where only the cosine phase exists (P = 2:
``Q = 8``, ``S = 4``), ``A*(pi) = f_c T / (2 (r(pi) - b))``.
The phase average holds for a frequency whose samples do not repeat after a
few samples. A short period P >= 3 keeps ``Q_P`` whatever its phase but not
``S_P``: the probe's cosine at P = 3 has ``S_P / Q_P`` per sample 0.667 against
the average's 0.735, so its ``A*_P`` is 9 % smaller than ``A*(2 pi / 3)``.
:func:`friction_passive_amplitude` is therefore the smallest of ``A*(theta)``
over the frequencies and of the exact ``A*_P`` of the periods it is given (the
probe's cosines, :data:`stabkit.sweep.probe.PERIODS`): up to that amplitude
none of those motions takes energy out of the port (another phase of a short
period may, at a somewhat smaller amplitude: P = 4 at phase pi/4 has 0.707
against the cosine's 0.900). With ``f_c = 0`` it is 0 beyond Colgate &
Schenkel's bound and inf within it.

The worst-case motion of a sample (not linear, with a lagged or fractionally
delayed torque) takes more (:mod:`stabkit.analysis.passivity_lag`'s ``S``
term); these are the probe's motions, not a bound over all motions. The
quantizer and the motor's saturation are left out.
"""
from __future__ import annotations

import math

import numpy as np

from .passivity import passivity_function
from .passivity_lag import torque_path_terms

__all__ = ["cosine_sums", "linear_motion_ratio", "friction_work", "friction_passive_amplitude"]


def cosine_sums(period: int) -> tuple[float, float]:
    """``(Q_P, S_P)``: the sums of squared and absolute increments of ``cos(2 pi k / P)`` over one period.

    Parameters
    ----------
    period : int
        Samples per period P >= 2.

    Returns
    -------
    (float, float)
        ``Q_P`` and ``S_P`` (dimensionless; for unit amplitude).
    """
    P = int(period)
    if P < 2:
        raise ValueError(f"period must be at least 2 samples, got {period!r}")
    c = np.cos(2.0 * np.pi * (np.arange(P + 1) % P) / P)
    dc = np.diff(c)
    return float(np.sum(dc * dc)), float(np.sum(np.abs(dc)))


def linear_motion_ratio(K: np.ndarray, B: np.ndarray, T: float, delay: int, theta: float,
                        current_lag: float = 0.0, fractional_delay: float = 0.0) -> np.ndarray:
    """The wall's ratio ``r(theta)`` [N m s/rad] for motions linear between samples, per point.

    ``r`` is linear in K and B; the port absorbs ``|X|^2 P (b - r) / 2`` per sample
    of ``x = Re(X e^{j theta k})`` (module docstring; P = ``|e^{j theta} - 1|^2 / T``).

    Parameters
    ----------
    K, B : ndarray
        Wall stiffness [N m/rad] and damping [N m s/rad] (paper eq. 1), one per point.
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.
    theta : float
        Normalised frequency in (0, pi] [rad/sample].
    current_lag, fractional_delay : float
        The motor's current loop [s] and the delay below a sample [s].

    Returns
    -------
    ndarray
        ``r`` per point.
    """
    r_K, r_B = (v[0] for v in _ratio_terms(np.array([float(theta)]), T, delay, current_lag, fractional_delay))
    return np.asarray(K, float) * r_K + np.asarray(B, float) * r_B


def friction_work(K: np.ndarray, B: np.ndarray, b: np.ndarray, coulomb: np.ndarray, A: np.ndarray, T: float,
                  delay: int, period: int, current_lag: float = 0.0, fractional_delay: float = 0.0) -> tuple:
    """The operator's work ``W(A)`` [J] over one period of ``x_k = A cos(2 pi k / P)``, and its viscous part.

    Parameters
    ----------
    K, B, b, coulomb, A : ndarray
        Per point: the wall (paper eq. 1), the device's viscous damping [N m s/rad]
        and Coulomb friction [N m] (all on the shaft), the motion's amplitude [rad].
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.
    period : int
        Samples per period P >= 2.
    current_lag, fractional_delay : float
        The torque path (:func:`linear_motion_ratio`).

    Returns
    -------
    (W, D) : tuple of ndarray
        ``W = (Q_P A^2/T)(b - r_P) + f_c S_P A`` and ``D = Q_P A^2 b / T`` (module docstring):
        the quantities the probe sums sample by sample, for the linear (unquantized,
        unsaturated) wall.
    """
    Q, S = cosine_sums(period)
    r = linear_motion_ratio(K, B, T, delay, 2.0 * math.pi / int(period), current_lag, fractional_delay)
    A = np.asarray(A, float)
    b = np.asarray(b, float)
    D = Q * A * A * b / T
    W = Q * A * A * (b - r) / T + np.asarray(coulomb, float) * S * A
    return W, D


#: frequencies [rad/sample] of :func:`friction_passive_amplitude`'s search below Nyquist: dense near 0
#: (where the wall's ratio with a negative B peaks); the maximum is refined by a parabola
_THETA = np.pi * np.linspace(1e-3, 1.0, 722)[:-1] ** 2
#: points per block of the (points x frequencies) array
_ROWS = 2048


def _ratio_terms(theta: np.ndarray, T: float, delay: int, current_lag: float, fractional_delay: float) -> tuple:
    """``r_K(theta)``, ``r_B(theta)``: the ratio of :func:`linear_motion_ratio` per unit K and per unit B."""
    r_K = passivity_function(np.array([1.0]), np.array([1.0]), T, delay, theta)
    r_B = passivity_function(np.array([1.0, -1.0]) / T, np.array([1.0, 0.0]), T, delay, theta)
    if current_lag > 0 or fractional_delay > 0:
        mu = torque_path_terms(theta, T, current_lag, fractional_delay)[0]
        zd = np.exp(-1j * delay * theta)
        r_K = r_K - T * (zd * mu).real
        r_B = r_B - T * (zd * (1.0 - np.exp(-1j * theta)) / T * mu).real
    return r_K, r_B


def friction_passive_amplitude(K: np.ndarray, B: np.ndarray, b: np.ndarray, coulomb: np.ndarray, T: float,
                               delay: int, current_lag: float = 0.0, fractional_delay: float = 0.0,
                               periods: tuple = ()) -> np.ndarray:
    """Largest amplitude [rad] up to which no sinusoidal motion takes energy out of the wall's port.

    ``min`` over the frequencies of ``A*(theta)`` (module docstring; motions
    linear between samples): below Nyquist the largest ``(r - b) sin(theta/2)``
    on a grid, refined by a parabola through its neighbours (only where the
    largest is inside the grid), and the Nyquist frequency exactly; and the exact
    ``A*_P`` of the cosine of each of ``periods`` (module docstring: a short
    period's cosine is not the phase average). ``inf`` where the linear wall
    satisfies Colgate & Schenkel's condition ``b >= r(theta)`` at every
    frequency (there), 0 beyond it without friction; nan where an input is not
    finite.

    Parameters
    ----------
    K, B, b, coulomb : ndarray
        Per point: the wall (paper eq. 1), the viscous damping [N m s/rad] and the
        Coulomb friction [N m] on the shaft.
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.
    current_lag, fractional_delay : float
        The torque path (:func:`linear_motion_ratio`).
    periods : tuple of int
        Samples per period (>= 2) of the cosines ``A cos(2 pi k / P)`` whose exact
        limit is also taken (the imposed-motion probe's :data:`~stabkit.sweep.probe.PERIODS`).

    Returns
    -------
    ndarray
    """
    K, B, b, fc = (np.asarray(v, float).reshape(-1) for v in (K, B, b, coulomb))
    rK, rB = _ratio_terms(_THETA, T, delay, current_lag, fractional_delay)
    half = np.sin(0.5 * _THETA)
    g = np.empty(K.size)  # max over theta < pi of (r - b) sin(theta/2)
    for lo in range(0, K.size, _ROWS):
        sl = slice(lo, lo + _ROWS)
        G = (K[sl, None] * rK + B[sl, None] * rB - b[sl, None]) * half
        top = np.argmax(G, axis=1)
        j = np.clip(top, 1, _THETA.size - 2)
        rows = np.arange(G.shape[0])
        y0, y1, y2 = G[rows, j - 1], G[rows, j], G[rows, j + 1]
        curv = y0 - 2.0 * y1 + y2
        with np.errstate(divide="ignore", invalid="ignore"):
            # a vertex only between grid neighbours: a maximum at the grid's end is not extrapolated
            peak = np.where((curv < 0) & (top == j), y1 - 0.125 * (y2 - y0) ** 2 / curv, y1)
        g[sl] = np.maximum(np.max(G, axis=1), peak)
    rK_pi, rB_pi = (v[0] for v in _ratio_terms(np.array([np.pi]), T, delay, current_lag, fractional_delay))
    over_pi = K * rK_pi + B * rB_pi - b
    with np.errstate(divide="ignore", invalid="ignore"):
        below = np.where(g > 0, 2.0 * fc * T / (np.pi * g), np.inf)
        nyquist = np.where(over_pi > 0, fc * T / (2.0 * over_pi), np.inf)
    out = np.minimum(below, nyquist)
    for P in sorted({int(p) for p in periods}):
        Q, S = cosine_sums(P)
        over = linear_motion_ratio(K, B, T, delay, 2.0 * math.pi / P, current_lag, fractional_delay) - b
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.minimum(out, np.where(over > 0, fc * S * T / (Q * over), np.inf))
    finite = np.isfinite(K) & np.isfinite(B) & np.isfinite(b) & np.isfinite(fc)
    return np.where(finite, out, np.nan)
