"""The blocked sweep kernel (:mod:`stabkit.simulation.kernel_sweep_block`) against the scalar one.

Reference: :func:`stabkit.simulation.kernel_wall._kernel_sweep`, the scalar
ledger-free wall kernel, one member after the other (itself held to
``simulate()`` by tests/test_sweep_lean.py and through it to the recorded
reference). Every output must be equal to the bit, on grids with diverging,
running-away, saturating and negative-B members, delays 0 and 2, the
quantizer's three modes, a velocity filter, grid sizes that are not a
multiple of the block and a member that diverges while the rest of its
block runs on; plus the dispatch (which runs take which kernel) and the
members' independence (swapping two members' parameters swaps their results).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stabkit.models.actuators import Device, Encoder
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import LTIEnvironment, SpringDamperWall, UnilateralWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import engine_numba
from stabkit.simulation import kernel_sweep_block as KB
from stabkit.simulation import kernel_wall as KW
from stabkit.simulation.setup import build_setup
from stabkit.sweep.lean import _DEFAULTS

from devices import BENCH, MOTOR

DURATION = 0.3
ENC = Encoder(counts_per_rev=2000)


def _setup(batch, device=BENCH, encoder=ENC, env=SpringDamperWall(K=1.0), **opts):
    """The sweep's setup of a released bench device: summaries, and the in-kernel measurements every 5
    samples (which only the spring-damper wall has)."""
    o = {**_DEFAULTS, "keep_series": False, "events": False, "record_every": 5,
         "wall_measures": isinstance(env, SpringDamperWall),
         "engine": "numba", **opts, "batch": batch}
    return build_setup(device, MOTOR, None, encoder, NoOperator(theta0=0.01), env, MotorOnly(), DURATION, **o)


def _grid(nK=9, nB=6, K_max=400.0):
    K, B, tm = np.meshgrid(np.linspace(0, K_max, nK), np.linspace(-0.05, 0.05, nB), [0.302, 100.0], indexing="ij")
    return {"K": K.ravel(), "B": B.ravel(), "tau_max": tm.ravel()}


def _runs(s, monkeypatch):
    """(scalar, blocked) results of engine_numba.run(s, ledger=False), each checked to run on its kernel."""
    calls = []
    real_block, real_wall = KB.run_block, KW.run_wall
    monkeypatch.setattr(KB, "run_block", lambda *a, **k: calls.append("block") or real_block(*a, **k))
    monkeypatch.setattr(KW, "run_wall", lambda *a, **k: calls.append("wall") or real_wall(*a, **k))
    monkeypatch.setattr(KB, "ENABLED", False)
    scalar = engine_numba.run(s, ledger=False)
    monkeypatch.setattr(KB, "ENABLED", True)
    block = engine_numba.run(s, ledger=False)
    assert calls == ["wall", "block"]
    return scalar, block


def _equal(a, b, what=""):
    """Equal to the bit: arrays (NaN where NaN), dicts, strings, numbers."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), what
        for k in a:
            _equal(a[k], b[k], f"{what}.{k}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, what
        if a.dtype == object:
            assert a.tolist() == b.tolist(), what
        else:
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), what
    else:
        assert a == b or (a != a and b != b), what


def _same_results(a, b):
    for f in dataclasses.fields(a):
        _equal(getattr(a, f.name), getattr(b, f.name), f.name)


@pytest.mark.parametrize("delay", [0, 2])
def test_grid_equal_to_the_scalar_kernel(delay, monkeypatch):
    """108 members (3 blocks and 12): diverged, saturated, negative B, at rest; every field equal to the bit."""
    dev = Device(J=BENCH.J, b=BENCH.b, T=BENCH.T, delay=delay)
    batch = _grid()
    scalar, block = _runs(_setup(batch, device=dev, theta_limit=0.5), monkeypatch)
    _same_results(scalar, block)
    assert batch["K"].size % KB.LANES != 0
    div = np.isfinite(block.diverged_at) & (block.diverged_at < DURATION)
    assert div.sum() >= 3 and block.stable.sum() >= 3
    assert np.any((batch["tau_max"] < 1) & (batch["K"] * 0.01 > batch["tau_max"]) & block.stable)  # saturated
    assert np.any((batch["B"] < 0) & block.stable)


def test_runaway_equal(monkeypatch):
    """Default limits: negative damping runs away (the verdict reads W_motor) or blows up at 1e3 rad."""
    scalar, block = _runs(_setup(_grid(11, 11)), monkeypatch)
    _same_results(scalar, block)
    assert any(r.startswith("runaway") for r in block.reason.tolist())


@pytest.mark.parametrize("env, opts", [
    (SpringDamperWall(K=1.0), {"quantizer": "floor"}),
    (SpringDamperWall(K=1.0), {"encoder": None}),
    (SpringDamperWall(K=1.0), {"velocity_filter_hz": 300.0}),
    (UnilateralWall(K=1.0), {"velocity_filter_hz": 300.0}),
    (UnilateralWall(K=1.0), {"quantizer": "floor"}),
], ids=["floor", "exact", "filter", "unilateral-filter", "unilateral-floor"])
def test_quantizers_filter_and_unilateral_equal(env, opts, monkeypatch):
    kw = dict(opts)
    encoder = kw.pop("encoder", ENC)
    s = _setup(_grid(7, 5), encoder=encoder, env=env, theta_limit=0.5, **kw)
    scalar, block = _runs(s, monkeypatch)
    _same_results(scalar, block)
    assert (~block.stable).sum() >= 1 and block.stable.sum() >= 1


def test_swept_device_equal(monkeypatch):
    """J and b swept with K: the lanes of a block have their own ZOH rows (not the shared-rows form)."""
    K, b, J = np.meshgrid(np.linspace(0, 300, 6), [BENCH.b, 4 * BENCH.b], [BENCH.J, 0.5 * BENCH.J], indexing="ij")
    batch = {"K": K.ravel(), "b": b.ravel(), "J": J.ravel(), "B": np.full(K.size, -0.03),
             "tau_max": np.where(K.ravel() > 200, 100.0, 0.302)}
    s = _setup(batch, theta_limit=0.5)
    C = engine_numba._wall_coefficients(s, engine_numba._reduce(s))
    assert np.unique(C[:, KW.W_P01]).size == 4 and np.unique(C[:, KW.W_B4]).size == 4
    scalar, block = _runs(s, monkeypatch)
    _same_results(scalar, block)
    assert (~block.stable).sum() >= 1 and block.stable.sum() >= 1


def test_lti_of_order_one_equal(monkeypatch):
    """A static gain H = 60 N m/rad (m = 1), batched over the release and the motor."""
    th0, tm = np.meshgrid(np.linspace(-0.02, 0.03, 7), [0.302, 100.0], indexing="ij")
    s = _setup({"theta0": th0.ravel(), "tau_max": tm.ravel()}, env=LTIEnvironment(([60.0], [1.0])))
    scalar, block = _runs(s, monkeypatch)
    _same_results(scalar, block)


def test_member_diverging_mid_block_leaves_its_neighbours(monkeypatch):
    """Member 5 of a block diverges at mid-run; its 31 neighbours run on, as they do without it."""
    n = KB.LANES
    batch = {"K": np.linspace(5.0, 60.0, n), "B": np.full(n, 0.01), "tau_max": np.full(n, 0.302)}
    batch["K"][5], batch["B"][5], batch["tau_max"][5] = 400.0, -0.02, 100.0
    scalar, block = _runs(_setup(batch, theta_limit=0.5), monkeypatch)
    _same_results(scalar, block)
    others = np.arange(n) != 5
    assert 0.05 * DURATION < block.diverged_at[5] < 0.95 * DURATION
    assert block.stable[others].all() and not np.isfinite(block.diverged_at[others]).any()
    alone = engine_numba.run(_setup({k: v[others] for k, v in batch.items()}, theta_limit=0.5), ledger=False)
    for name in ("stable", "tail_ptp", "diverged_at"):
        assert np.array_equal(getattr(alone, name), getattr(block, name)[others]), name
    for k, v in alone.wall_measures.items():
        assert np.array_equal(v, block.wall_measures[k][others] if isinstance(v, np.ndarray) else
                              block.wall_measures[k]), k


def _wall_arrays(n=45, **opts):
    s = _setup({k: v[:n] for k, v in _grid().items()}, theta_limit=0.5, **opts)
    C = engine_numba._wall_coefficients(s, engine_numba._reduce(s))
    MC = engine_numba._measure_coefficients(s.p, s.Jt, s.T)
    run = KW.WallRun(n_steps=s.n_steps, delay=s.delay, qmode=engine_numba._qmode(s), record_every=s.record_every,
                     maxev=0, keep=False, T=s.T, q=s.q, a_f=s.a_f, theta_limit=s.theta_limit,
                     omega_limit=s.omega_limit, m=s.lti[1].shape[1], n_rec=s.n_rec, ledger=False)
    return C, MC, run


@pytest.mark.parametrize("lanes", [1, 7, 32, 200])
def test_block_sizes_and_partial_blocks_equal(lanes):
    """45 members in blocks of 1, 7 (a partial block of 3), 32 (of 13) or one block of all 45."""
    C, MC, run = _wall_arrays()
    ref = KW.run_wall(C, run, MC)
    got = KB.run_block(C, run, MC, lanes)
    for a, b in zip(ref, got):
        assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True)


def test_swapping_two_members_swaps_their_results():
    """Members 3 and 40 (different blocks) and 3 and 20 (the same block) exchange coefficients: their
    outputs exchange, every other member's stay."""
    C, MC, run = _wall_arrays()
    ref = KB.run_block(C, run, MC)
    for a, b in ((3, 40), (3, 20)):
        perm = np.arange(C.shape[0])
        perm[[a, b]] = perm[[b, a]]
        got = KB.run_block(C[perm], run, MC[perm])
        assert not np.array_equal(ref[0][:, a], ref[0][:, b], equal_nan=True)  # the two differ
        for r, g in zip(ref, got):
            if r is not None and r.size:
                assert np.array_equal(r[:, perm], g, equal_nan=True)


def test_without_measurements_equal():
    """MC None (a ledger-free run without wall_measures): summaries and ledger equal, no measurements."""
    C, _, run = _wall_arrays()
    ref, got = KW.run_wall(C, run, None), KB.run_block(C, run, None)
    assert got[6] is None and all(np.array_equal(a, b, equal_nan=True) for a, b in zip(ref[:2], got[:2]))


def test_dispatch(monkeypatch):
    """The blocked kernel runs the ledger-free sweep's shapes; a fractional delay, an LTI denominator
    not starting with 1 and every run with the ledger keep the scalar wall kernel."""
    seen = []
    real_block, real_wall = KB.run_block, KW.run_wall
    monkeypatch.setattr(KB, "run_block", lambda *a, **k: seen.append("block") or real_block(*a, **k))
    monkeypatch.setattr(KW, "run_wall", lambda *a, **k: seen.append("wall") or real_wall(*a, **k))

    def kernel(s, ledger=False):
        seen.clear()
        engine_numba.run(s, ledger=ledger)
        return seen[:]

    batch = {k: v[:10] for k, v in _grid().items()}
    assert kernel(_setup(batch)) == ["block"]
    assert kernel(_setup(batch, env=UnilateralWall(K=1.0))) == ["block"]
    assert kernel(_setup(batch), ledger=True) == ["wall"]
    frac = Device(J=BENCH.J, b=BENCH.b, T=BENCH.T, delay=1, fractional_delay=5e-5)
    assert kernel(_setup(batch, device=frac)) == ["wall"]
    assert kernel(_setup({"theta0": np.array([0.01, 0.02])}, env=LTIEnvironment(([40.0, -20.0], [2.0, 0.0])))) \
        == ["wall"]
    monkeypatch.setattr(KB, "ENABLED", False)
    assert kernel(_setup(batch)) == ["wall"]
    C, MC, run = _wall_arrays()
    for bad in (dict(ledger=True), dict(keep=True), dict(maxev=5), dict(fractional=0.25)):
        assert not KB.applies(C, run._replace(**bad))
        with pytest.raises(ValueError):
            KB.run_block(C, run._replace(**bad), MC)


def test_overflowing_members_equal(monkeypatch):
    """A wall so stiff that its torque overflows at the release (reason: the environment's torque not
    finite), then NaN in the frozen member's sums; without a motor the storage function itself overflows."""
    K, tm, th0, B = np.meshgrid([50.0, 1e308], [0.0, 0.302, 100.0], [0.01, 10.0], [0.0, -0.05], indexing="ij")
    batch = {"K": K.ravel(), "tau_max": tm.ravel(), "theta0": th0.ravel(), "B": B.ravel()}
    scalar, block = _runs(_setup(batch), monkeypatch)
    _same_results(scalar, block)
    assert any("reference torque is not finite" in r for r in block.reason.tolist())
    assert np.isinf(block.wall_measures["energy_rise"]).any() and np.isfinite(block.wall_measures["energy_rise"]).any()
