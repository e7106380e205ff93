"""Imposed-motion passivity probe of the sweep (stabkit.sweep.probe).

Independent references: the Colgate-Schenkel ratio written out here from its
trigonometric definition (complex exponentials, not the package's
polynomials); the simulator's own energy ledger for the same motion imposed
through a stiff grip; paper eq. (1) on a linear sweep.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stabkit.models.actuators import Brake, Device, Encoder, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import ImpedanceOperator, SampledTrajectory
from stabkit.simulation import simulate
from stabkit.sweep import run_sweep, virtual_wall_scenario
from stabkit.sweep.probe import PERIODS, imposed_motion_work, probe_wall_work

from devices import BENCH, BENCH_SPEC, BRAKE, ENCODER, MOTOR

SPEC = BENCH_SPEC
J, b, T = BENCH.J, BENCH.b, BENCH.T
COUNTS, TAU = ENCODER.counts_per_rev, MOTOR.tau_max


def cs_ratio(K, B, d, theta):
    """(T/2) Re{(1 - e^{-j theta}) e^{-j d theta} H(e^{j theta})} / (1 - cos theta), H = K + B (1 - z^-1)/T."""
    z1 = np.exp(-1j * theta)
    H = K + B * (1 - z1) / T
    return 0.5 * T * np.real((1 - z1) * z1**d * H) / (1 - np.cos(theta))


@pytest.mark.parametrize("d", [0, 1, 3])
def test_linear_probe_margin_is_one_minus_ratio_over_b(d):
    rng = np.random.default_rng(10 + d)
    n = 300
    K, B = rng.uniform(0, 80, n), rng.uniform(-0.004, 0.004, n)
    r = probe_wall_work({"K": K, "B": B, "b": np.full(n, b), "tau_max": np.full(n, np.inf), "theta_w": rng.normal(0, 1, n)},
                        T, d, amplitude_ref=rng.uniform(1e-3, 0.1, n))
    expected = np.min([1 - cs_ratio(K, B, d, 2 * np.pi / P) / b for P in PERIODS], axis=0)
    np.testing.assert_allclose(r["probe_margin"], expected, rtol=0, atol=1e-11)
    assert np.array_equal(r["probe_passive"], expected >= -1e-9)


# (K, B, d, encoder counts, current-loop lag [s], brake residual [N m], brake viscous [N m s/rad])
LEDGER_CASES = [(30.0, 0.001, 1, COUNTS, 0.0, 0.0, 0.0), (60.0, -0.002, 0, COUNTS, 0.0, 0.0, 0.0),
                (10.0, 0.004, 2, 500, 0.0, 0.0, 0.0), (5.0, 0.0, 0, 0, 0.0, 0.0, 0.0),
                (40.0, 0.002, 1, COUNTS, 3 * T, 0.0, 0.0), (30.0, 0.003, 0, COUNTS, 0.0, 0.004, 0.002)]


@pytest.mark.parametrize("K, B, d, counts, lag, residual, viscous", LEDGER_CASES)
def test_probe_work_equals_the_simulators_ledger(K, B, d, counts, lag, residual, viscous):
    """The same periodic motion imposed through a stiff critically damped grip (quantized, saturated, delayed,
    with a current loop, with an off brake's residual and viscous torque)."""
    dev = Device(J=J, b=b, T=T, delay=d)
    enc = Encoder(counts_per_rev=counts) if counts else None
    brake = Brake(tau_max=BRAKE.tau_max, residual=residual, viscous=viscous) if (residual or viscous) else None
    P, reps, k0 = 6, 30, 12
    k = np.arange(k0 + P * reps + 2)
    x = 0.02 * np.cos(2 * np.pi * (k % P) / P) + 0.0013
    w = 10 * 2 * np.pi / T
    op = ImpedanceOperator(SampledTrajectory(k * T, x), m_h=0.0, b_h=2 * J * w, k_h=J * w * w, theta0=x[0],
                           omega0=(x[1] - x[0]) / T)
    r = simulate(dev, Motor(TAU, current_lag=lag), brake, enc, op, SpringDamperWall(K=K, B=B), MotorOnly(),
                 (k0 + P * reps) * T, events=False)
    led = r.ledger
    k1 = k0 + P * reps
    W_sim = led["W_operator"][k1] - led["W_operator"][k0] - (led["KE"][k1] - led["KE"][k0])
    W, D = imposed_motion_work(x[None, k0 - d - 1:k1 + 1], K, B, b + viscous, TAU, 0.0, T, d,
                               enc.resolution if enc else 0.0, coulomb=residual, current_lag=lag)
    # linear motion between samples dissipates least: the real (tracked) motion a little more
    assert W_sim >= W[0] - 1e-9 * D[0]
    assert W_sim - W[0] < 0.01 * D[0], (W_sim, W[0], D[0])


def test_one_period_is_the_periodic_steady_state():
    """Floor quantizer with the wall on a count boundary (where cos at k and k + P differ in the last bit):
    the probe's margin equals the work of a long, exactly periodic motion summed sample by sample here."""
    q = ENCODER.resolution
    K, B, d, tau_max = 5.0, 0.002, 2, TAU
    r = probe_wall_work({"K": np.array([K]), "B": B, "b": b, "tau_max": tau_max, "theta_w": 0.0}, T, d, q,
                        "floor", amplitude_ref=0.01)
    P, A = int(r["probe_period"][0]), float(r["probe_amplitude"][0])
    one = [A * np.cos(2 * np.pi * j / P) for j in range(P)]  # one period, reused exactly
    x = lambda k: one[k % P]  # noqa: E731
    xq = lambda k: q * np.floor(x(k) / q)  # noqa: E731
    W = D = 0.0
    for k in range(10 * P):  # ten periods, the delay line and backward difference from the same motion
        j = k - d
        tau = min(max(-K * xq(j) - B * (xq(j) - xq(j - 1)) / T, -tau_max), tau_max)
        dx = x(k + 1) - x(k)
        D += b * dx * dx / T
        W += b * dx * dx / T - tau * dx
    assert r["probe_margin"][0] == pytest.approx(W / D, rel=1e-9, abs=1e-12)
    assert r["probe_margin"][0] < 0  # this motion does extract energy: the check is not vacuous


def test_amplitude_scales_do_not_depend_on_the_release_distance_alone():
    """A saturated wall generates energy in small motions; a release at the wall still gets probed."""
    q = ENCODER.resolution
    pts = {"K": np.array([0.0, 100.0, 100.0, 10.0]), "B": np.array([0.02, 0.02, 0.02, 0.0]), "b": b,
           "tau_max": np.array([TAU, TAU, TAU, 0.0]), "theta_w": 0.0}
    r = probe_wall_work(pts, T, 0, q, amplitude_ref=np.array([0.05, 0.0, 0.05, 0.05]))
    # B = 8 b renders energy at Nyquist until the motor saturates: a 2-count motion shows it
    assert not r["probe_passive"][0] and r["probe_amplitude"][0] < 0.01
    assert not r["probe_passive"][1] and not r["probe_passive"][2]
    assert r["probe_passive"][3] and r["probe_margin"][3] == pytest.approx(1.0)  # tau_max = 0: no motor torque


def test_released_at_the_wall_is_not_vacuously_passive():
    base = virtual_wall_scenario(SPEC)
    r = run_sweep(SPEC, base, ["K=100:100:1", "B=0.02:0.02:1", "theta0=0:0.05:2"], duration=0.2, n_workers=1)
    assert not r.points["passive"].any()
    assert r.points["passive_free"][0]  # at rest at the wall the free response shows nothing


def test_linear_sweep_passive_is_colgate_schenkel_up_to_the_frequency_grid():
    """Unquantized, unsaturated wall: measured passive <=> b >= K T/2 + |B| (paper eq. 1), except the
    sliver the probe's lowest frequency cannot tell for B < 0 (cos(2 pi/32) |B| instead of |B|); equality
    (here K = 0, B = b) is passive within rounding."""
    base = virtual_wall_scenario(SPEC)
    setup = dataclasses.replace(base, encoder=None, motor=Motor(tau_max=1e6))
    r = run_sweep(SPEC, setup, ["K=0:30:16", "B=-0.004:0.004:17"], duration=1.0, n_workers=1)
    K, B = r.points["K"], r.points["B"]
    eq1 = b >= K * T / 2 + np.abs(B)
    lowest = b * (1 + 1e-9) >= K * T / 2 + np.where(B < 0, np.cos(2 * np.pi / PERIODS[-1]), 1.0) * np.abs(B)
    meas = r.points["passive"]
    assert eq1.sum() >= 20 and (~eq1).sum() >= 100
    assert np.all(meas[eq1 & r.points["stable"]])
    assert not np.any(meas[~lowest])
    # the free-response criterion alone would call most of the B > b points passive
    free_only = r.points["passive_free"] & ~eq1 & (B > 0)
    assert free_only.sum() > 10
