"""Which swept axes share one batched simulation, and which need a spec of their own.

An axis is a scenario parameter name (``K``, ``B``: the names of
:attr:`~stabkit.sweep.scenario.ScenarioSetup.sweepable`) or a path into the
spec (``environment.k2``, ``device.T``: :mod:`stabkit.spec.paths`). A path
whose field is one :data:`~stabkit.simulation.BATCH_PARAMS` parameter of the
run is *batched*: every point of a chunk differs in it and shares one
simulate call. Any other path (the sampling period, the delay, the encoder,
the velocity filter: fields that change the discretisation or the
structure of the loop) is *rebuilt*: the points that share its value form a
group with a spec of its own (:func:`stabkit.spec.paths.spec_with`), and a
group's points are batched together.

A path is batched only after a check: the spec loaded with the path's first
and last value gives a scenario whose simulate parameters
(:func:`stabkit.simulation.setup.scenario_parameters`) differ from the
original ones in that one parameter, by that value, and whose models
differ in nothing else. A field from which the loader derives another
(an active spring's ``k1``, whose ``k2`` defaults to ``10 k1``) fails the
check and is rebuilt, so a sweep point always runs what the same number
written in the spec would run.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Optional, Sequence

import numpy as np

from ..errors import InputError
from ..simulation.setup import scenario_parameters
from ..spec.grid import Axis, Grid
from ..spec.paths import SpecPath, resolve_path, spec_with

__all__ = ["PlannedAxis", "plan_axes", "Group", "make_groups", "MAX_GROUPS", "BATCH_FIELDS"]

#: most groups (distinct values of the rebuilt axes) a sweep may have: each is a spec loaded and a setup built
MAX_GROUPS = 4096

#: (path section, field) -> (model attribute, batch parameter)
BATCH_FIELDS = {
    ("device", "J"): ("J", "J"), ("device", "b"): ("b", "b"), ("device", "coulomb"): ("coulomb", "coulomb"),
    ("motor", "tau_max"): ("tau_max", "tau_max"), ("motor", "current_lag"): ("current_lag", "current_lag"),
    ("brake", "tau_max"): ("tau_max", "brake_tau_max"), ("brake", "residual"): ("residual", "residual"),
    ("brake", "viscous"): ("viscous", "viscous"),
    ("operator", "mass"): ("m_h", "m_h"), ("operator", "damping"): ("b_h", "b_h"),
    ("operator", "stiffness"): ("k_h", "k_h"), ("operator", "theta0"): ("theta0", "theta0"),
    ("operator", "omega0"): ("omega0", "omega0"),
    ("environment", "K"): ("K", "K"), ("environment", "B"): ("B", "B"),
    ("environment", "theta_w"): ("theta_w", "theta_w"),
    ("environment", "k1"): ("k1", "k1"), ("environment", "k2"): ("k2", "k2"),
    ("controller", "B_brake"): ("B_brake", "B_brake"), ("controller", "tau_sat"): ("tau_sat", "tau_sat"),
    ("controller", "k_lim"): ("k_lim", "k_lim"), ("controller", "b_eff"): ("b_eff", "b_eff"),
}
_MODELS = ("device", "motor", "brake", "encoder", "operator", "environment", "controller")


@dataclasses.dataclass(frozen=True)
class PlannedAxis:
    """One axis of a sweep and how it runs.

    Attributes
    ----------
    axis : Axis
        Its values; ``axis.name`` is the name as given (the result's column).
    path : SpecPath or None
        Where it lives in the spec (None: a scenario parameter name).
    batch : str or None
        The simulate batch parameter it sets (None: rebuilt, one group per value).
    """

    axis: Axis
    path: Optional[SpecPath]
    batch: Optional[str]


@dataclasses.dataclass(frozen=True)
class Group:
    """Points that share one scenario setup: ``index`` (flat grid indices, increasing) and its ``setup``."""

    setup: Any
    index: np.ndarray
    values: dict


def _same_but(base: Any, other: Any, section: str, attr: str, name: str, value: float) -> bool:
    """``other`` is ``base`` with only batch parameter ``name`` (model attribute ``attr`` of ``section``) = value."""
    p0 = scenario_parameters(*(getattr(base, m) for m in _MODELS if m != "encoder"))
    p1 = scenario_parameters(*(getattr(other, m) for m in _MODELS if m != "encoder"))
    if p1.get(name) is None or float(p1[name]) != float(value):
        return False
    if {k: v for k, v in p0.items() if k != name} != {k: v for k, v in p1.items() if k != name}:
        return False
    if (base.duration, dict(base.sim_options)) != (other.duration, dict(other.sim_options)):
        return False
    for m in _MODELS:
        a, b = getattr(base, m), getattr(other, m)
        if m == section and a is not None and b is not None and hasattr(b, attr) and dataclasses.is_dataclass(b):
            b = dataclasses.replace(b, **{attr: getattr(a, attr)})
        if a != b:
            return False
    return True


def _check_loads(spec: Any, path: SpecPath, values: Sequence[float], build: Callable[[Any], Any]) -> list:
    """The setups of ``spec`` with ``path`` at each value (the loader's and the scenario's checks name the path)."""
    out = []
    for v in values:
        try:
            out.append(build(spec_with(spec, {path: v})))
        except InputError as exc:
            if exc.field == "params":
                raise
            raise InputError("params", f"{path.text} = {v:g}: {exc.message}") from None
    return out


def plan_axes(spec: Any, scenario: str, base: Any, axes: Sequence[Axis],
              build: Callable[[Any], Any]) -> tuple[PlannedAxis, ...]:
    """Classify the axes of a sweep (batched or rebuilt) and check every value before anything runs.

    Parameters
    ----------
    spec : Spec
        The spec being swept.
    scenario : str
        The scenario's name (what ``operator.*``, ``environment.*`` ... refer to).
    base : ScenarioSetup
        The scenario built from ``spec`` unchanged.
    axes : sequence of Axis
        The grid's axes, names as given.
    build : callable
        ``build(spec) -> ScenarioSetup``: the same scenario of a changed spec.

    Returns
    -------
    tuple of PlannedAxis

    Raises
    ------
    InputError
        Field ``params``: an unknown name or path, a value the loader or the
        scenario refuses, two axes that set the same parameter.
    """
    out, seen = [], {}
    for ax in axes:
        if "." not in ax.name:
            if ax.name not in base.sweepable:
                raise InputError("params", f"{ax.name!r} is not a parameter of this scenario; expected one of "
                                 f"{sorted(base.sweepable)} or a path SECTION.FIELD into the spec (e.g. device.T)")
            planned = PlannedAxis(ax, None, ax.name)
        else:
            path = resolve_path(spec, scenario if scenario in spec.scenarios else None, ax.name)
            planned = _plan_path(spec, base, ax, path, build)
        key = planned.batch or tuple(planned.path)
        if key in seen:
            raise InputError("params", f"{ax.name!r} and {seen[key]!r} set the same parameter")
        seen[key] = ax.name
        out.append(planned)
    return tuple(out)


def _plan_path(spec: Any, base: Any, ax: Axis, path: SpecPath, build: Callable[[Any], Any]) -> PlannedAxis:
    section, field = ax.name.split(".")
    attr, name = BATCH_FIELDS.get((section, field), (None, None))
    ends = [ax.start, ax.stop] if ax.num > 1 else [ax.start]
    if name is not None and name in base.sweepable:
        setups = _check_loads(spec, path, ends, build)
        if all(_same_but(base, s, section, attr, name, v) for s, v in zip(setups, ends)):
            return PlannedAxis(ax, path, name)
    _check_loads(spec, path, list(ax.values), build)  # every value of a rebuilt axis, one at a time
    return PlannedAxis(ax, path, None)


def make_groups(spec: Any, grid: Grid, planned: Sequence[PlannedAxis], base: Any,
                build: Callable[[Any], Any]) -> list[Group]:
    """The points of the grid grouped by the values of the rebuilt axes, each with its setup.

    Parameters
    ----------
    spec : Spec
    grid : Grid
    planned : sequence of PlannedAxis
        From :func:`plan_axes`, in grid order.
    base : ScenarioSetup
        The setup of the unchanged spec (the only group when no axis is rebuilt).
    build : callable
        ``build(spec) -> ScenarioSetup``.

    Returns
    -------
    list of Group
        In the order of their first point.
    """
    rebuilt = [i for i, p in enumerate(planned) if p.batch is None]
    n = grid.n_points
    if not rebuilt:
        return [Group(base, np.arange(n), {})]
    n_groups = math.prod(grid.shape[i] for i in rebuilt)
    if n_groups > MAX_GROUPS:
        names = ", ".join(planned[i].axis.name for i in rebuilt)
        raise InputError("params", f"{names} take {n_groups} combinations of values, each a simulation setup of "
                         f"its own; at most {MAX_GROUPS}")
    sub = np.unravel_index(np.arange(n), grid.shape)
    gid = np.ravel_multi_index([sub[i] for i in rebuilt], [grid.shape[i] for i in rebuilt])
    groups = []
    for g in range(n_groups):
        index = np.flatnonzero(gid == g)
        picks = np.unravel_index(g, [grid.shape[i] for i in rebuilt])
        values = {planned[i].path: float(planned[i].axis.values[k]) for i, k in zip(rebuilt, picks)}
        changed = spec_with(spec, values)
        groups.append(Group(build(changed), index, {p.text: v for p, v in values.items()}))
    return groups
