"""Parameter sweeps: grids of batched simulations beside the analytic predictions.

``run_sweep(spec, "virtual-wall", ["K=1:200:100", "B=0:0.01:50"])`` runs the
grid locally on all cores (or on a dask.distributed cluster with
``scheduler="tcp://HOST:PORT"``) and returns a :class:`SweepResult` of
per-point summaries: measured ``stable``/``passive`` and the analysis'
``predicted_stable``/``predicted_passive`` (see :mod:`stabkit.sweep.scenario`
for what "measured" means). ``iter_sweep`` runs the same grid block by block
without keeping the rows (``stabkit sweep --csv`` streams them). CLI: ``stabkit sweep``.
"""
import importlib
from typing import Any

#: public name -> the module that defines it, imported on first use, so that importing one submodule
#: (the command's :mod:`~stabkit.sweep.executors`, to fork its worker first) does not import them all
_WHERE = {
    **dict.fromkeys(["Axis", "Grid", "make_grid", "parse_param"], "stabkit.spec.grid"),
    "SweepResult": "stabkit.sweep.result",
    **dict.fromkeys(["SweepBlock", "SweepRun", "estimate_sweep_memory", "iter_sweep", "plan_chunks", "run_chunk",
                     "run_sweep"], "stabkit.sweep.run"),
    **dict.fromkeys(["SCENARIOS", "ScenarioSetup", "get_scenario", "measure_released", "virtual_wall_scenario"],
                    "stabkit.sweep.scenario"),
}

__all__ = ["Axis", "Grid", "make_grid", "parse_param", "SweepResult", "run_sweep", "iter_sweep", "SweepRun",
           "SweepBlock", "run_chunk",
           "estimate_sweep_memory", "plan_chunks", "SCENARIOS", "ScenarioSetup", "get_scenario",
           "measure_released", "virtual_wall_scenario"]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'stabkit.sweep' has no attribute {name!r}")


def __dir__() -> list:
    return sorted(set(globals()) | set(__all__))
