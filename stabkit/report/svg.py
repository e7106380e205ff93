"""Matplotlib figures -> inline SVG text, byte-for-byte reproducible.

A fixed ``svg.hashsalt`` makes the ids matplotlib generates repeatable, and
the ``Date`` metadata is dropped, so the same inputs give the same bytes.

Every figure of the report is drawn at the same width (:data:`WIDTH`
inches) with the same fonts (:data:`STYLE`) and saved without cropping, so
all SVGs share one viewBox width: shown at one CSS width they have one font
scale.
"""
from __future__ import annotations

import io
import re
from typing import Any

_SALT = "stabkit"

#: Width of every report figure [in]; the page shows it at one CSS width.
WIDTH = 7.2
#: The report's one font scale and line style (matplotlib rcParams).
STYLE = {
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "legend.framealpha": 0.95,
    "figure.titlesize": 9.5,
    "mathtext.default": "regular",
}


def figure_to_svg(fig: Any, title: str | None = None) -> str:
    """Serialise ``fig`` to an ``<svg>`` element (no XML prolog) and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    title : str, optional
        Accessible title (``<title>``) for readers and screen readers.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": _SALT, "svg.fonttype": "path", **STYLE}):
        # No bbox_inches="tight": the figure keeps its width, the constrained
        # layout keeps labels and outside legends inside it.
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None})
    plt.close(fig)
    text = buf.getvalue()
    text = text[text.index("<svg") :]
    # Let CSS size the figure: keep the viewBox, drop fixed pt width/height.
    text = re.sub(r'<svg([^>]*?) width="[^"]*" height="[^"]*"', r"<svg\1", text, count=1)
    if title:
        from html import escape

        text = text.replace(">", f"><title>{escape(title)}</title>", 1)
    return text


def new_figure(height: float = 4.0, nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[Any, Any]:
    """A report figure (:data:`WIDTH` wide, :data:`STYLE` fonts) and its axes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    with matplotlib.rc_context(STYLE):
        fig, ax = plt.subplots(nrows, ncols, figsize=(WIDTH, height), layout="constrained", **kw)
    return fig, ax


def legend_outside(ax: Any, where: str = "right", ncols: int = 1, **kw: Any) -> Any:
    """Put ``ax``'s legend outside the plotting area, never on the data.

    ``where`` is ``"right"`` (beside the axes) or ``"below"`` (under the
    x-axis label). The constrained layout makes room for it.
    """
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    if where == "right":
        leg = ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
                        ncols=ncols, fontsize=STYLE["legend.fontsize"], **kw)
    else:
        leg = ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16), borderaxespad=0.0,
                        ncols=ncols, fontsize=STYLE["legend.fontsize"], **kw)
    return leg
