"""Paths into a spec: the names a sweep varies (``device.T``, ``environment.k2``, ``scenario.velocity_filter_hz``).

A path is ``SECTION.FIELD``. The hardware sections (``device``, ``motor``,
``brake``, ``encoder``) name their own table; ``operator``, ``environment``
and ``controller`` name the table the scenario refers to (``[scenarios.NAME]
environment = "wall-85"`` makes ``environment.K`` the field ``K`` of
``[environments.wall-85]``); ``scenario`` names the scenario's own table.
:func:`spec_with` writes values into a copy of the parsed tables and loads
them again, so that a swept value gets exactly the checks, defaults and
derived quantities (an active spring's ``k2 = 10 k1``, a stiffness bound's
``2b/((2d+1)T)``) that the same number written in the file would get.
"""
from __future__ import annotations

import copy
import math
from typing import Any, Mapping, Optional

from ..errors import InputError, SpecError
from .schema import HARDWARE_FIELDS

__all__ = ["SpecPath", "resolve_path", "spec_with", "PATH_SECTIONS"]

#: scenario references: path section -> collection of the spec
_REFERENCES = {"operator": "operators", "environment": "environments", "controller": "controllers"}
#: every section a path may start with
PATH_SECTIONS = tuple(HARDWARE_FIELDS) + tuple(_REFERENCES) + ("scenario",)
#: fields the loader reads as integers (a swept 2.0 is written as 2)
_INTEGER_FIELDS = {"delay", "counts_per_rev", "side", "substeps"}
#: fields of which a table holds one or the other
_EXCLUSIVE = {("encoder", "counts_per_rev"): "resolution", ("encoder", "resolution"): "counts_per_rev"}
#: fields that are not numbers (a sweep varies numbers)
_NOT_NUMBERS = {"type", "operator", "environment", "controller", "trajectory", "shape", "hold", "quantizer",
                "description", "times", "torques", "positions", "num", "den"}


class SpecPath(tuple):
    """The key of a path in :attr:`stabkit.spec.Spec.tables`, e.g. ``("environments", "wall-85", "K")``.

    ``text`` is the path as the user wrote it (``"environment.K"``), for messages.
    """

    text: str

    def __new__(cls, keys: tuple, text: str) -> "SpecPath":
        self = super().__new__(cls, keys)
        self.text = text
        return self

    def __getnewargs__(self) -> tuple:  # pickling (sweep workers)
        return (tuple(self), self.text)


def _error(path: str, message: str) -> InputError:
    return InputError("params", f"{path}: {message}")


def resolve_path(spec: Any, scenario: Optional[str], path: str) -> SpecPath:
    """Where ``path`` lives in the spec's tables.

    Parameters
    ----------
    spec : Spec
        The loaded spec (its ``tables``).
    scenario : str or None
        The scenario whose operator, environment, controller and own table
        ``operator.*``, ``environment.*``, ``controller.*`` and ``scenario.*``
        name (None or a name the spec does not define: only hardware paths).
    path : str
        ``SECTION.FIELD``.

    Returns
    -------
    SpecPath

    Raises
    ------
    InputError
        Field ``params``, naming the path: a malformed path, an unknown
        section or hardware field, a section the spec or the scenario does
        not have, a field that is not a number.
    """
    parts = path.split(".")
    if len(parts) != 2 or not all(parts):
        raise _error(path, f"expected SECTION.FIELD with SECTION one of {', '.join(PATH_SECTIONS)}")
    section, field = parts
    if field in _NOT_NUMBERS:
        raise _error(path, f"'{field}' is not a number; a sweep varies numeric fields")
    tables = spec.tables
    if section in HARDWARE_FIELDS:
        if field not in HARDWARE_FIELDS[section]:
            raise _error(path, f"unknown field of [{section}] (expected one of: {', '.join(HARDWARE_FIELDS[section])})")
        if section not in tables:
            raise _error(path, f"the spec has no [{section}] table")
        return SpecPath((section, field), path)
    if section not in _REFERENCES and section != "scenario":
        raise _error(path, f"unknown section '{section}' (expected one of: {', '.join(PATH_SECTIONS)})")
    own = (tables.get("scenarios") or {}).get(scenario) if scenario is not None else None
    if own is None:
        raise _error(path, f"names a table of the scenario, but {scenario!r} is not a [scenarios.NAME] of the spec "
                     "(a built-in scenario is swept by its parameter names, e.g. K and B)")
    if section == "scenario":
        if field in ("duration",):
            raise _error(path, "the duration is the same for every point (use the sweep's duration)")
        return SpecPath(("scenarios", scenario, field), path)
    ref = own.get(section)
    if not ref:
        raise _error(path, f"scenario {scenario!r} has no {section} (its {section} field is not set)")
    return SpecPath((_REFERENCES[section], ref, field), path)


def _as_field_value(key: SpecPath, value: Any) -> Any:
    """The value as the TOML would hold it: integral floats of integer fields as ints."""
    v = float(value)
    if key[-1] in _INTEGER_FIELDS and math.isfinite(v) and v == int(v):
        return int(v)
    return v


def spec_with(spec: Any, values: Mapping[SpecPath, Any]) -> Any:
    """A copy of ``spec`` with the fields at ``values``' paths set, loaded again from its tables.

    Parameters
    ----------
    spec : Spec
        The spec to change (unchanged itself).
    values : mapping
        :class:`SpecPath` (from :func:`resolve_path`) -> number.

    Returns
    -------
    Spec

    Raises
    ------
    InputError
        Field ``params``: the loader refused a value; the message names the
        path, the value and the loader's reason.
    """
    from .loader import spec_from_tables

    data = copy.deepcopy(dict(spec.tables))
    for key, value in values.items():
        table = data
        for k in key[:-1]:
            table = table.setdefault(k, {})
        table[key[-1]] = _as_field_value(key, value)
        other = _EXCLUSIVE.get(tuple(key))
        if other is not None:
            table.pop(other, None)
    try:
        return spec_from_tables(data, spec.source, spec.name, None)
    except SpecError as exc:
        shown = ", ".join(f"{k.text} = {float(v):g}" for k, v in values.items())
        where = f"[{exc.where}] " if exc.where else ""
        raise InputError("params", f"{shown}: the spec would be refused: {where}{exc.message}") from None
