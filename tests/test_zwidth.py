"""Z-width (paper Fig. 1) against independent computations.

* motor stiffness under saturation: numerical Fourier projection of a clipped
  spring torque;
* lower edge: python-control frequency response of the device admittance
  P = 1/(J s^2 + b s), and a Fourier projection of J th'' + b th' + f sgn(th');
* the ZOH/delay first harmonic and the whole motor edge: a sampled, delayed,
  saturated, held spring torque projected on a fine time grid;
* passive stiffness: brute-force sweep of the Colgate-Schenkel ratio and the
  literature value 2b/((2d+1)T);
* limits and structure (theta0 -> inf, T-independence of the brake edge,
  missing actuators, edges above the lower edge).
"""
import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stabkit.analysis.zwidth import hold_factor, zwidth
from stabkit.errors import InputError
from stabkit.models import Brake, Device, Motor

from devices import BENCH, BRAKE, MOTOR

J, b, T = BENCH.J, BENCH.b, BENCH.T
TAU_M, TAU_B = MOTOR.tau_max, BRAKE.tau_max
DEV = BENCH

NT = 2**15
TT = (np.arange(NT) + 0.5) * (2 * np.pi / NT)  # one period of the phase wt, midpoints


def first_harmonic(y, A):
    """(b1 + j a1)/A of y(t) sampled on TT (phasor convention sin <-> 1, cos <-> j)."""
    return (2 * np.mean(y * np.sin(TT)) + 2j * np.mean(y * np.cos(TT))) / A


# --------------------------------------------------------------------- motor
@pytest.mark.parametrize("theta0", [1e-3, 0.0121, 0.02, 0.05, 0.3])
@pytest.mark.parametrize("delay", [0, 2])
def test_motor_effective_stiffness_is_first_harmonic_of_clipped_spring(theta0, delay):
    dev = Device(J, b, T, delay=delay)
    r = zwidth(dev, MOTOR, None, theta0=theta0, omega=[10.0])
    K = 2 * b / ((2 * delay + 1) * T)
    torque = np.clip(K * theta0 * np.sin(TT), -TAU_M, TAU_M)
    N = first_harmonic(torque, theta0)
    assert abs(N.imag) < 1e-9 * K
    assert r.motor_K_effective == pytest.approx(N.real, rel=1e-6)
    if K * theta0 <= TAU_M:
        assert r.motor_K_effective == pytest.approx(K, rel=1e-12)


@pytest.mark.parametrize("d", [0, 1, 2, 3])
@pytest.mark.parametrize("Ts", [1e-4, 2e-4, 1e-3])
def test_passive_stiffness_matches_bruteforce_colgate_schenkel(d, Ts):
    r = zwidth(Device(J, b, Ts, delay=d), MOTOR, None, theta0=1e-6, omega=[1.0])
    # Colgate & Schenkel (1997): K (T/2) Re{(1 - e^-jt) e^-jdt}/(1 - cos t) <= b
    th = np.linspace(1e-5, np.pi, 400_001)
    ratio = 0.5 * Ts * np.real((1 - np.exp(-1j * th)) * np.exp(-1j * d * th)) / (1 - np.cos(th))
    assert r.motor_K_passive == pytest.approx(b / ratio.max(), rel=1e-6)
    assert r.motor_K_passive == pytest.approx(2 * b / ((2 * d + 1) * Ts), rel=1e-9)


def test_motor_edge_shrinks_with_T_and_delay_like_2b_over_2d1_T():
    w = np.array([0.05])  # far below the resonance: |Z| ~ K
    for d in range(4):
        for Ts in (1e-4, 2e-4, 5e-4):
            r = zwidth(Device(J, b, Ts, delay=d), MOTOR, None, theta0=1e-4, omega=w)
            assert r.z_motor[0] == pytest.approx(2 * b / ((2 * d + 1) * Ts), rel=1e-4)


def test_brake_damping_raises_passive_stiffness_paper_sec2():
    Bb = 0.01
    r = zwidth(DEV, MOTOR, BRAKE, theta0=1e-4, brake_damping=Bb, omega=[1.0])
    assert r.motor_K_passive == pytest.approx(2 * (b + Bb) / T, rel=1e-9)  # b + B > TK/2


def test_hold_factor_is_first_harmonic_of_sampled_delayed_held_sinusoid():
    M = 16  # samples per period: w T = 2 pi / M (aliasing is large, the fundamental exact)
    for d in (0, 1, 3):
        w = 2 * np.pi / (M * T)
        t = TT / w
        k = np.floor(t / T)  # sample index held at time t
        held = np.sin(w * (k - d) * T)
        assert hold_factor(w, T, d) == pytest.approx(first_harmonic(held, 1.0), abs=1e-4)


@pytest.mark.parametrize("theta0, delay", [(1e-3, 0), (1e-3, 1), (0.05, 0), (0.05, 2)])
def test_motor_edge_against_time_domain_projection(theta0, delay):
    """Fourier projection of the operator torque J th'' + b th' - tau_m, tau_m sampled/held/clipped."""
    dev = Device(J, b, T, delay=delay)
    M = 64
    w = 2 * np.pi / (M * T)  # 78 Hz: near the spring-mass resonance
    K = 2 * b / ((2 * delay + 1) * T)
    t = TT / w
    k = np.floor(t / T)
    tau_m = -np.clip(K * theta0 * np.sin(w * (k - delay) * T), -TAU_M, TAU_M)
    thd, thdd = theta0 * w * np.cos(w * t), -theta0 * w**2 * np.sin(w * t)
    Z = first_harmonic(J * thdd + b * thd - tau_m, theta0)
    Z0 = first_harmonic(J * thdd + b * thd, theta0)
    r = zwidth(dev, MOTOR, None, theta0=theta0, omega=[w])
    expect = max(abs(Z), abs(Z0))
    # describing function taken on the continuous amplitude: <= 1 - cos(pi/M) off
    assert r.z_motor[0] == pytest.approx(expect, rel=2e-3)
    assert r.z_min[0] == pytest.approx(abs(Z0), rel=1e-9)


# --------------------------------------------------------------- lower edge
def test_lower_edge_is_inverse_device_admittance_python_control():
    P = control.tf([1.0], [J, b, 0.0])
    w = np.logspace(-1, math.log10(np.pi / T), 200)
    mag, _, _ = control.frequency_response(P, w)
    r = zwidth(DEV, MOTOR, BRAKE, omega=w)
    np.testing.assert_allclose(r.z_min, 1.0 / np.asarray(mag).ravel(), rtol=1e-10)


@pytest.mark.parametrize("theta0", [0.002, 0.05])
def test_lower_and_brake_edges_with_coulomb_friction_fourier(theta0):
    f_dev, R, bv = 0.01, 0.03, 1e-3
    dev = Device(J, b, T, coulomb=f_dev)
    brake = Brake(TAU_B, residual=R, viscous=bv)
    w = np.array([3.0, 60.0, 900.0])
    r = zwidth(dev, None, brake, theta0=theta0, omega=w)
    assert r.friction_torque == pytest.approx(f_dev + R)
    for i, wi in enumerate(w):
        t = TT / wi
        thd, thdd = theta0 * wi * np.cos(wi * t), -theta0 * wi**2 * np.sin(wi * t)
        passive = J * thdd + (b + bv) * thd + (f_dev + R) * np.sign(thd)
        assert r.z_min[i] == pytest.approx(abs(first_harmonic(passive, theta0)), rel=1e-6)
        # brake slipping at full torque: relay in phase with velocity, max(tau_max, residual) as the
        # simulator applies it (the residual is part of the full torque, not added to it)
        full = J * thdd + (b + bv) * thd + (f_dev + max(TAU_B, R)) * np.sign(thd)
        assert r.z_brake[i] == pytest.approx(abs(first_harmonic(full, theta0)), rel=1e-6)
    assert r.brake_K_effective == pytest.approx(4 * TAU_B / (np.pi * theta0))


# ----------------------------------------------------------- limits, shape
def test_large_amplitude_edges_tend_to_free_device():
    w = np.logspace(0, 4, 50)
    gaps = []
    for th0 in (1e2, 1e4, 1e6):
        r = zwidth(DEV, MOTOR, BRAKE, theta0=th0, omega=w)
        gaps.append(max(np.max(z / r.z_min - 1) for z in (r.z_motor, r.z_brake, r.z_hybrid)))
        assert r.motor_K_effective == pytest.approx(4 * TAU_M / (np.pi * th0), rel=1e-6)  # relay limit
    assert gaps[-1] < 2e-3 and gaps[2] < gaps[1] < gaps[0]
    assert gaps[1] / gaps[2] == pytest.approx(100, rel=0.05)  # the edge excess decays like 1/theta0


def test_brake_edge_independent_of_sampling():
    w = np.logspace(-1, 3, 40)
    edges = [zwidth(Device(J, b, Ts, delay=d), MOTOR, BRAKE, omega=w).z_brake for Ts in (1e-4, 1e-3) for d in (0, 3)]
    for z in edges[1:]:
        np.testing.assert_array_equal(z, edges[0])


def test_missing_actuators_give_none_and_nan():
    r = zwidth(DEV, None, None)
    assert r.z_motor is None and r.z_brake is None and r.z_hybrid is None
    assert math.isnan(r.motor_K_passive) and math.isnan(r.brake_K_effective)
    assert np.all(np.isnan(r.dynamic_range_db("hybrid")))
    r = zwidth(DEV, MOTOR, None)
    assert r.z_motor is not None and r.z_brake is None and r.z_hybrid is None
    r = zwidth(DEV, None, BRAKE)
    assert r.z_motor is None and r.z_brake is not None and r.z_hybrid is None
    assert math.isnan(r.motor_K_effective)


def test_zero_damping_device_renders_no_passive_spring():
    r = zwidth(Device(J, 0.0, T), MOTOR, None, omega=[1.0, 100.0])
    assert r.motor_K_passive == 0.0 and r.motor_K_effective == 0.0
    np.testing.assert_allclose(r.z_motor, r.z_min)


def test_default_bench_numbers_and_ordering():
    r = zwidth(DEV, MOTOR, BRAKE, theta0=0.05)
    assert r.omega[-1] == pytest.approx(np.pi / T)
    assert r.motor_K_passive == pytest.approx(25.0)
    assert np.all(r.z_hybrid >= r.z_brake) and np.all(r.z_hybrid >= r.z_motor * (1 - 1e-12))
    low = r.omega < 2 * np.pi * 1.0
    # at low frequency the spring/brake dominate: dynamic range in dB
    db = r.dynamic_range_db("brake")[low]
    expect = 20 * np.log10(np.abs(J * (1j * r.omega[low]) ** 2 + 1j * b * r.omega[low] + 4j * TAU_B / (np.pi * 0.05)) / r.z_min[low])
    np.testing.assert_allclose(db, expect, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    Jx=st.floats(1e-6, 1e-2), bx=st.floats(0.0, 0.1), Tx=st.floats(1e-5, 5e-3), d=st.integers(0, 3),
    th0=st.floats(1e-4, 10.0), tm=st.floats(1e-3, 5.0), tb=st.floats(1e-3, 20.0),
    Bb=st.floats(0.0, 0.05), lag=st.floats(0.0, 1e-3),
)
def test_upper_edges_never_below_lower_edge(Jx, bx, Tx, d, th0, tm, tb, Bb, lag):
    r = zwidth(Device(Jx, bx, Tx, delay=d), Motor(tm, current_lag=lag), Brake(tb), theta0=th0, brake_damping=Bb)
    for z in (r.z_motor, r.z_brake, r.z_hybrid):
        assert np.all(z >= r.z_min * (1 - 1e-12))
    assert np.all(r.z_hybrid >= r.z_brake)


def test_bad_input():
    with pytest.raises(InputError, match="theta0"):
        zwidth(DEV, MOTOR, BRAKE, theta0=0.0)
    with pytest.raises(InputError, match="omega"):
        zwidth(DEV, MOTOR, BRAKE, omega=[-1.0, 2.0])
    with pytest.raises(InputError, match="brake_damping"):
        zwidth(DEV, MOTOR, None, brake_damping=0.01)
    with pytest.raises(InputError, match="brake_damping"):
        zwidth(DEV, MOTOR, BRAKE, brake_damping=-0.01)
    with pytest.raises(InputError, match="which"):
        zwidth(DEV, MOTOR, BRAKE).dynamic_range_db("both")


def test_plot_draws_bands():
    ax = zwidth(DEV, MOTOR, BRAKE).plot()
    assert len(ax.get_lines()) == 4
