"""Build some of the report's sections in a forked process while this one builds the others.

Drawing and saving the figures (matplotlib's layout, text and SVG writer) is
most of the time of :func:`~.build.build_document`, all in one thread. On a
machine with an idle CPU, :func:`build_sections` forks a child that builds
some sections (their figures' SVG text) while this process builds the
others, and reads the child's sections back through a pipe. The child is a
fork: it sees the computed study as it is, nothing is recomputed or pickled
on the way in, and the SVG text is the same bytes (the ids matplotlib writes
depend on a fixed salt and the figure, not on the process). Anything unusual
(no ``fork`` start method, no idle CPU, ``STABKIT_NO_FORK`` set, the child
failing or too slow) builds every section here, in order, as before.
"""
from __future__ import annotations

import multiprocessing
import os
from typing import Any, Callable, Sequence

__all__ = ["build_sections", "WAIT"]

#: seconds this process waits for the child's sections before it builds them itself
WAIT = 300.0

Builder = Callable[[Any], Any]


def _child(conn: Any, study: Any, builders: Sequence[Builder]) -> None:
    """The child's work: build its sections and send them (or the error) through ``conn``."""
    try:
        conn.send(("ok", [b(study) for b in builders]))
    except BaseException as exc:  # noqa: BLE001 - any failure: the parent builds them itself
        conn.send(("error", repr(exc)))
    finally:
        conn.close()


def _fork_ok() -> bool:
    if os.environ.get("STABKIT_NO_FORK") or "fork" not in multiprocessing.get_all_start_methods():
        return False
    from ..validation.warmup import spare_cpu

    return spare_cpu()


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
    if not there or not _fork_ok():
        return [b(study) for b in here], [b(study) for b in there]
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, study, list(there)), daemon=True)
    try:
        proc.start()
    except OSError:  # no fork (process limit, memory): all here
        return [b(study) for b in here], [b(study) for b in there]
    send.close()  # the child holds the only writing end: its exit ends the pipe
    mine = [b(study) for b in here]
    theirs = None
    try:
        if recv.poll(WAIT):
            status, value = recv.recv()
            theirs = value if status == "ok" else None
    except (EOFError, OSError):  # the child died before it sent anything
        theirs = None
    finally:
        recv.close()
        proc.join(timeout=5.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    if theirs is None:
        theirs = [b(study) for b in there]
    return mine, theirs
