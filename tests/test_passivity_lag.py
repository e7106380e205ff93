"""Exact passivity with a current-loop lag and a fractional delay (stabkit.analysis.passivity_lag).

Every check is against a computation that does not use the module's
formulas: the ideal closed forms of Colgate & Schenkel (1997) in the limit, a
time-domain brute force of the discrete infimum (fine-grid torque, one
constrained least-squares problem per sample solved by its KKT system), and
the simulator with an imposed motion.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from stabkit.analysis.passivity import colgate_schenkel, passive_B_range, passive_K_max, passive_K_range, wall_b_min
from stabkit.analysis.transfer import wall_tf

J, B_DEV, T = 1e-3, 0.01, 1e-3


# ---------------------------------------------------------------------------
# limits: the ideal motor
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("B, d", [(0.0, 0), (-0.003, 0), (0.003, 0), (0.0, 1), (0.002, 2), (-0.001, 3)])
def test_vanishing_lag_recovers_colgate_schenkel(B, d):
    lag = 1e-16  # a T = 1e13 lag times shorter: the intersample terms are O(lag/T)
    ideal = passive_K_range(B_DEV, B, T, d)
    lagged = passive_K_range(B_DEV, B, T, d, current_lag=lag)
    assert lagged[1] == pytest.approx(ideal[1], rel=1e-9)
    assert lagged[0] == pytest.approx(ideal[0], rel=1e-9, abs=1e-9 * ideal[1])
    K = 0.7 * ideal[1]
    assert wall_b_min(K, B, T, d, current_lag=lag) == pytest.approx(wall_b_min(K, B, T, d), rel=1e-9)
    assert passive_B_range(B_DEV, K, T, d, current_lag=lag) == pytest.approx(passive_B_range(B_DEV, K, T, d),
                                                                              rel=1e-9, abs=1e-12)


def test_defaults_are_the_closed_form_bit_for_bit():
    for d in (0, 1, 5):
        assert passive_K_max(B_DEV, 0.002, T, d) == passive_K_max(B_DEV, 0.002, T, d, current_lag=0.0,
                                                                  fractional_delay=0.0, velocity_filter_hz=None)
    r = colgate_schenkel(wall_tf(5.0, 0.001, T, 1), T, b=B_DEV)
    assert r.model == "ideal torque source" and r.as_dict()["model"] == "ideal torque source"


def test_results_say_which_model():
    r = colgate_schenkel(wall_tf(5.0, 0.0, T, 0), T, b=B_DEV, current_lag=T, fractional_delay=0.25 * T)
    assert "current loop 1/a = 0.001 s" in r.model and "fractional delay 0.00025 s" in r.as_dict()["model"]
    assert r.current_lag == T and r.fractional_delay == 0.25 * T


def test_lag_is_continuous_towards_the_ideal_motor():
    K = [passive_K_max(B_DEV, 0.0, T, 0, current_lag=x * T) for x in (1e-1, 1e-2, 1e-3, 1e-4)]
    dev = [abs(k - 2 * B_DEV / T) for k in K]
    assert all(a > b for a, b in zip(dev, dev[1:]))  # monotone approach
    assert dev[-1] < 1e-3 * 2 * B_DEV / T


def test_zero_damping_is_active_with_a_lag():
    assert math.isnan(passive_K_max(0.0, 0.0, T, 0, current_lag=T)) is False  # K = 0 (no wall) stays passive
    assert passive_K_range(0.0, 0.0, T, 0, current_lag=T) == (0.0, 0.0)
    assert all(math.isnan(x) for x in passive_K_range(0.0, 1e-4, T, 0, current_lag=T))
    assert colgate_schenkel(wall_tf(1.0, 0.0, T, 0), T, b=0.0, fractional_delay=0.1 * T).passive is False
    assert wall_b_min(1.0, 0.0, T, current_lag=T) > 0


def test_velocity_filter_is_a_different_H():
    """Ideal motor, filtered velocity: the general Colgate-Schenkel search on that H(z) agrees."""
    fc, K, B = 50.0, 8.0, 0.002
    af = math.exp(-2 * math.pi * fc * T)
    # H = K + B (1 - af)(z - 1) / (T (z - af)), built by hand
    num = np.polyadd(K * np.array([1.0, -af]), B * (1 - af) / T * np.array([1.0, -1.0]))
    ref = colgate_schenkel((num, np.array([1.0, -af])), T).b_min
    assert wall_b_min(K, B, T, velocity_filter_hz=fc) == pytest.approx(ref, rel=1e-9)
    Kmax = passive_K_max(B_DEV, B, T, velocity_filter_hz=fc)
    assert wall_b_min(Kmax, B, T, velocity_filter_hz=fc) == pytest.approx(B_DEV, rel=1e-7)


def test_long_delay_stays_bounded_in_time():
    import time

    passive_K_max(B_DEV, 0.0, T, 3, current_lag=T)  # imports
    t0 = time.perf_counter()
    k = passive_K_max(B_DEV, 0.0, T, 1000, current_lag=T)
    assert time.perf_counter() - t0 < 10.0  # 2 s measured on 2 cores shared by 8 jobs
    # d T dominates: about 2 b / (2 d T) (Diolaiti et al. 2006), well below the undelayed bound
    assert 0.5 * B_DEV / (1000 * T) < k < 2 * B_DEV / (1000 * T)


# ---------------------------------------------------------------------------
# brute force: the discrete infimum as a quadratic form in the samples
# ---------------------------------------------------------------------------
def _torque_means(theta, K, B, d, lag, jf, M):
    """Sub-step means of the shaft torque, rows = sub-steps of the second period, columns = theta's columns.

    theta: (N, m) periodic sample sequences. The command of sample n is
    -(K theta[n] + B (theta[n] - theta[n-1]) / T); it reaches the motor d
    samples plus jf sub-steps later; the motor follows it through
    d tau/dt = (c - tau)/lag (exact per sub-step: c is constant on each).
    Two periods are run from rest and the second is returned (periodic steady state).
    """
    N = theta.shape[0]
    th = np.concatenate([theta, theta])
    u = -(K * th + B * (th - np.roll(th, 1, axis=0)) / T)  # periodic backward difference
    h = T / M
    cmd = np.repeat(u, M, axis=0)                            # command of sample n on its own interval
    cmd = np.roll(cmd, d * M + jf, axis=0)                  # delayed by d T + jf h (periodic)
    if lag == 0:
        return cmd[N * M:]
    e = math.exp(-h / lag)
    g = lag * (1 - e) / h                                    # mean of e^{-t/lag} over a sub-step, exact
    tau = np.zeros(theta.shape[1])
    out = np.empty_like(cmd)
    for k in range(cmd.shape[0]):
        out[k] = cmd[k] + (tau - cmd[k]) * g
        tau = cmd[k] + (tau - cmd[k]) * e
    return out[N * M:]


@functools.lru_cache(maxsize=None)
def _unit_torques(N, d, lag, jf, M):
    """Sub-step torque means for every unit sample sequence, for the wall (K, B) = (1, 0) and (0, 1)."""
    basis = np.eye(N)
    return (_torque_means(basis, 1.0, 0.0, d, lag, jf, M).reshape(N, M, N),
            _torque_means(basis, 0.0, 1.0, d, lag, jf, M).reshape(N, M, N))


def _energy_form(N, K, B, d, lag, jf, M, b):
    """Matrix Q with sum over the period of min_v int (b v^2 - tau v) = theta^T Q theta.

    Per sample the motion is piecewise constant on the M sub-steps, subject to
    sum h v_k = theta[n+1] - theta[n]; the minimum is found by solving the KKT
    system of that equality-constrained quadratic programme.
    """
    h = T / M
    tK, tB = _unit_torques(N, d, lag, jf, M)
    tau = K * tK + B * tB                                              # (interval, sub-step, column)
    basis = np.eye(N)
    dth = np.roll(basis, -1, axis=0) - basis                           # theta[n+1] - theta[n]
    kkt = np.zeros((M + 1, M + 1))
    kkt[:M, :M] = 2 * b * h * np.eye(M)
    kkt[:M, M] = kkt[M, :M] = h
    rhs = np.concatenate([h * tau, dth[:, None, :]], axis=1)            # (N, M + 1, N)
    v = np.einsum("ij,njc->nic", np.linalg.inv(kkt), rhs)[:, :M, :]
    V, Tm = v.reshape(N * M, N), tau.reshape(N * M, N)
    Q = h * (b * V.T @ V - 0.5 * (Tm.T @ V + V.T @ Tm))
    return 0.5 * (Q + Q.T)


def _min_eig(K, B, d, lag, jf, M, b, N):
    Q = _energy_form(N, K, B, d, lag, jf, M, b)
    Q += np.full((N, N), 1.0 / N) * np.abs(Q).max() * N  # the constant motion costs nothing: lift it
    return float(np.linalg.eigvalsh(Q)[0]) / np.abs(Q).max()


@pytest.mark.parametrize("B, d, lag, tf", [
    (0.0, 0, T, 0.0),
    (0.0, 0, 2 * T, 0.0),
    (0.0, 0, 0.0, 0.5 * T),
    (0.003, 1, 0.5 * T, 0.25 * T),
    (-0.002, 0, 0.3 * T, 0.75 * T),
])
def test_bruteforce_infimum_changes_sign_at_K_max(B, d, lag, tf):
    M, N = 12, 200   # 12 sub-steps hold t_f = T/4, T/2, 3T/4 exactly; w = 2 pi/200: b_min(w) within 0.5 % of w -> 0
    jf = round(tf / T * M)
    Kmax = passive_K_max(B_DEV, B, T, d, current_lag=lag, fractional_delay=tf)
    assert 0 < Kmax < 2 * B_DEV / T
    assert _min_eig(0.99 * Kmax, B, d, lag, jf, M, B_DEV, N) > -1e-12
    assert _min_eig(1.01 * Kmax, B, d, lag, jf, M, B_DEV, N) < 0
    # a wrong bound fails: 1.1 times it, and the ideal-motor bound
    assert _min_eig(1.1 * Kmax, B, d, lag, jf, M, B_DEV, N) < 0
    assert _min_eig(passive_K_max(B_DEV, B, T, d), B, d, lag, jf, M, B_DEV, N) < 0


# ---------------------------------------------------------------------------
# the simulator: imposed motions on a device with a current loop
# ---------------------------------------------------------------------------
def _simulate_work(dev, motor, brake, runs, Ks):
    """Per motion: min_t W_operator and the dissipated energy, one column per K."""
    from stabkit.models.controllers import MotorOnly
    from stabkit.models.environment import SpringDamperWall
    from stabkit.simulation import simulate

    out = []
    for op, duration, substeps in runs:
        res = simulate(dev, motor, brake, None, op, SpringDamperWall(K=1.0, B=0.0), MotorOnly(), duration=duration,
                       batch={"K": np.asarray(Ks)}, events=False, keep_series=False, substeps=substeps)
        led = res.final_ledger
        out.append((np.asarray(res.min_operator_work, float),
                    np.asarray(led["D_viscous"], float) + np.asarray(led["D_brake"], float)))
    return out


def test_simulator_extracts_energy_just_above_the_exact_bound():
    from stabkit.models import Device, Motor
    from stabkit.validation.passivity_checks import WORST_SUBSTEPS, random_motions, worst_case_motions

    dev, lag = Device(J, B_DEV, T), T
    Kp = passive_K_max(B_DEV, 0.0, T, 0, current_lag=lag)
    assert Kp < 0.4 * 2 * B_DEV / T  # the lag costs most of Colgate-Schenkel's 2 b / T
    Ks = [0.95 * Kp, 1.05 * Kp]
    worst = [(op, dur, WORST_SUBSTEPS) for op, dur in worst_case_motions(dev, Ks[1], 0.0, B_DEV, lag)]
    rand = [(op, dur, None) for op, dur in random_motions(dev, 3, seed=1)]
    work = _simulate_work(dev, Motor(tau_max=1e12, current_lag=lag), None, worst + rand, Ks)
    for w, D in work:
        assert w[0] >= -1e-9 * D[0]            # 0.95 K_max: nothing extracted, by any motion
    w, D = work[0]
    assert w[1] < -0.02 * D[1]                 # 1.05 K_max: the worst-case motion extracts energy


def test_passivity_verdicts_use_the_lag_and_the_brake_viscous_drag():
    from stabkit.models import Brake, Device, Motor
    from stabkit.validation.passivity_checks import passivity_verdicts

    dev = Device(J, 0.006, T)
    motor, brake = Motor(tau_max=1.0, current_lag=T), Brake(tau_max=1.0, residual=0.5, viscous=0.004)
    v = passivity_verdicts(dev, 0.0, n_motions=3, motor=motor, brake=brake)
    assert [x.agree for x in v] == [True, True], [x.measured for x in v]
    assert "current loop 1/a = 0.001 s" in v[0].name and "1.1 x" not in v[1].detail
    Kp = passive_K_max(B_DEV, 0.0, T, 0, current_lag=T)  # b + viscous = 0.01
    assert f"{0.9 * Kp:.4g}" in v[0].name


@pytest.mark.parametrize("d, lag, tf", [(0, T, 0.0), (1, 2 * T, 0.0), (0, 0.5 * T, 0.25 * T)])
def test_bruteforce_matches_the_density_at_the_periodic_frequencies(d, lag, tf):
    """Sharper: the periodic form's eigenvalues are Phi(2 pi k / N); its sign change at 0.2 %.

    For a pure spring ``b_min(w)`` is proportional to K, so the largest passive K of the
    N-periodic motions is b / max_k b_min(2 pi k / N; K = 1). (Dropping the intersample
    term S / (4 b) moves it by about 1 % with these lags: this test sees that.)
    """
    from stabkit.analysis.passivity_lag import lag_b_function

    M, N = 12, 200
    w = 2 * np.pi * np.arange(1, N // 2 + 1) / N
    K_N = B_DEV / float(np.max(lag_b_function(np.array([1.0]), np.array([1.0]), T, d, w, lag, tf)))
    jf = round(tf / T * M)
    assert _min_eig(0.998 * K_N, 0.0, d, lag, jf, M, B_DEV, N) > -1e-12
    assert _min_eig(1.002 * K_N, 0.0, d, lag, jf, M, B_DEV, N) < 0


@pytest.mark.parametrize("K, d, lag, tf", [(3.0, 0, T, 0.0), (2.0, 1, 0.5 * T, 0.25 * T)])
def test_bruteforce_B_range_ends(K, d, lag, tf):
    """Both ends of passive_B_range (the upper one above b: the lag filters the damping's Nyquist gain)."""
    M, N = 12, 200
    jf = round(tf / T * M)
    lo, hi = passive_B_range(B_DEV, K, T, d, current_lag=lag, fractional_delay=tf)
    assert lo < 0 < hi
    assert _min_eig(K, 0.99 * hi, d, lag, jf, M, B_DEV, N) > -1e-12
    assert _min_eig(K, 1.01 * hi, d, lag, jf, M, B_DEV, N) < 0
    assert _min_eig(K, 0.99 * lo, d, lag, jf, M, B_DEV, N) > -1e-12
    assert _min_eig(K, 1.01 * lo, d, lag, jf, M, B_DEV, N) < 0
