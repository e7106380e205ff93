"""SimResult: time series, energy ledger and per-member summary of a batched run."""
from __future__ import annotations

import dataclasses
from typing import Any, Optional, Sequence

import numpy as np

from ..analysis._result import Result
from ..errors import InputError, StabkitError
from ..models.codes import EnvKind, Why
from ..plotting import PlotHandle, axes_or_new, merged

SERIES = ("theta", "omega", "theta_q", "omega_hat", "tau_h", "tau_m", "tau_b", "tau_z",
          "S", "alpha", "E", "P")
LEDGER = ("W_operator", "W_motor", "D_brake", "D_viscous", "D_coulomb", "KE", "U_operator")

#: why a member diverged: the kernels' codes and the runaway found after the run (:class:`Why`)
WHY_NONE, WHY_LIMIT, WHY_NONFINITE, WHY_ENV, WHY_RUNAWAY, WHY_START = (int(w) for w in Why)
#: runaway: the last quarter reaches this factor beyond the farthest |theta - theta_w| of the first three
#: quarters (a drift at constant speed from theta_w gives 4/3; a settling or bounded motion gives <= 1)
RUNAWAY_GROWTH = 1.2


@dataclasses.dataclass(frozen=True)
class SimResult(Result):
    """Result of :func:`stabkit.simulation.simulate`.

    Arrays have shape ``batch_shape`` (summaries) or ``batch_shape + (n_t,)``
    (series); a scalar run has ``batch_shape == ()``.

    Attributes
    ----------
    fractional_delay : float
        The fractional delay t_f the run integrated [s]: the device's
        ``fractional_delay`` put on the sub-step grid (``substeps`` is raised
        so that it lies on it when t_f / T = p / q with a small q, otherwise it
        is rounded to the nearest sub-step, see
        :func:`stabkit.simulation.setup._fractional_grid`); 0 without one.
    t : ndarray or None
        Recorded sample times [s] (None when ``keep_series=False``).
    series : dict of ndarray or None
        At the sample instants kT: ``theta``, ``omega`` (true state),
        ``theta_q`` (quantized), ``omega_hat`` (estimate), ``tau_h`` (reference),
        ``tau_m`` (motor torque at kT: the held command, or the current-loop
        state with a lag), ``tau_b`` (brake torque limit applied from kT:
        magnitude, the brake model decides its sign; with a fractional delay
        both are those held from kT, the previous commands, until kT + t_f), ``tau_z`` (operator
        torque at kT), ``S``, ``alpha``, ``E`` (observer), ``P`` (= -tau_h omega_hat).
    ledger : dict of ndarray or None
        Cumulative, exact (within the model): ``W_operator`` = int tau_z omega dt,
        ``W_motor`` = int tau_m omega dt, ``D_brake`` (brake friction +
        viscous dissipation, >= 0), ``D_viscous`` (device b), ``D_coulomb``,
        ``KE`` = (J + m_h) omega^2 / 2, ``U_operator`` = k_h (theta_d - theta)^2 / 2.
        Balance: KE - KE(0) = W_operator + W_motor - D_brake - D_viscous - D_coulomb.
    stable : ndarray of bool
        False for members that blew up (and were frozen) or ran away (see
        ``reason``). A member *blows up* when its state leaves
        ``theta_limit`` / ``omega_limit``, when the state or the energy
        ledger is not finite, or when the environment's reference torque is
        not finite (its own state overflowed, e.g. an unstable H(z)). It
        is diverged at t = 0 when it starts beyond those limits. It
        *runs away* when, over the last quarter of the run, the motor keeps
        putting energy in (its work over that quarter is positive, exceeds
        the operator's and its work since t = 0 is positive) while the
        device reaches farther from ``theta_w`` than ``RUNAWAY_GROWTH``
        (1.2) times the farthest it got in the first three quarters (plus
        two encoder counts, at least 1e-6 rad): the growth of position and
        energy without bound that a finite run can show, whatever
        ``theta_limit``. A motion that is still drifting outward under the
        motor's push at the end reads as a runaway: run longer if it settles
        slowly. For a one-sided environment (a unilateral wall, an active
        spring) the reach is measured on its side of ``theta_w`` only: off it
        the motor renders nothing (a hand overshooting outside the wall is
        not a runaway).
    diverged_at : ndarray of float
        Time of the blow-up [s] (the end of the run for a runaway), ``inf``
        for stable members.
    passive : ndarray of bool
        min_t W_operator(t) >= -KE(0) - tol: the operator never got back more
        energy than it put in (plus the initial kinetic energy). Only True
        where that held over the whole run: a member that blew up before
        the end is False when the operator had got energy back by then
        (shown), else not judged (``passive_known`` False, ``passive``
        False).
    passive_known : ndarray of bool
        Whether ``passive`` is a verdict (False: not judged, see ``reason``).
    reason : ndarray of str
        Why a member is not stable or its passivity not judged ("" when
        both are fine).
    min_operator_work, min_motor_energy, min_observer : ndarray
        min_t W_operator; min_t of -int tau_m omega dt (the motor's port energy,
        exact); min over samples of the observer E.
    max_penetration : ndarray
        max_t side (theta - theta_w), >= 0 [rad].
    tail_ptp : ndarray
        Peak-to-peak of theta over the last quarter of the run [rad]
        (a sustained oscillation / limit cycle shows here).
    ledger_error : ndarray
        max_t |balance residual| [J] (rounding only).
    final_ledger : dict of ndarray
        The ledger at the end (also kept without series).
    events : list
        Per member (flattened order) a list of ``(time, name)``; names:
        contact, release, motor_saturated, motor_unsaturated, brake_on,
        brake_off, observer_negative, observer_nonnegative, power_negative,
        power_nonnegative, reversal, diverged. None when events were off.
    wall_measures : dict or None
        Only with ``simulate(..., wall_measures=True)``: measurements of a
        released device taken inside the dedicated wall kernel at the samples
        ``0, record_every, ...`` (see :func:`stabkit.sweep.scenario.measure_released`):
        ``H0`` (first value of the storage function H [J]), ``energy_rise``
        (max over those instants of H minus its running minimum [J]; inf if
        H was ever not finite), ``sum_xx``, ``sum_xw``, ``sum_ww``, ``sum_xt``,
        ``sum_wt`` (sums over the instants of x^2, x omega, omega^2, -x tau_m,
        -omega tau_m with x = theta - theta_w: the normal equations of the
        least-squares fit ``-tau_m = K_d x + B_d omega``), arrays of
        ``batch_shape``; plus ``record_every`` and ``n_instants`` (ints).
    """

    batch_shape: tuple
    T: float
    duration: float
    substeps: int
    controller: str
    t: Optional[np.ndarray]
    series: Optional[dict]
    ledger: Optional[dict]
    stable: np.ndarray
    diverged_at: np.ndarray
    passive: np.ndarray
    min_operator_work: np.ndarray
    min_motor_energy: np.ndarray
    min_observer: np.ndarray
    max_penetration: np.ndarray
    tail_ptp: np.ndarray
    ledger_error: np.ndarray
    final_ledger: dict
    events: Optional[list]
    params: dict
    wall_measures: Optional[dict] = None
    passive_known: Optional[np.ndarray] = None
    reason: Optional[np.ndarray] = None
    fractional_delay: float = 0.0

    _units = {"T": "s", "duration": "s", "fractional_delay": "s"}

    @property
    def n_members(self) -> int:
        return int(np.prod(self.batch_shape)) if self.batch_shape else 1

    @property
    def all_stable(self) -> bool:
        return bool(np.all(self.stable))

    def as_dict(self) -> dict[str, Any]:
        """The scalar fields plus counts over the members.

        Returns
        -------
        dict
            T, duration [s], substeps, controller, fractional_delay [s];
            n_members, n_stable, n_passive, n_passive_unknown (members whose
            passivity was not judged) and max_ledger_error [J].
        """
        d = super().as_dict()
        d["n_members"] = self.n_members
        d["n_stable"] = int(np.sum(self.stable))
        d["n_passive"] = int(np.sum(self.passive))
        known = np.ones(np.shape(self.passive), bool) if self.passive_known is None else self.passive_known
        d["n_passive_unknown"] = int(np.sum(~np.asarray(known)))
        d["max_ledger_error"] = float(np.max(self.ledger_error))
        return d

    def member(self, index) -> dict:
        """Series and ledger of one member (``index`` into batch_shape) as 1-D arrays.

        Parameters
        ----------
        index : int or tuple of int
            Flat index (C order) or multi-index into ``batch_shape``; ignored
            for a scalar run (one member).

        Returns
        -------
        dict of str to ndarray
            Every name of ``SERIES`` (theta [rad], omega [rad/s], tau_* [N m],
            E [J], P [W], ...) and of ``LEDGER`` [J], each of shape (n_rec,),
            plus ``"t"`` [s].

        Raises
        ------
        StabkitError
            The run kept summaries only (``keep_series=False``).
        """
        if self.series is None:
            raise StabkitError("this SimResult kept summaries only (keep_series=False)")
        if not self.batch_shape:  # a scalar run has one member: its series are 1-D already
            idx = ()
        elif np.ndim(index) == 0:
            idx = np.unravel_index(index, self.batch_shape)
        else:
            idx = tuple(index)
        out = {k: np.asarray(v[idx]) for k, v in self.series.items()}
        out.update({k: np.asarray(v[idx]) for k, v in self.ledger.items()})
        out["t"] = self.t
        return out

    def member_events(self, index=0) -> list:
        """Events ``[(t, name), ...]`` of one member (flat index).

        Parameters
        ----------
        index : int or tuple of int
            Flat index (C order), or a multi-index into ``batch_shape``.

        Returns
        -------
        list of (float, str)
            That member's events in time order: time [s] and a name of
            ``models.codes.EVENT_NAMES``.

        Raises
        ------
        StabkitError
            Events were not recorded (``events=False``).
        """
        if self.events is None:
            raise StabkitError("events were not recorded (events=False)")
        return self.events[int(np.ravel_multi_index(index, self.batch_shape)) if isinstance(index, tuple) else int(index)]

    def plot(self, ax: Any = None, member: int = 0, what: Sequence[str] = ("theta", "tau_h", "tau_m", "tau_b"),
             **kwargs: Any) -> PlotHandle:
        """Draw one member's series on ``ax``: positions left axis, torques right (dashed).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        member : int
            Flat index of the batch member.
        what : sequence of str
            Series names (:attr:`series`); those starting with ``theta`` on the left axis.
        **kwargs
            matplotlib line properties of every series drawn.

        Returns
        -------
        PlotHandle
            ``lines``: one per series, in the order of ``what``; ``twin``: the torque axis (or None).
        """
        if self.series is None:
            raise StabkitError("nothing to plot: this SimResult kept summaries only (keep_series=False)")
        m = self.member(member)
        for name in what:
            if name not in m:
                raise InputError("what", f"unknown series {name!r}; expected one of {sorted(m)}")
        ax = axes_or_new(ax)
        ax2, lines = None, []
        for name in what:
            if name.startswith("theta"):
                lines += ax.plot(self.t, m[name], **merged({"label": name}, kwargs))
            else:
                if ax2 is None:
                    ax2 = ax.twinx()
                lines += ax2.plot(self.t, m[name], **merged({"ls": "--", "label": name}, kwargs))
        ax.set_xlabel("t [s]")
        ax.set_ylabel("theta [rad]")
        if ax2 is not None:
            ax2.set_ylabel("torque [N m]")
            ax2.legend(loc="upper right")
        ax.legend(loc="upper left")
        ax.set_title(f"{self.controller} (member {member})")
        return PlotHandle(ax, lines, ax2)


def verdicts(alive, diverged_at, why, min_W, led, KE0, tail_lo, tail_hi, xpre, wm_t, wo_t, theta_w, q,
             duration, theta_limit, omega_limit, theta0, omega0, one_sided: int = 0) -> dict:
    """Stable / passive verdicts of flat (n_members,) kernel summaries (the rules of :class:`SimResult`).

    Parameters
    ----------
    alive, diverged_at, why : ndarray
        From the kernels: not blown up, time of the blow-up, its code ``WHY_*``.
    min_W, led, KE0 : ndarray, dict
        min_t W_operator, the final ledger, the initial kinetic energy.
    tail_lo, tail_hi : ndarray
        Range of theta over the last quarter.
    xpre : ndarray
        max |theta - theta_w| up to the first sample of the last quarter.
    wm_t, wo_t : ndarray
        W_motor and W_operator at that sample.
    theta_w, q : ndarray, float
        Environment position [rad]; encoder step [rad] (0: none).
    duration, theta_limit, omega_limit : float
    theta0, omega0 : ndarray
        Initial state: beyond the limits, the member diverged at t = 0 (nothing was accounted).
    one_sided : int
        +1 / -1 for an environment that acts only on that side of ``theta_w``
        (a unilateral wall, an active spring), 0 for one that acts on both: off
        its side the motor renders nothing, so a runaway's growth is read on
        that side only (a hand overshooting outside the wall is not the
        motor's doing).

    Returns
    -------
    dict
        ``stable``, ``diverged_at``, ``passive``, ``passive_known``, ``reason`` (flat arrays).
    """
    why = np.asarray(why, dtype=float).astype(np.int64)
    scale = (np.abs(led["W_operator"]) + np.abs(led["W_motor"]) + led["D_brake"] + led["D_viscous"]
             + led["D_coulomb"] + KE0)
    tol = 1e-9 * np.maximum(scale, 0.0) + 1e-12
    with np.errstate(invalid="ignore"):
        shown = min_W >= -KE0 - tol
        # runaway: outward growth in the last quarter, driven by the motor (module docstring of SimResult)
        if one_sided:
            x_tail = np.maximum(one_sided * ((tail_hi if one_sided > 0 else tail_lo) - theta_w), 0.0)
        else:
            x_tail = np.maximum(np.abs(tail_hi - theta_w), np.abs(tail_lo - theta_w))
        wm = led["W_motor"]
        d_wm = wm - wm_t
        d_wo = led["W_operator"] - wo_t
        e_tol = 1e-9 * (np.abs(wm) + np.abs(wm_t) + np.abs(led["KE"])) + 1e-12
        grows = x_tail > RUNAWAY_GROWTH * xpre + max(2.0 * q, 1e-6)
        runaway = alive & grows & (d_wm > e_tol) & (d_wm > np.abs(d_wo)) & (wm > e_tol)
    why = np.where(runaway, WHY_RUNAWAY, why)
    start = ~((np.abs(theta0) <= theta_limit) & (np.abs(omega0) <= omega_limit))
    why = np.where(start, WHY_START, why)
    alive = alive & ~start
    stable = alive & ~runaway
    diverged_at = np.where(runaway, duration, np.where(start, 0.0, diverged_at))
    # a blown-up member's ledger stops at the blow-up: only a violation already seen is a verdict
    known = alive | ~shown
    passive = shown & known
    reason = np.full(alive.shape, "", dtype=object)
    for i in np.nonzero(~stable)[0]:
        c = int(why[i])
        if c == WHY_RUNAWAY:
            text = (f"runaway: over the last quarter of the run the motor put in {d_wm[i]:.4g} J while the "
                    f"device went {x_tail[i]:.4g} rad from theta_w, beyond the {xpre[i]:.4g} rad of the first "
                    "three quarters")
        elif c == WHY_START:
            text = (f"the initial state (theta0 = {theta0[i]:.4g} rad, omega0 = {omega0[i]:.4g} rad/s) is beyond "
                    f"theta_limit = {theta_limit:g} rad or omega_limit = {omega_limit:g} rad/s")
        elif c == WHY_ENV:
            text = f"the environment's reference torque is not finite at t = {diverged_at[i]:.6g} s (its state overflowed)"
        elif c == WHY_NONFINITE:
            text = f"the state or the energy ledger is not finite at t = {diverged_at[i]:.6g} s (overflow)"
        else:
            text = (f"|theta| > theta_limit = {theta_limit:g} rad or |omega| > omega_limit = {omega_limit:g} rad/s "
                    f"at t = {diverged_at[i]:.6g} s")
        if not known[i]:
            text += "; passivity not judged: the run stopped before its end, the ledger covers only what came before"
        reason[i] = text
    return {"stable": stable, "diverged_at": diverged_at, "passive": passive, "passive_known": known,
            "reason": reason}


def make_result(s, t_rec, series, ledger, sm, led, events) -> SimResult:
    """SimResult from an engine's flat ``(nb,)`` summaries and ``(nb, n_rec)`` series.

    Parameters
    ----------
    s : SimSetup
        The run (:mod:`stabkit.simulation.setup`).
    t_rec, series, ledger : ndarray, dict, dict or None
        Recorded times and series (None without ``keep_series``).
    sm : dict of ndarray
        ``alive``, ``diverged_at``, ``why``, ``min_W``, ``min_Em``, ``min_E``,
        ``max_pen``, ``tail_lo``, ``tail_hi``, ``led_err``, ``KE0``, ``xpre``,
        ``wm_t``, ``wo_t`` (see :func:`verdicts`).
    led : dict of ndarray
        Final ledger (keys of ``LEDGER``).
    events : list or None
        Per-member event lists.

    Returns
    -------
    SimResult
    """
    shape, p = tuple(s.batch_shape), s.p

    def rs(a):
        return a.reshape(shape) if shape else a.reshape(())[()]

    vd = verdicts(sm["alive"], sm["diverged_at"], sm["why"], sm["min_W"], led, sm["KE0"], sm["tail_lo"],
                  sm["tail_hi"], sm["xpre"], sm["wm_t"], sm["wo_t"], p["theta_w"], s.q, s.n_steps * s.T,
                  s.theta_limit, s.omega_limit, p["theta0"], p["omega0"],
                  int(s.side) if s.ekind in (EnvKind.UNILATERAL, EnvKind.ACTIVE) else 0)
    if series is not None:
        n_rec = t_rec.size
        series = {k: v.reshape(shape + (n_rec,)) for k, v in series.items()}
        ledger = {k: v.reshape(shape + (n_rec,)) for k, v in ledger.items()}
    return SimResult(
        batch_shape=shape, T=s.T, duration=s.n_steps * s.T, substeps=s.substeps, controller=s.controller,
        t=t_rec, series=series, ledger=ledger,
        stable=rs(vd["stable"]), diverged_at=rs(vd["diverged_at"]), passive=rs(vd["passive"]),
        min_operator_work=rs(sm["min_W"]), min_motor_energy=rs(sm["min_Em"]), min_observer=rs(sm["min_E"]),
        max_penetration=rs(sm["max_pen"]), tail_ptp=rs(sm["tail_hi"] - sm["tail_lo"]),
        ledger_error=rs(sm["led_err"]), final_ledger={k: rs(v.copy()) for k, v in led.items()},
        events=events, params={k: rs(v) for k, v in p.items()},
        passive_known=rs(vd["passive_known"]), reason=rs(vd["reason"]), fractional_delay=float(s.fractional_delay),
    )
