"""The result of a sweep: per-point summaries in grid order, their JSON, CSV, HTML and plot."""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..analysis._result import Result
from ..errors import InputError
from ..plotting import PlotHandle, axes_or_new

__all__ = ["SweepResult", "stream_csv"]


# ---------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SweepResult(Result):
    """Per-point summaries of a sweep, in grid order, with the analytic predictions.

    Attributes
    ----------
    scenario : str
    axes : dict
        name -> 1-D array of the axis values (first axis slowest).
    shape : tuple
        Grid shape ``(len(axis0), len(axis1), ...)``.
    duration : float
        Simulated time per point [s].
    n_steps : int
        Controller samples per point.
    points : dict
        Column name -> 1-D array of length ``n_points`` (grid order): the
        swept parameters; the old pair as older files had it, measured
        ``stable`` (= ``at_rest``) and ``passive``, ``predicted_stable`` (=
        ``predicted_at_rest``) and ``predicted_passive``; then the measured
        ``bounded`` and ``at_rest`` and their ``predicted_*``; the scenario's
        other predictions (``linear_stable``, ``gain_margin``, the released
        wall's end state ``predicted_final_bounded`` / ``predicted_final_at_rest``
        and ``predicted_settle_time`` [s] beside the predictions of the run,
        ``flags``: why a point's measurement cannot test its prediction, ""
        when nothing); then its extra measurements (e.g. ``displayed_K``).
        A scenario of its own may report ``stable`` and ``passive`` only.
    columns : tuple
        Column order of ``points``.
    agreement : dict
        Per measured kind (``bounded``, ``at_rest``, ``stable``, ``passive``):
        the fraction of points where simulation and analysis agree;
        ``KIND_sim_only`` / ``KIND_analysis_only``: the number of points that
        only the simulation / only the analysis calls KIND.
    scenario_steps_per_s : float
        Simulated point-samples per second of wall time (points x n_steps / time).
    wall_time : float
        Wall time of the simulation phase [s], from the first chunk's
        submission to the last result (the predictions run in the parent
        meanwhile).
    executor : str
        ``"in-process"``, ``"local"`` or the scheduler address.
    n_workers : int
        Processes (local) or dask workers used; for a local sweep run in
        batches on one process's threads (:mod:`stabkit.sweep.run`), its threads.
    chunk_size : int
        Points per batched simulation.
    n_chunks : int
    memory_estimate : int
        Estimated peak memory of the run [bytes] (parent + local workers).
    warnings : tuple of str
        One line per kind of flag raised on any point (what to change);
        ``stabkit sweep`` prints them on stderr.
    counts : dict
        Per measured kind: (points measured so, points predicted so); what
        the summary shows when the rows were streamed (``points`` empty:
        :func:`stabkit.sweep.iter_sweep`).
    """

    scenario: str
    axes: dict
    shape: tuple
    duration: float
    n_steps: int
    n_points: int
    points: dict
    columns: tuple
    agreement: dict
    scenario_steps_per_s: float
    wall_time: float
    executor: str
    n_workers: int
    chunk_size: int
    n_chunks: int
    memory_estimate: int
    warnings: tuple = ()
    counts: dict = dataclasses.field(default_factory=dict)

    _units = {"duration": "s", "scenario_steps_per_s": "1/s", "wall_time": "s", "memory_estimate": "bytes"}

    def grid(self, column: str) -> np.ndarray:
        """``points[column]`` reshaped to the grid shape."""
        if column not in self.points:
            raise InputError("column", f"unknown column {column!r}; expected one of {list(self.columns)}")
        return np.asarray(self.points[column]).reshape(self.shape)

    def rows(self) -> list:
        """One dict per point (grid order), plain Python values (nan -> None)."""
        cols = []
        for c in self.columns:
            a = np.asarray(self.points[c])
            v = a.tolist()  # Python scalars in one call (not one .item() per cell)
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                for j in np.flatnonzero(~np.isfinite(a)).tolist():
                    v[j] = None
            cols.append(v)
        return [dict(zip(self.columns, vals)) for vals in zip(*cols)]

    def to_json_dict(self) -> dict:
        """The ``stabkit sweep --json`` object."""
        return {
            "scenario": self.scenario,
            "axes": {k: [float(x) for x in v] for k, v in self.axes.items()},
            "shape": list(self.shape),
            "duration": self.duration,
            "n_steps": self.n_steps,
            "n_points": self.n_points,
            "columns": list(self.columns),
            "points": self.rows(),
            "agreement": dict(self.agreement),
            "scenario_steps_per_s": self.scenario_steps_per_s,
            "wall_time": self.wall_time,
            "executor": self.executor,
            "n_workers": self.n_workers,
            "chunk_size": self.chunk_size,
            "memory_estimate": self.memory_estimate,
            "warnings": list(self.warnings),
        }

    def write_csv(self, path) -> None:
        """Write one row per point (header = :attr:`columns`) to ``path``.

        ``path`` is a file name, ``-`` or a :class:`stabkit.output.Target`: a
        regular file is replaced atomically (a symlink is followed, its target
        replaced), a FIFO, character device or stdout is streamed to; on any
        failure or interruption ``path`` is left as it was (:mod:`stabkit.output`).
        """
        from ..output import write_output

        write_output(path, self.csv_chunks())

    def csv_chunks(self, rows_per_chunk: int = 4096):
        """The CSV text (header, then one row per point), in chunks of ``rows_per_chunk`` rows."""
        yield _csv_text([self.columns])
        cols = [np.asarray(self.points[c]) for c in self.columns]
        for lo in range(0, self.n_points, rows_per_chunk):
            yield _csv_rows(cols, lo, min(lo + rows_per_chunk, self.n_points))

    def kinds(self) -> tuple:
        """The measured properties that have a prediction beside them on some point (``agreement``'s keys)."""
        return tuple(k for k in ("bounded", "at_rest", "stable", "passive") if self.agreement.get(k) is not None)

    def _unpredicted(self) -> tuple:
        """The measured properties with a prediction column that is null at every point."""
        return tuple(k for k in ("stable", "passive") if k in self.points and f"predicted_{k}" in self.points
                     and k not in self.kinds())

    def count(self, kind: str) -> tuple:
        """(points the simulation calls ``kind``, points the analysis calls it; null predictions count as not).

        Parameters
        ----------
        kind : str
            One of :meth:`kinds`.

        Returns
        -------
        tuple of int
        """
        if kind in self.counts:
            return tuple(self.counts[kind])
        pred = sum(1 for x in np.asarray(self.points[f"predicted_{kind}"]).tolist() if x)
        return int(np.sum(self.points[kind])), int(pred)

    def predicted_text(self, kind: str) -> str:
        """``", of M points with a prediction"`` when some points of ``kind`` have none, else ``""``."""
        m = self.agreement.get(f"{kind}_predicted_points")
        return "" if m is None else f", of {m} points with a prediction"

    def expected_text(self, kind: str) -> str:
        """``"; N expected from the capture probabilities"`` where the sweep predicts capture, else ``""``.

        The at-rest prediction on a quantized wall is a probability of the release (stabkit/sweep/capture.py):
        this many disagreements are what the probabilities themselves expect.
        """
        e = self.agreement.get(f"{kind}_expected_disagreements")
        return "" if e is None else f"; {e:g} expected from the capture probabilities"

    def as_text(self) -> str:
        """A short human summary."""
        a = self.agreement
        lines = [
            f"sweep {self.scenario}: {self.n_points} points ({' x '.join(f'{k}[{len(v)}]' for k, v in self.axes.items())}), "
            f"{self.duration:g} s each ({self.n_steps} samples)"]
        for k in self.kinds():
            if k == "stable" and "at_rest" in a:
                continue  # the same column as at_rest
            lines.append(f"  measured {k:<9} {self.count(k)[0]}, predicted "
                         f"{self.count(k)[1]}, agreement {a[k]:.1%}{self.predicted_text(k)} (sim only "
                         f"{a[f'{k}_sim_only']}, analysis only {a[f'{k}_analysis_only']}{self.expected_text(k)})")
        for k in self._unpredicted():
            lines.append(f"  measured {k:<9} {int(np.sum(self.points[k]))} of {self.n_points}, no prediction at any "
                         "point (none applies here: README.md, 'Sweeps', and stabkit/sweep/general.py say "
                         "where each does)")
        lines.append(f"  {self.scenario_steps_per_s:.3g} scenario-steps/s, {self.wall_time:.2f} s on {self.n_workers} "
                     f"worker(s) ({self.executor}), {self.n_chunks} chunk(s) of <= {self.chunk_size}")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """Jupyter: the grid, the agreement of simulation and analysis, the throughput."""
        import html

        e = html.escape
        axes = " &times; ".join(f"{e(k)}[{len(v)}] {v[0]:.4g}..{v[-1]:.4g}" for k, v in self.axes.items())
        a = self.agreement
        rows = "".join(
            f"<tr><th style='text-align:left'>{k}</th><td>{self.count(k)[0]}</td>"
            f"<td>{self.count(k)[1]}</td><td>{100 * a[k]:.1f} %{e(self.predicted_text(k))}{e(self.expected_text(k))}</td>"
            f"<td>{a[f'{k}_sim_only']}</td><td>{a[f'{k}_analysis_only']}</td></tr>"
            for k in self.kinds() if not (k == "stable" and "at_rest" in a))
        warn = "".join(f"<p>warning: {e(w)}</p>" for w in self.warnings)
        return (f"<table class='stabkit-result'><caption>sweep {e(self.scenario)}: {self.n_points} points ({axes}), "
                f"{self.duration:g} s each</caption>"
                "<tr><th></th><th>measured</th><th>predicted</th><th>agreement</th><th>simulation only</th>"
                f"<th>analysis only</th></tr>{rows}</table>"
                f"<p>{self.scenario_steps_per_s:.3g} scenario-steps/s, {self.wall_time:.2f} s on {self.n_workers} "
                f"worker(s) ({e(str(self.executor))})</p>{warn}")

    def plot(self, ax: Any = None, kind: str = "at_rest", units: Any = None, **kwargs: Any) -> PlotHandle:
        """Map of agreement for a 2-D grid: analysis vs simulation of ``kind`` (bounded/at_rest/stable/passive).

        Colours: both true, simulation only, analysis only, both false (legend
        below the axes); axes labelled with the parameter and its unit
        (:func:`stabkit.sweep.plot.draw_map`).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        kind : str
            The measured property.
        units : stabkit.models.units.Units, optional
            For a linear axis.
        **kwargs
            matplotlib properties of the map's mesh (``alpha``, ``edgecolors``...).

        Returns
        -------
        PlotHandle
            ``lines``: the mesh.
        """
        from .plot import draw_map
        from ..models.units import Units

        ax = axes_or_new(ax, figsize=(6, 5), layout="constrained")
        mesh = draw_map(ax, self, kind, units or Units(), **kwargs)
        return PlotHandle(ax, [mesh])


def stream_csv(run, rows_per_chunk: int = 4096):
    """The CSV text of a :class:`~stabkit.sweep.run.SweepRun` as its blocks arrive (header first).

    The rows are written in the order the blocks come (grid order unless an
    axis is rebuilt) and none is kept; ``run.result`` holds the summary once
    the text is consumed.

    Parameters
    ----------
    run : SweepRun
        From :func:`stabkit.sweep.iter_sweep`.
    rows_per_chunk : int
        Rows per piece of text.

    Yields
    ------
    str
    """
    header = False
    for block in run:
        if not header:
            yield _csv_text([tuple(block.points)])
            header = True
        cols = [np.asarray(v) for v in block.points.values()]
        n = block.index.size
        for lo in range(0, n, rows_per_chunk):
            yield _csv_rows(cols, lo, min(lo + rows_per_chunk, n))


def _csv_text(rows) -> str:
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf).writerows(rows)
    return buf.getvalue()


def _csv_rows(cols, lo: int, hi: int) -> str:
    return _csv_text([_csv_value(a[i]) for a in cols] for i in range(lo, hi))


def _csv_value(v):
    v = v.item() if hasattr(v, "item") else v
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and not math.isfinite(v):
        return ""
    return repr(v) if isinstance(v, float) else v
