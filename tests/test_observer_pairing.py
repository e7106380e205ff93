"""The energy observers pair each displacement with the torque the motor held during it.

With a computational delay d the torque held during the last sample was
computed d samples earlier (and with a fractional delay t_f it is a mix of two
commands). The Hannaford-Ryu passivity observer (Hannaford & Ryu 2002,
"Time-domain passivity control of haptic interfaces") sums the energy that
entered through the motor port, E(k) = E(k-1) - tau_held(k-1) dtheta(k): with an
ideal sensor and an ideal motor this is exactly -W_motor of the simulator's own
ledger (Van Loan integrals of tau_m omega), whatever the delay. Paired with the
law's own previous command instead, the observer misses the delay's energy and
the controller lets the wall oscillate by radians.
"""
import dataclasses

import numpy as np
import pytest

from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.controllers import EnergyBounding, KimRyuEnergyBounding, PassivityController
from stabkit.models.environment import SpringDamperWall, UnilateralWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.simulation._jit import HAVE_NUMBA
from devices import BENCH

ENGINES = ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not HAVE_NUMBA, reason="numba"))]
STIFF = dict(J=5e-5, b=1e-4, T=2e-4)  # a light, barely damped device on a 20 N m/rad wall
WALL = SpringDamperWall(K=20.0)
MOTOR = Motor(0.302)


def _pc(d, engine, tf=0.0, duration=1.0):
    dev = Device(delay=d, fractional_delay=tf, **STIFF)
    return simulate(dev, MOTOR, None, None, NoOperator(theta0=0.01), WALL, PassivityController(), duration,
                    engine=engine)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("d", [1, 2])
def test_passivity_observer_is_the_ledger_motor_work(d, engine):
    res = _pc(d, engine)
    E, W = res.series["E"], res.ledger["W_motor"]
    scale = np.max(np.abs(W))
    assert scale > 1e-5
    assert np.max(np.abs(E + W)) < 1e-9 * scale + 1e-15


@pytest.mark.parametrize("engine", ENGINES)
def test_passivity_controller_with_delay_no_worse_than_without(engine):
    """At d = 0 a small residual cycle remains (about 0.045 rad peak to peak over the second half);
    with d = 2 the controller must do at least as well (it was 2.6 rad when the observer used the
    law's own previous command, and 1.3 rad at d = 1)."""
    tail = {d: np.ptp(_pc(d, engine).series["theta"][2500:]) for d in (0, 2)}
    assert tail[2] <= tail[0]
    assert tail[2] < 0.01  # below the release offset; the old pairing gave 2.6 rad


@pytest.mark.parametrize("engine", ENGINES)
def test_passivity_observer_counts_the_fractional_mix(engine):
    """With t_f the held torque is t_f/T of the older command and the rest of the newer: the
    observer is then the ledger's work up to the variation of the velocity inside a sample, and
    closer to it than pairing the displacement with either command alone (read from the series:
    tau_m(kT) is the command held from (k-1)T + t_f to kT + t_f)."""
    res = _pc(1, engine, tf=0.5 * STIFF["T"], duration=0.3)
    E, W, th, tm = res.series["E"], res.ledger["W_motor"], res.series["theta"], res.series["tau_m"]
    dth = np.diff(th)
    older = np.concatenate([[0.0], -np.cumsum(tm[:-1] * dth)])
    newer = np.concatenate([[0.0], -np.cumsum(tm[1:] * dth)])
    err = [np.max(np.abs(x + W)) for x in (E, older, newer)]
    assert err[0] < 0.1 * np.max(np.abs(W))
    assert err[0] < 0.5 * min(err[1:])


def test_energy_bounding_observer_uses_the_applied_torque():
    """Sec. 4.1 observer, E(k+1) = E(k) - tau_m(k) omega_hat(k) T, with tau_m(k) the torque the motor
    holds from kT: with d = 2 that is the command of k - 2, recomputed here from the series."""
    dev = dataclasses.replace(BENCH, delay=2)
    res = simulate(dev, MOTOR, None, Encoder(2000), NoOperator(theta0=0.01), UnilateralWall(K=30.0),
                   EnergyBounding(), 0.05, engine="numpy")
    om, tm, E = res.series["omega_hat"], res.series["tau_m"], res.series["E"]
    want = -np.cumsum(tm * om * dev.T)
    assert np.max(np.abs(om)) > 0.1
    assert np.max(np.abs(E - want)) < 1e-12 * max(np.max(np.abs(want)), 1e-9)


@pytest.mark.parametrize("engine", ENGINES)
def test_kim_ryu_renders_a_spring_released_at_rest(engine):
    """Released at rest 0.01 rad inside a 20 N m/rad spring, the Kim-Ryu law must push (Kim & Ryu 2004:
    with no displacement the ZOH generates no energy, so the torque change is allowed); it used to keep
    tau = 0 for ever because dtheta = 0 blocked every growth of |tau|."""
    dev = BENCH
    for enc in (None, Encoder(2000)):
        res = simulate(dev, MOTOR, None, enc, NoOperator(theta0=0.01), WALL, KimRyuEnergyBounding(), 0.05,
                       engine=engine)
        assert np.max(np.abs(res.series["tau_m"])) > 0.15  # close to K theta0 = 0.2 N m
        assert np.min(res.series["theta"]) < 0.0  # it was pushed out through the rest position
