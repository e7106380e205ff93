"""Real roots of long polynomials without companion-matrix eigenvalues.

The eigenvalues of an n x n companion matrix cost O(n^3) (seconds at n = 1000,
minutes beyond); the analyses with a long computational delay need only the
real roots on an interval, which a dense sampling (FFT) and a vectorised
bracketing refinement find in O(n log n + n x steps).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numpy.polynomial import chebyshev as _cheb


def bracketed_roots(F: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Roots of F inside sign-changing brackets [lo, hi], all refined at once.

    Illinois regula falsi (one vectorised evaluation of F per step for every
    bracket, not one scalar brentq per root) to brentq's tightest tolerances
    (xtol 1e-17, rtol 8.9e-16); a step outside its bracket is replaced by
    bisection.
    """
    a = np.asarray(lo, dtype=float).copy()
    b = np.asarray(hi, dtype=float).copy()
    if a.size == 0:
        return b
    fa, fb = F(a), F(b)
    for _ in range(200):
        act = (np.abs(b - a) > 1e-17 + 8.9e-16 * np.abs(b)) & (fb != 0.0)
        if not act.any():
            break
        ia = np.nonzero(act)[0]
        x0, x1, f0, f1 = a[ia], b[ia], fa[ia], fb[ia]
        with np.errstate(divide="ignore", invalid="ignore"):
            c = x1 - f1 * (x1 - x0) / (f1 - f0)
        bad = ~np.isfinite(c) | (c <= np.minimum(x0, x1)) | (c >= np.maximum(x0, x1))
        c = np.where(bad, 0.5 * (x0 + x1), c)
        fc = F(c)
        flip = np.sign(fc) * np.sign(f1) < 0
        a[ia] = np.where(flip, x1, x0)
        fa[ia] = np.where(flip, f1, 0.5 * f0)
        b[ia], fb[ia] = c, fc
    return b


def cheb_real_roots(c: np.ndarray) -> np.ndarray:
    """Real roots in [-1, 1] of the Chebyshev series ``sum c_k T_k(x)`` (ascending), sorted.

    With x = cos(t) the series is the cosine sum ``sum c_k cos(k t)``, sampled
    by one FFT on 16 points per degree or more; every sign change is refined
    in t. A double root (no sign change) or two roots closer than the
    sampling step are not found: where that matters (extrema), the caller
    adds its own candidates (the interval ends).
    """
    c = np.asarray(c, dtype=float)
    n = c.size - 1
    if n < 1:
        return np.zeros(0)
    M = 1 << max(10, int(math.ceil(math.log2(16 * n))))
    t = np.pi * np.arange(M + 1) / M
    f = np.fft.fft(c, 2 * M)[:M + 1].real  # sum c_k cos(k t_j), t_j = pi j / M

    def F(tt: np.ndarray) -> np.ndarray:
        return _cheb.chebval(np.cos(tt), c)

    idx = np.nonzero(f[:-1] * f[1:] < 0)[0]
    tr = np.concatenate([t[f == 0.0], bracketed_roots(F, t[idx], t[idx + 1])])
    return np.sort(np.cos(tr))
