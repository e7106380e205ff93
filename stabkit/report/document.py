"""The report as plain data: sections of tables, formulas and figures.

The builder fills these from analysis and simulation results; the template
only lays them out. Everything here is text already formatted for display.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

from ..validation.formatting import fmt  # noqa: F401  (re-exported: the report's number format)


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
