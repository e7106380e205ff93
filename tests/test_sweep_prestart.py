"""The sweep command's early worker and its numba-free parent (stabkit/sweep/executors.py, run.py).

The command forks its one local worker before it reads the spec
(:func:`~stabkit.sweep.executors.prestart`), and the parent plans and predicts
without importing numba. Checked in fresh interpreters (this test process has
long imported numba and runs threads): the worker is the one that runs the
grid, its results are the in-process run's, a run that needs another pool
drops it (and can fork again), the command's errors leave no process behind,
and numba's thread count read without numba is numba's own.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux" or (os.cpu_count() or 1) < 2,
                                reason="fork and a second core")

_USES_SPARE = r"""
import json, sys
from stabkit.sweep import executors as X
assert "numba" not in sys.modules
assert X.prestart() and not X.prestart()  # one spare at most
pid = next(iter(X._SPARE[0]._processes))
from stabkit.spec import load_default
from stabkit.sweep import run_sweep
import stabkit.sweep.run as R
seen = []
real = X.run_local
def spy(fn, tasks, duration, n_workers, *a, **k):
    seen.append((n_workers, len(X._SPARE)))
    it, stop = real(fn, tasks, duration, n_workers, *a, **k)
    seen.append(len(X._SPARE))
    return it, stop
X.run_local = spy
params = sys.argv[1:]
# the batches path (one setup, a grid large enough for the parallel form) takes the spare
res = run_sweep(load_default(), "virtual-wall", params, duration=0.5)
print(json.dumps({"seen": seen, "numba_in_parent": "numba" in sys.modules, "spare_pid": pid,
                  "workers": res.n_workers, "executor": res.executor,
                  "points": {k: [str(x) for x in v.tolist()] for k, v in res.points.items()}}))
"""

_IN_PROCESS = r"""
import json, sys
from stabkit.spec import load_default
from stabkit.sweep import run_sweep
res = run_sweep(load_default(), "virtual-wall", sys.argv[1:], duration=0.5, n_workers=1)
print(json.dumps({k: [str(x) for x in v.tolist()] for k, v in res.points.items()}))
"""

_GRID = ["K=0:100:100", "B=-0.01:0.05:100"]  # 10^4 points x 2500 samples: the kernels' parallel form


def _py(code, *args):
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_the_prestarted_worker_runs_the_grid_with_the_in_process_results():
    got = _py(_USES_SPARE, *_GRID)
    assert got["seen"] == [[1, 1], 0]  # a one-worker run, which took the spare
    assert not got["numba_in_parent"]  # the parent planned and predicted without numba
    ref = _py(_IN_PROCESS, *_GRID)
    assert set(ref) == set(got["points"]) and all(ref[k] == got["points"][k] for k in ref)


_DROPS = r"""
import sys, threading
from stabkit.sweep import executors as X
assert X.prestart()
proc = next(iter(X._SPARE[0]._processes.values()))
X.keep_spare(1)
kept = len(X._SPARE)
X.keep_spare(2)  # a pool of two single-threaded workers: the spare goes
print(kept, len(X._SPARE), proc.is_alive(), threading.active_count(), X.start_method())
"""


def test_a_run_that_needs_another_pool_drops_the_spare_and_can_fork_again():
    out = subprocess.run([sys.executable, "-c", _DROPS], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["1", "0", "False", "1", "fork"]


def test_a_refused_command_leaves_no_worker_behind():
    """A bad --param is refused after the worker was forked: exit 2, one line, the worker gone."""
    code = ("import subprocess, sys\n"
            "p = subprocess.run([sys.executable, '-m', 'stabkit', 'sweep', '--param', 'K=1:2:zero'],"
            " capture_output=True, text=True)\n"
            "print(p.returncode, len(p.stderr.strip().splitlines()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["2", "1"]
    # a forked worker keeps its parent's command line: none may be left running
    left = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert "K=1:2:zero" not in left, left


def test_numbas_thread_count_is_read_without_numba():
    code = ("import sys\nfrom stabkit.simulation.parallel_form import numba_threads\n"
            "n = numba_threads()\nassert 'numba' not in sys.modules\nimport numba\n"
            "print(n, numba.config.NUMBA_NUM_THREADS, numba_threads())\n")
    for env in ({}, {"NUMBA_NUM_THREADS": "1"}, {"NUMBA_NUM_THREADS": "2"}):
        e = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"} | env
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, check=True)
        a, b, c = out.stdout.split()
        assert a == b == c, (env, out.stdout)


_ONE_CHUNK = r"""
import json, sys
from stabkit.sweep import executors as X
assert X.prestart()
from stabkit.spec import load_default
from stabkit.sweep import run_sweep
res = run_sweep(load_default(), "virtual-wall", sys.argv[1:], duration=0.2)
print(json.dumps({"spare_left": X.has_spare(), "executor": res.executor, "workers": res.n_workers,
                  "points": {k: [str(x) for x in v.tolist()] for k, v in res.points.items()}}))
"""


def test_a_grid_of_one_chunk_runs_on_the_warm_worker_with_the_in_process_results():
    """Small grids (one chunk: in-process before) go to the command's warm worker, beside the predictions."""
    grid = ["K=0:100:12", "B=-0.01:0.05:12"]
    got = _py(_ONE_CHUNK, *grid)
    assert (got["spare_left"], got["executor"], got["workers"]) == (False, "local", 1)
    ref = _py(_IN_PROCESS.replace("duration=0.5", "duration=0.2"), *grid)
    assert set(ref) == set(got["points"]) and all(ref[k] == got["points"][k] for k in ref)
