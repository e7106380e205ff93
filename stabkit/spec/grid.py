"""Sweep grids: ``NAME=START:STOP:NUM`` axes and their Cartesian product.

Grid order is C order over the axes in the order given: the first
``--param`` is the slowest-varying index, the last the fastest
(``numpy.meshgrid(..., indexing="ij")`` flattened).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError

__all__ = ["Axis", "Grid", "parse_param", "make_grid"]


@dataclasses.dataclass(frozen=True)
class Axis:
    """One swept parameter: ``num`` values evenly spaced from ``start`` to ``stop`` (inclusive)."""

    name: str
    start: float
    stop: float
    num: int

    @property
    def values(self) -> np.ndarray:
        """``numpy.linspace(start, stop, num)``."""
        return np.linspace(self.start, self.stop, self.num)


def _number(field: str, what: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise InputError(field, f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(x):
        raise InputError(field, f"{what} must be finite, got {text!r}")
    return x


def parse_param(text: str, allowed: Mapping[str, str] | Iterable[str] | None = None) -> Axis:
    """Parse ``NAME=START:STOP:NUM`` (``NUM`` >= 1 integer, ``START <= STOP``).

    Parameters
    ----------
    text : str
        The ``--param`` value, e.g. ``"K=1:200:100"``.
    allowed : iterable of str, optional
        Names the scenario can sweep; others are refused.

    Returns
    -------
    Axis

    Raises
    ------
    InputError
        With field ``params``: malformed text, unknown name, ``NUM < 1``,
        ``START > STOP``, non-finite numbers, or ``NUM == 1`` with
        ``START != STOP``.
    """
    field = "params"
    if not isinstance(text, str) or "=" not in text:
        raise InputError(field, f"expected NAME=START:STOP:NUM, got {text!r}")
    name, _, rng = text.partition("=")
    name = name.strip()
    if not name:
        raise InputError(field, f"missing parameter name in {text!r} (expected NAME=START:STOP:NUM)")
    if allowed is not None:
        allowed = list(allowed)
        if name not in allowed:
            raise InputError(field, f"{name!r} is not a parameter of this scenario; expected one of {sorted(allowed)}")
    parts = rng.split(":")
    if len(parts) != 3:
        raise InputError(field, f"expected {name}=START:STOP:NUM, got {text!r}")
    start = _number(field, f"START of {name}", parts[0].strip())
    stop = _number(field, f"STOP of {name}", parts[1].strip())
    try:
        num = int(parts[2].strip())
    except ValueError:
        raise InputError(field, f"NUM of {name} must be an integer >= 1, got {parts[2].strip()!r}") from None
    if num < 1:
        raise InputError(field, f"NUM of {name} must be >= 1, got {num}")
    if start > stop:
        raise InputError(field, f"START > STOP for {name} ({start:g} > {stop:g})")
    if num == 1 and start != stop:
        raise InputError(field, f"NUM = 1 for {name} needs START == STOP, got {start:g}:{stop:g}")
    return Axis(name, start, stop, num)


@dataclasses.dataclass(frozen=True)
class Grid:
    """Cartesian product of axes (C order: first axis slowest)."""

    axes: tuple

    @property
    def names(self) -> tuple:
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple:
        return tuple(a.num for a in self.axes)

    @property
    def n_points(self) -> int:
        return int(math.prod(self.shape))

    def axis_values(self) -> dict:
        """The values of each axis.

        Returns
        -------
        dict
            name -> 1-D array of its values.
        """
        return {a.name: a.values for a in self.axes}

    def points(self, start: int = 0, stop: int | None = None) -> dict:
        """The parameter values of the points at flat indices ``start:stop`` (grid order).

        Built from the flat index without forming the whole grid, so a chunk
        of a large grid costs only its own size.

        Parameters
        ----------
        start, stop : int
            Flat indices (``stop`` None: to the end).

        Returns
        -------
        dict
            name -> 1-D array of the values at those points.
        """
        stop = self.n_points if stop is None else min(stop, self.n_points)
        idx = np.arange(start, max(start, stop))
        sub = np.unravel_index(idx, self.shape) if self.axes else ()
        return {a.name: a.values[i] for a, i in zip(self.axes, sub)}


    def points_at(self, index: np.ndarray) -> dict:
        """The parameter values of the points at the flat indices ``index`` (any order).

        Parameters
        ----------
        index : numpy.ndarray
            Flat grid indices.

        Returns
        -------
        dict
            name -> 1-D array of the values at those points.
        """
        sub = np.unravel_index(np.asarray(index, dtype=np.intp), self.shape) if self.axes else ()
        return {a.name: a.values[i] for a, i in zip(self.axes, sub)}


def make_grid(params: Sequence[str | Axis], allowed: Mapping[str, str] | Iterable[str] | None = None) -> Grid:
    """Grid from ``NAME=START:STOP:NUM`` texts (or :class:`Axis` objects); names must be distinct.

    Parameters
    ----------
    params : sequence of str or Axis
        One axis each, in grid order (the last varies fastest).
    allowed : mapping or iterable of str, optional
        The parameter names that may be swept (None: any).

    Returns
    -------
    Grid

    Raises
    ------
    InputError
        No axis, a bad axis (see :func:`parse_param`) or a repeated name.
    """
    if not params:
        raise InputError("params", "give at least one NAME=START:STOP:NUM")
    allowed_l = list(allowed) if allowed is not None else None
    axes = []
    for p in params:
        if isinstance(p, Axis):
            if allowed_l is not None and p.name not in allowed_l:
                raise InputError("params", f"{p.name!r} is not a parameter of this scenario; expected one of {sorted(allowed_l)}")
            ax = parse_param(f"{p.name}={p.start!r}:{p.stop!r}:{p.num}", allowed_l)
        else:
            ax = parse_param(p, allowed_l)
        if ax.name in [a.name for a in axes]:
            raise InputError("params", f"{ax.name!r} given twice")
        axes.append(ax)
    return Grid(tuple(axes))
