"""Run a parameter sweep: chunks of batched simulations, locally or on dask.distributed.

The grid (:mod:`stabkit.sweep.grid`) is cut into chunks of consecutive points
in grid order; each chunk is one batched :func:`stabkit.simulation.simulate`
call followed by the scenario's ``measure`` on the worker, which returns only
per-point summaries (any recorded series die with the chunk). Chunks run

* locally on a process pool, one process per core by default (``fork`` when
  this process runs no other thread, else ``forkserver``: :func:`_start_method`;
  workers die with the parent);
* on an existing dask.distributed cluster (``scheduler="tcp://HOST:PORT"``),
  one task per chunk, results gathered in grid order.

The chunking depends only on the grid, the duration and the scenario (never
on the number of workers), and each member of a batch evolves independently,
so local and distributed runs give identical results.

Before anything runs, the memory the sweep needs is estimated
(:func:`estimate_sweep_memory`) and a grid that does not fit is refused.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
import time
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np

from ..analysis._result import Result
from ..errors import InputError, SimulationError, StabkitError
from ..simulation.simulate import BATCH_PARAMS, estimate_memory, simulate
from .grid import Axis, Grid, make_grid
from .scenario import ScenarioBuilder, ScenarioSetup, get_scenario

__all__ = ["SweepResult", "run_sweep", "estimate_sweep_memory", "plan_chunks", "check_output_path", "WORKER_BUDGET"]

#: memory one worker may use for a chunk's batched run [bytes] (sets the chunk size)
WORKER_BUDGET = 384 * 2**20
#: resident size of a worker process before its first chunk (numpy, scipy, stabkit) [bytes]
WORKER_BASE = 160 * 2**20
#: per point kept by the parent: summary columns and the output rows [bytes]
PARENT_PER_POINT = 1200
#: fixed per-member working state of the simulator (propagators, state, summaries) [bytes]
SIM_PER_MEMBER = 6 * 1024
MIN_CHUNK, MAX_CHUNK = 256, 2048

_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx|inproc)://)?(?:\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]]+):(\d{1,5})$")


# ---------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SweepResult(Result):
    """Per-point summaries of a sweep, in grid order, with the analytic predictions.

    Attributes
    ----------
    scenario : str
    axes : dict
        name -> 1-D array of the axis values (first axis slowest).
    shape : tuple
        Grid shape ``(len(axis0), len(axis1), ...)``.
    duration : float
        Simulated time per point [s].
    n_steps : int
        Controller samples per point.
    points : dict
        Column name -> 1-D array of length ``n_points`` (grid order): the
        swept parameters, ``stable``, ``passive`` (measured),
        ``predicted_stable``, ``predicted_passive`` (analysis), then the
        scenario's extra measurements (e.g. ``displayed_K``).
    columns : tuple
        Column order of ``points``.
    agreement : dict
        ``stable`` / ``passive``: fraction of points where simulation and
        analysis agree; ``*_sim_only`` / ``*_analysis_only``: number of points
        that only the simulation / only the analysis calls stable (passive).
    scenario_steps_per_s : float
        Simulated point-samples per second of wall time (points x n_steps / time).
    wall_time : float
        Wall time of the simulation phase [s], from the first chunk's
        submission to the last result (the predictions run in the parent
        meanwhile).
    executor : str
        ``"in-process"``, ``"local"`` or the scheduler address.
    n_workers : int
        Processes (local) or dask workers used.
    chunk_size : int
        Points per batched simulation.
    n_chunks : int
    memory_estimate : int
        Estimated peak memory of the run [bytes] (parent + local workers).
    """

    scenario: str
    axes: dict
    shape: tuple
    duration: float
    n_steps: int
    n_points: int
    points: dict
    columns: tuple
    agreement: dict
    scenario_steps_per_s: float
    wall_time: float
    executor: str
    n_workers: int
    chunk_size: int
    n_chunks: int
    memory_estimate: int

    _units = {"duration": "s", "scenario_steps_per_s": "1/s", "wall_time": "s", "memory_estimate": "bytes"}

    def grid(self, column: str) -> np.ndarray:
        """``points[column]`` reshaped to the grid shape."""
        if column not in self.points:
            raise InputError("column", f"unknown column {column!r}; expected one of {list(self.columns)}")
        return np.asarray(self.points[column]).reshape(self.shape)

    def rows(self) -> list:
        """One dict per point (grid order), plain Python values (nan -> None)."""
        cols = []
        for c in self.columns:
            a = np.asarray(self.points[c])
            v = a.tolist()  # Python scalars in one call (not one .item() per cell)
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                for j in np.flatnonzero(~np.isfinite(a)).tolist():
                    v[j] = None
            cols.append(v)
        return [dict(zip(self.columns, vals)) for vals in zip(*cols)]

    def to_json_dict(self) -> dict:
        """The ``stabkit sweep --json`` object."""
        return {
            "scenario": self.scenario,
            "axes": {k: [float(x) for x in v] for k, v in self.axes.items()},
            "shape": list(self.shape),
            "duration": self.duration,
            "n_steps": self.n_steps,
            "n_points": self.n_points,
            "columns": list(self.columns),
            "points": self.rows(),
            "agreement": dict(self.agreement),
            "scenario_steps_per_s": self.scenario_steps_per_s,
            "wall_time": self.wall_time,
            "executor": self.executor,
            "n_workers": self.n_workers,
            "chunk_size": self.chunk_size,
            "memory_estimate": self.memory_estimate,
        }

    def write_csv(self, path: str) -> None:
        """Write one row per point (header = :attr:`columns`) atomically (temp file + rename).

        A symlink is followed (its target is replaced); on any failure or
        interruption the temp file is removed and ``path`` is left as it was.
        """
        import csv

        path = check_output_path(path)
        tmp = f"{path}.tmp-{os.getpid()}"
        try:
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(self.columns)
                cols = [np.asarray(self.points[c]) for c in self.columns]
                for i in range(self.n_points):
                    w.writerow([_csv_value(a[i]) for a in cols])
            os.replace(tmp, path)
        except BaseException as exc:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            if isinstance(exc, OSError):
                raise InputError("--csv", f"cannot write {path!r}: {exc.strerror or exc}") from None
            raise

    def as_text(self) -> str:
        """A short human summary."""
        a = self.agreement
        lines = [
            f"sweep {self.scenario}: {self.n_points} points ({' x '.join(f'{k}[{len(v)}]' for k, v in self.axes.items())}), "
            f"{self.duration:g} s each ({self.n_steps} samples)",
            f"  measured stable    {int(np.sum(self.points['stable']))}, predicted {int(np.sum(self.points['predicted_stable']))}, "
            f"agreement {a['stable']:.1%} (sim only {a['stable_sim_only']}, analysis only {a['stable_analysis_only']})",
            f"  measured passive   {int(np.sum(self.points['passive']))}, predicted {int(np.sum(self.points['predicted_passive']))}, "
            f"agreement {a['passive']:.1%} (sim only {a['passive_sim_only']}, analysis only {a['passive_analysis_only']})",
            f"  {self.scenario_steps_per_s:.3g} scenario-steps/s, {self.wall_time:.2f} s on {self.n_workers} "
            f"worker(s) ({self.executor}), {self.n_chunks} chunk(s) of <= {self.chunk_size}",
        ]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """Jupyter: the grid, the agreement of simulation and analysis, the throughput."""
        import html

        e = html.escape
        axes = " &times; ".join(f"{e(k)}[{len(v)}] {v[0]:.4g}..{v[-1]:.4g}" for k, v in self.axes.items())
        a = self.agreement
        rows = "".join(
            f"<tr><th style='text-align:left'>{k}</th><td>{int(np.sum(self.points[k]))}</td>"
            f"<td>{int(np.sum(self.points[f'predicted_{k}']))}</td><td>{100 * a[k]:.1f} %</td>"
            f"<td>{a[f'{k}_sim_only']}</td><td>{a[f'{k}_analysis_only']}</td></tr>"
            for k in ("stable", "passive"))
        return (f"<table class='stabkit-result'><caption>sweep {e(self.scenario)}: {self.n_points} points ({axes}), "
                f"{self.duration:g} s each</caption>"
                "<tr><th></th><th>measured</th><th>predicted</th><th>agreement</th><th>simulation only</th>"
                f"<th>analysis only</th></tr>{rows}</table>"
                f"<p>{self.scenario_steps_per_s:.3g} scenario-steps/s, {self.wall_time:.2f} s on {self.n_workers} "
                f"worker(s) ({e(str(self.executor))})</p>")

    def plot(self, ax=None, kind: str = "stable"):
        """Map of agreement for a 2-D grid: analysis vs simulation of ``kind`` (stable/passive).

        Colours: both true, simulation only, analysis only, both false.
        """
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        if kind not in ("stable", "passive"):
            raise InputError("kind", f"expected 'stable' or 'passive', got {kind!r}")
        if len(self.shape) != 2:
            raise InputError("plot", f"needs a 2-D grid, this one has {len(self.shape)} axes")
        if ax is None:
            _, ax = plt.subplots(figsize=(6, 4.5))
        sim = self.grid(kind).astype(int)
        ana = self.grid(f"predicted_{kind}").astype(int)
        code = 2 * sim + ana  # 0 neither, 1 analysis only, 2 sim only, 3 both
        (n0, v0), (n1, v1) = self.axes.items()
        cmap = ListedColormap(["#dddddd", "#d62728", "#ff7f0e", "#1f77b4"])
        ax.pcolormesh(v1, v0, code, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest")
        ax.set_xlabel(n1)
        ax.set_ylabel(n0)
        ax.set_title(f"{self.scenario}: {kind} (blue both, orange sim only, red analysis only)", fontsize="small")
        return ax


def check_output_path(path: str) -> str:
    """The file a result will be written to (symlinks resolved), checked writable now.

    Called before a sweep starts, so that a typo in ``--csv`` is reported in
    seconds, not after the run. Creates and removes a temp file next to it.

    Raises
    ------
    InputError
        Empty path, a directory, a missing or unwritable folder.
    """
    if not isinstance(path, str) or not path.strip():
        raise InputError("--csv", f"expected a file name, got {path!r}")
    real = os.path.realpath(path)
    if os.path.isdir(real):
        raise InputError("--csv", f"{path!r} is a directory; expected a file name")
    probe = f"{real}.tmp-{os.getpid()}"
    try:
        with open(probe, "w"):
            pass
        os.unlink(probe)
    except OSError as exc:
        raise InputError("--csv", f"cannot write {path!r}: {exc.strerror or exc}") from None
    return real


def _csv_value(v):
    v = v.item() if hasattr(v, "item") else v
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and not math.isfinite(v):
        return ""
    return repr(v) if isinstance(v, float) else v


# ---------------------------------------------------------------------------
# planning: chunks and memory
# ---------------------------------------------------------------------------
def _n_steps(setup: ScenarioSetup, duration: float) -> int:
    return int(round(duration / setup.device.T))


def _sim_options(setup: ScenarioSetup, n_steps: int) -> dict:
    opts: dict[str, Any] = {"keep_series": False, "events": False}
    opts.update(setup.sim_options)
    if callable(opts.get("record_every")):
        opts["record_every"] = int(opts["record_every"](n_steps))
    return opts


def _per_member_bytes(setup: ScenarioSetup, n_steps: int) -> int:
    opts = _sim_options(setup, n_steps)
    keep = bool(opts.get("keep_series", False))
    n_rec = n_steps // int(opts.get("record_every", 1)) + 1
    series = estimate_memory(1, n_rec, keep) if keep else 0
    measure_tmp = 10 * 8 * n_rec if keep else 0  # temporaries of measure() on the series
    return int(series + measure_tmp + SIM_PER_MEMBER)


def plan_chunks(n_points: int, per_member: int, chunk_size: Optional[int] = None) -> int:
    """Points per chunk: ``max(256, n/8)`` capped by :data:`WORKER_BUDGET` and 2048.

    Independent of the number of workers (so every executor computes the
    same batches).
    """
    if chunk_size is not None:
        if not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
            raise InputError("--chunk-size", f"expected an integer >= 1, got {chunk_size!r}")
        return int(min(chunk_size, max(n_points, 1)))
    cap = max(1, WORKER_BUDGET // max(per_member, 1))
    c = max(MIN_CHUNK, math.ceil(n_points / 8))
    return int(max(1, min(c, cap, MAX_CHUNK, n_points)))


def estimate_sweep_memory(n_points: int, per_member: int, chunk: int, n_local_workers: int,
                          n_columns: int = 12) -> int:
    """Peak memory of a sweep [bytes]: parent summaries and rows + local workers' chunks.

    ``n_local_workers = 0`` for a distributed run (the cluster's workers are
    not on this machine); ``1`` for an in-process run (the chunk runs in the
    parent).
    """
    parent = n_points * (PARENT_PER_POINT + 8 * n_columns)
    workers = n_local_workers * (WORKER_BASE + chunk * per_member)
    if n_local_workers == 1:
        workers -= WORKER_BASE  # the parent itself
    return int(parent + workers + WORKER_BASE)


def _available_memory() -> int:
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except Exception:  # pragma: no cover - psutil missing
        try:
            return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            return 8 * 2**30


def _check_values(grid: Grid) -> None:
    """Axis values must satisfy the simulator's constraint of the parameter."""
    for a in grid.axes:
        kind = BATCH_PARAMS[a.name][0]
        if kind == "positive" and a.start <= 0:
            raise InputError("--param", f"{a.name} must be > 0 ({BATCH_PARAMS[a.name][1]}), got START = {a.start:g}")
        if kind == "nonnegative" and a.start < 0:
            raise InputError("--param", f"{a.name} must be >= 0 ({BATCH_PARAMS[a.name][1]}), got START = {a.start:g}")


# ---------------------------------------------------------------------------
# the worker side
# ---------------------------------------------------------------------------
def _default_measure(result, points, setup) -> dict:
    n = np.size(result.stable)
    return {"stable": np.asarray(result.stable).reshape(n), "passive": np.asarray(result.passive).reshape(n),
            "tail_ptp": np.asarray(result.tail_ptp).reshape(n)}


def run_chunk(setup: Any, points: Mapping[str, np.ndarray], duration: float,
              options: Optional[Mapping[str, Any]] = None) -> dict:
    """Simulate one chunk and return its per-point summaries (runs on a worker).

    ``setup`` is a :class:`ScenarioSetup` or its cloudpickle bytes. A
    :class:`~stabkit.errors.StabkitError` is returned as ``{"__error__": message}``
    (custom exceptions do not survive pickling intact).
    """
    try:
        if isinstance(setup, (bytes, bytearray)):
            import cloudpickle

            setup = cloudpickle.loads(setup)
        n_steps = _n_steps(setup, duration)
        opts = {**_sim_options(setup, n_steps), **(options or {})}
        batch = {k: np.asarray(v, float) for k, v in points.items()}
        args = (setup.device, setup.motor, setup.brake, setup.encoder, setup.operator,
                setup.environment, setup.controller, duration)
        try:
            res = simulate(*args, batch=batch, **opts)
        except InputError as exc:
            # The in-kernel measurements need the dedicated wall kernel; swept
            # values (e.g. a tiny J that needs sub-steps) can rule it out: measure
            # from recorded series instead (same results, slower).
            if exc.field != "wall_measures" or not opts.get("wall_measures"):
                raise
            opts = {k: v for k, v in opts.items() if k != "wall_measures"}
            opts["keep_series"] = True
            res = simulate(*args, batch=batch, **opts)
        measure = setup.measure or _default_measure
        out = measure(res, points, setup)
        n = len(next(iter(points.values())))
        return {k: np.asarray(v).reshape(n).copy() for k, v in out.items()}
    except StabkitError as exc:
        return {"__error__": f"{type(exc).__name__}: {exc}"}


def _raise_chunk_error(out: dict) -> None:
    if "__error__" in out:
        raise SimulationError(f"a sweep chunk failed: {out['__error__']}")


# ---------------------------------------------------------------------------
# executors
# ---------------------------------------------------------------------------
def _bar(total: int, progress: bool, desc: str):
    """Progress bar on stderr (off when stderr is not a terminal), without tqdm's monitor thread.

    The monitor thread would outlive the bar, and a process with a thread
    must not fork (:func:`_start_method`).
    """
    from tqdm import tqdm

    class _Bar(tqdm):
        monitor_interval = 0

    return _Bar(total=total, unit="pt", desc=desc, file=sys.stderr, disable=None if progress else True,
                leave=False, dynamic_ncols=True)


def _run_in_process(setup, chunks, duration, bar, options):
    """Chunks one after the other in this process (lazily: nothing runs before the first ``next``)."""
    def drain() -> Iterable[tuple[int, dict]]:
        for i, pts in enumerate(chunks):
            out = run_chunk(setup, pts, duration, options)
            _raise_chunk_error(out)
            bar.update(len(next(iter(pts.values()))))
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


def _start_method() -> str:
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
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    try:
        import numba

        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    except Exception:  # numba absent or its pool already sized: harmless
        pass


def _run_local(blob, chunks, duration, n_workers, bar, method, options):
    """Submit every chunk to a process pool now; return (results in completion order, stop)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["stabkit.sweep.run"])
    threads = max(1, (os.cpu_count() or 1) // n_workers)
    ex = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker, initargs=(threads,))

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
        futs = {ex.submit(run_chunk, blob, pts, duration, options): i for i, pts in enumerate(chunks)}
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
            bar.update(len(next(iter(chunks[futs[f]].values()))))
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


def _connect(address: str, timeout: float):
    m = _ADDRESS.match(address.strip()) if isinstance(address, str) else None
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise InputError("--scheduler", f"expected an address like tcp://HOST:PORT (IPv6: tcp://[::1]:PORT; "
                         f"PORT 1..65535), got {address!r}")
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        raise InputError("--scheduler", "needs dask.distributed (pip install 'dask[distributed]')") from None
    address = address.strip()
    t0 = time.monotonic()
    _probe_scheduler(address, timeout)
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except Exception as exc:  # OSError / TimeoutError / CommClosedError, by transport
        raise InputError("--scheduler", f"cannot reach the dask scheduler at {address} within {timeout:g} s "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None
    try:
        client.wait_for_workers(1, timeout=max(timeout - (time.monotonic() - t0), 1.0))
    except BaseException:
        client.close()
        raise InputError("--scheduler", f"the dask scheduler at {address} has no workers") from None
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
            raise InputError("--scheduler", f"no dask scheduler answered at {address} within {timeout:g} s; is it "
                             "the scheduler's port (8786 by default, not the dashboard's 8787)?") from None
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise InputError("--scheduler", f"cannot reach the dask scheduler at {address} within {timeout:g} s "
                         f"({type(exc).__name__}: {first})") from None


def _run_dask(client, blob, chunks, duration, bar, options):
    """Submit every chunk to the cluster now; return (results in completion order, stop)."""
    from distributed import as_completed

    futs = [client.submit(run_chunk, blob, pts, duration, options, pure=False) for pts in chunks]
    index = {f.key: i for i, f in enumerate(futs)}

    def stop(abort: bool = False) -> None:
        client.cancel(futs)

    def drain() -> Iterable[tuple[int, dict]]:
        for f in as_completed(futs, loop=client.loop):
            i = index[f.key]
            out = f.result()
            _raise_chunk_error(out)
            bar.update(len(next(iter(chunks[i].values()))))
            yield i, out

    return drain(), stop


# ---------------------------------------------------------------------------
# the engine
# ---------------------------------------------------------------------------
def run_sweep(spec: Any, scenario: str | ScenarioSetup, params: Sequence[str | Axis], *,
              duration: Optional[float] = None, scheduler: Optional[str] = None,
              n_workers: Optional[int] = None, chunk_size: Optional[int] = None,
              max_memory: Optional[float] = None, progress: bool = False,
              registry: Optional[Mapping[str, ScenarioBuilder]] = None,
              connect_timeout: float = 5.0,
              simulate_options: Optional[Mapping[str, Any]] = None) -> SweepResult:
    """Run the grid of a scenario and put the analytic predictions beside it.

    Parameters
    ----------
    spec : Spec
        Hardware and study tables (:func:`stabkit.spec.load_spec`).
    scenario : str or ScenarioSetup
        Name looked up in ``registry`` (default
        :data:`stabkit.sweep.scenario.SCENARIOS`), or a ready setup.
    params : sequence of str or Axis
        ``"NAME=START:STOP:NUM"`` each; first is the slowest grid axis.
    duration : float, optional
        Simulated time per point [s] (default: the scenario's).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running dask.distributed scheduler; default
        local processes.
    n_workers : int, optional
        Local processes (default ``os.cpu_count()``); 1 runs in-process.
    chunk_size : int, optional
        Points per batched simulation (default :func:`plan_chunks`).
    max_memory : float, optional
        Refuse the sweep if its estimated peak memory exceeds this [bytes]
        (default 80 % of the currently available memory).
    progress : bool
        tqdm progress bar on stderr.
    registry : dict, optional
        Scenario name -> builder.
    connect_timeout : float
        Seconds to wait for the scheduler before giving up.
    simulate_options : dict, optional
        Extra keyword arguments of :func:`~stabkit.simulation.simulate`
        for every chunk (e.g. ``{"engine": "numpy"}``), over the scenario's.

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        Bad parameter text, unknown scenario or name, a grid too large for
        memory, an unreachable scheduler.
    """
    setup = scenario if isinstance(scenario, ScenarioSetup) else get_scenario(spec, scenario, registry)
    grid = make_grid(params, setup.sweepable)
    _check_values(grid)
    if duration is None:
        duration = setup.duration
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise InputError("--duration", f"expected a number of seconds, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise InputError("--duration", f"must be a finite number of seconds > 0, got {duration!r}")
    n_steps = _n_steps(setup, duration)
    if n_steps < 1:
        raise InputError("--duration", f"must be at least one sample (T = {setup.device.T:g} s), got {duration:g}")
    if n_workers is None:
        n_workers = os.cpu_count() or 1
    if not (isinstance(n_workers, (int, np.integer)) and n_workers >= 1):
        raise InputError("--workers", f"expected an integer >= 1, got {n_workers!r}")
    connect_timeout = float(connect_timeout)
    options = dict(simulate_options or {})

    n = grid.n_points
    per_member = _per_member_bytes(setup, n_steps)
    chunk = plan_chunks(n, per_member, chunk_size)
    n_chunks = math.ceil(n / chunk)
    local = min(n_workers, n_chunks) if scheduler is None else 0
    need = estimate_sweep_memory(n, per_member, chunk, local, n_columns=len(grid.axes) + 10)
    limit = 0.8 * _available_memory() if max_memory is None else float(max_memory)
    if need > limit:
        parent = estimate_sweep_memory(n, per_member, chunk, 0, n_columns=len(grid.axes) + 10)
        if local > 1 and need - parent > parent:
            cure = f"use fewer --workers (each holds a chunk of {chunk} points) or fewer points"
        else:
            cure = "use fewer points" + (" or a shorter --duration" if per_member > SIM_PER_MEMBER else "")
        raise InputError("--param", f"the grid of {n} points x {n_steps} samples on {max(local, 1)} local worker(s) "
                         f"needs about {need / 2**30:.3g} GiB, more than the {limit / 2**30:.3g} GiB available; {cure}")
    if scheduler is None and WORKER_BASE + per_member > limit:  # pragma: no cover - covered by the above
        raise InputError("--duration", "a single point does not fit in memory")

    import cloudpickle

    blob = cloudpickle.dumps(setup)
    chunks = [grid.points(i * chunk, (i + 1) * chunk) for i in range(n_chunks)]
    cols: dict[str, np.ndarray] = {}
    keys: Optional[set] = None
    method = _start_method()  # decided before any thread of ours (a dask client's) starts
    pts = grid.points()
    it, stop = None, lambda abort=False: None
    client = bar = None
    aborted = True  # until the last chunk is in
    try:
        client = _connect(scheduler, connect_timeout) if scheduler is not None else None
        bar = _bar(n, progress, f"sweep {setup.name}")
        t0 = time.perf_counter()
        if client is not None:
            executor = scheduler
            used = len(client.scheduler_info().get("workers", {}))
            it, stop = _run_dask(client, blob, chunks, duration, bar, options)
        elif local <= 1:
            executor, used = "in-process", 1
            it, stop = _run_in_process(setup, chunks, duration, bar, options)
        else:
            executor, used = "local", local
            it, stop = _run_local(blob, chunks, duration, local, bar, method, options)
        # the analysis runs here while the workers simulate (in-process: before the chunks)
        pred = setup.predict(pts)
        for i, out in it:
            if keys is None:
                keys = set(out)
            elif set(out) != keys:
                raise SimulationError(f"scenario {setup.name!r}: measure() returned the columns {sorted(out)} for one "
                                      f"chunk and {sorted(keys)} for another")
            lo = i * chunk
            for k, v in out.items():
                if k not in cols:
                    cols[k] = np.full(n, np.nan, dtype=v.dtype) if v.dtype.kind in "fc" else np.zeros(n, v.dtype)
                cols[k][lo:lo + v.size] = v
        aborted = False
    finally:
        if it is not None:
            it.close()
        stop(abort=aborted)
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0

    for key in ("stable", "passive"):
        if key not in cols:
            raise SimulationError(f"scenario {setup.name!r}: measure() returned no {key!r}")
        if f"predicted_{key}" not in pred:
            raise SimulationError(f"scenario {setup.name!r}: predict() returned no 'predicted_{key}'")
    points: dict[str, np.ndarray] = dict(pts)
    points["stable"] = cols.pop("stable").astype(bool)
    points["passive"] = cols.pop("passive").astype(bool)
    points["predicted_stable"] = np.asarray(pred["predicted_stable"], bool).reshape(n)
    points["predicted_passive"] = np.asarray(pred["predicted_passive"], bool).reshape(n)
    points.update(cols)
    for v in points.values():
        v.setflags(write=False)
    agreement = {}
    for key in ("stable", "passive"):
        s, p = points[key], points[f"predicted_{key}"]
        agreement[key] = float(np.mean(s == p)) if n else 1.0
        agreement[f"{key}_sim_only"] = int(np.sum(s & ~p))
        agreement[f"{key}_analysis_only"] = int(np.sum(~s & p))
    return SweepResult(
        scenario=setup.name, axes=grid.axis_values(), shape=grid.shape, duration=n_steps * setup.device.T,
        n_steps=n_steps, n_points=n, points=points, columns=tuple(points), agreement=agreement,
        scenario_steps_per_s=float(n * n_steps / wall) if wall > 0 else math.inf, wall_time=float(wall),
        executor=executor, n_workers=int(used), chunk_size=chunk, n_chunks=n_chunks, memory_estimate=need,
    )
