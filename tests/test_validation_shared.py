"""The validation's verdict groups shared with a forked child: the same verdicts and runs as one process.

``validate`` with the child forced on is compared with ``validate`` in one
process (``STABKIT_NO_FORK``): every verdict's dictionary, their order, the
scenario runs (names, order and series) must be equal, and some groups must
really have run in the child. A child that raises or dies leaves its groups
to the parent; the work budget, shared between the two processes, loses no
charge and still refuses an oversized validation.
"""
from __future__ import annotations

import multiprocessing
import os

import numpy as np
import pytest

from stabkit.errors import SpecError
from stabkit.spec import load_default
from stabkit.validation import run as R
from stabkit.validation import warmup

from test_report_parallel import forking


def _validate(spec, fork: bool, monkeypatch, group=None, beside=None):
    with monkeypatch.context() as m:
        forking(m, fork)
        if group is not None:
            m.setattr(R, "_run_group", group)
        return R.validate_beside(spec, beside)


def _same(a, b) -> None:
    assert [v.as_dict() for v in a.verdicts] == [v.as_dict() for v in b.verdicts]
    assert list(a.runs) == list(b.runs)
    for name in a.runs:
        sa, sb = a.runs[name].series, b.runs[name].series
        assert sorted(sa) == sorted(sb) and "theta" in sa
        for key in sa:
            np.testing.assert_array_equal(np.asarray(sa[key]), np.asarray(sb[key]))


@pytest.fixture(scope="module")
def bench():
    return load_default()


@pytest.fixture(scope="module")
def serial(bench):
    mp = pytest.MonkeyPatch()
    try:
        return _validate(bench, False, mp)[0]
    finally:
        mp.undo()


def test_shared_groups_give_the_same_validation(bench, serial, monkeypatch):
    parent, real = os.getpid(), R._run_group
    where = multiprocessing.get_context("fork").Array("i", 64)  # 1: ran in the child

    def group(spec, label, thunk, runs):
        if os.getpid() != parent:
            where[[lbl for lbl, _ in R.validation_tasks(spec)].index(label)] = 1
        return real(spec, label, thunk, runs)

    val, (ok, value) = _validate(bench, True, monkeypatch, group, beside=lambda: "beside")
    assert ok and value == "beside"  # the child computed it, and sent it back
    n = len(R.validation_tasks(bench))
    in_child = sum(where[:n])
    assert 0 < in_child < n  # both processes ran groups
    _same(val, serial)
    # the report's scenarios are the ones one process simulates, in its order
    assert list(val.runs) == [sc for sc in bench.scenarios if sc in serial.runs]


@pytest.mark.parametrize("how", ["raises", "dies"])
def test_a_failing_child_leaves_its_groups_to_the_parent(bench, serial, monkeypatch, how):
    parent, real = os.getpid(), R._run_group

    def group(spec, label, thunk, runs):
        if os.getpid() != parent and label.startswith("passivity"):
            if how == "dies":
                os._exit(3)
            raise RuntimeError("only in the child")
        return real(spec, label, thunk, runs)

    val, (ok, _) = _validate(bench, True, monkeypatch, group)
    assert not ok  # no beside work was given
    _same(val, serial)


def test_the_shared_budget_loses_no_charge():
    budget = warmup.SharedBudget(1e6)
    ctx = multiprocessing.get_context("fork")

    def charge():
        for _ in range(2000):
            budget[0] -= 1.0

    procs = [ctx.Process(target=charge) for _ in range(2)]
    for p in procs:
        p.start()
    charge()
    for p in procs:
        p.join()
        assert p.exitcode == 0
    assert budget[0] == 1e6 - 3 * 2000


def test_a_validation_over_the_budget_is_refused_when_shared(bench, monkeypatch):
    monkeypatch.setattr(R, "VALIDATE_MAX_WORK", 2e5)  # the bench needs about 2.5e7
    with pytest.raises(SpecError, match="cannot run"):
        _validate(bench, True, monkeypatch)


def test_preload_loads_the_specialisations_the_validation_runs():
    """In a new process: after ``preload`` the validation's passivity (general kernel) and forced-response
    (wall kernel) runs add no specialisation: the child of a shared validation inherits the ones it needs."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("from stabkit.validation import warmup; from stabkit.simulation import kernel_numba as KN, "
            "kernel_wall as KW; n = lambda: [len(k._kernel.dispatcher(False).signatures) for k in (KN, KW)]; "
            "warmup.preload(); print(*n()); from stabkit.spec import load_default; "
            "from stabkit.validation.study import damped_device; "
            "from stabkit.validation.passivity_checks import passivity_verdicts; "
            "from stabkit.validation.linear_checks import forced_response_verdict; s = load_default(); "
            "d = damped_device(s); v = passivity_verdicts(d, motor=s.motor, brake=s.brake, n_motions=2); "
            "f = forced_response_verdict(d, 20.0, motor=s.motor); print(*n(), len(v), f.agree)")
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["1", "1", "1", "1", "2", "True"]


def _fork_in_a_pool_worker(_: int) -> bool:
    return warmup.fork_call(lambda: 5) is None


def test_no_fork_in_a_daemonic_process(monkeypatch):
    """A multiprocessing pool's worker (daemonic) may not start children: validate runs there in one process."""
    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.setattr(warmup, "_fork_safe", lambda: True)
    monkeypatch.delenv("STABKIT_NO_FORK", raising=False)
    with multiprocessing.get_context("fork").Pool(1) as pool:
        assert pool.map(_fork_in_a_pool_worker, [0]) == [True]
