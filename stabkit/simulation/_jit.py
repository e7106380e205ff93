"""numba, optional: ``njit``/``prange`` (no-op stand-ins without numba) and the kernels' JIT options.

A ``njit(parallel=True)`` kernel (a ``prange`` over the members) is a
:class:`PrangeKernel`: two numba dispatchers of the same function, a serial
one and a parallel one, each compiled on its first call only. The caller
chooses per run with :func:`parallel` (``engine_numba.run`` picks the serial
one for small runs). Compiling the parallel form costs about twice the serial
one (numba types the body, then compiles it again as a gufunc, and the
general kernel's ``_member`` twice, for an int64 and a uint64 index), which a
report's few small runs never win back on the threads.
"""
from __future__ import annotations

import contextlib
import contextvars
import types
from typing import Any, Iterator

try:  # numba is optional at import time; simulate(engine="auto") falls back to numpy
    import numba
    from numba import njit as _numba_njit
    from numba import prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    numba = None
    HAVE_NUMBA = False

    def _numba_njit(*a, **k):
        def deco(f):
            return f
        return deco if not (a and callable(a[0])) else a[0]

    prange = range

__all__ = ["HAVE_NUMBA", "numba", "njit", "prange", "JIT", "sgn", "clip", "parallel", "PrangeKernel", "warmed"]

#: options of every kernel function: compiled once per machine and cached on disk, no GIL, numpy's
#: floating-point error model (x / 0 is inf or nan, not an exception)
JIT = dict(cache=True, nogil=True, error_model="numpy")

#: whether a :class:`PrangeKernel` called now runs its parallel form (set with :func:`parallel`)
_PARALLEL: contextvars.ContextVar = contextvars.ContextVar("stabkit_parallel_kernels", default=True)


def warmed() -> bool:
    """Has numba's dispatch machinery started in this process (a kernel compiled or loaded from its cache)?

    numba's first compilation or cache load in a process installs its typing
    registries, about 0.3-0.5 s of CPU; later loads of a cached function take
    milliseconds. A caller with a numpy path of its own uses it to decide
    whether compiling a small job pays. Reads the CPU target's typing context
    (``numba.core.registry.cpu_target``; an attribute numba keeps private, so
    "not warmed" is the answer when it is absent).
    """
    if not HAVE_NUMBA:
        return False
    try:
        from numba.core.registry import cpu_target

        return bool(getattr(cpu_target.typing_context, "_registries", None))
    except Exception:  # pragma: no cover - another numba's internals
        return False


@contextlib.contextmanager
def parallel(on: bool) -> Iterator[None]:
    """Run the :class:`PrangeKernel` calls inside the block in their parallel (True) or serial form.

    Parameters
    ----------
    on : bool
        True: numba threads over the members (the form compiled by ``njit(parallel=True)``);
        False: one thread, the same per-member code (the results are the same to the bit:
        every member is computed independently of the others).
    """
    token = _PARALLEL.set(bool(on))
    try:
        yield
    finally:
        _PARALLEL.reset(token)


class PrangeKernel:
    """A ``prange`` kernel with a serial and a parallel dispatcher, each compiled on first use.

    Parameters
    ----------
    py_func : function
        The kernel (its ``prange`` is a plain ``range`` in the serial form).
    options : dict
        The ``njit`` options, ``parallel`` excluded.
    """

    def __init__(self, py_func: Any, options: dict) -> None:
        self.py_func = py_func
        self._options = dict(options)
        self._forms: dict[bool, Any] = {}
        self.__doc__ = py_func.__doc__
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__

    def dispatcher(self, par: bool) -> Any:
        """The numba dispatcher of the parallel (``par``) or serial form, created on first use."""
        d = self._forms.get(par)
        if d is None:
            f = self.py_func
            if not par:  # its own qualname, hence its own cache files (numba names them by qualname and line)
                f = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
                f.__qualname__ = self.py_func.__qualname__ + "_serial"
                f.__module__ = self.py_func.__module__
            d = self._forms[par] = _numba_njit(parallel=par, **self._options)(f)
        return d

    def __call__(self, *args: Any) -> Any:
        return self.dispatcher(_PARALLEL.get())(*args)


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``; with ``parallel=True`` a :class:`PrangeKernel` (serial or parallel per call)."""
    if args and callable(args[0]):
        return njit(**options)(args[0])
    if options.pop("parallel", False):
        return lambda f: PrangeKernel(f, options)
    return _numba_njit(*args, **options)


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
