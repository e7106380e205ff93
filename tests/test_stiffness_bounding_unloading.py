"""Stiffness bounding (paper eq. 13-14) while leaving the wall, the release reset, and the Fig. 9 fit.

(a) while unloading the motor's share never exceeds the wall torque on its side, on the bench's
    Fig. 9 scenario and on a second device unlike it (d = 1, a weaker brake, a stronger motor);
(b) plain StiffnessBounding resets on release (no motor torque once tau_h = 0);
(c) the Fig. 9 stiffness fit from the shaft torque against a numpy re-integration of the torque
    balance J_t d omega = (tau_m + tau_z - b omega + tau_brake) dt from the recorded series;
(d) the verdict can fail: a wrong unloading prediction disagrees.
"""
import dataclasses

import numpy as np
import pytest

from stabkit.models.actuators import Brake, Encoder, Motor
from stabkit.models.controllers import StiffnessBounding
from stabkit.models.environment import high_stiffness_wall
from stabkit.models.operator import ImpedanceOperator, PushRelease
from stabkit.simulation import simulate
from stabkit.simulation.shaft import shaft_stiffness
from stabkit.spec import load_default
from stabkit.validation.paper_checks import stiffness_bounding_verdicts
from stabkit.validation.run import run_scenario
from devices import BENCH

SPEC = load_default()
HAND = ImpedanceOperator(PushRelease(0.2, 0.30, 0.05, 0.4, 0.2, 0.4), m_h=1e-4, b_h=0.2, k_h=50.0)


@pytest.fixture(scope="module")
def bench():
    return run_scenario(SPEC, SPEC.scenario("stiffness-bounding"))


def _other(engine="auto", controller=StiffnessBounding()):
    """A device unlike the bench: one sample of delay, a brake of 0.8 N m, a motor of 1 N m."""
    dev = dataclasses.replace(BENCH, delay=1)
    return simulate(dev, Motor(1.0), Brake(0.8), Encoder(2000), HAND, high_stiffness_wall(), controller, 1.2,
                    velocity_filter_hz=50.0, engine=engine), dev


def _unloading_excess(res, d):
    """max over samples leaving the wall (true velocity outwards, in contact) of |tau_m| - |tau_h|
    where they have the same sign; tau_m(k + d) is the command answering tau_h(k)."""
    s = res.series
    th, om = s["tau_h"][: s["tau_h"].size - d], s["omega"][: s["tau_h"].size - d]
    tm = s["tau_m"][d:]
    leaving = (th != 0) & (th * om > 0)
    same = leaving & (tm * th > 0)
    assert np.count_nonzero(leaving) > 5
    return float(np.max(np.where(same, np.abs(tm) - np.abs(th), -np.inf)))


def test_unloading_motor_never_beyond_the_wall_bench(bench):
    assert _unloading_excess(bench, SPEC.device.delay) <= 0.0
    # the logged share S = tau_m / tau_h (eq. 14) stays <= 1 everywhere
    assert np.max(bench.series["S"]) <= 1.0


def test_unloading_motor_never_beyond_the_wall_other_device():
    res, dev = _other()
    assert res.max_penetration > 0.01
    assert _unloading_excess(res, dev.delay) <= 0.0


def test_both_forms_of_the_law_agree_on_the_other_device():
    """bound_np (numpy engine) and bound_nb (numba kernel) on the same run: the series agree to
    rounding (the engines' linear algebra differs in the last bits on some machines)."""
    a, _ = _other("numpy")
    b, _ = _other("numba")
    for k in ("theta", "tau_h", "tau_m", "tau_b", "S"):
        scale = np.max(np.abs(a.series[k])) + 1e-300
        np.testing.assert_allclose(b.series[k], a.series[k], rtol=0, atol=1e-9 * scale, err_msg=k)


def test_plain_stiffness_bounding_resets_on_release():
    res, dev = _other()
    s, d = res.series, dev.delay
    th, tm = s["tau_h"][: s["tau_h"].size - d], s["tau_m"][d:]
    after = np.arange(th.size) > np.argmax(th != 0)  # after the first contact
    free = after & (th == 0)
    assert np.count_nonzero(free) > 100
    assert np.all(tm[free] == 0.0)


def _independent_fit(res, theta_w, tau_max):
    """Loading and unloading slopes of the displayed torque, the brake's torque from the torque
    balance over each sample (numpy, from the recorded series; no delay, no current lag)."""
    s, p, T = res.series, res.params, res.T
    Jt = float(p["J"] + p["m_h"])
    om, tm, tz = s["omega"], s["tau_m"], s["tau_z"]
    acc = Jt * np.diff(om) / T
    other = tm[:-1] + 0.5 * (tz[:-1] + tz[1:]) - float(p["b"]) * 0.5 * (om[:-1] + om[1:])
    brake = acc - other  # sample-mean brake torque over [kT, (k+1)T)
    x = s["theta_q"][:-1] - theta_w
    y = -(tm[:-1] + brake)
    contact = np.nonzero(x > 0)[0]
    i0 = contact[0]
    i1 = i0 + np.nonzero(x[i0:] <= 0)[0][0]
    deep = i0 + np.argmax(x[i0:i1])
    k = np.arange(x.size)
    # a sample counts where the velocity keeps its sign over the whole sample
    load = (k >= i0) & (k <= deep) & (om[:-1] > 0) & (om[1:] > 0)
    unload = (k > deep) & (k < i1) & (om[:-1] < 0) & (om[1:] < 0) & (np.abs(tm[:-1]) < tau_max * (1 - 1e-9))
    return (np.polyfit(x[load], y[load], 1)[0], np.polyfit(x[unload], y[unload], 1)[0])


def test_fig9_fit_from_the_shaft_torque_against_the_torque_balance(bench):
    K, k_lim, tmax = 85.0, SPEC.device.k_lim, SPEC.motor.tau_max
    fit = shaft_stiffness(bench.member(0), 1.0, 0.26, tmax, SPEC.brake.tau_max, 0,
                          float(bench.params["viscous"]), float(bench.params["coulomb"]))
    load, unload = _independent_fit(bench, 0.26, tmax)
    assert fit.loading == pytest.approx(load, rel=0.02)
    assert fit.unloading == pytest.approx(unload, rel=0.02)
    # and both against the prediction (loading K, unloading k_lim: brake off, motor along k_lim)
    assert load == pytest.approx(K, rel=0.05)
    assert unload == pytest.approx(k_lim, rel=0.05)


def test_fig9_verdicts_agree_and_a_wrong_unloading_prediction_fails(bench):
    args = (bench, None, 85.0, SPEC.device.k_lim, 0.26, SPEC.encoder.resolution, SPEC.brake.tau_max, 0)
    rows = stiffness_bounding_verdicts(*args)
    assert all(v.agree for v in rows), [(v.name, v.measured) for v in rows if not v.agree]
    wrong = stiffness_bounding_verdicts(*args, unloading_stiffness=85.0)  # "unloading = loading"
    bad = [v for v in wrong if not v.agree]
    assert [v.name for v in bad] == ["Fig. 9: displayed stiffness while unloading"]
