"""What every ``.plot()`` of stabkit shares: the axes it draws on and the handle it returns.

Every result draws itself with ``result.plot(ax=None, **kwargs)``, as
python-control's plots and scikit-learn's displays do: ``ax`` is the
matplotlib Axes to draw on (a new figure when ``None``), the keyword
arguments go to matplotlib for the result's main curve (``color``, ``lw``,
``label``...), and the return value is a :class:`PlotHandle` holding the axes,
the main curve's artists and the figure. matplotlib is imported only when a
plot is drawn: no analysis or simulation imports it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["PlotHandle", "axes_or_new", "merged"]


def axes_or_new(ax: Any = None, **subplots_kw: Any) -> Any:
    """``ax`` itself, or the Axes of a new figure (``plt.subplots(**subplots_kw)``) when it is ``None``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes or None
        Where to draw.
    **subplots_kw
        For the new figure (``figsize``, ``layout``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, new = plt.subplots(**subplots_kw)
    return new


def merged(defaults: dict[str, Any], kwargs: dict[str, Any]) -> dict[str, Any]:
    """The style of a main curve: ``defaults`` overridden by the caller's keyword arguments.

    matplotlib's aliases count as the same property (``lw`` overrides a
    default ``linewidth`` and the reverse, ``c`` a ``color``, ``ls`` a
    ``linestyle``), so that a caller's choice never meets a default under
    another name (which matplotlib refuses).
    """
    aliases = {"lw": "linewidth", "c": "color", "ls": "linestyle", "ms": "markersize", "mfc": "markerfacecolor",
               "mec": "markeredgecolor", "ec": "edgecolor", "fc": "facecolor"}

    def canon(key: str) -> str:
        return aliases.get(key, key)

    given = {canon(k) for k in kwargs}
    out = {k: v for k, v in defaults.items() if canon(k) not in given}
    out.update(kwargs)
    return out


@dataclass
class PlotHandle:
    """What a ``.plot()`` drew: the axes, the main curve's artists and the figure.

    Attributes
    ----------
    axes : matplotlib.axes.Axes
        The axes drawn on (the first, where a plot uses a twin axis too).
    lines : list
        The artists of the result's main curve (those the keyword arguments styled).
    figure : matplotlib.figure.Figure
        The figure of ``axes``.
    twin : matplotlib.axes.Axes or None
        A second y axis, where the plot has one (the torques of a simulation).

    Any other attribute is the axes' (``handle.get_title()``,
    ``handle.set_xlim(...)``), so that code written for plots that returned
    the Axes keeps working.
    """

    axes: Any
    lines: list = field(default_factory=list)
    twin: Any = None

    @property
    def figure(self) -> Any:
        return self.axes.figure

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name in ("axes", "lines", "twin"):
            raise AttributeError(name)
        return getattr(self.axes, name)
