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
from pathlib import Path

import control
import numpy as np
import pytest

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
