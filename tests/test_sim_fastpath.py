"""The dedicated linear-wall kernel (stabkit.simulation.kernel_wall) against the
general numba kernel and the numpy reference engine: series, summaries and
ledgers to 1e-12 relative (in practice bit-identical to the general kernel),
flags and events exactly; its summaries-only variant against its full one
bit for bit; plus the dispatch (which runs take the fast path)."""
import importlib
import sys

import numpy as np
import pytest

from stabkit.models.actuators import Device, Motor
from stabkit.models.controllers import EnergyBounding, MotorOnly
from stabkit.models.environment import LTIEnvironment, SpringDamperWall, UnilateralWall
from stabkit.models.operator import NoOperator, TorqueOperator
from stabkit.simulation import LEDGER, SERIES, simulate

from devices import BENCH, BRAKE, ENCODER, MOTOR

importlib.import_module("stabkit.simulation.simulate")
SIM = sys.modules["stabkit.simulation.simulate"]  # the module (the package exports the function)
KW = importlib.import_module("stabkit.simulation.kernel_wall")

J, b, T = BENCH.J, BENCH.b, BENCH.T
ENC = ENCODER
RTOL = 1e-12
SUMMARIES = ("min_operator_work", "min_motor_energy", "min_observer", "max_penetration", "tail_ptp",
             "ledger_error")
FLAGS = ("stable", "diverged_at", "passive")


def _close(a, b_, what, scale=None):
    a, b_ = np.asarray(a, float), np.asarray(b_, float)
    assert a.shape == b_.shape, what
    fa, fb = np.isfinite(a), np.isfinite(b_)
    np.testing.assert_array_equal(fa, fb, err_msg=what)
    np.testing.assert_array_equal(a[~fa], b_[~fb], err_msg=what)  # same infinities
    if not fa.any():
        return
    if scale is None:
        scale = np.max(np.abs(b_[fb]))
    err = np.max(np.abs(a[fa] - b_[fb]))
    assert err <= RTOL * scale + 1e-300, f"{what}: {err:.3g} vs scale {scale:.3g}"


def _same(r, ref, what):
    assert r.batch_shape == ref.batch_shape and r.substeps == ref.substeps
    for k in FLAGS:
        np.testing.assert_array_equal(getattr(r, k), getattr(ref, k), err_msg=f"{what}: {k}")
    for k in SUMMARIES:
        if k == "ledger_error":  # rounding residue of the ledger: compare on the ledger's scale
            scale = max(np.max(np.abs(ref.final_ledger[j])) for j in LEDGER) + 1e-300
            _close(getattr(r, k), getattr(ref, k), f"{what}: {k}", scale)
        else:
            _close(getattr(r, k), getattr(ref, k), f"{what}: {k}")
    lscale = max(np.max(np.abs(ref.final_ledger[j])) for j in LEDGER) + 1e-300
    for k in LEDGER:
        _close(r.final_ledger[k], ref.final_ledger[k], f"{what}: final {k}", lscale)
    assert r.events == ref.events, f"{what}: events"
    if ref.series is None:
        assert r.series is None and r.ledger is None
        return
    np.testing.assert_array_equal(r.t, ref.t)
    for k in SERIES:
        _close(r.series[k], ref.series[k], f"{what}: series {k}", np.max(np.abs(ref.series[k])) + 1e-300)
    for k in LEDGER:
        _close(r.ledger[k], ref.ledger[k], f"{what}: ledger {k}", lscale)


def _three(monkeypatch, *args, **kw):
    """(fast path, general numba kernel, numpy engine); asserts the fast path was taken."""
    calls = []
    orig = KW.run_wall

    def spy(*a, **k):
        calls.append(1)
        return orig(*a, **k)

    monkeypatch.setattr(KW, "run_wall", spy)
    rf = simulate(*args, engine="numba", **kw)
    assert calls, "the fast path was not taken"
    # summaries only (no series, no events: the sweep's run) against the full run, exactly
    rs = simulate(*args, engine="numba", **dict(kw, keep_series=False, events=False))
    for k in FLAGS + SUMMARIES:
        np.testing.assert_array_equal(getattr(rs, k), getattr(rf, k), err_msg=f"summaries-only {k}")
    for k in LEDGER:
        np.testing.assert_array_equal(rs.final_ledger[k], rf.final_ledger[k], err_msg=f"summaries-only {k}")
    assert rs.series is None and rs.events is None
    monkeypatch.setattr(SIM, "_WALL_FASTPATH", False)
    n = len(calls)
    rg = simulate(*args, engine="numba", **kw)
    rn = simulate(*args, engine="numpy", **kw)
    assert len(calls) == n, "the general kernel was not taken"
    monkeypatch.setattr(SIM, "_WALL_FASTPATH", True)
    return rf, rg, rn


# (name, delay, motor, encoder, quantizer, keep_series, record_every, events, velocity filter)
CASES = [
    ("d0-round-keep", 0, MOTOR, ENC, "round", True, 1, True, None),
    ("d1-floor-rec7", 1, MOTOR, ENC, "floor", True, 7, True, None),
    ("d2-noenc-summ", 2, MOTOR, None, "round", False, 1, False, None),
    ("d1-big-motor-diverging", 1, Motor(1e9), ENC, "round", True, 3, True, None),
    ("d0-filter-floor-summ-events", 0, MOTOR, ENC, "floor", False, 1, True, 300.0),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_spring_damper_wall(monkeypatch, case):
    name, d, motor, enc, quant, keep, rec, events, vf = case
    dev = Device(J=J, b=b, T=T, delay=d)
    # stable, marginal and unstable walls (K T/2 + |B| > b and beyond the stability limit)
    K, B = np.meshgrid([0.0, 5.0, 30.0, 200.0, 2000.0], [-0.01, 0.0, 0.004, 0.05], indexing="ij")
    rf, rg, rn = _three(monkeypatch, dev, motor, None, enc, NoOperator(theta0=0.01), SpringDamperWall(K=1.0),
                        MotorOnly(), 0.12, batch={"K": K, "B": B}, keep_series=keep, record_every=rec,
                        events=events, quantizer=quant, velocity_filter_hz=vf)
    if motor.tau_max > 1e6:
        assert (~rn.stable).sum() >= 3 and rn.stable.sum() >= 3  # diverging and surviving members
    if motor.tau_max < 1:
        assert np.any(np.abs(rn.final_ledger["W_motor"]) > 0)
    _same(rf, rn, name + " fast/numpy")
    _same(rg, rn, name + " general/numpy")
    _same(rf, rg, name + " fast/general")


def test_unilateral_wall_and_lti(monkeypatch):
    dev = Device(J=J, b=b, T=T, delay=1)
    Ks = np.array([2.0, 20.0, 80.0, 400.0])
    for env, batch in ((UnilateralWall(K=20.0, B=0.01, theta_w=0.002), {"K": Ks}),
                       (UnilateralWall(K=20.0, side=-1, theta_w=0.02), {"theta0": np.array([0.0, 0.01, 0.03])}),
                       # order 2 with a pole (d1 != 0) and order 1 with a non-unit denominator
                       (LTIEnvironment(([30.0, -10.0], [1.0, -0.5]), theta_w=0.001), {"theta0": np.array([0.01, 0.02])}),
                       (LTIEnvironment(([40.0], [2.0])), {"omega0": np.array([0.0, 1.0, -3.0])}),
                       # viscous damping without a brake model (batch override): D_brake = visc int w^2
                       (SpringDamperWall(K=30.0), {"viscous": np.array([0.0, 1e-3]), "b": np.array([1e-3, 2e-3])})):
        rf, rg, rn = _three(monkeypatch, dev, MOTOR, None, ENC, NoOperator(theta0=0.01), env, MotorOnly(),
                            0.1, batch=batch, keep_series=True, record_every=2, events=True)
        what = type(env).__name__
        _same(rf, rn, what + " fast/numpy")
        _same(rf, rg, what + " fast/general")


def test_odd_batch_and_chunks(monkeypatch):
    """Event chunking of the members (the kernel runs on slices of the batch)."""
    dev = Device(J=J, b=b, T=T)
    K = np.linspace(1.0, 60.0, 11)
    monkeypatch.setattr(SIM, "_MAX_EVENT_BYTES", 9 * 20 * 5)  # 5 members per chunk
    rf, rg, rn = _three(monkeypatch, dev, MOTOR, None, ENC, NoOperator(theta0=0.01), SpringDamperWall(K=1.0),
                        MotorOnly(), 0.05, batch={"K": K}, keep_series=True, events=True, max_events=20)
    _same(rf, rn, "chunks fast/numpy")
    _same(rf, rg, "chunks fast/general")


def test_dispatch_only_for_the_shape(monkeypatch):
    calls = []
    orig = KW.run_wall
    monkeypatch.setattr(KW, "run_wall", lambda *a, **k: calls.append(1) or orig(*a, **k))
    dev = Device(J=J, b=b, T=T)
    wall = SpringDamperWall(K=10.0)
    other = [dict(brake=BRAKE), dict(controller=EnergyBounding()), dict(operator=TorqueOperator(lambda t: 0 * t)),
             dict(motor=Motor(MOTOR.tau_max, current_lag=1e-4)), dict(device=Device(J=J, b=b, T=T, coulomb=0.01)),
             dict(substeps=2), dict(environment=LTIEnvironment(([1.0, 0.0, 0.0], [1.0, 0.1, 0.0])))]
    base = dict(device=dev, motor=MOTOR, brake=None, encoder=ENC, operator=NoOperator(theta0=0.01),
                environment=wall, controller=MotorOnly())
    other.append(dict(theta_limit=1e200))  # the kernel relies on bounded states for its exactly-zero terms
    for o in other:
        kw = dict(base, **o)
        simulate(kw.pop("device"), duration=0.002, engine="numba", **kw)
        assert not calls, f"fast path taken for {o}"
    simulate(duration=0.002, engine="numba", **base)
    assert calls
