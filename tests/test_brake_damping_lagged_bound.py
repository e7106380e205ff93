"""'With the brake's damping' on a device with a current loop: the passive limit of the lagged motor
spring beside the brake, not the motor alone's.

analyses/pedal1k_untuned.toml (1 kHz, d = 2, a 1 ms current loop, B_brake = 3 N m s/rad): the
configuration's passive K_max used to be the motor alone's lagged limit (99.8 N m/rad) whatever the
brake. It is now the lagged spring beside B_brake as an ideal damper (955.5). Checked against the
simulator: the brake-damping controller as commanded (held, delayed B_brake |omega_hat|) with the
motor's 1 ms current loop, driven by windowed sinusoids through a stiff hand over the band where
the sampled brake loses (0.05/T to 0.49/T): no motion extracts energy at 0.95 of the printed
limit, some does at 1.10 (the probes find the edge near 970, 1.5 % above the ideal damper's).
"""
import re
from pathlib import Path

import numpy as np
import pytest

from stabkit.analysis.limits import configuration_limits
from stabkit.models import Brake, Device, Motor
from stabkit.models.controllers import BrakeDamping
from stabkit.models.environment import SpringDamperWall
from stabkit.simulation import simulate
from stabkit.spec import load_spec
from stabkit.validation.brake_checks import sinusoid_motion

ROOT = Path(__file__).resolve().parents[1]


def test_brake_damping_limit_with_the_current_loop_against_probes():
    spec = load_spec(ROOT / "analyses" / "pedal1k_untuned.toml")
    conf = {c.name: c for c in configuration_limits(spec)}["with the brake's damping"]
    motor_alone = {c.name: c for c in configuration_limits(spec)}["motor alone"]
    K_p = conf.passive_K_max
    assert K_p > 5 * motor_alone.passive_K_max  # the brake's damping counts
    d = spec.device
    dev = Device(d.J, d.b, d.T, d.delay, 0.0)
    brake = Brake(tau_max=1e12, residual=0.0, viscous=spec.brake.viscous)  # unsaturated, as the bound assumes
    B_brake = spec.controllers["brake-damping"].B_brake
    Ks = np.array([0.95 * K_p, 1.10 * K_p])
    worst = np.full(2, np.inf)
    for f in np.geomspace(0.05 / d.T, 0.49 / d.T, 14):
        for phase in (0.0, 1.0, 2.0):
            op, duration = sinusoid_motion(dev, f, phase, 30)
            r = simulate(dev, Motor(1e12, current_lag=spec.motor.current_lag), brake, None, op,
                         SpringDamperWall(K=1.0), BrakeDamping(B_brake=B_brake), duration=duration,
                         batch={"K": Ks}, events=False, keep_series=False)
            worst = np.minimum(worst, np.asarray(r.min_operator_work, float))
    assert worst[0] >= -1e-9 and worst[1] < -1e-6, (K_p, worst)


def test_bounds_names_the_controllers_k_lim_beside_the_drag_one():
    """The header's k_lim takes b with the brake's drag (140); the stiffness-bounding run takes [device] b (120):
    the text must give both, and the second must be what the simulator used."""
    from stabkit.analysis.bounds import spec_bounds
    from stabkit.validation.run import run_scenario

    spec = load_spec(ROOT / "analyses" / "pedal1k_untuned.toml")
    run = run_scenario(spec, spec.scenarios["stiffness-bounding"], keep_series=False)
    used = float(np.ravel(run.params["k_lim"])[0])
    text = spec_bounds(spec).as_text()
    line = next(l for l in text.splitlines() if l.startswith("k_lim"))
    assert f"({used:.6g} N m/rad)" in line and "140 N m/rad" in line, line


def test_the_report_names_each_brake_damping_number_for_what_it_is():
    """The headline's 'why' quotes the commanded brake's worst-sinusoid bound (commanded_brake_bound, not the
    configuration's binding limit, which the current loop sets here) and the current loop's."""
    import types

    from stabkit.analysis.brake_commanded import commanded_brake_bound
    from stabkit.analysis.zwidth import zwidth
    from stabkit.report.build import headline_box
    from stabkit.validation.headline import headline

    spec = load_spec(ROOT / "analyses" / "pedal1k_untuned.toml")
    h = headline(spec, None, None, None, zwidth(spec.device, spec.motor, spec.brake), [])
    box = headline_box(types.SimpleNamespace(headline=h, spec=spec))
    why = next(x.why for x in box.lines if x.name == "with the brake's damping")
    d = spec.device
    cmd = commanded_brake_bound(d.b + spec.brake.viscous, spec.controllers["brake-damping"].B_brake, d.T, d.delay)
    conf = {c.name: c for c in configuration_limits(spec)}["with the brake's damping"]
    m = re.search(r"velocity: ([0-9.]+)(×10([⁰¹²³⁴⁵⁶⁷⁸⁹]))? N m/rad against the worst sinusoid", why)
    assert m, why
    quoted = float(m.group(1)) * 10 ** ("⁰¹²³⁴⁵⁶⁷⁸⁹".index(m.group(3)) if m.group(3) else 0)
    assert quoted == pytest.approx(cmd.K_max, rel=5e-3), why
    assert "current loop" in why and conf.passive_K_max < 0.9 * cmd.K_max
