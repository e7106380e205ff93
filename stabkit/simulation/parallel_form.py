"""When a run takes the kernels' parallel form, decided without importing numba.

The sweep command's parent plans the grid and predicts it while its worker
runs the kernels (:mod:`stabkit.sweep.run`); the plan asks whether the grid is
large enough for the parallel form, and importing numba (with the kernels,
about 0.4 s) only to read its thread count would cost the parent more than the
question is worth. :mod:`stabkit.simulation.engine_numba` takes its choice
from here, so the plan and the run agree.
"""
from __future__ import annotations

import importlib.util
import os
import sys

__all__ = ["PARALLEL_WORK", "numba_threads", "uses_threads"]

#: runs of at least this many member-sub-steps (members x samples x sub-steps) use the kernels' parallel form;
#: smaller ones the serial form, whose compilation costs about half (stabkit.simulation._jit); 0: always parallel
PARALLEL_WORK = 20_000_000


def numba_threads() -> int:
    """numba's thread count in this process: its config once imported, else what its config will read.

    numba's default is the CPUs this process may run on (``os.sched_getaffinity``),
    overridden by ``NUMBA_NUM_THREADS`` (numba.core.config).

    Returns
    -------
    int
        Threads; 0 without numba, 1 for a ``NUMBA_NUM_THREADS`` numba will refuse.
    """
    nb = sys.modules.get("numba")
    if nb is not None:
        return int(nb.config.NUMBA_NUM_THREADS)
    if importlib.util.find_spec("numba") is None:
        return 0
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if env:
        try:
            return int(env)
        except ValueError:  # numba's import will refuse it; the serial form is the safe answer here
            return 1
    affinity = getattr(os, "sched_getaffinity", None)
    return max(1, len(affinity(0)) if affinity is not None else (os.cpu_count() or 1))


def uses_threads(work: int) -> bool:
    """Whether a run of ``work`` member-sub-steps takes the kernels' parallel form.

    Parameters
    ----------
    work : int
        Members x samples x sub-steps of the run.

    Returns
    -------
    bool
        numba is installed with more than one thread and the run is large enough
        (:data:`PARALLEL_WORK`).
    """
    return numba_threads() > 1 and work >= PARALLEL_WORK
