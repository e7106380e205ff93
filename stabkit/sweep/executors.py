"""Where a sweep's chunks run: in this process, on a local process pool, or on a dask cluster.

Each executor takes the chunk function (``fn(setup_or_blob, points, duration,
options) -> dict``, :func:`stabkit.sweep.run.run_chunk`), submits every chunk
at once and returns ``(results, stop)``: an iterator of ``(chunk index,
summaries)`` in completion order and ``stop(abort=False)``, which shuts the
executor down (``abort``: at once, terminating running chunks).
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import time
from typing import Iterable

from ..errors import InputError, SimulationError

__all__ = ["connect", "start_method", "progress_bar", "run_in_process", "run_local", "run_dask", "prestart",
           "has_spare", "keep_spare"]

_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx|inproc)://)?(?:\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(\d{1,5})$")


def _raise_chunk_error(out: dict) -> None:
    if "__error__" in out:
        raise SimulationError(f"a sweep chunk failed: {out['__error__']}")


# ---------------------------------------------------------------------------
# executors
# ---------------------------------------------------------------------------
def progress_bar(total: int, progress: bool, desc: str):
    """Progress bar on stderr (off when stderr is not a terminal), without tqdm's monitor thread.

    The monitor thread would outlive the bar, and a process with a thread
    must not fork (:func:`start_method`).
    """
    from tqdm import tqdm

    class _Bar(tqdm):
        monitor_interval = 0

    return _Bar(total=total, unit="pt", desc=desc, file=sys.stderr, disable=None if progress else True,
                leave=False, dynamic_ncols=True)


def _size(pts) -> int:
    """Points of a chunk (the length of its first column), or of a list of chunks run as one task."""
    if isinstance(pts, (list, tuple)):
        return sum(_size(p) for p in pts)
    return len(next(iter(pts.values())))


def run_in_process(fn, tasks, duration, bar, options):
    """Chunks one after the other in this process (lazily: nothing runs before the first ``next``).

    ``tasks``: one ``(setup, points)`` per chunk, as for :func:`run_local`.
    """
    def drain() -> Iterable[tuple[int, dict]]:
        for i, (setup, pts) in enumerate(tasks):
            out = fn(setup, pts, duration, options)
            _raise_chunk_error(out)
            bar.update(_size(pts))
            yield i, out

    return drain(), lambda abort=False: None


def _threads_running() -> bool:
    import threading

    if threading.active_count() > 1:
        return True
    nb = sys.modules.get("numba")
    if nb is not None:  # numba's parallel thread pool, once launched, is not fork-safe
        try:
            nb.threading_layer()
            return True
        except (ValueError, AttributeError):
            pass
    return False


def start_method() -> str:
    """``fork`` while this process runs no other thread (fast, no re-import of ``__main__``), else ``forkserver``.

    Forking a multi-threaded process (a dask Client, numba's thread pool)
    can deadlock the child; ``forkserver`` is safe but, like ``spawn``,
    re-imports a script's main module: guard it with
    ``if __name__ == "__main__":``.
    """
    import multiprocessing as mp

    if not _threads_running() and "fork" in mp.get_all_start_methods():
        return "fork"
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def _init_worker(threads: int) -> None:
    """Pool initializer: cores / processes threads for numba's parallel kernel (no oversubscription);
    on Linux the worker also gets SIGTERM when the parent dies (kill -9 included), so none is orphaned."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked worker must die on SIGTERM, not unwind like the CLI
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except Exception:  # pragma: no cover - no libc prctl: only the orphan protection is lost
            pass
    _set_threads(threads)


def _set_threads(threads: int) -> None:
    """numba's threads in this worker: ``threads`` (its import reads the environment; later, set_num_threads)."""
    if "numba" not in sys.modules:
        # numba reads this at import; once imported (a forked or preloaded worker), changing it makes
        # numba's next compile (a cold cache) fail with "Cannot set NUMBA_NUM_THREADS ... once the threads
        # have been launched": set_num_threads below is enough then
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    elif threads == 1 and _single_threaded_numba():
        return
    try:
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    except Exception:  # numba absent or its pool already sized: harmless
        pass


def _single_threaded_numba() -> bool:
    """One thread per worker, numba imported (inherited by fork) but its thread pool not launched: say so
    to numba (environment and config, as if read at import) and launch no pool.

    The simulator then runs the kernels' serial form (:func:`stabkit.simulation._jit.parallel`; the
    same results to the bit), as a worker that imported numba itself does, instead of the parallel
    form on a pool of one thread, which is slower per sample. False (nothing changed) once the pool
    runs.
    """
    import numba

    try:
        numba.threading_layer()
        return False  # launched: its size is fixed, set_num_threads sizes it
    except ValueError:
        pass
    before = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"  # numba's compiler re-reads its environment (config.reload_config)
    numba.config.reload_config()
    if numba.config.NUMBA_NUM_THREADS == 1:
        return True
    if before is None:  # pragma: no cover - a numba that keeps its first value: leave it as it was
        os.environ.pop("NUMBA_NUM_THREADS")
    else:  # pragma: no cover
        os.environ["NUMBA_NUM_THREADS"] = before
    numba.config.reload_config()
    return False


#: the one-worker pool forked by :func:`prestart`, until a run takes it (:func:`run_local`) or drops it
_SPARE: list = []


def prestart() -> bool:
    """Fork one local worker now, ahead of the sweep, and let it warm up while this process plans.

    The sweep command calls this first, before it reads the spec and imports the
    sweep's machinery: the worker imports them and starts numba (its typing
    registries and first cache load, about 0.5 s of CPU) on the second core while
    this process does the same work on the first, instead of after the plan. A
    run that needs one worker (a grid of one setup on a thread per core,
    :func:`stabkit.sweep.run._batches`) takes it; any other run drops it first
    (:func:`keep_spare`). Only where ``fork`` is available and this process runs
    no thread yet (:func:`start_method`); the pool's manager thread starts here,
    after the fork. Returns whether the worker was forked.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    if _SPARE or (os.cpu_count() or 1) < 2 or start_method() != "fork":
        return False
    ex = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork"), initializer=_init_worker,
                             initargs=(os.cpu_count() or 1,))
    ex.submit(_warm_worker)  # forks the worker now (fork launches a pool's processes at its first submit)
    _SPARE.append(ex)
    return True


def has_spare() -> bool:
    """Is a :func:`prestart` worker waiting for a run?"""
    return bool(_SPARE)


def keep_spare(n_workers: int) -> None:
    """Drop the :func:`prestart` worker unless the coming run uses a pool of ``n_workers`` = 1 (0: no pool).

    Called before a run picks its start method: the dropped pool's worker is
    terminated and its manager thread ends, so the process can fork again.
    """
    if n_workers != 1:
        drop_spare()


def drop_spare() -> None:
    """Terminate an unused :func:`prestart` worker at once (the command is over, or failed)."""
    while _SPARE:
        ex = _SPARE.pop()
        procs = list((getattr(ex, "_processes", None) or {}).values())
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(timeout=10)
        ex.shutdown(wait=True, cancel_futures=True)  # the manager thread sees the dead worker and ends


def _warm_worker() -> None:
    """Import the sweep's machinery and start numba (a tiny cached function), for :func:`prestart`."""
    import stabkit.sweep.run  # noqa: F401  (the chunks' own imports, done ahead)
    from stabkit.simulation._jit import HAVE_NUMBA, clip

    if HAVE_NUMBA:
        clip(0.0, 0.0, 1.0)


def _in_threads(threads: int, fn, *args):
    """``fn(*args)`` on ``threads`` numba threads (a :func:`prestart` worker was sized before its run)."""
    _set_threads(threads)
    return fn(*args)


def run_local(fn, tasks, duration, n_workers, bar, method, options, threads=None):
    """Submit every chunk to a process pool now; return (results in completion order, stop).

    ``tasks``: one ``(setup blob, points)`` per chunk; ``fn(blob, points, duration, options)``
    runs on a worker. ``threads``: numba threads per worker (default: the cores shared out).
    A one-worker run takes the :func:`prestart` worker when there is one.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    threads = max(1, (os.cpu_count() or 1) // n_workers) if threads is None else threads
    if _SPARE and n_workers == 1:
        ex = _SPARE.pop()
        submit = lambda blob, pts: ex.submit(_in_threads, threads, fn, blob, pts, duration, options)  # noqa: E731
    else:
        ctx = mp.get_context(method)
        if method == "forkserver":
            ctx.set_forkserver_preload(["stabkit.sweep.run"])
        ex = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker,
                                 initargs=(threads,))
        submit = lambda blob, pts: ex.submit(fn, blob, pts, duration, options)  # noqa: E731

    def stop(abort: bool = False) -> None:
        """Shut the pool down; ``abort`` (an error, Ctrl-C): terminate the running chunks, do not wait.

        A worker killed while it writes a result leaves a partial message in the
        result pipe, on which the pool's manager thread would block forever (and
        with it the interpreter's exit): if the thread does not finish by
        itself, the pipe is fed filler bytes until its read completes (the
        message then fails to unpickle, and the thread ends as for a broken
        pool). (Private attributes of CPython's ``ProcessPoolExecutor``,
        3.9-3.13; absent ones are skipped.)
        """
        if not abort:
            ex.shutdown(wait=True, cancel_futures=True)
            return
        procs = list((getattr(ex, "_processes", None) or {}).values())
        manager = getattr(ex, "_executor_manager_thread", None)
        results = getattr(ex, "_result_queue", None)  # shutdown() drops these references
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(timeout=10)
        if manager is not None and manager.is_alive():
            manager.join(timeout=2)
            writer = getattr(results, "_writer", None)
            if manager.is_alive() and writer is not None:
                _unblock_reader(writer, manager)

    try:
        futs = {submit(blob, pts): i for i, (blob, pts) in enumerate(tasks)}
    except BaseException:
        stop(abort=True)
        raise

    def drain() -> Iterable[tuple[int, dict]]:
        from concurrent.futures.process import BrokenProcessPool

        for f in as_completed(futs):
            try:
                out = f.result()
            except BrokenProcessPool:
                raise SimulationError("a sweep worker process died (out of memory, or killed); no result for its "
                                      "chunk") from None
            _raise_chunk_error(out)
            bar.update(_size(tasks[futs[f]][1]))
            yield futs[f], out

    return drain(), stop


def _unblock_reader(writer, thread, limit: float = 10.0) -> None:
    """Write zeros into a pipe (non-blocking) until ``thread``, blocked reading it, ends or ``limit`` s pass."""
    try:
        fd = writer.fileno()
        os.set_blocking(fd, False)
    except (OSError, ValueError):
        return
    import select

    filler = bytes(1 << 16)
    deadline = time.monotonic() + limit
    while thread.is_alive() and time.monotonic() < deadline:
        try:
            os.write(fd, filler)
        except BlockingIOError:
            select.select([], [fd], [], 0.05)  # until the reader has taken some
        except OSError:
            return
    thread.join(timeout=1.0)


def connect(address: str, timeout: float):
    m = _ADDRESS.match(address.strip()) if isinstance(address, str) else None
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise InputError("scheduler", f"expected an address like tcp://HOST:PORT (IPv6: tcp://[::1]:PORT; "
                         f"PORT 1..65535), got {address!r}")
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        raise InputError("scheduler", "needs dask.distributed (pip install 'dask[distributed]')") from None
    address = address.strip()
    t0 = time.monotonic()
    _probe_scheduler(address, timeout)
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as exc:  # OSError / TimeoutError / CommClosedError, by transport
        raise InputError("scheduler", f"cannot reach the dask scheduler at {address} within {timeout:g} s "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    try:
        client.wait_for_workers(1, timeout=max(timeout - (time.monotonic() - t0), 1.0))
    except BaseException:
        client.close()
        raise InputError("scheduler", f"the dask scheduler at {address} has no workers") from None
    return client


def _probe_scheduler(address: str, timeout: float) -> None:
    """One dask handshake with a hard deadline (the Client's own timeout does not cover every peer).

    Something that accepts the connection but does not speak dask's protocol
    (the dashboard's HTTP port 8787 instead of 8786, any other server) would
    otherwise keep ``Client()`` waiting with no limit.
    """
    import asyncio

    from distributed.comm import connect

    async def handshake() -> None:
        comm = await connect(address, timeout=timeout)
        await comm.close()

    failure: list = []

    def attempt() -> None:  # own thread and event loop: the caller may be inside one (Jupyter)
        try:
            asyncio.run(asyncio.wait_for(handshake(), timeout))
        except BaseException as exc:  # TimeoutError, OSError, garbage read as a frame length (MemoryError), ...
            failure.append(exc)

    import threading

    th = threading.Thread(target=attempt, name="stabkit-scheduler-probe", daemon=True)
    th.start()
    th.join(timeout + 2.0)
    if th.is_alive():
        failure.append(TimeoutError())
    try:
        if failure:
            raise failure[0]
    except Exception as exc:
        if isinstance(exc, (asyncio.TimeoutError, TimeoutError)):
            raise InputError("scheduler", f"no dask scheduler answered at {address} within {timeout:g} s; is it "
                             "the scheduler's port (8786 by default, not the dashboard's 8787)?") from None
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise InputError("scheduler", f"cannot reach the dask scheduler at {address} within {timeout:g} s "
                         f"({type(exc).__name__}: {first})") from None


def _mute_dask() -> list[tuple[logging.Logger, int]]:
    """Set dask's loggers above CRITICAL; return each with its level before."""
    # every distributed.* logger that exists (dask's logging config gives some their own level,
    # e.g. distributed.batched, so muting the parent alone is not enough), and the usual ones
    names = {n for n in logging.root.manager.loggerDict if n == "distributed" or n.startswith("distributed.")}
    names |= {"distributed", "distributed.client", "distributed.utils", "distributed.comm", "distributed.core",
              "distributed.batched", "tornado.application"}
    logs = [logging.getLogger(n) for n in sorted(names)]
    before = [(g, g.level) for g in logs]
    for g in logs:
        g.setLevel(logging.CRITICAL + 1)
    return before


@contextlib.contextmanager
def _quiet_dask():
    """Mute dask's loggers: a lost connection is reported once by us; dask logs it as dozens of traceback lines."""
    before = _mute_dask()
    try:
        yield
    finally:
        for g, lv in before:
            g.setLevel(lv)


def close_quietly(client, lost: bool = False) -> None:
    """Close a dask client with dask's loggers muted (a lost scheduler's reconnect gives up while it closes).

    ``lost``: the sweep lost its cluster. The client's own threads may then still log the broken
    connection after ``close()`` returns (a traceback on stderr after the one-line error), so dask's
    loggers stay muted in this process.
    """
    before = _mute_dask()
    try:
        client.close(timeout=2) if lost else client.close()
    except Exception:  # the scheduler is gone: nothing to close cleanly
        if lost:
            # a close that timed out leaves the client "closing", and its __del__ at exit closes it again:
            # another timeout and a traceback after our one-line error. Nothing is left to close.
            client.status = "closed"
    if not lost:
        for g, lv in before:
            g.setLevel(lv)


#: default of ``--worker-timeout``: seconds a dask sweep waits with no worker before it gives up
WORKER_TIMEOUT = 300.0
#: seconds between two looks at the cluster while no chunk completes
_POLL = 0.5


def run_dask(fn, client, tasks, duration, bar, options, worker_timeout: float = WORKER_TIMEOUT):
    """Submit every chunk to the cluster now; return (results in completion order, stop).

    ``tasks``: one ``(setup blob, points)`` per chunk, as for :func:`run_local`.

    The results are awaited in short polls, between which the cluster is
    looked at: no worker for ``worker_timeout`` seconds (they all died and
    none came back), or a scheduler that does not answer for as long, ends
    the sweep with one-line errors instead of waiting forever.
    """
    import asyncio  # (dask's client has imported it; the local path need not)

    address = getattr(client.scheduler, "address", "the scheduler")

    def lost(exc: BaseException | None) -> SimulationError:
        why = f" ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})" if exc else ""
        return SimulationError(f"scheduler: lost the dask scheduler at {address} in the middle of the sweep{why}",
                               field="scheduler")

    # dask's loggers stay muted from the first submission until stop(): the scheduler may go at any time,
    # also while this process computes the predictions between the submission and the first result
    before = _mute_dask()
    try:
        futs = [client.submit(fn, blob, pts, duration, options, pure=False) for blob, pts in tasks]
    except Exception as exc:
        raise lost(exc) from None
    index = {f.key: i for i, f in enumerate(futs)}

    def stop(abort: bool = False) -> None:
        if client.status == "running":
            try:
                client.cancel(futs)
            except Exception:  # the scheduler is gone: nothing left to cancel
                pass
        if client.status != "running":  # lost: close now, while its log of the reconnection is muted
            try:
                client.close(timeout=2)
            except Exception:
                pass
        if not abort:  # after an abort the client's threads may still log the broken connection: stay muted
            for g, lv in before:
                g.setLevel(lv)

    def n_workers() -> int:
        return len(client.run_on_scheduler(lambda dask_scheduler: list(dask_scheduler.workers)))

    def drain() -> Iterable[tuple[int, dict]]:
        pending = set(futs)
        quiet_since = time.monotonic()  # last time a worker (and the scheduler) was seen
        while pending:
            done = [f for f in pending if f.done()]  # local state, updated by the client's own thread
            if not done:
                time.sleep(_POLL)
                done = [f for f in pending if f.done()]
            pending.difference_update(done)
            for f in sorted(done, key=lambda f: index[f.key]):
                i = index[f.key]
                try:
                    out = f.result()
                except Exception as exc:
                    if f.status == "cancelled" or client.status != "running" or isinstance(exc, OSError):
                        raise lost(exc) from None
                    raise
                _raise_chunk_error(out)
                bar.update(_size(tasks[i][1]))
                yield i, out
            if done:
                quiet_since = time.monotonic()
                continue
            try:
                alive = client.status == "running" and n_workers() > 0
            except (OSError, TimeoutError, asyncio.CancelledError):
                alive = False
            if alive:
                quiet_since = time.monotonic()
            elif client.status != "running" and time.monotonic() - quiet_since > min(worker_timeout, 10.0):
                raise lost(None)  # the client could not reconnect
            elif time.monotonic() - quiet_since > worker_timeout:
                raise SimulationError(f"worker_timeout: no dask worker at {address} for {worker_timeout:g} s "
                                      f"({len(pending)} of {len(futs)} chunks not done): the workers died or left; "
                                      "start workers or allow them longer", field="worker_timeout")

    return drain(), stop
