"""Runaways are never reported stable, energy is accounted, and no verdict comes from an overflow.

Each test compares with facts computed here (closed-loop poles from
python-control, a dense frequency sweep, the closed-form motion of a
saturated motor), never with numbers stabkit printed.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from stabkit.analysis.passivity import colgate_schenkel
from stabkit.cli.main import main
from stabkit.errors import InputError
from stabkit.models.actuators import Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import LTIEnvironment, SpringDamperWall, UnilateralWall, high_stiffness_wall
from stabkit.models.operator import ImpedanceOperator, NoOperator, Sinusoid, TorqueOperator
from stabkit.simulation import simulate
from devices import BENCH

ROOT = Path(__file__).resolve().parents[1]
BENCH_TOML = (ROOT / "analyses" / "rossa2013.toml").read_text()
T = 2e-4  # the bench's sampling period (analyses/rossa2013.toml)
DEV = dataclasses.replace(BENCH, T=T)  # the bench (at this file's T)
MOTOR = Motor(0.302)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# --------------------------------------------------------------- negative wall stiffness
def test_wall_with_negative_stiffness_is_refused_by_the_loader(tmp_path, capsys):
    spec = tmp_path / "negK.toml"
    spec.write_text(BENCH_TOML.replace("K = 10.0                 # N m/rad", "K = -100.0  # N m/rad"))
    code, out, err = run(capsys, "simulate", spec, "--scenario", "virtual-wall", "--json")
    assert code == 2 and out == ""
    line = one_line_error(err)
    assert str(spec) in line and "[environments.spring-damper]" in line and "K:" in line


def test_wall_models_refuse_negative_stiffness_but_keep_negative_damping():
    for make in (lambda: SpringDamperWall(K=-100.0), lambda: UnilateralWall(K=-1.0),
                 lambda: high_stiffness_wall(K=-85.0)):
        with pytest.raises(InputError) as e:
            make()
        assert e.value.field == "K"
    with pytest.raises(InputError):  # nor through a batch
        simulate(DEV, MOTOR, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(), 0.01,
                 batch={"K": [10.0, -100.0]})
    # sweeps study B < 0 (virtual negative damping, analyses/*.toml): not refused
    assert SpringDamperWall(K=10.0, B=-0.01).B == -0.01
    assert UnilateralWall(K=10.0, B=-0.01).B == -0.01


# --------------------------------------------------------------- bounds --b 0 --K 85
def test_bounds_without_damping_prints_no_nan_and_its_claim_is_true(capsys):
    code, out, err = run(capsys, "bounds", "--b", "0", "--K", "85")
    assert code == 0, err
    assert "nan" not in out.lower()
    line = next(ln for ln in out.splitlines() if "lost through" in ln)
    assert "no K > 0" in line
    # independent: the ZOH-sampled undamped inertia under a sampled spring is unstable for every K > 0
    G = control.c2d(control.tf([1.0], [1e-4, 0.0, 0.0]), T, "zoh")
    for K in np.geomspace(1e-6, 1e6, 25):
        assert np.max(np.abs(control.poles(control.feedback(G, K)))) > 1.0
    # and the JSON keeps the missing frequency as null, not NaN
    code, out, err = run(capsys, "bounds", "--b", "0", "--K", "85", "--json")
    d = json.loads(out)
    assert d["stable_omega"] is None and d["stable_crossing"] == "none"


# --------------------------------------------------------------- bounds --tf scaling
def brute_b_min(num, den, T, n=200_001):
    """Colgate-Schenkel sup of H = num/den on a dense grid (independent of stabkit)."""
    th = np.concatenate([np.geomspace(1e-4, 1e-2, 2000), np.linspace(1e-2, np.pi, n)])
    z = np.exp(1j * th)
    H = np.polyval(num, z) / np.polyval(den, z)
    return float(np.max(T / 2 * np.real((1 - 1 / z) * H) / (1 - np.cos(th))))


def test_bounds_tf_gains_near_and_beyond_double_precision_are_consistent(capsys):
    # H = 1e300 is a representable pure spring: b_min = (T/2) 1e300 (dense sweep of the
    # unit-gain H, scaled back), not passive with the bench's b
    code, out, err = run(capsys, "bounds", "--tf", "1e150", "1e-150", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["b_min"] == pytest.approx(1e300 * brute_b_min([1.0], [1.0], T), rel=1e-6) and d["passive"] is False
    # H = 1e400 and 1e320 are not doubles: refused (one line naming --tf), never "passive"
    for num, den in (("1e200", "1e-200"), ("1", "1e-320")):
        code, out, err = run(capsys, "bounds", "--tf", num, den, "--json")
        assert code == 2 and out == ""
        assert "--tf" in one_line_error(err)
        with pytest.raises(InputError):  # the function-level API is as safe as the CLI
            colgate_schenkel(([float(num)], [float(den)]), T, b=2.5e-3)


def test_colgate_schenkel_is_scale_invariant_for_extreme_coefficients():
    # the same H(z) (a pole at 0.95, near the circle) with coefficients near the ends of double
    # precision: b_min scales with the gain exactly (the sweep of the unit-scale H, scaled back)
    num_s, den_s = np.array([1.0, 0.9]), np.array([1.0, -0.95])
    ref = brute_b_min(num_s, den_s, T)
    for g_num, g_den in ((1e306, 1.0), (1.0, 1e-306), (1e307, 1.0), (1e-310, 1e-310)):
        r = colgate_schenkel((g_num * num_s, g_den * den_s), T)
        assert r.b_min == pytest.approx(ref * g_num / g_den, rel=1e-4)  # the grid misses the sup by ~4e-6


# --------------------------------------------------------------- runaways are not stable

UNSTABLE_LTI = """
[environments.unstable]
type = "lti"
num = [1.0, 0.0]
den = [1.0, -2.0]

[scenarios.lti-unstable]
operator = "released"
environment = "unstable"
controller = "motor-only"
duration = DURATION
"""


@pytest.mark.parametrize("duration", [0.1, 1.0])
def test_unstable_lti_environment_is_reported_unstable(tmp_path, capsys, duration):
    # tau_h(k) = -(x(k) + 2 tau_h(k-1)...): the filter's pole at z = 2 doubles its output every sample.
    # Short runs show the motor-driven runaway (the saturated motor drives the device at
    # tau_max / b = 121 rad/s), long ones the filter's overflow (2^1024 after ~0.2 s).
    spec = tmp_path / "lti.toml"
    spec.write_text(BENCH_TOML + UNSTABLE_LTI.replace("DURATION", str(duration)))
    code, out, err = run(capsys, "simulate", spec, "--scenario", "lti-unstable", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["stable"] is False and d["diverged"] is True and d["reason"]
    # independent: a motor saturated from rest drives J, b at omega(t) = v (1 - e^{-t/tc}), v = tau/b,
    # tc = J/b, so its work up to the divergence is tau v (t - tc (1 - e^{-t/tc})) (the first samples,
    # before the filter saturates the motor, and the last, where the state blows up, cost a few %)
    tau, v, tc, t = MOTOR.tau_max, MOTOR.tau_max / DEV.b, DEV.J / DEV.b, d["diverged_at"]
    expected = tau * v * (t - tc * (1 - math.exp(-t / tc)))
    assert d["final_ledger"]["W_motor"] == pytest.approx(expected, rel=0.1)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_runaway_is_measured_whatever_theta_limit(engine):
    # the same unstable filter, with the divergence limit far beyond where the device gets:
    # the growth itself must mark the run, identically on both engines
    res = simulate(DEV, MOTOR, None, None, NoOperator(theta0=0.01), LTIEnvironment(([1.0, 0.0], [1.0, -2.0])),
                   MotorOnly(), 0.1, theta_limit=1e6, engine=engine)
    assert not res.stable and res.diverged_at == pytest.approx(0.1)
    assert "runaway" in res.reason
    # a released stable wall (K = 10 < k_lim = 25) stays stable and gets no reason
    ok = simulate(DEV, MOTOR, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=10.0), MotorOnly(), 0.5,
                  engine=engine)
    assert ok.stable and ok.reason == "" and ok.passive_known


# --------------------------------------------------------------- the ledger never closes on nothing
def _sin_spec(tmp_path, amplitude, freq_hz):
    spec = tmp_path / "sin.toml"
    spec.write_text(BENCH_TOML + f"""
[operators.sin]
type = "impedance"
mass = 1.0e-4
damping = 0.2
stiffness = 50.0
trajectory = "sinusoid"
amplitude = {amplitude}
freq_hz = {freq_hz}

[scenarios.sin]
operator = "sin"
environment = "spring-damper"
controller = "motor-only"
duration = 1.0
""")
    return spec


@pytest.mark.parametrize("amplitude, freq_hz, field", [(0.1, 1e9, "freq_hz"), (1e300, 1.0, "amplitude")])
def test_operator_beyond_what_the_integrator_resolves_is_refused(tmp_path, capsys, amplitude, freq_hz, field):
    code, out, err = run(capsys, "simulate", _sin_spec(tmp_path, amplitude, freq_hz), "--scenario", "sin", "--json")
    assert code == 2 and out == ""
    assert f"{field}:" in one_line_error(err)


def test_sinusoid_limit_is_the_nyquist_rate_of_the_substep_grid():
    # the bench wall with this hand needs one sub-step per sample: the grid's Nyquist rate is 1/(2T) = 2500 Hz
    def hand(f):
        return ImpedanceOperator(Sinusoid(amplitude=1e-3, freq_hz=f), m_h=0.0, b_h=0.0, k_h=1.0)

    res = simulate(DEV, MOTOR, None, None, hand(1000.0), SpringDamperWall(K=10.0), MotorOnly(), 0.01, substeps=1)
    assert res.substeps == 1 and res.stable
    with pytest.raises(InputError) as e:
        simulate(DEV, MOTOR, None, None, hand(2500.0), SpringDamperWall(K=10.0), MotorOnly(), 0.01, substeps=1)
    assert e.value.field == "freq_hz"
    # more sub-steps resolve it
    assert simulate(DEV, MOTOR, None, None, hand(2500.0), SpringDamperWall(K=10.0), MotorOnly(), 0.01,
                    substeps=4).stable


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_overflowing_run_is_diverged_and_its_passivity_not_judged(engine):
    # a 1e300 N m torque source: the first sample's state overflows; nothing was accounted
    op = TorqueOperator(([0.0, 1.0], [1e300, 1e300]))
    res = simulate(DEV, MOTOR, None, None, op, SpringDamperWall(K=10.0), MotorOnly(), 0.1, engine=engine)
    assert not res.stable and res.diverged_at == pytest.approx(T)
    assert not res.passive_known and not res.passive
    assert "not finite" in res.reason
    assert all(math.isfinite(float(v)) for v in res.final_ledger.values())


def test_simulate_json_gives_null_passive_with_the_reason(tmp_path, capsys):
    spec = tmp_path / "torque.toml"
    spec.write_text(BENCH_TOML + """
[operators.huge]
type = "torque"
times = [0.0, 1.0]
torques = [1e300, 1e300]

[scenarios.huge]
operator = "huge"
environment = "spring-damper"
controller = "motor-only"
duration = 0.1
""")
    code, out, err = run(capsys, "simulate", spec, "--scenario", "huge", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["diverged"] is True and d["stable"] is False
    assert d["passive"] is None and "not finite" in d["reason"]
    assert d["ledger_error"] is not None and all(v is not None for v in d["final_ledger"].values())


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_negative_spring_as_lti_is_measured_as_a_runaway(engine):
    # the K = -100 wall, written as the (legitimate) active LTI element H = -100: the
    # saturated motor drives the device at tau_max / b = 121 rad/s, 600 rad in 5 s (inside theta_limit)
    res = simulate(DEV, MOTOR, None, None, NoOperator(theta0=0.01), LTIEnvironment(([-100.0], [1.0])), MotorOnly(),
                   5.0, keep_series=False, engine=engine)
    assert not res.stable and "runaway" in res.reason and res.passive_known
    v = MOTOR.tau_max / DEV.b
    assert res.final_ledger["W_motor"] == pytest.approx(MOTOR.tau_max * v * 5.0, rel=0.02)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_member_starting_beyond_the_limits_is_diverged_at_zero_without_a_verdict(engine):
    # nothing is accounted for a start beyond theta_limit: no "passive: true" from an empty ledger;
    # the other members of the batch are untouched
    res = simulate(DEV, MOTOR, None, None, NoOperator(), SpringDamperWall(K=10.0), MotorOnly(), 0.05,
                   batch={"theta0": [0.01, 2e3]}, engine=engine)
    assert list(res.stable) == [True, False]
    assert res.diverged_at[1] == 0.0 and not res.passive_known[1] and not res.passive[1]
    assert "initial state" in res.reason[1] and res.reason[0] == ""
    assert res.passive_known[0] and res.passive[0]


def test_hand_overshoot_outside_a_unilateral_wall_is_not_a_runaway():
    """analyses/linear_filtered.toml's tap: after the wall pushes the carriage out, the hand overshoots its start
    (-6.07 mm after -5 mm) on the free side, where the motor renders nothing; the last quarter's motor work
    (1.66 mJ, the wall unloading) then read as a motor-driven outward growth. One-sided environments read the
    growth on their own side only."""
    from pathlib import Path

    from stabkit.spec import load_spec
    from stabkit.validation.run import run_scenario

    spec = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "linear_filtered.toml")
    res = run_scenario(spec, spec.scenarios["tap-filter-200hz"])
    th = np.asarray(res.member(0)["theta"])
    assert th[-1] < -5.5e-3 < 0.0 < th.max()  # the overshoot outside the wall (at 0), after contact
    assert bool(res.stable), res.reason
