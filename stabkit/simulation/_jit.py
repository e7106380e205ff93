"""numba, optional: ``njit``/``prange`` (no-op stand-ins without numba) and the kernels' JIT options."""
from __future__ import annotations

try:  # numba is optional at import time; simulate(engine="auto") falls back to numpy
    import numba
    from numba import njit, prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    HAVE_NUMBA = False

    def njit(*a, **k):
        def deco(f):
            return f
        return deco if not (a and callable(a[0])) else a[0]

    prange = range

__all__ = ["HAVE_NUMBA", "numba", "njit", "prange", "JIT", "sgn", "clip"]

#: options of every kernel function: compiled once per machine and cached on disk, no GIL, numpy's
#: floating-point error model (x / 0 is inf or nan, not an exception)
JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always", **JIT)
def sgn(x):
    """np.sign of a scalar: -1, 0 or 1 (and nan for nan)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x * 0.0  # 0 (and nan for nan, as np.sign)


@njit(inline="always", **JIT)
def clip(x, lo, hi):
    """np.clip of a scalar."""
    return min(max(x, lo), hi)
