"""The report's sections built in a forked child: the same page as one process, and safe fall-backs.

The page made with the child (forced on) is compared with the page made in
one process (``STABKIT_NO_FORK``), byte for byte, on the embedded bench and
on a device without a brake; a child that raises, dies or hangs leaves the
sections to the parent.
"""
from __future__ import annotations

import os

import pytest

from stabkit.report import make_report_html, parallel
from stabkit.spec import load_default, parse_spec
from stabkit.validation import warmup
from stabkit.validation.study import run_study

from devices import SMALL_DEVICE_TOML

SMALL = SMALL_DEVICE_TOML + "[motor]\ntau_max = 0.5\n[encoder]\ncounts_per_rev = 4000\n"


def forking(m, fork: bool) -> None:
    """Through the monkeypatch context ``m``: forked children on (whatever the load) or off."""
    m.setattr(warmup, "spare_cpu", lambda: True)
    # earlier tests of the session may have launched numba's thread pool; these children run serial kernels
    m.setattr(warmup, "_fork_safe", lambda: True)
    if fork:
        m.delenv("STABKIT_NO_FORK", raising=False)
    else:
        m.setenv("STABKIT_NO_FORK", "1")


def _page(study, fork: bool, monkeypatch) -> str:
    with monkeypatch.context() as m:
        forking(m, fork)
        return make_report_html(study, date="fixed")


@pytest.mark.parametrize("spec", ["bench", "small"])
def test_forked_sections_give_the_same_page(spec, monkeypatch, tmp_path):
    s = load_default() if spec == "bench" else parse_spec(SMALL, "small.toml", "small")
    study = run_study(s)
    real, mark = warmup._forked_main, tmp_path / "child-pid"
    monkeypatch.setattr(warmup, "_forked_main", lambda *a: (mark.write_text(str(os.getpid())), real(*a)))
    forked = _page(study, True, monkeypatch)
    # the sections really were built in another process
    assert mark.exists() and int(mark.read_text()) != os.getpid()
    assert forked == _page(study, False, monkeypatch)


def _builders(parent: int):
    def a(study):
        return ("a", study)

    def raising_in_child(study):
        if os.getpid() != parent:
            raise RuntimeError("only in the child")
        return ("b", study)

    def dying_in_child(study):
        if os.getpid() != parent:
            os._exit(7)
        return ("c", study)

    return a, raising_in_child, dying_in_child


@pytest.mark.parametrize("which", [1, 2])
def test_a_failing_child_leaves_its_sections_to_the_parent(which, monkeypatch):
    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.delenv("STABKIT_NO_FORK", raising=False)
    b = _builders(os.getpid())
    here, there = parallel.build_sections(7, [b[0]], [b[0], b[which]])
    assert here == [("a", 7)]
    assert there == [("a", 7), ("bc"[which - 1], 7)]


def test_a_child_that_hangs_is_stopped(monkeypatch):
    import time

    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.delenv("STABKIT_NO_FORK", raising=False)
    monkeypatch.setattr(warmup, "FORK_WAIT", 0.5)
    parent = os.getpid()

    def slow(study):
        if os.getpid() != parent:
            time.sleep(60)
        return study * 2

    t0 = time.perf_counter()
    assert parallel.build_sections(3, [], [slow]) == ([], [6])
    assert time.perf_counter() - t0 < 20


def test_no_idle_cpu_means_no_child(monkeypatch):
    monkeypatch.setattr(warmup, "spare_cpu", lambda: False)
    monkeypatch.setattr(warmup.multiprocessing, "get_context",
                        lambda *a: pytest.fail("forked without an idle CPU"))
    assert parallel.build_sections(1, [lambda s: s + 1], [lambda s: s + 2]) == ([2], [3])


# --------------------------------------------------------------------------- the study's analyses in a child
def _study_page(spec, fork: bool, monkeypatch, sabotage: bool = False) -> str:
    from stabkit.validation import study as S

    with monkeypatch.context() as m:
        forking(m, fork)
        m.setattr(warmup, "start", lambda: None)  # kernels compiled: no warm-up child
        if sabotage:  # the analyses fail in the child only: the parent computes them itself
            parent, real = os.getpid(), S._analyses

            def analyses(*a):
                if os.getpid() != parent:
                    raise RuntimeError("only in the child")
                return real(*a)
            m.setattr(S, "_analyses", analyses)
        steps = []
        study = run_study(spec, progress=steps.append)
        m.setenv("STABKIT_NO_FORK", "1")  # the sections in one process: only the study differs
        return make_report_html(study, date="fixed"), steps


def test_analyses_in_a_child_give_the_same_study(monkeypatch, tmp_path):
    spec = load_default()
    one, steps_one = _study_page(spec, False, monkeypatch)
    real, mark = warmup._forked_main, tmp_path / "child-pid"
    monkeypatch.setattr(warmup, "_forked_main", lambda *a: (mark.write_text(str(os.getpid())), real(*a)))
    forked, steps_forked = _study_page(spec, True, monkeypatch)
    assert mark.exists() and int(mark.read_text()) != os.getpid()  # the analyses ran in another process
    assert forked == one
    assert sorted(steps_forked) == sorted(steps_one)  # the progress bar still counts every step
    assert _study_page(spec, True, monkeypatch, sabotage=True)[0] == one


def test_no_fork_while_another_thread_runs(monkeypatch):
    import threading

    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.delenv("STABKIT_NO_FORK", raising=False)
    monkeypatch.setattr(warmup, "_numba_pool_launched", lambda: True)
    assert warmup.fork_call(lambda: 5) is None  # numba's thread pool: never
    # (earlier tests of the session may have launched it: only the threads are tested below)
    monkeypatch.setattr(warmup, "_numba_pool_launched", lambda: False)
    stop = threading.Event()

    class TMonitor(threading.Thread):  # what tqdm's monitor thread's class is called
        pass

    main, real_enumerate = threading.current_thread(), threading.enumerate
    for cls, forks in ((threading.Thread, False), (TMonitor, True)):
        t = cls(target=stop.wait, daemon=True)
        t.start()
        # only this thread beside the main one: threads earlier tests of the session left running (a dask
        # client's, a pool's) would refuse the fork whatever this test starts
        monkeypatch.setattr(threading, "enumerate", lambda t=t: [main, t])
        try:
            job = warmup.fork_call(lambda: 5)
            assert (job is not None) == forks
            if job is not None:
                assert job.result() == (True, 5)
        finally:
            monkeypatch.setattr(threading, "enumerate", real_enumerate)
            stop.set()
            t.join()
            stop.clear()


@pytest.mark.parametrize("module", ["ipykernel", "zmq"])
def test_no_fork_in_a_jupyter_kernel(monkeypatch, module):
    """A kernel's ZeroMQ I/O threads are invisible to ``threading``: a fork there hung until FORK_WAIT
    (examples/zwidth.ipynb took 307 s instead of 9 s)."""
    import sys
    import types

    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.delenv("STABKIT_NO_FORK", raising=False)
    monkeypatch.setattr(warmup, "_numba_pool_launched", lambda: False)
    monkeypatch.setitem(sys.modules, module, types.ModuleType(module))
    assert warmup.fork_call(lambda: 5) is None
    monkeypatch.delitem(sys.modules, module)
    job = warmup.fork_call(lambda: 5)
    if job is not None:  # the session's other threads may refuse it anyway; never the kernel's modules alone
        assert job.result() == (True, 5)
