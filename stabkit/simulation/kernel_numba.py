"""Numba JIT kernel of the closed-loop simulator (one member per thread-loop iteration).

The same algorithm as the numpy engine of :mod:`stabkit.simulation.simulate`
(which stays the reference), written as plain loops over arrays for
``numba.njit(parallel=True, cache=True)``: members run in a ``prange``, each
member's whole time loop stays in registers/L1, and with ``keep_series=False``
only the per-member summaries are written.

Everything per-member is scalar; the Python objects (environment, operator,
controller) are turned into arrays and integer codes by
:func:`stabkit.simulation.simulate.simulate` before the call:

* linear part: exact ZOH propagators ``Phi = expm(M h)`` and Van Loan ledger
  weights (module :mod:`stabkit.simulation.linear`), restricted to the state
  components that are not identically zero in the run (e.g. ``[theta, omega,
  tau_m]`` for the plain wall: the dropped components are exactly zero, so the
  restriction is exact);
* Karnopp stick-slip sub-steps with the velocity zero crossing located on the
  Taylor series (bisection) as in :func:`stabkit.simulation.simulate._substep`;
* *whole-sample fast path* (no operator, ``substeps > 1``): if the shaft is
  sliding and the sign of the velocity at all ``substeps`` sub-step ends stays
  the same (checked with the precomputed rows of ``Phi^i``), the ``substeps``
  sliding sub-steps are replaced by one exact sample propagator
  ``expm(M T)`` and its Van Loan weights over T -- the same result up to
  rounding (the product of the sub-step propagators *is* ``expm(M T)``); a
  shaft stuck at the start of a sample with an ideal current loop and no
  operator stays stuck for the whole sample (its net torque is constant).
  Otherwise the sample is integrated sub-step by sub-step.

Events are recorded into per-member fixed arrays (codes of :data:`EVENT_NAMES`).
"""
from __future__ import annotations

import numpy as np

from ._jit import HAVE_NUMBA, JIT as _JIT, njit, numba, prange  # noqa: F401 (re-exported)

__all__ = ["HAVE_NUMBA", "EVENT_NAMES", "PARAM_ORDER", "run_kernel"]

EVENT_NAMES = ("contact", "release", "motor_saturated", "motor_unsaturated", "brake_on", "brake_off",
               "observer_negative", "observer_nonnegative", "power_negative", "power_nonnegative",
               "reversal", "diverged")

# rows of the per-member parameter matrix (BATCH_PARAMS order, then derived values)
PARAM_ORDER = ("J", "b", "coulomb", "tau_max", "current_lag", "brake_tau_max", "residual", "viscous",
               "m_h", "b_h", "k_h", "theta0", "omega0", "K", "B", "theta_w", "k1", "k2", "B_brake",
               "tau_sat", "k_lim", "b_eff", "Jt", "a_m")
(P_J, P_B, P_FC, P_TMAX, P_LAG, P_BTMAX, P_RES, P_VISC, P_MH, P_BH, P_KH, P_TH0, P_OM0, P_K, P_BW,
 P_THW, P_K1, P_K2, P_BBR, P_TSAT, P_KLIM, P_BEFF, P_JT, P_AM) = range(len(PARAM_ORDER))

# integer configuration
(C_CODE, C_EKIND, C_SIDE, C_NSTEPS, C_N, C_DELAY, C_QMODE, C_OPKIND, C_KEEP, C_RECEVERY, C_EVENTS,
 C_MAXEV, C_TAIL, C_FAST, C_NA, C_ITC, C_IF, C_IF1, C_IFR, C_BRAKE, C_NLTI) = range(21)
N_CFG = 21
# float configuration
F_T, F_H, F_Q, F_AF, F_THLIM, F_OMLIM = range(6)
N_FCFG = 6
# summaries
S_ALIVE, S_DIVAT, S_MINW, S_MINEM, S_MINE, S_MAXPEN, S_TLO, S_THI, S_LEDERR, S_KE0, S_WHY, S_XPRE, S_WMT, S_WOT = range(14)
N_SUMM = 14
# why a member diverged (S_WHY): the codes of simulate.DIVERGED_REASONS
WHY_NONE, WHY_LIMIT, WHY_NONFINITE, WHY_ENV = range(4)
# ledger (LEDGER order of result.py)
L_WOP, L_WM, L_DB, L_DV, L_DC, L_KE, L_U = range(7)
# environment kinds (as simulate.py) and operator kinds
ENV_LTI, ENV_UNI, ENV_ACTIVE, ENV_FN, ENV_NONE = range(5)
OP_NONE, OP_IMP, OP_TORQUE = range(3)
N_TAYLOR = 30



@njit(inline="always", **_JIT)
def _sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x * 0.0  # 0 (and nan for nan, as np.sign)


@njit(inline="always", **_JIT)
def _beta(tau, sat):
    """Paper eq. (8), beta = 1 at tau = 0."""
    a = abs(tau)
    if a > 0.0:
        return min(a, sat) / a
    return 1.0


@njit(inline="always", **_JIT)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(inline="always", **_JIT)
def control(code, tau_h, om, dth, T, E, tsb, tprev, tau_sat, k_lim, B_brake, b_eff, tau_max, btmax, full):
    """Scalar port of :func:`stabkit.simulation.control_laws.control_step`.

    Returns ``(um, ub, S, alpha, E, tau_sb, tau_prev)``. With ``full=False``
    the logged-only outputs S and alpha are not computed (returned as 0)
    where they cost a division; um, ub and the controller state are the same.
    """
    P = -tau_h * om
    sigma = 1.0 if P < 0.0 else 0.0
    S = 0.0
    alpha = 0.0
    if code == 0:  # motor only
        um = tau_h
        ub = 0.0
        S = 1.0
        if full:
            alpha = _beta(tau_h, tau_max)
    elif code == 1:  # brake only
        um = 0.0
        ub = abs(tau_h) if P >= 0.0 else 0.0
        S = 0.0
        alpha = 1.0 if (P >= 0.0 or tau_h == 0.0) else 0.0
    elif code == 2:  # brake damping
        um = tau_h
        ub = B_brake * abs(om)
        S = 1.0
        if full:
            alpha = _beta(tau_h, tau_max)
    elif code == 3 or code == 4:  # power sharing, energy bounding
        beta = _beta(tau_h, tau_sat)
        alpha = sigma * (beta - 1.0) + 1.0  # eq. (12)
        S = beta * (1.0 - sigma) + sigma  # eq. (10)
        if code == 4 and not (E >= 0.0):
            S = beta * (1.0 - sigma)  # eq. (11)
        um = S * tau_h
        ub = abs((1.0 - S) * tau_h)
    elif code == 5 or code == 6:  # stiffness bounding (+ energy)
        D = tau_h - tsb
        step = min(abs(D), k_lim * abs(dth))  # eq. (13) without division
        tsb = tsb + _sgn(D) * step
        if code == 6 and tau_h == 0.0:  # release reset (EnergyStiffnessBounding)
            tsb = 0.0
        um = _clip(tsb, -tau_sat, tau_sat)  # eq. (14)
        diff = tau_h - um
        if om == 0.0:
            opp = abs(diff)
        else:
            opp = max(0.0, -_sgn(om) * diff)
        ub = opp if P >= 0.0 else 0.0
        if code == 6 and E < 0.0 and (P < 0.0 or um * om > 0.0):  # eq. (11) + motor's port power
            um = 0.0
            ub = abs(tau_h)
        if full:
            S = um / tau_h if tau_h != 0.0 else 1.0
            a = abs(tau_h)
            b14 = min(abs(tsb), tau_sat) / a if a > 0.0 else 1.0
            alpha = sigma * (b14 - 1.0) + 1.0
    elif code == 7:  # Hannaford-Ryu passivity controller
        E1 = E - tprev * dth
        if E1 < 0.0 and om != 0.0:
            damp = -E1 / (T * (om * om))
        else:
            damp = 0.0
        um = tau_h - damp * om
        ub = 0.0
        S = 1.0
        alpha = damp
        E = E1
        tprev = _clip(um, -tau_max, tau_max)
    else:  # 8: Kim-Ryu energy bounding
        prev = tprev
        Dt = tau_h - prev
        G = -0.5 * Dt * dth
        avail = E + b_eff * dth * dth / T
        if G > avail:
            Dt = Dt * (avail / G)
        if dth == 0.0 and abs(prev + Dt) > abs(prev):
            Dt = 0.0
        um = _clip(prev + Dt, -tau_max, tau_max)
        G = -0.5 * (um - prev) * dth
        E = max(avail - G, 0.0)
        tprev = um
        ub = 0.0
        S = 1.0
        if full:
            alpha = _beta(tau_h, tau_max)
    ub = max(ub, 0.0)
    if code != 7 and code != 8:
        um_s = _clip(um, -tau_max, tau_max)
        tb = -_sgn(om) * min(ub, btmax)
        E = E - (um_s + tb * sigma) * om * T
    return um, ub, S, alpha, E, tsb, tprev


# ---------------------------------------------------------------- linear algebra
@njit(**_JIT)
def _taylor_coeffs(A, u, z0, v, na):
    for r in range(na):
        v[0, r] = z0[r]
    for k in range(N_TAYLOR):
        for r in range(na):
            acc = 0.0
            for c in range(na):
                acc += A[u, r, c] * v[k, c]
            v[k + 1, r] = acc / (k + 1)


@njit(**_JIT)
def _taylor_eval(v, t, out, na):
    for r in range(na):
        acc = v[N_TAYLOR, r]
        for k in range(N_TAYLOR - 1, -1, -1):
            acc = acc * t + v[k, r]
        out[r] = acc


@njit(**_JIT)
def _horner1(v, t, r):
    acc = v[N_TAYLOR, r]
    for k in range(N_TAYLOR - 1, -1, -1):
        acc = acc * t + v[k, r]
    return acc


@njit(**_JIT)
def _omega_root(v, h, sign):
    lo = 0.0
    hi = h
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        wm = _horner1(v, mid, 1)
        if wm * sign > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


@njit(**_JIT)
def _integrals(v, t, i_f, GLS, GLW2):
    """(int w^2, int tau_m w, int f w) over [0, t] by Gauss-Legendre (exact for the degree)."""
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    for j in range(GLS.shape[0]):
        s = GLS[j] * t
        wgt = GLW2[j] * t
        om = _horner1(v, s, 1)
        q0 += wgt * om * om
        q1 += wgt * _horner1(v, s, 2) * om
        if i_f >= 0:
            q2 += wgt * _horner1(v, s, i_f) * om
    return q0, q1, q2


@njit(**_JIT)
def _stick(Ms, u, zc, rem, v, tmp, na):
    _taylor_coeffs(Ms, u, zc, v, na)
    _taylor_eval(v, rem, tmp, na)
    th = zc[0]
    for r in range(na):
        zc[r] = tmp[r]
    zc[0] = th
    zc[1] = 0.0


@njit(**_JIT)
def _resolve_crossing(zc, u, M, Ms, kh, Ff, s, h, na, i_f, i_fr, GLS, GLW2, v, tmp):
    """Karnopp stick-slip inside one sub-step (port of simulate._resolve_crossings)."""
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    absd = 0.0
    rem = h
    sign = s
    active = True
    for _ in range(4):
        if not active:
            break
        _taylor_coeffs(M, u, zc, v, na)
        _taylor_eval(v, rem, tmp, na)
        if not (sign * tmp[1] <= 0.0):  # no crossing: finish sliding
            a0, a1, a2 = _integrals(v, rem, i_f, GLS, GLW2)
            q0 += a0
            q1 += a1
            q2 += a2
            absd += abs(tmp[0] - zc[0])
            for r in range(na):
                zc[r] = tmp[r]
            active = False
            rem = 0.0
            break
        tstar = _omega_root(v, rem, sign)
        _taylor_eval(v, tstar, tmp, na)
        a0, a1, a2 = _integrals(v, tstar, i_f, GLS, GLW2)
        q0 += a0
        q1 += a1
        q2 += a2
        absd += abs(tmp[0] - zc[0])
        tmp[1] = 0.0
        rem = rem - tstar
        for r in range(na):
            zc[r] = tmp[r]
        fz = zc[i_f] if i_f >= 0 else 0.0
        tnet = zc[2] + fz - kh * zc[0]
        if abs(tnet) <= Ff:
            _stick(Ms, u, zc, rem, v, tmp, na)
            rem = 0.0
            active = False
        else:
            sign = _sgn(tnet)
            if i_fr >= 0:
                zc[i_fr] = -sign * Ff
    if active and rem > 0.0:  # more than 4 reversals in one sub-step: hold (documented limit)
        zc[1] = 0.0
        _stick(Ms, u, zc, rem, v, tmp, na)
    return q0, q1, q2, absd


@njit(inline="always", **_JIT)
def _quantize(th, q, qinv, rnd):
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


@njit(**_JIT)
def _event(ev_t, ev_c, ev_n, i, t, code, maxev):
    n = ev_n[i]
    if n < maxev:
        ev_t[i, n] = t
        ev_c[i, n] = code
        ev_n[i] = n + 1


@njit(inline="always", **_JIT)
def _row(R, u, j, th, om, tm, tc, f, f1, fr, lag, op, fric):
    """Row j of a propagator (full 7-state layout) times the state; the newest
    input (tau_m) enters last so that it is one multiply-add from the result."""
    acc = R[u, j, 0] * th + R[u, j, 1] * om
    if lag:
        acc += R[u, j, 3] * tc
    if op:
        acc += R[u, j, 4] * f + R[u, j, 5] * f1
    if fric:
        acc += R[u, j, 6] * fr
    return acc + R[u, j, 2] * tm


@njit(inline="always", **_JIT)
def _qf(Q, u, k, th, om, tm, tc, f, f1, fr, lag, op, fric):
    """Quadratic form z^T W_k z from the packed symmetric coefficients (see pack_quadratic)."""
    s = (Q[u, k, 0] * th + Q[u, k, 1] * om + Q[u, k, 2] * tm) * th + (Q[u, k, 3] * om + Q[u, k, 4] * tm) * om + Q[u, k, 5] * tm * tm
    if fric:
        s += fr * (Q[u, k, 6] * th + Q[u, k, 7] * om + Q[u, k, 8] * tm + Q[u, k, 9] * fr)
    if lag:
        s += tc * (Q[u, k, 10] * th + Q[u, k, 11] * om + Q[u, k, 12] * tm + Q[u, k, 13] * tc + Q[u, k, 14] * fr)
    if op:
        s += f * (Q[u, k, 15] * th + Q[u, k, 16] * om + Q[u, k, 17] * tm + Q[u, k, 18] * tc + Q[u, k, 19] * fr + Q[u, k, 20] * f)
        s += f1 * (Q[u, k, 21] * th + Q[u, k, 22] * om + Q[u, k, 23] * tm + Q[u, k, 24] * tc + Q[u, k, 25] * fr + Q[u, k, 26] * f + Q[u, k, 27] * f1)
    return s


@njit(**_JIT)
def _member(i, cfg, fcfg, prm, inv, PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, num, den,
            opA, opS, GLS, GLW2, summ, fled, rec, ev_t, ev_c, ev_n):
    code = cfg[C_CODE]
    ekind = cfg[C_EKIND]
    side = float(cfg[C_SIDE])
    n_steps = cfg[C_NSTEPS]
    N = cfg[C_N]
    d = cfg[C_DELAY]
    qmode = cfg[C_QMODE]
    opkind = cfg[C_OPKIND]
    keep = cfg[C_KEEP] != 0
    rec_every = cfg[C_RECEVERY]
    events = cfg[C_EVENTS] != 0
    maxev = cfg[C_MAXEV]
    tail_start = cfg[C_TAIL]
    fast = cfg[C_FAST] != 0
    na = cfg[C_NA]
    i_f = cfg[C_IF]
    i_fr = cfg[C_IFR]
    has_brake = cfg[C_BRAKE] != 0
    m = cfg[C_NLTI]
    lag_any = cfg[C_ITC] >= 0
    op = i_f >= 0
    fric = i_fr >= 0
    T = fcfg[F_T]
    h = fcfg[F_H]
    q = fcfg[F_Q]
    a_f = fcfg[F_AF]
    th_lim = fcfg[F_THLIM]
    om_lim = fcfg[F_OMLIM]

    u = inv[i]
    b_ = prm[P_B, i]
    Fc = prm[P_FC, i]
    tmax = prm[P_TMAX, i]
    btmax = prm[P_BTMAX, i]
    resid_b = prm[P_RES, i]
    visc = prm[P_VISC, i]
    bh = prm[P_BH, i]
    kh = prm[P_KH, i]
    Kw = prm[P_K, i]
    Bw = prm[P_BW, i]
    thw = prm[P_THW, i]
    k1 = prm[P_K1, i]
    k2 = prm[P_K2, i]
    Bbr = prm[P_BBR, i]
    tsat = prm[P_TSAT, i]
    klim = prm[P_KLIM, i]
    beff = prm[P_BEFF, i]
    Jt = prm[P_JT, i]
    a_m = prm[P_AM, i]
    lagged = a_m > 0.0
    hJt = 0.5 * Jt

    # state (full layout names; components absent from the run stay 0)
    th = prm[P_TH0, i]
    om = prm[P_OM0, i]
    tm = 0.0
    tc = 0.0
    f = 0.0
    f1 = 0.0
    fr = 0.0
    zc = np.zeros(8)  # reduced state for the Taylor (stick-slip) path
    v = np.zeros((N_TAYLOR + 1, 8))
    tmp = np.zeros(8)

    noquant = qmode == 0
    if noquant:
        thq_prev = th
    elif qmode == 1:
        thq_prev = q * np.floor(th / q + 0.5)
    else:
        thq_prev = q * np.floor(th / q)
    om_hat = 0.0

    # environment state: scalars for first-order H (spring-damper), arrays otherwise
    mh = max(m - 1, 1)
    xh = np.zeros(max(m, 1))
    yh = np.zeros(mh)
    x1 = 0.0
    y1 = 0.0
    n0 = n1 = d0 = d1 = 0.0
    den_one = False
    if ekind == ENV_LTI:
        x0 = thq_prev - thw
        for j in range(m):
            xh[j] = x0
        ds = 0.0
        ns = 0.0
        for j in range(m):
            ds += den[i, j]
            ns += num[i, j]
        dc = ns / ds if abs(ds) > 1e-300 else 0.0
        for j in range(mh):
            yh[j] = dc * x0
        x1 = x0
        y1 = dc * x0
        n0 = num[i, 0]
        d0 = den[i, 0]
        if m > 1:
            n1 = num[i, 1]
            d1 = den[i, 1]
        den_one = d0 == 1.0
    kchoice = k1

    E = 0.0
    tsb = 0.0
    tprev = 0.0
    buf_um = np.zeros(d + 1)
    buf_ub = np.zeros(d + 1)
    slot = 0  # k mod (d + 1)

    W_op = 0.0
    W_m = 0.0
    D_b = 0.0
    D_v = 0.0
    D_c = 0.0
    KE0 = hJt * (om * om)
    KE = KE0
    U = 0.0

    alive = True
    div_at = np.inf
    why = WHY_NONE
    xpre = 0.0  # max |theta - theta_w| up to the tail's first sample (the runaway test of simulate._result)
    wm_t = 0.0  # W_motor and W_operator at the tail's first sample
    wo_t = 0.0
    min_W = 0.0
    min_Em = 0.0
    min_E = 0.0
    max_pen = 0.0
    tail_lo = np.inf
    tail_hi = -np.inf
    led_err = 0.0
    last_sign = 0.0
    pf_contact = False
    pf_msat = False
    pf_brake = False
    pf_E = False
    pf_P = False
    rcount = 0  # k mod rec_every
    tsat_lo = tmax * (1 - 1e-12)

    qinv = 1.0 / q if q > 0.0 else 0.0
    rnd = qmode == 1
    last_dth = 0.0
    last_omr = 0.0
    for k in range(n_steps + 1):
        tk = k * T
        if noquant:
            thq = th
        else:
            thq = _quantize(th, q, qinv, rnd)
        dth = thq - thq_prev
        if k > 0:
            # dth / T, cached: with an encoder dth takes few distinct values
            if dth != last_dth:
                last_dth = dth
                last_omr = dth / T
            om_hat = a_f * om_hat + (1.0 - a_f) * last_omr
        else:
            om_hat = 0.0
            dth = 0.0
        thq_prev = thq
        # ---- environment ----
        if ekind == ENV_NONE:
            tau_h = 0.0
            contact = False
        elif ekind == ENV_LTI:
            x = thq - thw
            if m <= 2:
                if m == 2:
                    y = n0 * x + n1 * x1
                    y = y - d1 * y1
                else:
                    y = n0 * x
                if not den_one:
                    y = y / d0
                x1 = x
                y1 = y
            else:
                for j in range(m - 1, 0, -1):
                    xh[j] = xh[j - 1]
                xh[0] = x
                y = 0.0
                for j in range(m):
                    y += num[i, j] * xh[j]
                s2 = 0.0
                for j in range(m - 1):
                    s2 += den[i, j + 1] * yh[j]
                y = (y - s2) / d0
                for j in range(mh - 1, 0, -1):
                    yh[j] = yh[j - 1]
                yh[0] = y
            tau_h = -y
            contact = x > 0.0
        else:
            x = thq - thw
            pen = side * x > 0.0
            contact = pen
            if ekind == ENV_UNI:
                tau_h = -Kw * x - Bw * om_hat if pen else 0.0
            else:  # active spring
                sv = side * om_hat
                if sv > 0.0:
                    kchoice = k1
                elif sv < 0.0:
                    kchoice = k2
                if not pen:
                    kchoice = k1
                tau_h = -kchoice * x if pen else 0.0
        # ---- controller ----
        um, ub, S, alpha, E, tsb, tprev = control(code, tau_h, om_hat, dth, T, E, tsb, tprev, tsat,
                                                  klim, Bbr, beff, tmax, btmax, keep)
        P = -tau_h * om_hat
        if d == 0:
            um_a = um
            ub_a = ub
        else:
            buf_um[slot] = um
            buf_ub[slot] = ub
            slot = slot + 1 if slot < d else 0  # (k + 1) mod (d + 1) == (k - d) mod (d + 1)
            um_a = buf_um[slot]
            ub_a = buf_ub[slot]
        tcmd = _clip(um_a, -tmax, tmax)
        tc = tcmd
        if not lagged:
            tm = tcmd
        if has_brake:
            Fb = max(min(ub_a, btmax), resid_b)
        else:
            Fb = 0.0
        Ff = Fb + Fc
        # ---- operator ----
        if opkind == OP_IMP:
            dd = opA[k, 0] - th
            U = 0.5 * kh * (dd * dd)
            tau_z = (kh * opA[k, 0] + bh * opS[k, 0]) - kh * th - bh * om
        elif opkind == OP_TORQUE:
            tau_z = opA[k, 0]
        else:
            tau_z = 0.0
        # ---- bookkeeping at kT ----
        res = KE - KE0 - (W_op + W_m - D_b - D_v - D_c)
        if not abs(res) <= led_err:  # a NaN residual stays visible (max() would drop it)
            led_err = abs(res)
        min_W = min(min_W, W_op)
        min_Em = min(min_Em, -W_m)
        min_E = min(min_E, E)
        if ekind != ENV_NONE:
            max_pen = max(max_pen, side * (th - thw))
        if k >= tail_start:
            tail_lo = min(tail_lo, th)
            tail_hi = max(tail_hi, th)
        if k <= tail_start:
            xpre = max(xpre, abs(th - thw))
            if k == tail_start:
                wm_t = W_m
                wo_t = W_op
        if events:
            first = k == 0
            msat = (abs(um) >= tsat_lo) and (tmax > 0.0) and (um != 0.0)
            brk = ub > 1e-12
            eneg = E < 0.0
            pneg = P < 0.0
            if alive:
                if (first and contact) or (not first and contact != pf_contact):
                    _event(ev_t, ev_c, ev_n, i, tk, 0 if contact else 1, maxev)
                if (first and msat) or (not first and msat != pf_msat):
                    _event(ev_t, ev_c, ev_n, i, tk, 2 if msat else 3, maxev)
                if (first and brk) or (not first and brk != pf_brake):
                    _event(ev_t, ev_c, ev_n, i, tk, 4 if brk else 5, maxev)
                if (first and eneg) or (not first and eneg != pf_E):
                    _event(ev_t, ev_c, ev_n, i, tk, 6 if eneg else 7, maxev)
                if (first and pneg) or (not first and pneg != pf_P):
                    _event(ev_t, ev_c, ev_n, i, tk, 8 if pneg else 9, maxev)
            pf_contact = contact
            pf_msat = msat
            pf_brake = brk
            pf_E = eneg
            pf_P = pneg
            sg = _sgn(om_hat)
            if sg != 0.0:
                if last_sign != 0.0 and sg != last_sign and alive:
                    _event(ev_t, ev_c, ev_n, i, tk, 10, maxev)
                last_sign = sg
        if keep:
            if rcount == 0:
                r = k // rec_every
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
            rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if not alive:
            continue  # frozen: the numpy engine integrates and restores; same state
        # ---- integrate one sample ----
        o_th, o_om, o_tm, o_tc = th, om, tm, tc
        o_led = (W_op, W_m, D_b, D_v, D_c, KE)
        done = False
        if fast:
            # whole-sample propagator when nothing happens inside the sample (no operator)
            fr_on = Ff > 0.0
            at_rest = fr_on and om == 0.0
            tnet = tm - kh * th
            if at_rest and abs(tnet) <= Ff:
                if not lagged:  # constant net torque: stays stuck, nothing moves or accrues
                    om = 0.0
                    done = True
            else:
                s = _sgn(tnet) if at_rest else _sgn(om)
                if not fr_on:
                    s = 0.0
                fr = -s * Ff
                ok = True
                absd = 0.0
                if fr_on:
                    thp = th
                    for j in range(N):
                        oj = _row(Rom, u, j, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                        if not (s * oj > 0.0):
                            ok = False
                            break
                        tj = _row(Rth, u, j, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                        absd += abs(tj - thp)
                        thp = tj
                if ok:
                    q0 = _qf(QWT, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    q1 = _qf(QWT, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    n_th = _row(PHT, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    n_om = _row(PHT, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    if lag_any:
                        tm = PHT[u, 2, 2] * tm + PHT[u, 2, 3] * tc
                    if not fr_on:
                        absd = abs(n_th - th)
                    th = n_th
                    om = n_om
                    W_m += q1
                    D_v += b_ * q0
                    D_b += visc * q0 + Fb * absd
                    D_c += Fc * absd
                    W_op += -bh * q0
                    done = True
        if not done:
            for jj in range(N):
                if op:
                    if opkind == OP_IMP:
                        f = kh * opA[k, jj] + bh * opS[k, jj]
                        f1 = kh * opS[k, jj]
                    else:
                        f = opA[k, jj]
                        f1 = opS[k, jj]
                th_a = th
                # ---- one sub-step (port of simulate._substep) ----
                fr_on = Ff > 0.0
                at_rest = fr_on and om == 0.0
                tnet = tm + f - kh * th
                stuck = at_rest and abs(tnet) <= Ff
                s = _sgn(tnet) if at_rest else _sgn(om)
                if stuck or not fr_on:
                    s = 0.0
                fr = -s * Ff
                absd = 0.0
                q0 = q1 = q2 = 0.0
                if stuck:
                    om = 0.0
                    if lag_any:
                        tm = PH[u, 3, 2] * tm + PH[u, 3, 3] * tc  # row 3: tau_m row of expm(M_stuck h)
                else:
                    n_th = _row(PH, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    n_om = _row(PH, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                    if fr_on and s * n_om < 0.0:
                        # velocity zero crossing inside the sub-step (Karnopp)
                        zc[0] = th
                        zc[1] = om
                        zc[2] = tm
                        for r in range(3, na):
                            a_ = act[r]
                            zc[r] = tc if a_ == 3 else (f if a_ == 4 else (f1 if a_ == 5 else fr))
                        q0, q1, q2, absd = _resolve_crossing(zc, u, M, Ms, kh, Ff, s, h, na, i_f, i_fr,
                                                             GLS, GLW2, v, tmp)
                        th = zc[0]
                        om = zc[1]
                        tm = zc[2]
                    else:
                        q0 = _qf(QW, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                        q1 = _qf(QW, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                        if op:
                            q2 = _qf(QW, u, 2, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
                        if lag_any:
                            tm = PH[u, 2, 2] * tm + PH[u, 2, 3] * tc
                        absd = abs(n_th - th)
                        th = n_th
                        om = n_om
                W_m += q1
                D_v += b_ * q0
                D_b += visc * q0 + Fb * absd
                D_c += Fc * absd
                W_op += q2 - 0.5 * kh * (th * th - th_a * th_a) - bh * q0
        KE = hJt * (om * om)
        env_bad = not abs(tau_h) < np.inf  # the environment's own state overflowed (e.g. an unstable H)
        bad = not (np.isfinite(KE) and np.isfinite(th) and np.isfinite(om) and np.isfinite(tm)
                   and np.isfinite(W_op + W_m + D_b + D_v + D_c))
        if env_bad:
            why = WHY_ENV
        elif bad:
            why = WHY_NONFINITE
        elif abs(th) > th_lim or abs(om) > om_lim:
            why = WHY_LIMIT
        if why != WHY_NONE:
            div_at = (k + 1) * T
            alive = False
            if events:
                _event(ev_t, ev_c, ev_n, i, (k + 1) * T, 11, maxev)
            th, om, tm, tc = o_th, o_om, o_tm, o_tc
            W_op, W_m, D_b, D_v, D_c, KE = o_led

    summ[S_ALIVE, i] = 1.0 if alive else 0.0
    summ[S_DIVAT, i] = div_at
    summ[S_MINW, i] = min_W
    summ[S_MINEM, i] = min_Em
    summ[S_MINE, i] = min_E
    summ[S_MAXPEN, i] = max_pen
    summ[S_TLO, i] = tail_lo
    summ[S_THI, i] = tail_hi
    summ[S_LEDERR, i] = led_err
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


@njit(parallel=True, **_JIT)
def _kernel(cfg, fcfg, prm, inv, PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, num, den, opA, opS,
            GLS, GLW2, summ, fled, rec, ev_t, ev_c, ev_n):
    nb = prm.shape[1]
    for i in prange(nb):
        _member(i, cfg, fcfg, prm, inv, PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, num, den,
                opA, opS, GLS, GLW2, summ, fled, rec, ev_t, ev_c, ev_n)


def run_kernel(cfg, fcfg, prm, inv, PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, num, den, opA, opS,
               GLS, GLW2, n_rec):
    """Allocate the outputs and run the JIT kernel over all members.

    All array arguments must be C-contiguous float64 (``cfg``, ``inv``:
    int64) so that one compiled (and cached) signature serves every run.

    Returns
    -------
    summ : (N_SUMM, nb) ; fled : (7, nb) ; rec : (19, nb, n_rec) or empty ;
    ev_t, ev_c, ev_n : event arrays (times, codes into EVENT_NAMES, counts).
    """
    nb = prm.shape[1]
    keep = cfg[C_KEEP] != 0
    maxev = int(cfg[C_MAXEV]) if cfg[C_EVENTS] else 0
    summ = np.empty((N_SUMM, nb))
    fled = np.empty((7, nb))
    rec = np.empty((19, nb, n_rec)) if keep else np.empty((19, 0, 0))
    ev_t = np.empty((nb if maxev else 0, maxev))
    ev_c = np.empty((nb if maxev else 0, maxev), dtype=np.int8)
    ev_n = np.zeros(nb if maxev else 0, dtype=np.int64)
    if maxev == 0:
        ev_n = np.zeros(0, dtype=np.int64)
    _kernel(cfg, fcfg, prm, inv, PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, num, den, opA, opS,
            GLS, GLW2, summ, fled, rec, ev_t, ev_c, ev_n)
    return summ, fled, rec, ev_t, ev_c, ev_n


_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2),
          (6, 0), (6, 1), (6, 2), (6, 6),
          (3, 0), (3, 1), (3, 2), (3, 3), (3, 6),
          (4, 0), (4, 1), (4, 2), (4, 3), (4, 6), (4, 4),
          (5, 0), (5, 1), (5, 2), (5, 3), (5, 6), (5, 4), (5, 5))


def pack_quadratic(W):
    """Symmetric (..., 7, 7) weights -> (..., 28) coefficients in the order _qf uses
    (off-diagonal pairs doubled), full state layout [theta, omega, tau_m, tau_cmd, f, f1, F]."""
    W = np.asarray(W, dtype=float)
    out = np.empty(W.shape[:-2] + (len(_PAIRS),))
    for j, (r, c) in enumerate(_PAIRS):
        out[..., j] = W[..., r, c] if r == c else W[..., r, c] + W[..., c, r]
    return np.ascontiguousarray(out)
