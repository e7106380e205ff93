"""A verdict: one analytic prediction beside its simulated measurement."""
from __future__ import annotations

import dataclasses
import math
from typing import Any


AGREE, DISAGREE, NOT_APPLICABLE = "agree", "disagree", "not_applicable"
STATUSES = (AGREE, DISAGREE, NOT_APPLICABLE)


@dataclasses.dataclass(frozen=True)
class Verdict:
    """One row of the validation table.

    Parameters
    ----------
    name : str
        What is compared, e.g. ``"stability limit K_max, B=0, d=0"``.
    predicted, measured : float or bool or str
        The analytic value and the value the simulation measured.
    tolerance : str
        The agreement criterion in words, e.g. ``"0.5 % relative"``.
    agree : bool
        Whether the measurement meets the prediction within the tolerance.
    unit : str
        Unit of predicted / measured ("" for booleans).
    detail : str
        One sentence on how the measurement was made.
    status : str
        ``"agree"``, ``"disagree"`` or ``"not_applicable"``; by default
        derived from ``agree``. When given, ``agree`` is derived from it
        (a check that does not apply to the device is not a failure:
        ``agree`` is True for ``"not_applicable"``).
    reason : str
        Why a check does not apply (for ``"not_applicable"``).
    """

    name: str
    predicted: Any
    measured: Any
    tolerance: str
    agree: bool = True
    unit: str = ""
    detail: str = ""
    status: str = ""
    reason: str = ""

    def __post_init__(self) -> None:
        if not self.status:
            object.__setattr__(self, "status", AGREE if self.agree else DISAGREE)
        elif self.status not in STATUSES:
            raise ValueError(f"status must be one of {', '.join(STATUSES)}, got {self.status!r}")
        object.__setattr__(self, "agree", self.status != DISAGREE)

    @property
    def applicable(self) -> bool:
        return self.status != NOT_APPLICABLE

    def as_dict(self) -> dict[str, Any]:
        """The CLI contract's row: name, predicted, measured, tolerance, agree (+ unit, detail).

        Returns
        -------
        dict
            JSON-ready (numpy scalars as Python numbers, non-finite as None).
        """
        return {
            "name": self.name,
            "predicted": _plain(self.predicted),
            "measured": _plain(self.measured),
            "tolerance": self.tolerance,
            "agree": bool(self.agree),
            "unit": self.unit,
            "detail": self.detail,
            "status": self.status,
            "reason": self.reason,
        }


def relative_verdict(name: str, predicted: float, measured: float, rel_tol: float, unit: str = "", detail: str = "") -> Verdict:
    """Verdict that agrees when ``|measured - predicted| <= rel_tol * |predicted|``.

    Parameters
    ----------
    name : str
        What is compared.
    predicted, measured : float
        The analytic and the simulated value (a non-finite one disagrees).
    rel_tol : float
        Relative tolerance, e.g. 0.005 for 0.5 %.
    unit : str
        Unit of both values.
    detail : str
        How the measurement was made.

    Returns
    -------
    Verdict

    Examples
    --------
    >>> relative_verdict("K_max", 25.0, 25.1, 0.005, "N m/rad").agree
    True
    """
    ok = bool(
        math.isfinite(predicted)
        and math.isfinite(measured)
        and abs(measured - predicted) <= rel_tol * abs(predicted)
    )
    return Verdict(name, predicted, measured, f"{rel_tol * 100:g} % relative", ok, unit, detail)


def not_applicable(name: str, reason: str) -> Verdict:
    """A check the device does not support, listed so the table stays complete.

    Parameters
    ----------
    name : str
        The check.
    reason : str
        Why it does not apply (e.g. ``"no [brake]"``).

    Returns
    -------
    Verdict
        With ``status = "not_applicable"`` (not a failure).
    """
    return Verdict(name, "n/a", "n/a", "n/a", True, status=NOT_APPLICABLE, reason=reason)


def _plain(v: Any) -> Any:
    if hasattr(v, "item") and callable(v.item):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
