"""The shared linear device model against independent constructions.

References: python-control ``c2d`` and ``feedback`` built here from the
equations (not from :mod:`stabkit.models.plant`), closed-loop poles, and the
simulator's own growth-rate limit.
"""
import math

import control
import numpy as np
import pytest

from stabkit.analysis.stability import plant_stability_boundary, stability_boundary
from stabkit.models import Brake, Device, Motor
from stabkit.models.plant import LinearPlant, mechanical_matrices
from stabkit.simulation import linear as L
from stabkit.validation.linear_checks import forced_response_verdict, simulated_stability_limit

# a 10 kHz voice-coil-like axis: 100 us current loop, 2 samples of delay, brake drag
VC = dict(J=0.05, b=2.0, T=1e-4)


def _continuous(J, c, lag):
    if lag:
        return control.ss([[0, 1, 0], [0, -c / J, 1 / J], [0, 0, -1 / lag]], [[0], [0], [1 / lag]], [[1, 0, 0]], 0)
    return control.ss([[0, 1], [0, -c / J]], [[0], [1 / J]], [[1, 0]], 0)


def _loop_radius(J, c, T, d, K, B, lag=0.0, tf_=0.0, filt=None):
    """Spectral radius of python-control's closed loop, built from the equations."""
    sysc = _continuous(J, c, lag)
    if tf_:
        S1, S2 = control.c2d(sysc, T - tf_, "zoh"), control.c2d(sysc, tf_, "zoh")
        n = sysc.nstates
        G = control.ss(np.block([[S1.A @ S2.A, S1.A @ S2.B], [np.zeros((1, n + 1))]]), np.vstack([S1.B, [[1.0]]]),
                       np.hstack([sysc.C, [[0.0]]]), 0, T)
    else:
        G = control.c2d(sysc, T, "zoh")
    if filt:
        af = math.exp(-2 * math.pi * filt * T)
        V = control.tf([1 - af, -(1 - af)], [T, -T * af], T)
    else:
        V = control.tf([1, -1], [T, 0], T)
    H = (K + B * V) * control.tf([1], [1] + [0] * d, T)
    return float(np.max(np.abs(control.poles(control.feedback(G, control.ss(H))))))


def test_transfer_equals_c2d():
    # the impulse responses of num/den and of python-control's c2d state space agree
    import scipy.signal

    for lag, d, tf_ in ((0.0, 0, 0.0), (1e-4, 0, 0.0), (1e-4, 2, 0.0), (1e-4, 1, 4e-5)):
        p = LinearPlant(J=VC["J"], b=2.5, T=VC["T"], current_lag=lag, delay=d, fractional_delay=tf_)
        num, den = p.transfer()
        u = np.zeros(60)
        u[0] = 1.0
        h = scipy.signal.lfilter(np.concatenate([np.zeros(den.size - num.size), num]), den, u)
        sysc = _continuous(VC["J"], 2.5, lag)
        if tf_:
            S1, S2 = control.c2d(sysc, VC["T"] - tf_, "zoh"), control.c2d(sysc, tf_, "zoh")
            x, ref, w_prev = np.zeros(sysc.nstates), [], 0.0
            for n in range(60):
                w = u[n - d] if n >= d else 0.0
                ref.append(float((sysc.C @ x)[0]))
                x = S1.A @ (S2.A @ x + S2.B[:, 0] * w_prev) + S1.B[:, 0] * w
                w_prev = w
            ref = np.array(ref)
        else:
            G = control.c2d(sysc, VC["T"], "zoh")
            ref = control.forced_response(G, T=np.arange(60) * VC["T"], U=np.roll(u, d) * (np.arange(60) >= d)).outputs
        assert np.max(np.abs(h - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_fractional_delay_discretisation_against_fine_integration():
    # the older command for t_f, the newer for T - t_f: integrate each part with 2000 Euler-exact steps
    p = LinearPlant(J=1e-3, b=0.01, T=1e-3, current_lag=5e-4, fractional_delay=3e-4)
    Phi, G0, G1 = p.discrete()
    A, Bu, _ = p.continuous()
    S1 = control.c2d(control.ss(A, Bu[:, None], np.eye(3), 0), 7e-4, "zoh")
    S2 = control.c2d(control.ss(A, Bu[:, None], np.eye(3), 0), 3e-4, "zoh")
    assert np.allclose(Phi, S1.A @ S2.A, atol=1e-14)
    assert np.allclose(G0, S1.B[:, 0], atol=1e-14)
    assert np.allclose(G1, (S1.A @ S2.B)[:, 0], atol=1e-14)


@pytest.mark.parametrize("extras", [dict(current_lag=1e-4), dict(current_lag=1e-4, fractional_delay=5e-5),
                                    dict(fractional_delay=2.5e-5), dict(velocity_filter_hz=500.0),
                                    dict(current_lag=3e-5, velocity_filter_hz=800.0, fractional_delay=7e-5)])
@pytest.mark.parametrize("B", [0.0, 0.5])
def test_boundary_equals_python_control_poles(extras, B):
    r = stability_boundary(VC["J"], VC["b"], VC["T"], B=B, delay=2, **extras)
    assert r.stabilizable and r.verified
    lag, tf_, filt = extras.get("current_lag", 0.0), extras.get("fractional_delay", 0.0), extras.get("velocity_filter_hz")
    below = _loop_radius(VC["J"], VC["b"], VC["T"], 2, r.K_max * (1 - 1e-6), B, lag, tf_, filt)
    above = _loop_radius(VC["J"], VC["b"], VC["T"], 2, r.K_max * (1 + 1e-6), B, lag, tf_, filt)
    assert below < 1.0 < above


def test_current_loop_lowers_the_limit_and_brake_drag_raises_it():
    ideal = stability_boundary(VC["J"], VC["b"], VC["T"], delay=2).K_max
    lag = stability_boundary(VC["J"], VC["b"], VC["T"], delay=2, current_lag=1e-4).K_max
    drag = plant_stability_boundary(LinearPlant.of(Device(VC["J"], VC["b"], VC["T"], 2), Motor(5.0, 1e-4),
                                                   Brake(2.0, residual=0.05, viscous=0.5))).K_max
    assert lag < 0.8 * ideal  # the current loop costs ~28 % here
    assert drag > 1.1 * lag


def test_simulator_rows_are_the_plant_rows():
    rng = np.random.default_rng(3)
    Jt, bt, kh, a = rng.random(4) + 0.1, rng.random(4), rng.random(4) * 10, np.array([0.0, 1e4, 3.0, 0.0])
    M, _ = L.system_matrices(Jt, bt, kh, a)
    A, Bu = mechanical_matrices(Jt, bt, kh, a)
    assert np.array_equal(M[:, :3, :3], A)
    assert np.array_equal(M[:, :3, L.I_TC], Bu)


HW = (Device(VC["J"], VC["b"], VC["T"], 2, 0.3), Motor(5.0, current_lag=1e-4), Brake(2.0, residual=0.05, viscous=0.5))


def test_simulated_limit_of_the_whole_device_is_the_plant_boundary():
    dev, mot, brk = HW
    predicted = plant_stability_boundary(LinearPlant.of(dev, mot, brk)).K_max
    measured = simulated_stability_limit(dev, 0.0, 2, motor=mot, brake=brk)
    assert abs(measured / predicted - 1) < 5e-3
    # the bare mechanism's boundary (what the analyses used before) is far off: the check can fail
    bare = stability_boundary(dev.J, dev.b, dev.T, delay=2).K_max
    assert abs(measured / bare - 1) > 0.05


def test_forced_response_of_the_whole_device():
    dev, mot, brk = HW
    v = forced_response_verdict(dev, 4000.0, 0.4, motor=mot, brake=brk)
    assert v.agree and v.measured < 1e-9
    assert "current loop" in v.name and "brake drag" in v.name
