"""The sec. 4.1 energy observer of energy bounding (paper eq. 11-12) with a soft hand.

The paper's observer E(n) = -sum [tau_m + tau_b sigma(P)] omega_hat T pairs the
torques held over [kT, (k+1)T) with omega_hat(k), the (filtered) velocity of the
samples before kT. On the bench's energy-bounding scenario with a soft hand
(k_h = 5 N m/rad) the brake, once on, stops the shaft within the sample, yet E
credits it at the speed before: E stays at 0 while the simulator's exact ledger
says the actuators gave the shaft some 20 mJ more than the brake took out, and
the operator gets it back. The displacement form (``observer = "displacement"``)
pairs each torque with the encoder displacement over the sample it was held
(Hannaford & Ryu 2002, "Time-domain passivity control of haptic interfaces").

Every check compares with the simulator's energy ledger (Van Loan integrals of
tau_m omega and the friction work F |dtheta| per sliding segment), which is
computed independently of the observers.
"""
from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from stabkit.errors import InputError, SpecError
from stabkit.models.actuators import Encoder, Motor
from stabkit.models.controllers import EnergyBounding, EnergyStiffnessBounding
from stabkit.models.environment import ActiveSpring
from stabkit.models.operator import ImpedanceOperator, PushRelease
from stabkit.simulation import simulate
from stabkit.simulation._jit import HAVE_NUMBA
from stabkit.spec import default_spec_text, load_default, parse_spec
from stabkit.sweep import run_sweep
from devices import BENCH

#: the soft-hand corners of ``stabkit sweep --scenario energy-bounding --param environment.k2=10:1000:4
#: --param operator.stiffness=5:40:4``
GRID = ["environment.k2=10:1000:2", "operator.stiffness=5:40:2"]


def _bench(observer: str | None = None, controller: str = "energy-bounding"):
    """The embedded bench, its energy-bounding controller (or another type) with ``observer`` set."""
    text = default_spec_text()
    head = "[controllers.energy-bounding]\n"
    start = text.index(head) + len(head)
    end = text.index("\n[", start) + 1
    body = f'type = "{controller}"\n' + (f'observer = "{observer}"\n' if observer else "")
    return parse_spec(text[:start] + body + text[end:], "<bench>", "bench")


def _scenario_run(spec, batch, encoder="spec", **options):
    """The spec's energy-bounding scenario with ``batch``; ``encoder`` (default the spec's) and simulate options
    (default the scenario's) replaced."""
    sc = spec.scenario("energy-bounding")
    return simulate(spec.device, spec.motor, spec.brake, spec.encoder if encoder == "spec" else encoder, sc.operator,
                    sc.environment, sc.controller, sc.duration, batch=batch, events=False, **{**sc.options, **options})


def test_paper_observer_misses_the_port_energy_with_a_soft_hand():
    """k2 = 400, k_h = 5: E >= -0.1 mJ throughout, while the port energy D_brake - W_motor ends below
    -15 mJ and the operator gets more than 15 mJ back; E's brake credit is more than 1.5 times the
    brake's whole dissipation. The same with an ideal sensor and no filter: the pairing, not the
    encoder or the 50 Hz filter, is the leak."""
    spec = load_default()
    for opts in ({}, {"encoder": None, "velocity_filter_hz": None}):
        r = _scenario_run(spec, {"k2": 400.0, "k_h": 5.0}, **opts)
        E, L, s = r.series["E"], r.ledger, r.series
        port = L["D_brake"] - L["W_motor"]
        assert E.min() > -1e-4
        assert port[-1] < -0.015
        assert L["W_operator"].min() < -0.015 and not bool(r.passive)
        credited = E[-1] + np.sum(s["tau_m"] * s["omega_hat"]) * spec.device.T  # E minus its motor term
        assert credited > 1.5 * L["D_brake"][-1] > 0.01


def test_displacement_observer_motor_term_is_minus_the_motor_work():
    """No brake (nothing credited), ideal encoder, ideal motor: E = -W_motor at every sample, to rounding,
    with an integer delay too; the paper's form is off by more than 0.5 % of the motor's work (1.4 %)."""
    dev = dataclasses.replace(BENCH, delay=1)
    op = ImpedanceOperator(PushRelease(0.0, 0.4, 0.0, 0.1, 0.0, 0.1), m_h=1e-4, b_h=0.2, k_h=5.0)
    env = ActiveSpring(k1=1.0, k2=100.0, theta_w=0.05)
    out = {}
    for obs in ("paper", "displacement"):
        r = simulate(dev, Motor(0.302), None, None, op, env, EnergyBounding(observer=obs), 0.3, events=False)
        out[obs] = np.max(np.abs(r.series["E"] + r.ledger["W_motor"]))
        scale = np.max(np.abs(r.ledger["W_motor"]))
    assert scale > 1e-3
    assert out["displacement"] < 1e-9 * scale
    assert out["paper"] > 0.005 * scale


def test_displacement_observer_never_overstates_the_port_energy():
    """With the brake and an ideal encoder, E <= D_brake - W_motor at every sample (a friction limit F held
    over a sample dissipates F int |omega| dt >= F |dtheta|); the paper's form overstates it by > 10 mJ."""
    spec = load_default()
    sc = spec.scenario("energy-bounding")
    gap = {}
    for obs in ("paper", "displacement"):
        r = simulate(spec.device, spec.motor, spec.brake, None, sc.operator, sc.environment,
                     EnergyBounding(observer=obs), sc.duration, batch={"k2": 400.0, "k_h": 5.0}, events=False,
                     **sc.options)
        gap[obs] = np.max(r.series["E"] - (r.ledger["D_brake"] - r.ledger["W_motor"]))
    assert gap["displacement"] <= 1e-12
    assert gap["paper"] > 0.01


@pytest.mark.parametrize("cls", [EnergyBounding, EnergyStiffnessBounding])
def test_soft_hand_grid_is_passive_with_the_displacement_observer(cls):
    """The brief's 4 x 4 grid (k2 = 10..1000, k_h = 5..40): the paper's observer lets the operator gain
    energy at some points (EnergyBounding: 13 of 16), the displacement form at none."""
    spec = load_default()
    k2, kh = np.meshgrid(np.linspace(10, 1000, 4), np.linspace(5, 40, 4), indexing="ij")
    sc = spec.scenario("energy-bounding")
    passive = {}
    for obs in ("paper", "displacement"):
        r = simulate(spec.device, spec.motor, spec.brake, spec.encoder, sc.operator, sc.environment, cls(observer=obs),
                     sc.duration, batch={"k2": k2, "k_h": kh}, keep_series=False, events=False, **sc.options)
        passive[obs] = np.asarray(r.passive)
    assert not passive["paper"].all()
    assert passive["displacement"].all()


def test_sweep_predicts_passive_only_where_the_observer_measures_the_port_energy():
    """The paper's observer: the simulation refutes 'passive everywhere' at the soft-hand points, so the
    sweep predicts nothing there; with the displacement observer it predicts passive and the simulation
    agrees at every point."""
    paper = run_sweep(_bench(), "energy-bounding", GRID, n_workers=1)
    measured = paper.points["passive"].tolist()
    assert measured == [False, True, False, False]  # (k2, k_h) = (10, 5), (10, 40), (1000, 5), (1000, 40)
    for pred, meas in zip(paper.points["predicted_passive"].tolist(), measured):
        assert pred is None or pred == meas
    disp = run_sweep(_bench("displacement"), "energy-bounding", GRID, n_workers=1)
    assert disp.points["predicted_passive"].tolist() == [True] * 4
    assert disp.points["passive"].tolist() == [True] * 4


def test_no_prediction_where_the_held_command_is_not_the_torque():
    """A current-loop lag or a fractional delay: the held command is not the motor's torque over the
    sample, so the displacement observer is not the port energy and nothing is predicted."""
    from stabkit.sweep.general import spec_scenario

    spec = _bench("displacement")
    pred = spec_scenario(spec, "energy-bounding").predict
    assert pred({"k2": np.array([10.0, 10.0]), "current_lag": np.array([0.0, 1e-3])})["predicted_passive"].tolist() \
        == [True, None]
    frac = dataclasses.replace(pred, device=dataclasses.replace(spec.device, fractional_delay=1e-4))
    assert frac({"k2": np.array([10.0])})["predicted_passive"].tolist() == [None]


def _short_push(cls, delay, tf, engine, observer="displacement"):
    """A short soft-hand push into a stiff active spring (the brake engages, the observer credits it)."""
    from stabkit.models.actuators import Brake

    dev = dataclasses.replace(BENCH, delay=delay, fractional_delay=tf)
    op = ImpedanceOperator(PushRelease(0.0, 0.4, 0.0, 0.08, 0.0, 0.08), m_h=1e-4, b_h=0.2, k_h=5.0)
    env = ActiveSpring(k1=1.0, k2=300.0, theta_w=0.05)
    return simulate(dev, Motor(0.302), Brake(2.0), Encoder(2000), op, env, cls(observer=observer), 0.2,
                    batch={"k_h": np.array([5.0, 40.0])}, velocity_filter_hz=50.0, engine=engine)


def test_displacement_observer_is_the_formula_on_the_series():
    """Replayed from the numpy engine's series (no delay: tau_m(k) and tau_b(k) are the torques held over
    [kT, (k+1)T)): E(k) = E(k-1) - [tau_m(k-1) dtheta*(k) - sigma(k-1) tau_b(k-1) |dtheta*(k)|]."""
    r = _short_push(EnergyBounding, 0, 0.0, "numpy")
    s = r.series
    dq = np.diff(s["theta_q"], axis=-1)
    sig = (s["P"] < 0)[..., :-1]
    step = s["tau_m"][..., :-1] * dq - np.where(sig, s["tau_b"][..., :-1], 0.0) * np.abs(dq)
    want = np.concatenate([np.zeros((2, 1)), -np.cumsum(step, axis=-1)], axis=-1)
    assert np.max(s["tau_b"]) > 0.1 and np.max(np.abs(want)) > 1e-3
    np.testing.assert_allclose(s["E"], want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
def test_displacement_observer_laws_agree_bit_for_bit():
    """observe_np (arrays) and observe_nb (one member) on the same random inputs: the same bits, and the
    paper's form leaves the displacement state alone."""
    from stabkit.models.codes import ControllerCode as C
    from stabkit.models.codes import ObserverKind as O
    from stabkit.simulation.control_laws import observe_nb, observe_np

    rng = np.random.default_rng(3)
    n = 200
    tau_h, om, um_h = rng.normal(0, 0.3, n), rng.normal(0, 1.0, n), rng.normal(0, 0.4, n)
    dth = rng.choice([-1.0, 0.0, 1.0], n) * 2 * np.pi / 2000
    ub_h, E, um_l, cb_l = rng.uniform(0, 3, n), rng.normal(0, 1e-3, n), rng.normal(0, 0.3, n), rng.uniform(0, 2, n)
    p = {"tau_max": np.full(n, 0.302), "brake_tau_max": np.full(n, 2.0)}
    for code in (C.ENERGY_BOUNDING, C.ENERGY_STIFFNESS_BOUNDING, C.POWER_SHARING):
        for obs in (O.PAPER, O.DISPLACEMENT):
            st = {"E": E.copy(), "obs_um": um_l.copy(), "obs_ub": cb_l.copy()}
            observe_np(code, obs, st, tau_h, om, dth, um_h, ub_h, 2e-4, p)
            got = np.array([observe_nb(code, obs, E[i], um_l[i], cb_l[i], tau_h[i], om[i], dth[i], um_h[i], ub_h[i],
                                       2e-4, 0.302, 2.0) for i in range(n)])
            for j, key in enumerate(("E", "obs_um", "obs_ub")):
                np.testing.assert_array_equal(st[key], got[:, j], err_msg=f"{code.name} {obs.name} {key}")
            if obs == O.PAPER:
                np.testing.assert_array_equal(got[:, 1], um_l)
    assert np.any(st["obs_ub"] > 0)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("cls, delay, tf", [(EnergyBounding, 0, 0.0), (EnergyBounding, 1, 1e-4),
                                            (EnergyStiffnessBounding, 0, 0.0)])
def test_displacement_observer_engines_agree(cls, delay, tf):
    """Both engines on the short push (the engines' integrators sum in different orders, so states agree
    to ~1e-12 as in tests/test_sim_numba.py; the discrete outcomes exactly); the displacement path ran."""
    a, b = (_short_push(cls, delay, tf, e) for e in ("numpy", "numba"))
    for k in a.series:
        scale = np.max(np.abs(a.series[k])) + 1e-300
        assert np.max(np.abs(a.series[k] - b.series[k])) <= 1e-10 * scale, k
    np.testing.assert_array_equal(a.passive, b.passive)
    assert a.events == b.events
    paper = _short_push(cls, delay, tf, "numba", observer="paper")
    assert np.max(np.abs(b.series["E"] - paper.series["E"])) > 1e-4
    assert np.max(b.series["tau_b"]) > 0.01


def test_the_default_is_the_papers_and_bad_values_name_the_field():
    assert EnergyBounding().observer == "paper" and EnergyStiffnessBounding().observer == "paper"
    assert load_default().scenario("energy-bounding").controller.observer == "paper"
    with pytest.raises(InputError, match="observer"):
        EnergyBounding(observer="ledger")
    with pytest.raises(InputError, match="observer"):
        EnergyStiffnessBounding(k_lim=10.0, observer=1)
    with pytest.raises(SpecError, match=re.escape("observer")):
        _bench("oracle")
    assert _bench("displacement", "energy-stiffness-bounding").scenario("energy-bounding").controller == \
        EnergyStiffnessBounding(observer="displacement")
