"""Describing-function limit cycles reproduced by simulation (validation item c).

Predictions (harmonic balance) are compared with the batched simulator;
the measurement helper is checked on synthetic signals with known answers,
the combined Coulomb + saturation balance against a numerical Fourier
projection written here, the predicted frequencies against python-control's
phase crossover of the same discrete loop, and python-control's own discrete
describing-function answer is shown to be wrong (sin(wT) taken for w).
"""
import dataclasses
import math
import warnings

import control
import numpy as np
import pytest

from stabkit.analysis.limit_cycles import (predict_limit_cycles, wall_coulomb_loop, wall_quantization_loop,
                                           wall_saturation_loop)
from stabkit.analysis.transfer import wall_tf
from stabkit.errors import InputError
from stabkit.models.actuators import Device
from stabkit.validation.limit_cycle_checks import (coulomb_limit_cycle_verdicts, coulomb_saturation_cycles,
                                                   measure_oscillation, python_control_discrete_cycles,
                                                   quantization_limit_cycle_verdicts,
                                                   saturation_limit_cycle_verdicts)
from stabkit.validation.verdict import Verdict

from devices import BENCH, ENCODER, MOTOR

J, b, T = BENCH.J, BENCH.b, BENCH.T
Q = 2 * np.pi / ENCODER.counts_per_rev
NT = 2**14
TT = (np.arange(NT) + 0.5) * (2 * np.pi / NT)


def phase_crossover(sys):
    """python-control's phase-crossover frequency of a discrete loop (independent of our solver)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it falls back to its 'frd' method near z = 1
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(sys)
    return wpc


def check_rows(rows, n):
    assert len(rows) == n
    for v in rows:
        assert isinstance(v, Verdict)
        d = v.as_dict()
        assert set(d) >= {"name", "predicted", "measured", "tolerance", "agree"}
        assert v.tolerance == "15 % relative"
        assert math.isfinite(v.predicted) and math.isfinite(v.measured)
        assert v.agree, (v.name, v.predicted, v.measured, v.detail)
        assert abs(v.measured - v.predicted) <= 0.15 * abs(v.predicted)


# ------------------------------------------------------------------ measurement
def test_measure_synthetic_sinusoid_with_harmonic():
    dt = 2e-4
    t = np.arange(20000) * dt
    f, A = 77.7, 0.013
    y = 0.3 + A * np.sin(2 * np.pi * f * t + 0.4) + 0.2 * A * np.sin(3 * 2 * np.pi * f * t + 1.0)
    o = measure_oscillation(t, y, fraction=0.5)
    assert o.n_periods >= 70
    assert np.isclose(o.frequency_hz, f, rtol=1e-4)
    assert np.isclose(o.omega, 2 * np.pi * f, rtol=1e-4)
    assert np.isclose(o.amplitude, A, rtol=5e-3)  # fundamental only, not the peak
    ph = np.linspace(0, 2 * np.pi, 200001)
    yy = A * np.sin(ph + 0.4) + 0.2 * A * np.sin(3 * ph + 1.0)
    assert np.isclose(o.peak, np.ptp(yy) / 2, rtol=2e-3) and abs(o.peak - A) > 0.05 * A
    assert np.isclose(o.mean, 0.3, atol=1e-4)
    assert o.period_spread < 1e-2
    assert o.t_start >= t[-1] / 2


def test_measure_square_wave_fundamental_is_4_over_pi():
    dt = 1e-4
    t = np.arange(50000) * dt
    y = np.sign(np.sin(2 * np.pi * 13.3 * t + 0.1))
    o = measure_oscillation(t, y, start=1.0)
    assert np.isclose(o.frequency_hz, 13.3, rtol=1e-3)
    assert np.isclose(o.amplitude, 4 / np.pi, rtol=5e-3)  # Fourier series of a square wave
    assert np.isclose(o.peak, 1.0)


def test_measure_too_short_and_bad_input():
    t = np.arange(100) * 1e-3
    o = measure_oscillation(t, np.sin(2 * np.pi * 3 * t))  # < 2 periods in the last half
    assert math.isnan(o.frequency_hz) and math.isnan(o.amplitude) and o.n_periods == 0
    with pytest.raises(InputError, match="y"):
        measure_oscillation(t, np.ones(99))
    with pytest.raises(InputError, match="fraction"):
        measure_oscillation(t, np.ones(100), fraction=1.5)
    with pytest.raises(InputError, match="t"):
        measure_oscillation(t[::-1], np.ones(100))


# ------------------------------------------------------------------ combined harmonic balance
def test_combined_balance_vs_fourier_projection():
    K, fc, tm = 40.0, 0.003, MOTOR.tau_max
    cycles = coulomb_saturation_cycles(J, b, T, K, coulomb=fc, tau_max=tm)
    assert [c.stable for c in cycles] == [False, True]
    hn, hd = wall_tf(K, 0.0, T, 0)
    for c in cycles:
        w = c.omega
        # theta = A sin t: friction -fc sgn(theta_dot) = -fc sgn(cos t); tau = -N theta
        Nc = -(2 * np.mean(-fc * np.sign(np.cos(TT)) * np.sin(TT)) + 2j * np.mean(-fc * np.sign(np.cos(TT)) * np.cos(TT))) / c.amplitude
        H = complex(np.polyval(hn, np.exp(1j * w * T)) / np.polyval(hd, np.exp(1j * w * T)))
        At = abs(H) * c.amplitude
        Ns = 2 * np.mean(np.clip(At * np.sin(TT), -tm, tm) * np.sin(TT)) / At
        s = 1j * w
        P = 1 / (J * s * s + b * s)
        Zh = (1 - np.exp(-s * T)) / (s * T)
        assert abs(1 + P * (Zh * H * Ns + Nc)) < 2e-3
        assert np.isclose(c.torque_amplitude, At)
    # one nonlinearity: the Coulomb-only cycle is wall_coulomb_loop's
    (c0,) = coulomb_saturation_cycles(J, b, T, K, coulomb=fc)
    (ref,) = predict_limit_cycles(wall_coulomb_loop(J, b, T, K, coulomb=fc)).cycles
    assert np.isclose(c0.amplitude, ref.amplitude, rtol=1e-6) and np.isclose(c0.omega, ref.omega, rtol=1e-6)
    assert not c0.stable and not ref.stable
    # saturation only: P Z_h H (first harmonic of the held torque) ~ G_d H (exact at samples)
    (c1,) = coulomb_saturation_cycles(J, b, T, K, tau_max=tm)
    (ref,) = predict_limit_cycles(wall_saturation_loop(J, b, T, K, tau_max=tm)).cycles
    assert c1.stable and ref.stable
    assert np.isclose(c1.omega, ref.omega, rtol=1e-2)
    assert np.isclose(c1.amplitude, ref.position_amplitude, rtol=2e-2)


def test_python_control_discrete_frequency_is_sin_wT():
    loop = wall_saturation_loop(J, b, T, 40.0, tau_max=MOTOR.tau_max)
    (c,) = predict_limit_cycles(loop).cycles
    assert np.isclose(c.omega, phase_crossover(loop.system), rtol=1e-6)
    w = np.geomspace(1e-2, np.pi / T * 0.999, 1500)
    pc = python_control_discrete_cycles(loop.system, control.saturation_nonlinearity(MOTOR.tau_max),
                                        np.geomspace(0.31, 30, 150), w, refine=False)
    assert len(pc) == 1
    a_pc, w_pc = pc[0]
    assert np.isclose(a_pc, c.amplitude, rtol=1e-2)  # its amplitude is right...
    assert np.isclose(w_pc, np.sin(c.omega * T), rtol=1e-2)  # ...its frequency is sin(wT)
    assert w_pc < 1e-3 * c.omega


# ------------------------------------------------------------------ the validation cases
@pytest.fixture(scope="module")
def bench_saturation():
    return saturation_limit_cycle_verdicts(BENCH, 40.0, MOTOR)


@pytest.fixture(scope="module")
def bench_quantization():
    return quantization_limit_cycle_verdicts(BENCH, ENCODER, motor=MOTOR)


@pytest.fixture(scope="module")
def bench_coulomb():
    return coulomb_limit_cycle_verdicts(BENCH, 40.0, 0.003, MOTOR)


def test_bench_saturation_cycle(bench_saturation):
    check_rows(bench_saturation, 3)
    torque, pos, freq = bench_saturation
    assert torque.unit == "N m" and pos.unit == "rad" and freq.unit == "Hz"
    loop = wall_saturation_loop(J, b, T, 40.0, tau_max=MOTOR.tau_max)
    # the DF's cycle sits on the phase crossover (a real N); the rows predict its harmonic-balance
    # refinement, which must be the closer of the two to the simulation
    df = [c for c in predict_limit_cycles(loop).cycles if c.stable][0]
    assert np.isclose(df.omega, phase_crossover(loop.system), rtol=1e-6)
    assert f"{df.frequency_hz:.4g} Hz" in freq.detail and "harmonic balance" in freq.detail
    for row, first in ((freq, df.frequency_hz), (pos, df.position_amplitude), (torque, df.amplitude)):
        assert abs(row.measured - row.predicted) < 0.5 * abs(row.measured - first), (row.name, row.predicted, first)
    # saturated: commanded amplitude above tau_max
    assert torque.predicted > MOTOR.tau_max and torque.measured > MOTOR.tau_max
    assert "python-control" in freq.detail and "refine=False" in freq.detail


def test_bench_quantization_cycles(bench_quantization):
    rest = [v for v in bench_quantization if v.unit == ""]
    cycles = [v for v in bench_quantization if v.unit]
    check_rows(cycles, 4)  # two stable cycles (about 1 and 2 counts), amplitude + frequency
    # released at 0.3 x the first cycle, below the smallest unstable cycle: predicted and measured at rest
    assert len(rest) == 1 and rest[0].predicted == "at rest" and rest[0].agree
    amps = [v for v in bench_quantization if v.unit == "rad"]
    freqs = [v for v in bench_quantization if v.unit == "Hz"]
    assert 0.9 * Q < amps[0].predicted < 1.2 * Q and 1.6 * Q < amps[1].predicted < 2.2 * Q
    assert amps[1].measured > 1.5 * amps[0].measured  # the two releases settle on different cycles
    loop = wall_quantization_loop(J, b, T, 24.0)
    for v in freqs:
        assert np.isclose(2 * np.pi * v.predicted, phase_crossover(loop.system), rtol=1e-6)
        # python-control's discrete answer, quoted in the detail, is sin(wT), not w
        assert f"{np.sin(2 * np.pi * v.predicted * T):.6g}" in v.detail


def test_bench_coulomb_threshold_and_stable_cycle(bench_coulomb):
    check_rows(bench_coulomb, 4)
    thr, f_thr, amp_s, f_s = bench_coulomb
    assert "threshold" in thr.name and thr.predicted < amp_s.predicted
    (ref,) = predict_limit_cycles(wall_coulomb_loop(J, b, T, 40.0, coulomb=0.003)).cycles
    assert np.isclose(thr.predicted, ref.amplitude, rtol=1e-6)  # unsaturated there
    assert f_thr.predicted > f_s.predicted  # friction's phase lead raises the threshold cycle's frequency


def test_desktop_spec_coulomb_saturation_encoder(desktop_spec):
    """The spec's own Coulomb friction, motor saturation and linear encoder, delay 1 at 1 kHz."""
    rows = coulomb_limit_cycle_verdicts(desktop_spec.device, motor=desktop_spec.motor, encoder=desktop_spec.encoder)
    check_rows(rows, 4)
    assert "d=1" in rows[0].name and "f_c=0.02" in rows[0].name


def test_desktop_spec_quantization(desktop_spec):
    dev = dataclasses.replace(desktop_spec.device, coulomb=0.0)
    rows = quantization_limit_cycle_verdicts(dev, desktop_spec.encoder, motor=desktop_spec.motor, max_cycles=1)
    cycles = [v for v in rows if v.unit]
    check_rows(cycles, len(cycles))
    # the describing function's one-count cycle names the basin; the amplitude is the exact orbit reached
    assert "cycle A = 1.05 q" in cycles[0].name and 1.0 < cycles[0].predicted / 1e-5 < 1.5


# ------------------------------------------------------------------ preconditions / bad input
def test_no_cycle_is_not_applicable_with_the_numbers():
    # a linearly stable wall: neither the saturation nor the Coulomb check has a cycle to verify
    (v,) = saturation_limit_cycle_verdicts(BENCH, 10.0, MOTOR)
    assert v.status == "not_applicable" and "no limit cycle is predicted" in v.reason and "K_max = 25.02" in v.reason
    (v,) = coulomb_limit_cycle_verdicts(BENCH, 10.0, 0.003)
    assert v.status == "not_applicable" and "K = 10 <= K_max = 25.02" in v.reason
    # gain margin 2 > 4/pi: the quantizer DF never reaches it
    (v,) = quantization_limit_cycle_verdicts(BENCH, ENCODER, K=12.5)
    assert v.status == "not_applicable" and "K_max/K = 25.02/12.5 = 2" in v.reason
    # with Coulomb friction the frictionless checks do not apply; without it the Coulomb check does not
    for v in (saturation_limit_cycle_verdicts(Device(J, b, T, coulomb=0.01), 40.0)[0],
              quantization_limit_cycle_verdicts(Device(J, b, T, coulomb=0.01), ENCODER)[0]):
        assert v.status == "not_applicable" and "f_c = 0.01 N m" in v.reason
    (v,) = coulomb_limit_cycle_verdicts(BENCH, 40.0)
    assert v.status == "not_applicable" and "f_c = 0" in v.reason


def test_input_errors():
    with pytest.raises(InputError, match="encoder"):
        quantization_limit_cycle_verdicts(BENCH, None)
    with pytest.raises(InputError, match="span"):
        coulomb_limit_cycle_verdicts(BENCH, 40.0, 0.003, span=(2.0, 1.0))
    with pytest.raises(InputError, match="device"):
        coulomb_limit_cycle_verdicts("bench", 40.0, 0.003)


def test_bench_saturation_rows_fail_on_a_wrong_balance(monkeypatch):
    """The rows compare the balance's numbers: a balance 20 % off in amplitude and frequency disagrees."""
    import dataclasses as dc

    import stabkit.validation.limit_cycle_checks as lcc

    real = lcc.saturation_balance

    def off(loop, start, harmonics):
        hb = real(loop, start, harmonics)
        return dc.replace(hb, amplitude=1.2 * hb.amplitude, input_amplitude=1.2 * hb.input_amplitude,
                          frequency_hz=1.2 * hb.frequency_hz, omega=1.2 * hb.omega)

    monkeypatch.setattr(lcc, "saturation_balance", off)
    rows = saturation_limit_cycle_verdicts(BENCH, 40.0, MOTOR)
    assert [r.agree for r in rows] == [False, False, False], [(r.predicted, r.measured) for r in rows]


def test_coulomb_saturation_cycle_rows_follow_the_balance(monkeypatch, bench_coulomb):
    """The stable Coulomb + saturation cycle is predicted by the balance: closer to the simulation than the
    first harmonic alone, and a balance 20 % off fails both rows."""
    import dataclasses as dc

    import stabkit.validation.limit_cycle_checks as lcc
    from stabkit.analysis.coulomb_saturation import coulomb_saturation_cycles

    rows = {r.name.split(": ")[-1]: r for r in bench_coulomb if r.name.startswith("Coulomb + saturation stable")}
    assert set(rows) == {"position amplitude", "frequency"}
    (df,) = [c for c in coulomb_saturation_cycles(J, b, T, 40.0, 0.0, 0, 0.003, MOTOR.tau_max) if c.stable]
    for key, first in (("position amplitude", df.amplitude), ("frequency", df.frequency_hz)):
        r = rows[key]
        assert r.agree and abs(r.measured - r.predicted) <= abs(r.measured - first), (key, r.predicted, first)
        assert "harmonic balance" in r.detail
    real = lcc.coulomb_saturation_balance

    def off(*args, **kwargs):
        hb = real(*args, **kwargs)
        return dc.replace(hb, amplitude=1.2 * hb.amplitude, frequency_hz=1.2 * hb.frequency_hz, omega=1.2 * hb.omega)

    monkeypatch.setattr(lcc, "coulomb_saturation_balance", off)
    wrong = [r for r in coulomb_limit_cycle_verdicts(BENCH, 40.0, 0.003, MOTOR)
             if r.name.startswith("Coulomb + saturation stable")]
    assert [r.agree for r in wrong] == [False, False], [(r.predicted, r.measured) for r in wrong]
