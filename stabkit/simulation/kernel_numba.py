"""Numba JIT kernel of the closed-loop simulator: every controller, environment, brake and operator.

The same algorithm as the numpy reference engine
(:mod:`stabkit.simulation.engine_numpy`), written as plain loops for
``numba.njit(parallel=True, cache=True)``: members run in a ``prange``, each
member's whole time loop stays in registers/L1, and with ``keep_series=False``
only the per-member summaries are written. The sample's phases (encoder,
environment, control law, actuators, bookkeeping, events, recording) are the
shared inline functions of :mod:`stabkit.simulation.kernel_step` and
:func:`stabkit.simulation.control_laws.control`; this module adds what only
the general shape needs: LTI environments of any order, the operator's input,
and the integration between samples:

* linear part: exact ZOH propagators ``Phi = expm(M h)`` and Van Loan ledger
  weights (module :mod:`stabkit.simulation.linear`), restricted to the state
  components that are not identically zero in the run (e.g. ``[theta, omega,
  tau_m]`` for the plain wall: the dropped components are exactly zero, so the
  restriction is exact);
* Karnopp stick-slip sub-steps with the velocity zero crossing located on the
  Taylor series (bisection) as in :func:`stabkit.simulation.engine_numpy._substep`;
* *whole-sample fast path* (no operator, ``substeps > 1``): if the shaft is
  sliding and the sign of the velocity at all ``substeps`` sub-step ends stays
  the same (checked with the precomputed rows of ``Phi^i``), the ``substeps``
  sliding sub-steps are replaced by one exact sample propagator
  ``expm(M T)`` and its Van Loan weights over T -- the same result up to
  rounding (the product of the sub-step propagators *is* ``expm(M T)``); a
  shaft stuck at the start of a sample with an ideal current loop and no
  operator stays stuck for the whole sample (its net torque is constant).
  Otherwise the sample is integrated sub-step by sub-step.

The engine (:mod:`stabkit.simulation.engine_numba`) hands the arrays over as
one :class:`KernelArgs` record. Events are recorded into per-member fixed
arrays (codes of :class:`~stabkit.models.codes.EventKind`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..models.codes import EVENT_NAMES, EnvKind, EventKind, OperatorKind, QuantizerMode, Why
from ._jit import HAVE_NUMBA, JIT, njit, numba, prange, sgn  # noqa: F401 (HAVE_NUMBA, numba re-exported)
from .control_laws import control, observe_nb
from .kernel_step import (N_PF, N_SUMM, S_ALIVE, S_DIVAT, S_KE0, S_LEDERR, S_MAXPEN, S_MINE,  # noqa: F401
                          S_MINEM, S_MINW, S_THI, S_TLO, S_WHY, S_WMT, S_WOT, S_XPRE, active_spring, actuators,
                          bookkeep, delay_line, event, first_reading, ledger_residual, log_events, lti_short,
                          lti_start, outputs, record, sense, store, unilateral, why_diverged)

__all__ = ["HAVE_NUMBA", "EVENT_NAMES", "PARAM_ORDER", "KernelArgs", "run_kernel"]

_JIT = JIT

# rows of the per-member parameter matrix (BATCH_PARAMS order, then derived values)
PARAM_ORDER = ("J", "b", "coulomb", "tau_max", "current_lag", "brake_tau_max", "residual", "viscous",
               "m_h", "b_h", "k_h", "theta0", "omega0", "K", "B", "theta_w", "k1", "k2", "B_brake",
               "tau_sat", "k_lim", "b_eff", "Jt", "a_m")
(P_J, P_B, P_FC, P_TMAX, P_LAG, P_BTMAX, P_RES, P_VISC, P_MH, P_BH, P_KH, P_TH0, P_OM0, P_K, P_BW,
 P_THW, P_K1, P_K2, P_BBR, P_TSAT, P_KLIM, P_BEFF, P_JT, P_AM) = range(len(PARAM_ORDER))

# integer configuration
(C_CODE, C_EKIND, C_SIDE, C_NSTEPS, C_N, C_DELAY, C_QMODE, C_OPKIND, C_KEEP, C_RECEVERY, C_EVENTS,
 C_MAXEV, C_TAIL, C_FAST, C_NA, C_ITC, C_IF, C_IF1, C_IFR, C_BRAKE, C_NLTI, C_FRAC, C_OBS) = range(23)
N_CFG = 23
# float configuration
F_T, F_H, F_Q, F_AF, F_THLIM, F_OMLIM, F_WO = range(7)  # F_WO: share of a sample the previous command holds
N_FCFG = 7
N_TAYLOR = 30


class KernelArgs(NamedTuple):
    """The arrays of a run of the general kernel (C-contiguous float64; ``cfg``, ``inv``, ``act``: int64)."""

    cfg: np.ndarray  # integer configuration (C_*)
    fcfg: np.ndarray  # float configuration (F_*)
    prm: np.ndarray  # (len(PARAM_ORDER), nb) per-member parameters
    inv: np.ndarray  # member -> distinct parameter set u
    PH: np.ndarray  # (nu, 4, NZ) th, om, tau_m rows of expm(M h), tau_m row of expm(M_stuck h)
    QW: np.ndarray  # (nu, 3, 28) packed Van Loan weights over h
    PHT: np.ndarray  # whole-sample propagator rows and weights over T (fast path; else empty)
    QWT: np.ndarray
    Rth: np.ndarray  # (nu, N, NZ) theta, omega rows of expm(M h)^j (fast path's sign check)
    Rom: np.ndarray
    M: np.ndarray  # (nu, na, na) reduced sliding and stuck matrices (Taylor path)
    Ms: np.ndarray
    act: np.ndarray  # full-layout index of each reduced state component
    num: np.ndarray  # (nb, m) LTI environment coefficients
    den: np.ndarray
    opA: np.ndarray  # operator input on the sub-step grid and its slopes
    opS: np.ndarray
    GLS: np.ndarray  # Gauss-Legendre nodes on [0, 1] and half weights
    GLW2: np.ndarray


class KernelOut(NamedTuple):
    """The outputs of a kernel run (see :func:`stabkit.simulation.kernel_step.outputs`)."""

    summ: np.ndarray
    fled: np.ndarray
    rec: np.ndarray
    ev_t: np.ndarray
    ev_c: np.ndarray
    ev_n: np.ndarray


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
    """Karnopp stick-slip inside one sub-step (port of engine_numpy._resolve_crossings)."""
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
            sign = sgn(tnet)
            if i_fr >= 0:
                zc[i_fr] = -sign * Ff
    if active and rem > 0.0:  # more than 4 reversals in one sub-step: hold (documented limit)
        zc[1] = 0.0
        _stick(Ms, u, zc, rem, v, tmp, na)
    return q0, q1, q2, absd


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



@njit(inline="always", **_JIT)
def _lti_long(num, den, i, m, x, xh, yh):
    """Output y(k) of an LTI environment of order m > 2; shifts its input and output histories."""
    for j in range(m - 1, 0, -1):
        xh[j] = xh[j - 1]
    xh[0] = x
    y = 0.0
    for j in range(m):
        y += num[i, j] * xh[j]
    s2 = 0.0
    for j in range(m - 1):
        s2 += den[i, j + 1] * yh[j]
    y = (y - s2) / den[i, 0]
    for j in range(yh.shape[0] - 1, 0, -1):
        yh[j] = yh[j - 1]
    yh[0] = y
    return y


@njit(inline="always", **_JIT)
def _lti_long_start(num, den, i, m, x0, xh, yh):
    """Rest state at x0 of an LTI environment of order m > 2 (histories filled in place)."""
    ds = 0.0
    ns = 0.0
    for j in range(m):
        ds += den[i, j]
        ns += num[i, j]
    dc = ns / ds if abs(ds) > 1e-300 else 0.0
    for j in range(m):
        xh[j] = x0
    for j in range(yh.shape[0]):
        yh[j] = dc * x0


@njit(inline="always", **_JIT)
def _environment(ekind, m, side, x, om_hat, x1, y1, n0, n1, d0, d1, den_one, Kw, Bw, k1, k2, kchoice):
    """Reference torque of an environment other than an LTI one of order > 2 (:func:`_lti_long`).

    Returns ``(tau_h, contact, x(k-1), y(k-1), kchoice)``.
    """
    if ekind == EnvKind.NONE:
        return 0.0, False, x1, y1, kchoice
    if ekind == EnvKind.LTI:
        y = lti_short(x, x1, y1, n0, n1, d0, d1, m, den_one)
        return -y, x > 0.0, x, y, kchoice
    if ekind == EnvKind.UNILATERAL:
        tau_h, contact = unilateral(x, side, Kw, Bw, om_hat)
        return tau_h, contact, x1, y1, kchoice
    tau_h, contact, kchoice = active_spring(x, side, k1, k2, om_hat, kchoice)
    return tau_h, contact, x1, y1, kchoice


@njit(inline="always", **_JIT)
def _operator_at(opA, opS, opkind, k, th, om, kh, bh, U):
    """Operator torque tau_z(kT) and its potential U (kept from the last sample unless an impedance)."""
    if opkind == OperatorKind.IMPEDANCE:
        dd = opA[k, 0] - th
        return (kh * opA[k, 0] + bh * opS[k, 0]) - kh * th - bh * om, 0.5 * kh * (dd * dd)
    if opkind == OperatorKind.TORQUE:
        return opA[k, 0], U
    return 0.0, U


@njit(inline="always", **_JIT)
def _whole_sample(PHT, QWT, Rth, Rom, u, th, om, tm, tc, fr, Ff, kh, lagged, lag_any, fric):
    """The fast path: one sample in one exact step if nothing happens inside it.

    Returns ``(done, accrue, theta, omega, tau_m, F, q0, q1, |dtheta|)``;
    ``done`` False: integrate sub-step by sub-step; ``accrue`` False: stuck,
    nothing moved or accrued.
    """
    N = Rom.shape[1]
    fr_on = Ff > 0.0
    at_rest = fr_on and om == 0.0
    tnet = tm - kh * th
    if at_rest and abs(tnet) <= Ff:
        # not lagged: constant net torque, stays stuck
        return not lagged, False, th, (0.0 if not lagged else om), tm, fr, 0.0, 0.0, 0.0
    s = sgn(tnet) if at_rest else sgn(om)
    if not fr_on:
        s = 0.0
    fr = -s * Ff
    absd = 0.0
    if fr_on:
        thp = th
        for j in range(N):
            oj = _row(Rom, u, j, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
            if not (s * oj > 0.0):
                return False, False, th, om, tm, fr, 0.0, 0.0, 0.0
            tj = _row(Rth, u, j, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
            absd += abs(tj - thp)
            thp = tj
    q0 = _qf(QWT, u, 0, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
    q1 = _qf(QWT, u, 1, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
    n_th = _row(PHT, u, 0, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
    n_om = _row(PHT, u, 1, th, om, tm, tc, 0.0, 0.0, fr, lag_any, False, fric)
    if lag_any:
        tm = PHT[u, 2, 2] * tm + PHT[u, 2, 3] * tc
    if not fr_on:
        absd = abs(n_th - th)
    return True, True, n_th, n_om, tm, fr, q0, q1, absd


@njit(inline="always", **_JIT)
def _substep(PH, QW, u, th, om, tm, tc, f, f1, kh, Ff, lag_any, op, fric):
    """One sub-step (port of :func:`stabkit.simulation.engine_numpy._substep`): sliding or stuck.

    Returns ``(cross, theta, omega, tau_m, F, s, q0, q1, q2, |dtheta|)``; ``cross``: the velocity
    crosses zero inside the sub-step, the state is unchanged and :func:`_crossing` takes over.
    """
    fr_on = Ff > 0.0
    at_rest = fr_on and om == 0.0
    tnet = tm + f - kh * th
    stuck = at_rest and abs(tnet) <= Ff
    s = sgn(tnet) if at_rest else sgn(om)
    if stuck or not fr_on:
        s = 0.0
    fr = -s * Ff
    if stuck:
        if lag_any:
            tm = PH[u, 3, 2] * tm + PH[u, 3, 3] * tc  # row 3: tau_m row of expm(M_stuck h)
        return False, th, 0.0, tm, fr, s, 0.0, 0.0, 0.0, 0.0
    n_th = _row(PH, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
    n_om = _row(PH, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
    if fr_on and s * n_om < 0.0:
        return True, th, om, tm, fr, s, 0.0, 0.0, 0.0, 0.0
    q0 = _qf(QW, u, 0, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
    q1 = _qf(QW, u, 1, th, om, tm, tc, f, f1, fr, lag_any, op, fric)
    q2 = _qf(QW, u, 2, th, om, tm, tc, f, f1, fr, lag_any, op, fric) if op else 0.0
    if lag_any:
        tm = PH[u, 2, 2] * tm + PH[u, 2, 3] * tc
    return False, n_th, n_om, tm, fr, s, q0, q1, q2, abs(n_th - th)


@njit(**_JIT)
def _crossing(M, Ms, act, GLS, GLW2, zc, v, tmp, u, th, om, tm, tc, f, f1, fr, kh, Ff, s, h, na, i_f, i_fr):
    """A velocity zero crossing inside the sub-step (Karnopp): ``(theta, omega, tau_m, q0, q1, q2, |dtheta|)``.

    Not inlined: it is rare, and its arrays would cost reference counting at every sub-step.
    """
    zc[0] = th
    zc[1] = om
    zc[2] = tm
    for r in range(3, na):
        a_ = act[r]
        zc[r] = tc if a_ == 3 else (f if a_ == 4 else (f1 if a_ == 5 else fr))
    q0, q1, q2, absd = _resolve_crossing(zc, u, M, Ms, kh, Ff, s, h, na, i_f, i_fr, GLS, GLW2, v, tmp)
    return zc[0], zc[1], zc[2], q0, q1, q2, absd


@njit(inline="always", **_JIT)
def _feed(opA, opS, opkind, k, jj, kh, bh):
    """The operator's feed-forward (f, f1) over sub-step jj of sample k (first-order hold)."""
    if opkind == OperatorKind.IMPEDANCE:
        return kh * opA[k, jj] + bh * opS[k, jj], kh * opS[k, jj]
    return opA[k, jj], opS[k, jj]


@njit(inline="always", **_JIT)
def _hold(msw, lagged, um_a, ub_a, tc_n, Fb_n, tc, tm, Fb_h, ubm_h, btmax, w_old, w_new):
    """The sample's actuator commands at kT: ``(tc, tm, Fb, Fb_h, ubm_h, um_h, ub_h, theld)``.

    Without a fractional delay (``msw == 0``) the new commands act at once (the motor's torque too when
    it has no current loop); with one, the previous commands hold until sub-step ``msw`` and the
    observers count the mix of the two over the sample (``um_h``, ``ub_h``).
    """
    if msw == 0:
        tm_n = tc_n if not lagged else tm
        return tc_n, tm_n, Fb_n, Fb_h, ubm_h, um_a, ub_a, tc_n
    ubm = min(ub_a, btmax)
    um_h = w_old * tc + w_new * tc_n
    return tc, tm, Fb_h, Fb_n, ubm, um_h, w_old * ubm_h + w_new * ubm, um_h


@njit(inline="always", **_JIT)
def _accrue(W_m, D_v, D_b, D_c, q0, q1, absd, b_, visc, Fb, Fc):
    """The ledger's motor work and dissipations after one step whose integrals are ``q0`` (int omega^2),
    ``q1`` (int tau_m omega) and ``absd`` (|dtheta|)."""
    return W_m + q1, D_v + b_ * q0, D_b + (visc * q0 + Fb * absd), D_c + Fc * absd


@njit(inline="always", **_JIT)
def _run_config(cfg, fcfg):
    """The run's configuration (``C_*``, ``F_*``) as scalars, in the order :func:`_member` unpacks them.

    ``msw``: with a fractional delay, the sub-step at which the sample's new commands take over (0: at
    kT); ``obs``: the sec. 4.1 observer's form (:class:`~stabkit.models.codes.ObserverKind`); ``w_old``:
    the share of a sample the previous command holds.
    """
    q, w_old = fcfg[F_Q], fcfg[F_WO]
    qinv = 1.0 / q if q > 0.0 else 0.0  # outside the tuple: a branch inside it makes CPython build a list
    return (cfg[C_CODE], cfg[C_EKIND], float(cfg[C_SIDE]), cfg[C_NSTEPS], cfg[C_DELAY], cfg[C_KEEP] != 0,
            cfg[C_RECEVERY], cfg[C_EVENTS] != 0, cfg[C_MAXEV], cfg[C_TAIL], cfg[C_BRAKE] != 0, cfg[C_OPKIND],
            cfg[C_NLTI], fcfg[F_T], q, fcfg[F_AF], fcfg[F_THLIM], fcfg[F_OMLIM],
            cfg[C_QMODE] == QuantizerMode.NONE, cfg[C_QMODE] == QuantizerMode.ROUND, qinv,
            cfg[C_FAST] != 0, cfg[C_ITC] >= 0, cfg[C_IFR] >= 0, cfg[C_IF] >= 0, cfg[C_N], fcfg[F_H], cfg[C_NA],
            cfg[C_IF], cfg[C_IFR], cfg[C_FRAC], cfg[C_OBS], w_old, 1.0 - w_old)


@njit(inline="always", **_JIT)
def _member_params(prm, i):
    """Member i's parameters (rows ``P_*``), in the order :func:`_member` unpacks them: the actuators, the
    wall's side, the device and the hand, the initial state, the environment's and the controllers' gains."""
    return (prm[P_TMAX, i], prm[P_BTMAX, i], prm[P_FC, i], prm[P_THW, i], prm[P_AM, i] > 0.0, 0.5 * prm[P_JT, i],
            prm[P_B, i], prm[P_VISC, i], prm[P_KH, i], prm[P_BH, i], prm[P_TH0, i], prm[P_OM0, i], prm[P_K, i],
            prm[P_BW, i], prm[P_K1, i], prm[P_K2, i], prm[P_TSAT, i], prm[P_KLIM, i], prm[P_BBR, i], prm[P_BEFF, i],
            prm[P_RES, i])


@njit(**_JIT)
def _member(i, a, o):
    """Member i's whole run: the shared sample phases of kernel_step, then the integration of the sample.

    The arrays are taken out of the records once, and the sub-step loop is
    written here rather than in a helper: an array passed on inside a tuple
    costs reference counting at every step (it made the kernel several times
    slower), and numba inlines no call of 30 arguments or more.
    """
    fcfg, prm, num, den, opA, opS = a.fcfg, a.prm, a.num, a.den, a.opA, a.opS
    PH, QW, PHT, QWT, Rth, Rom, M, Ms, act, GLS, GLW2 = (a.PH, a.QW, a.PHT, a.QWT, a.Rth, a.Rom, a.M, a.Ms, a.act,
                                                        a.GLS, a.GLW2)
    summ, fled, rec, ev_t, ev_c, ev_n = o.summ, o.fled, o.rec, o.ev_t, o.ev_c, o.ev_n
    (code, ekind, side, n_steps, d, keep, rec_every, events, maxev, tail_start, has_brake, opkind, m, T, q, a_f,
     th_lim, om_lim, noquant, rnd, qinv, fast, lag_any, fric, op, N, h, na, i_f, i_fr, msw, obs, w_old,
     w_new) = _run_config(a.cfg, fcfg)
    u = a.inv[i]
    (tmax, btmax, Fc, thw, lagged, hJt, b_, visc, kh, bh, th, om, Kw, Bw, k1, k2, tsat, klim, Bbr, beff,
     resid) = _member_params(prm, i)
    tm = tc = f = f1 = fr = 0.0  # state (full layout names; components absent from the run stay 0)
    zc, v, tmp = np.zeros(8), np.zeros((N_TAYLOR + 1, 8)), np.zeros(8)  # the Taylor (stick-slip) path
    thq_prev = first_reading(th, noquant, rnd, q)
    xh, yh = np.zeros(max(m, 1)), np.zeros(max(m - 1, 1))
    x1 = y1 = om_hat = E = tsb = tprev = W_op = W_m = D_b = D_v = D_c = U = 0.0
    den_one = False
    n0 = num[i, 0]
    n1, d0, d1 = num[i, 1] if m > 1 else 0.0, den[i, 0], den[i, 1] if m > 1 else 0.0
    if m > 2:
        _lti_long_start(num, den, i, m, thq_prev - thw, xh, yh)
    elif ekind == EnvKind.LTI:
        x1, y1, den_one = lti_start(thq_prev - thw, n0, n1, d0, d1, m)
    kchoice = k1
    buf_um, buf_ub, pf = np.zeros(d + 1), np.zeros(d + 1), np.zeros(N_PF)
    Fb_h = max(0.0, resid) if has_brake else 0.0  # brake limit before a fractional delay's switch
    ubm_h = theld = 0.0  # brake magnitude held before the switch; motor torque held over the last sample
    um_l = cb_l = 0.0  # the torques the displacement observer pairs with the next displacement
    slot = rcount = 0
    KE0 = KE = hJt * (om * om)
    alive, why, div_at, tlo, thi = True, Why.NONE.value, np.inf, np.inf, -np.inf
    xpre = wm_t = wo_t = min_W = min_Em = min_E = max_pen = lerr = 0.0
    tsat_lo = tmax * (1 - 1e-12)
    for k in range(n_steps + 1):
        thq, dth, om_hat = sense(k, th, thq_prev, om_hat, noquant, q, qinv, rnd, a_f, T)
        thq_prev = thq
        if m > 2:
            tau_h = -_lti_long(num, den, i, m, thq - thw, xh, yh)
            contact = thq - thw > 0.0
        else:
            tau_h, contact, x1, y1, kchoice = _environment(ekind, m, side, thq - thw, om_hat, x1, y1, n0, n1, d0, d1,
                                                           den_one, Kw, Bw, k1, k2, kchoice)
        um, ub, S, alpha, E, tsb, tprev = control(code, tau_h, om_hat, dth, T, E, tsb, tprev, tsat, klim, Bbr, beff,
                                                  tmax, btmax, keep, theld, q)
        P = -tau_h * om_hat
        um_a, ub_a = um, ub
        if d > 0:
            um_a, ub_a, slot = delay_line(buf_um, buf_ub, slot, d, um, ub)
        tc_n, Fb_n = actuators(um_a, ub_a, tmax, has_brake, btmax, resid)
        tc, tm, Fb, Fb_h, ubm_h, um_h, ub_h, theld = _hold(msw, lagged, um_a, ub_a, tc_n, Fb_n, tc, tm, Fb_h, ubm_h,
                                                           btmax, w_old, w_new)
        E, um_l, cb_l = observe_nb(code, obs, E, um_l, cb_l, tau_h, om_hat, dth, um_h, ub_h, T, tmax, btmax)
        tau_z = 0.0
        if opkind != OperatorKind.NONE:
            tau_z, U = _operator_at(opA, opS, opkind, k, th, om, kh, bh, U)
        res = ledger_residual(KE, KE0, W_op, W_m, D_b, D_v, D_c)
        lerr, min_W, min_Em, min_E, max_pen, tlo, thi, xpre, wm_t, wo_t = bookkeep(
            k, tail_start, th, thw, side, ekind != EnvKind.NONE, res, E, W_op, W_m, lerr, min_W, min_Em, min_E,
            max_pen, tlo, thi, xpre, wm_t, wo_t)
        if events:
            log_events(ev_t, ev_c, ev_n, i, k, k * T, alive, maxev, pf, contact, um, tsat_lo, tmax, ub, E,
                       P, om_hat)
        if keep and rcount == 0:
            record(rec, i, k // rec_every, th, om, thq, om_hat, tau_h, tm, Fb, tau_z, S, alpha, E, P, W_op, W_m,
                   D_b, D_v, D_c, KE, U)
        rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if not alive:
            continue  # frozen: the numpy engine integrates and restores; same state
        o_state = (th, om, tm, tc, W_op, W_m, D_b, D_v, D_c, KE)
        Ff = Fb + Fc
        done = False
        if fast:  # the whole sample in one exact step if nothing happens inside it
            done, accrue, th, om, tm, fr, q0, q1, absd = _whole_sample(PHT, QWT, Rth, Rom, u, th, om, tm, tc, fr, Ff,
                                                                       kh, lagged, lag_any, fric)
            if accrue:
                W_m, D_v, D_b, D_c = _accrue(W_m, D_v, D_b, D_c, q0, q1, absd, b_, visc, Fb, Fc)
                W_op += -bh * q0
        # sub-step by sub-step, the ledger accruing each one's integrals; with a fractional delay in two
        # segments, [0, msw) under the previous commands and [msw, N) under the new ones (the switch is kept
        # out of the sub-step loop: inside it, it made the friction path measurably slower)
        j0 = 0
        for seg in range(2):
            j1 = (msw if seg == 0 else N) if not done else 0
            if seg == 1 and msw > 0:  # fractional delay: the new commands from here on
                tc = tc_n
                if not lagged:
                    tm = tc
                Fb = Fb_n
                Ff = Fb + Fc
            for jj in range(j0, j1):
                if op:
                    f, f1 = _feed(opA, opS, opkind, k, jj, kh, bh)
                th_a = th
                cross, th, om, tm, fr, sg, q0, q1, q2, absd = _substep(PH, QW, u, th, om, tm, tc, f, f1, kh, Ff,
                                                                       lag_any, op, fric)
                if cross:
                    th, om, tm, q0, q1, q2, absd = _crossing(M, Ms, act, GLS, GLW2, zc, v, tmp, u, th, om, tm, tc, f,
                                                             f1, fr, kh, Ff, sg, h, na, i_f, i_fr)
                W_m, D_v, D_b, D_c = _accrue(W_m, D_v, D_b, D_c, q0, q1, absd, b_, visc, Fb, Fc)
                W_op += q2 - 0.5 * kh * (th * th - th_a * th_a) - bh * q0
            j0 = j1
        KE = hJt * (om * om)
        finite = (np.isfinite(KE) and np.isfinite(th) and np.isfinite(om) and np.isfinite(tm)
                  and np.isfinite(W_op + W_m + D_b + D_v + D_c))
        why = why_diverged(abs(tau_h) < np.inf, finite, not (abs(th) > th_lim or abs(om) > om_lim))
        if why != Why.NONE:
            div_at = (k + 1) * T
            alive = False
            if events:
                event(ev_t, ev_c, ev_n, i, (k + 1) * T, EventKind.DIVERGED, maxev)
            th, om, tm, tc, W_op, W_m, D_b, D_v, D_c, KE = o_state
    store(summ, fled, i, alive, div_at, min_W, min_Em, min_E, max_pen, tlo, thi, lerr, KE0, why, xpre, wm_t,
          wo_t, W_op, W_m, D_b, D_v, D_c, KE, U)


@njit(parallel=True, **_JIT)
def _kernel(a, o):
    for i in prange(a.prm.shape[1]):
        _member(i, a, o)


def run_kernel(a: KernelArgs, n_rec: int) -> KernelOut:
    """Allocate the outputs and run the JIT kernel over all members.

    Parameters
    ----------
    a : KernelArgs
        All arrays C-contiguous float64 (``cfg``, ``inv``, ``act``: int64), so
        that one compiled (and cached) signature serves every run.
    n_rec : int
        Recorded samples per member.

    Returns
    -------
    KernelOut
        summ (N_SUMM, nb), fled (7, nb), rec (19, nb, n_rec) or empty, ev_t,
        ev_c, ev_n: event times, codes (EventKind), counts.
    """
    cfg = a.cfg
    o = KernelOut(*outputs(a.prm.shape[1], n_rec, cfg[C_KEEP] != 0, int(cfg[C_MAXEV]) if cfg[C_EVENTS] else 0))
    _kernel(a, o)
    return o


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

