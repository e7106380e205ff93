"""Sweeps predict what they measure: ``bounded`` and ``at_rest`` (stabkit/sweep/rest.py), and the flags.

Independent references: the critical gain of the phase crossover against
python-control closed-loop poles (the loop scaled by g_c is marginal); the
amplitude flow against a brute-force walk of the amplitude ODE on a
hand-made N(A); the measurements of the linear (unquantized, unsaturated)
wall against its closed-loop poles; the bench's 25 x 25 grid against the
simulation; the flags against their definition written out here. The
capture probability is a probability of the release: it is checked for
calibration against the runs of the same grids released from several
distances (the bench and a coarse 4 kHz knob), and a deliberately wrong one
must fail that check.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import control
import numpy as np
import pytest
from scipy import ndimage

from stabkit.cli import main as cli_main
from stabkit.models.actuators import Motor
from stabkit.spec import load_spec
from stabkit.sweep import run_sweep, virtual_wall_scenario
from stabkit.sweep.rest import final_amplitude, point_flags
from stabkit.sweep.wall_loop import gain_margins
from stabkit.sweep.scenario import _predictor

from devices import BENCH, BENCH_SPEC

ROOT = Path(__file__).resolve().parents[1]


def _poles_radius(J, b, T, K, B, g=1.0):
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    H = control.tf([g * (K + B / T), -g * B / T], [1.0, 0.0], T)
    return float(np.max(np.abs(control.poles(control.feedback(G, H)))))


def test_critical_gain_makes_the_loop_marginal():
    """g_c > 1 <=> the closed loop's poles are inside the unit circle; g_c H puts a pole on it."""
    J, b, T = BENCH.J, BENCH.b, BENCH.T
    K = np.array([5.0, 20.0, 24.0, 26.0, 40.0, 60.0, 40.0])
    B = np.array([0.0, 0.0, 0.0, 0.0, 0.002, 0.004, 0.0])
    gc, Habs, om = gain_margins(J, b, T, 0, K, B)
    for k, bb, g, h, w in zip(K, B, gc, Habs, om):
        assert (g > 1) == (_poles_radius(J, b, T, k, bb) < 1), (k, bb)
        assert abs(_poles_radius(J, b, T, k, bb, g) - 1.0) < 2e-4, (k, bb, g)
        z = np.exp(-1j * w * T)
        assert h == pytest.approx(abs(k + bb * (1 - z) / T), rel=1e-3)


def test_amplitude_flow_is_the_walk_of_the_amplitude_equation():
    """dA/dt ~ N(A) - g_c from A0, walked in small steps, ends where final_amplitude says."""
    A = np.geomspace(0.01, 100.0, 4001)
    # a lobe above 1.2 on (0.5, 2) and a rise past 1 from 10 on: rest, cycles and runaway
    N = np.where((A > 0.5) & (A < 2.0), 1.3, 0.0) + np.where(A > 10.0, 1.0 + 0.01 * A, 0.0)
    cases = [(1.25, 3.0), (1.25, 1.0), (1.25, 0.2), (1.1, 20.0), (1.1, 5.0), (1.5, 1.0), (1.5, 50.0)]
    gc = np.array([c[0] for c in cases])
    A0 = np.array([c[1] for c in cases])
    got = final_amplitude(np.broadcast_to(N, (len(cases), A.size)), A, gc, A0)
    for (g, a0), end in zip(cases, got):
        i = int(np.searchsorted(A, a0))  # brute force: one grid step at a time
        for _ in range(A.size):
            grow = N[i] > g
            j = i + (1 if grow else -1)
            if j < 0:
                walk = 0.0
                break
            if j >= A.size:
                walk = math.inf
                break
            if (N[j] > g) != grow:  # the sign of dA/dt changes: a stable cycle between i and j
                walk = A[j]  # final_amplitude reports the grid point past the sign change
                break
            i = j
        assert end == walk, (g, a0, end, walk)
    np.testing.assert_array_equal(got == 0, [False, False, True, False, False, True, False])


def _clear(r, J, b, T):
    """Points far enough from the linear boundary for the run to resolve (as in test_sweep.py)."""
    rho = np.array([_poles_radius(J, b, T, k, bb) for k, bb in zip(r.points["K"], r.points["B"])])
    return rho ** (r.n_steps * 0.75) < 1e-3, rho > 1.0 + 1e-4


def test_linear_wall_bounded_and_at_rest_are_the_linear_boundary():
    """No encoder, no saturation: bounded and at rest both follow the closed-loop poles, and so do the predictions."""
    motor = Motor(tau_max=1e6)
    s = virtual_wall_scenario(BENCH_SPEC, theta0=0.01)
    s = dataclasses.replace(s, encoder=None, motor=motor, predict=_predictor(BENCH, motor, None, None, 0.01))
    r = run_sweep(BENCH_SPEC, s, ["K=5:60:12", "B=0:0.003:4"], duration=2.0, n_workers=1)
    stable, unstable = _clear(r, BENCH.J, BENCH.b, BENCH.T)
    assert stable.sum() > 10 and unstable.sum() > 5
    for k in ("bounded", "at_rest"):
        assert np.all(r.points[k][stable]) and not np.any(r.points[k][unstable]), k
        assert np.all(r.points[f"predicted_{k}"][stable]) and not np.any(r.points[f"predicted_{k}"][unstable]), k
    np.testing.assert_array_equal(r.points["predicted_bounded"], r.points["linear_stable"])


def _boundary_distance(pred: np.ndarray) -> np.ndarray:
    """Grid steps (chessboard) from each cell to the nearest cell the prediction puts on the other side."""
    return np.where(pred, ndimage.distance_transform_cdt(pred, metric="chessboard"),
                    ndimage.distance_transform_cdt(~pred, metric="chessboard"))


def _class_distance(pred: np.ndarray) -> np.ndarray:
    """Grid steps (chessboard) from each cell to the nearest cell of another prediction (at rest, not, undecided)."""
    cls = np.array([2 if x is None else int(bool(x)) for x in pred.ravel().tolist()]).reshape(pred.shape)
    out = np.zeros(cls.shape, int)
    for v in (0, 1, 2):
        out = np.where(cls == v, ndimage.distance_transform_cdt(cls == v, metric="chessboard"), out)
    return out


@pytest.fixture(scope="module")
def bench_grid():
    """The bench's 50 x 50 grid, 5 s per point (README's sweep)."""
    return run_sweep(BENCH_SPEC, "virtual-wall", ["K=1:60:50", "B=0:0.005:50"], duration=5.0)


def _decided_agreement(points: dict, pred: np.ndarray) -> tuple:
    """(agreement of at_rest over the decided points, undecided share)."""
    known = np.array([x is not None for x in pred.tolist()])
    agree = np.array([bool(x) for x in pred.tolist()]) == np.asarray(points["at_rest"], bool)
    return float(np.mean(agree[known])), float(np.mean(~known))


@pytest.mark.slow
def test_bench_grid_predictions_agree_with_the_measurements(bench_grid):
    """Each measured property agrees with its prediction on >= 98 % of the (decided) points of the bench grid.

    at_rest: the capture criterion (stabkit/sweep/capture.py) decides 96.5 % of the points and agrees on
    98.0 % of those; the describing-function flow alone agreed on 96.2 % of all. Its misses are not all next
    to a predicted boundary: about half are one grid step from one, four in five within two.
    """
    r = bench_grid
    a = r.agreement
    assert a["bounded"] >= 0.98 and a["passive"] >= 0.98 and a["at_rest"] >= 0.98, a
    n = r.n_points
    assert a["at_rest_predicted_points"] >= 0.96 * n and "bounded_predicted_points" not in a
    pred, at_rest = r.grid("predicted_at_rest"), r.grid("at_rest")
    assert _decided_agreement(r.points, r.points["predicted_at_rest"])[0] == pytest.approx(a["at_rest"])
    known = np.vectorize(lambda x: x is not None, otypes=[bool])(pred)
    miss = known & (np.vectorize(bool, otypes=[bool])(pred) != at_rest)
    dist = _class_distance(pred)[miss]
    assert np.mean(dist <= 1) >= 0.45 and np.mean(dist <= 2) >= 0.75, np.bincount(dist)
    # the misses the capture probabilities expect (a sum over the decided points, written out here)
    P = np.asarray(r.points["capture_probability"], float)
    pb = np.array([bool(x) for x in r.points["predicted_at_rest"].tolist()])
    dec = np.array([x is not None for x in r.points["predicted_at_rest"].tolist()])
    final = np.asarray(r.points["predicted_final_at_rest"], bool)
    p_miss = np.where(dec & np.isfinite(P) & (final == pb), np.where(pb, P, 1 - P), 0.0)
    assert a["at_rest_expected_disagreements"] == pytest.approx(p_miss.sum(), abs=0.05)
    observed = a["at_rest_sim_only"] + a["at_rest_analysis_only"]
    assert abs(observed - p_miss.sum()) <= 3 * math.sqrt(np.sum(p_miss * (1 - p_miss))), (observed, p_miss.sum())
    linear = float(np.mean(r.grid("linear_stable")[known] == at_rest[known]))
    assert a["at_rest"] > linear + 0.025, (a["at_rest"], linear)
    assert at_rest.sum() > 1200 and (~at_rest).sum() > 600  # both sides are on the grid
    # the encoder's cycles inside the linear boundary are predicted, not only the linear instability
    inside = r.grid("linear_stable") & ~at_rest & known
    assert inside.sum() >= 100 and np.mean(~np.vectorize(bool, otypes=[bool])(pred[inside])) >= 0.7
    for k in ("bounded", "passive"):  # every miss of these next to their predicted boundary
        p = r.grid(f"predicted_{k}").astype(bool)
        assert np.all(_boundary_distance(p)[p != r.grid(k)] <= 2), k


@pytest.mark.slow
def test_capture_saturates_flags_where_the_capture_criterion_leaves_its_model(bench_grid):
    """The flag is K capture_amplitude > tau_max (written out here), and it marks where the at_rest misses are.

    The capture criterion takes the loop as linear on the orbit the release is likeliest caught on; where that
    orbit saturates the motor its probability is not calibrated (README, "Sweeps"), and the decided at_rest
    agreement there is far below the rest of the grid's.
    """
    p = bench_grid.points
    A_c, K = np.asarray(p["capture_amplitude"], float), np.asarray(p["K"], float)
    with np.errstate(invalid="ignore"):
        expect = np.isfinite(A_c) & (K * A_c > BENCH_SPEC.motor.tau_max)
    flagged = np.array(["capture-saturates" in f.split("+") for f in np.asarray(p["flags"]).tolist()])
    np.testing.assert_array_equal(flagged, expect)
    assert 200 <= flagged.sum() <= 600, flagged.sum()
    dec = np.array([x is not None for x in p["predicted_at_rest"].tolist()])
    agree = np.array([bool(x) for x in p["predicted_at_rest"].tolist()]) == np.asarray(p["at_rest"], bool)
    assert np.mean(agree[dec & ~flagged]) >= 0.99 and np.mean(agree[dec & flagged]) < 0.95
    assert np.sum(~agree[dec & flagged]) >= 0.5 * np.sum(~agree[dec])  # most of the misses are there


@pytest.mark.slow
@pytest.mark.parametrize("what, factor", [("basin", 2.0), ("basin", 0.5), ("decay", 2.0), ("decay", 0.5)])
def test_a_wrong_basin_or_decay_fails_the_bench_grid(bench_grid, monkeypatch, what, factor):
    """The same measurements against the capture criterion with its basin width or its decrement off by 2."""
    from stabkit.sweep import capture

    pts = {"K": np.asarray(bench_grid.points["K"]), "B": np.asarray(bench_grid.points["B"])}
    predict = _predictor(BENCH, BENCH_SPEC.motor, None, BENCH_SPEC.encoder, 0.01)
    agree, undecided = _decided_agreement(bench_grid.points, predict(pts, duration=5.0)["predicted_at_rest"])
    assert agree >= 0.98 and undecided <= 0.04  # the criterion as derived
    if what == "basin":
        real = capture.basin_survival
        monkeypatch.setattr(capture, "basin_survival", lambda d, g, m=1: real(d, factor * g, m))
    else:  # the decrement per period d = A (1 - exp(sigma 2 pi / w)) through sigma and friction's c
        real = capture.capture_probability
        monkeypatch.setattr(capture, "capture_probability",
                            lambda A0, thr, q, T, sig, w, c: real(A0, thr, q, T, factor * sig, w, factor * c))
    agree, undecided = _decided_agreement(bench_grid.points, predict(pts, duration=5.0)["predicted_at_rest"])
    assert agree < 0.98 or undecided > 0.04, (agree, undecided)


#: the releases of the calibration grid [rad]: 9 from 0.9 to 1.1 times the bench's 10 mrad (10 mrad included)
RELEASES = np.linspace(0.009, 0.011, 9)


@pytest.fixture(scope="module")
def release_grid():
    """The bench grid of :func:`bench_grid` released from each of :data:`RELEASES` (50 x 50 x 9, 5 s)."""
    r = run_sweep(BENCH_SPEC, "virtual-wall", ["K=1:60:50", "B=0:0.005:50", "operator.theta0=0.009:0.011:9"],
                  duration=5.0)
    assert np.allclose(r.grid("operator.theta0")[0, 0], RELEASES) and np.allclose(r.grid("K")[:, 0, 0], np.linspace(1, 60, 50))
    return r


def _release_predictions(theta0: float) -> tuple[np.ndarray, np.ndarray]:
    """(predicted_at_rest, capture_probability) of the bench's 50 x 50 grid released at ``theta0``."""
    K, B = np.meshgrid(np.linspace(1, 60, 50), np.linspace(0, 0.005, 50), indexing="ij")
    out = _predictor(BENCH, BENCH_SPEC.motor, None, BENCH_SPEC.encoder, float(theta0))(
        {"K": K.ravel(), "B": B.ravel()}, duration=5.0)
    return (np.array(out["predicted_at_rest"], dtype=object).reshape(K.shape),
            np.asarray(out["capture_probability"], float).reshape(K.shape))


def _deciles(p: np.ndarray, caught: np.ndarray) -> tuple[float, float, float]:
    """(worst |measured - predicted| capture frequency over the probability deciles, Brier score, linear's Brier).

    Every run is one trial: caught (not at rest) or not, against its predicted capture probability ``p``
    (NaN where the loop is linearly unstable: left out); deciles with fewer than 100 runs are left out.
    The linear boundary predicts probability 0 on every linearly stable point.
    """
    ok = np.isfinite(p)
    worst = 0.0
    for lo in np.arange(0.0, 1.0, 0.1):
        sel = ok & (p >= lo) & (p < lo + 0.1 + (1e-9 if lo >= 0.85 else 0.0))
        if sel.sum() >= 100:
            worst = max(worst, abs(float(caught[sel].mean() - p[sel].mean())))
    return worst, float(np.mean((p[ok] - caught[ok]) ** 2)), float(np.mean(caught[ok]))


def _calibration(release_grid) -> tuple[float, float, float]:
    """:func:`_deciles` of the release grid, the probabilities predicted again for each release."""
    caught = ~release_grid.grid("at_rest").astype(bool)
    return _deciles(np.stack([_release_predictions(t)[1] for t in RELEASES], axis=-1), caught)


@pytest.mark.slow
def test_every_bench_miss_is_release_fragile_or_next_to_a_boundary(release_grid, bench_grid):
    """The decided misses of the 10 mrad grid are points whose outcome the release decides, or boundary cells.

    A point is release-fragile where its 9 releases (0.9 to 1.1 times 10 mrad) do not all end alike: no
    prediction of K and B alone can agree with every run there. Every other miss must be within one grid
    step of a predicted boundary (at rest, not at rest or undecided).
    """
    rest = release_grid.grid("at_rest").astype(bool)
    i0 = int(np.argmin(np.abs(RELEASES - 0.01)))
    np.testing.assert_array_equal(rest[:, :, i0], bench_grid.grid("at_rest"))  # one axis more, the same runs
    fragile = rest.any(axis=2) & ~rest.all(axis=2)
    pred, _ = _release_predictions(RELEASES[i0])
    known = np.vectorize(lambda x: x is not None, otypes=[bool])(pred)
    miss = known & (np.vectorize(bool, otypes=[bool])(pred) != rest[:, :, i0])
    assert 30 <= miss.sum() <= 0.02 * known.sum() and 150 <= fragile.sum() <= 400, (miss.sum(), fragile.sum())
    far = miss & ~fragile & (_class_distance(pred) > 1)
    assert not far.any(), [(k, b) for k, b in zip(release_grid.grid("K")[:, :, 0][far], release_grid.grid("B")[:, :, 0][far])]
    assert np.mean(fragile[miss]) >= 0.9  # nearly all of them are the release's doing
    # the check can fail: the linear boundary as the prediction misses the encoder's robust cycles inside it
    linear = bench_grid.grid("linear_stable").astype(bool)
    lin_miss = (linear != rest[:, :, i0]) & ~fragile & (_boundary_distance(linear) > 1)
    assert lin_miss.sum() >= 10, lin_miss.sum()


@pytest.mark.slow
def test_capture_probability_is_calibrated_over_releases(release_grid):
    """Of the runs predicted caught with probability p, a fraction p ends on a cycle (within 0.15 per decile)."""
    worst, brier, linear = _calibration(release_grid)
    assert worst <= 0.15, worst
    assert brier < 0.5 * linear, (brier, linear)


@pytest.mark.slow
@pytest.mark.parametrize("what, factor", [("basin", 2.0), ("basin", 0.5), ("decay", 2.0), ("decay", 0.5)])
def test_a_wrong_basin_or_decay_is_not_calibrated(release_grid, monkeypatch, what, factor):
    """The same runs against the capture probability with its basin width or its decrement off by 2."""
    from stabkit.sweep import capture

    if what == "basin":
        real = capture.basin_survival
        monkeypatch.setattr(capture, "basin_survival", lambda d, g, m=1: real(d, factor * g, m))
    else:
        real = capture.capture_probability
        monkeypatch.setattr(capture, "capture_probability",
                            lambda A0, thr, q, T, sig, w, c: real(A0, thr, q, T, factor * sig, w, factor * c))
    worst, _, _ = _calibration(release_grid)
    assert worst > 0.15, worst


@pytest.mark.slow
def test_capture_probability_is_calibrated_on_a_coarse_knob(tmp_path):
    """analyses/knob4k.toml (4 kHz, 1024 counts) without its brake's residual, released from 45 to 55 mrad."""
    text = (ROOT / "analyses" / "knob4k.toml").read_text()
    text, n = re.subn(r"(?m)^residual\s*=.*$", "residual = 0.0", text)
    assert n == 1
    (tmp_path / "knob.toml").write_text(text)
    r = run_sweep(load_spec(tmp_path / "knob.toml"), "virtual-wall",
                  ["K=0.2:10:50", "B=0:0.001:50", "theta0=0.045:0.055:9"], duration=2.0)
    p = np.asarray(r.points["capture_probability"], float)
    caught = ~np.asarray(r.points["at_rest"], bool)
    assert np.sum(np.isfinite(p) & (p > 0.1) & (p < 0.9)) >= 1000  # the grid has runs to calibrate on
    worst, brier, linear = _deciles(p, caught)
    assert worst <= 0.15 and brier < 0.5 * linear, (worst, brier, linear)


KNOB_4KHZ = """
[device]
J = 2e-5
b = 2e-4
T = 2.5e-4
[motor]
tau_max = 0.1
[encoder]
counts_per_rev = 1024
[operators.released]
type = "none"
theta0 = 0.01
[environments.wall]
type = "spring-damper"
K = 5.0
B = 0.0
[controllers.motor]
type = "motor-only"
[scenarios.knob]
operator = "released"
environment = "wall"
controller = "motor"
duration = 0.05
"""


def test_flags_warn_once_per_kind_and_mark_the_points(tmp_path, capsys):
    """A 4 kHz knob released under 2 counts, saturating, for 0.05 s: one stderr line per kind, a flags column."""
    spec = tmp_path / "knob.toml"
    spec.write_text(KNOB_4KHZ)
    csv = tmp_path / "knob.csv"
    argv = ["sweep", str(spec), "--scenario", "knob", "--param", "K=1:30:4", "--param", "theta0=0.004:0.04:3",
            "--workers", "1", "--no-progress"]
    assert cli_main.main([*argv, "--json"]) == 0
    out, err = capsys.readouterr()
    d = json.loads(out)
    q = 2 * math.pi / 1024
    K = np.array([p["K"] for p in d["points"]])
    x0 = np.array([p["theta0"] for p in d["points"]])
    short, sat = x0 < 2 * q, (0.1 < K * x0) | (0.1 < K * 2 * q)
    assert short.any() and sat.any() and (~short & ~sat).any() and (short & sat).any()
    # slow-transient: the 0.05 s run ends before the predicted end state (predicted_final_*) is reached
    slow = np.array([(p["predicted_final_at_rest"] != p["predicted_at_rest"])
                     or (p["predicted_final_bounded"] != p["predicted_bounded"]) for p in d["points"]])
    assert slow.any()
    for p, s, t, w in zip(d["points"], short, sat, slow):
        assert set(filter(None, p["flags"].split("+"))) == {n for n, on in (("short-release", s),
                                                                           ("motor-saturates", t),
                                                                           ("slow-transient", w)) if on}
    lines = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(lines) == 3, err
    assert f"{int(short.sum())} of 12 points flagged short-release" in lines[0] and "theta0" in lines[0]
    assert f"{int(sat.sum())} of 12 points flagged motor-saturates" in lines[1] and "tau_max" in lines[1]
    assert f"{int(slow.sum())} of 12 points flagged slow-transient" in lines[2] and "duration" in lines[2]
    assert len(d["warnings"]) == 3
    assert cli_main.main([*argv, "--csv", str(csv)]) == 0
    out, err = capsys.readouterr()
    assert sum("warning" in ln for ln in err.splitlines()) == 3
    rows = csv.read_text().splitlines()
    col = rows[0].split(",").index("flags")
    assert [r.split(",")[col] for r in rows[1:]] == [p["flags"] for p in d["points"]]


def test_flags_of_nothing_to_flag_are_empty_and_no_warning():
    K = np.array([1.0, 2.0])
    f = point_flags(K, np.array([0.05, 0.05]), np.array([10.0, 10.0]), 2 * math.pi / 2000)
    assert f.tolist() == ["", ""]
    from stabkit.sweep.run import flag_warnings

    assert flag_warnings(f) == ()


def test_help_says_what_to_change(capsys):
    with pytest.raises(SystemExit):
        cli_main.main(["sweep", "--help"])
    out = "".join(capsys.readouterr().out.split())  # argparse wraps lines (and hyphenated words)
    for needle in ("short-release", "motor-saturates", "undecided", "capture-saturates", "bounded", "atrest",
                   "theta0", "tau_max"):
        assert needle in out, needle


def test_coulomb_friction_stops_the_cycles_it_is_predicted_to_stop():
    """5 mN m of Coulomb friction: the released runs that cycle without it come to rest, as its describing function says."""
    spec = BENCH_SPEC.replace_hardware("device", coulomb=0.005)
    grid = ["K=18:30:5", "B=0:0.001:3"]
    r = run_sweep(spec, virtual_wall_scenario(spec, theta0=0.01), grid, duration=2.0, n_workers=1)
    bare = run_sweep(BENCH_SPEC, virtual_wall_scenario(BENCH_SPEC, theta0=0.01), grid, duration=2.0, n_workers=1)
    cycled = ~bare.points["at_rest"]
    assert cycled.sum() >= 4 and not np.any(bare.points["predicted_at_rest"][cycled & ~bare.points["linear_stable"]])
    assert np.all(r.points["at_rest"][cycled]) and np.all(r.points["predicted_at_rest"][cycled])
    assert r.agreement["at_rest"] == 1.0
    # not the Abbott & Okamura bound alone: 2 f_c / q = 3.2 N m/rad is below every K here
    assert 2 * 0.005 / BENCH_SPEC.encoder.resolution < 18


def test_a_multi_count_orbit_coexists_with_rest_where_the_flow_predicts_rest():
    """The flow's misses inside its at-rest region: an exact cycle above the chatter threshold and rest coexist.

    Bench K = 23.9, B = 0.00051: the critical gain is above 4/pi (the quantizer DF's largest value), so the
    flow predicts rest; the consistency method finds exact orbits of the sampled loop above the chatter
    threshold, and neighbouring releases end on either attractor (the transient decides, stabkit/sweep/rest.py).
    The capture criterion (stabkit/sweep/capture.py) calls all three releases passing: 10 mrad is one of its misses.
    """
    from stabkit.analysis.quantizer_orbits import sampled_wall, symmetric_orbits
    from stabkit.models.plant import LinearPlant
    from stabkit.sweep.rest import chatter_threshold

    K, B, q = 1.0 + 59.0 * 19 / 49, 0.005 * 5 / 49, BENCH_SPEC.encoder.resolution  # a cell of the README's grid
    gc, _, om = gain_margins(BENCH.J, BENCH.b, BENCH.T, 0, np.array([K]), np.array([B]))
    assert 4 / math.pi < gc[0] < 1.5
    pred = _predictor(BENCH, BENCH_SPEC.motor, None, BENCH_SPEC.encoder, 0.01)({"K": np.array([K]), "B": np.array([B])})
    assert pred["predicted_at_rest"][0]
    sw = sampled_wall(LinearPlant.of(BENCH, BENCH_SPEC.motor), K, B, q, BENCH_SPEC.motor.tau_max)
    n_star = 2 * math.pi / (om[0] * BENCH.T)
    orbs = symmetric_orbits(sw, range(int(0.7 * n_star), int(1.4 * n_star) + 2), 3.6, n_amplitudes=60)
    thr = float(chatter_threshold(q, 0.01))
    big = [o for o in orbs if 2 * o.peak > thr]
    assert big and all(o.margin > 0 for o in big)
    grid = [f"K={K}:{K}:1", f"B={B}:{B}:1", "theta0=0.0095:0.0105:3"]
    r = run_sweep(BENCH_SPEC, "virtual-wall", grid, duration=5.0, n_workers=1)
    assert r.points["at_rest"].tolist() == [True, False, True], r.points["tail_ptp"] / q
    assert r.points["predicted_at_rest"].all()
    assert r.points["tail_ptp"][1] > thr and r.points["tail_ptp"][1] <= 2 * max(o.peak for o in big) * 1.05


def _sampled_interval_widths(A: float, period: float, n: int, rng) -> np.ndarray:
    """Consistency interval widths [q = 1] of sampled sinusoids, computed directly: the offsets for which every
    sample of one period still rounds to its count, for random phases and periods within 5 %."""
    W = np.empty(n)
    for i in range(n):
        P = period * (1.0 + 0.05 * rng.standard_normal())
        th = A * np.sin(2 * np.pi * np.arange(int(P) + 1) / P + rng.uniform(0, 2 * np.pi))
        c = np.floor(th + 0.5)
        W[i] = np.min(c + 0.5 - th) + np.min(th - (c - 0.5))
    return W


@pytest.mark.parametrize("A, period", [(1.6, 40.0), (1.8, 50.0), (2.3, 46.0), (2.8, 64.0), (3.4, 40.0)])
def test_basin_survival_is_the_sampled_consistency_interval(A, period):
    """P(W > d) of the crossings' closed form against the interval of sampled sinusoids (within 0.05)."""
    from stabkit.sweep.capture import basin_survival

    W = _sampled_interval_widths(A, period, 6000, np.random.default_rng(7))
    e = np.arange(1, int(np.floor(A + 0.5)) + 1) - 0.5
    g = 2 * np.pi / period * np.sqrt(A ** 2 - e ** 2)  # the position step at each edge's crossings
    for frac in (0.25, 0.5, 1.0, 2.0):
        d = frac * W.mean()
        assert abs(float(basin_survival(np.array(d), g, 4)) - np.mean(W > d)) < 0.05, (frac, d)


def test_basin_survival_closed_form_is_the_min_of_uniform_phases():
    """H(d) (1 + sum d/(g - d)) against W = min u + min (g - u), u ~ U(0, g) independent (Monte Carlo, 1 %)."""
    from stabkit.sweep.capture import basin_survival

    rng = np.random.default_rng(3)
    g = np.array([0.05, 0.12, 0.2, 0.2, 0.31])
    u = rng.uniform(0.0, 1.0, (200_000, g.size)) * g
    W = u.min(axis=1) + (g - u).min(axis=1)
    d = np.array([0.0, 0.005, 0.01, 0.02, 0.03, 0.045, 0.06])
    got = basin_survival(d, np.broadcast_to(g, (d.size, g.size)))
    np.testing.assert_allclose(got, [np.mean(W > x) for x in d], atol=0.01)
    assert got[-1] == 0.0 and got[0] == 1.0  # wider than the narrowest gap: never; no decrement: always
    # four crossings of one step are the same as the step listed four times
    np.testing.assert_allclose(basin_survival(d, np.broadcast_to(g, (d.size, g.size)), 4),
                               basin_survival(d, np.broadcast_to(np.repeat(g, 4), (d.size, 4 * g.size))))


def test_capture_probability_is_the_survival_at_the_pole_decrement():
    """The bench at K = 45, B = 0.003: python-control's dominant pole gives the decrement per period; the largest
    survival over a dense window of amplitudes, edges crossed four times each, is capture_probability's."""
    from stabkit.sweep.capture import capture_probability
    from stabkit.sweep.rest import chatter_threshold

    J, b, T, q = BENCH.J, BENCH.b, BENCH.T, BENCH_SPEC.encoder.resolution
    K, B, A0 = 45.0, 0.003, 0.01
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    H = control.tf([K + B / T, -B / T], [1.0, 0.0], T)
    p = control.poles(control.feedback(G, H))
    z = p[np.argmax(np.abs(p))]
    sig, w = math.log(abs(z)) / T, abs(np.angle(z)) / T
    thr = 0.5 * float(chatter_threshold(q, A0))
    best = 0.0
    for A in np.linspace(thr, min(A0, thr + 4 * q), 4001):
        d = A * (1 - math.exp(sig * 2 * math.pi / w))
        g = [w * T * math.sqrt(A * A - e * e) for e in (np.arange(1, 20) - 0.5) * q if e < A]
        if d < min(g):
            H_ = np.prod([(1 - d / x) ** 4 for x in g])
            best = max(best, H_ * (1 + 4 * sum(d / (x - d) for x in g)))
    P, Ac = capture_probability(np.array([A0]), np.array([thr]), q, T, np.array([sig]), np.array([w]), np.zeros(1))
    assert 0.05 < best < 0.95  # a point where the criterion is not trivially 0 or 1
    assert P[0] == pytest.approx(best, abs=0.02) and thr <= Ac[0] <= A0


def test_capture_decrement_with_friction_is_the_amplitude_equation_over_one_period(monkeypatch):
    """With Coulomb friction's c > 0 the decrement handed to the basin is A - A(P) of dA/dt = sigma A - c,
    integrated here by scipy over one period P = 2 pi / w (the frozen c/A of a rate would be 0.5 % off)."""
    from scipy.integrate import solve_ivp

    from stabkit.sweep import capture

    seen = {}
    real = capture.basin_survival

    def spy(d, g, m=1):
        seen["d"] = np.array(d, copy=True)
        return real(d, g, m)

    monkeypatch.setattr(capture, "basin_survival", spy)
    q, T, sig, w, c, A0 = 2 * math.pi / 2000, 2e-4, -3.0, 2 * math.pi * 40, 0.004, 0.01
    thr = 1.5 * q
    capture.capture_probability(np.array([A0]), np.array([thr]), q, T, np.array([sig]), np.array([w]), np.array([c]))
    A = thr + np.linspace(0.0, 1.0, capture._N_A) * (min(A0, thr + capture._SPAN * q) - thr)
    P = 2 * math.pi / w
    for a, d in zip(A[::16], seen["d"][0][::16]):
        end = solve_ivp(lambda t, y: sig * y - c, (0.0, P), [a], rtol=1e-12, atol=1e-15).y[0, -1]
        assert d == pytest.approx(a - end, rel=1e-9)


def test_undecided_points_are_flagged_and_warned():
    """Where predicted_at_rest is null (capture and rest about equally likely) the point's flags say
    'undecided', nowhere else, and the sweep's warnings count them."""
    from stabkit.spec import load_default
    from stabkit.sweep import run_sweep

    r = run_sweep(load_default(), "virtual-wall", ["K=1:60:20", "B=0:0.005:20"], duration=1.0, n_workers=1)
    pred = list(r.points["predicted_at_rest"])
    flagged = ["undecided" in f for f in r.points["flags"]]
    assert any(p is None for p in pred) and flagged == [p is None for p in pred]
    line = [w for w in r.warnings if "flagged undecided" in w]
    assert len(line) == 1 and line[0].startswith(f"{sum(flagged)} of 400 points")


def test_run_sweep_widens_a_column_a_later_block_needs(monkeypatch):
    """Blocks of one grid may differ in a column's dtype (a group's flags longer, a null prediction later):
    the assembled column keeps every value, none truncated or coerced to False."""
    import types

    from stabkit.sweep import run as R

    blocks = [R.SweepBlock(np.array([0, 1]), {"flags": np.array(["", ""]), "predicted_at_rest": np.array([True, False])}),
              R.SweepBlock(np.array([2, 3]), {"flags": np.array(["motor-saturates", "undecided"]),
                                              "predicted_at_rest": np.array([None, True], dtype=object)})]

    class Fake:
        n_points = 4

        def __iter__(self):
            yield from blocks
            self.result = types.SimpleNamespace(columns=("flags", "predicted_at_rest"))

    monkeypatch.setattr(R, "iter_sweep", lambda *a, **k: Fake())
    monkeypatch.setattr(R.dataclasses, "replace", lambda res, points: points)
    points = R.run_sweep(None, "x", [])
    assert points["flags"].tolist() == ["", "", "motor-saturates", "undecided"]
    assert points["predicted_at_rest"].tolist() == [True, False, None, True]
