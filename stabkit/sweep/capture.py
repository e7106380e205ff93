"""Is a decaying release caught on an exact quantizer orbit, or does it pass them to rest?

Beside rest, the sampled quantized wall has exact periodic orbits of a few
counts (:func:`~stabkit.analysis.quantizer_orbits.symmetric_orbits`, the
consistency method of Tsypkin 1984, ch. 5-6). Each is Lyapunov stable: its
basin is the set of states whose samples keep rounding to the orbit's
counts. A release from rest at A0 decays through their amplitudes; it is
caught where, at some period, its samples all fall inside one orbit's
consistency interval, and it passes where its amplitude jumps over the
intervals from one period to the next. This module compares the two scales
in closed form, with no orbit search and no iteration of the sampled map.

The decrement per period
    At amplitude A the averaged linear loop (:mod:`stabkit.sweep.rest`,
    ``dA/dt = sigma_lin A - c``) loses, over one period ``P = 2 pi / w_d`` of its
    dominant closed-loop pole (growth rate sigma_lin, frequency w_d, Coulomb
    friction's ``c = 2 f_c / (pi J w_d)``, Den Hartog 1931), exactly
    ``d(A) = -A expm1(sigma_lin P) + c P expm1(sigma_lin P) / (sigma_lin P)``:
    the solution ``A(t) = (A - c/sigma_lin) e^{sigma_lin t} + c/sigma_lin``,
    which at sigma_lin = 0 is ``c P = 4 f_c / (J w_d^2)``, Den Hartog's ``4 f_c / K``
    per period.

The basin width
    A sampled oscillation of amplitude A crosses each quantizer edge
    ``e_j = (j - 1/2) q < A`` four times per period, with a position step
    ``g_j = w_d T sqrt(A^2 - e_j^2)`` between the two samples around the
    crossing. The readings stay those of the orbit while the offset moves
    within the interval ``[-min_k (g_k - u_k), min_k u_k]``, ``u_k`` the
    distance of the sample before crossing k to its edge. With the crossings'
    sub-sample phases independent and uniform (``u_k ~ U(0, g_k)``) the width
    W of that interval has ``P(min u > a, min (g - u) > b) = H(a + b)``,
    ``H(s) = prod_k (1 - s/g_k)``, hence the survival

        P(W > d) = H(d) (1 + sum_k d / (g_k - d))    (0 once d >= min g_k)

    (:func:`basin_survival`; with equal gaps, ``1 - P`` is the Beta(2, n - 1)
    distribution of one minus the range of n uniforms). Its mean is close to
    ``2 g / (n + 1)``: for the bench's 2-count orbits (n = 8, g ~ 0.2 q) about
    0.045 q, a half-width of 0.022 q; the median margin (half-width) of the
    orbits above the chatter threshold that ``symmetric_orbits`` finds on the
    bench's linearly stable points with g_c < 8 is 0.018 q.

The capture probability
    The release is caught at amplitude A when the interval is wider than
    the decrement, ``P(W(A) > d(A))``; :func:`capture_probability` takes the
    largest over the amplitudes between the chatter threshold and the release
    (a cycle below the threshold reads as at rest), within ``_SPAN`` counts
    of the threshold: the survival falls as ``(1 - d/g)^(4c)`` with the
    number c of edges crossed, and d grows with A, so the largest value is in
    the lowest counts of the window. This is the chance of one passage at
    the most likely amplitude, not a union over all orbits and periods
    (successive periods of one decaying motion are not independent trials).

:func:`predict_rest` calls a release of a linearly stable quantized loop
caught (not at rest) where that probability is at least 1/2 and passing (at
rest) below; where it is between 1/3 and 2/3 (neither outcome twice as
likely as the other) the prediction is left undecided. Everything is a
function of the linear loop's poles and the quantum: cheap for 10^4 points.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["basin_survival", "capture_probability", "UNDECIDED"]

#: the window spans this many counts above the chatter threshold (module docstring)
_SPAN = 4.0
#: amplitudes of the window per point
_N_A = 64
#: crossings per edge and period (up and down, on both sides of zero)
_CROSSINGS = 4
#: capture probabilities between these two leave the prediction undecided (neither outcome 2:1)
UNDECIDED = (1.0 / 3.0, 2.0 / 3.0)


def basin_survival(d: np.ndarray, g: np.ndarray, multiplicity: int = 1) -> np.ndarray:
    """``P(W > d)``: the consistency interval of crossings with position steps ``g`` is wider than ``d``.

    ``W = min_k u_k + min_k (g_k - u_k)`` with independent ``u_k ~ U(0, g_k)``
    (module docstring): ``P = H(d) (1 + sum_k d / (g_k - d))``,
    ``H(d) = prod_k (1 - d/g_k)``, and 0 once ``d >= min_k g_k``. Gaps of
    zero or less are no crossing (ignored).

    Parameters
    ----------
    d : ndarray
        Decrement [rad], any shape ``S``.
    g : ndarray
        Position steps of the crossings [rad], shape ``S + (n,)``.
    multiplicity : int
        Crossings per step of ``g`` (the four crossings of one edge have one step).

    Returns
    -------
    ndarray
        Shape ``S``; 1 where ``d <= 0`` (no decrement: caught).
    """
    d = np.asarray(d, float)
    g = np.asarray(g, float)
    real = g > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(real, np.maximum(d, 0.0)[..., None] / np.where(real, g, 1.0), 0.0)
    inside = np.all(x < 1.0, axis=-1)
    x = np.minimum(x, 1.0 - 1e-12)
    m = float(multiplicity)
    p = np.exp(m * np.sum(np.log1p(-x), axis=-1)) * (1.0 + m * np.sum(x / (1.0 - x), axis=-1))
    return np.where(d <= 0, 1.0, np.where(inside, p, 0.0))


def capture_probability(A0: np.ndarray, A_thr: np.ndarray, q: float, T: float, sigma: np.ndarray,
                        omega: np.ndarray, c: np.ndarray) -> tuple:
    """Largest chance that the decaying release is caught on an orbit above the chatter threshold.

    Parameters
    ----------
    A0, A_thr : ndarray
        Release amplitude and the chatter threshold's amplitude per point [rad].
    q, T : float
        Encoder step [rad] (> 0) and sampling period [s].
    sigma, omega : ndarray
        Growth rate [1/s] and frequency [rad/s] of the linear loop's dominant
        closed-loop pole per point (:func:`~stabkit.sweep.wall_loop.closed_loop_poles`).
    c : ndarray
        Coulomb friction's rate ``2 f_c / (pi J w_d)`` [rad/s] per point (0: none).

    Returns
    -------
    (P, A_caught) : tuple of ndarray
        The probability (0 where the release is under the threshold or the
        loop has no oscillating pole) and the amplitude where it is largest [rad].
    """
    A0, A_thr, sigma, omega, c = np.broadcast_arrays(*(np.asarray(v, float).reshape(-1)
                                                        for v in (A0, A_thr, sigma, omega, c)))
    n = A0.size
    P, Ac = np.zeros(n), np.zeros(n)
    ok = np.flatnonzero((A0 > A_thr) & (omega > 0) & np.isfinite(sigma) & np.isfinite(c))
    if not ok.size:
        return P, Ac
    top = np.minimum(A0[ok], A_thr[ok] + _SPAN * q)
    u = np.linspace(0.0, 1.0, _N_A)
    edges = (np.arange(1, int(math.floor(float(top.max()) / q + 0.5)) + 1) - 0.5) * q
    # blocks of points: the (points, amplitudes) and (points, amplitudes, edges) arrays stay small at any grid
    # size and any number of edges (about 4 MB each)
    rows = max(1, min(256, 500_000 // (_N_A * max(1, edges.size))))
    for s in range(0, ok.size, rows):
        k = ok[s:s + rows]
        lo = A_thr[k]
        A = lo[:, None] + u[None, :] * (top[s:s + rows] - lo)[:, None]  # (points, amplitudes)
        w = omega[k, None]
        x = np.minimum(sigma[k, None] * (2.0 * math.pi / w), 700.0)  # sigma_lin P
        e = np.expm1(x)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(x != 0.0, e / np.where(x != 0.0, x, 1.0), 1.0)  # expm1(x) / x, 1 at x = 0
        d = -A * e + c[k, None] * (2.0 * math.pi / w) * ratio  # the decrement per period (module docstring)
        span = np.sqrt(np.clip(A[:, :, None] ** 2 - edges ** 2, 0.0, None))
        p = basin_survival(d, w[:, :, None] * T * span, _CROSSINGS)
        j = np.argmax(p, axis=1)
        at = np.arange(p.shape[0])
        P[k] = p[at, j]
        Ac[k] = A[at, j]
    return P, Ac
