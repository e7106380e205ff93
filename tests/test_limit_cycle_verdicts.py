"""Limit-cycle verdicts that can fail, and that say when they do not apply.

* ``sustained_oscillation`` tells a saturation-bounded cycle (which
  ``SimResult.stable`` calls stable) from a decaying run and from a
  one-count quantization chatter; amplitude and frequency are checked
  against the tail's own peak-to-peak and an FFT written here;
* the scenario verdict "runs to the end" now fails on that cycle;
* the quantization check releases away from the predicted orbits, so a
  deliberately wrong prediction (injected into the analysis function it
  calls) disagrees;
* "the motor alone is unstable" predicts with the friction threshold
  (Coulomb + the brake's residual) and checks the regime of each release;
* preconditions give not-applicable rows with the numbers, and the Coulomb
  check of a motor that saturates below the friction threshold is a real
  verdict (it used to be a failing "not simulated").
"""
import dataclasses
import math

import numpy as np
import pytest

from stabkit.analysis.coulomb_saturation import coulomb_saturation_cycles
from stabkit.analysis.harmonic_balance import coulomb_saturation_balance
from stabkit.analysis.stability import stability_boundary
from stabkit.models.actuators import Brake, Device, Encoder, Motor
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.simulation.measure import sustained_oscillation
from stabkit.spec import parse_spec
from stabkit.validation import quantization_checks as qc
from stabkit.validation.limit_cycle_checks import coulomb_limit_cycle_verdicts, motor_alone_verdicts
from stabkit.validation.run import _bounded_verdict, run_scenario

from devices import BENCH, ENCODER, MOTOR

Q = ENCODER.resolution
KNOB = Device(J=2e-5, b=2e-4, T=2.5e-4, coulomb=0.002)  # a 4 kHz knob, unlike the bench


def release(device, K, theta0, duration, motor=MOTOR, encoder=None, brake=None):
    return simulate(device, motor, brake, encoder, NoOperator(), SpringDamperWall(K, 0.0), None, duration,
                    batch={"theta0": np.atleast_1d(np.asarray(theta0, float))}, events=False)


def fft_peak_hz(x, T):
    x = np.asarray(x, float) - np.mean(x)
    n = 16 * x.size  # zero-padded: the peak to 1/16 of a bin
    f = np.fft.rfftfreq(n, T)
    return float(f[np.argmax(np.abs(np.fft.rfft(x * np.hanning(x.size), n)))])


# ------------------------------------------------------------------ sustained_oscillation
@pytest.fixture(scope="module")
def saturation_cycle():
    """d = 0, K = 4 x 2b/T = 100 N m/rad released 10 mrad in: bounded by the motor's saturation."""
    return release(BENCH, 4 * 2 * BENCH.b / BENCH.T, 0.01, 2.0, encoder=ENCODER)


def test_saturation_bounded_cycle_is_sustained_though_stable(saturation_cycle):
    r = saturation_cycle
    assert bool(r.stable[0])  # what SimResult.stable says (unchanged)
    th = r.member(0)["theta"]
    s = sustained_oscillation(th, BENCH.T, Q)
    assert s.sustained and s.n_swings > 20
    tail = th[-th.size // 4:]
    assert np.isclose(s.amplitude, np.ptp(tail) / 2, rtol=0.05)  # an oscillation about a fixed point: no trend
    assert s.amplitude > 4 * Q
    assert np.isclose(s.frequency_hz, fft_peak_hz(tail, BENCH.T), rtol=0.03)
    # the motor keeps feeding it: 2 s of the cycle cost over 10 times its kinetic-energy peak
    assert float(r.final_ledger["W_motor"][0]) > 10 * 0.5 * BENCH.J * np.max(r.member(0)["omega"][-th.size // 4:]) ** 2


def test_decaying_run_and_one_count_chatter_are_not_sustained():
    decay = release(BENCH, 10.0, 0.01, 1.0).member(0)["theta"]
    s = sustained_oscillation(decay, BENCH.T)  # relative threshold: 5 % of the 10 mrad release
    assert not s.sustained and s.amplitude < 0.01 * 0.01
    # K a little below K_max, rounding encoder released at one count: the quantization chatter of about one count
    r = release(BENCH, 23.0, Q, 2.0, motor=Motor(1e9), encoder=ENCODER)
    th = r.member(0)["theta"]
    tail = th[-th.size // 4:]
    assert 1.6 * Q < np.ptp(tail) < 3 * Q  # it does keep moving, by about a count either way
    s = sustained_oscillation(th, BENCH.T, Q)
    assert not s.sustained and s.n_swings == 0
    # the same chatter is caught with a half-count band (what "at rest" verdicts use)
    assert sustained_oscillation(th, BENCH.T, Q, counts=0.5).sustained


def test_sustained_synthetic_signals():
    T = 1e-3
    t = np.arange(8000) * T
    ramp = 0.5 * t  # an operator's slow motion is not an oscillation
    assert not sustained_oscillation(ramp + 0.4 * Q * np.sin(2 * np.pi * 30 * t), T, Q).sustained
    s = sustained_oscillation(ramp + 3 * Q * np.sin(2 * np.pi * 30 * t), T, Q)
    assert s.sustained and np.isclose(s.frequency_hz, 30, rtol=0.01) and np.isclose(s.amplitude, 3 * Q, rtol=0.03)  # the line fit takes a little
    # decaying by half over the tail's first half: not sustained although it still swings
    assert not sustained_oscillation(3 * Q * np.exp(-t / 0.3) * np.sin(2 * np.pi * 30 * t) + 1.0, T, Q).sustained
    assert sustained_oscillation(np.r_[t[:-1], np.inf], T, Q).sustained  # a run that blew up is not at rest


def test_scenario_verdict_fails_on_a_saturation_bounded_cycle():
    text = """
[device]
J = 1.0e-4
b = 2.5e-3
T = 2.0e-4
[motor]
tau_max = 0.302
[encoder]
counts_per_rev = 2000
[operators.released]
type = "none"
theta0 = 0.01
[environments.wall]
type = "spring-damper"
K = {K}
B = 0.0
[controllers.motor-only]
type = "motor-only"
[scenarios.wall]
operator = "released"
environment = "wall"
controller = "motor-only"
duration = 1.0
"""
    for K, expect in ((100.0, False), (10.0, True)):
        spec = parse_spec(text.format(K=K))
        sc = spec.scenario("wall")
        res = run_scenario(spec, sc)
        assert bool(np.all(res.stable))  # bounded either way
        v = _bounded_verdict(sc, res, Q)
        assert v.agree is expect, (K, v.measured)
        if not expect:
            assert "sustained oscillation" in v.measured


# ------------------------------------------------------------------ quantization: a wrong prediction disagrees
def _patched(monkeypatch, amp=1.0, freq=1.0):
    real = qc.predict_limit_cycles

    def wrong(*args, **kwargs):
        res = real(*args, **kwargs)
        cycles = tuple(dataclasses.replace(c, amplitude=amp * c.amplitude, omega=freq * c.omega,
                                           frequency_hz=freq * c.frequency_hz) for c in res.cycles)
        return dataclasses.replace(res, cycles=cycles)

    monkeypatch.setattr(qc, "predict_limit_cycles", wrong)


@pytest.fixture(scope="module")
def honest():
    return qc.quantization_limit_cycle_verdicts(BENCH, ENCODER, motor=MOTOR, python_control=False)


def test_quantization_releases_are_away_from_the_orbits(honest):
    assert all(v.agree for v in honest)
    far = [v for v in honest if v.unit == "rad"][-1]  # the largest cycle, reached from far above
    assert "5.59 q" in far.detail and "3.7 counts" in far.detail  # 3 x 1.86 q, at least 2 counts away
    assert "0.316 q" in honest[0].name and honest[0].predicted == "at rest"  # 0.3 x the one-count cycle


def test_quantization_wrong_amplitude_disagrees(monkeypatch):
    # the amplitude (and rest) is the exact orbit search's: scale every orbit it finds by 2
    real = qc.release_orbit

    def wrong(*args, **kwargs):
        return [o if o is None else dataclasses.replace(o, amplitude=2.0 * o.amplitude) for o in real(*args, **kwargs)]

    monkeypatch.setattr(qc, "release_orbit", wrong)
    rows = qc.quantization_limit_cycle_verdicts(BENCH, ENCODER, python_control=False)
    amps = [v for v in rows if v.unit == "rad"]
    assert amps and all(not v.agree for v in amps)
    assert all(v.measured < v.predicted for v in amps)
    assert all(v.agree for v in rows if v.unit == "Hz")  # the describing function's frequencies were right


def test_quantization_wrong_existence_disagrees(monkeypatch):
    # the exact search claims rest where it found a cycle (and a cycle where it found rest): both disagree
    real = qc.release_orbit

    def swapped(sw, theta0, n, **kwargs):
        orbs = real(sw, theta0, n, **kwargs)
        cyc = next(o for o in orbs if o is not None and o.amplitude > 0)
        rest = next(o for o in orbs if o is not None and o.amplitude == 0)
        return [cyc if o.amplitude == 0 else rest for o in orbs]

    monkeypatch.setattr(qc, "release_orbit", swapped)
    rows = qc.quantization_limit_cycle_verdicts(BENCH, ENCODER, python_control=False)
    rest = [v for v in rows if v.predicted == "at rest"]
    assert len(rest) >= 3 and all(not v.agree for v in rest)
    assert all(not v.agree for v in rows if v.unit == "rad")


def test_quantization_wrong_frequency_disagrees(monkeypatch):
    _patched(monkeypatch, freq=1.5)
    rows = qc.quantization_limit_cycle_verdicts(BENCH, ENCODER, motor=MOTOR, python_control=False)
    freqs = [v for v in rows if v.unit == "Hz"]
    assert freqs and all(not v.agree for v in freqs)
    assert all(v.agree for v in rows if v.unit == "rad")  # the amplitudes were right


def test_attractor_follows_the_basins():
    C = lambda a, s: dataclasses.make_dataclass("C", ["amplitude", "stable"])(a, s)  # noqa: E731
    cycles = [C(0.57, False), C(1.05, True), C(1.68, False), C(1.86, True)]
    assert qc.attractor(0.3, cycles) is None
    assert qc.attractor(0.8, cycles).amplitude == 1.05 and qc.attractor(1.5, cycles).amplitude == 1.05
    assert qc.attractor(1.7, cycles).amplitude == 1.86 and qc.attractor(9.0, cycles).amplitude == 1.86


# ------------------------------------------------------------------ the motor alone, with its friction threshold
def test_motor_alone_threshold_counts_the_brake_residual():
    brake = Brake(2.0, residual=0.003)  # commanded 0 by the motor-only controller, it rubs with 0.003 N m
    rows = motor_alone_verdicts(BENCH, MOTOR, 40.0, brake)
    assert [v.status for v in rows] == ["agree"] * 4, [(v.name, v.measured) for v in rows]
    stuck, grows, amp, freq = rows
    thr, stable = coulomb_saturation_cycles(BENCH.J, BENCH.b, BENCH.T, 40.0, coulomb=0.003, tau_max=MOTOR.tau_max)
    assert f"{thr.amplitude:.4g} rad" in stuck.name and stuck.predicted == "no sustained oscillation"
    assert grows.predicted == "sustained oscillation"
    # the stable cycle's amplitude and frequency: harmonic balance continued from that first-harmonic cycle
    hb = coulomb_saturation_balance(BENCH.J, BENCH.b, BENCH.T, 40.0, 0.0, 0, 0.003, MOTOR.tau_max, stable)
    assert np.isclose(amp.predicted, hb.amplitude) and np.isclose(freq.predicted, hb.frequency_hz)
    assert "f_c = coulomb + residual = 0.003" in stuck.detail
    # the same release below the threshold without the residual grows: the residual is what stops it
    a = float(stuck.name.split("released at ")[1].split(" rad")[0])
    r = release(BENCH, 40.0, a, 0.5)
    assert sustained_oscillation(r.member(0)["theta"], BENCH.T).sustained


def test_motor_alone_bench_wall_has_no_threshold():
    rows = motor_alone_verdicts(BENCH, MOTOR, 85.0, Brake(2.0), ENCODER)
    assert rows[0].status == "not_applicable" and "f_c = coulomb + residual = 0" in rows[0].reason
    assert all(v.agree for v in rows[1:]) and len(rows) == 4


def test_motor_alone_preconditions():
    (v,) = motor_alone_verdicts(BENCH, Motor(0.1), 85.0, None, ENCODER)
    assert v.status == "not_applicable"
    assert v.reason == (f"tau_max = 0.1 N m <= K q = 85 x {Q:.4g} = {85 * Q:.4g} N m: the motor saturates within "
                        "one count")
    (v,) = motor_alone_verdicts(BENCH, MOTOR, 20.0)
    assert v.status == "not_applicable" and "K = 20 <= K_max = 25.02" in v.reason
    (v,) = motor_alone_verdicts(BENCH, None, 85.0)
    assert v.status == "not_applicable" and v.reason == "no [motor]"


# ------------------------------------------------------------------ Coulomb: no more "not simulated"
def test_coulomb_check_of_a_motor_saturating_below_the_threshold():
    K = 1.5 * stability_boundary(KNOB.J, KNOB.b, KNOB.T).K_max
    motor = Motor(0.1)
    rows = coulomb_limit_cycle_verdicts(KNOB, K, motor=motor, encoder=Encoder(counts_per_rev=1024))
    assert len(rows) == 1
    (v,) = rows
    assert v.status == "agree" and "not simulated" not in str(v.measured)
    (alone,) = coulomb_saturation_cycles(KNOB.J, KNOB.b, KNOB.T, K, coulomb=KNOB.coulomb)
    assert alone.torque_amplitude > motor.tau_max  # the reason there is no threshold cycle
    assert f"{alone.torque_amplitude:.4g} N m > tau_max = 0.1 N m" in v.detail
    # independent of the verdict: the release sticks (velocity exactly 0 at the end, Karnopp stiction)
    r = release(KNOB, K, 2 * alone.amplitude, 2.0, motor=motor)
    assert float(r.series["omega"][0, -1]) == 0.0
    # a motor strong enough: the threshold cycle exists and the same check measures it
    rows = coulomb_limit_cycle_verdicts(KNOB, K, motor=Motor(10.0))
    assert "threshold" in rows[0].name and math.isfinite(rows[0].predicted)


# ------------------------------------------------------------------ where validate runs them
def test_validate_runs_the_motor_alone_check_where_it_applies(bench_spec):
    from stabkit.validation.applicability import not_applicable_verdicts
    from stabkit.validation.run import validation_tasks

    labels = [label for label, _ in validation_tasks(bench_spec)]
    assert "motor alone K=85" in labels  # the Fig. 9 wall, with its motor-only twin
    rubs = parse_spec("[device]\nJ = 5e-3\nb = 0.05\nT = 1e-3\ndelay = 1\n[motor]\ntau_max = 2.0\n"
                      "[brake]\ntau_max = 5.0\nresidual = 0.01\n")
    K_max = stability_boundary(5e-3, 0.05, 1e-3, delay=1).K_max
    assert f"motor alone K={1.6 * K_max:g}" in [label for label, _ in validation_tasks(rubs)]
    assert "the motor alone is unstable (friction threshold)" not in [v.name for v in not_applicable_verdicts(rubs)]
    plain = parse_spec("[device]\nJ = 5e-3\nb = 0.05\nT = 1e-3\n[motor]\ntau_max = 2.0\n[brake]\ntau_max = 5.0\n")
    assert not any(label.startswith("motor alone") for label, _ in validation_tasks(plain))
    na = {v.name: v.reason for v in not_applicable_verdicts(plain)}
    assert "no brake residual" in na["the motor alone is unstable (friction threshold)"]
