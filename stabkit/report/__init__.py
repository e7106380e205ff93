"""Report: study results + verdicts -> one self-contained HTML file."""
from __future__ import annotations

import datetime as _dt
from pathlib import Path

from ..errors import OutputError
from .build import build_document
from .render import render_html

__all__ = ["make_report_html", "write_report", "OutputError"]


def make_report_html(study, command: str = "stabkit report", date: str | None = None) -> str:
    """The report page of a computed :class:`~stabkit.validation.study.Study`."""
    import matplotlib

    from ..validation.warmup import fewer_collections
    from .svg import STYLE

    matplotlib.use("Agg")
    date = date or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    with matplotlib.rc_context(STYLE), fewer_collections():  # the one font scale of every figure
        doc = build_document(study, command, date)
        return render_html(doc)


def write_report(study, path, command: str = "stabkit report", date: str | None = None) -> Path:
    """Render and write to ``path`` (a path, ``-`` or a :class:`stabkit.output.Target`).

    A regular file is replaced atomically (no partial file on error); a FIFO,
    a character device or stdout is written to directly (:mod:`stabkit.output`).
    """
    from ..output import write_output

    target = write_output(path, make_report_html(study, command, date))
    return Path(target.path)
