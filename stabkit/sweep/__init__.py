"""Parameter sweeps: grids of batched simulations beside the analytic predictions.

``run_sweep(spec, "virtual-wall", ["K=1:200:100", "B=0:0.01:50"])`` runs the
grid locally on all cores (or on a dask.distributed cluster with
``scheduler="tcp://HOST:PORT"``) and returns a :class:`SweepResult` of
per-point summaries: measured ``stable``/``passive`` and the analysis'
``predicted_stable``/``predicted_passive`` (see :mod:`stabkit.sweep.scenario`
for what "measured" means). ``iter_sweep`` runs the same grid block by block
without keeping the rows (``stabkit sweep --csv`` streams them). CLI: ``stabkit sweep``.
"""
from ..spec.grid import Axis, Grid, make_grid, parse_param
from .result import SweepResult
from .run import SweepBlock, SweepRun, estimate_sweep_memory, iter_sweep, plan_chunks, run_chunk, run_sweep
from .scenario import SCENARIOS, ScenarioSetup, get_scenario, measure_released, virtual_wall_scenario

__all__ = ["Axis", "Grid", "make_grid", "parse_param", "SweepResult", "run_sweep", "iter_sweep", "SweepRun",
           "SweepBlock", "run_chunk",
           "estimate_sweep_memory", "plan_chunks", "SCENARIOS", "ScenarioSetup", "get_scenario",
           "measure_released", "virtual_wall_scenario"]
