"""The Fig. 9 motor-stiffness row on a device with a current loop and a fractional delay.

The applied motor torque of a linear law answers the encoder angle through the delay, the hold
with its fractional delay and the current loop (:func:`stabkit.simulation.shaft.answered_angle`).
(a) answered_angle against python-control: the lag discretised on a fine grid (ZOH, c2d) driven by
    the held, fractionally delayed command;
(b) on an untuned 2 kHz hybrid wheel (d = 1 + 100 us, 250 us current loop) the simulated
    stiffness-bounding law renders, against that angle and to 1e-4, the k_lim that `stabkit bounds`
    reports for it (the exact passive limit of a spring with the fractional delay, 23.21 N m/rad, not
    2b/(3T) = 26.67), while against the bare penetration it reads more than 1 % steep (what the row
    used to measure);
(c) the row can fail: a k_lim 2 % off either way disagrees.
"""
import re
from pathlib import Path

import control
import numpy as np
import pytest

from stabkit.analysis.limits import configuration_limits
from stabkit.simulation.shaft import answered_angle, shaft_stiffness
from stabkit.spec import load_spec
from stabkit.validation.paper_checks import stiffness_bounding_verdicts
from stabkit.validation.run import run_scenario

WHEEL = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "wheel2k_untuned.toml")


def _fine_reference(theta_q, T, d, lag, t_f, n_fine=100):
    """The lag's response on a grid of T / n_fine, input u(k - 1) for t_f then u(k), sampled at kT."""
    u = np.concatenate([np.full(d, theta_q[0]), theta_q[:theta_q.size - d]]) if d else np.array(theta_q)
    h = T / n_fine
    n_f = int(round(t_f / h))
    assert abs(n_f * h - t_f) < 1e-15
    prev = np.concatenate([u[:1], u[:-1]])
    fine = np.where(np.arange(n_fine)[None, :] < n_f, prev[:, None], u[:, None]).ravel()
    sysd = control.c2d(control.tf([1.0], [lag, 1.0]), h, method="zoh")
    # start at rest on u[0]: the response to (input - u[0]) plus u[0]
    resp = control.forced_response(sysd, U=fine - u[0])
    return np.asarray(resp.outputs)[::n_fine] + u[0]


@pytest.mark.parametrize("d,lag,t_f", [(0, 2.5e-4, 0.0), (1, 2.5e-4, 1e-4), (2, 1e-4, 3e-4)])
def test_answered_angle_against_python_control(d, lag, t_f):
    T = 5e-4
    rng = np.random.default_rng(3)
    th = np.cumsum(rng.normal(0.0, 1e-3, 400))
    ours = answered_angle(th, T, d, lag, t_f)
    ref = _fine_reference(th, T, d, lag, t_f)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12 * np.max(np.abs(th)))


def test_answered_angle_without_lag_is_the_delayed_angle():
    th = np.arange(10.0)
    np.testing.assert_array_equal(answered_angle(th, 1e-3, 2), [0, 0, 0, 1, 2, 3, 4, 5, 6, 7])


@pytest.fixture(scope="module")
def wheel_run():
    return run_scenario(WHEEL, WHEEL.scenarios["stiffness-bounding"])


def _k_lim():
    """What `stabkit bounds` says stiffness bounding renders on the wheel (its default k_lim)."""
    from stabkit.analysis.limits import configuration_limits

    rows = configuration_limits(WHEEL)
    sb = next(c for c in rows if c.name == "with stiffness bounding")
    return sb.facts["k_lim"]


def test_wheel_law_renders_k_lim_against_the_answered_angle(wheel_run):
    dev, p = WHEEL.device, wheel_run.params
    m = wheel_run.member(0)
    args = (1.0, 0.4, float(p["tau_max"]), WHEEL.brake.tau_max, dev.delay, float(p["viscous"]), float(p["coulomb"]))
    ref = answered_angle(m["theta_q"], dev.T, dev.delay, WHEEL.motor.current_lag, wheel_run.fractional_delay)
    exact = shaft_stiffness(m, *args, motor_reference=ref).motor
    bare = shaft_stiffness(m, *args).motor
    assert exact == pytest.approx(_k_lim(), rel=1e-4)
    assert bare > 1.01 * _k_lim()  # the lag reads steeper against the penetration while the hand slows


@pytest.mark.parametrize("factor", [1.0, 0.98, 1.02])
def test_wheel_row_agrees_and_a_wrong_k_lim_fails(wheel_run, factor):
    env = WHEEL.scenarios["stiffness-bounding"].environment
    rows = stiffness_bounding_verdicts(wheel_run, None, env.K, factor * _k_lim(), env.theta_w,
                                       WHEEL.encoder.resolution, WHEEL.brake.tau_max, WHEEL.device.delay)
    row = next(v for v in rows if v.name.startswith("Fig. 9: motor's stiffness"))
    assert row.agree is (factor == 1.0), (row.predicted, row.measured)


def test_pure_fractional_delay_branch_against_the_simulated_law(tmp_path):
    """Without a current loop the torque at kT is still the previous command for t_f: the wheel with
    current_lag = 0 renders its k_lim against that angle to rounding, not against the unshifted one."""
    text = (Path(__file__).resolve().parents[1] / "analyses" / "wheel2k_untuned.toml").read_text()
    assert "current_lag = 2.5e-4" in text
    path = tmp_path / "wheel_nolag.toml"
    path.write_text(text.replace("current_lag = 2.5e-4", "current_lag = 0.0"))
    spec = load_spec(path)
    run = run_scenario(spec, spec.scenarios["stiffness-bounding"])
    dev, p, m = spec.device, run.params, run.member(0)
    args = (1.0, 0.4, float(p["tau_max"]), spec.brake.tau_max, dev.delay, float(p["viscous"]), float(p["coulomb"]))
    k_lim = _k_lim()  # the same device's bound: the current loop does not enter it
    shifted = answered_angle(m["theta_q"], dev.T, dev.delay, 0.0, run.fractional_delay)
    assert shaft_stiffness(m, *args, motor_reference=shifted).motor == pytest.approx(k_lim, rel=1e-9)
    plain = answered_angle(m["theta_q"], dev.T, dev.delay, 0.0, 0.0)
    assert abs(shaft_stiffness(m, *args, motor_reference=plain).motor / k_lim - 1) > 1e-3



KNEE_PATH = Path(__file__).resolve().parents[1] / "analyses" / "exoknee500_untuned.toml"


@pytest.fixture(scope="module")
def knee_big_brake(tmp_path_factory):
    """The untuned 500 Hz knee (d = 1 + 0.5 ms) with a 300 N m brake: the brake carries the wall long enough
    to fit (its own 30 N m brake reaches the limit 3 samples after contact: those rows are not applicable)."""
    text = KNEE_PATH.read_text()
    assert "tau_max = 30.0      # N m" in text
    path = tmp_path_factory.mktemp("knee") / "knee300.toml"
    path.write_text(text.replace("tau_max = 30.0      # N m", "tau_max = 300.0     # N m"))
    spec = load_spec(path)
    return spec, run_scenario(spec, spec.scenarios["stiffness-bounding"])


@pytest.mark.parametrize("brake_factor", [1.0, 0.9, 1.1])
def test_brake_share_with_a_fractional_delay_is_fitted_against_the_reading_it_answers(knee_big_brake, brake_factor):
    """The brake's limit sampled at kT is the command of k - d - 1 under a fractional delay.

    Fitted against it the brake renders K - k_lim to 1 %; against the reading of k - d (what the row
    used) 4 % and more off. The rows can fail: a prediction whose brake share is 10 % wrong disagrees.
    """
    spec, run = knee_big_brake
    env, dev = spec.scenarios["stiffness-bounding"].environment, spec.device
    k_lim = next(c for c in configuration_limits(spec) if c.name == "with stiffness bounding").facts["k_lim"]
    m, p = run.member(0), run.params
    args = (1.0, env.theta_w, float(p["tau_max"]), spec.brake.tau_max, dev.delay, float(p["viscous"]),
            float(p["coulomb"]))
    right = shaft_stiffness(m, *args, brake_delay=dev.delay + 1)
    assert right.n_brake >= 10
    assert right.brake == pytest.approx(env.K - k_lim, rel=0.01)
    assert abs(shaft_stiffness(m, *args).brake / (env.K - k_lim) - 1) > 0.04
    K_pred = k_lim + brake_factor * (env.K - k_lim)
    rows = stiffness_bounding_verdicts(run, None, K_pred, k_lim, env.theta_w, spec.encoder.resolution,
                                       spec.brake.tau_max, dev.delay)
    brake = next(v for v in rows if v.name == "Fig. 9: brake supplies the difference K - k_lim")
    assert brake.status != "not_applicable" and brake.agree is (brake_factor == 1.0), (brake.predicted, brake.measured)


def test_a_brake_at_its_limit_within_a_few_samples_is_not_fitted():
    """The knee's own 30 N m brake: its loading range is 3-4 samples; the rows say so with the numbers."""
    spec = load_spec(KNEE_PATH)
    run = run_scenario(spec, spec.scenarios["stiffness-bounding"])
    env = spec.scenarios["stiffness-bounding"].environment
    k_lim = next(c for c in configuration_limits(spec) if c.name == "with stiffness bounding").facts["k_lim"]
    rows = {v.name: v for v in stiffness_bounding_verdicts(run, None, env.K, k_lim, env.theta_w,
                                                            spec.encoder.resolution, spec.brake.tau_max,
                                                            spec.device.delay)}
    for name in ("Fig. 9: brake supplies the difference K - k_lim", "Fig. 9: displayed stiffness while loading"):
        assert rows[name].status == "not_applicable", rows[name]
        assert re.search(r"only [0-4] samples \(fewer than 5\).*tau_max = 30\b", rows[name].reason), rows[name].reason
