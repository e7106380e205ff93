"""Agreement maps of a 2-D sweep, drawn on a matplotlib axes (``SweepResult.plot``).

Each grid point is coloured by which of simulation and analysis calls it
bounded (at rest, passive), and the exact linear boundary (dotted) and the
predicted boundaries of ``bounded`` (dashed) and ``at_rest`` (solid) are
drawn over it;
:mod:`stabkit.report.sweep_maps` lays these maps out for the report and for
``stabkit sweep --html/--png``.
"""
from __future__ import annotations

import re
import textwrap
from typing import Any

from ..models.units import Units

__all__ = ["KINDS", "MAP_KINDS", "CATEGORIES", "axis_label", "draw_map", "draw_boundaries", "legend_handles",
           "boundary_handles"]

#: the maps drawn, in order (``stable`` is ``at_rest`` and has no map of its own)
KINDS = ("bounded", "at_rest", "passive")
#: kinds a map can be drawn of
MAP_KINDS = KINDS + ("stable",)
#: code = 2 * simulated + predicted -> (colour, legend text)
CATEGORIES = (
    ("#dddddd", "neither (both say no)"),
    ("#d62728", "analysis only (simulation says no)"),
    ("#ff7f0e", "simulation only (analysis says no)"),
    ("#1f77b4", "both (simulation and analysis)"),
)


#: Labels of the wall's parameters as the report's (K, B) plane names them.
_LABELS = {"K": "virtual stiffness [N m/rad]", "B": "virtual damping [N m s/rad]"}


#: colours of the points where no analysis applies (a null prediction): simulation says no, yes
NO_PREDICTION = (("#ffffff", "no prediction or undecided (simulation says no)"),
                 ("#bcd6ee", "no prediction or undecided (simulation says yes)"))


def _patch(colour: str, label: str) -> Any:
    from matplotlib.patches import Patch

    return Patch(facecolor=colour, edgecolor="0.3", label=label)


#: labels of spec fields that are no batch parameter, for axes of paths (``device.T``)
_FIELD_LABELS = {"T": "sampling period [s]", "delay": "delay [samples]", "fractional_delay": "fractional delay [s]",
                 "velocity_filter_hz": "velocity filter corner [Hz]", "counts_per_rev": "encoder counts per revolution",
                 "resolution": "encoder step [rad]", "substeps": "sub-steps per sample"}


def legend_handles() -> list:
    """One patch per category, for a legend (the same four colours in every map)."""
    return [_patch(c, lab) for c, lab in CATEGORIES]


#: predicted boundaries drawn over the maps: column -> (line style, legend text)
BOUNDARIES = {"linear_stable": (":", "linear stability boundary (exact)"),
              "predicted_bounded": ("--", "predicted boundary of bounded (linear, with saturation)"),
              "predicted_at_rest": ("-", "predicted boundary of at rest (describing functions, friction)")}


def boundary_handles(result: Any = None) -> list:
    """Legend lines of the predicted boundaries (of those ``result`` has, when given)."""
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="k", ls=ls, lw=1.4, label=lab) for col, (ls, lab) in BOUNDARIES.items()
            if result is None or col in result.points]


def draw_boundaries(ax: Any, result: Any) -> None:
    """Contour the linear boundary and the predicted ``bounded`` / ``at_rest`` columns (where they change)."""
    import numpy as np

    (_, v0), (_, v1) = result.axes.items()
    for col, (ls, _) in BOUNDARIES.items():
        if col not in result.points:
            continue
        # the edge of the region predicted "yes": a null prediction (no analysis applies, or undecided:
        # stabkit/sweep/capture.py) is outside it, and its cells show in their own colours
        z = np.array([v is not None and bool(v) for v in result.grid(col).ravel()], float).reshape(result.shape)
        if z.min() < 0.5 < z.max() and len(v0) > 1 and len(v1) > 1:
            ax.contour(np.asarray(v1), np.asarray(v0), z, levels=[0.5], colors="k", linestyles=ls, linewidths=1.4)


def axis_label(name: str, units: Units = Units()) -> str:
    """``"wall stiffness K [N m/rad]"`` for a swept parameter (its description in the simulator)."""
    from ..simulation.simulate import BATCH_PARAMS

    desc = _LABELS.get(name) or BATCH_PARAMS.get(name, ("", ""))[1]
    if "." in name:  # a path into the spec: its batch parameter's description, or the field's own
        from .plan import BATCH_FIELDS

        section, _, field = name.partition(".")
        batch = BATCH_FIELDS.get((section, field), (None, None))[1]
        desc = BATCH_PARAMS[batch][1] if batch else _FIELD_LABELS.get(field, "")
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


def draw_map(ax: Any, result: Any, kind: str = "at_rest", units: Units = Units(), legend: bool = True,
             legend_fontsize: Any = None, **mesh_kw: Any) -> Any:
    """Draw the agreement map of ``kind`` (``"bounded"``, ``"at_rest"``, ``"passive"``) on ``ax``.

    The linear boundary (dotted) and the predicted boundaries of bounded
    (dashed) and at rest (solid) are drawn over the ``bounded`` and
    ``at_rest`` maps.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    result : SweepResult
        A 2-D sweep.
    kind : {"bounded", "at_rest", "passive", "stable"}
    units : Units
        Labels of the axis (linear devices read m, N).
    legend : bool
        The four categories below the axes (a figure of several maps draws
        one legend for all instead).
    legend_fontsize : optional
        matplotlib font size of the legend (default: rcParams).
    **mesh_kw
        matplotlib properties of the map's ``pcolormesh`` (``alpha``, ``edgecolors``...).

    Returns
    -------
    matplotlib.collections.QuadMesh
        The map's mesh.
    """
    from matplotlib.colors import ListedColormap

    from ..errors import InputError

    if kind not in MAP_KINDS or kind not in result.points:
        have = [k for k in MAP_KINDS if k in result.points]
        raise InputError("kind", f"expected one of {have}, got {kind!r}")
    _check_2d(result)
    import numpy as np

    sim = result.grid(kind).astype(int)
    raw = result.grid(f"predicted_{kind}")
    known = (np.vectorize(lambda x: x is not None, otypes=[bool])(raw) if raw.dtype == object
             else np.ones(raw.shape, bool))
    ana = np.where(known, raw, False).astype(int)
    code = np.where(known, 2 * sim + ana, len(CATEGORIES) + sim)  # null: no analysis applies there
    (n0, v0), (n1, v1) = result.axes.items()
    cmap = ListedColormap([c for c, _ in CATEGORIES] + [c for c, _ in NO_PREDICTION])
    mesh = ax.pcolormesh(v1, v0, code, **{"cmap": cmap, "vmin": -0.5, "vmax": len(CATEGORIES) + 1.5,
                                          "shading": "nearest", **mesh_kw})
    if kind != "passive":
        draw_boundaries(ax, result)
    ax.set_xlabel(axis_label(n1, units))
    # a path's label ("active spring decompression stiffness environment.k2 [N m/rad]") outgrows a panel's
    # height: two lines
    ax.set_ylabel(textwrap.fill(axis_label(n0, units), 34))
    agree = result.agreement.get(kind)
    ax.set_title(f"{kind.replace('_', ' ')}" + (f" ({100 * agree:.1f} % agree)" if agree is not None else ""))
    if legend:
        extra = [] if known.all() else [_patch(*c) for c in NO_PREDICTION]
        ax.legend(handles=legend_handles() + extra + (boundary_handles(result) if kind != "passive" else []),
                  loc="upper center", bbox_to_anchor=(0.5, -0.18), ncols=2,
                  fontsize=legend_fontsize, title=f"who calls the point {kind.replace('_', ' ')}", title_fontsize=legend_fontsize)
    return mesh


