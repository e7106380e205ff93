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

import contextlib
import gc
import multiprocessing
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

__all__ = ["start", "finish", "spare_cpu", "preload", "Forked", "fork_call", "can_fork", "SharedTasks",
           "share_tasks", "SharedBudget", "fewer_collections"]

#: allocations between two collections of the cyclic garbage collector's youngest generation in a report
GC_THRESHOLD = 10_000
#: seconds the report waits for the child before it compiles the kernel itself
WAIT = 600.0
#: seconds :meth:`Forked.result` waits for a forked computation before the caller does it itself
FORK_WAIT = 120.0

_CHILD = "from stabkit.validation.warmup import _compile_general; _compile_general()"


@contextlib.contextmanager
def fewer_collections(threshold: int = GC_THRESHOLD) -> Iterator[None]:
    """Run a block with the cyclic garbage collector's youngest generation collected less often.

    Python collects after 700 net allocations by default; a report allocates
    millions of objects (matplotlib's artists, sympy's expressions, the
    verdicts), nearly all freed by reference counting, and its collections
    took about 8 % of its CPU time (0.7 s of 9 s, ``gc.callbacks``), 0.26 s
    at 10 000 with the same peak memory. The old thresholds come back after
    the block.

    Parameters
    ----------
    threshold : int
        The youngest generation's threshold inside the block (never lowered).

    Returns
    -------
    contextlib.AbstractContextManager
        The block's context (``with fewer_collections(): ...``).
    """
    old = gc.get_threshold()
    gc.set_threshold(max(old[0], threshold), *old[1:])
    try:
        yield
    finally:
        gc.set_threshold(*old)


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
    """Whether a CPU is free for a helper process beside this one.

    Measured where the kernel tells (Linux ``/proc/stat``): the CPUs idle
    since the previous call (or this module's import), plus the CPU this
    process and its finished children used meanwhile (their own work does
    not count against them), must exceed this process's one CPU by
    :data:`SPARE_MIN`. Elsewhere: the load average below the CPUs minus one.
    On a 2-core machine at load 7 the warm-up child made the cold report
    17 % slower, competing with this process; a 1-minute load average also
    counts this process's own previous report, which an idle-time sample
    over the last second does not.

    Returns
    -------
    bool
    """
    free = _free_cpus()
    if free is not None:
        return free - 1.0 >= SPARE_MIN
    try:
        return os.getloadavg()[0] < (os.cpu_count() or 1) - 1
    except OSError:  # no load average on this platform
        return (os.cpu_count() or 1) > 1


#: CPUs beyond this process's own that :func:`spare_cpu` asks to be free
SPARE_MIN = 0.5
#: shortest window [s] of a new :func:`_free_cpus` measurement (a shorter one repeats the last)
WINDOW_MIN = 0.2
#: longest window [s]: an older sample is stale (a notebook), a new WINDOW_MIN one is taken
WINDOW_MAX = 30.0


def _sample() -> tuple[float, float, float] | None:
    """(time [s], idle CPU-seconds of the machine, CPU-seconds of this process and its reaped children)."""
    try:
        with open("/proc/stat", "rb") as f:
            fields = f.readline().split()  # cpu user nice system idle iowait ... (proc(5)), in clock ticks
        idle = (int(fields[4]) + int(fields[5])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
    t = os.times()
    return time.monotonic(), idle, t.user + t.system + t.children_user + t.children_system


_last: list[Any] = [_sample(), None]  # the previous sample, and the value measured from it


def _free_cpus() -> float | None:
    """CPUs idle or used by this process tree, on average over the last window; None where not measurable."""
    now = _sample()
    before, value = _last
    if now is None or before is None:
        return None
    dt = now[0] - before[0]
    if dt < WINDOW_MIN and value is not None:
        return value
    if dt < WINDOW_MIN or dt > WINDOW_MAX:
        if dt > WINDOW_MAX:
            before = now
        time.sleep(WINDOW_MIN - (dt if dt < WINDOW_MIN else 0.0))
        now = _sample()
        if now is None:
            return None
        dt = now[0] - before[0]
    value = ((now[1] - before[1]) + (now[2] - before[2])) / dt
    _last[:] = [now, value]
    return value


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


def preload() -> None:
    """Load (or compile) the general kernel and the wall kernel's recording form here, before a fork.

    Both processes of a shared validation (:func:`share_tasks`) run both
    kernels; loaded once before the fork, the child inherits them instead of
    loading them again (a warm report: 9.5-11.6 s of CPU instead of
    10.8-12.9 s, three alternated pairs, the wall time no longer). An
    optimisation only: a failure is left to the runs that need the kernels.
    """
    try:
        from ..simulation import kernel_numba as KN

        if KN.HAVE_NUMBA:
            _compile_general()
    except Exception:  # noqa: BLE001 - the validation loads (or compiles) the kernel itself
        pass
    _compile_wall()


# --------------------------------------------------------------------------- forked computations
class Forked:
    """A function running in a forked child of this process (see :func:`fork_call`).

    Parameters
    ----------
    proc : multiprocessing.Process
        The started child.
    conn : multiprocessing.connection.Connection
        The reading end of the pipe it sends its value through.
    """

    def __init__(self, proc: Any, conn: Any) -> None:
        self._proc, self._conn = proc, conn

    def result(self, patient: bool = False) -> tuple[bool, Any]:
        """Wait (at most :data:`FORK_WAIT` s) for the child's value, then end the child.

        Parameters
        ----------
        patient : bool
            Wait on past :data:`FORK_WAIT` s while the child keeps using CPU time (a long
            computation, not a hang; where that cannot be told, not past it).

        Returns
        -------
        (bool, object)
            ``(True, value)``, or ``(False, None)`` when the child raised, died or took too long
            (the caller then computes the value itself).
        """
        ok, value = False, None
        try:
            if self._ready(patient):
                status, value = self._conn.recv()
                ok = status == "ok"
        except (EOFError, OSError):  # the child died before it sent anything
            ok = False
        finally:
            self._conn.close()
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        return ok, (value if ok else None)


    def _ready(self, patient: bool) -> bool:
        """Whether the child's value arrived within :data:`FORK_WAIT` s (or, ``patient``, while it computes)."""
        cpu = _cpu_seconds(self._proc.pid)
        while not self._conn.poll(FORK_WAIT):
            now = _cpu_seconds(self._proc.pid)
            if not patient or now is None or cpu is None or now <= cpu:
                return False
            cpu = now
        return True


def _cpu_seconds(pid: int | None) -> float | None:
    """User + system CPU time of process ``pid`` [clock ticks], None where /proc cannot tell."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()
        return float(int(fields[11]) + int(fields[12]))  # utime, stime (proc(5), counted after the name)
    except (OSError, ValueError, IndexError):
        return None


def _forked_main(conn: Any, fn: Callable[[], Any]) -> None:
    """The child's work: ``fn()``, sent through ``conn`` (or the error's text)."""
    try:
        conn.send(("ok", fn()))
    except BaseException as exc:  # noqa: BLE001 - any failure: the parent computes it itself
        conn.send(("error", repr(exc)))
    finally:
        conn.close()


def _fork_safe() -> bool:
    """Whether this process runs no thread a forked child could inherit a held lock from.

    A child has only the forking thread; a lock another thread held at the
    fork stays held in it (``sweep.executors.start_method`` avoids fork for
    the same reason). Allowed: tqdm's monitor thread (the CLI's progress bar),
    which holds tqdm's lock for microseconds every 10 s; a fork in that
    instant would block a child that creates a (silent) bar, and
    :meth:`Forked.result` would give up after :data:`FORK_WAIT` s, the caller
    computing the value itself. Not allowed: any other thread, numba's
    launched thread pool, and a Jupyter kernel or any process running ZeroMQ
    (its I/O threads are not Python threads, so ``threading`` does not see
    them: in a kernel a forked child hung until :data:`FORK_WAIT`, a 300 s
    notebook cell instead of 9 s).
    """
    import threading

    if any(name in sys.modules for name in _FOREIGN_THREADS):
        return False
    main = threading.current_thread()
    if any(t is not main and type(t).__name__ != "TMonitor" for t in threading.enumerate()):
        return False
    return not _numba_pool_launched()


#: modules whose presence means threads ``threading`` cannot see (a Jupyter kernel's ZeroMQ I/O)
_FOREIGN_THREADS = ("ipykernel", "zmq")


def _numba_pool_launched() -> bool:
    """Whether numba's parallel thread pool runs in this process (it is not fork-safe)."""
    nb = sys.modules.get("numba")
    if nb is None:
        return False
    try:
        nb.threading_layer()  # raises ValueError until the pool is launched
    except (ValueError, AttributeError):
        return False
    return True


def can_fork() -> bool:
    """Whether a forked helper can save time here: not turned off, ``fork`` available, safe, a CPU idle.

    ``STABKIT_NO_FORK`` set means never.

    Returns
    -------
    bool
    """
    return not (os.environ.get("STABKIT_NO_FORK") or "fork" not in multiprocessing.get_all_start_methods()
                or multiprocessing.current_process().daemon  # a pool's worker: it may have no children
                or not _fork_safe() or not spare_cpu())


def fork_call(fn: Callable[[], Any]) -> Forked | None:
    """Start ``fn()`` in a forked child when that can save time: a CPU idle and fork available.

    The child is a fork: it sees this process's data as it is (nothing is
    pickled on the way in) and sends ``fn()``'s value back pickled. It must
    not need what this process computes meanwhile. ``STABKIT_NO_FORK`` set
    means never.

    Parameters
    ----------
    fn : callable
        No arguments; its value must pickle.

    Returns
    -------
    Forked or None
        None: not started (compute ``fn()`` here).
    """
    if not can_fork():
        return None
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_forked_main, args=(send, fn), daemon=True)
    try:
        proc.start()
    except OSError:  # no fork (process limit, memory)
        recv.close()
        send.close()
        return None
    send.close()  # the child holds the only writing end: its exit ends the pipe
    return Forked(proc, recv)


# --------------------------------------------------------------------------- tasks shared with a forked child
class SharedBudget:
    """A number this process and its forked children draw from, used as ``budget[0] -= work``.

    Stands in for the one-element list of :data:`stabkit.simulation.setup.WORK_BUDGET`: a read
    then a write of index 0 charges the difference to the shared value under its lock, so that
    two processes charging at once lose no charge.

    Parameters
    ----------
    value : float
        The amount at the start.
    """

    def __init__(self, value: float) -> None:
        self._value = multiprocessing.get_context("fork").Value("d", value)
        self._read = value

    def __getitem__(self, index: int) -> float:
        if index != 0:
            raise IndexError(index)
        self._read = self._value.value
        return self._read

    def __setitem__(self, index: int, value: float) -> None:
        if index != 0:
            raise IndexError(index)
        with self._value.get_lock():
            self._value.value += value - self._read
            self._read = self._value.value


class SharedTasks:
    """Tasks ``0 .. n-1`` claimed in order by this process and one forked child (see :func:`share_tasks`).

    Parameters
    ----------
    counter : multiprocessing.Value
        The next unclaimed index, shared with the child.
    n : int
        Number of tasks.
    job : Forked
        The child; its value is ``(first, done)`` (:func:`_share_main`).
    """

    def __init__(self, counter: Any, n: int, job: Forked) -> None:
        self._counter, self._n, self._job = counter, n, job

    def claim(self) -> int | None:
        """The next unclaimed task for this process.

        Returns
        -------
        int or None
            Its index; None when every task is claimed.
        """
        return _claim(self._counter, self._n)

    def result(self) -> tuple[tuple[bool, Any], dict[int, Any]]:
        """Wait for the child (:meth:`Forked.result`): what it returned.

        Returns
        -------
        ((bool, object), dict)
            ``(True, first())`` or ``(False, None)`` when ``first`` failed in the child (or there was
            none), and the values of the tasks the child finished, by index. A task the child
            claimed and did not finish (it raised, the child died or hung) is missing: the caller
            runs it itself.
        """
        ok, value = self._job.result(patient=True)
        if not ok:
            return (False, None), {}
        return value

    def stop(self) -> None:
        """End the child now (this process failed: its work is not needed)."""
        self._job._proc.kill()
        self._job._conn.close()
        self._job._proc.join()


def _claim(counter: Any, n: int) -> int | None:
    with counter.get_lock():
        i = counter.value
        if i >= n:
            return None
        counter.value = i + 1
    return i


def _share_main(counter: Any, n: int, task: Callable[[int], Any],
                first: Callable[[], Any] | None) -> tuple[tuple[bool, Any], dict[int, Any]]:
    """The child's work: ``first()``, then tasks claimed in order until none is left or one raises."""
    head: tuple[bool, Any] = (False, None)
    if first is not None:
        try:
            head = (True, first())
        except Exception:  # noqa: BLE001 - the parent computes it itself
            head = (False, None)
    done: dict[int, Any] = {}
    while (i := _claim(counter, n)) is not None:
        try:
            done[i] = task(i)
        except Exception:  # noqa: BLE001 - the parent runs it again, and raises if it raises there
            break
    return head, done  # sent at the end: a large value sent earlier would block the child on the pipe


def share_tasks(n: int, task: Callable[[int], Any], first: Callable[[], Any] | None = None) -> SharedTasks | None:
    """Run tasks ``0 .. n-1`` in this process and in a forked child, each claiming the next one.

    The child first computes ``first()`` (if given), then claims tasks in
    index order, as this process does through :meth:`SharedTasks.claim`;
    each task runs once, in whichever process claimed it. The tasks must be
    independent of each other's side effects in the other process (each
    process keeps its own); their values must pickle. Started only when
    :func:`can_fork`.

    Parameters
    ----------
    n : int
        Number of tasks.
    task : callable
        ``task(i)`` in the child; its value comes back in :meth:`SharedTasks.result`.
    first : callable, optional
        The child's work before its first task.

    Returns
    -------
    SharedTasks or None
        None: no child (run every task here).
    """
    if n == 0 and first is None or not can_fork():
        return None
    counter = multiprocessing.get_context("fork").Value("i", 0)
    job = fork_call(lambda: _share_main(counter, n, task, first))
    return SharedTasks(counter, n, job) if job is not None else None
