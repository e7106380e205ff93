"""Property tests of the paper's hybrid controllers on the batched simulator.

Random devices, hands, trajectories and environments (hypothesis), several
parameter sets per ``simulate`` call (``batch={...}``). Each property is the
precise statement that holds in the simulation; where the paper's claim
needs a condition it does not state, the condition is spelled out (and a
deterministic test shows that the claim fails without it).

1. Power-flow sharing (paper eq. 8-10) with a passive environment keeps the
   interface passive -- *in the sampled-data sense*. The paper's sec. 3
   argument (eq. 5-7) is continuous-time: it takes the energy of the
   environment as rendered, ``-int tau_h dtheta``, to be >= 0. Through a ZOH
   and a quantized encoder that is the Colgate-Schenkel (1997) condition
   ``b >= (T/2) Re{(1 - e^{-j w T}) e^{-j d w T} H(e^{j w T})} / (1 - cos w T)``
   (``b > K T/2 + B`` for the wall, paper eq. 1), plus Abbott & Okamura's
   (2005) quantization condition ``f_c >= K Delta / 2``. Power sharing gives
   the motor ``sat(tau_h)`` in both power phases (S beta = beta while P >= 0,
   S = 1 then the motor's saturation while P < 0), i.e. exactly the motor-only
   saturated rendering, and the brake only adds dissipation. So:

   *If the environment's sampled rendering is passive (conditions above),
   the port energy ``D_brake + D_viscous + D_coulomb - W_motor`` (paper
   eq. 5, exact ledger) is >= 0 at every sample, hence the operator's work
   ``W_operator(t) >= KE(t) - KE(0)`` (eq. 3).*

   For K > 2 b / T the motor's restoring phase creates energy (ZOH) and the
   brake cannot take it back; the interface is then not passive in general
   (``test_power_sharing_is_not_passive_above_the_sampled_bound``).

2. Energy bounding (eq. 11, 12) with any active spring (ActiveSpring, k2 > k1):
   the observer E(n) of sec. 4.1 never decreases while it is negative, so
   ``E >= -tau_max max|omega_hat| T`` (one sample of saturated motor power).
   With energy *and* stiffness bounding (eq. 13, 14 with S from eq. 11) the
   same holds for any active spring, also ``k2 > k_lim``, because its switch
   also looks at the motor's own power: while E < 0 the motor is off when P < 0
   *or* when its stiffness-bounded command would inject energy
   (tau_m omega_hat > 0), and tau_sb is reset to 0 when tau_h = 0
   (EnergyStiffnessBounding docstring). With the paper's switch alone
   (E < 0 and P < 0), tau_sb lags tau_h above k_lim. When the hand leaves the
   spring (tau_h = 0, P = 0, "dissipative"), the motor then got
   sat(tau_sb) != 0 and the observer kept falling while negative (regression
   test ``test_energy_stiffness_bounding_stiff_active_spring_regression`` in
   test_sim_controllers.py).

3. Stiffness bounding (eq. 13, 14, division-free form of docs/conventions.md): the
   motor's torque never changes by more than ``k_lim |delta theta*|`` between
   samples, for any environment (walls up to 500 N m/rad), delay, encoder
   and filter. With energy and stiffness bounding the bound holds at every
   sample pair where neither the energy switch (E < 0 and [P < 0 or the motor
   would inject]: motor off) nor the release reset (tau_h = 0: tau_sb = 0)
   engaged or let go.

The bench is the paper's (the embedded default spec, analyses/rossa2013.toml,
read through tests/devices.py); other members use random devices.
"""
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stabkit.models.actuators import Device, Encoder
from stabkit.models.controllers import (EnergyBounding, EnergyStiffnessBounding, PowerSharing,
                                        StiffnessBounding)
from stabkit.models.environment import ActiveSpring, LTIEnvironment, SpringDamperWall, UnilateralWall
from stabkit.models.operator import ImpedanceOperator, NoOperator, PushRelease, Sinusoid
from stabkit.simulation import simulate

from devices import BENCH, BRAKE, ENCODER, MOTOR

N = 6            # members per simulate call
DURATION = 0.3   # s of device time per run
SETTINGS = dict(deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------
def _arr(lo, hi, n=N, log=False):
    """n floats in [lo, hi] (log-uniform if log)."""
    if log:
        return st.lists(st.floats(math.log(lo), math.log(hi)), min_size=n, max_size=n).map(
            lambda v: np.exp(np.asarray(v)))
    return st.lists(st.floats(lo, hi), min_size=n, max_size=n).map(np.asarray)


@st.composite
def devices(draw):
    """(T, {J, b, tau_max, brake_tau_max} per member, encoder or None).

    Either the paper's bench (all members) or random devices.
    """
    if draw(st.booleans()):
        T = BENCH.T
        m = dict(J=np.full(N, BENCH.J), b=np.full(N, BENCH.b),
                 tau_max=np.full(N, MOTOR.tau_max), brake_tau_max=np.full(N, BRAKE.tau_max))
        enc = draw(st.sampled_from([ENCODER, None]))
        return T, m, enc
    T = draw(st.sampled_from([1e-4, 2e-4, 5e-4]))
    m = dict(J=draw(_arr(3e-5, 3e-4, log=True)), b=draw(_arr(1e-3, 1e-2, log=True)),
             tau_max=draw(_arr(0.05, 0.5)), brake_tau_max=draw(_arr(0.3, 3.0)))
    enc = draw(st.sampled_from([None, Encoder(2000), Encoder(4096)]))
    return T, m, enc


@st.composite
def hands(draw, theta_w, bilateral=False, depth=(0.01, 0.15)):
    """A passive operator and its per-member batch entries.

    Unilateral environments: the hand starts outside, at least 4 mrad (more than one
    count of the coarsest encoder used, 2 pi / 2000) below theta_w, so that the
    environment stores no energy at t = 0, and pushes in. Bilateral ones: it
    starts at theta_w (environment at rest).
    """
    kind = draw(st.sampled_from(["push", "sine", "bounce"]))
    batch = {}
    if kind == "bounce":
        w0 = draw(_arr(3.0, 15.0))
        if bilateral:
            w0 = w0 * np.where(draw(_arr(0, 1)) < 0.5, -1.0, 1.0)
            op = NoOperator(theta_w, 0.0)
            batch.update(theta0=np.full(N, theta_w))
        else:
            op = NoOperator(theta_w - 4e-3, 0.0)
            batch.update(theta0=np.full(N, theta_w - 4e-3))
        batch.update(omega0=w0)
        return op, batch
    if kind == "push":
        d = draw(st.floats(*depth)) * draw(st.sampled_from([1.0, -1.0] if bilateral else [1.0]))
        start = theta_w if bilateral else theta_w - draw(st.floats(4e-3, 0.03))
        traj = PushRelease(start, theta_w + d, draw(st.floats(0.0, 0.03)), draw(st.floats(0.02, 0.12)),
                           draw(st.floats(0.0, 0.05)), draw(st.floats(0.02, 0.1)),
                           shape=draw(st.sampled_from(["cosine", "minjerk", "linear"])))
    else:
        A = draw(st.floats(0.01, 0.08))
        f = draw(st.floats(1.0, 20.0))
        if bilateral:
            traj = Sinusoid(A, f, theta_w, 0.0)
        else:  # theta_d(0) = theta_w + c - A <= theta_w - 4e-3, peak theta_w + c + A >= theta_w + A
            traj = Sinusoid(A, f, theta_w + draw(st.floats(0.0, 1.0)) * (A - 4e-3), -math.pi / 2)
    op = ImpedanceOperator(traj, m_h=0.0, b_h=0.0, k_h=10.0)
    batch.update(m_h=draw(_arr(0.0, 2e-4)), b_h=draw(_arr(0.0, 0.3)), k_h=draw(_arr(10.0, 60.0)))
    return op, batch


# ---------------------------------------------------------------------------
# independent checks
# ---------------------------------------------------------------------------
def _port_energy(res):
    """Paper eq. (5) from the exact ledger: D_brake + D_viscous + D_coulomb - W_motor [J]
    (energy the interface absorbed), per member and sample; and a rounding scale."""
    L = res.ledger
    port = L["D_brake"] + L["D_viscous"] + L["D_coulomb"] - L["W_motor"]
    scale = np.max(L["D_brake"] + L["D_viscous"] + L["D_coulomb"] + np.abs(L["W_motor"]), axis=-1)
    return port, scale


def _assert_passive(res):
    port, scale = _port_energy(res)
    tol = 1e-9 * scale + 1e-12
    worst = np.min(port, axis=-1)
    assert np.all(worst >= -tol), f"port energy min {worst} (tol {tol})"
    # eq. (3): W_operator(t) >= KE(t) - KE(0), the stronger form of SimResult.passive
    L = res.ledger
    gap = L["W_operator"] - (L["KE"] - L["KE"][..., :1])
    assert np.all(np.min(gap, axis=-1) >= -tol - 1e-9 * np.max(np.abs(L["W_operator"]), axis=-1))
    assert np.all(res.passive)
    assert np.all(res.stable)


def _b_min_sweep(num, den, T, d):
    """Colgate & Schenkel (1997) damping bound by a dense numpy sweep (independent of
    stabkit.analysis): sup over 0 < theta <= pi of
    (T/2) Re{(1 - e^{-j theta}) e^{-j d theta} H(e^{j theta})} / (1 - cos theta)."""
    th = np.unique(np.concatenate([np.geomspace(1e-5, 0.1, 4000), np.linspace(0.1, np.pi, 20001)]))
    z = np.exp(1j * th)
    H = np.polyval(num, z) / np.polyval(den, z)
    v = 0.5 * T * np.real((1.0 - 1.0 / z) * z ** (-d) * H) / (1.0 - np.cos(th))
    return max(float(np.max(v)), 0.0)


# ---------------------------------------------------------------------------
# 1. power-flow sharing: passive environment -> passive interface
# ---------------------------------------------------------------------------
@settings(max_examples=8, **SETTINGS)
@given(dev=devices(), data=st.data())
def test_power_sharing_passive_unilateral_wall_keeps_interface_passive(dev, data):
    """Unilateral walls K + B omega_hat with 0 <= B < b and K <= 2 (b - B) / T
    (Colgate-Schenkel), and with an encoder Coulomb friction f_c >= K Delta / 2
    (Abbott-Okamura): the port energy (eq. 5) is never negative."""
    T, m, enc = dev
    theta_w = data.draw(st.floats(-0.2, 0.2), label="theta_w")
    B = m["b"] * data.draw(_arr(0.0, 0.9)) * (data.draw(_arr(0, 1)) < 0.6)
    frac = data.draw(_arr(0.0, 1.0))
    frac[0] = 0.05 + 0.15 * frac[0]  # one soft member: contact is certain
    K = frac * 2.0 * (m["b"] - B) / T * (1 - 1e-9)
    coulomb = np.zeros(N) if enc is None else K * enc.resolution / 2 * data.draw(_arr(1.0, 1.5))
    op, hb = data.draw(hands(theta_w), label="hand")
    res = simulate(Device(J=BENCH.J, b=BENCH.b, T=T), MOTOR, BRAKE, enc, op,
                   UnilateralWall(K=1.0, theta_w=theta_w), PowerSharing(), DURATION, substeps=2,
                   batch=dict(m, K=K, B=B, coulomb=coulomb, **hb))
    _assert_passive(res)
    s = res.series
    assert np.any(s["tau_h"] != 0)  # the wall did act
    # why the sampled condition is the right one: the motor renders sat(tau_h) in both phases
    tmax = m["tau_max"][:, None]
    np.testing.assert_allclose(s["tau_m"], np.clip(s["tau_h"], -tmax, tmax), rtol=0, atol=1e-15)


@settings(max_examples=6, **SETTINGS)
@given(dev=devices(), data=st.data())
def test_power_sharing_passive_lti_environment_keeps_interface_passive(dev, data):
    """Random LTI environments H(z) = (1-a)(K + B (1 - z^-1)/T) / (1 - a z^-1) (a spring-
    damper seen through a first-order lag; a = 0 is the bilateral spring-damper wall) with
    0 or 1 sample of delay, on members whose damping b exceeds the Colgate-Schenkel bound
    (dense sweep above), ideal position sensor, saturating motor, brake: passive."""
    T, m, _ = dev
    d = data.draw(st.sampled_from([0, 1]), label="delay")
    theta_w = data.draw(st.floats(-0.2, 0.2), label="theta_w")
    a = data.draw(st.sampled_from([0.0, 0.0, 0.3, 0.6, 0.9]), label="a")
    op, hb = data.draw(hands(theta_w, bilateral=True), label="hand")
    if a == 0.0 and data.draw(st.booleans(), label="SpringDamperWall"):
        # per-member wall below the bound: b >= b_min(K, B, T, d)
        K = data.draw(_arr(0.0, 150.0))
        B = data.draw(_arr(0.0, 0.01)) * (data.draw(_arr(0, 1)) < 0.6)
        bmin = np.array([_b_min_sweep(np.array([k + bb / T, -bb / T]), np.array([1.0, 0.0]), T, d)
                         for k, bb in zip(K, B)])
        env = SpringDamperWall(K=1.0, B=0.0, theta_w=theta_w)
        extra = dict(K=K, B=B)
    else:
        K = data.draw(st.floats(0.0, 150.0), label="K")
        B = data.draw(st.sampled_from([0.0, 0.002, 0.008]), label="B")
        num = (1 - a) * np.array([K + B / T, -B / T])
        den = np.array([1.0, -a])
        bmin = np.full(N, _b_min_sweep(num, den, T, d))
        env = LTIEnvironment((num, den), theta_w=theta_w)
        extra = {}
    b = bmin * data.draw(_arr(1.02, 3.0)) + 1e-5
    res = simulate(Device(J=BENCH.J, b=BENCH.b, T=T, delay=d), MOTOR, BRAKE, None, op, env,
                   PowerSharing(), DURATION, substeps=2, batch=dict(m, b=b, **extra, **hb))
    _assert_passive(res)


def test_power_sharing_is_not_passive_above_the_sampled_bound():
    """The paper's claim without the sampled condition fails: on the bench with an ideal
    sensor, a hand oscillating at 15 Hz at the edge of a unilateral wall gets energy back
    for K = 4 and 8 k_lim (k_lim = 2b/T = 25 N m/rad) although the continuous wall is
    passive and the brake (2 N m) can provide every torque; K = 0.8 k_lim stays passive.
    The motor renders sat(tau_h) (restoring phase: S = 1) and its ZOH creates energy."""
    op = ImpedanceOperator(Sinusoid(0.02, 15.0, 0.11, -math.pi / 2), m_h=1e-5, b_h=0.0, k_h=20.0)
    K = np.array([20.0, 100.0, 200.0])
    res = simulate(BENCH, MOTOR, BRAKE, None, op, UnilateralWall(K=20.0, theta_w=0.1), PowerSharing(),
                   DURATION, substeps=2, batch={"K": K})
    port, scale = _port_energy(res)
    worst = port.min(axis=-1)
    assert worst[0] >= -1e-9 * scale[0]
    assert np.all(worst[1:] < -1e-5)  # J: far beyond rounding (ledger error ~1e-15 J)
    assert np.all(res.ledger_error < 1e-12)
    assert np.all(res.final_ledger["D_brake"][1:] > 0)  # the brake did take part
    s = res.series
    restoring = s["P"] < 0
    assert np.any(restoring[1:] & (np.abs(s["tau_m"][1:]) > 0))


# ---------------------------------------------------------------------------
# 2. energy bounding: the observer stays above the one-sample bound
# ---------------------------------------------------------------------------
@st.composite
def active_spring_runs(draw, controller, stiff_first=False):
    """Random active springs k1 in [0, 30], k2 - k1 in [0.1, 150] N m/rad; with
    ``stiff_first`` member 0 has k2 - k1 in [1.5, 6] k_lim (stiffer than the
    motor may render: tau_sb lags tau_h)."""
    T, m, enc = draw(devices())
    theta_w = draw(st.floats(-0.2, 0.2))
    k_lim = 2 * m["b"] / T
    k1 = draw(_arr(0.0, 30.0))
    k2 = k1 + draw(_arr(0.1, 150.0))
    if stiff_first:
        k2[0] = k1[0] + k_lim[0] * draw(st.floats(1.5, 6.0))
    op, hb = draw(hands(theta_w, depth=(0.02, 0.5)))
    vf = draw(st.sampled_from([None, 50.0, 200.0]))
    res = simulate(Device(J=BENCH.J, b=BENCH.b, T=T), MOTOR, BRAKE, enc, op,
                   ActiveSpring(k1=1.0, k2=2.0, theta_w=theta_w), controller, DURATION, substeps=2,
                   velocity_filter_hz=vf, batch=dict(m, k1=k1, k2=k2, **hb))
    return res, m, T


def _assert_observer_bound(res, m, T):
    s = res.series
    E = s["E"]
    # eq. (11): once E < 0 the motor is off while P < 0 (brake dissipates) and only
    # dissipative while P >= 0, so E cannot decrease while negative ...
    dE = np.diff(E, axis=-1)
    neg = E[..., :-1] < 0
    assert np.all(dE[neg] >= -1e-15 * (1 + np.abs(E[..., :-1][neg])))
    # ... and the one sample in which it crosses zero costs at most tau_max |omega_hat| T
    bound = m["tau_max"] * np.max(np.abs(s["omega_hat"]), axis=-1) * T
    assert np.all(res.min_observer >= -bound * (1 + 1e-12) - 1e-18), (res.min_observer, bound)
    assert np.all(res.min_observer == np.minimum(np.min(E, axis=-1), 0.0))


@settings(max_examples=8, **SETTINGS)
@given(run=active_spring_runs(EnergyBounding()))
def test_energy_bounding_observer_above_one_sample_bound(run):
    """Any active spring (k2 > k1, up to 180 N m/rad), hand, encoder and velocity filter."""
    _assert_observer_bound(*run)


@settings(max_examples=6, **SETTINGS)
@given(run=active_spring_runs(EnergyStiffnessBounding(), stiff_first=True))
def test_energy_stiffness_bounding_observer_above_one_sample_bound(run):
    """Energy + stiffness bounding: the same bound for any active spring, also with
    k2 > k_lim (member 0 always), where tau_sb lags tau_h (eq. 13) and the switch on
    the motor's own power is what keeps the observer from falling while negative."""
    _assert_observer_bound(*run)


# ---------------------------------------------------------------------------
# 3. stiffness bounding: |d tau_m| <= k_lim |d theta*|
# ---------------------------------------------------------------------------
@st.composite
def stiff_runs(draw, controller):
    T, m, enc = draw(devices())
    d = draw(st.sampled_from([0, 0, 1, 2]))
    theta_w = draw(st.floats(-0.2, 0.2))
    kind = draw(st.sampled_from(["wall", "wall", "active", "bilateral"]))
    K = draw(_arr(0.0, 500.0))
    B = draw(_arr(0.0, 0.05)) * (draw(_arr(0, 1)) < 0.5)
    if kind == "wall":
        env, eb = UnilateralWall(K=1.0, theta_w=theta_w), dict(K=K, B=B)
    elif kind == "active":
        env, eb = ActiveSpring(k1=1.0, k2=2.0, theta_w=theta_w), dict(k1=K * draw(_arr(0.0, 1.0)), k2=K)
    else:
        env, eb = SpringDamperWall(K=1.0, theta_w=theta_w), dict(K=K, B=B)
    op, hb = draw(hands(theta_w, bilateral=(kind == "bilateral"), depth=(0.005, 0.3)))
    k_lim = 2 * m["b"] / T
    if draw(st.booleans()):  # an explicit k_lim per member instead of 2b/T
        k_lim = draw(_arr(0.0, 100.0))
        eb["k_lim"] = k_lim
    vf = draw(st.sampled_from([None, 100.0]))
    res = simulate(Device(J=BENCH.J, b=BENCH.b, T=T, delay=d), MOTOR, BRAKE, enc, op, env,
                   controller, DURATION, substeps=2, velocity_filter_hz=vf, batch=dict(m, **eb, **hb))
    return res, k_lim, d


def _stiffness_excess(res, k_lim, d):
    """|tau_m(k) - tau_m(k-1)| - k_lim |theta*(k-d) - theta*(k-d-1)| for k > d (the motor
    applies the command of sample k - d); shape (N, n - d - 1)."""
    s = res.series
    dtm = np.abs(np.diff(s["tau_m"], axis=-1))[:, d:]
    dth = np.abs(np.diff(s["theta_q"], axis=-1))
    dth = dth[:, :dth.shape[1] - d]
    return dtm - k_lim[:, None] * dth


@settings(max_examples=8, **SETTINGS)
@given(run=stiff_runs(StiffnessBounding()))
def test_stiffness_bounding_never_exceeds_k_lim(run):
    """The motor's torque changes by at most k_lim |dtheta*| (eq. 13), except where it drops to
    the rendered wall torque (S <= 1: tau_sb may not stay beyond tau_h) or to 0 (release reset):
    there |tau_m| only decreases (StiffnessBounding docstring)."""
    res, k_lim, d = run
    s = res.series
    exc = _stiffness_excess(res, k_lim, d)
    tm = s["tau_m"][:, d + 1:]
    tm_prev = s["tau_m"][:, d:-1]
    th = s["tau_h"][:, 1:s["tau_h"].shape[1] - d]  # the reference each command of tm answered
    tmax = res.params["tau_max"][:, None]
    to_wall = (tm == np.clip(th, -tmax, tmax)) | ((th == 0) & (tm == 0))
    over = exc > 1e-12
    assert np.all(to_wall[over]), np.max(np.where(to_wall, -np.inf, exc))
    assert np.all(np.abs(tm[over]) <= np.abs(tm_prev[over]))
    assert np.all(np.abs(s["tau_m"]) <= tmax * (1 + 1e-15))


@settings(max_examples=6, **SETTINGS)
@given(run=stiff_runs(EnergyStiffnessBounding()))
def test_energy_stiffness_bounding_k_lim_between_energy_switches(run):
    """With the energy switch and the release reset: where the observer of the previous
    sample is negative, the motor is off if P < 0 and never injects energy
    (tau_m omega_hat <= 0) otherwise; where tau_h = 0 the motor is off. At every other
    pair of consecutive samples the stiffness bound holds."""
    res, k_lim, d = run
    s = res.series
    n = s["E"].shape[-1]
    E_prev = np.concatenate([np.zeros((N, 1)), s["E"][:, :-1]], axis=1)  # E before sample k's update
    # the motor applies sample k's command at k + d
    tm = s["tau_m"][:, d:]
    neg, P, om, th = E_prev[:, :n - d] < 0, s["P"][:, :n - d], s["omega_hat"][:, :n - d], s["tau_h"][:, :n - d]
    assert np.all(tm[neg & (P < 0)] == 0.0)             # eq. (11)
    assert np.all(tm[neg] * om[neg] <= 0.0)             # motor's port power >= 0 while E < 0
    assert np.all(tm[th == 0] == 0.0)                   # release reset
    # pairs (k-1, k) of controller samples that touch a sample where the switch or the
    # reset may have forced tau_m = 0
    forced = np.zeros((N, n), dtype=bool)
    forced[:, :n - d] = (tm == 0.0) & (neg | (th == 0))
    sw = forced[:, 1:] | forced[:, :-1]
    exc = _stiffness_excess(res, k_lim, d)
    exc = np.where(sw[:, :exc.shape[1]], -np.inf, exc)
    # a drop to the rendered wall torque (S <= 1, StiffnessBounding docstring) may be faster
    tmax = res.params["tau_max"][:, None]
    tm1, tm0 = s["tau_m"][:, d + 1:], s["tau_m"][:, d:-1]
    drop = (tm1 == np.clip(s["tau_h"][:, 1:n - d], -tmax, tmax)) & (np.abs(tm1) <= np.abs(tm0))
    exc = np.where(drop, -np.inf, exc)
    assert np.max(exc) <= 1e-12, np.max(exc)
