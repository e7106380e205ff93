"""The numba engine of the simulator: the setup turned into arrays for the JIT kernels.

Takes a :class:`~stabkit.simulation.setup.SimSetup` and builds what the
kernels read: the linear model restricted to the state components that are
not identically zero in the run (exact), the packed ledger weights, the
whole-sample propagators of the fast path, the operator's input tabulated
on the sub-step grid, the integer and float configuration. Runs of the
linear-wall shape go to the dedicated kernel
(:mod:`stabkit.simulation.kernel_wall`; a sweep's ledger-free run of its
common shape to the blocked form, :mod:`stabkit.simulation.kernel_sweep_block`),
every other run to the general one
(:mod:`stabkit.simulation.kernel_numba`); members run in chunks so that the
event buffers stay bounded. Both kernels give the numpy engine's results
(:mod:`stabkit.simulation.engine_numpy`) to the last bit.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import InputError
from ..models.codes import ControllerCode, EnvKind, OperatorKind, QuantizerMode
from ..models.operator import ImpedanceOperator, NoOperator, TorqueOperator
from . import kernel_numba as KN
from . import kernel_sweep_block as KB
from . import kernel_wall as KW
from . import linear as L
from ._jit import parallel
from .parallel_form import uses_threads
from .result import LEDGER, SERIES, make_result
from .setup import _OP_ROWS

__all__ = ["run", "uses_threads"]

f64 = np.float64


def _use_threads(s):
    """Whether the run ``s`` is large enough for the parallel kernels (and numba has threads)."""
    return uses_threads(s.nb * s.n_steps * s.substeps)


@dataclasses.dataclass(frozen=True)
class _Reduced:
    """The linear model on the active state components ``act`` (the others are exactly 0 in the run)."""

    act: np.ndarray
    lagged: bool
    M: np.ndarray  # (nu, na, na) sliding and stuck system matrices (Taylor path)
    Ms: np.ndarray
    PH: np.ndarray  # th, om, tau_m rows of Phi and the tau_m row of the stuck propagator (full layout)
    QW: np.ndarray  # packed Van Loan weights over h
    fast: bool  # whole-sample propagation where nothing happens inside the sample
    PHT: np.ndarray
    QWT: np.ndarray
    Rth: np.ndarray  # theta and omega rows of Phi^j, j = 1..N (the fast path's sign check)
    Rom: np.ndarray

    def pos(self, idx):
        w = np.nonzero(self.act == idx)[0]
        return int(w[0]) if w.size else -1


def _reduce(s):
    """:class:`_Reduced` of the run."""
    lagged = bool(np.any(s.a_m > 0))
    has_op = not isinstance(s.operator, NoOperator)
    act = [L.I_TH, L.I_OM, L.I_TM]
    if lagged:
        act.append(L.I_TC)
    if has_op:
        act += [L.I_F, L.I_F1]
    if s.friction:
        act.append(L.I_FR)
    act = np.array(act, dtype=np.int64)

    def red(A):  # (..., NZ, NZ) -> (..., na, na)
        return np.ascontiguousarray(A[..., act[:, None], act[None, :]], dtype=f64)

    N, Phi_u = s.substeps, s.Phi_u
    PH = np.ascontiguousarray(np.concatenate([Phi_u[:, :3, :], s.Phis_u[:, 2:3, :]], axis=1), dtype=f64)
    # whole-sample propagation (sub-steps only where friction needs them): only while Van Loan's
    # weights over a full T stay accurate, the same bound as for the sub-steps (|eig| T <= 1), and
    # not with a fractional delay (the commands switch inside the sample)
    fast = (not has_op) and N > 1 and s.frac_step == 0 and L.spectral_step(s.Mu, s.T) <= 1.0
    nu = Phi_u.shape[0]
    if fast:
        PhiT_u, WT_u = L.propagators(s.Mu, s.T)
        PHT = np.ascontiguousarray(PhiT_u[:, :3, :], dtype=f64)
        QWT = KN.pack_quadratic(WT_u)
        Rth = np.empty((nu, N, L.NZ))
        Rom = np.empty((nu, N, L.NZ))
        Pk = np.broadcast_to(np.eye(L.NZ), Phi_u.shape).copy()
        for j in range(N):
            Pk = Phi_u @ Pk
            Rth[:, j] = Pk[:, L.I_TH, :]
            Rom[:, j] = Pk[:, L.I_OM, :]
    else:
        PHT = np.zeros((0, 3, L.NZ))
        QWT = np.zeros((0, 3, len(KN._PAIRS)))
        Rth = Rom = np.zeros((0, N, L.NZ))
    return _Reduced(act=act, lagged=lagged, M=red(s.Mu), Ms=red(s.Msu), PH=PH, QW=KN.pack_quadratic(s.W_u),
                    fast=fast, PHT=PHT, QWT=QWT, Rth=Rth, Rom=Rom)


def _operator_tables(s):
    """(kind, A, S): the operator's input on the sub-step grid and its slopes (evaluated once, vectorised)."""
    op, n_steps, N, T, h = s.operator, s.n_steps, s.substeps, s.T, s.h
    if isinstance(op, ImpedanceOperator):
        return (OperatorKind.IMPEDANCE,) + _operator_grid(lambda t: op.trajectory(t)[0], n_steps, N, T, h)
    if isinstance(op, TorqueOperator):
        if op.hold == "zoh":
            v0 = np.asarray(op(np.arange(n_steps + 1) * T), dtype=f64)
            return (OperatorKind.TORQUE, np.ascontiguousarray(np.repeat(v0[:, None], N + 1, axis=1)),
                    np.zeros((n_steps + 1, N)))
        return (OperatorKind.TORQUE,) + _operator_grid(op, n_steps, N, T, h)
    return OperatorKind.NONE, np.zeros((1, 1)), np.zeros((1, 1))


def _qmode(s) -> int:
    """The kernels' quantizer code (:class:`~stabkit.models.codes.QuantizerMode`)."""
    return int(QuantizerMode.of(s.q, s.quantizer))


def _config(s, red, opkind, m):
    """Integer and float configuration arrays of the general kernel (``C_*``, ``F_*`` of kernel_numba)."""
    cfg = np.zeros(KN.N_CFG, dtype=np.int64)
    cfg[KN.C_CODE] = s.code
    cfg[KN.C_EKIND] = s.ekind
    cfg[KN.C_SIDE] = s.side
    cfg[KN.C_NSTEPS] = s.n_steps
    cfg[KN.C_N] = s.substeps
    cfg[KN.C_DELAY] = s.delay
    cfg[KN.C_QMODE] = _qmode(s)
    cfg[KN.C_OPKIND] = opkind
    cfg[KN.C_KEEP] = int(bool(s.keep_series))
    cfg[KN.C_RECEVERY] = s.record_every
    cfg[KN.C_EVENTS] = int(bool(s.events)) if s.max_events > 0 else 0
    cfg[KN.C_MAXEV] = s.max_events
    cfg[KN.C_TAIL] = int(0.75 * s.n_steps)
    cfg[KN.C_FAST] = int(red.fast)
    cfg[KN.C_NA] = red.act.size
    cfg[KN.C_ITC], cfg[KN.C_IF], cfg[KN.C_IF1], cfg[KN.C_IFR] = (red.pos(L.I_TC), red.pos(L.I_F), red.pos(L.I_F1),
                                                                 red.pos(L.I_FR))
    cfg[KN.C_BRAKE] = int(s.has_brake)
    cfg[KN.C_NLTI] = m
    cfg[KN.C_FRAC] = s.frac_step
    cfg[KN.C_OBS] = s.observer
    fcfg = np.array([s.T, s.h, s.q, s.a_f, s.theta_limit, s.omega_limit, s.frac_step / s.substeps], dtype=f64)
    return cfg, fcfg


def _general_runner(s, red):
    """A function of a member slice that runs the general kernel on it."""
    lti = s.lti
    if lti is not None:
        num_a = np.ascontiguousarray(lti[0], dtype=f64)
        den_a = np.ascontiguousarray(lti[1], dtype=f64)
        m = den_a.shape[1]
    else:
        num_a = den_a = np.zeros((s.nb, 1))
        m = 0
    opkind, opA, opS = _operator_tables(s)
    cfg, fcfg = _config(s, red, opkind, m)
    p2 = dict(s.p, Jt=s.Jt, a_m=s.a_m)
    prm = np.ascontiguousarray(np.stack([np.asarray(p2[k], dtype=f64) for k in KN.PARAM_ORDER]))
    gls = np.ascontiguousarray(0.5 * (L._GL_X + 1.0))
    glw2 = np.ascontiguousarray(0.5 * L._GL_W)
    inv64 = np.ascontiguousarray(s.inv, dtype=np.int64)

    def run(sl, whole):
        def part(x, axis=0):  # the members of this chunk
            return x if whole else np.ascontiguousarray(x[:, sl] if axis else x[sl])

        args = KN.KernelArgs(cfg=cfg, fcfg=fcfg, prm=part(prm, 1), inv=part(inv64), PH=red.PH, QW=red.QW,
                             PHT=red.PHT, QWT=red.QWT, Rth=red.Rth, Rom=red.Rom, M=red.M, Ms=red.Ms, act=red.act,
                             num=num_a if lti is None else part(num_a), den=den_a if lti is None else part(den_a),
                             opA=opA, opS=opS, GLS=gls, GLW2=glw2)
        return KN.run_kernel(args, s.n_rec)
    return run


def _wall_runner(s, wallC, MC, maxev, ledger=True):
    """A function of a member slice that runs the dedicated wall kernel on it (``ledger``: see :func:`run`).

    A ledger-free run of the blocked kernel's shape (:func:`stabkit.simulation.kernel_sweep_block.applies`)
    runs on that kernel, unless :data:`~stabkit.simulation.kernel_sweep_block.ENABLED` is off.
    """
    cfg = KW.WallRun(n_steps=s.n_steps, delay=s.delay, qmode=_qmode(s), record_every=s.record_every, maxev=maxev,
                     keep=s.keep_series, T=s.T, q=s.q, a_f=s.a_f, theta_limit=s.theta_limit,
                     omega_limit=s.omega_limit, m=0 if s.lti is None else s.lti[1].shape[1], n_rec=s.n_rec,
                     unilateral=s.ekind == EnvKind.UNILATERAL, side=s.side, fractional=s.frac_step / s.substeps,
                     ledger=ledger)

    def run(sl, whole):
        C, M = (wallC, MC) if whole else (wallC[sl], None if MC is None else MC[sl])
        if KB.ENABLED and KB.applies(C, cfg):  # the sweep's common shape: members in lockstep blocks
            return KB.run_block(C, cfg, M)
        return KW.run_wall(C, cfg, M)
    return run


def run(s, ledger=True):
    """Simulate the run described by ``s`` (a :class:`~stabkit.simulation.setup.SimSetup`) on a JIT kernel.

    Parameters
    ----------
    s : SimSetup
        The validated, discretised run (:func:`stabkit.simulation.setup.build_setup`).
    ledger : bool
        False: the released-wall sweep's run (:func:`stabkit.sweep.run.run_chunk`), on the dedicated
        wall kernel without series or events only. The kernel then skips the energy ledger but the
        motor's work, the observer and the penetration (:func:`stabkit.simulation.kernel_wall._kernel_sweep`,
        or its blocked form :mod:`stabkit.simulation.kernel_sweep_block` where it applies):
        ``stable``, ``diverged_at``, ``tail_ptp``, ``final_ledger`` ``W_motor`` and ``KE`` and
        ``wall_measures`` are those of ``ledger=True`` to the bit; ``min_motor_energy``, ``min_observer``,
        ``max_penetration``, ``ledger_error`` and ``final_ledger`` ``D_brake``, ``D_viscous`` are NaN,
        and passivity (which needs the whole ledger) is not judged (``passive`` and ``passive_known`` False).
        :func:`stabkit.simulation.simulate` always runs ``ledger=True``.

    Returns
    -------
    SimResult
    """
    red = _reduce(s)
    events_on = bool(s.events) and s.max_events > 0
    per = 9 * s.max_events if events_on else 0
    chunk = s.nb if per == 0 else max(1, min(s.nb, s.max_event_bytes // per))
    wallC = _wall_coefficients(s, red)
    MC = None
    if s.wall_measures:
        if wallC is None:
            raise InputError("wall_measures", "in-kernel measurements need the dedicated wall kernel: MotorOnly, "
                             "no operator, no brake, no Coulomb friction, no current lag, one sub-step "
                             "(this run is not of that shape); pass wall_measures=False and keep_series=True and "
                             "measure the series")
        MC = _measure_coefficients(s.p, s.Jt, s.T)
    if not ledger and (wallC is None or events_on or s.keep_series):
        raise InputError("ledger", "a run without the energy ledger is a summaries-only run (no series, no "
                         "events) of the dedicated wall kernel")
    runner = (_wall_runner(s, wallC, MC, s.max_events if events_on else 0, ledger) if wallC is not None
              else _general_runner(s, red))
    outs = []
    with parallel(_use_threads(s)):
        for s0 in range(0, s.nb, chunk):
            sl = slice(s0, min(s.nb, s0 + chunk))
            outs.append(runner(sl, sl.start == 0 and sl.stop == s.nb))
    res = _unpack(s, outs, events_on, MC is not None)
    return res if ledger else _not_judged(res)


def _not_judged(res):
    """``res`` of a run without the ledger: passivity not judged (the NaN ledger terms are no verdict)."""
    rs = (lambda a: a) if res.batch_shape else (lambda a: a.reshape(())[()])
    no = np.zeros(res.batch_shape, bool)
    note = "passivity not judged: this run computed no energy ledger (a sweep's summaries)"
    r = np.asarray(res.reason, dtype=object)
    reason = np.array([f"{x}; {note}" if x else note for x in r.reshape(-1).tolist()], dtype=object)
    return dataclasses.replace(res, passive=rs(no), passive_known=rs(no.copy()), reason=rs(reason.reshape(r.shape)))


def _unpack(s, outs, events_on, measured):
    """SimResult from the kernels' outputs of all chunks."""
    if len(outs) == 1:
        summ, fled, rec, ev_t, ev_c, ev_n = outs[0][:6]
    else:
        summ, fled, rec = (np.concatenate([o[j] for o in outs], axis=1) for j in range(3))
        ev_t, ev_c, ev_n = (np.concatenate([o[j] for o in outs], axis=0) for j in range(3, 6))
    ev_lists = None
    if s.events:
        names = KN.EVENT_NAMES
        if events_on:
            ev_lists = [[(float(t), names[c]) for t, c in zip(ev_t[i, :n].tolist(), ev_c[i, :n].tolist())]
                        for i, n in enumerate(ev_n.tolist())]
        else:
            ev_lists = [[] for _ in range(s.nb)]
    led = {k: fled[j] for j, k in enumerate(LEDGER)}
    t_rec = series = ledger = None
    if s.keep_series:
        t_rec = np.arange(s.n_rec) * s.record_every * s.T
        series = {k: rec[j] for j, k in enumerate(SERIES)}
        ledger = {k: rec[len(SERIES) + j] for j, k in enumerate(LEDGER)}
    S = KN
    sm = dict(alive=summ[S.S_ALIVE] > 0.5, diverged_at=summ[S.S_DIVAT].copy(), min_W=summ[S.S_MINW],
              min_Em=summ[S.S_MINEM], min_E=summ[S.S_MINE], max_pen=summ[S.S_MAXPEN], tail_lo=summ[S.S_TLO],
              tail_hi=summ[S.S_THI], led_err=summ[S.S_LEDERR], KE0=summ[S.S_KE0], why=summ[S.S_WHY],
              xpre=summ[S.S_XPRE], wm_t=summ[S.S_WMT], wo_t=summ[S.S_WOT])
    res = make_result(s, t_rec, series, ledger, sm, led, ev_lists)
    if measured:
        wm = outs[0][6] if len(outs) == 1 else np.concatenate([o[6] for o in outs], axis=1)
        res = dataclasses.replace(res, wall_measures=_wall_measures(wm, s))
    return res


def _wall_measures(wm, s):
    """The dict of :attr:`SimResult.wall_measures` from the kernel's rows."""
    shape = tuple(s.batch_shape)
    rows = {"H0": KW.M_H0, "energy_rise": KW.M_RISE, "sum_xx": KW.M_XX, "sum_xw": KW.M_XW,
            "sum_ww": KW.M_WW, "sum_xt": KW.M_XT, "sum_wt": KW.M_WT}
    out = {}
    for name, r in rows.items():
        v = wm[r].copy()
        if name == "energy_rise":
            v = np.where(wm[KW.M_FIN] > 0.5, v, np.inf)
        out[name] = v.reshape(shape) if shape else v.reshape(())[()]
    out["record_every"] = int(s.record_every)
    out["n_instants"] = int(s.n_rec)
    return out


def _operator_grid(fn, n_steps, N, T, h):
    """The operator's input on the sub-step grid ``kT + i h`` and its slopes, in blocks of rows.

    Evaluating the whole grid at once made the trajectory's temporaries
    (about ten arrays of the grid's size) the largest allocation of a run.
    """
    opA = np.empty((n_steps + 1, N + 1))
    sub = np.arange(N + 1) * h
    for r0 in range(0, n_steps + 1, _OP_ROWS):
        rows = np.arange(r0, min(n_steps + 1, r0 + _OP_ROWS)) * T
        tg = rows[:, None] + sub[None, :]
        opA[r0:r0 + rows.size] = np.asarray(fn(tg.ravel()), dtype=np.float64).reshape(tg.shape)
    opS = np.diff(opA, axis=1)
    opS /= h
    return opA, opS


def _measure_coefficients(p, Jt, T):
    """Per-member coefficients (columns ``MC_*`` of :mod:`stabkit.simulation.kernel_wall`) of ``wall_measures``.

    The saturated spring potential ``U(x) = int_0^x sat(K s) ds`` (K x^2/2 up
    to ``x_s = tau_max / K``, ``tau_max |x| - tau_max x_s / 2`` beyond) and the
    storage-function weights, computed exactly as
    :func:`stabkit.sweep.scenario.measure_released` computes them.
    """
    nb = Jt.shape[0]
    MC = np.empty((nb, KW.N_MC))
    K = np.maximum(p["K"], 0.0)
    tmax = np.where(p["tau_max"] > 0, p["tau_max"], np.inf)
    sat = np.isfinite(tmax) & (K > 0)
    tau = np.where(sat, tmax, 0.0)
    xs = np.where(sat, tau / np.where(K > 0, K, 1.0), np.inf)
    MC[:, KW.MC_THW] = p["theta_w"]
    MC[:, KW.MC_HJT] = 0.5 * Jt
    MC[:, KW.MC_HK] = 0.5 * K
    MC[:, KW.MC_TAU] = tau
    MC[:, KW.MC_XS] = xs
    MC[:, KW.MC_LOFF] = 0.5 * tau * np.where(sat, xs, 0.0)
    MC[:, KW.MC_CB] = 0.5 * np.abs(p["B"]) * T
    return MC


def _wall_coefficients(s, red):
    """Per-member coefficients of :mod:`stabkit.simulation.kernel_wall` if the run has its shape, else None.

    The shape: MotorOnly, LTI environment of order <= 2 (e.g. the spring-damper
    wall) or unilateral wall, no operator, no brake, no Coulomb friction, no current lag, one
    sub-step per sample apart from a fractional delay's (and divergence limits <= 1e100, so that the ledger
    terms that are zero in this shape stay exactly zero and the kinetic energy
    of a non-diverged state is finite).
    """
    p, lti, Jt = s.p, s.lti, s.Jt
    m = 0 if lti is None else lti[1].shape[1]
    if not (s.wall_fastpath and KN.HAVE_NUMBA) or s.code != ControllerCode.MOTOR_ONLY:
        return None
    if s.ekind == EnvKind.LTI:
        if not 1 <= m <= 2 or lti[0].shape != lti[1].shape:
            return None
    elif s.ekind != EnvKind.UNILATERAL:
        return None
    if not isinstance(s.operator, NoOperator) or s.has_brake or s.friction or red.lagged or s.substeps_base != 1:
        return None  # (a fractional delay's finer grid alone is no obstacle: the kernel propagates its two parts)
    if not (s.theta_limit <= 1e100 and s.omega_limit <= 1e100 and 0.5 * np.max(Jt) * s.omega_limit ** 2 < 1e300):
        return None
    if np.any(p["k_h"] != 0) or np.any(p["b_h"] != 0) or np.any(p["m_h"] != 0):
        return None
    return _wall_columns(s, red.QW)


def _wall_columns(s, QW):
    """The coefficient columns ``W_*`` of the wall kernel, per member.

    With a fractional delay t_f the sample is propagated in two exact parts,
    ``expm(M t_f)`` under the previous command (columns ``W_FP*``, ``W_FA*``,
    ``W_FB*``) and ``expm(M (T - t_f))`` under the new one (``W_P*``, ``W_A*``, ``W_B*``).
    """
    p, inv, Phi_u = s.p, s.inv, s.Phi_u
    nb = inv.shape[0]
    C = np.zeros((nb, KW.N_COEF))
    if s.frac_step > 0:
        Phi_f, W_f = L.propagators(s.Mu, s.fractional_delay)
        QF = KN.pack_quadratic(W_f)
        C[:, KW.W_FP00:KW.W_FP02 + 1] = Phi_f[inv, 0, :3]
        C[:, KW.W_FP10:KW.W_FP12 + 1] = Phi_f[inv, 1, :3]
        C[:, KW.W_FA0:KW.W_FA5 + 1] = QF[inv, 0, :6]
        C[:, KW.W_FB0:KW.W_FB5 + 1] = QF[inv, 1, :6]
        Phi_u, W_r = L.propagators(s.Mu, s.T - s.fractional_delay)
        QW = KN.pack_quadratic(W_r)
    Ph = Phi_u[inv]
    Qa = QW[inv, 0, :6]
    Qb = QW[inv, 1, :6]
    C[:, KW.W_P00:KW.W_P02 + 1] = Ph[:, 0, :3]
    C[:, KW.W_P10:KW.W_P12 + 1] = Ph[:, 1, :3]
    C[:, KW.W_A0:KW.W_A5 + 1] = Qa
    C[:, KW.W_B0:KW.W_B5 + 1] = Qb
    if s.ekind == EnvKind.UNILATERAL:
        C[:, KW.W_N0] = p["K"]
        C[:, KW.W_N1] = p["B"]
        C[:, KW.W_D0] = 1.0
        C[:, KW.W_D1] = 0.0
    else:
        num, den = s.lti
        m = den.shape[1]
        C[:, KW.W_N0] = num[:, 0]
        C[:, KW.W_D0] = den[:, 0]
        C[:, KW.W_N1] = num[:, 1] if m == 2 else 0.0
        C[:, KW.W_D1] = den[:, 1] if m == 2 else 0.0
    C[:, KW.W_THW] = p["theta_w"]
    C[:, KW.W_TMAX] = p["tau_max"]
    C[:, KW.W_BV] = p["b"]
    C[:, KW.W_VISC] = p["viscous"]
    C[:, KW.W_HJT] = 0.5 * s.Jt
    C[:, KW.W_TH0] = p["theta0"]
    C[:, KW.W_OM0] = p["omega0"]
    return C


