"""Dedicated numba kernel for the common linear-wall shape of the simulator.

The general kernel (:mod:`stabkit.simulation.kernel_numba`) handles every
controller, environment, brake stick-slip and operator in one loop; for the
shape a (K, B) sweep of the virtual wall runs -- released device (no
operator), LTI environment of order <= 2 (e.g. the spring-damper wall
``K + B (1 - z^-1)/T``, paper eq. 1), :class:`~stabkit.models.controllers.MotorOnly`,
saturated motor, optional encoder, delay d, no brake, no Coulomb friction, no
current-loop lag, one sub-step per sample -- almost all of that loop is dead
code. This kernel keeps only what that shape needs:

* the sample update is the exact ZOH of the device (Franklin, Powell &
  Workman, sec. 6.3): ``[theta, omega](k+1) = Phi[:2, :3] [theta, omega, tau_m](k)``
  with the rows of ``expm(M T)`` the general kernel uses;
* the energy ledger of the sample (``int omega^2``, ``int tau_m omega``) is
  the quadratic form of the Van Loan weights (:func:`stabkit.simulation.linear.propagators`,
  packed by :func:`stabkit.simulation.kernel_numba.pack_quadratic`);
* the operator work, the Coulomb and the brake dissipation are identically
  zero in this shape (and the brake's viscous part only adds ``visc int omega^2``);
* a fractional delay t_f splits the sample in two exact parts, ``[kT, kT + t_f)``
  under the previous command and the rest under the new one (columns
  ``W_FP*``, ``W_FA*``, ``W_FB*``), each with its own rows and weights.

Why this kernel keeps its own sample loop instead of the shared phases of
:mod:`stabkit.simulation.kernel_step` (which the general kernel uses): written
with those inline helpers it ran the unilateral wall at 0.63 and the
spring-damper wall at 0.95 of this loop's speed (measured in one process,
both versions interleaved), and its speed is the sweep's throughput. Every
arithmetic expression is written in the same order as in the shared phases
and :func:`stabkit.simulation.control_laws.control`, so that the results
are the same to the last bit (tests/test_sim_bit_identity.py checks both
kernels against the recorded reference, tests/test_sim_fastpath.py against
each other); a change to a phase there must be made here too.

Speed: the state and coefficients of a member are scalars held in registers
(no per-sample array traffic), one member per ``prange`` iteration
(:func:`_one`). Advancing two members per loop through tuples of their
states was slower (the tuples spill to the stack, which costs more than the
overlap of the two dependency chains gains). A run without series and
events (a sweep's) enters through :func:`_kernel_summaries`, where those
two flags are constants: their code, never taken, otherwise stays in the
sample loop and costs it registers. (Blocks of members advanced together
in one loop, their state in small arrays, were not faster either: the
loop is bound by its work per sample, not by the chain of one member.)

The kernel can also take, every ``record_every`` samples, the measurements
of a released device that the sweep's ``measure_released`` would otherwise
compute from the recorded series (:func:`_measure`: the Colgate-Schenkel
storage function, its rise above its running minimum, the least-squares sums
of the displayed stiffness), so that a sweep needs no series at all.
"""
from __future__ import annotations

import numpy as np

from ..models.codes import EventKind as EV
from ..models.codes import Why
from ._jit import HAVE_NUMBA, JIT as _JIT, njit, prange
from ._jit import sgn as _sgn
from .kernel_step import outputs, record, store
from .kernel_step import event as _event
from .kernel_step import quantize as _quantize

WHY_NONE, WHY_LIMIT, WHY_NONFINITE, WHY_ENV = Why.NONE.value, Why.LIMIT.value, Why.NONFINITE.value, Why.ENV.value

__all__ = ["HAVE_NUMBA", "run_wall"]


# per-lane coefficient columns
(W_P00, W_P01, W_P02, W_P10, W_P11, W_P12, W_A0, W_A1, W_A2, W_A3, W_A4, W_A5, W_B0, W_B1, W_B2, W_B3,
 W_B4, W_B5, W_N0, W_N1, W_D0, W_D1, W_THW, W_TMAX, W_BV, W_VISC, W_HJT, W_TH0, W_OM0) = range(29)
# a fractional delay t_f: the same rows and weights over [0, t_f), before the switch (the W_P*, W_A*, W_B*
# columns then cover the rest of the sample, [t_f, T))
(W_FP00, W_FP01, W_FP02, W_FP10, W_FP11, W_FP12, W_FA0, W_FA1, W_FA2, W_FA3, W_FA4, W_FA5, W_FB0, W_FB1, W_FB2,
 W_FB3, W_FB4, W_FB5) = range(29, 47)
N_COEF = 47

# per-member coefficients of the in-kernel measurements of a released device (``wall_measures``)
(MC_THW, MC_HJT, MC_HK, MC_TAU, MC_XS, MC_LOFF, MC_CB) = range(7)
N_MC = 7
# accumulators / outputs of the measurements (rows of ``wm``)
(M_HMIN, M_RISE, M_H0, M_FIN, M_XX, M_XW, M_WW, M_XT, M_WT) = range(9)
N_M = 9


@njit(inline="always", **_JIT)
def _measure(acc, MC, i, k, th, om, tm):
    """Storage function and least-squares sums at one recorded instant (see ``measure_released``).

    Same expressions, in the same order, as :func:`stabkit.sweep.scenario.measure_released`
    evaluates on the recorded series: ``H = J_t omega^2/2 + U_sat(x) + |B| T omega^2/2``
    (the Colgate-Schenkel storage function; Colgate & Schenkel 1997),
    its running minimum and largest rise above it, and the sums of the 2x2 normal
    equations of ``-tau_m = K_d x + B_d omega``.
    """
    x = th - MC[i, MC_THW]
    ax = abs(x)
    if ax <= MC[i, MC_XS]:
        U = MC[i, MC_HK] * x * x
    else:
        U = MC[i, MC_TAU] * ax - MC[i, MC_LOFF]
    H = MC[i, MC_HJT] * om * om + U + MC[i, MC_CB] * om * om
    if not abs(H) < np.inf:
        H = np.inf
        acc[M_FIN] = 0.0
    if k == 0:
        acc[M_H0] = H
    hmin = min(acc[M_HMIN], H)
    acc[M_HMIN] = hmin
    acc[M_RISE] = max(acc[M_RISE], H - hmin)
    if abs(x) < np.inf and abs(om) < np.inf and abs(tm) < np.inf:
        t = -tm
        acc[M_XX] += x * x
        acc[M_XW] += x * om
        acc[M_WW] += om * om
        acc[M_XT] += x * t
        acc[M_WT] += om * t


@njit(inline="always", **_JIT)
def _acc0():
    acc = np.zeros(N_M)
    acc[M_HMIN] = np.inf
    acc[M_RISE] = -np.inf
    acc[M_FIN] = 1.0
    return acc


@njit(inline="always", **_JIT)
def _store_meas(i, acc, wm):
    for r in range(N_M):
        wm[r, i] = acc[r]


@njit(inline="always", **_JIT)
def _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm):
    """Member i: the whole sample loop, state in scalars; same arithmetic as the general kernel."""
    n_steps = cfg[0]
    d = cfg[1]
    qmode = cfg[2]
    rec_every = cfg[3]
    maxev = cfg[4]
    tail_start = cfg[5]
    m = cfg[6]
    T = fcfg[0]
    q = fcfg[1]
    a_f = fcfg[2]
    th_lim = fcfg[3]
    om_lim = fcfg[4]
    side = fcfg[5]
    uni = cfg[8] != 0
    frac = cfg[10] != 0  # fractional delay: the previous command holds over [kT, kT + t_f)
    w_old = fcfg[6]  # t_f / T
    w_new = 1.0 - w_old
    noquant = qmode == 0
    rnd = qmode == 1
    qinv = 1.0 / q if q > 0.0 else 0.0
    one_af = 1.0 - a_f

    P00 = C[i, W_P00]
    P01 = C[i, W_P01]
    P02 = C[i, W_P02]
    P10 = C[i, W_P10]
    P11 = C[i, W_P11]
    P12 = C[i, W_P12]
    A0 = C[i, W_A0]
    A1 = C[i, W_A1]
    A2 = C[i, W_A2]
    A3 = C[i, W_A3]
    A4 = C[i, W_A4]
    A5 = C[i, W_A5]
    B0 = C[i, W_B0]
    B1 = C[i, W_B1]
    B2 = C[i, W_B2]
    B3 = C[i, W_B3]
    B4 = C[i, W_B4]
    B5 = C[i, W_B5]
    n0 = C[i, W_N0]
    n1 = C[i, W_N1]
    d0 = C[i, W_D0]
    d1 = C[i, W_D1]
    thw = C[i, W_THW]
    tmax = C[i, W_TMAX]
    bv = C[i, W_BV]
    visc = C[i, W_VISC]
    hJt = C[i, W_HJT]
    FP00 = C[i, W_FP00]
    FP01 = C[i, W_FP01]
    FP02 = C[i, W_FP02]
    FP10 = C[i, W_FP10]
    FP11 = C[i, W_FP11]
    FP12 = C[i, W_FP12]
    FA0 = C[i, W_FA0]
    FA1 = C[i, W_FA1]
    FA2 = C[i, W_FA2]
    FA3 = C[i, W_FA3]
    FA4 = C[i, W_FA4]
    FA5 = C[i, W_FA5]
    FB0 = C[i, W_FB0]
    FB1 = C[i, W_FB1]
    FB2 = C[i, W_FB2]
    FB3 = C[i, W_FB3]
    FB4 = C[i, W_FB4]
    FB5 = C[i, W_FB5]

    th = C[i, W_TH0]
    om = C[i, W_OM0]
    if noquant:
        thq_prev = th
    elif rnd:
        thq_prev = q * np.floor(th / q + 0.5)
    else:
        thq_prev = q * np.floor(th / q)
    x0 = thq_prev - thw
    if m == 2:
        ds = (0.0 + d0) + d1
        ns = (0.0 + n0) + n1
    else:
        ds = 0.0 + d0
        ns = 0.0 + n0
    dc = ns / ds if abs(ds) > 1e-300 else 0.0
    x1 = x0
    y1 = dc * x0
    den_one = d0 == 1.0
    KE0 = hJt * (om * om)
    KE = KE0
    tsat_lo = tmax * (1 - 1e-12)
    om_hat = 0.0
    E = 0.0
    Wm = 0.0
    Db = 0.0
    Dv = 0.0
    alive = True
    div_at = np.inf
    why = WHY_NONE
    xpre = 0.0
    wm_t = 0.0
    min_Em = 0.0
    min_E = 0.0
    max_pen = 0.0
    tlo = np.inf
    thi = -np.inf
    lerr = 0.0
    last_sign = 0.0
    pf_c = False
    pf_m = False
    pf_e = False
    pf_p = False
    buf = np.zeros(d + 1)
    slot = 0
    tm = 0.0
    rcount = 0
    meas = cfg[9] != 0
    acc = _acc0()
    for k in range(n_steps + 1):
        if noquant:
            thq = th
        else:
            thq = _quantize(th, q, qinv, rnd)
        dth = thq - thq_prev
        if k > 0:
            om_hat = a_f * om_hat + one_af * (dth / T)
        else:
            om_hat = 0.0
        thq_prev = thq
        x = thq - thw
        if uni:
            contact = side * x > 0.0
            tau_h = -n0 * x - n1 * om_hat if contact else 0.0
        else:
            if m == 2:
                y = n0 * x + n1 * x1
                y = y - d1 * y1
            else:
                y = n0 * x
            if not den_one:
                y = y / d0
            x1 = x
            y1 = y
            tau_h = -y
            contact = x > 0.0
        um = tau_h
        P = -tau_h * om_hat
        if d == 0:
            um_a = um
        else:
            buf[slot] = um
            slot = slot + 1 if slot < d else 0
            um_a = buf[slot]
        tm_o = tm  # the command held from kT (the previous one with a fractional delay)
        tm = min(max(um_a, -tmax), tmax)
        if frac:  # the sec. 4.1 observer counts the torque held over the sample (control_laws.observe_nb)
            um_s = min(max(w_old * tm_o + w_new * tm, -tmax), tmax)
        else:
            tm_o = tm
            um_s = min(max(tm, -tmax), tmax)
        E = E - um_s * om_hat * T
        res = KE - KE0 - (0.0 + Wm - Db - Dv - 0.0)
        if not abs(res) <= lerr:  # a NaN residual stays visible, as in the general kernel
            lerr = abs(res)
        min_Em = min(min_Em, -Wm)
        min_E = min(min_E, E)
        max_pen = max(max_pen, side * (th - thw))
        if k >= tail_start:
            tlo = min(tlo, th)
            thi = max(thi, th)
        if k <= tail_start:
            xpre = max(xpre, abs(th - thw))
            if k == tail_start:
                wm_t = Wm
        if events:
            tk = k * T
            first = k == 0
            msat = (abs(um) >= tsat_lo) and (tmax > 0.0) and (um != 0.0)
            eneg = E < 0.0
            pneg = P < 0.0
            if alive:
                if (first and contact) or (not first and contact != pf_c):
                    _event(ev_t, ev_c, ev_n, i, tk, EV.CONTACT if contact else EV.RELEASE, maxev)
                if (first and msat) or (not first and msat != pf_m):
                    _event(ev_t, ev_c, ev_n, i, tk, EV.MOTOR_SATURATED if msat else EV.MOTOR_UNSATURATED, maxev)
                if (first and eneg) or (not first and eneg != pf_e):
                    _event(ev_t, ev_c, ev_n, i, tk, EV.OBSERVER_NEGATIVE if eneg else EV.OBSERVER_NONNEGATIVE, maxev)
                if (first and pneg) or (not first and pneg != pf_p):
                    _event(ev_t, ev_c, ev_n, i, tk, EV.POWER_NEGATIVE if pneg else EV.POWER_NONNEGATIVE, maxev)
            pf_c = contact
            pf_m = msat
            pf_e = eneg
            pf_p = pneg
            sg = _sgn(om_hat)
            if sg != 0.0:
                if last_sign != 0.0 and sg != last_sign and alive:
                    _event(ev_t, ev_c, ev_n, i, tk, EV.REVERSAL, maxev)
                last_sign = sg
        if meas and rcount == 0:
            _measure(acc, MC, i, k, th, om, tm_o)
        if keep:
            if rcount == 0:
                a = abs(tau_h)
                record(rec, i, k // rec_every, th, om, thq, om_hat, tau_h, tm_o, 0.0, 0.0, 1.0,
                       min(a, tmax) / a if a > 0.0 else 1.0, E, P, 0.0, Wm, Db, Dv, 0.0, KE, 0.0)
        rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if not alive:
            continue
        if frac:  # [kT, kT + t_f) under the previous command, then the rest of the sample under the new one
            f_th = FP00 * th + FP01 * om + FP02 * tm_o
            f_om = FP10 * th + FP11 * om + FP12 * tm_o
            q0 = (FA0 * th + FA1 * om + FA2 * tm_o) * th + (FA3 * om + FA4 * tm_o) * om + FA5 * tm_o * tm_o
            q1 = (FB0 * th + FB1 * om + FB2 * tm_o) * th + (FB3 * om + FB4 * tm_o) * om + FB5 * tm_o * tm_o
            n_th = P00 * f_th + P01 * f_om + P02 * tm
            n_om = P10 * f_th + P11 * f_om + P12 * tm
            q0 += (A0 * f_th + A1 * f_om + A2 * tm) * f_th + (A3 * f_om + A4 * tm) * f_om + A5 * tm * tm
            q1 += (B0 * f_th + B1 * f_om + B2 * tm) * f_th + (B3 * f_om + B4 * tm) * f_om + B5 * tm * tm
        else:
            n_th = P00 * th + P01 * om + P02 * tm
            n_om = P10 * th + P11 * om + P12 * tm
            q0 = (A0 * th + A1 * om + A2 * tm) * th + (A3 * om + A4 * tm) * om + A5 * tm * tm
            q1 = (B0 * th + B1 * om + B2 * tm) * th + (B3 * om + B4 * tm) * om + B5 * tm * tm
        ke = hJt * (n_om * n_om)
        # = not finite(ke, theta, omega, tau_m) or |theta| > limit or |omega| > limit (NaN compares
        # false); ke is finite whenever |omega| <= omega_limit (run_wall's precondition)
        if not (abs(n_th) <= th_lim and abs(n_om) <= om_lim and abs(tm) < np.inf and abs(tau_h) < np.inf
                and abs(q1) < np.inf):
            # the general kernel's reasons, in its order of precedence
            if not abs(tau_h) < np.inf:
                why = WHY_ENV
            elif not (abs(n_th) < np.inf and abs(n_om) < np.inf and abs(tm) < np.inf and abs(q1) < np.inf):
                why = WHY_NONFINITE
            else:
                why = WHY_LIMIT
            div_at = (k + 1) * T
            alive = False
            if events:
                _event(ev_t, ev_c, ev_n, i, (k + 1) * T, EV.DIVERGED, maxev)
        else:
            th = n_th
            om = n_om
            Wm = Wm + q1
            Dv = Dv + bv * q0
            Db = Db + visc * q0
            KE = ke

    store(summ, fled, i, alive, div_at, 0.0, min_Em, min_E, max_pen, tlo, thi, lerr, KE0, why, xpre, wm_t, 0.0,
          0.0, Wm, Db, Dv, 0.0, KE, 0.0)
    if meas:
        _store_meas(i, acc, wm)


@njit(parallel=True, **_JIT)
def _kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    nb = C.shape[0]
    keep = cfg[7] != 0
    events = cfg[4] > 0
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm)


@njit(parallel=True, **_JIT)
def _kernel_summaries(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    """:func:`_kernel` without series and events (a sweep's run): the flags are constants here, so the
    compiler drops the recording and the event calls from the sample loop."""
    nb = C.shape[0]
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, False, False, MC, wm)


def run_wall(C, n_steps, d, qmode, record_every, maxev, keep, T, q, a_f, theta_limit, omega_limit, m, n_rec,
             unilateral=False, side=1, MC=None, fractional=0.0):
    """Allocate the outputs (the general kernel's layout) and run the wall kernel.

    Parameters
    ----------
    C : ndarray (nb, N_COEF)
        Per-member coefficients (columns ``W_*``; for a unilateral wall
        ``W_N0``, ``W_N1`` hold K and B).
    unilateral, side
        Unilateral wall ``-K x - B omega_hat`` while ``side x > 0`` (else the
        LTI environment of order ``m``).
    maxev : int
        Event buffer length per member (0: no events).
    theta_limit, omega_limit : float
        Divergence limits; must be finite, with ``J_t omega_limit^2 / 2``
        finite (the caller checks; the kernel relies on it).
    MC : ndarray (nb, N_MC), optional
        Coefficients (columns ``MC_*``) of the in-kernel measurements of a
        released device (:func:`_measure`), taken every ``record_every``
        samples; None: no measurements.
    fractional : float
        t_f / T of a fractional delay (0: none): the ``W_FP*``, ``W_FA*``, ``W_FB*`` columns
        propagate [kT, kT + t_f) under the previous command, the ``W_P*``,
        ``W_A*``, ``W_B*`` columns the rest of the sample under the new one.

    Returns
    -------
    summ, fled, rec, ev_t, ev_c, ev_n
        As :func:`stabkit.simulation.kernel_numba.run_kernel`.
    wm : ndarray (N_M, nb) or None
        The measurements (rows ``M_*``), only when ``MC`` is given.
    """
    nb = C.shape[0]
    meas = MC is not None
    cfg = np.array([n_steps, d, qmode, record_every, maxev, int(0.75 * n_steps), m, int(bool(keep)),
                    int(bool(unilateral)), int(meas), int(fractional > 0)], dtype=np.int64)
    fcfg = np.array([T, q, a_f, theta_limit, omega_limit, float(side), float(fractional)], dtype=np.float64)
    summ, fled, rec, ev_t, ev_c, ev_n = outputs(nb, n_rec, keep, maxev)
    C = np.ascontiguousarray(C, dtype=np.float64)
    MCa = np.ascontiguousarray(MC, dtype=np.float64) if meas else np.zeros((0, N_MC))
    wm = np.empty((N_M, nb)) if meas else np.empty((N_M, 0))
    kernel = _kernel if (keep or maxev > 0) else _kernel_summaries
    kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MCa, wm)
    return summ, fled, rec, ev_t, ev_c, ev_n, (wm if meas else None)
