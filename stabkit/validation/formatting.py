"""Plain-text formatting of numbers and verdicts.

Used by :class:`~stabkit.validation.run.ValidationRun`'s text repr, by its
notebook repr (:mod:`stabkit.validation.formatting_html`) and by the report,
so that a number reads the same everywhere. The report sits above validation
and imports from here, never the other way round (``docs/architecture.md``,
"Import order").
"""
from __future__ import annotations

import math
from typing import Any, Sequence

__all__ = ["fmt", "value_text", "verdict_summary", "verdicts_text"]

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def fmt(value: Any, unit: str = "", digits: int = 4) -> str:
    """A number for a table: significant digits, units, inf / n/a spelled out.

    Parameters
    ----------
    value : float, int, bool, numpy scalar, str or None
        The value. Strings are shown as they are, followed by the unit.
    unit : str
        Unit appended after a space ("" for none).
    digits : int
        Significant digits.

    Returns
    -------
    str
        E.g. ``"1.5×10⁻⁵ N m"``, ``"∞"``, ``"n/a"``, ``"yes"``.

    Examples
    --------
    >>> fmt(1.5e-5, "N m")
    '1.5×10⁻⁵ N m'
    >>> fmt(float("inf")), fmt(None), fmt(True)
    ('∞', 'n/a', 'yes')
    """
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


def value_text(value: Any, unit: str) -> str:
    """A verdict's predicted or measured value for display: strings as they are, numbers by :func:`fmt`.

    Parameters
    ----------
    value : float or bool or str
        ``Verdict.predicted`` or ``Verdict.measured``.
    unit : str
        ``Verdict.unit``.

    Returns
    -------
    str
    """
    if isinstance(value, str):
        return value
    return fmt(value, unit)


def verdict_summary(verdicts: Sequence[Any]) -> str:
    """One line: how many applicable predictions the simulations confirmed.

    Parameters
    ----------
    verdicts : sequence of Verdict

    Returns
    -------
    str
        E.g. ``"26 of 27 predictions confirmed, 1 not applicable"``.
    """
    status = [v.status for v in verdicts]
    n_na = status.count("not_applicable")
    na = f", {n_na} not applicable" if n_na else ""
    return f"{status.count('agree')} of {len(verdicts) - n_na} predictions confirmed{na}"


_MARK = {"agree": "ok", "disagree": "NO", "not_applicable": "n/a"}


def verdicts_text(verdicts: Sequence[Any], title: str = "") -> str:
    """The verdict table as plain text (the text fallback of the notebook repr).

    Parameters
    ----------
    verdicts : sequence of Verdict
    title : str
        First line, e.g. the spec's source ("" for none).

    Returns
    -------
    str
        One line per verdict (mark, name, predicted and measured values) and
        the :func:`verdict_summary` line.
    """
    lines = [title] if title else []
    for v in verdicts:
        if v.status == "not_applicable":
            lines.append(f"  n/a {v.name}: {v.reason}")
        else:
            lines.append(f"  {_MARK[v.status]:<3} {v.name}: predicted {value_text(v.predicted, v.unit)}, "
                         f"measured {value_text(v.measured, v.unit)} ({v.tolerance})")
    lines.append(verdict_summary(verdicts))
    return "\n".join(lines)
