"""Agreement maps of a 2-D sweep, drawn on a matplotlib axes (``SweepResult.plot``).

Each grid point is coloured by which of simulation and analysis calls it
stable (passive); :mod:`stabkit.report.sweep_maps` lays these maps out for the
report and for ``stabkit sweep --html/--png``.
"""
from __future__ import annotations

import re
from typing import Any

from ..models.units import Units

__all__ = ["KINDS", "CATEGORIES", "axis_label", "draw_map", "legend_handles"]

KINDS = ("stable", "passive")
#: code = 2 * simulated + predicted -> (colour, legend text)
CATEGORIES = (
    ("#dddddd", "neither (both say no)"),
    ("#d62728", "analysis only (simulation says no)"),
    ("#ff7f0e", "simulation only (analysis says no)"),
    ("#1f77b4", "both (simulation and analysis)"),
)


#: Labels of the wall's parameters as the report's (K, B) plane names them.
_LABELS = {"K": "virtual stiffness [N m/rad]", "B": "virtual damping [N m s/rad]"}


def legend_handles() -> list:
    """One patch per category, for a legend (the same four colours in every map)."""
    from matplotlib.patches import Patch

    return [Patch(facecolor=c, edgecolor="0.3", label=lab) for c, lab in CATEGORIES]


def axis_label(name: str, units: Units = Units()) -> str:
    """``"wall stiffness K [N m/rad]"`` for a swept parameter (its description in the simulator)."""
    from ..simulation.simulate import BATCH_PARAMS

    desc = _LABELS.get(name) or BATCH_PARAMS.get(name, ("", ""))[1]
    m = re.fullmatch(r"(.*?)\s*\[(.*)\]", desc)
    if m:
        text = f"{m.group(1)} {name} [{m.group(2)}]"
    else:
        text = f"{desc} {name}".strip()
    return units.text(text)


def _check_2d(result: Any) -> None:
    from ..errors import InputError

    if len(result.shape) != 2:
        raise InputError("params", f"agreement maps need a 2-D grid (two swept parameters), this one has "
                         f"{len(result.shape)} axis{'es' if len(result.shape) != 1 else ''}")


def draw_map(ax: Any, result: Any, kind: str = "stable", units: Units = Units(), legend: bool = True,
             legend_fontsize: Any = None) -> Any:
    """Draw the agreement map of ``kind`` (``"stable"`` / ``"passive"``) on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    result : SweepResult
        A 2-D sweep.
    kind : {"stable", "passive"}
    units : Units
        Labels of the axis (linear devices read m, N).
    legend : bool
        The four categories below the axes (a figure of several maps draws
        one legend for all instead).
    legend_fontsize : optional
        matplotlib font size of the legend (default: rcParams).

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.colors import ListedColormap

    from ..errors import InputError

    if kind not in KINDS:
        raise InputError("kind", f"expected 'stable' or 'passive', got {kind!r}")
    _check_2d(result)
    sim = result.grid(kind).astype(int)
    ana = result.grid(f"predicted_{kind}").astype(int)
    code = 2 * sim + ana
    (n0, v0), (n1, v1) = result.axes.items()
    cmap = ListedColormap([c for c, _ in CATEGORIES])
    ax.pcolormesh(v1, v0, code, cmap=cmap, vmin=-0.5, vmax=3.5, shading="nearest")
    ax.set_xlabel(axis_label(n1, units))
    ax.set_ylabel(axis_label(n0, units))
    agree = result.agreement.get(kind)
    ax.set_title(f"{kind}" + (f" ({100 * agree:.1f} % of points agree)" if agree is not None else ""))
    if legend:
        ax.legend(handles=legend_handles(), loc="upper center", bbox_to_anchor=(0.5, -0.18), ncols=2,
                  fontsize=legend_fontsize, title=f"who calls the point {kind}", title_fontsize=legend_fontsize)
    return ax


