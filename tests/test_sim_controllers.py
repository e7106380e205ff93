"""The paper's controllers on the default bench (analyses/rossa2013.toml: an MR
brake beside a DC motor, 2000-count encoder), checked against the ledger and
against bounds derived from the algorithms' definitions."""
import numpy as np
import pytest

from stabkit.models.controllers import (EnergyBounding, EnergyStiffnessBounding, KimRyuEnergyBounding,
                                        MotorOnly, PassivityController, PowerSharing, StiffnessBounding)
from stabkit.models.environment import ActiveSpring, UnilateralWall, high_stiffness_wall
from stabkit.models.operator import ImpedanceOperator, PushRelease
from stabkit.simulation import simulate

from devices import BENCH, BRAKE, ENCODER, MOTOR

DEV = BENCH
ENC = ENCODER
Q = ENC.resolution


def port_passive(res):
    """Passivity of the interface judged here, not by ``SimResult.passive``: the energy the interface
    absorbed up to every instant, D_brake + D_viscous + D_coulomb - W_motor (paper eq. 5), never below
    zero beyond rounding; per member."""
    L = res.ledger
    port = L["D_brake"] + L["D_viscous"] + L["D_coulomb"] - L["W_motor"]
    scale = np.max(L["D_brake"] + L["D_viscous"] + L["D_coulomb"] + np.abs(L["W_motor"]), axis=-1)
    return np.min(port, axis=-1) >= -(1e-9 * scale + 1e-12)


def test_power_sharing_with_passive_wall_keeps_operator_passive():
    op = ImpedanceOperator(PushRelease(0.0, 0.3, 0.02, 0.15, 0.05, 0.15), m_h=1e-4, b_h=0.1, k_h=30.0)
    res = simulate(DEV, MOTOR, BRAKE, ENC, op, UnilateralWall(K=20.0, B=0.0, theta_w=0.1), PowerSharing(),
                   0.4, substeps=2, batch={"K": [5.0, 20.0]})
    assert np.all(port_passive(res))
    assert np.all(res.max_penetration > 0.05)
    # the brake took part (motor saturated in the dissipative phase for the stiffer wall)
    assert res.final_ledger["D_brake"][1] > 1e-3


@pytest.fixture(scope="module")
def active_spring_runs():
    # k1 x < tau_max in compression: the motor alone absorbs k1 x^2/2, then returns
    # min(k2 x, tau_max) while decompressing: the spring creates energy (paper Fig. 6a).
    op = ImpedanceOperator(PushRelease(0.0, 0.55, 0.02, 0.3, 0.05, 0.3), m_h=1e-4, b_h=0.2, k_h=50.0)
    env = ActiveSpring(k1=0.5, theta_w=0.1)
    # a filtered velocity: with the raw backward difference of a 2000-count encoder
    # omega_hat = 0 in most samples at 1-2 rad/s, P = 0 and sigma = 0 engage the brake.
    return {c.name: simulate(DEV, MOTOR, BRAKE, ENC, op, env, c, 0.75, substeps=2, velocity_filter_hz=50.0)
            for c in (PowerSharing(), EnergyBounding(), EnergyStiffnessBounding())}


def test_energy_bounding_observer_bounded_by_one_sample(active_spring_runs):
    ps = active_spring_runs["power_sharing"]
    eb = active_spring_runs["energy_bounding"]
    # the bound: once E < 0 the observer cannot decrease any more (motor off while P < 0,
    # brake and motor dissipate while P >= 0), so E >= -tau_max max|omega_hat| T.
    for r in (eb, active_spring_runs["energy_stiffness_bounding"]):
        bound = MOTOR.tau_max * np.max(np.abs(r.series["omega_hat"])) * DEV.T
        assert r.min_observer >= -bound * (1 + 1e-12)
        assert np.all(np.diff(r.series["E"])[r.series["E"][:-1] < 0] >= -1e-15)
    bound_ps = MOTOR.tau_max * np.max(np.abs(ps.series["omega_hat"])) * DEV.T
    assert ps.min_observer < -20 * bound_ps  # power sharing alone: clearly negative
    # the operator gains net energy with power sharing, not with energy bounding
    # (the spring creates about (k2 - k1) x^2 / 2 minus what the saturated motor cannot return)
    assert ps.final_ledger["W_operator"] < -0.03 and not bool(port_passive(ps))
    assert eb.final_ledger["W_operator"] > -0.1 * abs(ps.final_ledger["W_operator"])
    assert eb.final_ledger["D_brake"] > 0.01  # the brake dissipated the created energy
    names = [e[1] for e in eb.events[0]]
    assert names.index("contact") < names.index("observer_negative")


def test_stiffness_bounding_limits_motor_incremental_stiffness():
    op = ImpedanceOperator(PushRelease(0.2, 0.45, 0.02, 0.2, 0.05, 0.2), m_h=1e-4, b_h=0.2, k_h=50.0)
    k_lim = DEV.k_lim
    out = {}
    for c in (StiffnessBounding(), PowerSharing()):
        r = simulate(DEV, MOTOR, BRAKE, ENC, op, high_stiffness_wall(), c, 0.5, substeps=2)
        dtm = np.abs(np.diff(r.series["tau_m"]))
        dth = np.abs(np.diff(r.series["theta_q"]))
        out[c.name] = np.max(dtm - k_lim * dth)
        assert bool(port_passive(r))
        assert r.max_penetration > 0.02
    assert out["stiffness_bounding"] <= 1e-12
    assert out["power_sharing"] > 0.05  # the motor alone would render 85 N m/rad steps


def test_85_wall_motor_only_oscillates_on_the_bench():
    """K = 85 N m/rad > k_lim = 2b/T = 25 N m/rad: with the motor alone the contact
    does not settle (saturation-limited oscillation), K = 10 does."""
    op = ImpedanceOperator(PushRelease(0.2, 0.30, 0.0, 0.1, 10.0, 0.1), b_h=0.002, k_h=3.0)
    r = simulate(DEV, MOTOR, None, ENC, op, high_stiffness_wall(), MotorOnly(), 0.5,
                 batch={"K": [85.0, 10.0]})
    assert r.tail_ptp[0] > 2 * Q
    assert r.tail_ptp[1] < Q
    assert r.tail_ptp[0] > 5 * r.tail_ptp[1]
    # and the hybrid stiffness-bounding controller holds the same wall still
    rs = simulate(DEV, MOTOR, BRAKE, ENC, op, high_stiffness_wall(), StiffnessBounding(), 0.5, substeps=2)
    assert rs.tail_ptp < Q


def test_baselines_hannaford_ryu_and_kim_ryu_on_motor_only():
    op = ImpedanceOperator(PushRelease(0.2, 0.30, 0.0, 0.1, 10.0, 0.1), b_h=0.002, k_h=3.0)
    mo = simulate(DEV, MOTOR, None, ENC, op, high_stiffness_wall(), MotorOnly(), 0.4)
    pc = simulate(DEV, MOTOR, None, ENC, op, high_stiffness_wall(), PassivityController(), 0.4)
    # motor alone gives energy back to the operator (ledger); the PC does not and settles
    assert not bool(port_passive(mo)) and bool(port_passive(pc))
    assert pc.tail_ptp < Q < mo.tail_ptp
    kr = simulate(DEV, MOTOR, None, ENC, op, high_stiffness_wall(), KimRyuEnergyBounding(), 0.4)
    # structural property of the EBA: the reservoir never goes negative and a torque
    # change never claims more than the reservoir plus b dtheta^2 / T
    assert kr.min_observer >= 0.0
    tm, thq, E = kr.series["tau_m"], kr.series["theta_q"], kr.series["E"]
    dth = np.diff(thq)
    G = -0.5 * np.diff(tm) * dth
    avail = E[:-1] + DEV.b * dth**2 / DEV.T
    assert np.all(G <= avail + 1e-12)


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_energy_stiffness_bounding_stiff_active_spring_regression(engine):
    """Regression (controller finding): active spring with k2 = 30 > k_lim = 25 N m/rad.
    tau_sb (eq. 13) lags tau_h. With the paper's switch alone (motor off when E < 0 and
    P < 0) the motor got sat(tau_sb) after the exit (tau_h = 0, P = 0), pushing along
    the velocity against the brake. The observer then fell to -3.44e-3 J, 11 times the
    one-sample bound tau_max max|omega_hat| T = 3.08e-4 J. Now the switch also looks at
    the motor's own power, and tau_sb = 0 when tau_h = 0; and since the unloading rule of
    StiffnessBounding (k2 > k_lim: back along k_lim) the motor no longer returns the
    created energy at all, so its observer stays >= 0."""
    op = ImpedanceOperator(PushRelease(0.0, 0.3, 0.02, 0.1, 0.05, 0.1), m_h=1e-4, b_h=0.2, k_h=50.0)
    env = ActiveSpring(k1=2.0, k2=30.0, theta_w=0.1)
    assert env.k2 > DEV.k_lim
    res = {c.name: simulate(DEV, MOTOR, BRAKE, ENC, op, env, c, 0.4, substeps=2, velocity_filter_hz=50.0,
                            engine=engine)
           for c in (EnergyBounding(), EnergyStiffnessBounding())}
    for r in res.values():
        s = r.series
        E = s["E"]
        bound = MOTOR.tau_max * np.max(np.abs(s["omega_hat"])) * DEV.T
        assert r.min_observer >= -bound * (1 + 1e-12)
        if r.controller == "energy_bounding":
            assert r.min_observer < 0  # the spring did create energy: the switch was needed
        else:  # k2 > k_lim: the motor unloads along its k_lim spring and creates none
            assert r.min_observer >= -1e-12
        assert np.all(np.diff(E)[E[:-1] < 0] >= -1e-15 * (1 + np.abs(E[:-1][E[:-1] < 0])))
    s = res["energy_stiffness_bounding"].series
    E_prev = np.concatenate([[0.0], s["E"][:-1]])
    neg = E_prev < 0
    # while E < 0 the motor never injects energy (its port power -tau_m omega_hat >= 0) ...
    assert np.all(s["tau_m"][neg] * s["omega_hat"][neg] <= 0.0)
    # ... and outside the spring it does not push at all (release reset), while the
    # stiffness bound did act inside (the motor's torque lagged the environment's)
    assert np.any(s["tau_h"] == 0) and np.all(s["tau_m"][s["tau_h"] == 0] == 0.0)
    assert np.max(np.abs(s["tau_h"] - s["tau_m"])[s["tau_h"] != 0]) > 0.05
    assert res["energy_stiffness_bounding"].final_ledger["D_brake"] > 1e-3


@pytest.mark.parametrize("engine", ["numpy", "numba"])
def test_energy_stiffness_bounding_release_reset_with_positive_observer(engine):
    """Passive spring stiffer than k_lim (k1 = k2 = 60 N m/rad): the motor absorbs while
    compressing, so E > 0 at the exit and the energy switch does not engage. Without the
    release reset tau_sb would keep its lag there, and the motor would push along the
    velocity with tau_h = 0. With it the motor's torque is 0 wherever tau_h = 0, and the
    observer never goes negative."""
    op = ImpedanceOperator(PushRelease(0.0, 0.2, 0.02, 0.1, 0.05, 0.1), m_h=1e-4, b_h=0.2, k_h=50.0)
    r = simulate(DEV, MOTOR, BRAKE, ENC, op, ActiveSpring(k1=60.0, k2=60.0, theta_w=0.1),
                 EnergyStiffnessBounding(), 0.4, substeps=2, velocity_filter_hz=50.0, engine=engine)
    s = r.series
    inside = s["tau_h"] != 0
    out_after = (~inside) & (np.cumsum(inside) > 0)  # left the spring after a contact
    assert np.any(out_after)
    assert np.all(s["tau_m"][~inside] == 0.0)
    assert r.min_observer >= 0.0 and s["E"][-1] > 0
    assert bool(port_passive(r))
