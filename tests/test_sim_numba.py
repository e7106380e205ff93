"""The numba engine against the numpy reference engine (same scenario, both
engines, states to ~1e-12 relative, flags and events exactly), and against
python-control where the run is linear."""
import control
import numpy as np
import pytest

from stabkit.analysis.transfer import delayed, wall_tf
from stabkit.errors import InputError
from stabkit.models.actuators import Brake, Device, Motor
from stabkit.models.controllers import (BrakeDamping, BrakeOnly, EnergyBounding, EnergyStiffnessBounding,
                                        KimRyuEnergyBounding, MotorOnly, PassivityController, PowerSharing,
                                        StiffnessBounding)
from stabkit.models.environment import (ActiveSpring, FunctionEnvironment, LTIEnvironment, SpringDamperWall,
                                        UnilateralWall, high_stiffness_wall)
from stabkit.models.operator import ImpedanceOperator, NoOperator, PushRelease, TorqueOperator
from stabkit.simulation import LEDGER, SERIES, simulate

from devices import BENCH, BRAKE, ENCODER, MOTOR

J, b, T = BENCH.J, BENCH.b, BENCH.T
DEV = BENCH
ENC = ENCODER
BIG = Motor(tau_max=1e9)
RTOL = 1e-12  # states and torques
# the ledger sums per-sub-step integrals whose terms cancel (e.g. int f w dt against
# k_h (theta1^2 - theta0^2) / 2): a different summation order leaves ~1e-13 of its scale
RTOL_LEDGER = 1e-10

SUMMARIES = ("min_operator_work", "min_motor_energy", "min_observer", "max_penetration", "tail_ptp")


def _close(a, b_, scale, what, rtol=RTOL):
    a, b_ = np.asarray(a, float), np.asarray(b_, float)
    assert a.shape == b_.shape, what
    err = np.max(np.abs(a - b_)) if a.size else 0.0
    assert err <= rtol * scale + 1e-300, f"{what}: {err:.3g} vs scale {scale:.3g}"


def both(*args, **kw):
    """Run numpy and numba engines and check that they agree; return both results."""
    rn = simulate(*args, engine="numpy", **kw)
    rj = simulate(*args, engine="numba", **kw)
    assert rn.substeps == rj.substeps and rn.batch_shape == rj.batch_shape
    if rn.series is not None:
        np.testing.assert_array_equal(rn.t, rj.t)
        for k in SERIES:
            _close(rj.series[k], rn.series[k], np.max(np.abs(rn.series[k])) + 1e-300, k)
        escale = max(np.max(np.abs(rn.ledger[k])) for k in LEDGER) + 1e-300
        for k in LEDGER:
            _close(rj.ledger[k], rn.ledger[k], escale, k, RTOL_LEDGER)
    else:
        assert rj.series is None
    escale = max(np.max(np.abs(rn.final_ledger[k])) for k in LEDGER) + 1e-300
    for k in LEDGER:
        _close(rj.final_ledger[k], rn.final_ledger[k], escale, "final " + k, RTOL_LEDGER)
    for k in ("min_operator_work", "min_motor_energy"):
        _close(getattr(rj, k), getattr(rn, k), escale, k, RTOL_LEDGER)
    for k in ("min_observer", "max_penetration", "tail_ptp"):
        v = np.asarray(getattr(rn, k))
        _close(getattr(rj, k), v, np.max(np.abs(v)) + 1e-300, k)
    np.testing.assert_array_equal(rj.stable, rn.stable)
    np.testing.assert_array_equal(rj.passive, rn.passive)
    np.testing.assert_array_equal(rj.diverged_at, rn.diverged_at)
    # both ledgers close to rounding
    assert np.all(np.asarray(rj.ledger_error) <= 1e-9 * escale + 1e-15)
    assert rj.events == rn.events
    return rn, rj


def test_linear_wall_matches_python_control_through_numba():
    """Every nonlinearity off: the numba engine is the ZOH discrete loop python-control computes."""
    n = 400
    for delay, (K, B) in ((0, (20.0, 0.0)), (1, (60.0, 0.05)), (2, (10.0, -0.01))):
        rng = np.random.default_rng(delay)
        u = 0.05 * rng.standard_normal(n + 1)
        t = np.arange(n + 1) * T
        dev = Device(J=J, b=b, T=T, delay=delay)
        res = simulate(dev, BIG, None, None, TorqueOperator((t, u), hold="zoh"), SpringDamperWall(K=K, B=B),
                       MotorOnly(), duration=n * T, engine="numba")
        A = np.array([[0.0, 1.0], [0.0, -b / J]])
        Gd = control.c2d(control.ss(A, [[0.0], [1.0 / J]], [[1.0, 0.0]], [[0.0]]), T, method="zoh")
        cl = control.feedback(Gd, control.tf(*delayed(*wall_tf(K, B, T), delay), T))
        y = control.forced_response(cl, T=t, U=u).outputs
        assert np.max(np.abs(res.series["theta"] - y)) < 1e-9 * np.max(np.abs(y))
        assert np.max(np.abs(y)) > 1e-5


def test_linear_wall_batched_initial_response_and_general_lti():
    Ks = np.array([0.0, 5.0, 20.0, 40.0])
    Bs = np.array([0.0, 0.01, -0.005, 0.02])
    n = 300
    dev = Device(J=J, b=b, T=T, delay=1)
    rn, rj = both(dev, BIG, None, None, NoOperator(0.0, 0.7), SpringDamperWall(K=1.0), MotorOnly(), n * T,
                  batch={"K": Ks, "B": Bs})
    A = np.array([[0.0, 1.0], [0.0, -b / J]])
    Gd = control.c2d(control.ss(A, [[0.0], [1.0 / J]], [[1.0, 0.0]], [[0.0]]), T, method="zoh")
    t = np.arange(n + 1) * T
    for i, (K, B) in enumerate(zip(Ks, Bs)):
        cl = control.feedback(Gd, control.ss(control.tf(*delayed(*wall_tf(K, B, T), 1), T)))
        x0 = np.zeros(cl.nstates)
        x0[:2] = [0.0, 0.7]
        y = control.initial_response(cl, T=t, X0=x0).outputs
        assert np.max(np.abs(rj.series["theta"][i] - y)) < 1e-9 * np.max(np.abs(y))
    # higher-order H(z) (3 poles) with the quantized, saturated motor, released inside
    H = ([30.0, -40.0, 12.0, -1.0], [1.0, -0.9, 0.2, -0.01])
    both(DEV, MOTOR, None, ENC, NoOperator(0.01), LTIEnvironment(H), MotorOnly(), 0.2)


def test_quantized_saturated_wall_batch_floor_and_record_every():
    K = np.array([5.0, 20.0, 60.0, 100.0])[:, None] * np.ones((1, 3))
    B = np.array([-0.01, 0.0, 0.02])[None, :] * np.ones((4, 1))
    rn, rj = both(DEV, MOTOR, None, ENC, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(), 0.4,
                  batch={"K": K, "B": B})
    assert rn.series["theta"].shape == (4, 3, 2001)
    assert any(len(e) > 5 for e in rj.events)  # saturation / power-sign events happened
    both(DEV, MOTOR, None, ENC, NoOperator(theta0=0.01, omega0=-0.3), UnilateralWall(K=30.0, B=0.01), MotorOnly(),
         0.3, quantizer="floor", record_every=7, velocity_filter_hz=200.0, batch={"K": [10.0, 85.0]})
    # summaries only gives the same summaries
    rs = simulate(DEV, MOTOR, None, ENC, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(), 0.4,
                  batch={"K": K, "B": B}, keep_series=False, events=False, engine="numba")
    assert rs.series is None
    np.testing.assert_array_equal(rs.tail_ptp, rj.tail_ptp)
    np.testing.assert_array_equal(rs.final_ledger["W_motor"], rj.final_ledger["W_motor"])


def test_power_sharing_with_operator_brake_and_delay():
    op = ImpedanceOperator(PushRelease(0.0, 0.3, 0.02, 0.15, 0.05, 0.15), m_h=1e-4, b_h=0.1, k_h=30.0)
    dev = Device(J=J, b=b, T=T, delay=1)
    rn, rj = both(dev, MOTOR, BRAKE, ENC, op, UnilateralWall(K=20.0, theta_w=0.1), PowerSharing(), 0.4,
                  substeps=2, batch={"K": [5.0, 20.0]})
    assert rj.final_ledger["D_brake"][1] > 1e-3 and np.all(rj.passive)


def test_energy_bounding_active_spring():
    op = ImpedanceOperator(PushRelease(0.0, 0.55, 0.02, 0.3, 0.05, 0.3), m_h=1e-4, b_h=0.2, k_h=50.0)
    env = ActiveSpring(k1=0.5, theta_w=0.1)
    for c in (PowerSharing(), EnergyBounding(), EnergyStiffnessBounding()):
        rn, rj = both(DEV, MOTOR, BRAKE, ENC, op, env, c, 0.75, substeps=2, velocity_filter_hz=50.0)
    names = [e[1] for e in rj.events[0]]
    assert "observer_negative" in names


def test_stiffness_bounding_85_wall_and_motor_only_baselines():
    op = ImpedanceOperator(PushRelease(0.2, 0.30, 0.0, 0.1, 10.0, 0.1), b_h=0.002, k_h=3.0)
    for c in (StiffnessBounding(), EnergyStiffnessBounding()):
        both(DEV, MOTOR, BRAKE, ENC, op, high_stiffness_wall(), c, 0.5, substeps=2)
    for c in (MotorOnly(), PassivityController(), KimRyuEnergyBounding()):
        both(DEV, MOTOR, None, ENC, op, high_stiffness_wall(), c, 0.4)
    both(DEV, MOTOR, BRAKE, ENC, op, high_stiffness_wall(), BrakeDamping(B_brake=0.05), 0.3, substeps=2)


def test_friction_substeps_coulomb_brake_and_current_lag():
    # Coulomb coast-down (stick at the end) and brake stick/slip under a torque operator
    both(Device(J=J, b=b, T=T, coulomb=0.01), None, None, None, NoOperator(0.0, 3.0), None, MotorOnly(), 0.05,
         substeps=3)
    both(DEV, None, BRAKE, None, TorqueOperator(lambda t: 0.5 * np.ones_like(t)), None, BrakeOnly(), 0.02,
         substeps=2, batch={"residual": [0.8, 0.3]})
    # everything on: lag, Coulomb, brake residual + viscous, delay, operator, encoder
    dev = Device(J=J, b=b, T=T, delay=1, coulomb=0.005)
    op = ImpedanceOperator(PushRelease(0.0, 0.35, 0.02, 0.12, 0.05, 0.12), m_h=5e-4, b_h=0.05, k_h=20.0)
    rn, rj = both(dev, Motor(MOTOR.tau_max, current_lag=1e-4), Brake(BRAKE.tau_max, residual=0.01, viscous=1e-3), ENC, op,
                  ActiveSpring(k1=2.0, theta_w=0.1), PowerSharing(), 0.35, substeps=4, batch={"k1": [1.0, 3.0]})
    assert np.any(rj.series["omega"] == 0.0)  # it stuck
    # brake-only passive device pushed into a wall: reversals stick
    op2 = ImpedanceOperator(PushRelease(0.0, 0.4, 0.01, 0.1, 0.05, 0.1), m_h=2e-4, b_h=0.02, k_h=10.0)
    both(DEV, None, BRAKE, ENC, op2, UnilateralWall(K=50.0, theta_w=0.1), BrakeOnly(), 0.3, substeps=4)


def test_whole_sample_fast_path_hybrid_without_operator():
    """No operator and 8 sub-steps: the numba engine propagates whole samples when
    nothing happens inside them; the numpy engine sub-steps. Same results."""
    K = np.array([10.0, 40.0, 85.0, 150.0])
    B = np.array([0.0, 0.01, -0.005, 0.03])
    for c in (EnergyStiffnessBounding(), PowerSharing(), BrakeOnly()):
        rn, rj = both(DEV, MOTOR, BRAKE, ENC, NoOperator(theta0=0.01, omega0=2.0), SpringDamperWall(K=1.0), c,
                      0.3, batch={"K": K, "B": B})
        assert rj.substeps == 8
    assert np.any(rj.series["omega"] == 0.0)
    # with a current lag the stuck shaft may break away inside a sample: still equal
    both(Device(J=J, b=b, T=T, coulomb=0.002), Motor(MOTOR.tau_max, current_lag=3e-4), BRAKE, ENC,
         NoOperator(theta0=0.01, omega0=1.0), SpringDamperWall(K=30.0), StiffnessBounding(), 0.2)


def test_divergence_frozen_identically():
    rn, rj = both(DEV, BIG, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), EnergyBounding(), 0.3,
                  batch={"K": [10.0, 200.0]}, theta_limit=10.0)
    assert not bool(rj.stable[1]) and "diverged" in [e[1] for e in rj.events[1]]
    assert np.all(np.isfinite(rj.series["theta"]))


def test_engine_selection():
    fn = FunctionEnvironment(lambda th, om, st, t: (-20.0 * th, st))
    with pytest.raises(InputError) as e:
        simulate(DEV, MOTOR, None, ENC, NoOperator(0.01), fn, MotorOnly(), 0.01, engine="numba")
    assert e.value.field == "engine"
    r = simulate(DEV, MOTOR, None, ENC, NoOperator(0.01), fn, MotorOnly(), 0.01)  # auto -> numpy
    assert r.series["theta"].shape == (51,)
    with pytest.raises(InputError):
        simulate(DEV, MOTOR, None, ENC, None, None, MotorOnly(), 0.01, engine="fortran")
