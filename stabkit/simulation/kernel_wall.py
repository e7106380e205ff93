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

What it shares with the general kernel: the phases of
:mod:`stabkit.simulation.kernel_step` (the encoder's first reading and the
velocity estimate :func:`~stabkit.simulation.kernel_step.sense`, the LTI
environment :func:`~stabkit.simulation.kernel_step.lti_start` /
:func:`~stabkit.simulation.kernel_step.lti_short`, the delay line, the ledger
residual, the event buffer :func:`~stabkit.simulation.kernel_step.event`, the
series, the divergence reason and the summaries). Written by hand here, in the
same arithmetic order (tests/test_sim_bit_identity.py checks both kernels
against the recorded reference, tests/test_sim_fastpath.py against each
other), are the parts whose inlined helper measured slower in this loop (one
process, serial form, CPU time, base and helper version alternated): the
running summaries (:func:`~stabkit.simulation.kernel_step.bookkeep` ran the
walls at 0.55 of this loop's speed), the events
(:func:`~stabkit.simulation.kernel_step.log_events`, its flags in an array: a
run with series and events at 0.2, and still at 0.5 to 0.8 as a helper of
its own with the flags in scalars, called or inlined), the unilateral wall's torque
(:func:`~stabkit.simulation.kernel_step.unilateral`: 0.90) and the
motor-only command and observer (the special case of
:func:`stabkit.simulation.control_laws.control` and ``observer_nb`` without a
brake). A change to those phases there must be made here too. Its own is the
integration (:func:`_zoh`).

Speed: the state and coefficients of a member are scalars held in registers
(no per-sample array traffic), one member per ``prange`` iteration
(:func:`_one`). Advancing two members per loop through tuples of their
states was slower (the tuples spill to the stack, which costs more than the
overlap of the two dependency chains gains). A run without series and
events (a sweep's) enters through :func:`_kernel_summaries`, where those
two flags are constants: their code, never taken, otherwise stays in the
sample loop and costs it registers. Blocks of members advanced in lockstep
are faster only in the form of :mod:`stabkit.simulation.kernel_sweep_block`:
blocks of 32 lanes or more, each phase a loop over the lanes that LLVM
vectorises, which the released-wall sweep's common shape runs instead of
:func:`_kernel_sweep` (with fewer lanes the vectorised loops never run and
the interleaved scalar code gains much less). It repeats, as selects, what
:func:`_one` writes by hand for ``ledger`` False (the command, the
summaries, the divergence test) and :func:`_measure`: a change to those
here must be made there too (tests/test_sweep_block.py compares the two).
The released-wall sweep enters through :func:`_kernel_sweep` (the shapes the
blocked kernel does not cover, e.g. a fractional delay), where a third
constant, ``ledger`` False, also drops what its measurement never reads
(:mod:`stabkit.sweep.lean`): the observer, the ``int omega^2`` form and the
dissipation it weighs, the ledger residual, the minimum of the motor's port
energy and the penetration. It keeps the motor's work (the runaway test of
:func:`stabkit.simulation.result.verdicts` reads it) and takes the kinetic
energy once, at the end.

The kernel can also take, every ``record_every`` samples, the measurements
of a released device that the sweep's ``measure_released`` would otherwise
compute from the recorded series (:func:`_measure`: the Colgate-Schenkel
storage function, its rise above its running minimum, the least-squares sums
of the displayed stiffness), so that a sweep needs no series at all.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..models.codes import EventKind as EV
from ..models.codes import QuantizerMode as QM
from ..models.codes import Why
from ._jit import HAVE_NUMBA, JIT as _JIT, clip, njit, prange, sgn
from .kernel_step import (delay1, event, first_reading, ledger_residual, lti_short,
                          lti_start, outputs, record, sense, store, why_diverged)

__all__ = ["HAVE_NUMBA", "WallRun", "run_wall", "wall_inputs"]


# integer configuration (``cfg``) and float configuration (``fcfg``)
G_NSTEPS, G_DELAY, G_QMODE, G_RECEVERY, G_MAXEV, G_TAIL, G_NLTI, G_KEEP, G_UNI, G_MEAS, G_FRAC = range(11)
H_T, H_Q, H_AF, H_THLIM, H_OMLIM, H_SIDE, H_WO = range(7)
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
def _coefs(C, i, j):
    """Member i's 18 coefficients from column j (``W_P00`` or ``W_FP00``): the theta and omega rows of
    the ZOH propagator, then the packed weights of ``int omega^2`` and ``int tau_m omega``."""
    return (C[i, j], C[i, j + 1], C[i, j + 2], C[i, j + 3], C[i, j + 4], C[i, j + 5], C[i, j + 6], C[i, j + 7],
            C[i, j + 8], C[i, j + 9], C[i, j + 10], C[i, j + 11], C[i, j + 12], C[i, j + 13], C[i, j + 14],
            C[i, j + 15], C[i, j + 16], C[i, j + 17])


@njit(inline="always", **_JIT)
def _zoh(c, th, om, tm):
    """The exact ZOH step over the coefficients c of :func:`_coefs` from (theta, omega) under tau_m:
    ``(theta, omega, int omega^2, int tau_m omega)`` (the quadratic forms as the general kernel's ``_qf``)."""
    return (c[0] * th + c[1] * om + c[2] * tm, c[3] * th + c[4] * om + c[5] * tm,
            (c[6] * th + c[7] * om + c[8] * tm) * th + (c[9] * om + c[10] * tm) * om + c[11] * tm * tm,
            (c[12] * th + c[13] * om + c[14] * tm) * th + (c[15] * om + c[16] * tm) * om + c[17] * tm * tm)


@njit(inline="always", **_JIT)
def _run_config(cfg, fcfg):
    """The run's configuration (``G_*``, ``H_*``) as scalars, in the order :func:`_one` unpacks them.

    ``w_old`` = t_f / T: a fractional delay holds the previous command over [kT, kT + t_f).
    """
    q, w_old = fcfg[H_Q], fcfg[H_WO]
    return (cfg[G_NSTEPS], cfg[G_DELAY], cfg[G_RECEVERY], cfg[G_MAXEV], cfg[G_TAIL], cfg[G_NLTI], cfg[G_UNI] != 0,
            cfg[G_MEAS] != 0, cfg[G_FRAC] != 0, fcfg[H_T], q, fcfg[H_AF], fcfg[H_THLIM], fcfg[H_OMLIM], fcfg[H_SIDE],
            w_old, 1.0 - w_old, cfg[G_QMODE] == QM.NONE, cfg[G_QMODE] == QM.ROUND, 1.0 / q if q > 0.0 else 0.0)


@njit(inline="always", **_JIT)
def _member_coefs(C, i):
    """Member i's coefficients (columns ``W_*``) but the steps' (:func:`_coefs`), in the order :func:`_one`
    unpacks them: the environment, the device, the initial state and the torque from which the motor counts
    as saturated (events)."""
    return (C[i, W_N0], C[i, W_N1], C[i, W_D0], C[i, W_D1],
            C[i, W_THW], C[i, W_TMAX], C[i, W_BV], C[i, W_VISC], C[i, W_HJT], C[i, W_TH0], C[i, W_OM0],
            C[i, W_TMAX] * (1 - 1e-12))


@njit(inline="always", **_JIT)
def _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm, ledger):
    """Member i: the whole sample loop, state in scalars; the general kernel's phases, its own integration.

    ``ledger`` False (a constant of :func:`_kernel_sweep`): only what the released-wall sweep reads is
    computed (module docstring); the summaries it skips are stored as NaN.
    """
    (n_steps, d, rec_every, maxev, tail_start, m, uni, meas, frac, T, q, a_f, th_lim, om_lim, side, w_old, w_new,
     noquant, rnd, qinv) = _run_config(cfg, fcfg)
    c, cf = _coefs(C, i, W_P00), _coefs(C, i, W_FP00)  # the sample (or [t_f, T)); [0, t_f) of a fractional delay
    n0, n1, d0, d1, thw, tmax, bv, visc, hJt, th, om, tsat_lo = _member_coefs(C, i)
    thq_prev = first_reading(th, noquant, rnd, q)
    x1, y1, den_one = lti_start(thq_prev - thw, n0, n1, d0, d1, m)
    KE0 = KE = hJt * (om * om)
    om_hat = E = Wm = Db = Dv = xpre = wm_t = min_Em = min_E = max_pen = lerr = tm = 0.0
    alive, why, div_at, tlo, thi, slot, rcount = True, Why.NONE.value, np.inf, np.inf, -np.inf, 0, 0
    buf, acc, last_sign, pf_c, pf_m, pf_e, pf_p = np.zeros(d + 1), _acc0(), 0.0, False, False, False, False
    for k in range(n_steps + 1):
        thq, dth, om_hat = sense(k, th, thq_prev, om_hat, noquant, q, qinv, rnd, a_f, T)
        thq_prev, x = thq, thq - thw
        if uni:
            contact = side * x > 0.0  # kernel_step.unilateral, by hand: the inlined helper ran this loop at 0.9
            tau_h = -n0 * x - n1 * om_hat if contact else 0.0
        else:
            y = lti_short(x, x1, y1, n0, n1, d0, d1, m, den_one)
            x1, y1, tau_h, contact = x, y, -y, x > 0.0
        um, P = tau_h, -tau_h * om_hat  # MotorOnly: the motor asks for the reference torque
        if d == 0:
            um_a = um
        else:
            um_a, slot = delay1(buf, slot, d, um)
        tm_o = tm  # held from kT (the previous command, fractional delay)
        tm = clip(um_a, -tmax, tmax)
        if frac:  # the sec. 4.1 observer counts the torque held over the sample (control_laws.observer_nb, no brake)
            um_s = clip(w_old * tm_o + w_new * tm, -tmax, tmax)
        else:
            tm_o = tm
            um_s = clip(tm, -tmax, tmax)
        if ledger:
            E = E - um_s * om_hat * T
            res = ledger_residual(KE, KE0, 0.0, Wm, Db, Dv, 0.0)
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
        if events:  # kernel_step.log_events (no brake) by hand, the flags in scalars: see the module docstring
            tk, first, eneg, pneg = k * T, k == 0, E < 0.0, P < 0.0
            msat = (abs(um) >= tsat_lo) and (tmax > 0.0) and (um != 0.0)
            if alive:
                if (first and contact) or (not first and contact != pf_c):
                    event(ev_t, ev_c, ev_n, i, tk, EV.CONTACT if contact else EV.RELEASE, maxev)
                if (first and msat) or (not first and msat != pf_m):
                    event(ev_t, ev_c, ev_n, i, tk, EV.MOTOR_SATURATED if msat else EV.MOTOR_UNSATURATED, maxev)
                if (first and eneg) or (not first and eneg != pf_e):
                    event(ev_t, ev_c, ev_n, i, tk, EV.OBSERVER_NEGATIVE if eneg else EV.OBSERVER_NONNEGATIVE, maxev)
                if (first and pneg) or (not first and pneg != pf_p):
                    event(ev_t, ev_c, ev_n, i, tk, EV.POWER_NEGATIVE if pneg else EV.POWER_NONNEGATIVE, maxev)
            pf_c, pf_m, pf_e, pf_p, sg = contact, msat, eneg, pneg, sgn(om_hat)
            if sg != 0.0:
                if last_sign != 0.0 and sg != last_sign and alive:
                    event(ev_t, ev_c, ev_n, i, tk, EV.REVERSAL, maxev)
                last_sign = sg
        if meas and rcount == 0:
            _measure(acc, MC, i, k, th, om, tm_o)
        if keep and rcount == 0:
            a = abs(tau_h)
            record(rec, i, k // rec_every, th, om, thq, om_hat, tau_h, tm_o, 0.0, 0.0, 1.0,
                   min(a, tmax) / a if a > 0.0 else 1.0, E, P, 0.0, Wm, Db, Dv, 0.0, KE, 0.0)
        rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if not alive:
            continue
        if frac:  # [kT, kT + t_f) under the previous command, then the rest of the sample under the new one
            f_th, f_om, q0, q1 = _zoh(cf, th, om, tm_o)
            n_th, n_om, r0, r1 = _zoh(c, f_th, f_om, tm)
            q0, q1 = q0 + r0, q1 + r1
        else:
            n_th, n_om, q0, q1 = _zoh(c, th, om, tm)
        # = not finite(KE, theta, omega, tau_m) or beyond the limits (NaN compares false); KE is finite whenever
        # |omega| <= omega_limit (run_wall's precondition); the reason is found only when it is needed
        if not (abs(n_th) <= th_lim and abs(n_om) <= om_lim and abs(tm) < np.inf and abs(tau_h) < np.inf
                and abs(q1) < np.inf):
            why = why_diverged(abs(tau_h) < np.inf, abs(n_th) < np.inf and abs(n_om) < np.inf and abs(tm) < np.inf
                               and abs(q1) < np.inf, False)
            div_at, alive = (k + 1) * T, False
            if events:
                event(ev_t, ev_c, ev_n, i, (k + 1) * T, EV.DIVERGED, maxev)
        elif ledger:
            th, om, Wm, Dv, Db, KE = n_th, n_om, Wm + q1, Dv + bv * q0, Db + visc * q0, hJt * (n_om * n_om)
        else:  # W_motor for the runaway test; the kinetic energy is taken once, at the end
            th, om, Wm = n_th, n_om, Wm + q1
    if not ledger:  # the same product of the same final omega as the per-sample update
        KE, nan = hJt * (om * om), np.nan
        min_Em = min_E = max_pen = lerr = Db = Dv = nan
    store(summ, fled, i, alive, div_at, 0.0, min_Em, min_E, max_pen, tlo, thi, lerr, KE0, why, xpre, wm_t, 0.0,
          0.0, Wm, Db, Dv, 0.0, KE, 0.0)
    if meas:
        _store_meas(i, acc, wm)


@njit(parallel=True, **_JIT)
def _kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    nb = C.shape[0]
    keep = cfg[G_KEEP] != 0
    events = cfg[G_MAXEV] > 0
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, keep, events, MC, wm, True)


@njit(parallel=True, **_JIT)
def _kernel_summaries(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    """:func:`_kernel` without series and events (a sweep's run): the flags are constants here, so the
    compiler drops the recording and the event calls from the sample loop."""
    nb = C.shape[0]
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, False, False, MC, wm, True)


@njit(parallel=True, **_JIT)
def _kernel_sweep(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MC, wm):
    """:func:`_kernel_summaries` without the energy ledger, the observer and the penetration (the
    released-wall sweep's run, :func:`run_wall` ``ledger=False``): the sample loop keeps only the state,
    the divergence test, the tail's range, the runaway test's W_motor and the measurements."""
    nb = C.shape[0]
    for i in prange(nb):
        _one(i, cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, False, False, MC, wm, False)


class WallRun(NamedTuple):
    """The run-wide configuration of a wall-kernel run (:func:`run_wall`; fields as there)."""

    n_steps: int
    delay: int
    qmode: int  # QuantizerMode
    record_every: int
    maxev: int
    keep: bool
    T: float
    q: float
    a_f: float
    theta_limit: float
    omega_limit: float
    m: int
    n_rec: int
    unilateral: bool = False
    side: int = 1
    fractional: float = 0.0
    ledger: bool = True


def run_wall(C, run: WallRun, MC=None):
    """Allocate the outputs (the general kernel's layout) and run the wall kernel.

    Parameters
    ----------
    C : ndarray (nb, N_COEF)
        Per-member coefficients (columns ``W_*``; for a unilateral wall
        ``W_N0``, ``W_N1`` hold K and B).
    run : WallRun
        The run's configuration: samples ``n_steps``, delay, quantizer mode
        (:class:`~stabkit.models.codes.QuantizerMode`) and resolution ``q``,
        recording (``record_every``, ``keep``, ``n_rec``), ``T``, the
        velocity filter's ``a_f``, the environment's order ``m`` and the
        fields below.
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
    ledger : bool
        False (no series, no events only): skip what the released-wall sweep
        does not read (:func:`_kernel_sweep`); the summaries ``S_MINEM``,
        ``S_MINE``, ``S_MAXPEN``, ``S_LEDERR`` and the final ``L_DB``, ``L_DV``
        are NaN, every other output is the same to the bit.

    Returns
    -------
    summ, fled, rec, ev_t, ev_c, ev_n
        As :func:`stabkit.simulation.kernel_numba.run_kernel`.
    wm : ndarray (N_M, nb) or None
        The measurements (rows ``M_*``), only when ``MC`` is given.
    """
    if not run.ledger and (run.keep or run.maxev > 0):
        raise ValueError("ledger=False is a summaries-only run (keep=False, maxev=0)")
    cfg, fcfg, C, MCa, wm, (summ, fled, rec, ev_t, ev_c, ev_n) = wall_inputs(C, run, MC)
    kernel = _kernel if (run.keep or run.maxev > 0) else (_kernel_summaries if run.ledger else _kernel_sweep)
    kernel(cfg, fcfg, C, summ, fled, rec, ev_t, ev_c, ev_n, MCa, wm)
    return summ, fled, rec, ev_t, ev_c, ev_n, (wm if MC is not None else None)


def wall_inputs(C, run: WallRun, MC=None):
    """The wall kernels' arrays of a run (:func:`run_wall`; also the blocked sweep kernel's,
    :mod:`stabkit.simulation.kernel_sweep_block`).

    Returns
    -------
    cfg, fcfg : ndarray
        The integer (``G_*``) and float (``H_*``) configuration.
    C, MC : ndarray
        The coefficients as contiguous float64 (``MC`` of shape (0, N_MC) without measurements).
    wm : ndarray (N_M, nb)
        The measurements' output (shape (N_M, 0) without them).
    outs : tuple
        ``summ, fled, rec, ev_t, ev_c, ev_n`` of :func:`stabkit.simulation.kernel_step.outputs`.
    """
    (n_steps, d, qmode, record_every, maxev, keep, T, q, a_f, theta_limit, omega_limit, m, n_rec, unilateral, side,
     fractional, ledger) = run
    nb = C.shape[0]
    meas = MC is not None
    cfg = np.array([n_steps, d, qmode, record_every, maxev, int(0.75 * n_steps), m, int(bool(keep)),
                    int(bool(unilateral)), int(meas), int(fractional > 0)], dtype=np.int64)
    fcfg = np.array([T, q, a_f, theta_limit, omega_limit, float(side), float(fractional)], dtype=np.float64)
    C = np.ascontiguousarray(C, dtype=np.float64)
    MCa = np.ascontiguousarray(MC, dtype=np.float64) if meas else np.zeros((0, N_MC))
    wm = np.empty((N_M, nb)) if meas else np.empty((N_M, 0))
    return cfg, fcfg, C, MCa, wm, outputs(nb, n_rec, keep, maxev)
