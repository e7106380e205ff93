"""`stabkit bounds` (and the report's bounds tables) describe the loop the simulator integrates.

On the untuned 2 kHz wheel (analyses/wheel2k_untuned.toml: d = 1 + 100 us, a 250 us current loop,
brake drag) the bare mechanism's numbers (stable 35.3 N m/rad) are 30 % above the device's
(27.3). Checked against:
(a) a simulation of the released device: the wall 3 % below the bounds' stable K_max decays, 3 %
    above it grows (the bare-mechanism number would call both stable);
(b) the headline's motor-alone configuration, computed by another path (limits.configuration_limits);
(c) a zero limit is 0, not a rounding residue (B = b with one sample of delay);
(d) the Z-width's motor edge is the same lagged passive spring.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from stabkit.analysis.bounds import device_bounds, spec_bounds
from stabkit.analysis.passivity import passive_K_max
from stabkit.models.actuators import Motor
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.spec import load_spec

WHEEL = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "wheel2k_untuned.toml")


@pytest.fixture(scope="module")
def bounds():
    return spec_bounds(WHEEL)


def test_stable_K_max_against_a_simulation_of_the_lagged_loop(bounds):
    # the simulated loop: the spec's device with the brake's drag in b, the motor's current loop,
    # no friction or encoder (the boundary is the linear loop's), a motor that never saturates
    dev = dataclasses.replace(WHEEL.device, coulomb=0.0, b=WHEEL.device.b + WHEEL.brake.viscous)
    K = bounds.stable_K_max * np.array([0.97, 1.03])
    res = simulate(dev, Motor(1e6, current_lag=WHEEL.motor.current_lag), None, None, NoOperator(theta0=0.01),
                   SpringDamperWall(K=1.0), None, 12.0, batch={"K": K})
    for i, grows in ((0, False), (1, True)):
        th = np.abs(np.asarray(res.member(i)["theta"]))
        n = th.size // 6
        assert bool(th[-n:].max() > th[:n].max()) is grows, (K[i], th[:n].max(), th[-n:].max())
    bare = device_bounds(dev, WHEEL.encoder)  # no current loop: the number the bounds used to print
    assert bare.stable_K_max > 1.2 * K[1]


def test_bounds_equal_the_headline_motor_alone(bounds):
    motor_alone = next(c for c in bounds.configurations if c.name == "motor alone")
    assert bounds.passive_K_max == pytest.approx(motor_alone.passive_K_max, rel=1e-9)
    assert bounds.stable_K_max == pytest.approx(motor_alone.stable_K_max, rel=1e-9)
    assert bounds.current_lag == WHEEL.motor.current_lag
    assert "current loop 0.00025 s" in bounds.as_text()


def test_a_zero_passive_limit_is_zero():
    assert passive_K_max(0.03, 0.03, 5e-4, 1) == 0.0
    assert passive_K_max(0.03, 0.0299, 5e-4, 1) > 0.0


def test_zwidth_motor_edge_is_the_lagged_passive_spring(bounds):
    from stabkit.analysis.zwidth import zwidth

    zw = zwidth(WHEEL.device, WHEEL.motor, WHEEL.brake)
    assert zw.motor_K_passive == pytest.approx(bounds.passive_K_max, rel=1e-9)  # 27.1, not 2(b + b_v)/(3T) = 40
