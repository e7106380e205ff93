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
  zero in this shape (and the brake's viscous part only adds ``visc int omega^2``).

The sample's phases (encoder, environment, control law, actuators,
bookkeeping, events, recording, final summaries) are the shared inline
functions of :mod:`stabkit.simulation.kernel_step` and
:func:`stabkit.simulation.control_laws.control`, the same as the general
kernel's, so the results are the same to the last bit
(tests/test_sim_bit_identity.py); only the update between samples
(:func:`_sample`) is this shape's own.

Speed: the state and coefficients of a member are scalars held in registers
(no per-sample array traffic; the update's coefficients are one tuple of
floats loaded before the loop), one member per ``prange`` iteration
(:func:`_one`); the shared helpers take and return scalars only, since an
array passed to an inlined helper at every sample costs reference counting.
Advancing two members per loop through tuples of their states was slower
(the tuples spill to the stack, which costs more than the overlap of the two
dependency chains gains).

The kernel can also take, every ``record_every`` samples, the measurements
of a released device that the sweep's ``measure_released`` would otherwise
compute from the recorded series (:func:`_measure`: the Colgate-Schenkel
storage function, its rise above its running minimum, the least-squares sums
of the displayed stiffness), so that a sweep needs no series at all.
"""
from __future__ import annotations

import numpy as np

from ..models.codes import ControllerCode, EventKind, Why
from ._jit import HAVE_NUMBA, JIT, njit, prange
from .control_laws import control
from .kernel_step import (N_PF, actuators, bookkeep, delay_line, event, first_reading, ledger_residual,
                          log_events, lti_short, lti_start, outputs, record, sense, store, unilateral, why_diverged)

__all__ = ["HAVE_NUMBA", "run_wall"]


# per-lane coefficient columns
(W_P00, W_P01, W_P02, W_P10, W_P11, W_P12, W_A0, W_A1, W_A2, W_A3, W_A4, W_A5, W_B0, W_B1, W_B2, W_B3,
 W_B4, W_B5, W_N0, W_N1, W_D0, W_D1, W_THW, W_TMAX, W_BV, W_VISC, W_HJT, W_TH0, W_OM0) = range(29)
N_COEF = 29

# per-member coefficients of the in-kernel measurements of a released device (``wall_measures``)
(MC_THW, MC_HJT, MC_HK, MC_TAU, MC_XS, MC_LOFF, MC_CB) = range(7)
N_MC = 7
# accumulators / outputs of the measurements (rows of ``wm``)
(M_HMIN, M_RISE, M_H0, M_FIN, M_XX, M_XW, M_WW, M_XT, M_WT) = range(9)
N_M = 9


@njit(inline="always", **JIT)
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


@njit(inline="always", **JIT)
def _acc0():
    acc = np.zeros(N_M)
    acc[M_HMIN] = np.inf
    acc[M_RISE] = -np.inf
    acc[M_FIN] = 1.0
    return acc


@njit(inline="always", **JIT)
def _store_meas(i, acc, wm):
    for r in range(N_M):
        wm[r, i] = acc[r]


@njit(inline="always", **JIT)
def _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm):
    """Member i: the shared sample phases of :mod:`~stabkit.simulation.kernel_step`, the wall's own update."""
    n_steps, d, qmode, rec_every, maxev, tail_start, m = cfg[0], cfg[1], cfg[2], cfg[3], cfg[4], cfg[5], cfg[6]
    T, q, a_f, th_lim, om_lim, side = fcfg[0], fcfg[1], fcfg[2], fcfg[3], fcfg[4], fcfg[5]
    uni = cfg[8] != 0
    meas = cfg[9] != 0
    noquant = qmode == 0
    rnd = qmode == 1
    qinv = 1.0 / q if q > 0.0 else 0.0
    n0, n1, d0, d1 = C[i, W_N0], C[i, W_N1], C[i, W_D0], C[i, W_D1]
    thw, tmax, hJt = C[i, W_THW], C[i, W_TMAX], C[i, W_HJT]
    Z = _update_columns(C, i)
    th = C[i, W_TH0]
    om = C[i, W_OM0]
    thq_prev = first_reading(th, noquant, rnd, q)
    x1, y1, den_one = lti_start(thq_prev - thw, n0, n1, d0, d1, m)
    KE0 = hJt * (om * om)
    KE = KE0
    tsat_lo = tmax * (1 - 1e-12)
    om_hat = E = Wm = Db = Dv = xpre = wm_t = wo_t = min_W = min_Em = min_E = max_pen = lerr = tsb = tprev = 0.0
    alive = True
    div_at = np.inf
    why = Why.NONE.value
    tlo = np.inf
    thi = -np.inf
    pf = np.zeros(N_PF)
    buf_um = np.zeros(d + 1)
    buf_ub = np.zeros(d + 1)
    slot = 0
    rcount = 0
    acc = _acc0()
    for k in range(n_steps + 1):
        thq, dth, om_hat = sense(k, th, thq_prev, om_hat, noquant, q, qinv, rnd, a_f, T)
        thq_prev = thq
        x = thq - thw
        if uni:
            tau_h, contact = unilateral(x, side, n0, n1, om_hat)
        else:
            y = lti_short(x, x1, y1, n0, n1, d0, d1, m, den_one)
            x1 = x
            y1 = y
            tau_h = -y
            contact = x > 0.0
        um, ub, S, alpha, E, tsb, tprev = control(ControllerCode.MOTOR_ONLY, tau_h, om_hat, dth, T, E, tsb, tprev,
                                                  tmax, 0.0, 0.0, 0.0, tmax, 0.0, keep)
        P = -tau_h * om_hat
        um_a, ub_a = um, ub
        if d > 0:
            um_a, ub_a, slot = delay_line(buf_um, buf_ub, slot, d, um, ub)
        tm, Fb = actuators(um_a, ub_a, tmax, False, 0.0, 0.0)
        res = ledger_residual(KE, KE0, 0.0, Wm, Db, Dv, 0.0)
        lerr, min_W, min_Em, min_E, max_pen, tlo, thi, xpre, wm_t, wo_t = bookkeep(
            k, tail_start, th, thw, side, True, res, E, 0.0, Wm, lerr, min_W, min_Em, min_E, max_pen, tlo, thi,
            xpre, wm_t, wo_t)
        if events:
            log_events(ev_t, ev_c, ev_n, i, k, k * T, alive, maxev, pf, contact, um, tsat_lo, tmax, ub, E, P,
                       om_hat)
        if meas and rcount == 0:
            _measure(acc, MC, i, k, th, om, tm)
        if keep and rcount == 0:
            record(rec, i, k // rec_every, th, om, thq, om_hat, tau_h, tm, Fb, 0.0, S, alpha, E, P, 0.0, Wm, Db,
                   Dv, 0.0, KE, 0.0)
        rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if alive:
            th, om, Wm, Db, Dv, KE, why = _sample(Z, th, om, tm, Wm, Db, Dv, KE, tau_h, th_lim, om_lim)
            if why != Why.NONE:
                div_at = (k + 1) * T
                alive = False
                if events:
                    event(ev_t, ev_c, ev_n, i, (k + 1) * T, EventKind.DIVERGED, maxev)
    store(summ, fled, i, alive, div_at, min_W, min_Em, min_E, max_pen, tlo, thi, lerr, KE0, why, xpre, wm_t, wo_t,
          0.0, Wm, Db, Dv, 0.0, KE, 0.0)
    if meas:
        _store_meas(i, acc, wm)


@njit(inline="always", **JIT)
def _sample(Z, th, om, tm, Wm, Db, Dv, KE, tau_h, th_lim, om_lim):
    """The exact ZOH update over one sample and its ledger integrals, or the state kept and why it stops.

    ``Z``: the member's columns ``W_P00`` .. ``W_B5``, ``W_BV``, ``W_VISC``, ``W_HJT`` (a tuple, loaded once).
    Returns ``(theta, omega, W_motor, D_brake, D_viscous, KE, why)``.
    """
    P00, P01, P02, P10, P11, P12, A0, A1, A2, A3, A4, A5, B0, B1, B2, B3, B4, B5, bv, visc, hJt = Z
    n_th = P00 * th + P01 * om + P02 * tm
    n_om = P10 * th + P11 * om + P12 * tm
    q0 = (A0 * th + A1 * om + A2 * tm) * th + (A3 * om + A4 * tm) * om + A5 * tm * tm
    q1 = (B0 * th + B1 * om + B2 * tm) * th + (B3 * om + B4 * tm) * om + B5 * tm * tm
    # = not finite(ke, theta, omega, tau_m) or |theta| > limit or |omega| > limit (NaN compares
    # false); ke is finite whenever |omega| <= omega_limit (run_wall's precondition)
    if not (abs(n_th) <= th_lim and abs(n_om) <= om_lim and abs(tm) < np.inf and abs(tau_h) < np.inf
            and abs(q1) < np.inf):
        finite = abs(n_th) < np.inf and abs(n_om) < np.inf and abs(tm) < np.inf and abs(q1) < np.inf
        return th, om, Wm, Db, Dv, KE, why_diverged(abs(tau_h) < np.inf, finite, False)
    return n_th, n_om, Wm + q1, Db + visc * q0, Dv + bv * q0, hJt * (n_om * n_om), Why.NONE.value


@njit(inline="always", **JIT)
def _update_columns(C, i):
    """Member i's coefficients of :func:`_sample`, as a tuple."""
    return (C[i, W_P00], C[i, W_P01], C[i, W_P02], C[i, W_P10], C[i, W_P11], C[i, W_P12],
            C[i, W_A0], C[i, W_A1], C[i, W_A2], C[i, W_A3], C[i, W_A4], C[i, W_A5],
            C[i, W_B0], C[i, W_B1], C[i, W_B2], C[i, W_B3], C[i, W_B4], C[i, W_B5],
            C[i, W_BV], C[i, W_VISC], C[i, W_HJT])


@njit(parallel=True, **JIT)
def _kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    nb = C.shape[0]
    keep = cfg[7] != 0
    events = cfg[4] > 0
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm)


def run_wall(C, n_steps, d, qmode, record_every, maxev, keep, T, q, a_f, theta_limit, omega_limit, m, n_rec,
             unilateral=False, side=1, MC=None):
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
                    int(bool(unilateral)), int(meas)], dtype=np.int64)
    fcfg = np.array([T, q, a_f, theta_limit, omega_limit, float(side)], dtype=np.float64)
    summ, fled, rec, ev_t, ev_c, ev_n = outputs(nb, n_rec, keep, maxev)
    C = np.ascontiguousarray(C, dtype=np.float64)
    MCa = np.ascontiguousarray(MC, dtype=np.float64) if meas else np.zeros((0, N_MC))
    wm = np.empty((N_M, nb)) if meas else np.empty((N_M, 0))
    _kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MCa, wm)
    return summ, fled, rec, ev_t, ev_c, ev_n, (wm if meas else None)
