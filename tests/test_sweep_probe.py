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

from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import ImpedanceOperator, SampledTrajectory
from stabkit.simulation import simulate
from stabkit.spec import load_spec
from stabkit.sweep import run_sweep, virtual_wall_scenario
from stabkit.sweep.probe import PERIODS, imposed_motion_work, probe_wall_work

SPEC = load_spec(None)
J, b, T = SPEC.device.J, SPEC.device.b, SPEC.device.T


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
    r = probe_wall_work({"K": K, "B": B, "b": np.full(n, b), "tau_max": np.zeros(n), "theta_w": rng.normal(0, 1, n)},
                        T, d, amplitude_ref=rng.uniform(1e-3, 0.1, n))
    expected = np.min([1 - cs_ratio(K, B, d, 2 * np.pi / P) / b for P in PERIODS], axis=0)
    np.testing.assert_allclose(r["probe_margin"], expected, rtol=0, atol=1e-11)
    assert np.array_equal(r["probe_passive"], expected >= -1e-9)


@pytest.mark.parametrize("K, B, d, counts", [(30.0, 0.001, 1, 2000), (60.0, -0.002, 0, 2000), (10.0, 0.004, 2, 500),
                                             (5.0, 0.0, 0, 0)])
def test_probe_work_equals_the_simulators_ledger(K, B, d, counts):
    """The same periodic motion imposed through a stiff critically damped grip (quantized, saturated, delayed)."""
    dev = Device(J=J, b=b, T=T, delay=d)
    enc = Encoder(counts_per_rev=counts) if counts else None
    P, reps, k0 = 6, 30, 12
    k = np.arange(k0 + P * reps + 2)
    x = 0.02 * np.cos(2 * np.pi * k / P) + 0.0013
    w = 10 * 2 * np.pi / T
    op = ImpedanceOperator(SampledTrajectory(k * T, x), m_h=0.0, b_h=2 * J * w, k_h=J * w * w, theta0=x[0],
                           omega0=(x[1] - x[0]) / T)
    r = simulate(dev, Motor(0.302), None, enc, op, SpringDamperWall(K=K, B=B), MotorOnly(), (k0 + P * reps) * T,
                 events=False)
    led = r.ledger
    k1 = k0 + P * reps
    W_sim = led["W_operator"][k1] - led["W_operator"][k0] - (led["KE"][k1] - led["KE"][k0])
    W, D = imposed_motion_work(x[None, k0 - d - 1:k1 + 1], K, B, b, 0.302, 0.0, T, d,
                               enc.resolution if enc else 0.0)
    # linear motion between samples dissipates least: the real (tracked) motion a little more
    assert W_sim >= W[0] - 1e-9 * D[0]
    assert W_sim - W[0] < 0.01 * D[0], (W_sim, W[0], D[0])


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
