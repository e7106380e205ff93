"""Run a parameter sweep: chunks of batched simulations, locally or on dask.distributed.

The grid (:mod:`stabkit.spec.grid`) is cut into chunks of consecutive points
in grid order; each chunk is one batched :func:`stabkit.simulation.simulate`
call followed by the scenario's ``measure`` on the worker, which returns only
per-point summaries (any recorded series die with the chunk). Chunks run

* locally on a process pool, one process per core by default (``fork`` when
  this process runs no other thread, else ``forkserver``:
  :func:`stabkit.sweep.executors.start_method`;
  workers die with the parent). By default (no ``n_workers``) a released-wall
  grid that shares one setup and is large enough for the kernels' parallel
  form runs instead on one worker process with a numba thread per core, its
  chunks joined into batches (:func:`run_batch`): one numba cache load and
  one setup per batch instead of one load per worker and one setup per chunk
  (same results, the same chunks; the parent stays free of threads, so it may
  fork again);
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
import time
from typing import Any, Callable, Mapping, Optional, Sequence

import numpy as np

from ..errors import InputError, SimulationError, StabkitError
from ..simulation.simulate import BATCH_PARAMS, estimate_memory, simulate
from . import executors as X
from ..spec.grid import Axis, Grid, make_grid
from .result import SweepResult
from .lean import lean_applies, summaries_run
from .plan import make_groups, plan_axes
from .scenario import ScenarioBuilder, ScenarioSetup, get_scenario

__all__ = ["SweepResult", "SweepRun", "SweepBlock", "run_sweep", "iter_sweep", "estimate_sweep_memory", "plan_chunks",
           "run_batch", "WORKER_BUDGET", "KINDS", "flag_warnings"]

#: memory one worker may use for a chunk's batched run [bytes] (sets the chunk size)
WORKER_BUDGET = 384 * 2**20
#: resident size of a worker process before its first chunk (numpy, scipy, stabkit) [bytes]
WORKER_BASE = 160 * 2**20
#: per point kept by the parent: summary columns and the output rows [bytes]
PARENT_PER_POINT = 1200
#: fixed per-member working state of the simulator (propagators, state, summaries) [bytes]
SIM_PER_MEMBER = 6 * 1024
MIN_CHUNK, MAX_CHUNK = 256, 2048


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


#: the longest --worker-timeout accepted [s]
MAX_WORKER_TIMEOUT = 86400.0


def check_worker_timeout(value: Any) -> float:
    """``worker_timeout`` as seconds: a finite number, > 0 and <= MAX_WORKER_TIMEOUT."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError("worker_timeout", f"expected a number of seconds, got {value!r}") from None
    if not (0 < x <= MAX_WORKER_TIMEOUT):
        raise InputError("worker_timeout", f"must be > 0 and at most {MAX_WORKER_TIMEOUT:g} s, got {value!r}")
    return x


def plan_chunks(n_points: int, per_member: int, chunk_size: Optional[int] = None) -> int:
    """Points per chunk: ``max(256, n/8)`` capped by :data:`WORKER_BUDGET` and 2048.

    Independent of the number of workers (so every executor computes the
    same batches).
    """
    if chunk_size is not None:
        if not (isinstance(chunk_size, (int, np.integer)) and chunk_size >= 1):
            raise InputError("chunk_size", f"expected an integer >= 1, got {chunk_size!r}")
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


def _param_range(name: str) -> tuple[float, float, str] | None:
    """The documented range of a swept parameter (the spec field's), if it has one."""
    from ..models.actuators import RANGES
    from ..spec.study import STUDY_RANGES

    section, field = {"J": ("device", "J"), "b": ("device", "b"), "coulomb": ("device", "coulomb"),
                      "tau_max": ("motor", "tau_max"), "current_lag": ("motor", "current_lag"),
                      "brake_tau_max": ("brake", "tau_max"), "residual": ("brake", "residual"),
                      "viscous": ("brake", "viscous")}.get(name, ("", name))
    if section:
        return RANGES[section][field]
    return STUDY_RANGES.get({"m_h": "mass", "b_h": "damping", "k_h": "stiffness"}.get(name, name))


def _check_values(grid: Grid) -> None:
    """Axis values must satisfy the simulator's constraint of the parameter, and its documented range."""
    for a in grid.axes:
        kind = BATCH_PARAMS[a.name][0]
        if kind == "positive" and a.start <= 0:
            raise InputError("params", f"{a.name} must be > 0 ({BATCH_PARAMS[a.name][1]}), got START = {a.start:g}")
        if kind == "nonnegative" and a.start < 0:
            raise InputError("params", f"{a.name} must be >= 0 ({BATCH_PARAMS[a.name][1]}), got START = {a.start:g}")
        rng = _param_range(a.name)
        if rng is None:
            continue
        lo, hi, unit = rng
        for what, x in (("START", a.start), ("STOP", a.stop)):
            if not lo <= x <= hi:
                raise InputError("params", f"{a.name} must be within {lo:g} to {hi:g} {unit}, got {what} = {x:g}")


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
            lean = lean_applies(setup, opts)  # measure_released's run: the wall kernel without the ledger
            res = summaries_run(args, batch, opts) if lean else simulate(*args, batch=batch, **opts)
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


def run_batch(setup: Any, parts: Sequence[Mapping[str, np.ndarray]], duration: float,
              options: Optional[Mapping[str, Any]] = None):
    """Consecutive chunks of one setup as one batched run (:func:`run_chunk`): the list of their summaries.

    The members of a batch evolve independently and the measurements are per
    point, so each chunk's summaries are those :func:`run_chunk` gives it
    alone, to the bit; one larger run takes the kernels' parallel form on all
    the worker's threads. A failure is returned as ``{"__error__": message}``.
    """
    sizes = [len(next(iter(p.values()))) for p in parts]
    points = {k: np.concatenate([np.asarray(p[k], float) for p in parts]) for k in parts[0]}
    out = run_chunk(setup, points, duration, options)
    if "__error__" in out:
        return out
    cuts = np.cumsum(sizes)[:-1]
    split = {k: np.split(v, cuts) for k, v in out.items()}
    return [{k: v[j] for k, v in split.items()} for j in range(len(parts))]


def _batches(groups: Sequence[Any], slices: Sequence[tuple], duration: float, options: Mapping[str, Any],
             local: int, chunk: int, per_member: int) -> Optional[list]:
    """The chunks of a local sweep joined into batches for one worker on ``local`` threads, or None (a pool).

    Only where it measured faster than ``local`` single-threaded workers (the
    caller asks only when ``n_workers`` was not given): one
    group (the grid shares one setup), the released wall's summaries-only
    runs (:func:`stabkit.sweep.lean.lean_applies`) and a grid large enough for
    the kernels' parallel form. A batch holds at most the points the pool's
    workers would have held together (``local`` chunks, plus the resident
    size of the workers not started), so the checked memory estimate holds.
    """
    from ..simulation.parallel_form import numba_threads, uses_threads  # (numba itself: the worker's import)

    if local <= 1 or len(groups) != 1 or numba_threads() < local:
        return None
    g = groups[0].setup
    n_steps = _n_steps(g, duration)
    if not (lean_applies(g, {**_sim_options(g, n_steps), **options})
            and uses_threads(groups[0].index.size * n_steps)):
        return None
    cap = local * chunk + (local - 1) * WORKER_BASE // max(per_member, 1)
    out: list[list[int]] = [[]]
    held = 0
    for i, (_, idx) in enumerate(slices):
        if out[-1] and held + idx.size > cap:
            out.append([])
            held = 0
        out[-1].append(i)
        held += idx.size
    return out


# ---------------------------------------------------------------------------
# the engine
# ---------------------------------------------------------------------------
def iter_sweep(spec: Any, scenario: str | ScenarioSetup, params: Sequence[str | Axis], *,
              duration: Optional[float] = None, scheduler: Optional[str] = None,
              n_workers: Optional[int] = None, chunk_size: Optional[int] = None,
              max_memory: Optional[float] = None, progress: bool = False,
              registry: Optional[Mapping[str, ScenarioBuilder]] = None,
              connect_timeout: float = 5.0, worker_timeout: float = X.WORKER_TIMEOUT,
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
        Local processes (default ``os.cpu_count()``); 1 runs in-process. By
        default a released-wall grid of one setup large enough for the
        kernels' parallel form runs on one process with a thread per core
        instead (module docstring), and a grid of one chunk runs in this
        process, or on the worker that ``stabkit sweep`` forked ahead
        (:func:`~stabkit.sweep.executors.prestart`) when there is one; an
        explicit ``n_workers`` is that many single-threaded processes.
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
    worker_timeout : float
        With a scheduler: seconds without any worker (or without an
        answering scheduler) after which the sweep fails instead of waiting
        forever; finite, > 0 and at most :data:`MAX_WORKER_TIMEOUT` (a day).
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
    setup, grid, planned, groups = _prepare(spec, scenario, params, registry)
    duration = _check_duration(setup if duration is None else None, duration)
    n_steps = _n_steps(setup, duration)
    for g in groups:
        if _n_steps(g.setup, duration) < 1:
            raise InputError("duration", f"must be at least one sample (T = {g.setup.device.T:g} s), got {duration:g}")
    auto = n_workers is None  # the processes are the sweep's choice (explicit n_workers: that many processes)
    if auto:
        n_workers = os.cpu_count() or 1
    if not (isinstance(n_workers, (int, np.integer)) and n_workers >= 1):
        raise InputError("n_workers", f"expected an integer >= 1, got {n_workers!r}")
    connect_timeout = float(connect_timeout)
    worker_timeout = check_worker_timeout(worker_timeout)
    options = dict(simulate_options or {})

    n = grid.n_points
    per_member = max(_per_member_bytes(g.setup, _n_steps(g.setup, duration)) for g in groups)
    chunk = plan_chunks(n, per_member, chunk_size)
    slices = [(gi, g.index[lo:lo + chunk]) for gi, g in enumerate(groups) for lo in range(0, g.index.size, chunk)]
    local = min(n_workers, len(slices)) if scheduler is None else 0
    # one chunk, and the command forked a warm worker: it runs the chunk beside the parent's predictions
    spare = auto and local == 1 and X.has_spare()
    need = _check_memory(n, per_member, chunk, local, len(grid.axes), max_memory, scheduler)

    import cloudpickle

    blobs = [cloudpickle.dumps(g.setup) for g in groups]

    points_of = _PointsOf(grid, planned, groups)
    tasks = [(blobs[gi] if scheduler is not None or local > 1 or spare else groups[gi].setup, points_of(gi, idx))
             for gi, idx in slices]
    batches = (_batches(groups, slices, duration, options, local, chunk, per_member)
               if scheduler is None and auto else None)
    plan = _Plan(tasks, slices, groups, points_of, grid, setup, duration, n_steps, chunk, need,
                 (scheduler, local, progress, connect_timeout, worker_timeout, options, spare), batches,
                 _inert_axes(setup, grid))
    return SweepRun(plan)


@dataclasses.dataclass(frozen=True)
class SweepBlock:
    """The rows of one chunk of a sweep: flat grid ``index`` and ``points`` (column -> array, result order)."""

    index: np.ndarray
    points: dict


@dataclasses.dataclass(frozen=True)
class _Plan:
    tasks: list
    slices: list
    groups: list
    points_of: Any
    grid: Grid
    setup: Any
    duration: float
    n_steps: int
    chunk: int
    need: int
    how: tuple
    batches: Optional[list] = None  # chunk indices run together on one worker's threads (_batches)
    notes: tuple = ()  # warnings about the grid itself (_inert_axes)


class SweepRun:
    """A planned, checked sweep: iterate it for its rows, one :class:`SweepBlock` per chunk.

    Blocks come in chunk order (grid order unless an axis is rebuilt, then
    grouped by the rebuilt axes' values); nothing runs before the first
    ``next``, and closing the iterator early stops the workers. After the
    last block, :attr:`result` is the :class:`SweepResult` without rows
    (``points`` empty; ``agreement``, ``counts`` and the throughput
    complete), so the rows need never be held together.

    Attributes
    ----------
    n_points : int
    shape : tuple
    axes : dict
        name -> axis values.
    result : SweepResult or None
        Set once the iteration has finished.
    """

    def __init__(self, plan: _Plan):
        self._plan = plan
        self.n_points = plan.grid.n_points
        self.shape = plan.grid.shape
        self.axes = plan.grid.axis_values()
        self.result: Optional[SweepResult] = None

    def __iter__(self):
        p = self._plan
        tally = _Tally()
        ex = _Execution(p.tasks, p.slices, p.groups, p.points_of, p.duration, self.n_points, p.setup.name,
                        p.batches)
        for idx, out, pred in ex.run(*p.how):
            block, kinds = _columns(p.grid.points_at(idx), out, pred, idx.size)
            tally.add(block, kinds)
            yield SweepBlock(idx, block)
        steps = sum(g.index.size * _n_steps(g.setup, p.duration) for g in p.groups)
        self.result = SweepResult(
            scenario=p.setup.name, axes=self.axes, shape=self.shape, duration=p.n_steps * p.setup.device.T,
            n_steps=p.n_steps, n_points=self.n_points, points={}, columns=tally.columns, agreement=tally.agreement(),
            scenario_steps_per_s=float(steps / ex.wall) if ex.wall > 0 else math.inf, wall_time=float(ex.wall),
            executor=ex.executor, n_workers=int(ex.used), chunk_size=p.chunk, n_chunks=len(p.slices),
            memory_estimate=p.need, warnings=p.notes + flag_warnings(tally.flags), counts=tally.counts())


def run_sweep(spec: Any, scenario: str | ScenarioSetup, params: Sequence[str | Axis], **options: Any) -> SweepResult:
    """Run the grid of a scenario and put the analytic predictions beside it.

    Takes the arguments of :func:`iter_sweep` and keeps every row: the
    result's ``points`` hold each column in grid order. For grids too large
    to hold, iterate :func:`iter_sweep` (``stabkit sweep --csv`` does).

    Parameters
    ----------
    spec : Spec
        Hardware and study tables (:func:`stabkit.spec.load_spec`).
    scenario : str or ScenarioSetup
        Name of a scenario (the spec's ``[scenarios.NAME]`` or a registered one), or a ready setup.
    params : sequence of str or Axis
        ``"NAME=START:STOP:NUM"`` each; first is the slowest grid axis.
    **options
        The keyword arguments of :func:`iter_sweep`.

    Returns
    -------
    SweepResult
    """
    run = iter_sweep(spec, scenario, params, **options)
    cols: dict[str, np.ndarray] = {}
    for block in run:
        for k, v in block.points.items():
            if k not in cols:
                cols[k] = (np.full(run.n_points, None, dtype=object) if v.dtype == object
                           else np.zeros(run.n_points, v.dtype))
            elif np.result_type(cols[k], v) != cols[k].dtype:
                # a later block's None (object) or longer text (flags): widen, never truncate or coerce
                cols[k] = cols[k].astype(np.result_type(cols[k], v))
            cols[k][block.index] = v
    points = {k: cols[k] for k in run.result.columns} if cols else {}
    for v in points.values():
        v.setflags(write=False)
    return dataclasses.replace(run.result, points=points)


def _prepare(spec: Any, scenario: str | ScenarioSetup, params: Sequence[str | Axis],
             registry: Optional[Mapping[str, ScenarioBuilder]]) -> tuple:
    """The scenario, the grid, its planned axes (:mod:`stabkit.sweep.plan`) and the groups of points."""
    setup = scenario if isinstance(scenario, ScenarioSetup) else get_scenario(spec, scenario, registry)
    grid = make_grid(params)
    if isinstance(scenario, ScenarioSetup):
        paths = [a.name for a in grid.axes if "." in a.name]
        if paths:
            raise InputError("params", f"{paths[0]}: a ready ScenarioSetup is swept by its parameter names "
                             f"{sorted(setup.sweepable)}; paths into a spec need the scenario's name")

        def build(changed: Any) -> ScenarioSetup:  # pragma: no cover - no path axis reaches it
            return setup
    else:
        def build(changed: Any) -> ScenarioSetup:
            return get_scenario(changed, scenario, registry)
    planned = plan_axes(spec, setup.name, setup, grid.axes, build)
    short = [p.axis for p in planned if p.path is None]
    if short:
        _check_values(Grid(tuple(short)))
    return setup, grid, planned, make_groups(spec, grid, planned, setup, build)


def _inert_axes(setup: ScenarioSetup, grid: Grid) -> tuple:
    """Warnings for swept fields that nothing in the scenario reads (the columns then do not change).

    ``scenario.velocity_filter_hz`` of a released wall: its spring-damper is paper eq. (1) on the
    encoder reading, whose B uses the unfiltered difference, and the motor-only controller reads no
    velocity (docs/spec.md, ``velocity_filter_hz``).
    """
    from .scenario import measure_released

    if setup.measure is measure_released and any(a.name == "scenario.velocity_filter_hz" for a in grid.axes):
        return (f"scenario.velocity_filter_hz changes nothing in {setup.name!r}: its spring-damper wall's B uses "
                f"the unfiltered difference and the motor-only controller reads no velocity (a unilateral wall's B, "
                f"the bounding controllers and the active spring read the filtered one)",)
    return ()


def _check_duration(setup: Optional[ScenarioSetup], duration: Any) -> float:
    """The duration per point [s]: the scenario's (``setup`` given) or ``duration``, checked."""
    if setup is not None:
        duration = setup.duration
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise InputError("duration", f"expected a number of seconds, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise InputError("duration", f"must be a finite number of seconds > 0, got {duration!r}")
    return duration


class _PointsOf:
    """The batch of points ``index`` of group ``gi``: their batched axes under the batch parameters' names.

    Points of a group differ only in batched axes; a group of rebuilt axes
    alone is one point, run as a batch of one (its ``J``).
    """

    def __init__(self, grid: Grid, planned: Sequence[Any], groups: Sequence[Any]):
        self.grid, self.groups = grid, groups
        self.names = {p.axis.name: p.batch for p in planned if p.batch is not None}

    def __call__(self, gi: int, index: np.ndarray) -> dict:
        pts = {self.names[k]: v for k, v in self.grid.points_at(index).items() if k in self.names}
        return pts or {"J": np.full(index.size, self.groups[gi].setup.device.J)}


def _check_memory(n: int, per_member: int, chunk: int, local: int, n_axes: int, max_memory: Optional[float],
                  scheduler: Optional[str]) -> int:
    """The sweep's estimated peak memory [bytes]; refused (InputError) beyond the limit."""
    need = estimate_sweep_memory(n, per_member, chunk, local, n_columns=n_axes + 30)
    limit = 0.8 * _available_memory() if max_memory is None else float(max_memory)
    if need > limit:
        parent = estimate_sweep_memory(n, per_member, chunk, 0, n_columns=n_axes + 30)
        if local > 1 and need - parent > parent:
            cure = f"use fewer workers (n_workers; each holds a chunk of {chunk} points) or fewer points"
        else:
            cure = "use fewer points" + (" or a shorter duration" if per_member > SIM_PER_MEMBER else "")
        raise InputError("params", f"the grid of {n} points on {max(local, 1)} local worker(s) needs about "
                         f"{need / 2**30:.3g} GiB, more than the {limit / 2**30:.3g} GiB available; {cure}")
    if scheduler is None and WORKER_BASE + per_member > limit:  # pragma: no cover - covered by the above
        raise InputError("duration", "a single point does not fit in memory")
    return need


class _Execution:
    """Runs the chunks and, meanwhile, the predictions; yields each chunk's (index, measured, predicted) in order.

    After the iteration: ``wall`` (seconds from the first submission to the
    last result), ``executor`` and ``used`` (workers).
    """

    def __init__(self, tasks, slices, groups, points_of, duration: float, n: int, name: str,
                 batches: Optional[list] = None):
        self.tasks, self.slices, self.groups, self.points_of = tasks, slices, groups, points_of
        self.duration, self.n, self.name, self.batches = duration, n, name, batches
        self.wall, self.executor, self.used = 0.0, "in-process", 1

    def _local(self, local, method, bar, options):
        """The process pool: ``local`` single-threaded workers, or one worker on ``local`` threads running
        the batches of :func:`_batches` (each chunk's summaries then come out of its batch, in chunk order)."""
        if self.batches is None:
            return X.run_local(run_chunk, self.tasks, self.duration, local, bar, method, options)
        tasks = [(self.tasks[b[0]][0], [self.tasks[i][1] for i in b]) for b in self.batches]
        threads = local * max(1, (os.cpu_count() or 1) // local)
        it, stop = X.run_local(run_batch, tasks, self.duration, 1, bar, method, options, threads=threads)

        def fan_out():
            try:
                for j, outs in it:
                    yield from zip(self.batches[j], outs)
            finally:
                it.close()
        return fan_out(), stop

    def run(self, scheduler, local, progress, connect_timeout, worker_timeout, options, spare=False):
        pooled = scheduler is None and (local > 1 or spare)
        X.keep_spare((1 if self.batches is not None else local) if pooled else 0)
        method = X.start_method()  # decided before any thread of ours (a dask client's) starts
        it, stop = None, lambda abort=False: None
        client = bar = None
        aborted = True  # until the last chunk is in
        try:
            client = X.connect(scheduler, connect_timeout) if scheduler is not None else None
            bar = X.progress_bar(self.n, progress, f"sweep {self.name}")
            t0 = time.perf_counter()
            if client is not None:
                self.executor = scheduler
                self.used = len(client.scheduler_info().get("workers", {}))
                it, stop = X.run_dask(run_chunk, client, self.tasks, self.duration, bar, options, worker_timeout)
            elif not pooled:
                it, stop = X.run_in_process(run_chunk, self.tasks, self.duration, bar, options)
            else:
                self.executor, self.used = "local", local
                it, stop = self._local(local, method, bar, options)
            # the analysis runs here while the workers simulate (in-process: before the chunks), one setup
            # group at a time: the next chunk's group is predicted before waiting for that chunk
            pred = _GroupPredictions(self.groups, self.points_of, self.duration)
            for i, out in self._in_order(it, lambda j: pred.prepare(self.slices[j][0])):
                gi, idx = self.slices[i]
                yield idx, out, pred.at(gi, idx)
            self.wall = time.perf_counter() - t0
            aborted = False
        finally:
            if it is not None:
                it.close()
            stop(abort=aborted)
            if bar is not None:
                bar.close()
            if client is not None:
                X.close_quietly(client, lost=aborted)

    def _in_order(self, it, before_wait: Callable[[int], None] = lambda j: None):
        """The chunks' results in chunk order (those that finish early wait, a few at a time), checked.

        ``before_wait(j)`` runs before waiting on the pool while chunk ``j`` is the next one due.
        """
        early: dict[int, dict] = {}
        keys: Optional[set] = None
        nxt = 0
        it = iter(it)
        while True:
            if nxt < len(self.slices):
                before_wait(nxt)
            try:
                i, out = next(it)
            except StopIteration:
                break
            if keys is None:
                keys = set(out)
                for key in ("stable", "passive"):
                    if key not in keys:
                        raise SimulationError(f"scenario {self.name!r}: measure() returned no {key!r}")
            elif set(out) != keys:
                raise SimulationError(f"scenario {self.name!r}: measure() returned the columns {sorted(out)} for one "
                                      f"chunk and {sorted(keys)} for another")
            early[i] = out
            while nxt in early:
                yield nxt, early.pop(nxt)
                nxt += 1


class _GroupPredictions:
    """Each setup group's ``predict`` on its points (batch names), one or two groups held at a time.

    The chunks come in group order (:func:`iter_sweep` lays them out so), so the predictions of the
    group being written and of the next one are all that is kept: a grid of many setups (a J or b
    axis) never holds the predictions of all its points. A ``predict`` that takes a ``duration``
    keyword is given the run's length (the released wall predicts what a run that long measures,
    :mod:`stabkit.sweep.rest`).
    """

    def __init__(self, groups: Sequence[Any], points_of: Any, duration: Optional[float] = None):
        self.groups, self.points_of, self.duration = groups, points_of, duration
        self._held: dict[int, tuple[np.ndarray, dict]] = {}
        self._keys: Optional[list] = None

    def prepare(self, gi: int) -> None:
        """Predict group ``gi`` if it is not held (dropping the groups before it)."""
        if gi in self._held:
            return
        for old in [k for k in self._held if k < gi]:
            del self._held[old]
        g = self.groups[gi]
        kw = {"duration": self.duration} if self.duration is not None and _takes_duration(g.setup.predict) else {}
        out: dict[str, np.ndarray] = {}
        for k, v in g.setup.predict(self.points_of(gi, g.index), **kw).items():
            v = np.asarray(v)
            out[k] = np.broadcast_to(v, (g.index.size,)) if v.ndim == 0 else v.reshape(g.index.size)
        for key in ("stable", "passive"):
            if f"predicted_{key}" not in out:
                raise SimulationError(f"predict() returned no 'predicted_{key}'")
        if self._keys is None:
            self._keys = list(out)
        elif sorted(out) != sorted(self._keys):
            raise SimulationError(f"predict() returned the columns {sorted(out)} for one setup and "
                                  f"{sorted(self._keys)} for another")
        order = np.argsort(g.index, kind="stable")
        self._held[gi] = (order, out)

    def at(self, gi: int, idx: np.ndarray) -> dict:
        """The predictions of the grid points ``idx`` (flat indices, all of group ``gi``), in that order."""
        self.prepare(gi)
        order, out = self._held[gi]
        pos = order[np.searchsorted(self.groups[gi].index, idx, sorter=order)]
        return {k: out[k][pos] for k in self._keys}


def _takes_duration(predict: Any) -> bool:
    """Does ``predict`` accept a ``duration`` keyword (a scenario's own predictor may not)?"""
    import inspect

    try:
        params = inspect.signature(predict).parameters
    except (TypeError, ValueError):
        return False
    return "duration" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _expected_misses(capture: Any, predicted_rest: np.ndarray, known: np.ndarray) -> float:
    """How many decided points the capture probabilities expect to disagree (a sum of probabilities).

    A release caught on a quantizer orbit with probability P (stabkit/sweep/capture.py) misses a
    prediction of rest with probability P and one of a cycle with 1 - P. Where P is NaN (a linearly
    unstable loop, no quantizer orbit to decide) the prediction is not a question of the release: 0.
    ``known`` leaves out the points whose prediction capture does not decide (the caller drops
    those whose run ends before the predicted transient).
    """
    P = np.asarray(capture, float)
    miss = np.where(predicted_rest, P, 1.0 - P)
    return float(np.sum(np.where(np.isfinite(miss) & known, miss, 0.0)))


class _Tally:
    """Agreement of simulation and analysis, counted block by block (the rows need not be kept).

    A prediction may be null (None) where no analysis applies; those points
    are not counted (``KIND_predicted_points`` says how many were, when not all).
    """

    def __init__(self):
        self.columns: tuple = ()
        self.kinds: tuple = ()
        self.n = 0
        self._c: dict[str, dict[str, int]] = {}
        self._flags: dict[str, None] = {}

    def add(self, block: dict, kinds: tuple) -> None:
        self.columns, self.kinds = tuple(block), kinds
        m = len(next(iter(block.values()))) if block else 0
        self.n += m
        for key in kinds:
            s, p = np.asarray(block[key], bool), block[f"predicted_{key}"]
            known = np.array([x is not None for x in p.tolist()], bool) if p.dtype == object else np.ones(m, bool)
            pb = (np.array([bool(x) for x in p.tolist()], bool) if p.dtype == object else np.asarray(p, bool))
            c = self._c.setdefault(key, dict.fromkeys(("known", "agree", "sim_only", "analysis_only", "measured",
                                                        "predicted"), 0))
            c["known"] += int(known.sum())
            c["agree"] += int(np.sum((s == pb) & known))
            c["sim_only"] += int(np.sum(s & ~pb & known))
            c["analysis_only"] += int(np.sum(~s & pb & known))
            c["measured"] += int(s.sum())
            c["predicted"] += int(np.sum(pb & known))
            if key == "at_rest" and "capture_probability" in block:
                # where the run ends before the predicted transient, the run's prediction is not capture's
                final = np.asarray(block.get("predicted_final_at_rest", pb), bool)
                c["expected_misses"] = c.get("expected_misses", 0.0) + _expected_misses(
                    block["capture_probability"], pb, known & (final == pb))
        if "flags" in block:
            for f in np.asarray(block["flags"]).tolist():
                for kind in str(f).split("+"):
                    if kind:
                        self._flags[kind] = None
                        self._c.setdefault("flags", {}).setdefault(kind, 0)
                        self._c["flags"][kind] += 1

    @property
    def flags(self) -> Optional[dict]:
        return {"counts": self._c.get("flags", {}), "n": self.n} if "flags" in self.columns else None

    def agreement(self) -> dict:
        out: dict = {}
        for key in self.kinds:
            c = self._c[key]
            out[key] = c["agree"] / c["known"] if c["known"] else (1.0 if not self.n else None)
            out[f"{key}_sim_only"] = c["sim_only"]
            out[f"{key}_analysis_only"] = c["analysis_only"]
            if c["known"] < self.n:
                out[f"{key}_predicted_points"] = c["known"]
            if "expected_misses" in c:
                out[f"{key}_expected_disagreements"] = round(c["expected_misses"], 1)
        return out

    def counts(self) -> dict:
        """kind -> (points measured so, points predicted so)."""
        return {k: (self._c[k]["measured"], self._c[k]["predicted"]) for k in self.kinds}


#: measured properties a scenario may report, in column order (each with its ``predicted_*``)
KINDS = ("bounded", "at_rest", "stable", "passive")


def _columns(pts: dict, cols: dict, pred: Mapping[str, Any], n: int) -> tuple[dict, tuple]:
    """The result's columns: swept values, the old pair (stable, passive) and its predictions as before,
    then bounded, at_rest and theirs, the other predictions (flags...), then the rest of the measurements."""
    points: dict[str, np.ndarray] = dict(pts)
    kinds = tuple(k for k in KINDS if k in cols and f"predicted_{k}" in pred)
    for block in (("stable", "passive"), ("bounded", "at_rest")):  # the first block: the columns older files had
        for k in (k for k in block if k in kinds):
            points[k] = cols.pop(k).astype(bool)
        for k in (k for k in block if k in kinds):
            p = np.asarray(pred[f"predicted_{k}"])
            points[f"predicted_{k}"] = (p if p.dtype == object else p.astype(bool)).reshape(n)
    for k, v in pred.items():
        if k not in points:
            points[k] = np.asarray(v).reshape(n)
    points.update(cols)
    for v in points.values():
        v.setflags(write=False)
    return points, kinds


#: what to change, per flag of :func:`stabkit.sweep.rest.point_flags`
FLAG_ADVICE = {
    "short-release": "released less than 2 encoder counts from the wall: rest and quantization chatter look alike; "
                     "release farther (theta0 of the scenario's operator, or sweep theta0) or use a finer encoder",
    "motor-saturates": "the motor saturates before the wall is measurable (tau_max < K * release or < K * 2 counts): "
                       "the linear boundary is not what runs; release closer (theta0), lower K, or raise tau_max",
    "slow-transient": "the predicted motion settles (or reaches its cycle) only after the measured tail starts "
                      "(predicted_settle_time > 0.75 duration): the run measures the transient; lengthen the "
                      "duration to test the end state (predicted_final_*)",
    "undecided": "capture on a quantizer orbit and rest are about equally likely (capture_probability between 1/3 "
                 "and 2/3): predicted_at_rest is null there and the at_rest agreement leaves them out; a release a "
                 "few per cent longer or shorter may end either way",
    "capture-saturates": "the quantizer orbit the release is likeliest caught on saturates the motor (K * "
                         "capture_amplitude > tau_max): the capture criterion assumes a linear loop there and its "
                         "capture_probability is not calibrated (README, 'Sweeps'); read predicted_at_rest there with "
                         "care, or lower K or raise tau_max",
}


def flag_warnings(flags: Any) -> tuple:
    """One line per kind of flag raised on any point: how many points, and what to change.

    ``flags``: the ``flags`` column (one ``"a+b"`` string per point), or
    ``{"counts": {kind: points}, "n": points}`` as a sweep counts them block by block.
    """
    if flags is None:
        return ()
    if isinstance(flags, Mapping):
        counts, n = flags["counts"], flags["n"]
    else:
        listed = [str(f).split("+") for f in np.asarray(flags).tolist()]
        counts, n = {k: sum(k in f for f in listed) for k in FLAG_ADVICE}, len(listed)
    out = []
    for kind, advice in FLAG_ADVICE.items():
        hit = int(counts.get(kind, 0))
        if hit:
            out.append(f"{hit} of {n} points flagged {kind}: {advice}")
    return tuple(out)
