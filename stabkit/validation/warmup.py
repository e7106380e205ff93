"""Compile the general simulation kernel in a second process while the report computes its analyses.

On a fresh install numba compiles two kernels before the first report: the
linear-wall kernel (for the (K, B) map) and the general one (for the
validation), most of the cold report's time and all in one thread. When the
general kernel is not in numba's cache yet, :func:`start` launches a child
``python`` that compiles it (one tiny run) into the same cache; the report goes
on with the analyses and the wall kernel, and :func:`finish` waits for the
child just before the validation, whose first run then loads the kernel from
the cache. While it waits for a child that is still compiling, this process
compiles the linear-wall kernel's recording form (the (K, B) map runs its
summaries-only form; the validation's wall runs record series, a kernel of
their own, about 4 s to compile), which the validation would otherwise compile
after the wait. Anything unusual (numba missing, the cache already warm, no idle
CPU, the child failing or too slow) just leaves the compilation to this
process, as before.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

__all__ = ["start", "finish", "spare_cpu"]

#: seconds the report waits for the child before it compiles the kernel itself
WAIT = 600.0

_CHILD = "from stabkit.validation.warmup import _compile_general; _compile_general()"


def _general_cached() -> bool:
    """Whether numba's cache holds the general kernel's serial form (True when that cannot be told)."""
    try:
        from ..simulation import kernel_numba as KN

        if not KN.HAVE_NUMBA or KN.numba.config.DISABLE_JIT:
            return True
        return bool(KN._kernel.dispatcher(False)._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - numba internals moved: no child, compile here as before
        return True


def spare_cpu() -> bool:
    """Whether a CPU is free for a helper process: load average below the CPUs minus one.

    Measured: on a 2-core machine at load 7 the warm-up child made the cold
    report 17 % slower, competing with this process.

    Returns
    -------
    bool
    """
    try:
        return os.getloadavg()[0] < (os.cpu_count() or 1) - 1
    except OSError:  # no load average on this platform
        return (os.cpu_count() or 1) > 1


def start() -> Any:
    """Launch the child compiling the general kernel if it is not cached yet.

    Returns
    -------
    subprocess.Popen or None
        The child, to pass to :func:`finish`; None when there is nothing to do.
    """
    if os.environ.get("STABKIT_NO_WARMUP") or not spare_cpu() or _general_cached():
        return None
    root = str(Path(__file__).resolve().parents[2])  # the directory holding this stabkit package
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    try:
        return subprocess.Popen([sys.executable, "-c", _CHILD], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def finish(child: Any) -> None:
    """Wait (at most :data:`WAIT` s) for the child of :func:`start`, or stop it.

    Parameters
    ----------
    child : subprocess.Popen or None
    """
    if child is None:
        return
    if child.poll() is None:  # still compiling: use the wait for the kernel the validation needs next
        _compile_wall()
    try:
        child.wait(timeout=WAIT)
    except subprocess.TimeoutExpired:
        child.kill()  # numba writes its cache files by rename: a killed child leaves none half-written
        child.wait()


def _compile_general() -> None:
    """One tiny run on the general kernel (a brake makes it so), compiling it into numba's cache."""
    from ..models.actuators import Brake, Device, Motor
    from ..simulation import simulate

    simulate(Device(J=1e-4, b=1e-3, T=1e-3), Motor(tau_max=1.0), Brake(tau_max=1.0), duration=0.005,
             engine="numba")


def _compile_wall() -> None:
    """One tiny recorded run of a spring on the motor alone: the wall kernel's recording form, cached.

    Any failure is left to the validation, which runs (and compiles) the same kernel itself.
    """
    try:
        from ..models.actuators import Device, Motor
        from ..models.controllers import MotorOnly
        from ..models.environment import SpringDamperWall
        from ..simulation import simulate

        simulate(Device(J=1e-4, b=1e-3, T=1e-3), Motor(tau_max=1.0), None, None, None, SpringDamperWall(K=1.0),
                 MotorOnly(), duration=0.005, engine="numba")
    except Exception:  # noqa: BLE001 - an optimisation only
        pass
