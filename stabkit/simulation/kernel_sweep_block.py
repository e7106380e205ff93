"""The released-wall sweep's kernel in blocks: a block of members advanced in lockstep, one sample at a time.

:func:`stabkit.simulation.kernel_wall._kernel_sweep` runs one member's whole
sample loop after the other (its state in scalars). One member's sample is a
chain of dependent operations (theta -> reading -> environment -> clipped
command -> ZOH step -> theta), so that loop waits on the latency of the
chain, not on the processor's throughput. Here a block of ``lanes`` members
(:data:`LANES`) takes sample k together: each phase of the sample is a loop
over the block's lanes, its state in the rows of one small array (one row per
variable, one column per member), so the chains of different members
overlap and LLVM vectorises the phases' lane loops (the reading's floor, the
min/max of the clip and of the summaries, the selects). Every per-member
``if`` of the scalar kernel is a select here: a member that diverged keeps
its state frozen, as the scalar kernel's ``continue`` keeps it, while its
neighbours go on. A block whose members share the ZOH rows and weights (a
sweep that keeps J and b, the common case; :func:`_shared_zoh`) reads them
from its first lane, so they stay in registers instead of being loaded per
lane and sample (about 1.17x).

Bit-identity: each member gets the same operations, in the same order, as in
:func:`stabkit.simulation.kernel_wall._one` with ``ledger`` False; numba
compiles without fastmath, so LLVM neither contracts a product and a sum
into an FMA nor reorders, and a vectorised operation rounds every lane as the
scalar one does. The reading, the environment and the divergence reason are
the shared phases of :mod:`stabkit.simulation.kernel_step` (``quantize``,
``sense``, ``lti_short``, ``unilateral``, ``why_diverged``) called per lane;
the motor-only command, the summaries and the measurements
(:func:`stabkit.simulation.kernel_wall._measure`) are written out as selects,
in the scalar kernel's order (tests/test_sweep_block.py holds every output to
the bit against the scalar kernel; tests/test_sweep_lean.py the sweep's
columns against ``simulate()``). numba's on-disk cache does not see edits of
those modules: clear ``__pycache__`` after one.

The shape it covers (:func:`applies`): a summaries-only run without the
ledger (the sweep's, ``kernel_wall.run_wall`` ``ledger=False``), no
fractional delay, an LTI environment of order <= 2 with ``den[0] == 1`` (the
spring-damper wall) or the unilateral wall; any integer delay, any quantizer
mode, with or without the velocity filter and the in-kernel measurements.
Other runs keep :func:`~stabkit.simulation.kernel_wall._kernel_sweep`
(:func:`stabkit.simulation.engine_numba._wall_runner` dispatches).

The block is 32 lanes (:data:`LANES`): LLVM's vectorised lane loop takes 32
lanes per iteration on the AVX-512 machine this was measured on (8 doubles
per register, 4 iterations interleaved); with fewer lanes only the loop's
scalar remainder runs (8 lanes: about 1.3x the scalar kernel), 64 lanes ran
as fast as 32, 128 slower (the block's rows, 8 bytes x 51 rows per lane, then
outgrow the 48 KiB L1 data cache). A trailing block has the members left; its
lanes past the vectorised part run the scalar remainder. Per core (one numba
thread, CPU time, alternated with the scalar kernel, 1000 points of the
bench's (K, B) sweep x 5 s) it runs 3 to 5 times the scalar kernel's
steps/s, the spread being the shared machine's load. The gain comes from
interleaving members, not from doing less: the same trick applied to the
bare hand-written loop of ``benchmarks/bench_simulator.py`` speeds it up as
much (its ``interleaved`` row).
"""
from __future__ import annotations

import numpy as np

from ..models.codes import Why
from . import kernel_wall as KW
from ._jit import JIT as _JIT, clip, njit, prange
from .kernel_step import first_reading, lti_short, lti_start, quantize, sense, store, unilateral, why_diverged

__all__ = ["ENABLED", "LANES", "applies", "run_block"]

#: members per block (see the module docstring)
LANES = 32
#: run the blocked kernel where it applies (tests switch it off to compare with the scalar kernel)
ENABLED = True

# rows of a block's coefficients ``cf``: the ZOH rows and the weights of int tau_m omega (kernel_wall's
# W_P*, W_B*), the environment, the device, and the measurements' coefficients (kernel_wall's MC_*)
(R_P00, R_P01, R_P02, R_P10, R_P11, R_P12, R_B0, R_B1, R_B2, R_B3, R_B4, R_B5, R_N0, R_N1, R_D1, R_THW, R_TMAX,
 R_HJT, R_MTHW, R_MHJT, R_MHK, R_MTAU, R_MXS, R_MLOFF, R_MCB) = range(25)
N_R = 25
_C_COLS = ((R_P00, KW.W_P00), (R_P01, KW.W_P01), (R_P02, KW.W_P02), (R_P10, KW.W_P10), (R_P11, KW.W_P11),
           (R_P12, KW.W_P12), (R_B0, KW.W_B0), (R_B1, KW.W_B1), (R_B2, KW.W_B2), (R_B3, KW.W_B3), (R_B4, KW.W_B4),
           (R_B5, KW.W_B5), (R_N0, KW.W_N0), (R_N1, KW.W_N1), (R_D1, KW.W_D1), (R_THW, KW.W_THW),
           (R_TMAX, KW.W_TMAX), (R_HJT, KW.W_HJT))
_MC_COLS = ((R_MTHW, KW.MC_THW), (R_MHJT, KW.MC_HJT), (R_MHK, KW.MC_HK), (R_MTAU, KW.MC_TAU), (R_MXS, KW.MC_XS),
            (R_MLOFF, KW.MC_LOFF), (R_MCB, KW.MC_CB))
# rows of a block's state ``x``: the scalar kernel's variables (X_THQP the previous reading, X_OMH omega_hat,
# X_X1/X_Y1 the LTI state, X_TAUH the reference torque, X_AL alive as 1/0), then the measurements' accumulators
(X_TH, X_OM, X_THQP, X_OMH, X_X1, X_Y1, X_TM, X_TAUH, X_WM, X_AL, X_WHY, X_DIV, X_TLO, X_THI, X_XPRE, X_WMT, X_KE0,
 X_HMIN, X_RISE, X_H0, X_FIN, X_XX, X_XW, X_WW, X_XT, X_WT) = range(26)
N_X = 26
_M_ROWS = ((KW.M_HMIN, X_HMIN), (KW.M_RISE, X_RISE), (KW.M_H0, X_H0), (KW.M_FIN, X_FIN), (KW.M_XX, X_XX),
           (KW.M_XW, X_XW), (KW.M_WW, X_WW), (KW.M_XT, X_XT), (KW.M_WT, X_WT))


@njit(inline="always", **_JIT)
def _load(L, C, MC, i0, cf, x, noquant, rnd, q, m):
    """Members i0 ... i0 + L - 1: their coefficients into ``cf``, their initial state into ``x``
    (the scalar kernel's initial values, :func:`~stabkit.simulation.kernel_wall._one`)."""
    for j in range(L):
        i = i0 + j
        for r, col in _C_COLS:
            cf[r, j] = C[i, col]
        for r, col in _MC_COLS:
            cf[r, j] = MC[i, col] if MC.shape[0] > 0 else 0.0
        th, om = C[i, KW.W_TH0], C[i, KW.W_OM0]
        thq = first_reading(th, noquant, rnd, q)
        x1, y1, _ = lti_start(thq - C[i, KW.W_THW], C[i, KW.W_N0], C[i, KW.W_N1], C[i, KW.W_D0], C[i, KW.W_D1], m)
        x[X_TH, j], x[X_OM, j], x[X_THQP, j], x[X_OMH, j], x[X_X1, j], x[X_Y1, j] = th, om, thq, 0.0, x1, y1
        x[X_TM, j] = x[X_WM, j] = x[X_XPRE, j] = x[X_WMT, j] = 0.0
        x[X_AL, j], x[X_WHY, j], x[X_DIV, j], x[X_TLO, j], x[X_THI, j] = 1.0, Why.NONE.value, np.inf, np.inf, -np.inf
        x[X_KE0, j] = C[i, KW.W_HJT] * (om * om)
        x[X_HMIN, j], x[X_RISE, j], x[X_FIN, j] = np.inf, -np.inf, 1.0  # kernel_wall._acc0
        x[X_H0, j] = x[X_XX, j] = x[X_XW, j] = x[X_WW, j] = x[X_XT, j] = x[X_WT, j] = 0.0


@njit(inline="always", **_JIT)
def _read_env(L, k, cf, x, m, uni, side, a_f, T, noquant, rnd, q, qinv):
    """Every lane's reading theta*(k) and reference torque tau_h(k) (row X_TAUH).

    The unilateral wall needs the velocity estimate (the filter's state X_OMH); the LTI environment
    reads theta* only. Its denominator's d0 is 1 (:func:`applies`).
    """
    if uni:
        for j in range(L):
            thq, _, om_hat = sense(k, x[X_TH, j], x[X_THQP, j], x[X_OMH, j], noquant, q, qinv, rnd, a_f, T)
            x[X_THQP, j], x[X_OMH, j] = thq, om_hat
            x[X_TAUH, j] = unilateral(thq - cf[R_THW, j], side, cf[R_N0, j], cf[R_N1, j], om_hat)[0]
    else:
        for j in range(L):
            th = x[X_TH, j]
            thq = th if noquant else quantize(th, q, qinv, rnd)  # = kernel_step.sense's reading
            xx = thq - cf[R_THW, j]
            y = lti_short(xx, x[X_X1, j], x[X_Y1, j], cf[R_N0, j], cf[R_N1, j], 1.0, cf[R_D1, j], m, True)
            x[X_X1, j], x[X_Y1, j], x[X_TAUH, j] = xx, y, -y


@njit(inline="always", **_JIT)
def _actuate(L, cf, x, buf, slot, d):
    """MotorOnly: the reference torque, delayed d samples (``kernel_step.delay1``, one ring buffer row per
    slot) and clipped to the motor's tau_max, is the held torque tau_m (row X_TM)."""
    if d == 0:
        for j in range(L):
            x[X_TM, j] = clip(x[X_TAUH, j], -cf[R_TMAX, j], cf[R_TMAX, j])
    else:
        nxt = slot + 1 if slot < d else 0
        for j in range(L):
            buf[slot, j] = x[X_TAUH, j]
        for j in range(L):
            x[X_TM, j] = clip(buf[nxt, j], -cf[R_TMAX, j], cf[R_TMAX, j])


@njit(inline="always", **_JIT)
def _tail(L, k, tail_start, cf, x):
    """The tail's range of theta, the farthest excursion before it and W_motor at its start."""
    if k >= tail_start:
        for j in range(L):
            x[X_TLO, j] = min(x[X_TLO, j], x[X_TH, j])
            x[X_THI, j] = max(x[X_THI, j], x[X_TH, j])
    if k <= tail_start:
        for j in range(L):
            x[X_XPRE, j] = max(x[X_XPRE, j], abs(x[X_TH, j] - cf[R_THW, j]))
        if k == tail_start:
            for j in range(L):
                x[X_WMT, j] = x[X_WM, j]


@njit(inline="always", **_JIT)
def _measure(L, k, cf, x):
    """:func:`stabkit.simulation.kernel_wall._measure` for every lane: the same expressions in the same
    order, its branches as selects (both sides computed, one kept)."""
    for j in range(L):
        th, om, tm = x[X_TH, j], x[X_OM, j], x[X_TM, j]
        xx = th - cf[R_MTHW, j]
        ax = abs(xx)
        u_in, u_out = cf[R_MHK, j] * xx * xx, cf[R_MTAU, j] * ax - cf[R_MLOFF, j]
        H = cf[R_MHJT, j] * om * om + (u_in if ax <= cf[R_MXS, j] else u_out) + cf[R_MCB, j] * om * om
        fin = abs(H) < np.inf
        H = H if fin else np.inf
        x[X_FIN, j] = x[X_FIN, j] if fin else 0.0
        x[X_H0, j] = H if k == 0 else x[X_H0, j]
        hmin = min(x[X_HMIN, j], H)
        x[X_HMIN, j] = hmin
        x[X_RISE, j] = max(x[X_RISE, j], H - hmin)
        ok = (abs(xx) < np.inf) & (abs(om) < np.inf) & (abs(tm) < np.inf)
        t = -tm
        s_xx, s_xw, s_ww = x[X_XX, j] + xx * xx, x[X_XW, j] + xx * om, x[X_WW, j] + om * om
        s_xt, s_wt = x[X_XT, j] + xx * t, x[X_WT, j] + om * t
        x[X_XX, j] = s_xx if ok else x[X_XX, j]
        x[X_XW, j] = s_xw if ok else x[X_XW, j]
        x[X_WW, j] = s_ww if ok else x[X_WW, j]
        x[X_XT, j] = s_xt if ok else x[X_XT, j]
        x[X_WT, j] = s_wt if ok else x[X_WT, j]


@njit(inline="always", **_JIT)
def _advance(L, t_next, cf, x, th_lim, om_lim, per_lane):
    """The ZOH step (``kernel_wall._zoh``: theta, omega, int tau_m omega) and the divergence test of every
    lane; a lane that diverges records why and when and keeps its state from then on.

    ``per_lane`` (a constant at each call site, 0 or 1): 0 reads every lane's ZOH coefficients from lane 0
    (:func:`_shared_zoh` holds), which the compiler then keeps in registers instead of loading them per lane.
    """
    for j in range(L):
        c = j * per_lane
        th, om, tm = x[X_TH, j], x[X_OM, j], x[X_TM, j]
        n_th = cf[R_P00, c] * th + cf[R_P01, c] * om + cf[R_P02, c] * tm
        n_om = cf[R_P10, c] * th + cf[R_P11, c] * om + cf[R_P12, c] * tm
        q1 = ((cf[R_B0, c] * th + cf[R_B1, c] * om + cf[R_B2, c] * tm) * th
              + (cf[R_B3, c] * om + cf[R_B4, c] * tm) * om + cf[R_B5, c] * tm * tm)
        env_ok = abs(x[X_TAUH, j]) < np.inf
        fin = (abs(n_th) < np.inf) & (abs(n_om) < np.inf) & (abs(tm) < np.inf) & (abs(q1) < np.inf)
        ok = (abs(n_th) <= th_lim) & (abs(n_om) <= om_lim) & fin & env_ok
        alive = x[X_AL, j] > 0.5
        step, dies = alive & ok, alive & (not ok)
        why = float(why_diverged(env_ok, fin, False))
        wm = x[X_WM, j] + q1
        x[X_TH, j] = n_th if step else th
        x[X_OM, j] = n_om if step else om
        x[X_WM, j] = wm if step else x[X_WM, j]
        x[X_WHY, j] = why if dies else x[X_WHY, j]
        x[X_DIV, j] = t_next if dies else x[X_DIV, j]
        x[X_AL, j] = 0.0 if dies else x[X_AL, j]


@njit(inline="always", **_JIT)
def _shared_zoh(L, cf):
    """Whether the block's lanes have the same ZOH rows and weights (a sweep that keeps J and b)."""
    for r in range(R_P00, R_B5 + 1):
        for j in range(1, L):
            if cf[r, j] != cf[r, 0]:
                return False
    return True


@njit(inline="always", **_JIT)
def _store(L, i0, cf, x, summ, fled, wm, meas):
    """The block's summaries, final ledger (NaN where the sweep computes none, as ``_one``) and measurements."""
    nan = np.nan
    for j in range(L):
        i, om = i0 + j, x[X_OM, j]
        KE = cf[R_HJT, j] * (om * om)
        store(summ, fled, i, x[X_AL, j] > 0.5, x[X_DIV, j], 0.0, nan, nan, nan, x[X_TLO, j], x[X_THI, j], nan,
              x[X_KE0, j], x[X_WHY, j], x[X_XPRE, j], x[X_WMT, j], 0.0, 0.0, x[X_WM, j], nan, nan, 0.0, KE, 0.0)
        if meas:
            for r, row in _M_ROWS:
                wm[r, i] = x[row, j]


@njit(inline="always", **_JIT)
def _block(i0, L, cfg, fcfg, C, summ, fled, MC, wm):
    """Members i0 ... i0 + L - 1 in lockstep: the scalar kernel's sample loop, each phase over the lanes."""
    (n_steps, d, rec_every, _, tail_start, m, uni, meas, _, T, q, a_f, th_lim, om_lim, side, _, _, noquant, rnd,
     qinv) = KW._run_config(cfg, fcfg)
    st = np.empty((N_R + N_X, L))  # one allocation: the rows' relative placement is the same in every block
    cf, x, buf = st[:N_R], st[N_R:], np.zeros((d + 1, L))
    _load(L, C, MC, i0, cf, x, noquant, rnd, q, m)
    slot, rcount, shared = 0, 0, _shared_zoh(L, cf)
    for k in range(n_steps + 1):
        _read_env(L, k, cf, x, m, uni, side, a_f, T, noquant, rnd, q, qinv)
        _actuate(L, cf, x, buf, slot, d)
        if d > 0:
            slot = slot + 1 if slot < d else 0
        _tail(L, k, tail_start, cf, x)
        if meas and rcount == 0:
            _measure(L, k, cf, x)
        rcount = rcount + 1 if rcount < rec_every - 1 else 0
        if k == n_steps:
            break
        if shared:
            _advance(L, (k + 1) * T, cf, x, th_lim, om_lim, 0)
        else:
            _advance(L, (k + 1) * T, cf, x, th_lim, om_lim, 1)
    _store(L, i0, cf, x, summ, fled, wm, meas)


@njit(parallel=True, **_JIT)
def _kernel(cfg, fcfg, C, summ, fled, MC, wm, lanes):
    """The members in blocks of ``lanes`` (the last one has the rest), one block per ``prange`` iteration."""
    nb = C.shape[0]
    for b in prange((nb + lanes - 1) // lanes):
        i0 = b * lanes
        _block(i0, min(lanes, nb - i0), cfg, fcfg, C, summ, fled, MC, wm)


def applies(C: np.ndarray, run: KW.WallRun) -> bool:
    """Whether the wall-kernel run ``run`` on coefficients ``C`` has the blocked kernel's shape.

    Parameters
    ----------
    C : ndarray (nb, N_COEF)
        The wall kernel's per-member coefficients (columns ``W_*`` of :mod:`~stabkit.simulation.kernel_wall`).
    run : WallRun
        The run's configuration.

    Returns
    -------
    bool
        A summaries-only run without the ledger (no series, no events), no fractional delay, and a
        unilateral wall or an LTI environment of order 1 or 2 whose denominator starts with 1 (the
        dispatch, :func:`stabkit.simulation.engine_numba._wall_runner`, also asks :data:`ENABLED`).
    """
    if not KW.HAVE_NUMBA or run.ledger or run.keep or run.maxev > 0 or run.fractional > 0:
        return False
    return bool(run.unilateral or (run.m in (1, 2) and np.all(C[:, KW.W_D0] == 1.0)))


def run_block(C: np.ndarray, run: KW.WallRun, MC: np.ndarray | None = None, lanes: int = LANES) -> tuple:
    """:func:`stabkit.simulation.kernel_wall.run_wall` of a run of the blocked kernel's shape (:func:`applies`).

    Parameters
    ----------
    C, run, MC
        As :func:`~stabkit.simulation.kernel_wall.run_wall`.
    lanes : int
        Members per block (>= 1).

    Returns
    -------
    tuple
        As :func:`~stabkit.simulation.kernel_wall.run_wall`, every output equal to the bit.

    Raises
    ------
    ValueError
        When the run is not of that shape, or ``lanes < 1``.
    """
    if not applies(C, run) or lanes < 1:
        raise ValueError("run_block: not a run of the blocked sweep kernel's shape (see applies), or lanes < 1")
    cfg, fcfg, C, MCa, wm, (summ, fled, rec, ev_t, ev_c, ev_n) = KW.wall_inputs(C, run, MC)
    _kernel(cfg, fcfg, C, summ, fled, MCa, wm, int(lanes))
    return summ, fled, rec, ev_t, ev_c, ev_n, (wm if MC is not None else None)
