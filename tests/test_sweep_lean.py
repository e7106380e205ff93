"""The released-wall sweep without the energy ledger (:mod:`stabkit.sweep.lean`).

Reference: the same sweep through :func:`stabkit.simulation.simulate` (the
dedicated wall kernel with its whole ledger, itself held against the general
kernel and the recorded reference by tests/test_sim_fastpath.py and
tests/test_sim_bit_identity.py). Every output column must be equal to the bit
(``np.array_equal``) on grids with diverging, running-away, saturating,
negative-B, delayed and fractionally delayed points; the fields the lean run
does not compute must be NaN, its passivity not judged.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from stabkit.models.actuators import Device, Encoder
from stabkit.simulation import engine_numba, simulate
from stabkit.simulation.setup import build_setup
from stabkit.sweep import lean, run_sweep, virtual_wall_scenario
from stabkit.sweep.run import run_chunk

from devices import BENCH, BENCH_SPEC

PARAMS = ["K=0:400:21", "B=-0.05:0.05:11", "tau_max=0.302:100:2"]


def _sweep(setup, monkeypatch, on, **kw):
    monkeypatch.setattr(lean, "LEAN", on)
    calls = []
    real = lean.summaries_run

    def counted(*a):
        calls.append(1)
        return real(*a)

    monkeypatch.setattr("stabkit.sweep.run.summaries_run", counted)
    res = run_sweep(BENCH_SPEC, setup, PARAMS, duration=0.3, n_workers=1, chunk_size=37, **kw)
    return res, len(calls)


def _equal_columns(a, b):
    assert a.columns == b.columns
    for k in a.columns:
        x, y = a.points[k], b.points[k]
        if x.dtype == object:
            assert x.tolist() == y.tolist(), k
        else:
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


@pytest.mark.parametrize("device", [BENCH, Device(J=BENCH.J, b=BENCH.b, T=BENCH.T, delay=2),
                                    Device(J=BENCH.J, b=BENCH.b, T=BENCH.T, delay=1, fractional_delay=5e-5)],
                         ids=["d0", "d2", "fractional"])
def test_sweep_columns_equal_to_the_simulate_path(device, monkeypatch):
    setup = dataclasses.replace(virtual_wall_scenario(BENCH_SPEC), device=device)
    opts = {"simulate_options": {"theta_limit": 0.5}}  # the clearly unstable unsaturated points diverge
    old, n_old = _sweep(setup, monkeypatch, False, **opts)
    new, n_new = _sweep(setup, monkeypatch, True, **opts)
    assert n_old == 0 and n_new == -(-old.n_points // 37)  # every chunk took the lean kernel
    _equal_columns(old, new)
    p = new.points
    # the grid shows every kind of point: diverged, bounded but not at rest, at rest, passive
    assert p["diverged"].sum() >= 3 and (~p["diverged"]).sum() >= 3
    assert (p["bounded"] & ~p["at_rest"]).sum() >= 1 and p["at_rest"].sum() >= 3 and p["passive"].sum() >= 1


def test_runaway_and_no_limit_equal(monkeypatch):
    """Default limits: negative damping runs away or blows up at 1e3 rad; equal to the bit."""
    setup = virtual_wall_scenario(BENCH_SPEC)
    old, _ = _sweep(setup, monkeypatch, False)
    new, n_new = _sweep(setup, monkeypatch, True)
    assert n_new > 0
    _equal_columns(old, new)
    assert (~new.points["bounded"]).sum() >= 1


def _pair(device=BENCH, encoder=Encoder(counts_per_rev=2000), theta_limit=0.5, duration=0.3):
    setup = virtual_wall_scenario(BENCH_SPEC)
    K, B, tm = np.meshgrid(np.linspace(0, 400, 9), np.linspace(-0.05, 0.05, 6), [0.302, 100.0], indexing="ij")
    batch = {"K": K.ravel(), "B": B.ravel(), "tau_max": tm.ravel()}
    args = (device, setup.motor, None, encoder, setup.operator, setup.environment, setup.controller, duration)
    opts = dict(keep_series=False, events=False, record_every=5, wall_measures=True, theta_limit=theta_limit)
    ref = simulate(*args, batch=batch, **opts)
    s = build_setup(*args, batch=batch, substeps=None, velocity_filter_hz=None, quantizer="round",
                    max_events=500, max_memory=4 * 2**30, omega_limit=1e5, engine="numba", **opts)
    return ref, engine_numba.run(s, ledger=False)


@pytest.mark.parametrize("encoder", [Encoder(counts_per_rev=2000), None], ids=["encoder", "exact"])
def test_simresult_fields_computed_equal_the_others_nan(encoder):
    ref, lean_res = _pair(encoder=encoder)
    assert (~ref.stable).sum() >= 3 and ref.stable.sum() >= 3
    for name in ("stable", "diverged_at", "tail_ptp", "params"):
        a, b = getattr(ref, name), getattr(lean_res, name)
        if isinstance(a, dict):
            assert all(np.array_equal(a[k], b[k]) for k in a), name
        else:
            assert np.array_equal(a, b), name
    for k in ("W_operator", "W_motor", "D_coulomb", "KE", "U_operator"):
        assert np.array_equal(ref.final_ledger[k], lean_res.final_ledger[k]), k
    for k, v in ref.wall_measures.items():
        assert np.array_equal(v, lean_res.wall_measures[k]), k
    for name in ("min_motor_energy", "min_observer", "max_penetration", "ledger_error"):
        assert np.all(np.isnan(getattr(lean_res, name))), name
        assert np.all(np.isfinite(getattr(ref, name)) | ~ref.stable), name
    for k in ("D_brake", "D_viscous"):
        assert np.all(np.isnan(lean_res.final_ledger[k])), k
    # passivity needs the ledger: not judged, and said so for every point
    assert not lean_res.passive.any() and not lean_res.passive_known.any() and ref.passive.any()
    assert all("passivity not judged" in r for r in lean_res.reason.tolist())


def test_other_measures_keep_the_full_run(monkeypatch):
    """A scenario with its own measure() may read anything of the result: it gets simulate()'s."""
    seen = []

    def measure(result, points, setup):
        seen.append(result)
        n = np.size(result.stable)
        return {"stable": np.asarray(result.stable).reshape(n), "passive": np.asarray(result.passive).reshape(n)}

    setup = dataclasses.replace(virtual_wall_scenario(BENCH_SPEC), measure=measure)
    pts = {"K": np.array([5.0, 40.0]), "B": np.array([0.0, 0.01])}
    run_chunk(setup, pts, 0.05)
    assert seen and np.all(np.isfinite(seen[0].ledger_error)) and seen[0].passive_known.all()


def test_batched_worker_equals_the_chunked_simulate_path(monkeypatch):
    """One worker on both threads runs the chunks in batches (the parallel form: the grid's 2.2e7 member-steps
    exceed engine_numba's threshold); each chunk's columns equal those of simulate() chunk by chunk."""
    from stabkit.simulation import engine_numba as EN
    from stabkit.simulation import parallel_form as PF
    from stabkit.sweep.run import iter_sweep

    setup = virtual_wall_scenario(BENCH_SPEC)
    params = ["K=0:400:120", "B=-0.05:0.05:120"]
    kw = dict(duration=0.3, simulate_options={"theta_limit": 0.5})
    assert 120 * 120 * 1500 >= PF.PARALLEL_WORK and EN.uses_threads(120 * 120 * 1500) and os.cpu_count() >= 2
    run = iter_sweep(BENCH_SPEC, setup, params, **kw)  # the default n_workers: the sweep chooses
    batches = run._plan.batches
    assert batches is not None and len(batches) == 1 and len(batches[0]) == len(run._plan.slices) == 8
    new = run_sweep(BENCH_SPEC, setup, params, **kw)
    assert new.executor == "local" and new.n_workers == 2 and new.n_chunks == 8
    monkeypatch.setattr(lean, "LEAN", False)
    old = run_sweep(BENCH_SPEC, setup, params, n_workers=1, **kw)
    _equal_columns(old, new)
    assert new.points["diverged"].sum() >= 100 and (~new.points["diverged"]).sum() >= 100


def test_batches_only_where_they_apply(monkeypatch):
    """A pool of single-threaded workers stays for an explicit n_workers, grids of several setups, other
    measures, small grids; batches hold at most what the pool's workers would have held together."""
    from stabkit.simulation import parallel_form as PF
    from stabkit.sweep import run as R

    setup = virtual_wall_scenario(BENCH_SPEC)
    big = ["K=0:400:120", "B=-0.05:0.05:120"]

    def batches(params, s=setup, **kw):
        return R.iter_sweep(BENCH_SPEC, s, params, duration=0.3, **kw)._plan.batches

    assert os.cpu_count() >= 2 and batches(big) is not None
    assert batches(["K=0:400:12", "B=-0.05:0.05:12"]) is None  # below the parallel form's threshold
    assert batches(big, n_workers=2) is None and batches(big, n_workers=1) is None  # processes asked for
    assert batches(big, s=dataclasses.replace(setup, measure=lambda r, p, s: {})) is None
    assert R.iter_sweep(BENCH_SPEC, "virtual-wall", big + ["device.delay=0:1:2"],
                        duration=0.3)._plan.batches is None  # two groups (a rebuilt axis)
    monkeypatch.setattr(R, "WORKER_BASE", 0)  # no spare resident size: batches of the workers' chunks together
    got = batches(big, chunk_size=1000)
    assert [len(b) for b in got] == [2] * 7 + [1]  # 14400 points in chunks of 1000, two per batch
    assert sorted(i for b in got for i in b) == list(range(15))
    monkeypatch.setattr(PF, "PARALLEL_WORK", 10 ** 12)
    assert batches(big) is None
