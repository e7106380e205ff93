"""Notebook HTML of the validation results (as xarray's ``formatting_html``).

The stylesheet is read once (:func:`_load_css`, cached) and every selector
is scoped under ``.stabkit-verdicts``: the repr styles itself, never the
notebook around it. The page CSS of the report (``stabkit/report/style.css``)
is not used here. A ``<pre>`` with the plain-text table comes first and is
hidden by that stylesheet, so a front end that strips ``<style>`` (an
untrusted notebook, a static viewer) still shows something readable.
"""
from __future__ import annotations

import functools
import html
import uuid
from importlib import resources
from typing import Any, Sequence

from .formatting import value_text, verdict_summary, verdicts_text

__all__ = ["verdicts_html"]


@functools.lru_cache(maxsize=None)
def _load_css() -> str:
    return resources.files("stabkit.validation").joinpath("static/verdicts.css").read_text("utf-8")


_FILTERS = (("all", "all"), ("disagree", "disagree"), ("na", "not applicable"), ("agree", "agree"))


def _row(v: Any) -> str:
    e = html.escape
    if v.status == "not_applicable":
        note, result = f"Not applicable: {e(v.reason)}", "<span class='stabkit-na'>– n/a</span>"
    else:
        note = f"Tolerance: {e(v.tolerance)}" + (f". Method: {e(v.detail)}" if v.detail else "")
        result = ("<span class='stabkit-yes'>✓ agree</span>" if v.agree
                  else "<span class='stabkit-no'>✗ disagree</span>")
    return (f"<tr class='stabkit-status-{v.status}'><td><details><summary>{e(v.name)}</summary>"
            f"<p class='stabkit-note'>{note}</p></details></td>"
            f"<td class='stabkit-num'>{e(value_text(v.predicted, v.unit))}</td>"
            f"<td class='stabkit-num'>{e(value_text(v.measured, v.unit))}</td><td>{result}</td></tr>")


def verdicts_html(verdicts: Sequence[Any], title: str = "") -> str:
    """The verdict table as a self-contained, self-scoped HTML fragment.

    Parameters
    ----------
    verdicts : sequence of Verdict
    title : str
        Heading of the text fallback (e.g. the spec's source).

    Returns
    -------
    str
        ``<div class="stabkit-verdicts">`` with the scoped ``<style>``, the
        hidden text fallback, the summary line, a filter made of radio
        buttons (no JavaScript) and one table row per verdict.
    """
    uid = uuid.uuid4().hex[:12]  # ids unique per repr: several tables may share a notebook
    filters = "".join(
        f"<input type='radio' name='stabkit-vf-{uid}' id='stabkit-vf-{uid}-{key}' class='stabkit-vf-{key}'"
        f"{' checked' if key == 'all' else ''}><label for='stabkit-vf-{uid}-{key}'>{label}</label>"
        for key, label in _FILTERS)
    rows = "".join(_row(v) for v in verdicts)
    return (f"<div class='stabkit-verdicts'><style>{_load_css()}</style>"
            f"<pre class='stabkit-text-repr-fallback'>{html.escape(verdicts_text(verdicts, title))}</pre>"
            f"<p class='stabkit-summary'>{html.escape(verdict_summary(verdicts))}</p>"
            f"<div class='stabkit-filter'>{filters}<table class='stabkit-table'><thead><tr><th>Prediction</th>"
            f"<th class='stabkit-num'>Predicted</th><th class='stabkit-num'>Measured</th><th>Result</th></tr></thead>"
            f"<tbody>{rows}</tbody></table></div></div>")
