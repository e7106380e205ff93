"""What a spec file may contain: sections, fields, and their meaning.

The tables ``[device]``, ``[motor]``, ``[brake]`` and ``[encoder]`` are fixed (README,
"Spec files"). Studies add named tables of tables (``[operators.NAME]``,
``[environments.NAME]``, ``[controllers.NAME]``, ``[scenarios.NAME]``) whose
fields are checked by the simulation layer that interprets them.
"""
from __future__ import annotations

from typing import Any

#: Fields of the hardware sections: name -> (spec key -> model argument, required keys).
HARDWARE_FIELDS: dict[str, dict[str, str]] = {
    "device": {"J": "J", "b": "b", "T": "T", "delay": "delay", "coulomb": "coulomb",
               "fractional_delay": "fractional_delay"},
    "motor": {"tau_max": "tau_max", "current_lag": "current_lag"},
    "brake": {"tau_max": "tau_max", "residual": "residual", "viscous": "viscous"},
    "encoder": {"counts_per_rev": "counts_per_rev", "resolution": "quantum"},
}
REQUIRED_FIELDS: dict[str, tuple[str, ...]] = {
    "device": ("J", "b", "T"),
    "motor": ("tau_max",),
    "brake": ("tau_max",),
    "encoder": (),
}
#: Named collections: each holds tables keyed by a user-chosen name.
COLLECTIONS = ("operators", "environments", "controllers", "scenarios")
#: Top-level scalar keys.
TOP_LEVEL_STRINGS = ("title", "description")
#: ``axis = "rotary"`` (default: rad, N m, kg m^2) or ``"linear"`` (m, N, kg).
AXES = ("rotary", "linear")
#: ``[report]``: what the report adds (a named sweep: :mod:`stabkit.spec.report_table`).
REPORT_SECTION = "report"
SECTIONS = tuple(HARDWARE_FIELDS) + COLLECTIONS + (REPORT_SECTION,)


def describe_value(value: Any) -> str:
    """A TOML value as an error message names it: "the string 'x'", "a table"...

    Parameters
    ----------
    value : object
        A value read from a TOML file (bool, str, int, float, dict, list, ...).

    Returns
    -------
    str
        "the boolean true", "the string 'x'", "a table", "an array", "an
        integer of N digits" (16 digits or more), else the type's name and
        the repr ("float 0.5").
    """
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, int) and abs(value) >= 10**15:
        return f"an integer of {len(str(abs(value)))} digits"
    return f"{type(value).__name__} {value!r}"
