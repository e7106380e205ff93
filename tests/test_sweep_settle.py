"""The released wall's transient time (stabkit/sweep/rest.py): what a run of finite length measures.

Independent references: python-control's closed-loop poles for the
dominant pole's rate; the Coulomb + saturation harmonic balance
(:func:`stabkit.analysis.coulomb_saturation.coulomb_saturation_cycles`, a
root of the continuous-time first-harmonic balance) for the friction
threshold; simulated releases for the settle time (the first instant from
which the rest of the run stays within the chatter threshold, the tail test
of ``measure_released``); the desktop grid simulated at 2 s.
"""
from __future__ import annotations

import control
import numpy as np
import pytest

from stabkit.analysis.coulomb_saturation import coulomb_saturation_cycles
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.spec import load_spec
from stabkit.sweep import rest, run_sweep, wall_loop
from stabkit.sweep.scenario import get_scenario

from devices import ROOT

DESKTOP = load_spec(ROOT / "analyses" / "desktop1khz.toml")
DV = DESKTOP.device
K_BAND = 472.4  # linearly unstable, friction holds small amplitudes (the band of slow releases)


def _threshold(B: float) -> float:
    """The unstable Coulomb cycle (the friction threshold) of the harmonic balance."""
    cyc = coulomb_saturation_cycles(DV.J, DV.b, DV.T, K_BAND, B, DV.delay, DV.coulomb, DESKTOP.motor.tau_max)
    return min(c.amplitude for c in cyc)


def test_dominant_pole_is_python_controls():
    K = np.array([10.0, 300.0, 472.4, 900.0, 1500.0])
    B = np.array([0.0, 0.1, 0.0, 0.3, 0.05])
    sig, wd = wall_loop.closed_loop_poles(DV.J, DV.b, DV.T, DV.delay, K, B)
    G = control.c2d(control.tf([1.0], [DV.J, DV.b, 0.0]), DV.T, "zoh")
    for k, bb, s, w in zip(K, B, sig, wd):
        H = control.tf([k + bb / DV.T, -bb / DV.T], [1.0, 0.0, 0.0], DV.T)  # one sample of delay
        p = control.poles(control.feedback(G, H))
        z = p[np.argmax(np.abs(p))]
        assert s == pytest.approx(np.log(abs(z)) / DV.T, rel=1e-6, abs=1e-6)
        assert w == pytest.approx(abs(np.angle(z)) / DV.T, rel=1e-6)


@pytest.mark.parametrize("B", [0.0, 0.05, 0.1, 0.15])
def test_classic_coulomb_threshold_is_the_harmonic_balance(B):
    """A* = 2 f_c / (pi J w_d sigma_lin) against the Coulomb + saturation balance's unstable cycle (< 2 %).

    The same threshold is where the sweep's walk turns (friction_margins against N(A)).
    """
    K, Bv = np.array([K_BAND]), np.array([B])
    gc, Habs, om = wall_loop.gain_margins(DV.J, DV.b, DV.T, DV.delay, K, Bv)
    sig, s, c = rest.decay_rates(DV.J, DV.b, DV.T, DV.delay, K, Bv, gc, DV.coulomb)
    star = _threshold(B)
    assert c[0] / sig[0] == pytest.approx(star, rel=0.02)
    A = np.geomspace(0.2 * star, 3 * star, 4000)
    grow = rest._equivalent_gain(A, DESKTOP.encoder.resolution, np.array([DESKTOP.motor.tau_max]), Habs)[0] > (
        rest.friction_margins(DV.J, DV.b, DV.T, DV.delay, K, Bv, om, DV.coulomb, A)[0])
    assert A[np.argmax(grow)] == pytest.approx(star, rel=0.02)


def _simulated_settle(B: np.ndarray, A0: np.ndarray, duration: float) -> np.ndarray:
    """First instant from which theta's peak-to-peak until the end is within the chatter threshold."""
    r = simulate(DV, DESKTOP.motor, None, DESKTOP.encoder, NoOperator(theta0=0.0),
                 SpringDamperWall(K=K_BAND, B=0.0, theta_w=0.0), MotorOnly(), duration,
                 batch={"B": B, "theta0": A0}, events=False)
    th = r.series["theta"].reshape(B.size, -1)
    hi = np.maximum.accumulate(th[:, ::-1], axis=1)[:, ::-1]
    lo = np.minimum.accumulate(th[:, ::-1], axis=1)[:, ::-1]
    thr = rest.chatter_threshold(DESKTOP.encoder.resolution, A0)
    out = np.zeros(B.size)
    for i in range(B.size):
        above = np.flatnonzero(hi[i] - lo[i] > thr[i])
        out[i] = (above[-1] + 1) * DV.T if above.size else 0.0
    return out


#: 25 %: the flow follows the envelope, the run settles on a half period's swing (46 ms of the 1.5-5.6 s) and
#: sticks anywhere within f_c / K of the wall; the first-harmonic threshold is ~10 % off the simulated one
#: near the cycle (the brief's 6 s releases), which moves the 0.95 releases' times by far less than that
_REL = 0.25


def _predicted_settle(B: np.ndarray, A0: np.ndarray, duration: float) -> np.ndarray:
    p = get_scenario(DESKTOP, "virtual-wall").predict({"K": np.full(B.size, K_BAND), "B": B, "theta0": A0},
                                                      duration=duration)
    return np.asarray(p["predicted_settle_time"])


@pytest.fixture(scope="module")
def releases():
    B = np.array([0.0, 0.0, 0.1, 0.1])
    A0 = np.array([0.8, 0.95, 0.8, 0.95]) * np.array([_threshold(b) for b in B])
    return B, A0, _simulated_settle(B, A0, 10.0)


def test_settle_time_is_the_simulated_one(releases):
    """Releases at 0.8 and 0.95 of the friction threshold (K = 472.4, B = 0 and 0.1) settle when predicted."""
    B, A0, sim = releases
    assert np.all((sim > 1.0) & (sim < 8.0)), sim  # slow, and settled within the run
    pred = _predicted_settle(B, A0, 10.0)
    np.testing.assert_allclose(pred, sim, rtol=_REL)


def test_a_wrong_rate_fails_the_settle_time(releases, monkeypatch):
    """The pole's growth rate doubled fails the comparison on every release.

    Doubled alone it halves the threshold (every release then grows: no settle time); doubled with the
    friction's rate (the same threshold) it halves every time, outside the tolerance.
    """
    B, A0, sim = releases
    poles, rates = rest.closed_loop_poles, rest._rates
    monkeypatch.setattr(rest, "closed_loop_poles", lambda *a, **k: (2.0 * poles(*a, **k)[0], poles(*a, **k)[1]))
    pred = _predicted_settle(B, A0, 10.0)
    assert np.all(~np.isfinite(pred) | (np.abs(pred / sim - 1.0) > _REL)), (pred, sim)
    monkeypatch.setattr(rest, "closed_loop_poles", poles)
    # the three rates of decay_rates doubled, the pole's frequency kept
    monkeypatch.setattr(rest, "_rates", lambda *a, **k: (*(2.0 * x for x in rates(*a, **k)[:3]), rates(*a, **k)[3]))
    pred = _predicted_settle(B, A0, 10.0)
    assert np.all(np.isfinite(pred)) and np.all(np.abs(pred / sim - 1.0) > _REL), (pred, sim)


def test_settle_time_closed_form():
    """No quantizer nor saturation in the way: the grid integral is (1/sigma) ln((A* - A1)/(A* - A0))."""
    K, B = np.array([K_BAND, K_BAND]), np.array([0.1, 0.15])
    gc = wall_loop.gain_margins(DV.J, DV.b, DV.T, DV.delay, K, B)[0]
    sig, s, c = rest.decay_rates(DV.J, DV.b, DV.T, DV.delay, K, B, gc, DV.coulomb)
    A0 = 0.9 * c / sig
    p = rest.predict_rest({"K": K, "B": B, "J": np.full(2, DV.J), "b": np.full(2, DV.b), "tau_max": np.full(2, 1e9),
                           "release": A0}, T=DV.T, delay=DV.delay, q=0.0, counts_per_rev=None,
                          friction=np.full(2, DV.coulomb), duration=100.0)
    A1 = 0.5 * rest.chatter_threshold(0.0, A0)
    star = c / sig
    # sigma at N = 1 is -s ln g_c, the secant through the linear loop's pole
    rate = -s * np.log(gc)
    np.testing.assert_allclose(rate, sig, rtol=1e-9)
    np.testing.assert_allclose(p["predicted_settle_time"], np.log((star - A1) / (star - A0)) / sig, rtol=0.01)


@pytest.mark.slow
def test_desktop_2s_grid_predicts_the_run():
    """The 30 x 30 desktop grid at 2 s agrees as the end state did at 10 s; what the end state misses is flagged."""
    r = run_sweep(DESKTOP, "virtual-wall", ["K=10:1500:30", "B=0:0.3:30"], duration=2.0)
    a = r.agreement
    assert a["at_rest"] >= 0.97 and a["bounded"] >= 0.99, a
    p = r.points
    final_ok = np.mean(p["predicted_final_at_rest"] == p["at_rest"])
    assert final_ok < a["at_rest"] - 0.02  # the end state alone misses the slow band
    slow = np.char.find(p["flags"].astype(str), "slow-transient") >= 0
    missed = (p["predicted_final_at_rest"] != p["at_rest"]) | (p["predicted_final_bounded"] != p["bounded"])
    assert np.mean(slow[missed]) >= 0.9
    settle = p["predicted_settle_time"][slow & p["predicted_final_at_rest"]]
    assert settle.size and np.all(settle > 1.5)
    assert sum("slow-transient" in w for w in r.warnings) == 1


JOINT = load_spec(ROOT / "analyses" / "joint1k.toml")


def test_lagged_plant_is_python_controls_zoh():
    """The device behind the current loop, 1/((lag s + 1)(J s^2 + b s)), sampled as python-control samples it."""
    d, lag = JOINT.device, JOINT.motor.current_lag
    num, den = wall_loop.sampled_lagged_device(d.J, d.b, d.T, lag)
    G = control.c2d(control.tf([1.0], [lag * d.J, lag * d.b + d.J, d.b, 0.0]), d.T, "zoh")
    lead = G.den[0][0][0]
    np.testing.assert_allclose(num, np.trim_zeros(G.num[0][0] / lead, "f"), rtol=1e-8)
    np.testing.assert_allclose(den, G.den[0][0] / lead, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("K,B", [(1727.6, 0.0), (1931.0, 0.552), (2337.9, 1.379)])
def test_joint_threshold_with_the_current_loop_is_the_harmonic_balance(K, B):
    """The 1 kHz joint's 0.2 ms current loop lowers the friction threshold under its 10 mrad release (< 5 %)."""
    d, m = JOINT.device, JOINT.motor
    Kv, Bv = np.array([K]), np.array([B])
    gc = wall_loop.gain_margins(d.J, d.b, d.T, d.delay, Kv, Bv, m.current_lag)[0]
    sig, s, c = rest.decay_rates(d.J, d.b, d.T, d.delay, Kv, Bv, gc, d.coulomb, m.current_lag)
    cyc = coulomb_saturation_cycles(d.J, d.b, d.T, K, B, d.delay, d.coulomb, m.tau_max, current_lag=m.current_lag)
    star = min(x.amplitude for x in cyc)
    assert c[0] / sig[0] == pytest.approx(star, rel=0.05)
    assert star < JOINT.scenarios["virtual-wall"].operator.theta0


def test_the_transient_window_starts_at_the_lowest_threshold():
    """The window brackets [lowest threshold, highest release or end]: one grid point either side, no more
    (np.min(..., initial=A[0]) once made every window start at the grid's first amplitude)."""
    A = np.geomspace(1e-5, 10.0, 2001)
    thr, A0, Aend = np.array([3e-3, 4e-3]), np.array([1e-2, 2e-2]), np.array([0.0, 5e-2])
    W = rest._window(A, thr, A0, Aend)
    assert W[0] < 3e-3 < W[1] and W[-3] < 5e-2 < W[-1]
    assert W.size <= np.count_nonzero((A >= 3e-3) & (A <= 5e-2)) + 4
