"""One sample of the closed loop, for one member: the phases shared by the numba kernels.

The general kernel (:mod:`stabkit.simulation.kernel_numba`) runs every phase
below; the dedicated wall kernel (:mod:`stabkit.simulation.kernel_wall`) runs
them in its own sample loop, all but the few it writes by hand for speed (its
module docstring says which and why). The
phases, in the order the numpy engine runs them: the encoder and the velocity estimate (:func:`sense`), the
environment (:func:`lti_short`, :func:`unilateral`, :func:`active_spring`),
the control law (:func:`stabkit.simulation.control_laws.control`), the
delayed and held actuator commands (:func:`delay_line`, :func:`actuators`),
the bookkeeping of the summaries (:func:`bookkeep`), the events
(:func:`log_events`), the series (:func:`record`), the divergence reason
(:func:`why_diverged`) and the final summaries (:func:`store`). Each is an
``@njit(inline="always")`` function of scalars that returns scalars (a tuple
unpacked at once, which compiles to registers), so that the kernels share the
arithmetic, and the numpy engine's order of operations, to the last bit, at
no cost; only the between-sample integration differs (the wall kernel's
shape needs no sub-steps, friction or operator). The event flags are the one
piece of state kept in a small array (they change rarely and are not
touched at all in a sweep's summaries-only run).

numba's on-disk cache of a kernel does not see a change in this module:
clear the cache files (``__pycache__/*.nbi``, ``*.nbc``) after editing it.
"""
from __future__ import annotations

import numpy as np

from ..models.codes import EventKind as EV
from ..models.codes import Why
from ._jit import JIT, clip, njit, sgn

# event state of a member (``log_events``): previous flags and the last nonzero velocity sign
PF_CONTACT, PF_MSAT, PF_BRAKE, PF_E, PF_P, PF_SIGN = range(6)
N_PF = 6
# summaries (rows of ``summ``) and ledger (rows of ``fled``, LEDGER order of result.py)
S_ALIVE, S_DIVAT, S_MINW, S_MINEM, S_MINE, S_MAXPEN, S_TLO, S_THI, S_LEDERR, S_KE0, S_WHY, S_XPRE, S_WMT, S_WOT = range(14)
N_SUMM = 14
L_WOP, L_WM, L_DB, L_DV, L_DC, L_KE, L_U = range(7)


@njit(inline="always", **JIT)
def quantize(th, q, qinv, rnd):
    """q floor(th/q + 1/2) (rnd) or q floor(th/q), bit-identical to the numpy engine.

    th * (1/q) differs from th / q by at most a few ulps, so its floor is the
    same unless the argument lies within a few ulps of an integer; only then
    is the (slow, latency-bound) division done.
    """
    y = th * qinv + 0.5 if rnd else th * qinv
    n = np.floor(y)
    margin = 1e-9 + 1e-14 * abs(y)
    if y - n < margin or (n + 1.0) - y < margin or not np.isfinite(y):
        n = np.floor(th / q + 0.5) if rnd else np.floor(th / q)
    return q * n


@njit(inline="always", **JIT)
def first_reading(th, noquant, rnd, q):
    """The encoder's reading of the initial position (the numpy engine's division form)."""
    if noquant:
        return th
    if rnd:
        return q * np.floor(th / q + 0.5)
    return q * np.floor(th / q)


@njit(inline="always", **JIT)
def sense(k, th, thq_prev, om_hat, noquant, q, qinv, rnd, a_f, T):
    """Reading theta*(k), its increment and the (filtered) backward-difference velocity omega_hat(k).

    Returns ``(theta*, dtheta*, omega_hat)``; at k = 0 both the increment and
    the velocity are 0. (Caching dtheta*/T, since an encoder gives few
    distinct increments, measured slower in the wall kernel: the branch
    mispredicts where the reading changes every few samples.)
    """
    thq = th if noquant else quantize(th, q, qinv, rnd)
    if k == 0:
        return thq, 0.0, 0.0
    dth = thq - thq_prev
    return thq, dth, a_f * om_hat + (1.0 - a_f) * (dth / T)


@njit(inline="always", **JIT)
def lti_start(x0, n0, n1, d0, d1, m):
    """Rest state of an LTI environment of order m <= 2 at x0: ``(x(k-1), y(k-1), d0 == 1)``."""
    if m == 2:
        ds = (0.0 + d0) + d1
        ns = (0.0 + n0) + n1
    else:
        ds = 0.0 + d0
        ns = 0.0 + n0
    dc = ns / ds if abs(ds) > 1e-300 else 0.0
    return x0, dc * x0, d0 == 1.0


@njit(inline="always", **JIT)
def lti_short(x, x1, y1, n0, n1, d0, d1, m, den_one):
    """Output y(k) of an LTI environment of order m <= 2 (z^-1 coefficients n, d); tau_h = -y."""
    if m == 2:
        y = n0 * x + n1 * x1
        y = y - d1 * y1
    else:
        y = n0 * x
    if not den_one:
        y = y / d0
    return y


@njit(inline="always", **JIT)
def unilateral(x, side, K, B, om_hat):
    """Spring-damper on one side of the wall: ``(tau_h, contact)``."""
    contact = side * x > 0.0
    return (-K * x - B * om_hat if contact else 0.0), contact


@njit(inline="always", **JIT)
def active_spring(x, side, k1, k2, om_hat, kchoice):
    """k1 while compressing, k2 while decompressing (kept at rest): ``(tau_h, contact, kchoice)``."""
    pen = side * x > 0.0
    sv = side * om_hat
    if sv > 0.0:
        kchoice = k1
    elif sv < 0.0:
        kchoice = k2
    if not pen:
        kchoice = k1
    return (-kchoice * x if pen else 0.0), pen, kchoice


@njit(inline="always", **JIT)
def delay1(buf, slot, d, u):
    """A command applied d > 0 samples after it was computed: ``(u_applied, next slot)``."""
    buf[slot] = u
    slot = slot + 1 if slot < d else 0  # (k + 1) mod (d + 1) == (k - d) mod (d + 1)
    return buf[slot], slot


@njit(inline="always", **JIT)
def delay_line(buf_um, buf_ub, slot, d, um, ub):
    """Commands applied d samples after they were computed: ``(um_applied, ub_applied, next slot)``."""
    if d == 0:
        return um, ub, slot
    um_a, _ = delay1(buf_um, slot, d, um)
    ub_a, slot = delay1(buf_ub, slot, d, ub)
    return um_a, ub_a, slot


@njit(inline="always", **JIT)
def actuators(um_a, ub_a, tmax, has_brake, btmax, resid):
    """Held motor command (saturated) and the brake's friction limit: ``(tau_cmd, F_brake)``."""
    Fb = max(min(ub_a, btmax), resid) if has_brake else 0.0
    return clip(um_a, -tmax, tmax), Fb


@njit(inline="always", **JIT)
def ledger_residual(KE, KE0, W_op, W_m, D_b, D_v, D_c):
    """KE - KE(0) - (W_operator + W_motor - D_brake - D_viscous - D_coulomb): rounding only."""
    return KE - KE0 - (W_op + W_m - D_b - D_v - D_c)


@njit(inline="always", **JIT)
def bookkeep(k, tail_start, th, thw, side, has_env, res, E, W_op, W_m,
             lerr, min_W, min_Em, min_E, max_pen, tlo, thi, xpre, wm_t, wo_t):
    """Running summaries at kT; returns them updated, in the order they were given.

    Ledger error, minima of the operator's work, of the motor's port energy
    and of the observer, largest penetration, the tail's range of theta, and
    the runaway test's values (farthest |theta - theta_w| up to the tail's
    first sample, W_motor and W_operator there).
    """
    if not abs(res) <= lerr:  # a NaN residual stays visible (max() would drop it)
        lerr = abs(res)
    min_W = min(min_W, W_op)
    min_Em = min(min_Em, -W_m)
    min_E = min(min_E, E)
    if has_env:
        max_pen = max(max_pen, side * (th - thw))
    if k >= tail_start:
        tlo = min(tlo, th)
        thi = max(thi, th)
    if k <= tail_start:
        xpre = max(xpre, abs(th - thw))
        if k == tail_start:
            wm_t = W_m
            wo_t = W_op
    return lerr, min_W, min_Em, min_E, max_pen, tlo, thi, xpre, wm_t, wo_t


@njit(**JIT)
def event(ev_t, ev_c, ev_n, i, t, code, maxev):
    """Append event ``code`` at time t to member i's buffer (dropped beyond maxev)."""
    n = ev_n[i]
    if n < maxev:
        ev_t[i, n] = t
        ev_c[i, n] = code
        ev_n[i] = n + 1


@njit(inline="always", **JIT)
def _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, j, cur, on, off):
    """An event where the flag changes (or is on at the first sample); remembers the flag."""
    if alive and ((first and cur) or (not first and cur != (pf[j] != 0.0))):
        event(ev_t, ev_c, ev_n, i, tk, on if cur else off, maxev)
    pf[j] = 1.0 if cur else 0.0


@njit(inline="always", **JIT)
def log_events(ev_t, ev_c, ev_n, i, k, tk, alive, maxev, pf, contact, um, tsat_lo, tmax, ub, E, P, om_hat):
    """Contact, motor saturation, brake, observer sign and power sign changes; velocity reversals."""
    first = k == 0
    msat = (abs(um) >= tsat_lo) and (tmax > 0.0) and (um != 0.0)
    _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, PF_CONTACT, contact, EV.CONTACT, EV.RELEASE)
    _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, PF_MSAT, msat, EV.MOTOR_SATURATED,
          EV.MOTOR_UNSATURATED)
    _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, PF_BRAKE, ub > 1e-12, EV.BRAKE_ON, EV.BRAKE_OFF)
    _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, PF_E, E < 0.0, EV.OBSERVER_NEGATIVE,
          EV.OBSERVER_NONNEGATIVE)
    _flag(ev_t, ev_c, ev_n, i, tk, first, alive, maxev, pf, PF_P, P < 0.0, EV.POWER_NEGATIVE,
          EV.POWER_NONNEGATIVE)
    sg = sgn(om_hat)
    if sg != 0.0:
        if pf[PF_SIGN] != 0.0 and sg != pf[PF_SIGN] and alive:
            event(ev_t, ev_c, ev_n, i, tk, EV.REVERSAL, maxev)
        pf[PF_SIGN] = sg


@njit(inline="always", **JIT)
def record(rec, i, r, th, om, thq, om_hat, tau_h, tm, Fb, tau_z, S, alpha, E, P, W_op, W_m, D_b, D_v, D_c, KE, U):
    """Column r of member i's series (SERIES then LEDGER order of result.py)."""
    rec[0, i, r] = th
    rec[1, i, r] = om
    rec[2, i, r] = thq
    rec[3, i, r] = om_hat
    rec[4, i, r] = tau_h
    rec[5, i, r] = tm
    rec[6, i, r] = Fb
    rec[7, i, r] = tau_z
    rec[8, i, r] = S
    rec[9, i, r] = alpha
    rec[10, i, r] = E
    rec[11, i, r] = P
    rec[12, i, r] = W_op
    rec[13, i, r] = W_m
    rec[14, i, r] = D_b
    rec[15, i, r] = D_v
    rec[16, i, r] = D_c
    rec[17, i, r] = KE
    rec[18, i, r] = U


@njit(inline="always", **JIT)
def why_diverged(env_ok, finite, within):
    """The reason a member stops, in order of precedence (``Why``): environment, non-finite, limits.

    (An int: numba does not cast an IntEnum member to the float rows of ``summ``.)
    """
    if not env_ok:
        return Why.ENV.value
    if not finite:
        return Why.NONFINITE.value
    if not within:
        return Why.LIMIT.value
    return Why.NONE.value


@njit(inline="always", **JIT)
def store(summ, fled, i, alive, div_at, min_W, min_Em, min_E, max_pen, tlo, thi, lerr, KE0, why, xpre, wm_t, wo_t,
          W_op, W_m, D_b, D_v, D_c, KE, U):
    """Member i's summaries (rows ``S_*``) and final ledger (rows ``L_*``)."""
    summ[S_ALIVE, i] = 1.0 if alive else 0.0
    summ[S_DIVAT, i] = div_at
    summ[S_MINW, i] = min_W
    summ[S_MINEM, i] = min_Em
    summ[S_MINE, i] = min_E
    summ[S_MAXPEN, i] = max_pen
    summ[S_TLO, i] = tlo
    summ[S_THI, i] = thi
    summ[S_LEDERR, i] = lerr
    summ[S_KE0, i] = KE0
    summ[S_WHY, i] = why
    summ[S_XPRE, i] = xpre
    summ[S_WMT, i] = wm_t
    summ[S_WOT, i] = wo_t
    fled[L_WOP, i] = W_op
    fled[L_WM, i] = W_m
    fled[L_DB, i] = D_b
    fled[L_DV, i] = D_v
    fled[L_DC, i] = D_c
    fled[L_KE, i] = KE
    fled[L_U, i] = U


def outputs(nb, n_rec, keep, maxev):
    """Allocate the kernels' outputs: summ, fled, rec (empty without series), ev_t, ev_c, ev_n."""
    rec = np.empty((19, nb, n_rec)) if keep else np.empty((19, 0, 0))
    ev_t = np.empty((nb if maxev else 0, maxev))
    ev_c = np.empty((nb if maxev else 0, maxev), dtype=np.int8)
    ev_n = np.zeros(nb if maxev else 0, dtype=np.int64)
    return np.empty((N_SUMM, nb)), np.empty((7, nb)), rec, ev_t, ev_c, ev_n
