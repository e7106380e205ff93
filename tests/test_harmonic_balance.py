"""Multi-harmonic balance (stabkit.analysis.harmonic_balance) against independent computations.

The brute-force limit cycles below come from a plain numpy loop written here (exact
matrix-exponential steps of the device with its current loop, the saturated command
held one sample after ``delay`` samples, Coulomb friction sub-stepped), not from
stabkit's simulator, and are measured here too (zero crossings, first harmonic over
whole periods).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from stabkit.analysis.coulomb_saturation import coulomb_saturation_cycles
from stabkit.analysis.describing import coulomb_df, quantizer_df, saturation_df
from stabkit.analysis.harmonic_balance import coulomb_saturation_balance, saturation_balance, series_harmonics
from stabkit.analysis.limit_cycles import predict_limit_cycles, wall_saturation_loop
from stabkit.errors import InputError
from stabkit.models.actuators import Brake, Device, Encoder, Motor
from stabkit.validation import motor_alone_checks
from stabkit.validation.motor_alone_checks import motor_alone_verdicts

# analyses/voicecoil10k.toml: 10 kHz, delay 2, a 100 us current loop, b = 2 + 1 (the brake's viscous drag)
VOICECOIL = dict(J=0.08, b=3.0, T=1e-4, K=5e4, delay=2, tau_max=10.0, lag=1e-4)


def brute_cycle(J, b, T, K, delay, tau_max, lag=0.0, fc=0.0, theta0=1e-3, n=30000, sub=1):
    """First-harmonic amplitude and frequency of theta on the last quarter of a release at rest."""
    if lag:
        A = np.array([[0, 1, 0], [0, -b / J, 1 / J], [0, 0, -1 / lag]])
        Bu, Bf = np.array([0, 0, 1 / lag]), np.array([0, 1 / J, 0])
    else:
        A = np.array([[0, 1], [0, -b / J]])
        Bu, Bf = np.array([0, 1 / J]), np.array([0, 1 / J])
    m = A.shape[0]
    M = np.zeros((m + 2, m + 2))
    M[:m, :m], M[:m, m], M[:m, m + 1] = A, Bu, Bf
    E = scipy.linalg.expm(M * T / sub)
    Phi, Gu, Gf = E[:m, :m], E[:m, m], E[:m, m + 1]
    x = np.zeros(m)
    x[0] = theta0
    line = [0.0] * delay
    th = np.empty(n)
    for k in range(n):
        th[k] = x[0]
        line.append(min(max(-K * x[0], -tau_max), tau_max))
        u = line.pop(0)
        for _ in range(sub):
            f = -fc * np.sign(x[1])
            x = Phi @ x + Gu * u + Gf * f
    y = th[3 * n // 4:] - th[3 * n // 4:].mean()
    t = np.arange(y.size) * T
    i = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    tc = t[i] - y[i] * T / (y[i + 1] - y[i])
    P = (tc[-1] - tc[0]) / (tc.size - 1)
    sel = (t >= tc[0]) & (t < tc[-1])
    ys = y[sel] - y[sel].mean()
    return 2 * abs(np.sum(ys * np.exp(-2j * math.pi / P * t[sel]))) / ys.size, 1 / P


# ------------------------------------------------------------------ the nonlinearities' harmonics
@pytest.mark.parametrize("kind", ["saturation", "sign", "round"])
def test_series_harmonics_match_a_dense_quadrature(kind):
    ks = np.array([1, 3, 5, 7])
    X = np.array([2.0, 0.4 - 0.3j, 0.1j, -0.05])
    phi = np.linspace(0, 2 * math.pi, 2 ** 20, endpoint=False)
    x = np.imag(np.exp(1j * np.outer(phi, ks)) @ X)
    h = {"saturation": 1.0, "sign": 0.7, "round": 0.3}[kind]
    y = {"saturation": np.clip(x, -h, h), "sign": h * np.sign(x), "round": h * np.floor(x / h + 0.5)}[kind]
    dense = 1j / math.pi * (np.exp(-1j * np.outer(ks, phi)) @ y) * (2 * math.pi / phi.size)
    got = series_harmonics(X, ks, kind, h)
    assert np.allclose(got, dense, atol=2e-5)


def test_one_harmonic_is_the_describing_function():
    for A in (0.7, 1.3, 40.0):
        X = A * np.exp(0.4j)
        assert np.isclose(series_harmonics([X], [1], "saturation", 1.0)[0], np.ravel(saturation_df(A, 1.0))[0] * X, rtol=1e-12)
        # Coulomb friction tau_f = -N theta on the position A: the sign of the velocity j w A
        assert np.isclose(-series_harmonics([1j * A], [1], "sign", 0.2)[0], -np.ravel(coulomb_df(A, 0.2))[0] * A, rtol=1e-12)
        assert np.isclose(series_harmonics([X], [1], "round", 0.3)[0], np.ravel(quantizer_df(A, 0.3))[0] * X, rtol=1e-12)
    with pytest.raises(InputError):
        series_harmonics([1.0, 0.1], [1, 2], "saturation")


# ------------------------------------------------------------------ one harmonic: the DF solutions
def test_one_harmonic_reproduces_the_df_cycles():
    v = VOICECOIL
    loop = wall_saturation_loop(v["J"], v["b"], v["T"], v["K"], 0.0, v["delay"], v["tau_max"], current_lag=v["lag"])
    (c,) = [c for c in predict_limit_cycles(loop).cycles if c.stable]
    h = saturation_balance(loop, c, (1,))
    assert np.isclose(h.omega, c.omega, rtol=1e-9) and np.isclose(h.input_amplitude, c.amplitude, rtol=1e-9)
    assert np.isclose(h.amplitude, c.position_amplitude, rtol=1e-9)
    (s,) = [c for c in coulomb_saturation_cycles(v["J"], v["b"], v["T"], v["K"], 0.0, v["delay"], 0.4,
                                                 v["tau_max"], current_lag=v["lag"]) if c.stable]
    h = coulomb_saturation_balance(v["J"], v["b"], v["T"], v["K"], 0.0, v["delay"], 0.4, v["tau_max"], s, (1,),
                                   current_lag=v["lag"])
    assert np.isclose(h.amplitude, s.amplitude, rtol=1e-9) and np.isclose(h.omega, s.omega, rtol=1e-9)
    assert np.isclose(h.input_amplitude, s.torque_amplitude, rtol=1e-9)


# ------------------------------------------------------------------ against brute force
LOOPS = {  # (J, b, T, K, delay, tau_max, current_lag)
    "voicecoil10k, no friction": (0.08, 3.0, 1e-4, 5e4, 2, 10.0, 1e-4),
    "voicecoil10k at 20000 N/m": (0.08, 3.0, 1e-4, 2e4, 2, 10.0, 1e-4),
    "the bench at 85 N m/rad, no delay": (1e-4, 2.5e-3, 2e-4, 85.0, 0, 0.302, 0.0),
}


@pytest.mark.parametrize("name", list(LOOPS))
def test_sampled_saturation_cycle_against_brute_force(name):
    J, b, T, K, d, tm, lag = LOOPS[name]
    loop = wall_saturation_loop(J, b, T, K, 0.0, d, tm, current_lag=lag)
    (c,) = [c for c in predict_limit_cycles(loop).cycles if c.stable]
    h = saturation_balance(loop, c)
    n = int(300 / (c.frequency_hz * T))
    a, f = brute_cycle(J, b, T, K, d, tm, lag, 0.0, 0.3 * c.position_amplitude, n)
    assert abs(h.amplitude / a - 1) < 0.03 and abs(h.frequency_hz / f - 1) < 0.015
    assert abs(h.amplitude / a - 1) < 0.5 * abs(c.position_amplitude / a - 1)  # the refinement is one
    if name == "voicecoil10k, no friction":
        assert c.position_amplitude / a - 1 < -0.10  # where the first harmonic alone is poor


def test_coulomb_saturation_cycle_against_brute_force():
    v = VOICECOIL
    args = (v["J"], v["b"], v["T"], v["K"], 0.0, v["delay"], 0.4, v["tau_max"])
    (s,) = [c for c in coulomb_saturation_cycles(*args, current_lag=v["lag"]) if c.stable]
    h = coulomb_saturation_balance(*args, s, current_lag=v["lag"])
    a, f = brute_cycle(v["J"], v["b"], v["T"], v["K"], v["delay"], v["tau_max"], v["lag"], 0.4, 3e-4, 20000, sub=20)
    assert s.amplitude / a - 1 < -0.12  # the DF: 16 % small
    assert abs(h.amplitude / a - 1) < 0.02 and abs(h.frequency_hz / f - 1) < 0.01
    more = coulomb_saturation_balance(*args, s, tuple(range(1, 16, 2)), current_lag=v["lag"])
    assert abs(more.amplitude / a - 1) < abs(h.amplitude / a - 1)  # converging with the harmonics


# ------------------------------------------------------------------ the motor-alone verdict
VC_DEVICE = Device(J=0.08, b=2.0, T=1e-4, delay=2)
VC_MOTOR = Motor(tau_max=10.0, current_lag=1e-4)
VC_BRAKE = Brake(tau_max=40.0, residual=0.4, viscous=1.0)
VC_ENCODER = Encoder(quantum=1e-6)


def _amplitude_row(rows):
    (amp,) = [v for v in rows if v.name.endswith(": amplitude")]
    return amp


def test_voicecoil_motor_alone_amplitude_agrees_by_harmonic_balance():
    amp = _amplitude_row(motor_alone_verdicts(VC_DEVICE, VC_MOTOR, 5e4, VC_BRAKE, VC_ENCODER))
    assert amp.agree and "harmonic balance of the odd harmonics 1, 3, 5, 7" in amp.detail
    a, _ = brute_cycle(0.08, 3.0, 1e-4, 5e4, 2, 10.0, 1e-4, 0.4, 3e-4, 20000, sub=20)
    assert abs(amp.measured / a - 1) < 0.01  # the verdict measures the cycle the brute force finds


def test_a_wrong_prediction_fails_the_motor_alone_verdict(monkeypatch):
    real = motor_alone_checks.coulomb_saturation_balance

    def weak(J, b, T, K, B, delay, coulomb, tau_max, *a, **kw):
        return real(J, b, T, K, B, delay, coulomb, 0.7 * tau_max, *a, **kw)

    monkeypatch.setattr(motor_alone_checks, "coulomb_saturation_balance", weak)
    amp = _amplitude_row(motor_alone_verdicts(VC_DEVICE, VC_MOTOR, 5e4, VC_BRAKE, VC_ENCODER))
    assert "harmonic balance of the odd" in amp.detail and "did not converge" not in amp.detail
    assert not amp.agree


def test_a_stage_that_fails_gives_no_balance(monkeypatch):
    """A continuation stage whose solver returns a non-finite point ends the balance with None (it raised,
    the solution having fewer phasors than the harmonics asked for)."""
    import stabkit.analysis.harmonic_balance as hb

    v = VOICECOIL
    loop = wall_saturation_loop(v["J"], v["b"], v["T"], v["K"], 0.0, v["delay"], v["tau_max"], current_lag=v["lag"])
    (c,) = [c for c in predict_limit_cycles(loop).cycles if c.stable]
    real = hb.optimize.root

    def fails_past_one(F, x0, **kw):
        sol = real(F, x0, **kw)
        if x0.size > 2:
            sol.x = np.full(x0.size, np.nan)
        return sol

    monkeypatch.setattr(hb.optimize, "root", fails_past_one)
    assert saturation_balance(loop, c, (1, 3, 5)) is None
    monkeypatch.undo()
    assert saturation_balance(loop, c, (1, 3, 5)) is not None
