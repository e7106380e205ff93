"""A local sweep's worker with one thread runs the kernels' serial form (stabkit/sweep/executors.py).

Checked in a fresh process that imported numba first, as a forked worker
has: after the pool initializer numba is configured for one thread, has
launched no thread pool, the simulator picks the serial form for a run
large enough for the parallel one, and the run's summaries are those of
the parallel form bit for bit.
"""
from __future__ import annotations

import os
import subprocess
import sys

_CHILD = r"""
import numpy as np, numba
from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import engine_numba, parallel_form, simulate
from stabkit.sweep import executors

parallel_form.PARALLEL_WORK = 1000  # a small run counts as large
K = np.linspace(0.0, 100.0, 8)
def run():
    r = simulate(Device(J=1e-4, b=2.5e-3, T=2e-4), Motor(0.302), None, Encoder(2000), NoOperator(theta0=0.01),
                 SpringDamperWall(K=1.0), MotorOnly(), 0.2, batch={"K": K}, keep_series=False, events=False)
    return np.concatenate([np.ravel(r.tail_ptp), np.ravel(r.stable).astype(float)])
forms = []
real = engine_numba._use_threads
engine_numba._use_threads = lambda s: forms.append(real(s)) or forms[-1]
import sys
if sys.argv[1] == "worker":
    executors._init_worker(1)
got = run()
try:
    numba.threading_layer()
    launched = True
except ValueError:
    launched = False
print(numba.config.NUMBA_NUM_THREADS, launched, forms[-1], got.tobytes().hex())
"""


def _child(role):
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    return subprocess.run([sys.executable, "-c", _CHILD, role], capture_output=True, text=True, check=True,
                          env=env).stdout.split()


def test_one_thread_worker_runs_the_serial_form_with_the_same_results():
    threads, launched, parallel_form, summaries = _child("worker")
    assert (threads, launched, parallel_form) == ("1", "False", "False")
    ref = _child("parent")
    assert ref[2] == "True" and ref[3] == summaries  # the parallel form, the same bits
