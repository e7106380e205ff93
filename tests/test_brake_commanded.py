"""The brake as the brake-damping controller commands it (analysis.brake_commanded, validation.brake_checks).

The predictions are checked against the simulator (imposed sinusoids through
a stiff passive hand, the energy ledger's operator work) and against a
direct sum over the samples of a single motion, never against printed numbers.
"""
import math

import numpy as np
import pytest

from stabkit.analysis.brake_commanded import commanded_brake_bound, sinusoid_K_max
from stabkit.analysis.brake_damping import brake_damping
from stabkit.models import Brake, Device
from stabkit.spec import load_default
from stabkit.validation.brake_checks import _min_work, commanded_brake_verdicts, sinusoid_motion

BENCH = load_default()
B_BRAKE = 6e-3  # the paper's sec. 2 sizing for the 85 N m/rad wall: T K / 2 - b
DEV = Device(BENCH.device.J, BENCH.device.b, BENCH.device.T, 0, 0.0)
BRAKE = Brake(tau_max=1e12)


def _threshold(freq_hz, phase, Ks, cycles=40):
    """Smallest K of the grid at which the simulated sinusoid extracts energy."""
    w, _ = _min_work(DEV, BRAKE, B_BRAKE, Ks, sinusoid_motion(DEV, freq_hz, phase, cycles))
    bad = np.flatnonzero(w < 0)
    return Ks[bad[0]] if bad.size else math.inf


def test_the_ideal_damper_bound_fails_the_verdict_and_the_commanded_bound_passes():
    wrong = commanded_brake_verdicts(DEV, BENCH.brake, B_BRAKE, K_predicted=2 * (DEV.b + B_BRAKE) / DEV.T)
    assert not wrong[0].agree  # 0.95 x 85 N m/rad: the fs/4 sinusoid extracts energy
    right = commanded_brake_verdicts(DEV, BENCH.brake, B_BRAKE)
    assert [v.agree for v in right] == [True, True]


def test_ideal_damper_and_commanded_brake_are_reported_side_by_side():
    r = brake_damping(85.0, DEV.b, DEV.T, B_brake=B_BRAKE)
    assert r.K_max_with_brake == pytest.approx(85.0)
    assert r.K_max_commanded_lower == pytest.approx(25.0) and r.K_max_commanded_lower < r.K_max_commanded < 85.0
    assert "ideal damper" in r.model and "as commanded" in r.model
    assert brake_damping(85.0, DEV.b, DEV.T).K_max_commanded is None  # no B_brake given: nothing to judge


@pytest.mark.parametrize("freq_hz", [337.0, 613.0, 842.0, 1093.0, 1711.0, 2213.0])
def test_unlocked_sinusoids_extract_energy_where_the_analysis_says(freq_hz):
    """Single sinusoids on a frequency grid: the simulated threshold (on a 1 % grid of K) equals
    the phase-averaged analysis within 4 %."""
    K_pred = sinusoid_K_max(DEV.b, B_BRAKE, DEV.T, 2 * math.pi * freq_hz)
    Ks = K_pred * np.linspace(0.85, 1.15, 31)
    assert _threshold(freq_hz, 0.3, Ks, cycles=60) == pytest.approx(K_pred, rel=0.04)


def test_the_worst_sinusoid_is_the_locked_one_at_a_quarter_of_the_sampling_rate():
    """Brute force over phases of the fs/4 sinusoid and over a frequency grid: the smallest
    simulated threshold is the bound, within 3 %."""
    bound = commanded_brake_bound(DEV.b, B_BRAKE, DEV.T)
    Ks = bound.K_max * np.linspace(0.9, 1.5, 61)
    locked = [_threshold(0.25 / DEV.T, ph, Ks) for ph in np.linspace(0, math.pi / 2, 5)]
    grid = [_threshold(f, 0.0, Ks, cycles=30) for f in (500.0, 950.0, 1400.0, 2100.0)]
    assert min(locked + grid) == pytest.approx(bound.K_max, rel=0.03)
    assert min(grid) > bound.K_max  # unlocked motions are less severe than the locked worst


def test_direct_sum_over_samples_of_one_motion():
    """Independent of motion_energy: integrate the sinusoid numerically, sample by sample."""
    b, B, T, d = 2.5e-3, 6e-3, 2e-4, 1
    w, phase, n = 2 * math.pi * 0.2 / T, 0.4, 5  # locked: 5 samples per period
    t = np.linspace(0, n * T, 200001)
    om = w * np.cos(w * t + phase)
    th = lambda k: math.sin(w * k * T + phase)  # noqa: E731
    D = b * np.trapezoid(om**2, t)
    for j in range(n):
        seg = (t >= j * T) & (t <= (j + 1) * T)
        D += B * abs(th(j - d) - th(j - d - 1)) / T * np.trapezoid(np.abs(om[seg]), t[seg])
    m = sum(-th(j - d) * (th(j + 1) - th(j)) for j in range(n))
    assert sinusoid_K_max(b, B, T, w, phase=phase, delay=d) == pytest.approx(D / m, rel=1e-4)


def test_sampled_linear_motions_defeat_the_brake_without_delay():
    """The sampled fs/4 sinusoid at 45 degrees moves on every other sample only: the brake's
    held estimate is 0 exactly when the shaft moves, so the motor alone's 2b/T remains."""
    r = commanded_brake_bound(DEV.b, B_BRAKE, DEV.T)
    assert r.K_max_sampled_linear == pytest.approx(2 * DEV.b / DEV.T, rel=1e-9)
    assert sinusoid_K_max(DEV.b, B_BRAKE, DEV.T, math.pi / (2 * DEV.T), math.pi / 4, smooth=False) == pytest.approx(
        2 * DEV.b / DEV.T, rel=1e-9)


def test_validate_judges_the_commanded_brake_where_there_is_a_motor_a_brake_and_a_damping():
    from devices import DESKTOP_SPEC
    from stabkit.validation.run import _commanded_brake_gain, validation_tasks

    assert "brake as commanded" in [label for label, _ in validation_tasks(BENCH)]
    assert _commanded_brake_gain(BENCH) == pytest.approx(B_BRAKE)  # sized for the 85 N m/rad wall
    assert "brake as commanded" not in [label for label, _ in validation_tasks(DESKTOP_SPEC)]  # motor only
