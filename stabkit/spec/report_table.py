"""The ``[report]`` table of a spec: what ``stabkit report`` adds beyond the standard sections.

::

    [report]
    sweep = { scenario = "virtual-wall", params = ["K=1:60:30", "B=0:0.005:20"], duration = 2.0 }

``sweep`` names a 2-D sweep whose agreement maps (stable, passive) the report
shows: ``scenario`` (a ``[scenarios.NAME]`` of the spec or the built-in
``virtual-wall``), ``params`` (two ``NAME=START:STOP:NUM``, as ``stabkit sweep
--param``) and ``duration`` (simulated time per point [s], optional: the
scenario's). Problems are :class:`~stabkit.errors.SpecError` naming the file,
``report.sweep`` and the field.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping

from ..errors import InputError, SpecError
from .schema import describe_value

#: Fields of ``[report]``.
REPORT_FIELDS = ("sweep",)
#: Fields of ``[report] sweep``: name -> required.
REPORT_SWEEP_FIELDS = {"scenario": True, "params": True, "duration": False}
#: Largest number of points of the report's sweep (it runs on every ``stabkit report``).
MAX_REPORT_POINTS = 10_000
#: Scenario names a sweep accepts without a spec table (as :data:`stabkit.sweep.scenario.SCENARIOS`).
BUILTIN_SWEEPS = ("virtual-wall",)


@dataclasses.dataclass(frozen=True)
class ReportSweep:
    """A sweep the report includes: scenario, two ``NAME=START:STOP:NUM`` axes, duration [s] or None."""

    scenario: str
    params: tuple[str, ...]
    duration: float | None = None


def parse_report(source: str, table: Mapping[str, Any], scenarios: Mapping[str, Any], T: float) -> ReportSweep | None:
    """Validate the spec's ``[report]`` table.

    Parameters
    ----------
    source : str
        The spec's file name (named in errors).
    table : mapping
        The ``[report]`` table as parsed.
    scenarios : mapping
        The spec's scenarios by name (the sweep must name one, or the built-in one).
    T : float
        The sampling period [s] (the sweep's duration is checked against it).

    Returns
    -------
    ReportSweep or None
        The named sweep, or None when the table names none.

    Raises
    ------
    SpecError
        Naming the file, ``[report]`` or ``[report.sweep]`` and the field.
    """
    for key in table:
        if key not in REPORT_FIELDS:
            raise SpecError(source, "report", f"unknown field '{key}' (expected one of: {', '.join(REPORT_FIELDS)})")
    if "sweep" not in table:
        return None
    sw = table["sweep"]
    where = "report.sweep"
    if not isinstance(sw, dict):
        raise SpecError(source, "report", "sweep: expected a table, e.g. sweep = { scenario = \"virtual-wall\", "
                        f"params = [\"K=1:60:30\", \"B=0:0.005:20\"] }}, got {describe_value(sw)}")
    for key in sw:
        if key not in REPORT_SWEEP_FIELDS:
            raise SpecError(source, where, f"unknown field '{key}' (expected one of: {', '.join(REPORT_SWEEP_FIELDS)})")
    for key, required in REPORT_SWEEP_FIELDS.items():
        if required and key not in sw:
            raise SpecError(source, where, f"missing field '{key}'")
    name = sw["scenario"]
    if not isinstance(name, str):
        raise SpecError(source, where, f"scenario: expected a string, got {describe_value(name)}")
    if name not in scenarios and name not in BUILTIN_SWEEPS:
        valid = sorted(scenarios) + [f"{n} (built-in)" for n in BUILTIN_SWEEPS if n not in scenarios]
        raise SpecError(source, where, f"scenario: unknown scenario {name!r} (expected one of: {', '.join(valid)})")
    params = sw["params"]
    if not (isinstance(params, list) and all(isinstance(p, str) for p in params)):
        raise SpecError(source, where, f"params: expected an array of strings NAME=START:STOP:NUM, got "
                        f"{describe_value(params)}")
    if len(params) != 2:
        raise SpecError(source, where, f"params: the report draws 2-D agreement maps: give exactly two "
                        f"NAME=START:STOP:NUM, got {len(params)}")
    from .grid import make_grid  # the syntax of `stabkit sweep --param` (and distinct names)

    try:
        n = make_grid(params).n_points
    except InputError as exc:
        raise SpecError(source, where, f"params: {exc.message}") from None
    if n > MAX_REPORT_POINTS:
        raise SpecError(source, where, f"params: at most {MAX_REPORT_POINTS} points (the sweep runs on every report), "
                        f"got {n}")
    duration = sw.get("duration")
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) or not math.isfinite(duration):
            raise SpecError(source, where, f"duration: expected a number of seconds, got {describe_value(duration)}")
        from .study import check_duration

        try:
            check_duration("duration", float(duration), T)
        except InputError as exc:
            raise SpecError(source, where, f"duration: {exc.message}") from None
        duration = float(duration)
    return ReportSweep(name, tuple(params), duration)
