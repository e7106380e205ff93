"""stabkit.cli: the ``stabkit`` command (:mod:`stabkit.cli.main`).

One BLAS thread. Every matrix the commands factorise is small (companion
matrices of a sampled loop, the ZOH of a few states, 2 x 2 eigenproblems by the
thousand), where a threaded BLAS only spins: on a 2-core machine OpenBLAS's
threads took about 0.9 s of CPU of a 2.2 s ``stabkit sweep`` (on the core its
worker needs) and 3.5 s of a ``stabkit report``, for no speed-up. The command
asks for one thread before numpy is imported (OpenBLAS and MKL read these at
load); a value set in the environment is kept. numba's threads are not BLAS
threads and stay as they are. Library use (``import stabkit``) changes nothing.
"""
import os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
del _var
