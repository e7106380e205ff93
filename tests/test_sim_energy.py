"""Energy ledger and stick-slip friction, against closed-form mechanics."""
import math

import numpy as np
import pytest

from stabkit.models.actuators import Brake, Device, Motor
from stabkit.models.controllers import BrakeOnly, MotorOnly, PowerSharing
from stabkit.models.environment import ActiveSpring, UnilateralWall
from stabkit.models.operator import ImpedanceOperator, NoOperator, PushRelease, TorqueOperator
from stabkit.simulation import simulate

from devices import BENCH, BRAKE, ENCODER, MOTOR

J, b, T = BENCH.J, BENCH.b, BENCH.T


def _scale(fl):
    return abs(fl["W_operator"]) + abs(fl["W_motor"]) + fl["D_brake"] + fl["D_viscous"] + fl["D_coulomb"]


def test_ledger_closes_with_every_nonlinearity_on():
    dev = Device(J=J, b=b, T=T, delay=1, coulomb=0.005)
    op = ImpedanceOperator(PushRelease(0.0, 0.35, 0.02, 0.12, 0.05, 0.12), m_h=5e-4, b_h=0.05, k_h=20.0)
    res = simulate(dev, Motor(MOTOR.tau_max, current_lag=1e-4), Brake(BRAKE.tau_max, residual=0.01, viscous=1e-3),
                   ENCODER, op, ActiveSpring(k1=2.0, theta_w=0.1), PowerSharing(), 0.35,
                   substeps=4, batch={"k1": [1.0, 3.0]})
    for i in range(2):
        led = {k: v[i] for k, v in res.ledger.items()}
        resid = led["KE"] - led["KE"][0] - (led["W_operator"] + led["W_motor"] - led["D_brake"]
                                            - led["D_viscous"] - led["D_coulomb"])
        work = np.max(np.abs(led["W_operator"])) + np.max(led["D_brake"])
        assert work > 1e-3  # something happened
        assert np.max(np.abs(resid)) < 1e-9 * work
        assert np.all(np.diff(led["D_brake"]) >= -1e-15)  # dissipation is monotone
        assert np.all(np.diff(led["D_coulomb"]) >= -1e-15)
        assert np.all(np.diff(led["D_viscous"]) >= -1e-15)
    assert np.all(res.ledger_error < 1e-9 * _scale(res.final_ledger))


def test_coulomb_coast_down_matches_closed_form():
    """J w' = -b w - Fc sign(w): w(t) = (w0 + Fc/b) e^{-bt/J} - Fc/b, stop at
    t_s = (J/b) ln(1 + b w0 / Fc), then stuck (no other torque)."""
    Fc, w0 = 0.01, 3.0
    dev = Device(J=J, b=b, T=T, coulomb=Fc)
    res = simulate(dev, None, None, None, NoOperator(0.0, w0), None, MotorOnly(), 0.05, substeps=3)
    a = b / J
    ts = math.log(1 + b * w0 / Fc) / a
    th_s = (w0 + Fc / b) * (1 - math.exp(-a * ts)) / a - Fc / b * ts
    t = res.t
    th = res.series["theta"]
    om = res.series["omega"]
    moving = t < ts
    th_exact = (w0 + Fc / b) * (1 - np.exp(-a * t[moving])) / a - Fc / b * t[moving]
    np.testing.assert_allclose(th[moving], th_exact, rtol=1e-11, atol=1e-14)
    assert np.all(om[~moving] == 0.0)
    np.testing.assert_allclose(th[~moving], th_s, rtol=1e-11)
    # the ledger: all the kinetic energy went to viscous + Coulomb dissipation
    fl = res.final_ledger
    np.testing.assert_allclose(fl["D_coulomb"], Fc * th_s, rtol=1e-11)
    np.testing.assert_allclose(fl["D_viscous"] + fl["D_coulomb"], 0.5 * J * w0**2, rtol=1e-11)


@pytest.mark.slow
def test_brake_holds_below_its_command_and_slips_above():
    """Karnopp: a constant 0.5 N m operator torque against a brake residual of
    0.8 N m never moves the shaft; against 0.3 N m it slides with
    J w' = 0.2 - b w (closed form)."""
    dev = Device(J=J, b=b, T=T)
    op = TorqueOperator(lambda t: 0.5 * np.ones_like(t))
    res = simulate(dev, None, BRAKE, None, op, None, BrakeOnly(), 0.02, substeps=2,
                   batch={"residual": [0.8, 0.3]})
    assert np.all(res.series["theta"][0] == 0.0) and np.all(res.series["omega"][0] == 0.0)
    a = b / J
    t = res.t
    th_exact = 0.2 / b * (t - (1 - np.exp(-a * t)) / a)
    np.testing.assert_allclose(res.series["theta"][1], th_exact, rtol=1e-10, atol=1e-15)
    # brake dissipation = 0.3 N m x distance travelled
    np.testing.assert_allclose(res.final_ledger["D_brake"][1], 0.3 * th_exact[-1], rtol=1e-10)
    # operator work = 0.5 x distance
    np.testing.assert_allclose(res.final_ledger["W_operator"][1], 0.5 * th_exact[-1], rtol=1e-10)


def test_brake_is_passive_and_sticks_at_reversal():
    """A brake-only device with an operator pushing into a wall: the brake never
    delivers energy (D_brake monotone) and the operator is passive."""
    dev = Device(J=J, b=b, T=T)
    op = ImpedanceOperator(PushRelease(0.0, 0.4, 0.01, 0.1, 0.05, 0.1), m_h=2e-4, b_h=0.02, k_h=10.0)
    res = simulate(dev, None, BRAKE, ENCODER, op, UnilateralWall(K=50.0, theta_w=0.1),
                   BrakeOnly(), 0.3, substeps=4)
    # passive judged here (paper eq. 3): the operator never got back more than the device's initial energy
    L = res.ledger
    gap = L["W_operator"] - (L["KE"] - L["KE"][0])
    assert np.min(gap) >= -1e-9 * np.max(np.abs(L["W_operator"])) - 1e-15
    assert np.all(np.diff(res.ledger["D_brake"]) >= 0)
    assert np.any(res.series["omega"] == 0.0)  # it stuck somewhere
    names = [e[1] for e in res.events[0]]
    assert "contact" in names and "brake_on" in names


def test_light_device_ledger_in_every_engine():
    """J tiny against b T (|eig| T = b T / J up to 5e4): the numba kernel's whole-sample shortcut must not
    build Van Loan weights over a full T (they overflow); the ledger closes against the kinetic energy
    released by the device, KE0 = J omega0^2 / 2, which the brake and b dissipate (no operator, no source
    but the motor's sampled work)."""
    from stabkit.models.environment import SpringDamperWall

    for J in (1e-6, 1e-8):
        runs = {}
        for eng in ("numpy", "numba"):
            r = simulate(Device(J=J, b=b, T=T), Motor(0.3), BRAKE, None, NoOperator(omega0=1.0),
                         SpringDamperWall(K=10.0), PowerSharing(), duration=4e-3, engine=eng)
            led = r.final_ledger
            ke0 = 0.5 * J * 1.0
            assert np.isfinite(r.ledger_error) and r.ledger_error < 1e-9 * max(ke0, abs(led["W_motor"])) + 1e-15
            # energy balance written out: KE = KE0 + W_motor - D_brake - D_viscous - D_coulomb
            bal = ke0 + led["W_motor"] - led["D_brake"] - led["D_viscous"] - led["D_coulomb"]
            assert abs(led["KE"] - bal) <= 1e-9 * max(ke0, abs(led["W_motor"])) + 1e-15, (J, eng)
            runs[eng] = led
        for k in ("W_motor", "D_brake", "D_viscous", "KE"):
            assert runs["numba"][k] == pytest.approx(runs["numpy"][k], rel=1e-6, abs=1e-15), (J, k)


def test_divergence_limits_and_substep_cap_are_checked():
    from stabkit.errors import InputError

    dev = BENCH
    for kw in ({"theta_limit": -1.0}, {"omega_limit": float("nan")}, {"theta_limit": "big"}):
        with pytest.raises(InputError) as ei:
            simulate(dev, Motor(0.3), duration=0.01, **kw)
        assert ei.value.field in kw
    simulate(dev, Motor(0.3), duration=0.001, theta_limit=float("inf"))  # inf: no limit
    with pytest.raises(InputError, match="sub-steps"):  # b T / J = 5e4 > cap with friction's 0.5 per sub-step
        simulate(Device(J=1e-11, b=b, T=T), Motor(0.3), BRAKE, duration=0.001)
