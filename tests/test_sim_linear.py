"""The simulator's first test: with every nonlinearity off it is the exact
discrete-time (ZOH) model, as python-control computes it independently."""
import control
import numpy as np
import pytest

from stabkit.analysis.transfer import delayed, wall_tf
from stabkit.errors import InputError, SimulationError
from stabkit.models.actuators import Device, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import LTIEnvironment, SpringDamperWall
from stabkit.models.operator import ImpedanceOperator, NoOperator, SampledTrajectory, TorqueOperator
from stabkit.simulation import simulate

from devices import BENCH

J, b, T = BENCH.J, BENCH.b, BENCH.T
BIG = Motor(tau_max=1e9)  # never saturates


def _plant(Jt, bt, kh=0.0):
    """Continuous plant torque -> theta, states [theta, omega]."""
    A = np.array([[0.0, 1.0], [-kh / Jt, -bt / Jt]])
    return control.ss(A, [[0.0], [1.0 / Jt]], [[1.0, 0.0]], [[0.0]])


def _rel(a, b_):
    return np.max(np.abs(a - b_)) / np.max(np.abs(b_))


@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("K,B", [(20.0, 0.0), (60.0, 0.05), (10.0, -0.01)])
def test_forced_response_matches_python_control(delay, K, B):
    n = 400
    rng = np.random.default_rng(delay + int(K))
    u = 0.05 * rng.standard_normal(n + 1)
    t = np.arange(n + 1) * T
    dev = Device(J=J, b=b, T=T, delay=delay)
    res = simulate(dev, BIG, None, None, TorqueOperator((t, u), hold="zoh"),
                   SpringDamperWall(K=K, B=B), MotorOnly(), duration=n * T)
    Gd = control.c2d(_plant(J, b), T, method="zoh")
    H = control.tf(*delayed(*wall_tf(K, B, T), delay), T)
    cl = control.feedback(Gd, H)
    y = control.forced_response(cl, T=t, U=u).outputs
    sim = res.series["theta"]
    assert sim.shape == y.shape
    assert _rel(sim, y) < 1e-9
    assert np.max(np.abs(y)) > 1e-5  # a non-trivial response


def test_batched_initial_response_matches_python_control():
    Ks = np.array([0.0, 5.0, 20.0, 40.0])
    Bs = np.array([0.0, 0.01, -0.005, 0.02])
    n = 300
    dev = Device(J=J, b=b, T=T, delay=1)
    res = simulate(dev, BIG, None, None, NoOperator(theta0=0.0, omega0=0.7),
                   SpringDamperWall(K=1.0), MotorOnly(), duration=n * T, batch={"K": Ks, "B": Bs})
    Gd = control.c2d(_plant(J, b), T, method="zoh")
    t = np.arange(n + 1) * T
    for i, (K, B) in enumerate(zip(Ks, Bs)):
        # start at rest position 0 with velocity: the wall's history is x = 0, so the
        # controller state of H is zero: plain initial response of the loop
        H = control.ss(control.tf(*delayed(*wall_tf(K, B, T), 1), T))
        cl = control.feedback(Gd, H)
        x0 = np.zeros(cl.nstates)
        x0[:2] = [0.0, 0.7]
        y = control.initial_response(cl, T=t, X0=x0).outputs
        assert _rel(res.series["theta"][i], y) < 1e-9


def test_impedance_operator_first_order_hold_matches_python_control():
    """Passive hand (m_h, b_h, k_h) following a piecewise-linear trajectory: the
    theta_d -> theta path is python-control's FOH discretisation, the loop ZOH."""
    m_h, b_h, k_h = 5e-5, 0.01, 2.0
    Jt, bt = J + m_h, b + b_h
    n = 500
    t = np.arange(n + 1) * T
    rng = np.random.default_rng(3)
    thd = np.cumsum(0.002 * rng.standard_normal(n + 1))
    thd[0] = 0.0
    K, B = 15.0, 0.004
    op = ImpedanceOperator(SampledTrajectory(t, thd), m_h=m_h, b_h=b_h, k_h=k_h, theta0=0.0, omega0=0.0)
    res = simulate(Device(J=J, b=b, T=T), BIG, None, None, op, SpringDamperWall(K=K, B=B),
                   MotorOnly(), duration=n * T)
    s = control.tf("s")
    Gth = control.c2d((b_h * s + k_h) / (Jt * s**2 + bt * s + k_h), T, method="foh")
    Gtau = control.c2d(_plant(Jt, bt, k_h), T, method="zoh")
    H = control.tf(*wall_tf(K, B, T), T)
    w = control.forced_response(Gth, T=t, U=thd).outputs
    y = control.forced_response(control.feedback(1, Gtau * H), T=t, U=w).outputs
    assert _rel(res.series["theta"], y) < 1e-9


def test_general_lti_environment_and_substeps_do_not_change_linear_result():
    num, den = [30.0, -25.0], [1.0, -0.5]  # some proper H(z)
    n = 300
    t = np.arange(n + 1) * T
    u = np.where(t < 0.01, 0.05, 0.0)
    dev = Device(J=J, b=b, T=T)
    r1 = simulate(dev, BIG, None, None, TorqueOperator((t, u), hold="zoh"), LTIEnvironment((num, den)),
                  MotorOnly(), duration=n * T)
    r8 = simulate(dev, BIG, None, None, TorqueOperator((t, u), hold="zoh"), LTIEnvironment((num, den)),
                  MotorOnly(), duration=n * T, substeps=8)
    cl = control.feedback(control.c2d(_plant(J, b), T, method="zoh"), control.tf(num, den, T))
    y = control.forced_response(cl, T=t, U=u).outputs
    assert _rel(r1.series["theta"], y) < 1e-9
    assert _rel(r8.series["theta"], y) < 1e-9


def test_divergence_is_flagged_and_frozen_never_nan():
    dev = Device(J=J, b=b, T=T)
    res = simulate(dev, BIG, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=1.0),
                   MotorOnly(), duration=0.5, batch={"K": [10.0, 200.0]}, theta_limit=10.0)
    assert bool(res.stable[0]) and not bool(res.stable[1])
    assert 0 < res.diverged_at[1] < 0.5 and np.isinf(res.diverged_at[0])
    for v in list(res.series.values()) + list(res.ledger.values()):
        assert np.all(np.isfinite(v))
    assert ("diverged" in [e[1] for e in res.events[1]])


def test_memory_guard_and_summaries_only():
    dev = Device(J=J, b=b, T=T)
    K = np.linspace(0, 50, 100)[:, None] * np.ones((1, 100))
    with pytest.raises(SimulationError, match="GiB"):
        simulate(dev, BIG, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(),
                 duration=2.0, batch={"K": K})
    res = simulate(dev, BIG, None, None, NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(),
                   duration=0.01, batch={"K": K}, keep_series=False, events=False)
    assert res.series is None and res.stable.shape == (100, 100)


def test_bad_input_names_the_field():
    dev = Device(J=J, b=b, T=T)
    with pytest.raises(InputError) as e:
        simulate(dev, BIG, None, None, None, SpringDamperWall(K=1.0), MotorOnly(), 0.01, batch={"J": [-1.0]})
    assert "J" in e.value.field
    with pytest.raises(InputError) as e:
        simulate(dev, BIG, None, None, None, None, MotorOnly(), 0.01, batch={"nope": 1.0})
    with pytest.raises(InputError) as e:
        ImpedanceOperator(SampledTrajectory([0, 1], [0, 1]), k_h=-1.0)
    assert e.value.field == "k_h"
    with pytest.raises(InputError):
        simulate(dev, BIG, None, None, None, None, "pid", 0.01)
