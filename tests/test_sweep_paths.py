"""Sweeps of any scenario over paths into the spec (stabkit.sweep.plan, stabkit.spec.paths).

Every sweep point must be what a single run of the same spec, with the
number written in the file, gives: the references here load the changed
spec text independently (string edits of the TOML, not ``spec_with``) and
run :func:`stabkit.simulation.simulate` once per point.
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stabkit.errors import InputError
from stabkit.spec import load_spec, parse_spec
from stabkit.sweep import run_sweep
from stabkit.sweep.plan import plan_axes
from stabkit.sweep.scenario import get_scenario
from stabkit.spec.grid import make_grid
from stabkit.validation.run import run_scenario

#: the summaries a sweep point reports that a single run has too
SUMMARIES = ("passive", "min_operator_work", "min_motor_energy", "tail_ptp")

#: a device unlike the bench: 1 kHz, one sample of delay, a current loop, a coarse encoder, a hand on a wall
AXIS = """
[device]
J = 2e-4
b = 0.004
T = 1e-3
delay = 1
[motor]
tau_max = 0.5
current_lag = 2e-4
[encoder]
counts_per_rev = 4096
[operators.hand]
type = "impedance"
mass = 1e-4
damping = 0.002
stiffness = 2.0
trajectory = "push-release"
theta_end = 0.25
t_start = 0.05
t_in = 0.2
t_hold = 0.2
t_out = 0.2
[environments.wall]
type = "unilateral-wall"
K = 3.0
theta_w = 0.1
[environments.spring]
type = "active-spring"
k1 = 0.5
theta_w = 0.1
[controllers.motor]
type = "motor-only"
[controllers.eb]
type = "energy-bounding"
[scenarios.touch]
operator = "hand"
environment = "wall"
controller = "motor"
duration = 0.8
[environments.bilateral]
type = "spring-damper"
K = 3.0
theta_w = 0.1
[scenarios.hold]
operator = "hand"
environment = "bilateral"
controller = "motor"
duration = 0.8
[scenarios.spring]
operator = "hand"
environment = "spring"
controller = "eb"
duration = 0.8
"""


#: AXIS with a stiffness-bounding controller on the hand's wall
BOUND = AXIS + """
[controllers.sb]
type = "stiffness-bounding"
[scenarios.bound]
operator = "hand"
environment = "wall"
controller = "sb"
duration = 0.5
"""


def _edit(text: str, table: str, field: str, value) -> str:
    """The spec text with ``field = value`` in ``[table]`` (replaced, or added after the header)."""
    head = f"[{table}]\n"
    start = text.index(head) + len(head)
    end = text.find("\n[", start)
    end = len(text) if end < 0 else end + 1
    body = text[start:end]
    line = f"{field} = {value!r}\n"
    if re.search(rf"^{field} = .*$", body, flags=re.M):
        body = re.sub(rf"^{field} = .*\n", line, body, flags=re.M)
    else:
        body = line + body
    return text[:start] + body + text[end:]


def _single(text: str, scenario: str):
    spec = parse_spec(text)
    return run_scenario(spec, spec.scenarios[scenario], keep_series=False, events=False)


def _assert_point_equals(result, i: int, ref) -> None:
    for k in SUMMARIES:
        got, want = result.points[k][i], np.asarray(getattr(ref, k)).reshape(-1)[0]
        assert got == want, f"point {i}: {k} = {got!r}, single run {want!r}"
    assert result.points["bounded"][i] == bool(np.asarray(ref.stable).reshape(-1)[0])


def test_energy_bounding_k2_is_batched_and_equals_single_runs():
    """The bench's energy-bounding scenario over its active spring's k2 (a batch parameter), bit for bit."""
    spec = load_spec()
    base = get_scenario(spec, "energy-bounding")
    planned = plan_axes(spec, "energy-bounding", base, make_grid(["environment.k2=10:400:3"]).axes,
                        lambda s: get_scenario(s, "energy-bounding"))
    assert planned[0].batch == "k2"
    res = run_sweep(spec, "energy-bounding", ["environment.k2=10:400:3"], n_workers=1)
    from stabkit.spec import default_spec_text

    src = default_spec_text()  # the embedded bench: its text is edited independently of spec_with
    env = spec.scenarios["energy-bounding"].environment_name
    for i, k2 in enumerate(res.axes["environment.k2"]):
        one = _single(_edit(src, f"environments.{env}", "k2", float(k2)), "energy-bounding")
        _assert_point_equals(res, i, one)
        assert res.points["min_observer"][i] == np.asarray(one.min_observer).reshape(-1)[0]
    # the paper's observer need not measure the port energy (tests/test_energy_bounding_observer.py): no claim
    assert res.points["predicted_passive"].tolist() == [None] * 3
    assert res.points["predicted_stable"].tolist() == [None] * 3


def test_derived_default_is_rebuilt_not_batched():
    """k1 of a spring whose k2 defaults to 10 k1: a batch of k1 alone would keep k2; the plan rebuilds it."""
    spec = parse_spec(AXIS)
    base = get_scenario(spec, "spring")
    planned = plan_axes(spec, "spring", base, make_grid(["environment.k1=0.2:1.0:3"]).axes,
                        lambda s: get_scenario(s, "spring"))
    assert planned[0].batch is None
    res = run_sweep(spec, "spring", ["environment.k1=0.2:1.0:3"], n_workers=1)
    for i, k1 in enumerate(res.axes["environment.k1"]):
        _assert_point_equals(res, i, _single(_edit(AXIS, "environments.spring", "k1", float(k1)), "spring"))
    assert "min_observer" in res.points


def test_three_parameter_grid_over_T_delay_and_K_equals_separate_runs():
    """device.T and device.delay change the discretisation (rebuilt groups), environment.K is batched."""
    spec = parse_spec(AXIS)
    res = run_sweep(spec, "hold", ["device.T=5e-4:1e-3:2", "device.delay=0:1:2", "environment.K=1:20:3"],
                    n_workers=2)
    assert res.shape == (2, 2, 3) and res.n_points == 12
    assert res.n_chunks == 4  # one group (one batched simulation) per (T, delay)
    pts = res.points
    for i in range(res.n_points):
        text = _edit(_edit(_edit(AXIS, "device", "T", float(pts["device.T"][i])), "device", "delay",
                           int(pts["device.delay"][i])), "environments.bilateral", "K", float(pts["environment.K"][i]))
        _assert_point_equals(res, i, _single(text, "hold"))
    # the linear boundary applies to a motor-rendered wall; the stiff, slow, delayed points are predicted unstable
    pred = pts["predicted_stable"].astype(bool)
    assert pred.any() and not pred.all()


def test_predicted_stable_of_a_held_wall_against_python_control():
    """predicted_stable of the motor-rendered bilateral wall with a hand: python-control poles of the same loop;
    none for a unilateral wall (linear only in contact, which the run's last quarter may not see)."""
    touch = run_sweep(parse_spec(AXIS), "touch", ["environment.K=1:60:12"], n_workers=1, duration=0.05)
    assert set(touch.points["predicted_stable"].tolist()) == {None}
    import control as ct

    spec = parse_spec(AXIS)
    res = run_sweep(spec, "hold", ["environment.K=1:60:12"], n_workers=1, duration=0.05)
    dev, mot = spec.device, spec.motor
    hand = spec.operators["hand"]
    # passivity: only ever predicted True, never above Colgate & Schenkel's 2b/((2d+1)T) (the lag lowers it)
    for K, pp in zip(touch.axes["environment.K"], touch.points["predicted_passive"].tolist()):
        assert pp in (True, None) and (pp is None or K <= 2 * dev.b / (3 * dev.T))
    assert touch.points["predicted_passive"].tolist()[0] is True
    # the held wall starts compressed (hand at 0, wall at 0.1): its spring energy goes to the hand, no prediction
    assert set(res.points["predicted_passive"].tolist()) == {None}
    for K, pred in zip(res.axes["environment.K"], res.points["predicted_stable"].tolist()):
        s = ct.tf("s")
        G = 1 / ((dev.J + hand.m_h) * s ** 2 + (dev.b + hand.b_h) * s + hand.k_h) / (mot.current_lag * s + 1)
        Gz = ct.c2d(ct.ss(G), dev.T, "zoh")
        wall = ct.tf([K], [1] + [0] * dev.delay, dev.T)  # K z^-d
        loop = ct.feedback(Gz, wall)
        stable = bool(np.all(np.abs(ct.poles(loop)) < 1))
        if abs(np.max(np.abs(ct.poles(loop))) - 1) > 1e-6:
            assert pred is stable, f"K = {K:g}: predicted {pred}, python-control poles say {stable}"


@pytest.mark.parametrize("param, message", [
    ("motor.tau", "unknown field of [motor]"),
    ("brakes.tau_max", "unknown section 'brakes'"),
    ("device.T=0:1e-3:2", "T: must be > 0"),
    ("device.delay=0:1:3", "delay = 0.5: the spec would be refused"),
    ("environment.type", "is not a number"),
    ("environment.bogus", "unknown field"),
    ("scenario.duration", "the duration is the same for every point"),
    ("brake.tau_max", "the spec has no [brake] table"),
])
def test_bad_paths_name_the_path(param, message):
    spec = parse_spec(AXIS)
    if "=" not in param:
        param += "=1:2:2"
    with pytest.raises(InputError, match=re.escape(message)) as exc:
        run_sweep(spec, "touch", [param], n_workers=1, duration=0.01)
    assert param.split("=")[0] in str(exc.value)


def test_paths_of_the_builtin_scenario_and_duplicates_are_refused():
    spec = parse_spec(AXIS)
    with pytest.raises(InputError, match="not a \\[scenarios.NAME\\]"):
        run_sweep(spec, "virtual-wall", ["environment.K=1:2:2"], n_workers=1, duration=0.01)
    with pytest.raises(InputError, match="set the same parameter"):
        run_sweep(load_spec(), "motor-only-wall", ["K=1:2:2", "environment.K=1:2:2"], n_workers=1, duration=0.01)


def test_released_wall_T_sweep_equals_the_spec_written_with_that_T():
    """A released-wall scenario of the spec (the virtual-wall sweep) over device.T: each group its own spec."""
    text = AXIS + """
[environments.sd]
type = "spring-damper"
K = 2.0
[operators.released]
type = "none"
theta0 = 0.02
[scenarios.release]
operator = "released"
environment = "sd"
controller = "motor"
duration = 0.3
"""
    spec = parse_spec(text)
    res = run_sweep(spec, "release", ["device.T=2.5e-4:1e-3:2", "K=1:10:2"], n_workers=1)
    for i in range(res.n_points):
        T, K = float(res.points["device.T"][i]), float(res.points["K"][i])
        one = run_sweep(parse_spec(_edit(text, "device", "T", T)), "release", [f"K={K!r}:{K!r}:1"], n_workers=1)
        for k in ("bounded", "at_rest", "passive", "predicted_bounded", "predicted_at_rest"):
            assert res.points[k][i] == one.points[k][0], (k, T, K)


def test_cli_sweeps_a_general_scenario_and_refuses_a_bad_path(tmp_path):
    spec = tmp_path / "axis.toml"
    spec.write_text(AXIS)
    out = subprocess.run([sys.executable, "-m", "stabkit", "sweep", str(spec), "--scenario", "hold",
                          "--param", "environment.K=1:30:2", "--duration", "0.2", "--workers", "1", "--no-progress"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "measured stable" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "stabkit", "sweep", str(spec), "--scenario", "touch",
                          "--param", "operator.stifness=1:2:2", "--workers", "1"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "operator.stifness" in bad.stderr


def test_stiffness_bound_predicts_passive_below_the_limit_and_nothing_above():
    """predicted_passive of stiffness bounding: True for k_lim <= 2b/((2d+1)T) (eq. 13-14), null above."""
    spec = parse_spec(BOUND)
    limit = 2 * spec.device.b / (3 * spec.device.T)  # d = 1, no current loop in this limit's check below
    res = run_sweep(spec, "bound", [f"controller.k_lim={0.5 * limit!r}:{2 * limit!r}:4"], n_workers=1)
    pred = res.points["predicted_passive"].tolist()
    from stabkit.analysis.passivity import passive_K_max

    exact = passive_K_max(spec.device.b, 0.0, spec.device.T, 1, current_lag=spec.motor.current_lag)
    assert exact < limit  # the current loop lowers the limit (Diolaiti et al. 2006)
    for k_lim, p in zip(res.axes["controller.k_lim"], pred):
        assert p is (True if k_lim <= exact else None), (k_lim, p)
    m = sum(p is not None for p in pred)
    assert 0 < m < 4 and res.agreement.get("passive_predicted_points") == m
    assert "of %d points with a prediction" % m in res.as_text()


def test_streamed_csv_is_the_held_csv_and_keeps_no_rows(tmp_path):
    """iter_sweep + stream_csv (what ``stabkit sweep --csv`` writes) against run_sweep's CSV of the same grid."""
    from stabkit.sweep import iter_sweep
    from stabkit.sweep.result import stream_csv

    spec = load_spec()
    params = ["K=1:120:5", "B=0:0.01:3", "J=8e-5:1.2e-4:2"]
    held = run_sweep(spec, "virtual-wall", params, duration=0.1, n_workers=2, chunk_size=4)
    run = iter_sweep(spec, "virtual-wall", params, duration=0.1, n_workers=2, chunk_size=4)
    text = "".join(stream_csv(run, rows_per_chunk=3))
    assert text == "".join(held.csv_chunks())
    assert run.result.points == {} and run.result.agreement == held.agreement
    assert run.result.as_text() == held.as_text().replace(f"{held.scenario_steps_per_s:.3g}",
                                                          f"{run.result.scenario_steps_per_s:.3g}").replace(
        f"{held.wall_time:.2f}", f"{run.result.wall_time:.2f}")
    assert run.result.warnings == held.warnings


def test_displayed_stiffness_of_a_touched_wall_is_the_wall_below_saturation():
    """displayed_K of a motor-rendered unilateral wall with a hand: the wall's K while the motor does not
    saturate (an independent least squares on the run's own series), lower once it saturates."""
    spec = parse_spec(AXIS)
    res = run_sweep(spec, "touch", ["environment.K=0.5:2:3"], n_workers=1)
    for K, Kd in zip(res.axes["environment.K"], res.points["displayed_K"]):
        sc = parse_spec(_edit(AXIS, "environments.wall", "K", float(K))).scenarios["touch"]
        one = run_scenario(parse_spec(_edit(AXIS, "environments.wall", "K", float(K))), sc)
        x = one.series["theta"] - 0.1
        c = x > 0
        A = np.stack([x[c], one.series["omega"][c]], axis=1)
        k_fit = np.linalg.lstsq(A, -one.series["tau_m"][c], rcond=None)[0][0]
        assert abs(Kd - k_fit) <= 0.02 * K, (K, Kd, k_fit)  # the sweep records every 0.25 ms, the run every sample
        assert abs(Kd - K) <= 0.1 * K  # quantization of the 4096-count encoder, one sample of delay


def test_maps_of_a_sweep_with_null_predictions(tmp_path):
    """The --html page of a general sweep: counts over the predicted points, null cells in the legend."""
    from stabkit.report.sweep_maps import maps_page

    spec = parse_spec(BOUND)
    res = run_sweep(spec, "bound", ["controller.k_lim=1:10:3", "environment.K=3:12:2"], n_workers=1)
    assert res.kinds() == ("passive",)
    page = maps_page(res)
    measured, predicted = res.count("passive")
    m = res.agreement["passive_predicted_points"]
    assert 0 < m < res.n_points and predicted <= m
    assert f"<td>{measured}</td><td>{predicted}</td>" in page and f"of {m} points with a prediction" in page
    assert "no prediction or undecided (simulation says yes)" in page or "no prediction or undecided (simulation says no)" in page


def test_energy_stiffness_bounding_reports_its_observer():
    """The bench's stiffness-bounding scenario (energy + stiffness bounding) has an observer: min_observer is there."""
    spec = load_spec()
    res = run_sweep(spec, "stiffness-bounding", ["environment.K=40:120:2"], n_workers=1, duration=0.5)
    assert "min_observer" in res.points and np.all(np.isfinite(res.points["min_observer"]))


def test_a_filter_nothing_reads_is_warned():
    """Sweeping scenario.velocity_filter_hz of a released spring-damper wall changes no column: said once."""
    spec = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "linear_filtered.toml")
    r = run_sweep(spec, "released-unfiltered", ["scenario.velocity_filter_hz=20:2000:2", "K=5000:30000:3"],
                  duration=0.2, n_workers=1)
    notes = [w for w in r.warnings if "velocity_filter_hz changes nothing" in w]
    assert len(notes) == 1
    tail = np.asarray(r.points["tail_ptp"], float).reshape(r.shape)
    assert np.array_equal(tail[0], tail[1])  # the claim itself: the two filters' runs are the same
    other = run_sweep(spec, "released-unfiltered", ["K=5000:30000:3"], duration=0.2, n_workers=1)
    assert not any("changes nothing" in w for w in other.warnings)
