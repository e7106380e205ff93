"""Build some of the report's sections in a forked process while this one builds the others.

Drawing and saving the figures (matplotlib's layout, text and SVG writer) is
most of the time of :func:`~.build.build_document`, all in one thread. On a
machine with an idle CPU, :func:`build_sections` forks a child
(:func:`stabkit.validation.warmup.fork_call`) that builds some sections (their
figures' SVG text) while this process builds the others. The child sees the
computed study as it is, and the SVG text is the same bytes (the ids
matplotlib writes depend on a fixed salt and the figure, not on the process).
Anything unusual (no ``fork``, no idle CPU, ``STABKIT_NO_FORK`` set, the
child failing or too slow) builds every section here, as before.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

from ..validation.warmup import fork_call

__all__ = ["build_sections"]

Builder = Callable[[Any], Any]


def build_sections(study: Any, here: Sequence[Builder], there: Sequence[Builder]) -> tuple[list, list]:
    """The sections of ``here`` built in this process, those of ``there`` in a forked child if one helps.

    Parameters
    ----------
    study : Study
        The computed study, passed to every builder.
    here, there : sequence of callables
        Section builders (``study -> Section or None``); ``there`` goes to the child.

    Returns
    -------
    (list, list)
        The sections of ``here`` and of ``there``, each in the order of its builders.
    """
    child = fork_call(lambda: [b(study) for b in there]) if there else None
    mine = [b(study) for b in here]
    ok, theirs = child.result() if child is not None else (False, None)
    return mine, (theirs if ok else [b(study) for b in there])
