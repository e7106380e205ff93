"""The FIFO reader of tests/test_output_targets.py gets every byte written before ``finish()``.

The reader polls with ``select`` (timeout 0.05 s) and stops at the first empty
read after the writer is done. Its thread can be descheduled between a
``select`` that timed out (before the writer came) and its check of the
"writer done" flag; if the writer opens, writes, closes and ``finish()`` sets
the flag in that gap, the stale "nothing ready" must not end the read while
the data sits in the pipe (what strace showed for the lost
``stabkit sweep --csv FIFO`` output, run in-process with ``--workers 1``: the
reader's pselect6 timed out, stabkit opened, wrote and closed the FIFO, and the
reader closed its end without another read).
"""
from __future__ import annotations

import os
import select
import threading
import time

from test_output_targets import SWEEP, FifoReader, through_fifo

DATA = b"K,stable,passive\n" + b"1.0,True,True\n" * 20


def write_fifo(path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY)  # the reader is open: does not block
    try:
        os.write(fd, data)
    finally:
        os.close(fd)


def test_reader_descheduled_after_an_empty_select_still_gets_the_data(tmp_path, monkeypatch):
    """The interleaving forced: every empty ``select`` returns only once the writer has finished."""
    real_select = select.select
    reader: list[FifoReader] = []
    empty_selects = threading.Event()

    def descheduled_select(rlist, wlist, xlist, timeout=None):
        out = real_select(rlist, wlist, xlist, timeout)
        if not out[0] and threading.current_thread() is reader[0]:
            empty_selects.set()
            reader[0].writer_done.wait(10)  # the writer and finish() run before this thread goes on
        return out

    monkeypatch.setattr(select, "select", descheduled_select)
    for i in range(5):
        fifo = tmp_path / f"pipe{i}"
        os.mkfifo(fifo)
        empty_selects.clear()
        r = FifoReader(fifo)
        reader[:] = [r]
        r.start()
        assert empty_selects.wait(10)  # the reader saw "nothing ready" before the writer came
        write_fifo(fifo, DATA)
        assert r.finish() == DATA
        assert not r.is_alive()
    # and a writer that never comes still ends the read at once
    fifo = tmp_path / "no-writer"
    os.mkfifo(fifo)
    r = FifoReader(fifo)
    reader[:] = [r]
    r.start()
    t0 = time.monotonic()
    assert r.finish() == b"" and not r.is_alive() and time.monotonic() - t0 < 2


def test_sweep_to_a_fifo_keeps_its_rows_every_time(capsys, tmp_path):
    """End to end, repeated: 1 run in 10 to 25 lost its rows with the old reader (this loop caught it in 3 of 6)."""
    for i in range(30):
        folder = tmp_path / str(i)
        folder.mkdir()
        data = through_fifo(capsys, folder, *SWEEP, "--csv")
        lines = data.splitlines()
        assert len(lines) == 3 and lines[0].startswith("K,stable,passive"), (i, data)
        assert [ln.split(",")[0] for ln in lines[1:]] == ["1.0", "30.0"]
