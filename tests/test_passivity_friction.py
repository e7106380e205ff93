"""Coulomb friction in the released-wall sweep's passivity prediction (stabkit/analysis/passivity_friction.py).

The closed form (frequency response of the wall for motions linear between
samples, plus ``f_c S_P A``) against the imposed-motion probe's own
sample-by-sample sums (stabkit/sweep/probe.py, ideal encoder, no saturation),
and the sweep's ``predicted_passive`` against the measured one on a device
with friction: agreement, and a wrong friction that fails it.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from stabkit.analysis.passivity_friction import cosine_sums, friction_work, linear_motion_ratio
from stabkit.analysis.passivity import passivity_function, wall_polynomials
from stabkit.spec import load_spec
from stabkit.sweep import probe as P
from stabkit.sweep import run_sweep
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("d", [0, 1, 3])
@pytest.mark.parametrize("lag", [0.0, 5e-5, 4e-4])
def test_closed_form_work_is_the_probes_sum(d, lag):
    rng = np.random.default_rng(10 * d + int(lag * 1e5))
    n, T = 60, 2e-4
    K, B = rng.uniform(0, 40000, n), rng.uniform(-3, 5, n)
    b, fc, A = rng.uniform(0.5, 5, n), rng.uniform(0, 0.2, n), rng.uniform(1e-5, 1e-3, n)
    for per in P.PERIODS:
        k = np.arange(-d - 1, per + 1)
        x = A[:, None] * np.cos(2 * np.pi * (k % per) / per)[None, :]
        W, D = P.imposed_motion_work(x, K, B, b, np.inf, 0.0, T, d, 0.0, "round", fc, lag)
        W2, D2 = friction_work(K, B, b, fc, A, T, d, per, lag)
        assert np.allclose(W2, W, rtol=1e-11, atol=1e-12 * np.max(D)) and np.allclose(D2, D, rtol=1e-12)


def test_ideal_ratio_is_colgate_schenkel():
    """No lag: r is the Colgate-Schenkel ratio, the polynomial (T/2)[K p_d(c) + (B/T) q_d(c)]."""
    T = 1e-3
    for d in (0, 2):
        p, q = wall_polynomials(d)
        for theta in (0.3, 1.0, math.pi):
            c = math.cos(theta)
            want = T / 2 * (7.0 * np.polyval(p, c) + 0.4 / T * np.polyval(q, c))
            assert linear_motion_ratio(np.array([7.0]), np.array([0.4]), T, d, theta)[0] == pytest.approx(want)
            num = np.array([7.0 + 0.4 / T, -0.4 / T])
            assert want == pytest.approx(passivity_function(num, np.array([1.0, 0.0]), T, d, np.array([theta]))[0])


def test_cosine_sums():
    assert cosine_sums(2) == pytest.approx((8.0, 4.0))  # +-1 alternating: |dx| = 2, twice
    assert cosine_sums(4) == pytest.approx((4.0, 4.0))  # 1, 0, -1, 0
    Q, S = cosine_sums(32)
    assert Q == pytest.approx(32 * 2 * math.sin(math.pi / 32) ** 2)  # P/2 |e^{j theta} - 1|^2
    with pytest.raises(ValueError):
        cosine_sums(1)


_GRID = ["K=5000:40000:20", "B=-2:4:20"]


def _passive_counts(spec, monkeypatch, scale=1.0):
    """(agreement, measured-only passive points, predicted-only) with the rescue's friction scaled."""
    real = P.friction_probe_passive

    def scaled(params, *a, **k):
        return real({**params, "coulomb": np.asarray(params["coulomb"]) * scale}, *a, **k)
    monkeypatch.setattr("stabkit.sweep.scenario.friction_probe_passive", scaled)
    r = run_sweep(spec, "released-unfiltered", _GRID, duration=1.0, n_workers=1)
    p, pp = r.points["passive"], r.points["predicted_passive"]
    return r.agreement["passive"], int(np.sum(p & ~pp)), int(np.sum(~p & pp))


@pytest.mark.slow
def test_friction_predicts_the_sweeps_passive_points_and_a_wrong_friction_fails(monkeypatch):
    """linear_filtered (a linear axis, 0.1 N of Coulomb friction, a current loop): Colgate & Schenkel alone
    (the rescue's friction ~0) misses points the friction keeps passive; three times the friction predicts
    passive points that are not."""
    spec = load_spec(ROOT / "analyses" / "linear_filtered.toml")
    agree, missed, extra = _passive_counts(spec, monkeypatch)
    assert agree >= 0.99 and extra == 0
    _, missed0, _ = _passive_counts(spec, monkeypatch, 1e-9)
    assert missed0 >= missed + 5
    _, _, extra3 = _passive_counts(spec, monkeypatch, 3.0)
    assert extra3 >= 5


def test_friction_amplitude_over_frequencies():
    """friction_passive_amplitude against a direct scan of A*(theta) (module docstring) on a grid 28 times
    finer: the same 1/A* within 0.1 % (its peak over the frequencies is refined by a parabola)."""
    from stabkit.analysis.passivity_friction import friction_passive_amplitude

    rng = np.random.default_rng(3)
    n, T, d = 40, 2e-4, 1
    K, B = rng.uniform(0, 40000, n), rng.uniform(-3, 5, n)
    b, fc = rng.uniform(0.5, 5, n), rng.uniform(0.01, 0.2, n)
    got = friction_passive_amplitude(K, B, b, fc, T, d, 5e-5)
    th = np.pi * np.linspace(1e-4, 1.0, 20001) ** 2
    direct = np.full(n, np.inf)
    for t in th:
        r = linear_motion_ratio(K, B, T, d, float(t), 5e-5)
        a = np.where(r > b, (fc * T / (2 * (r - b)) if t == np.pi else
                             2 * fc * T / (np.pi * math.sin(t / 2) * (r - b))), np.inf)
        direct = np.minimum(direct, a)
    inv, inv_direct = 1.0 / got, 1.0 / direct  # 0 where passive at every amplitude
    assert 5 <= np.count_nonzero(inv_direct) < n
    # (a point whose ratio touches b between the two grids' frequencies may be finite in one only: huge there)
    assert np.allclose(inv, inv_direct, rtol=1e-3, atol=1e-4 * inv_direct.max())


@pytest.mark.parametrize("d", [0, 2])
def test_no_probe_cosine_takes_energy_below_the_friction_amplitude(d):
    """Below friction_passive_amplitude(..., periods=PERIODS), every probe cosine's work per period is >= 0.

    The work is the closed form that test_closed_form_work_is_the_probes_sum checks against the probe's own
    sample sums; the phase-averaged limit alone (no periods) was above it for the P = 3 cosine at some points.
    """
    from stabkit.analysis.passivity_friction import friction_passive_amplitude

    rng = np.random.default_rng(d)
    n, T = 4000, 2e-4
    K, B, b = rng.uniform(0, 60, n), rng.uniform(-3, 5, n), rng.uniform(0.5, 3, n)
    fc = np.full(n, 0.1)
    A = friction_passive_amplitude(K, B, b, fc, T, d, periods=P.PERIODS)
    lim = np.isfinite(A) & (A > 0)
    assert lim.sum() > 1000
    for per in P.PERIODS:
        W, _ = friction_work(K[lim], B[lim], b[lim], fc[lim], A[lim] * (1 - 1e-6), T, d, per)
        assert np.all(W >= -1e-15), (per, int(np.sum(W < -1e-15)))


def test_the_phase_average_alone_misses_the_probes_three_sample_cosine():
    """K = 22.7, B = -2.81, b = 2.13, d = 2: between the P = 3 cosine's limit and the phase-averaged one,
    the probe's own sample sum (imposed_motion_work) takes energy out; the limit with periods stops below."""
    from stabkit.analysis.passivity_friction import friction_passive_amplitude

    K, B, b, fc = (np.array([v]) for v in (22.7, -2.81, 2.13, 0.1))
    T, d = 2e-4, 2
    A0 = float(friction_passive_amplitude(K, B, b, fc, T, d)[0])
    A = float(friction_passive_amplitude(K, B, b, fc, T, d, periods=P.PERIODS)[0])
    assert A < A0
    mid = np.array([0.5 * (A + A0)])
    k = np.arange(-d - 1, 3 + 1)
    x = mid[:, None] * np.cos(2 * np.pi * (k % 3) / 3)[None, :]
    W, _ = P.imposed_motion_work(x, K, B, b, np.inf, 0.0, T, d, 0.0, "round", fc, 0.0)
    assert W[0] < 0  # energy out of the port, at an amplitude the phase average calls passive
