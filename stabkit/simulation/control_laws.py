"""The controllers' laws, each in two forms side by side: numpy (batched) and numba (one member).

For each controller of :mod:`stabkit.models.controllers` the numpy form
(``*_np``, arrays of shape (n,), used by the reference engine
:mod:`stabkit.simulation.engine_numpy`) is followed by the numba form
(``*_nb``, scalars, ``@njit(inline="always")``, used by the JIT kernels):
the two must compute the same expressions in the same order, so that both
engines give the same bits (tests/test_sim_bit_identity.py); a change to one
is seen next to the other. :func:`control_step` and :func:`control`
dispatch on the :class:`~stabkit.models.codes.ControllerCode`.

Notation (paper sec. 3-4): P = -tau_h omega_hat (power into the interface),
sigma = 1 if P < 0 else 0 (eq. 9), beta = min(|tau_h|, tau_sat)/|tau_h|
with beta = 1 at tau_h = 0 (eq. 8), S the share of tau_h rendered by the
motor, the rest (1 - S) tau_h by the brake; E the energy observer of sec. 4.1.

The numba kernels inline these functions; numba's on-disk cache does not see
a change here, so after editing this module clear the kernels' cache files
(``stabkit/simulation/__pycache__/*.nbi``, ``*.nbc``).
"""
from __future__ import annotations

import numpy as np

from ..models.codes import ControllerCode as C
from ..models.codes import ObserverKind as O
from ._jit import JIT, clip, njit, sgn

__all__ = ["control_step", "control", "observe_np", "observe_nb"]


# ------------------------------------------------- eq. (8): beta, the unsaturation ratio
def beta_np(tau_h, tau_sat):
    """Paper eq. (8), with beta = 1 at tau_h = 0."""
    a = np.abs(tau_h)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(a > 0, np.minimum(a, tau_sat) / np.where(a > 0, a, 1.0), 1.0)


@njit(inline="always", **JIT)
def beta_nb(tau, sat):
    """Paper eq. (8), beta = 1 at tau = 0."""
    a = abs(tau)
    if a > 0.0:
        return min(a, sat) / a
    return 1.0


# ------------------------------------------------- MotorOnly, BrakeOnly, BrakeDamping (paper Fig. 2, sec. 2)
def direct_np(code, tau_h, om, P, p):
    """Motor renders tau_h (brake off, or B_brake |omega_hat|); or the brake alone |tau_h| while P >= 0."""
    if code == C.BRAKE_ONLY:
        return (np.zeros_like(tau_h), np.where(P >= 0, np.abs(tau_h), 0.0), np.zeros_like(tau_h),
                np.where((P >= 0) | (tau_h == 0), 1.0, 0.0))
    ub = p["B_brake"] * np.abs(om) if code == C.BRAKE_DAMPING else np.zeros_like(tau_h)
    return tau_h.copy(), ub, np.ones_like(tau_h), beta_np(tau_h, p["tau_max"])


@njit(inline="always", **JIT)
def direct_nb(code, tau_h, om, P, B_brake, tau_max, full):
    """As :func:`direct_np`; alpha (logged only) is computed only if ``full``."""
    alpha = 0.0
    if code == C.BRAKE_ONLY:
        ub = abs(tau_h) if P >= 0.0 else 0.0
        alpha = 1.0 if (P >= 0.0 or tau_h == 0.0) else 0.0
        return 0.0, ub, 0.0, alpha
    ub = B_brake * abs(om) if code == C.BRAKE_DAMPING else 0.0
    if full:
        alpha = beta_nb(tau_h, tau_max)
    return tau_h, ub, 1.0, alpha


# ------------------------------------------------- PowerSharing eq. (8)-(10), EnergyBounding eq. (11)-(12)
def sharing_np(code, tau_h, sigma, E, tau_sat):
    """S = beta (1 - sigma) + sigma (eq. 10); with E < 0 the motor's share drops to beta (1 - sigma) (eq. 11)."""
    beta = beta_np(tau_h, tau_sat)
    alpha = sigma * (beta - 1.0) + 1.0  # eq. (12)
    S = beta * (1.0 - sigma) + sigma  # eq. (10)
    if code == C.ENERGY_BOUNDING:
        S = np.where(E >= 0, S, beta * (1.0 - sigma))  # eq. (11)
    return S * tau_h, np.abs((1.0 - S) * tau_h), S, alpha


@njit(inline="always", **JIT)
def sharing_nb(code, tau_h, sigma, E, tau_sat):
    """As :func:`sharing_np`."""
    beta = beta_nb(tau_h, tau_sat)
    alpha = sigma * (beta - 1.0) + 1.0  # eq. (12)
    S = beta * (1.0 - sigma) + sigma  # eq. (10)
    if code == C.ENERGY_BOUNDING and not (E >= 0.0):
        S = beta * (1.0 - sigma)  # eq. (11)
    return S * tau_h, abs((1.0 - S) * tau_h), S, alpha


# ------------------------------------------------- StiffnessBounding eq. (13)-(14), EnergyStiffnessBounding
def bound_np(tau_h, dth, prev, h_prev, k_lim):
    """The motor's share tau_sb(k) of eq. (13) from tau_sb(k-1) = ``prev`` and tau_h(k-1) = ``h_prev``.

    As the StiffnessBounding docstring states: tau_sb moves towards tau_h by
    at most k_lim |dtheta*| (eq. 13 without the division), except while
    unloading a stiff environment (moving with the push of tau_h,
    tau_h dtheta* > 0, whose torque fell by more than k_lim |dtheta*| since
    the last sample: eq. 13's stiffness above k_lim), where tau_sb goes back
    along k_lim towards 0 (at most k_lim |dtheta*|, not past 0). Then on
    tau_h's side |tau_sb| <= |tau_h| (S = tau_sb / tau_h <= 1), and
    tau_sb = 0 where tau_h = 0 (release reset).
    """
    step = k_lim * np.abs(dth)
    D = tau_h - prev
    tsb = prev + np.sign(D) * np.minimum(np.abs(D), step)  # eq. (13) without division
    stiff = (tau_h * dth > 0) & (prev * tau_h >= 0) & (np.sign(tau_h) * (h_prev - tau_h) > step)
    tsb = np.where(stiff, prev - np.sign(prev) * np.minimum(step, np.abs(prev)), tsb)
    tsb = np.where((tsb * tau_h > 0) & (np.abs(tsb) > np.abs(tau_h)), tau_h, tsb)  # S <= 1
    return np.where(tau_h == 0, 0.0, tsb)  # release reset


@njit(inline="always", **JIT)
def bound_nb(tau_h, dth, prev, h_prev, k_lim):
    """As :func:`bound_np`, for one member."""
    step = k_lim * abs(dth)
    D = tau_h - prev
    tsb = prev + sgn(D) * min(abs(D), step)  # eq. (13) without division
    if tau_h * dth > 0.0 and prev * tau_h >= 0.0 and sgn(tau_h) * (h_prev - tau_h) > step:  # stiff unloading
        tsb = prev - sgn(prev) * min(step, abs(prev))
    if tsb * tau_h > 0.0 and abs(tsb) > abs(tau_h):  # S <= 1
        tsb = tau_h
    if tau_h == 0.0:  # release reset
        tsb = 0.0
    return tsb


def stiffness_np(code, tau_h, om, dth, P, sigma, E, st, p):
    """tau_sb from :func:`bound_np` (eq. 13), the motor renders sat(tau_sb) (eq. 14), the brake the rest
    where it opposes the motion; updates ``st["tau_sb"]``."""
    esb = code == C.ENERGY_STIFFNESS_BOUNDING
    tau_sat = p["tau_sat"]
    st["tau_sb"] = tsb = bound_np(tau_h, dth, st["tau_sb"], st["tau_prev"], p["k_lim"])
    st["tau_prev"] = tau_h.copy()  # stiffness bounding keeps tau_h(k-1) there
    um = np.clip(tsb, -tau_sat, tau_sat)  # beta(eq. 14) * tau_h
    diff = tau_h - um
    opp = np.where(om == 0, np.abs(diff), np.maximum(0.0, -np.sign(om) * diff))
    ub = np.where(P >= 0, opp, 0.0)
    if esb:
        # eq. (11) switch, extended to the motor's own port power -um omega_hat:
        # while E < 0 the motor is off if the environment restores (P < 0, paper)
        # or if its stiffness-bounded command would inject energy (um omega_hat > 0)
        off = (E < 0) & ((P < 0) | (um * om > 0))
        um = np.where(off, 0.0, um)
        ub = np.where(off, np.abs(tau_h), ub)
    a = np.abs(tau_h)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = np.where(tau_h != 0, um / np.where(tau_h != 0, tau_h, 1.0), 1.0)
        b14 = np.where(a > 0, np.minimum(np.abs(st["tau_sb"]), tau_sat) / np.where(a > 0, a, 1.0), 1.0)
    return um, ub, S, sigma * (b14 - 1.0) + 1.0


@njit(inline="always", **JIT)
def stiffness_nb(code, tau_h, om, dth, P, sigma, E, tsb, hprev, tau_sat, k_lim, full):
    """As :func:`stiffness_np` (``hprev`` = tau_h(k-1)); returns ``(um, ub, S, alpha, tau_sb)``, S and alpha
    only if ``full``."""
    tsb = bound_nb(tau_h, dth, tsb, hprev, k_lim)
    um = clip(tsb, -tau_sat, tau_sat)  # eq. (14)
    diff = tau_h - um
    if om == 0.0:
        opp = abs(diff)
    else:
        opp = max(0.0, -sgn(om) * diff)
    ub = opp if P >= 0.0 else 0.0
    if code == C.ENERGY_STIFFNESS_BOUNDING and E < 0.0 and (P < 0.0 or um * om > 0.0):  # eq. (11) + port power
        um = 0.0
        ub = abs(tau_h)
    S = 0.0
    alpha = 0.0
    if full:
        S = um / tau_h if tau_h != 0.0 else 1.0
        a = abs(tau_h)
        b14 = min(abs(tsb), tau_sat) / a if a > 0.0 else 1.0
        alpha = sigma * (b14 - 1.0) + 1.0
    return um, ub, S, alpha, tsb


# ------------------------------------------------- Hannaford & Ryu 2002 passivity controller
def passivity_np(tau_h, om, dth, T, E, st, p):
    """Observer of the energy that entered through the motor port during the last sample (the torque the
    motor held during it, ``st["tau_held"]``, x quantized displacement); while it is negative a variable
    damper alpha dissipates it. Updates ``st``.

    The held torque is the delay line's output, not this law's previous command: with a delay d (and a
    fractional t_f) the torque held during the last sample was computed d samples earlier (a mix of two
    commands), and pairing the displacement with the wrong torque makes the observer blind to the delay's
    energy (Hannaford & Ryu 2002 pair each displacement with the force applied during it).
    """
    E1 = E - st["tau_held"] * dth
    need = (E1 < 0) & (om != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        damp = np.where(need, -E1 / (T * np.where(om != 0, om, 1.0) ** 2), 0.0)
    um = tau_h - damp * om
    st["E"] = E1
    st["tau_prev"] = np.clip(um, -p["tau_max"], p["tau_max"])
    return um, np.zeros_like(tau_h), np.ones_like(tau_h), damp  # alpha: the PC's damper [N m s/rad]


@njit(inline="always", **JIT)
def passivity_nb(tau_h, om, dth, T, E, theld, tau_max):
    """As :func:`passivity_np` (``theld``: the torque held during the last sample); returns
    ``(um, ub, S, alpha, E, tau_prev)``."""
    E1 = E - theld * dth
    if E1 < 0.0 and om != 0.0:
        damp = -E1 / (T * (om * om))
    else:
        damp = 0.0
    um = tau_h - damp * om
    return um, 0.0, 1.0, damp, E1, clip(um, -tau_max, tau_max)


# ------------------------------------------------- Kim & Ryu 2004 energy bounding
# G(k), the energy the held torque gives the shaft during the last sample beyond the trapezoid of the law's
# own torques, (tau_held(k-1) - (tau(k) + tau(k-1))/2) dtheta(k), is bounded by the reservoir plus the least
# the physical damping dissipates, b_eff dtheta^2 / T (Kim & Ryu 2004, "Energy bounding algorithm based on
# passivity theorem for stable haptic interaction control", HAPTICS'04). Without delay tau_held(k-1) =
# tau(k-1) and G = -(1/2) (tau(k) - tau(k-1)) dtheta; with a delay the held torque was computed d samples
# earlier (a mix of two with a fractional delay) and the extra G0 = (tau_held - tau(k-1)) dtheta counts the
# delay's energy, so that an empty reservoir bounds a spring at 2 b_eff / ((2d + 1) T), the passive limit of
# a delayed spring (Colgate & Schenkel 1997), with b_eff = b.
def kim_ryu_np(tau_h, dth, T, E, st, p):
    """The torque change is limited so that the energy G the held torque generates stays within the stored
    energy plus b_eff dtheta^2 / T. Updates ``st`` (``tau_prev``: the law's last torque; ``tau_held``: the
    torque the motor held during the last sample; ``q``: the encoder step)."""
    prev = st["tau_prev"]
    G0 = (st["tau_held"] - prev) * dth  # the delay's share (0 without delay)
    delayed = G0 != 0
    Dt = tau_h - prev
    G = np.where(delayed, G0 - 0.5 * Dt * dth, -0.5 * Dt * dth)
    avail = E + p["b_eff"] * dth * dth / T
    over = G > avail
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(over & ~delayed, avail / np.where(over, G, 1.0), 1.0)
        Dt = np.where(over & delayed, 2.0 * (G0 - avail) / np.where(delayed, dth, 1.0), Dt * scale)
    Dt = _rest_np(prev, Dt, dth, E, p["b_eff"], st["q"], T)
    um = np.clip(prev + Dt, -p["tau_max"], p["tau_max"])
    G = np.where(delayed, G0 - 0.5 * (um - prev) * dth, -0.5 * (um - prev) * dth)
    st["E"] = np.maximum(avail - G, 0.0)
    st["tau_prev"] = um
    return um, np.zeros_like(tau_h), np.ones_like(tau_h), beta_np(tau_h, p["tau_max"])


def _rest_np(prev, Dt, dth, E, b_eff, q, T):
    """The torque change when the encoder saw no motion (dtheta* = 0, so G = 0 says nothing).

    An ideal sensor (q = 0) reads 0 only at rest, where no torque change does
    work: Kim & Ryu's bound lets it through (a spring released at rest is
    rendered). A quantizing encoder reads 0 while the shaft creeps within a
    count, and a backlog released at once would do work in the next count's
    motion: a growth of |tau| is let through only as far as the reservoir and
    the damping pay for one count, |d tau| <= 2 (E + b_eff q^2 / T) / q
    (our choice), so that a spring is still rendered from rest.
    """
    grow = (dth == 0) & (np.abs(prev + Dt) > np.abs(prev)) & (q > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = 2.0 * (E + b_eff * q * q / T) / np.where(q > 0, q, 1.0)
    return np.where(grow, np.clip(Dt, -cap, cap), Dt)


@njit(inline="always", **JIT)
def kim_ryu_nb(tau_h, dth, T, E, tprev, theld, q, b_eff, tau_max, full):
    """As :func:`kim_ryu_np`; returns ``(um, ub, S, alpha, E, tau_prev)``."""
    prev = tprev
    G0 = (theld - prev) * dth
    delayed = G0 != 0.0
    Dt = tau_h - prev
    G = G0 - 0.5 * Dt * dth if delayed else -0.5 * Dt * dth
    avail = E + b_eff * dth * dth / T
    if G > avail:
        if delayed:
            Dt = 2.0 * (G0 - avail) / dth
        else:
            Dt = Dt * (avail / G)
    if dth == 0.0 and abs(prev + Dt) > abs(prev) and q > 0.0:
        cap = 2.0 * (E + b_eff * q * q / T) / q
        Dt = clip(Dt, -cap, cap)
    um = clip(prev + Dt, -tau_max, tau_max)
    G = G0 - 0.5 * (um - prev) * dth if delayed else -0.5 * (um - prev) * dth
    alpha = beta_nb(tau_h, tau_max) if full else 0.0
    return um, 0.0, 1.0, alpha, max(avail - G, 0.0), um


# ------------------------------------------------- the energy observer (paper sec. 4.1)
# The engines call it after the delay line, with the torques the actuators hold over the sample (the delay
# line's output, a mix of two commands with a fractional delay), not the commands just computed: with a
# delay those reach the actuators d samples later. Without delay the two are the same numbers.
# The paper's form pairs those torques, held over [kT, (k+1)T), with omega_hat(k), the velocity of the
# samples before kT; the displacement form (EnergyBounding.observer) pairs them with the next sample's
# encoder displacement, over which they are held (models/controllers.py, EnergyBounding, says why).
def observer_np(E, um, ub, om, sigma, T, p):
    """E(k+1) = E(k) - (sat(um) + tau_b sigma) omega_hat T: logged for every hybrid controller, used by
    EnergyBounding and EnergyStiffnessBounding (um, ub: the motor and brake torques held from kT)."""
    um_s = np.clip(um, -p["tau_max"], p["tau_max"])
    tb = -np.sign(om) * np.minimum(ub, p["brake_tau_max"])
    return E - (um_s + tb * sigma) * om * T


@njit(inline="always", **JIT)
def observer_nb(E, um, ub, om, sigma, T, tau_max, btmax):
    """As :func:`observer_np`."""
    um_s = clip(um, -tau_max, tau_max)
    tb = -sgn(om) * min(ub, btmax)
    return E - (um_s + tb * sigma) * om * T


def displacement_np(E, um_l, cb_l, dth):
    """E(k) = E(k-1) - [tau_m(k-1) dtheta*(k) - sigma |tau_b|(k-1) |dtheta*(k)|]: each torque paired with the
    encoder displacement over the sample it was held (``EnergyBounding(observer="displacement")``; Hannaford &
    Ryu 2002 pair the motor's torque so, :func:`passivity_np`). ``um_l``: the motor torque held over the last
    sample (saturated), ``cb_l``: the brake magnitude held then, times its sigma (the brake credited)."""
    return E - (um_l * dth - cb_l * np.abs(dth))


@njit(inline="always", **JIT)
def displacement_nb(E, um_l, cb_l, dth):
    """As :func:`displacement_np`."""
    return E - (um_l * dth - cb_l * abs(dth))


def observe_np(code, obs, st, tau_h, om, dth, um_h, ub_h, T, p):
    """The sec. 4.1 observer's update for the controllers that use it (not Hannaford-Ryu, Kim-Ryu).

    Parameters
    ----------
    code : ControllerCode
    obs : ObserverKind
        The observer's form: the paper's (:func:`observer_np`) or the
        displacement form (:func:`displacement_np`).
    st : dict of ndarray
        Controller state; ``st["E"]`` is updated in place, and for the
        displacement form ``st["obs_um"]``, ``st["obs_ub"]`` (the torques held
        over this sample, paired with the next sample's displacement).
    tau_h, om, dth : ndarray
        Reference torque, estimated velocity (sigma of eq. 9) and quantized
        position increment of this sample.
    um_h, ub_h : ndarray
        The motor command and brake magnitude held over this sample (the
        delay line's output; a mix of two commands with a fractional delay).
    T : float
        Sampling period.
    p : dict of ndarray
        Parameters (``tau_max``, ``brake_tau_max``).

    Returns
    -------
    None
    """
    if code in (C.PASSIVITY_CONTROLLER, C.KIM_RYU):
        return
    P = -tau_h * om
    sigma = (P < 0).astype(float)
    if obs == O.DISPLACEMENT:
        st["E"] = displacement_np(st["E"], st["obs_um"], st["obs_ub"], dth)
        st["obs_um"] = np.clip(um_h, -p["tau_max"], p["tau_max"])
        st["obs_ub"] = sigma * np.minimum(ub_h, p["brake_tau_max"])
        return
    st["E"] = observer_np(st["E"], um_h, ub_h, om, sigma, T, p)


@njit(inline="always", **JIT)
def observe_nb(code, obs, E, um_l, cb_l, tau_h, om, dth, um_h, ub_h, T, tau_max, btmax):
    """As :func:`observe_np`; returns ``(E, um_l, cb_l)``, the last two the torques the displacement form pairs
    with the next sample's displacement (unchanged by the paper's form)."""
    if code == C.PASSIVITY_CONTROLLER or code == C.KIM_RYU:
        return E, um_l, cb_l
    P = -tau_h * om
    sigma = 1.0 if P < 0.0 else 0.0
    if obs == O.DISPLACEMENT:
        return displacement_nb(E, um_l, cb_l, dth), clip(um_h, -tau_max, tau_max), sigma * min(ub_h, btmax)
    return observer_nb(E, um_h, ub_h, om, sigma, T, tau_max, btmax), um_l, cb_l


# ------------------------------------------------- dispatch
def control_step(code, tau_h, om, dth, T, st, p):
    """One controller sample for all members (numpy).

    Parameters
    ----------
    code : ControllerCode
    tau_h, om, dth : ndarray
        Reference torque, estimated velocity, quantized position increment.
    T : float
        Sampling period.
    st : dict of ndarray
        Controller state: ``E`` (observer), ``tau_sb``, ``tau_prev`` (the law's
        last torque; stiffness bounding keeps tau_h(k-1) there), ``tau_held`` (the torque the motor held during the last
        sample, set by the engine from the delay line), ``q`` (encoder step);
        updated in place. The sec. 4.1 observer is updated by the engine
        afterwards (:func:`observe_np`), with the torques actually applied.
    p : dict of ndarray
        Parameters: ``tau_sat``, ``k_lim``, ``B_brake``, ``b_eff``,
        ``tau_max`` (motor), ``brake_tau_max``.

    Returns
    -------
    um, ub, S, alpha : ndarray
        Motor torque request (before the motor's saturation) [N m], brake
        magnitude request [N m] (>= 0), sharing variable and unsaturation ratio.
    """
    P = -tau_h * om
    sigma = (P < 0).astype(float)
    E = st["E"]
    if code in (C.MOTOR_ONLY, C.BRAKE_ONLY, C.BRAKE_DAMPING):
        um, ub, S, alpha = direct_np(code, tau_h, om, P, p)
    elif code in (C.POWER_SHARING, C.ENERGY_BOUNDING):
        um, ub, S, alpha = sharing_np(code, tau_h, sigma, E, p["tau_sat"])
    elif code in (C.STIFFNESS_BOUNDING, C.ENERGY_STIFFNESS_BOUNDING):
        um, ub, S, alpha = stiffness_np(code, tau_h, om, dth, P, sigma, E, st, p)
    elif code == C.PASSIVITY_CONTROLLER:
        return passivity_np(tau_h, om, dth, T, E, st, p)
    elif code == C.KIM_RYU:
        return kim_ryu_np(tau_h, dth, T, E, st, p)
    else:  # pragma: no cover - codes are validated by build_setup()
        raise ValueError(code)
    ub = np.maximum(ub, 0.0)
    return um, ub, S, alpha


@njit(inline="always", **JIT)
def control(code, tau_h, om, dth, T, E, tsb, tprev, tau_sat, k_lim, B_brake, b_eff, tau_max, btmax, full, theld, q):
    """One controller sample for one member (numba): :func:`control_step` on scalars.

    ``theld``: the torque the motor held during the last sample (the delay
    line's output); ``q``: the encoder step. Returns ``(um, ub, S, alpha, E,
    tau_sb, tau_prev)``; E is the Hannaford-Ryu or Kim-Ryu observer, the
    sec. 4.1 observer is updated afterwards (:func:`observe_nb`). With ``full=False``
    the logged-only outputs S and alpha are not computed (returned as 0)
    where they cost a division; um, ub and the controller state are the same.
    """
    P = -tau_h * om
    sigma = 1.0 if P < 0.0 else 0.0
    if code == C.PASSIVITY_CONTROLLER:
        um, ub, S, alpha, E, tprev = passivity_nb(tau_h, om, dth, T, E, theld, tau_max)
        return um, ub, S, alpha, E, tsb, tprev
    if code == C.KIM_RYU:
        um, ub, S, alpha, E, tprev = kim_ryu_nb(tau_h, dth, T, E, tprev, theld, q, b_eff, tau_max, full)
        return um, ub, S, alpha, E, tsb, tprev
    if code == C.POWER_SHARING or code == C.ENERGY_BOUNDING:
        um, ub, S, alpha = sharing_nb(code, tau_h, sigma, E, tau_sat)
    elif code == C.STIFFNESS_BOUNDING or code == C.ENERGY_STIFFNESS_BOUNDING:
        um, ub, S, alpha, tsb = stiffness_nb(code, tau_h, om, dth, P, sigma, E, tsb, tprev, tau_sat, k_lim, full)
        tprev = tau_h  # stiffness bounding keeps tau_h(k-1) in tau_prev
    else:
        um, ub, S, alpha = direct_nb(code, tau_h, om, P, B_brake, tau_max, full)
    ub = max(ub, 0.0)
    return um, ub, S, alpha, E, tsb, tprev
