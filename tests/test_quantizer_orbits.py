"""The exact quantization-cycle search against computations that do not use it.

* :func:`release_orbit` on devices unlike the bench (a 4 kHz knob, d = 0; a
  10 kHz voice coil with d = 2 and a current loop; a 2 kHz axis with half a
  sample of fractional delay) against :func:`stabkit.simulation.simulate`
  with the rounding encoder: the simulated tail repeats with the orbit's
  period and equals its theta up to a constant inside the orbit's offset
  interval, and the encoder readings are its counts;
* :func:`periodic_orbit` against python-control: the same periodic reading
  driven through ``c2d(1/(J s^2 + b s))`` with the delay, from rest, for many
  periods; an inconsistent reading (one count changed) is refused;
* :func:`symmetric_orbits` against brute force: every antisymmetric reading
  of a short period checked with an FFT of python-control's transfer function;
* the verdict: a perturbed exact amplitude disagrees on a spec device.
"""
import dataclasses
import itertools
import math

import control
import numpy as np
import pytest

from stabkit.analysis.quantizer_orbits import periodic_orbit, release_orbit, sampled_wall, symmetric_orbits
from stabkit.analysis.stability import stability_boundary
from stabkit.errors import InputError
from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.models.plant import LinearPlant
from stabkit.simulation import simulate

KNOB = (Device(J=2.1e-5, b=2.0e-4, T=2.5e-4), Motor(tau_max=0.1), Encoder(counts_per_rev=1024))
VOICE = (Device(J=0.08, b=2.0, T=1.0e-4, delay=2), Motor(tau_max=10.0, current_lag=1.0e-4), Encoder(quantum=1.0e-6))
FRAC = (Device(J=1.0e-3, b=0.02, T=5.0e-4, fractional_delay=2.5e-4), Motor(tau_max=0.5, current_lag=5.0e-5),
        Encoder(counts_per_rev=2000))


def _wall(dev, motor, enc, frac=0.94):
    K = frac * stability_boundary(dev.J, dev.b, dev.T, delay=dev.delay, current_lag=motor.current_lag,
                                  fractional_delay=dev.fractional_delay).K_max
    return K, sampled_wall(LinearPlant.of(dev, motor), K, 0.0, enc.resolution, motor.tau_max)


@pytest.mark.parametrize("hw, seconds, releases", [(KNOB, 8.0, (1.3, 2.0, 3.0)), (VOICE, 4.0, (0.8, 1.6, 4.0)),
                                                   (FRAC, 5.0, (1.3, 2.0, 3.0))], ids=["knob", "voicecoil", "frac"])
def test_release_orbit_is_what_the_simulator_ends_on(hw, seconds, releases):
    dev, motor, enc = hw
    q = enc.resolution
    K, sw = _wall(dev, motor, enc)
    th0 = np.array(releases) * q
    r = simulate(dev, motor, None, enc, NoOperator(), SpringDamperWall(K, 0.0), None, seconds,
                 batch={"theta0": th0}, quantizer="round", events=False)
    orbs = release_orbit(sw, th0, r.t.size)
    cycles = 0
    for i, o in enumerate(orbs):
        assert o is not None, f"release {releases[i]} q: no periodic reading"
        th = r.member(i)["theta"]
        N = o.period_samples
        tail = th[-N:]
        assert np.max(np.abs(th[-2 * N:-N] - tail)) < 1e-6 * q  # the simulated tail repeats with N
        # the same orbit up to a rotation and a constant inside its offset interval
        c = np.floor(tail / q + 0.5).astype(int)
        shifts = [s for s in range(N) if np.array_equal(np.roll(o.counts, s), c)]
        assert shifts, "the simulator's readings are not the orbit's counts"
        diff = tail - np.roll(o.theta, shifts[0])
        assert np.ptp(diff) < 1e-6 * q
        mid = 0.5 * (o.offset_low + o.offset_high)
        assert o.offset_low - 1e-9 * q <= mid + diff.mean() <= o.offset_high + 1e-9 * q
        cycles += o.amplitude > 0
        if o.amplitude > 0:  # the first harmonic over whole periods, computed here
            k = o.n_oscillations
            x = tail - tail.mean()
            amp = 2 * abs(np.sum(x * np.exp(-2j * np.pi * k * np.arange(N) / N))) / N
            assert math.isclose(amp, o.amplitude, rel_tol=1e-6)
    assert cycles >= 2  # the releases above one count end on cycles, not at rest


def _pc_plant(dev):
    """theta/u of the ideal ZOH device with its delay, by python-control (no current loop)."""
    G = control.c2d(control.tf([1.0], [dev.J, dev.b, 0.0]), dev.T, "zoh")
    return G * control.tf([1.0], [1.0] + [0.0] * dev.delay, dev.T) if dev.delay else G


def test_periodic_orbit_against_python_control():
    dev, _, enc = KNOB
    q = enc.resolution
    K, sw = _wall(dev, Motor(tau_max=1e9), enc)
    sym = symmetric_orbits(sw, range(84, 100), 4.0, n_amplitudes=40)
    assert len(sym) >= 5
    G = _pc_plant(dev)
    for o in sym[:: max(1, len(sym) // 5)]:
        u = -K * q * np.asarray(o.counts, float)
        reps = 200  # the velocity mode J/b = 0.1 s decays over 200 periods of ~23 ms
        t = np.arange(reps * o.period_samples) * dev.T
        y = control.forced_response(G, t, np.tile(u, reps)).outputs
        last = y[-o.period_samples:]
        assert np.max(np.abs((last - last.mean()) - (o.theta - o.theta.mean()))) < 1e-6 * q
        assert np.max(np.abs(y[-2 * o.period_samples:-o.period_samples] - last)) < 1e-6 * q  # periodic, no drift
        bad = list(o.counts)
        bad[int(np.argmax(np.abs(bad)))] += 1  # one count more at the peak: no offset makes it consistent
        assert periodic_orbit(sw, bad) is None
    assert periodic_orbit(sw, [1, 1, 0, 0]) is None  # a net torque: theta drifts


def _brute_symmetric(sw, G_pc, N, top):
    """Every antisymmetric reading of period N with counts in [-top, top], consistent at theta0 = 0."""
    half = np.array(list(itertools.product(range(-top, top + 1), repeat=N // 2)), float)
    C = np.hstack([half, -half])
    z = np.exp(2j * np.pi * np.arange(N) / N)
    num, den = (np.asarray(v, float).ravel() for v in control.tfdata(G_pc)[:2])
    Gz = np.polyval(num, z[1:]) / np.polyval(den, z[1:])
    U = np.fft.fft(-sw.K * sw.q * C, axis=1)
    U[:, 1:] *= Gz
    U[:, 0] = 0.0
    th = np.fft.ifft(U, axis=1).real
    ok = np.all(np.floor(th / sw.q + 0.5) == C, axis=1) & np.any(C != 0, axis=1)
    return {min(tuple(np.roll(row.astype(int), -s)) for s in range(N)) for row in C[ok]}


def test_symmetric_orbits_against_brute_force():
    # a fast, damped axis with two samples of delay: cycles of 10-14 samples
    dev = Device(J=1.0e-3, b=1.0, T=1.0e-3, delay=2)
    enc = Encoder(quantum=1.0e-3)
    K, sw = _wall(dev, Motor(tau_max=1e9), enc, frac=0.97)
    G = _pc_plant(dev)
    total = 0
    for N in (10, 12, 14):
        brute = _brute_symmetric(sw, G, N, 2)
        found = {o.counts for o in symmetric_orbits(sw, [N], 2.4) if max(map(abs, o.counts)) <= 2}
        found = {min(tuple(np.roll(c, -s)) for s in range(N)) for c in found}
        assert found == brute, N
        total += len(brute)
    assert total >= 2


def test_wrong_exact_amplitude_disagrees_on_the_voice_coil(monkeypatch):
    from stabkit.validation import quantization_checks as qc

    dev, motor, enc = VOICE
    honest = qc.quantization_limit_cycle_verdicts(dev, enc, motor=motor, python_control=False)
    assert all(v.agree for v in honest) and any(v.unit == "rad" for v in honest)
    real = qc.release_orbit

    def wrong(*args, **kwargs):
        return [o if o is None else dataclasses.replace(o, amplitude=1.2 * o.amplitude) for o in real(*args, **kwargs)]

    monkeypatch.setattr(qc, "release_orbit", wrong)
    rows = qc.quantization_limit_cycle_verdicts(dev, enc, motor=motor, python_control=False)
    amps = [v for v in rows if v.unit == "rad"]
    assert amps and not any(v.agree for v in amps)


def test_bad_input():
    dev, motor, enc = KNOB
    with pytest.raises(InputError, match="plant"):
        sampled_wall(LinearPlant.of(dev, motor, k=1.0), 1.0, 0.0, enc.resolution)
    with pytest.raises(InputError, match="counts"):
        periodic_orbit(_wall(dev, motor, enc)[1], [])
