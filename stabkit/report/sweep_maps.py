"""Agreement maps of a 2-D sweep: where simulation and analysis agree on bounded / at rest / passive.

Drawn from a :class:`~stabkit.sweep.result.SweepResult` (nothing is computed
here): one panel per property the sweep measured, each grid point coloured
by which of the two calls it bounded (at rest, passive), the exact linear
boundary (dotted) and the predicted boundaries of bounded (dashed) and at
rest (solid) over the first two, a legend naming the four colours and the
three lines, and both axes labelled
with the swept parameter and its unit. Used by ``SweepResult.plot``,
``stabkit sweep --html/--png`` and the report's named sweep.
"""
from __future__ import annotations

import html
import io
from typing import Any

import numpy as np

from .document import Figure, fmt
from .svg import STYLE, figure_to_svg, new_figure
from ..models.units import Units
from ..sweep.plot import (CATEGORIES, KINDS, NO_PREDICTION, _check_2d, _patch, axis_label,  # noqa: F401
                          boundary_handles, draw_map, legend_handles)

__all__ = ["KINDS", "CATEGORIES", "axis_label", "draw_map", "maps_figure", "maps_svg", "maps_png", "maps_page"]


def _kinds(result: Any) -> tuple:
    """The maps of this result: bounded, at_rest, passive (a scenario's own: stable, passive).

    Every measured property is drawn, also one no analysis predicts anywhere (all its cells null: the
    simulation's answer alone, white or pale blue).
    """
    have = tuple(k for k in ("bounded", "at_rest", "stable", "passive")
                 if k in result.points and f"predicted_{k}" in result.points)
    kinds = tuple(k for k in KINDS if k in have)
    return kinds if "at_rest" in kinds else tuple(k for k in ("stable", "passive") if k in have)


def _has_null(result: Any, kinds: tuple) -> bool:
    """Does some point of these maps have no prediction (a null cell)?"""
    return any(np.asarray(result.points[f"predicted_{k}"]).dtype == object
               and any(x is None for x in np.asarray(result.points[f"predicted_{k}"]).tolist()) for k in kinds)


def _figure(result: Any, units: Units) -> Any:
    import matplotlib

    _check_2d(result)
    kinds = _kinds(result)
    with matplotlib.rc_context(STYLE):
        fig, axes = new_figure(3.6, 1, len(kinds))
        for ax, kind in zip(np.atleast_1d(axes), kinds):
            draw_map(ax, result, kind, units, legend=False)
        names = " / ".join(k.replace("_", " ") for k in kinds)
        extra = [_patch(*c) for c in NO_PREDICTION] if _has_null(result, kinds) else []
        fig.legend(handles=legend_handles() + extra + boundary_handles(result), loc="outside lower center", ncols=2,
                   fontsize=STYLE["legend.fontsize"], title=f"who calls the point {names} (left to right)",
                   title_fontsize=STYLE["legend.fontsize"])
    return fig


def caption(result: Any, units: Units = Units()) -> str:
    """What the maps show, in words (the sweep's grid, duration and agreement)."""
    axes = ", ".join(f"{axis_label(k, units)} from {fmt(v[0])} to {fmt(v[-1])} ({len(v)} values)"
                     for k, v in result.axes.items())
    a = result.agreement
    kinds = _kinds(result)
    agree = ", ".join(f"{k.replace('_', ' ')} " + ("no prediction" if a.get(k) is None else f"{100 * a[k]:.1f} %")
                      for k in kinds)
    if "at_rest" not in kinds:
        return (f"Sweep of scenario '{result.scenario}': {result.n_points} points ({axes}), {result.duration:g} s "
                f"simulated each, as the scenario runs (operator, controller, environment). Each cell shows whether "
                f"the simulation, the analysis, both or neither call the point "
                f"{' / '.join(k.replace('_', ' ') for k in kinds)} (left to right). Stable: bounded with no sustained "
                f"oscillation in the last quarter (predicted: the exact linear boundary of the device's loop with "
                f"the hand, where the motor alone renders a linear wall); passive: the operator never got energy "
                f"back (predicted: Colgate–Schenkel for a motor-rendered wall, the controller's own bound for "
                f"energy bounding, eq. 11–12, with the displacement observer, and stiffness bounding, eq. 13–14). "
                f"White and pale blue cells: no "
                f"analysis applies "
                f"there (the simulation says no, yes). Agreement, over the points with a prediction: {agree}.")
    return (f"Sweep of scenario '{result.scenario}': {result.n_points} points ({axes}), {result.duration:g} s "
            f"simulated each. Each cell shows whether the simulation, the analysis, both or neither call the point "
            f"{' / '.join(k.replace('_', ' ') for k in kinds)} (left to right). Bounded: no growth in the last quarter "
            f"(predicted: the exact linear boundary, and the motor's saturation cycle, reached within the run); at "
            f"rest: no sustained cycle above the chatter threshold (predicted: describing functions of the quantizer "
            f"and saturation from the release, Coulomb friction, the amplitude's settle time within the first "
            f"three quarters of the run, and, for a linearly stable quantized loop, whether the decaying release is "
            f"caught on an exact orbit of the quantizer; white and pale blue cells: undecided, the simulation says "
            f"no, yes); passive: Colgate–Schenkel, and with Coulomb friction the amplitudes it keeps passive. Lines: "
            f"the exact linear boundary (dotted), the edges of the regions predicted bounded (dashed) and at rest "
            f"(solid). Agreement, over the points with a prediction: {agree}.")


def maps_figure(result: Any, units: Units = Units(), fig_id: str = "fig-sweep") -> Figure:
    """The report's figure of a sweep: both maps side by side."""
    cap = caption(result, units)
    return Figure(fig_id, figure_to_svg(_figure(result, units), title=cap), cap)


def maps_svg(result: Any, units: Units = Units()) -> str:
    """Both maps as one inline ``<svg>`` element."""
    return figure_to_svg(_figure(result, units), title=caption(result, units))


def maps_png(result: Any, units: Units = Units(), dpi: int = 150) -> bytes:
    """Both maps as PNG bytes (:data:`~.svg.WIDTH` inches wide at ``dpi``)."""
    import matplotlib
    import matplotlib.pyplot as plt

    fig = _figure(result, units)
    buf = io.BytesIO()
    with matplotlib.rc_context(STYLE):
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


_PAGE_CSS = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:1.5rem auto;padding:0 1rem;"
             "color:#1a1a1a}svg{width:100%;height:auto}table{border-collapse:collapse}"
             "td,th{padding:.2rem .6rem;border-bottom:1px solid #ccc;text-align:right}th:first-child{text-align:left}")


def _expected(result: Any, kind: str) -> str:
    """The disagreements the capture probabilities expect, as the result words them ("" if none)."""
    text = getattr(result, "expected_text", None)
    return text(kind) if callable(text) else ""


def maps_page(result: Any, units: Units = Units(), command: str = "stabkit sweep") -> str:
    """A self-contained HTML page (no external resources) with the maps and the agreement table."""
    e = html.escape
    a = result.agreement
    rows = "".join(
        f"<tr><th>{k}</th><td>{result.count(k)[0]}</td><td>{result.count(k)[1] if a.get(k) is not None else ''}</td>"
        + (f"<td>{100 * a[k]:.1f} %{e(result.predicted_text(k))}{e(_expected(result, k))}</td><td>{a[f'{k}_sim_only']}</td>"
           f"<td>{a[f'{k}_analysis_only']}</td></tr>" if a.get(k) is not None else
           "<td>no prediction</td><td></td><td></td></tr>")
        for k in _kinds(result))
    warn = "".join(f"<p>warning: {e(w)}</p>" for w in getattr(result, "warnings", ()))
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>sweep {e(result.scenario)}: agreement maps</title><style>{_PAGE_CSS}</style></head><body>"
            f"<h1>Sweep {e(result.scenario)}: simulation against analysis</h1>"
            f"<figure>{maps_svg(result, units)}<figcaption>{e(caption(result, units))}</figcaption></figure>"
            "<table><thead><tr><th></th><th>measured</th><th>predicted</th><th>agreement</th>"
            f"<th>simulation only</th><th>analysis only</th></tr></thead><tbody>{rows}</tbody></table>{warn}"
            f"<p><code>{e(command)}</code></p></body></html>\n")


def sweep_section(study: Any) -> Any:
    """The report's section of the sweep the spec names in ``[report] sweep`` (None without one)."""
    from .document import Section
    from ..models.units import units_of

    result = getattr(study, "sweep", None)
    if result is None:
        return None
    rs = study.spec.report_sweep
    intro = (f"The sweep the spec names in [report]: scenario '{rs.scenario}', "
             + ", ".join(rs.params) + (f", {rs.duration:g} s per point." if rs.duration else "."))
    return Section("sweep", f"Sweep: {result.scenario}", intro, figures=[maps_figure(result, units_of(study.spec))])
