"""The report as plain data: sections of tables, formulas and figures.

The builder fills these from analysis and simulation results; the template
only lays them out. Everything here is text already formatted for display.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence


@dataclasses.dataclass(frozen=True)
class Table:
    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    title: str = ""
    note: str = ""
    numeric: Sequence[int] = (1,)  # right-aligned (number) columns


@dataclasses.dataclass(frozen=True)
class Formula:
    name: str
    mathml: str
    source: str = ""


@dataclasses.dataclass(frozen=True)
class Figure:
    id: str
    svg: str
    caption: str


@dataclasses.dataclass(frozen=True)
class Section:
    id: str
    title: str
    intro: str = ""
    tables: Sequence[Table] = ()
    formulas: Sequence[Formula] = ()
    figures: Sequence[Figure] = ()


@dataclasses.dataclass(frozen=True)
class VerdictRow:
    name: str
    predicted_text: str
    measured_text: str
    tolerance: str
    agree: bool
    detail: str = ""
    status: str = ""  # agree / disagree / not_applicable
    reason: str = ""

    def __post_init__(self) -> None:
        if not self.status:
            object.__setattr__(self, "status", "agree" if self.agree else "disagree")


@dataclasses.dataclass(frozen=True)
class HeadlineLine:
    """One configuration of the hardware in the headline box."""

    name: str
    applies: bool
    value: str  # the largest passive and stable stiffness, with its range
    binds: str  # the limit that binds
    why: str


@dataclasses.dataclass(frozen=True)
class HeadlineBox:
    lines: Sequence[HeadlineLine]
    zwidth: str
    verdicts: str
    verdicts_ok: bool


@dataclasses.dataclass(frozen=True)
class Footer:
    date: str
    command: str
    stabkit_version: str
    versions: Sequence[tuple[str, str]]
    python: str
    spec_sha256: str


@dataclasses.dataclass(frozen=True)
class ReportDocument:
    title: str
    description: str
    spec_source: str
    verdicts: Sequence[VerdictRow]
    sections: Sequence[Section]
    footer: Footer
    headline: HeadlineBox | None = None


_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def fmt(value: Any, unit: str = "", digits: int = 4) -> str:
    """A number for a table: significant digits, units, inf / n/a spelled out."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)) or hasattr(value, "item"):
        x = float(value)
        if math.isnan(x):
            return "n/a"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        text = f"{x:.{digits}g}"
        if "e" in text:
            mant, exp = text.split("e")
            text = f"{mant}×10{str(int(exp)).translate(_SUPERSCRIPT)}"
        text = text.replace("-", "−")
        return f"{text} {unit}".strip()
    return f"{value} {unit}".strip()
