"""Verdicts (d) and (e): the paper's experiments (Fig. 8 and Fig. 9) in simulation.

(d) Energy bounding on the active spring (paper sec. 5.1, Fig. 8): the events
    come in the paper's order (A contact, B motor saturated and brake on while
    compressing, C reversal with the brake off, D observer reaching zero, E the
    brake dissipating until the observer is non-negative again), and the
    observer never goes below what one sample can cost (eq. 11: once E < 0 the
    motor is off while restoring, so E can drop at most the motor's command
    times |omega_hat| T in the sample that crosses zero, the command being at
    most min(tau_max, max|tau_h|)). Power-flow sharing alone on the same
    motion drives the observer down by the energy the active spring creates
    (W_ret - W_in over one push; on a delayed device t_obs int k omega^2 dt more,
    the delayed spring's negative damping as the observer counts it) and the
    operator gains energy.
(e) Stiffness bounding on the 85 N m/rad wall (paper sec. 5.2, Fig. 9), from
    the torque displayed at the shaft (motor and brake as applied): the
    motor displays at most k_lim = 2b/T, the brake the rest (K - k_lim) until
    the motor saturates, then the brake carries the whole stiffness; loading
    displays K; unloading displays k_lim (brake off, the motor back along
    its k_lim spring) and never more than the wall; the same wall by the
    motor alone oscillates.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..simulation.measure import contact_oscillation, first_after
from ..simulation.shaft import answered_angle, shaft_stiffness
from .verdict import Verdict, not_applicable, relative_verdict

FIG8_ORDER = ("contact", "motor_saturated", "brake_on", "reversal", "brake_off", "observer_negative", "observer_nonnegative")


def fig8_sequence(events: Sequence[tuple[float, str]]) -> list[tuple[str, float]]:
    """The paper's A..E milestones, each the first occurrence after the previous one.

    Parameters
    ----------
    events : sequence of (float, str)
        One member's events ``(t [s], name)`` in time order.

    Returns
    -------
    list of (str, float)
        ``(name, time [s])`` for each name of ``FIG8_ORDER`` (contact,
        motor_saturated, brake_on, reversal, brake_off, observer_negative,
        observer_nonnegative), each the first at or after the previous
        milestone found (at or after t = 0 for the first); ``inf`` when it
        never comes, and the next one is then searched after the last found.
    """
    out: list[tuple[str, float]] = []
    t = -math.inf
    for name in FIG8_ORDER:
        t_n = first_after(events, name, t if math.isfinite(t) else 0.0)
        out.append((name, t_n))
        if math.isfinite(t_n):
            t = t_n
    return out


def one_sample_bound(tau_max: float, omega_hat: np.ndarray, T: float) -> float:
    """Largest observer drop of one sample: tau_max max|omega_hat| T [J] (eq. 11).

    Parameters
    ----------
    tau_max : float
        The largest motor command the observer can pay in one sample [N m]:
        the motor's limit, or less where the reference torque stays below it.
    omega_hat : array_like
        The run's estimated velocity series [rad/s].
    T : float
        Sampling period [s].

    Returns
    -------
    float
        The bound [J], >= 0: the sec. 4.1 observer loses at most this much in
        the sample it turns negative, after which eq. 11 stops the motor.
    """
    return float(tau_max * np.max(np.abs(omega_hat)) * T)


def energy_bounding_verdicts(eb: Any, ps: Any | None, tau_max: float, T: float, delay: int = 0,
                             fractional_delay: float = 0.0, observer: str = "paper", side: int = 1,
                             ps_filter_hz: float | None = None) -> list[Verdict]:
    """Fig. 8 verdicts from the energy-bounding run ``eb`` and its power-sharing twin ``ps``.

    ``eb`` and ``ps`` are scalar :class:`~stabkit.simulation.SimResult` runs with series.
    With ``delay`` samples (and a ``fractional_delay``) the command that stops
    the motor when the observer turns negative (eq. 11) reaches it that much
    later, so the observer may fall by ``1 + delay (+ 1)`` samples' cost.
    That floor is the paper's observer's (``observer = "paper"``); the
    displacement form's row is not applicable (:func:`_fig8_energy_verdicts`).

    Parameters
    ----------
    eb : SimResult
        The energy-bounding run on the active spring (series and events kept).
    ps : SimResult or None
        The power-sharing run of the same motion; None: its rows are left out.
    tau_max : float
        The motor's torque limit [N m].
    T : float
        Sampling period [s].
    delay : int
        Computational delay [samples].
    fractional_delay : float
        Delay below one sample [s]; > 0 adds one sample to the floor.
    observer : str
        The controller's observer form, ``"paper"`` or ``"displacement"``.
    side : int
        The active spring's side (+1: it acts at theta > theta_w).
    ps_filter_hz : float, optional
        The power-sharing scenario's ``velocity_filter_hz`` (None: the backward difference).

    Returns
    -------
    list of Verdict
        The event order (not applicable when the motor never saturates while
        compressing, k1 x_max < tau_max), the observer's floor, the
        operator's passivity and, with ``ps``, the power-sharing rows.
    """
    out: list[Verdict] = []
    seq = fig8_sequence(eb.member_events(0))
    times = [t for _, t in seq]
    in_order = all(math.isfinite(t) for t in times) and all(a <= b for a, b in zip(times, times[1:]))
    # While compressing the brake must come on with the motor's saturation, and
    # go off at the reversal (paper: B and C).
    ev = dict(seq)
    brake_with_sat = math.isfinite(ev["brake_on"]) and abs(ev["brake_on"] - ev["motor_saturated"]) <= 2 * T
    brake_off_at_rev = math.isfinite(ev["brake_off"]) and abs(ev["brake_off"] - ev["reversal"]) <= 2 * T
    measured = ", ".join(f"{n} {t:.3f} s" if math.isfinite(t) else f"{n} never" for n, t in seq)
    k1 = float(np.ravel(eb.params["k1"])[0])
    x_max = float(np.max(eb.max_penetration))
    if k1 * x_max < tau_max:
        # the paper's sequence needs the motor to saturate while compressing (its B before C)
        out.append(not_applicable("Fig. 8 events in the paper's order (energy bounding, active spring)",
                                  f"the motor does not saturate while compressing: k1 x_max = {k1:.4g} x "
                                  f"{x_max:.4g} = {k1 * x_max:.4g} < tau_max = {tau_max:.4g} ({measured})"))
    else:
        out.append(_fig8_order_verdict(measured, in_order, brake_with_sat, brake_off_at_rev))
    return out + _fig8_energy_verdicts(eb, ps, tau_max, T, delay, fractional_delay, observer, side, ps_filter_hz)


def _fig8_order_verdict(measured: str, in_order: bool, brake_with_sat: bool, brake_off_at_rev: bool) -> Verdict:
    return Verdict(
        name="Fig. 8 events in the paper's order (energy bounding, active spring)",
        predicted=" < ".join(FIG8_ORDER),
        measured=measured,
        tolerance="order; brake on with motor saturation and off at reversal within 2 samples",
        agree=bool(in_order and brake_with_sat and brake_off_at_rev),
        detail="paper sec. 5.1: A contact, B saturation + brake, C reversal, D observer at zero, E brake dissipates",
    )


def _observer_floor_verdict(eb: Any, bound: float, what: str, n_late: int, by_reference: bool = False) -> Verdict:
    """The paper's observer never falls below ``n_late`` samples' cost (eq. 11 turns the motor off at E < 0).

    A sample costs at most the motor's command times ``|omega_hat| T``; the command is at most
    ``tau_max``, and at most ``max|tau_h|`` (``by_reference``: the smaller, where the reference stays
    below the limit).
    """
    torque = "min(tau_max, max|tau_h|)" if by_reference else "tau_max"
    return Verdict(
        name=f"energy-bounding observer never below {what}",
        predicted=-bound,
        measured=float(eb.min_observer),
        tolerance=f">= -{n_late} {torque} max|omega_hat| T" if n_late > 1 else f">= -{torque} max|omega_hat| T",
        agree=bool(eb.min_observer >= -bound * (1 + 1e-9)),
        unit="J",
        detail="eq. 11: with E < 0 the motor is off while the interface restores energy" + _zero_velocity_note(eb),
    )


def _zero_velocity_note(eb: Any) -> str:
    """Where the velocity estimate is 0 in most samples (a coarse encoder, no filter), say what that does.

    With omega_hat = 0 the power P = -tau_h omega_hat is 0, not negative, so eq. 11 leaves the motor on
    between the counts of a restoring motion, and the observer pays the held torque times one count at
    each count (analyses/pedal1k_untuned.toml, analyses/linear3k_untuned.toml: the floor holds with a
    ten times finer encoder or a velocity filter).
    """
    om_hat = np.asarray(eb.series["omega_hat"]).reshape(-1)
    om = np.abs(np.asarray(eb.series["omega"]).reshape(-1))
    moving = om > 0.05 * float(np.max(om)) if om.size else om > 0
    share = float(np.mean(om_hat[moving] == 0.0)) if np.any(moving) else 0.0
    if share < 0.3:
        return ""
    return (f"; omega_hat = 0 in {100 * share:.0f} % of the samples where the shaft moves: P = 0 there, so eq. 11 "
            "leaves the motor on "
            "between the counts of a restoring motion (a finer encoder or `velocity_filter_hz` keeps the floor)")


def _fig8_energy_verdicts(eb: Any, ps: Any | None, tau_max: float, T: float, delay: int,
                          fractional_delay: float, observer: str = "paper", side: int = 1,
                          ps_filter_hz: float | None = None) -> list[Verdict]:
    """The Fig. 8 group's energy rows: the observer's floor, the operator's passivity, power sharing alone."""
    out: list[Verdict] = []
    n_late = 1 + int(delay) + (1 if fractional_delay > 0 else 0)
    # the motor's command is S tau_h (eq. 10-11, 0 <= S <= 1) clipped at tau_max: one sample costs at most
    # min(tau_max, max|tau_h|) |omega_hat| T, tighter than tau_max where the motor never nears its limit
    tau_cmd = min(tau_max, float(np.max(np.abs(eb.series["tau_h"]))))
    bound = n_late * one_sample_bound(tau_cmd, eb.series["omega_hat"], T)
    what = "one sample's cost" if n_late == 1 else f"{n_late} samples' cost (the command is {delay} samples" + (
        " and a fraction" if fractional_delay > 0 else "") + " late)"
    if observer != "paper":
        # eq. 11's switch still reads the power from omega_hat, which lags the displacement the observer pairs
        # the torques with: E may stay below 0 for several samples while the operator is passive
        out.append(not_applicable(f"energy-bounding observer never below {what}",
                                  f"`observer = \"{observer}\"`: the floor of several samples' "
                                  "cost is the paper's observer's (sec. 4.1); the operator's passivity is checked "
                                  "below"))
    else:
        out.append(_observer_floor_verdict(eb, bound, what, n_late, tau_cmd < tau_max))
    out.append(Verdict(
        name="energy bounding keeps the operator passive on the active spring",
        predicted="passive",
        measured=f"min operator work {float(np.min(eb.min_operator_work)):.4g} J "
                 f"(net {float(eb.final_ledger['W_operator']):.4g} J)",
        # SimResult.passive: the operator may take back the kinetic energy it started with, not more
        tolerance="min_t W_operator >= -KE(0) - 1e-9 of the ledger's scale (exact ledger, SimResult.passive)",
        agree=bool(np.all(eb.passive)),
        detail="the spring creates (k2 - k1) x^2 / 2; the brake must dissipate it",
    ))
    if ps is not None:
        out.append(_power_sharing_observer_verdict(ps, T, side, ps_filter_hz, delay))
        out.append(_power_sharing_gain_verdict(ps, side))
    return out


#: the share of the one-push creation W_ret - W_in the observer must reach (the estimate's error and an
#: incomplete return: 3-7 % on the bench, the soft-hand bench, knob4k and the pedal of analyses/)
PUSH_SHARE = 0.85


def _one_push(ps: Any, side: int = 1) -> tuple[float, float, float, bool]:
    """``(x_max, W_in, W_ret, one_push)`` of a power-sharing run on the active spring.

    ``W_in = int min(k1 x, tau_sat) dx`` is the least the motor absorbs compressing to the run's
    deepest penetration ``x_max`` and ``W_ret = int min(k2 x, tau_max) dx`` the most it returns
    (eq. 8-10); ``one_push``: one contact in which the penetration turns back once (turns smaller
    than a tenth of ``x_max`` are not counted: the encoder's steps and the hand's tremor), so
    that the spring is compressed and released once.
    """
    p = ps.params
    k1, k2 = (float(np.ravel(p[k])[0]) for k in ("k1", "k2"))
    tau_max, tau_sat = float(np.ravel(p["tau_max"])[0]), float(np.ravel(p["tau_sat"])[0])
    x = float(np.max(ps.max_penetration))
    contacts = sum(1 for _, n in ps.member_events(0) if n == "contact")
    pen = side * (ps.series["theta"].reshape(-1) - float(np.ravel(p["theta_w"])[0]))
    turns = _turns(np.maximum(pen, 0.0), 0.1 * x)
    return x, _spring_work(k1, tau_sat, x), _spring_work(k2, tau_max, x), contacts == 1 and turns <= 1


def _turns(x: np.ndarray, h: float) -> int:
    """How many times ``x`` changes direction by more than ``h`` (a hysteresis of h)."""
    turns, up, ext = 0, True, float(x[0]) if x.size else 0.0
    for v in x:
        if (up and v > ext) or (not up and v < ext):
            ext = float(v)
        elif abs(v - ext) > h:
            turns, up, ext = turns + 1, not up, float(v)
    return turns


def _power_sharing_observer_verdict(ps: Any, T: float, side: int = 1, filter_hz: float | None = None,
                                    delay: int = 0) -> Verdict:
    """Power sharing alone (eq. 8-10 without eq. 11): the observer falls by the energy the spring creates.

    Over one compression and release the motor absorbs at least ``W_in`` and returns at most
    ``W_ret`` (:func:`_one_push`), so the observer, which counts the motor's energy, ends the
    push at ``W_in - W_ret`` or above; it must come within :data:`PUSH_SHARE` of it, and not
    below it by more than one sample's cost at the torques commanded (the velocity estimate's
    error; with a velocity filter, :func:`_filter_slop` samples more). A delayed command (``delay``
    samples and the run's fractional delay) makes the spring create more than the static
    integrals, ``t_obs int k omega^2 dt`` as the observer counts it: the floor is lowered by that
    and its remainder bound (:func:`delayed_spring_creation`; nothing without a delay). With several
    compressions (a hand bouncing on the spring) each creates energy and the one-push figure is no
    floor: the observer must then fall ten samples' cost at the torques commanded beyond the
    estimate's error, clearly more than sampling alone can do.
    """
    name = "power-flow sharing alone: the observer falls by the energy the spring creates"
    x, w_in, w_ret, one_push = _one_push(ps, side)
    created = w_ret - w_in
    e_min = float(ps.min_observer)
    # what the observer pays per sample is the motor's command S tau_h (eq. 10), clipped at tau_max: the
    # shaft torque behind a current loop lags it and may peak lower
    tau_cmd = min(float(np.ravel(ps.params["tau_max"])[0]), float(np.max(np.abs(ps.series["tau_h"]))))
    s0, slop = one_sample_bound(tau_cmd, ps.series["omega_hat"], T), _filter_slop(ps, T, filter_hz, tau_cmd)
    sample = s0 * (1.0 + slop)  # the velocity estimate's worst error over the run: one sample, and the filter's
    t_obs, first, rest = delayed_spring_creation(ps, T, delay, side) if one_push else (0.0, 0.0, 0.0)
    late = first + rest  # the delayed spring's creation the static integrals leave out, and its remainder's bound
    detail = (f"eq. 10 without eq. 11: nothing stops the motor returning what the spring creates; one push to "
              f"x_max = {x:.4g}: W_ret - W_in = {w_ret:.4g} - {w_in:.4g} J")
    what = f"{sample:.3g} J (one sample's cost" + (", and the velocity filter's slop" if filter_hz else "") + ")"
    if late > 0:
        what += f" - {late:.3g} J (the delayed spring, t_obs int k omega^2 dt + remainder)"
        detail += (f"; the command {t_obs * 1e3:.3g} ms older than the displacement the observer pairs it with "
                   f"creates {first:.4g} J more (+ {rest:.3g} J remainder bound)")
    if one_push and created > 0:
        return Verdict(name=name, predicted=-created, measured=e_min, unit="J",
                       tolerance=f"-(W_ret - W_in) - {what} ... {PUSH_SHARE:g} (W_ret - W_in) below 0",
                       agree=bool(-created - sample - late <= e_min <= -PUSH_SHARE * created), detail=detail)
    if one_push:  # the motor saturates before k2 x exceeds what it absorbed: nothing to return
        return Verdict(name=name, predicted=0.0, measured=e_min, unit="J",
                       tolerance=f">= -{what}: W_ret <= W_in, no energy created",
                       agree=bool(e_min >= -sample - late), detail=detail)
    clear = s0 * (10.0 + slop)  # ten samples' cost beyond the estimate's error
    return Verdict(name=name, predicted=f"< {-clear:.3g} J (10 samples' cost at the torques commanded"
                                        + (" beyond the velocity filter's slop)" if slop else ")"),
                   measured=e_min, unit="J", tolerance="below -(10 + filter slop) min(tau_max, max|tau_h|) "
                                                      "max|omega_hat| T",
                   agree=bool(e_min < -clear),
                   detail=detail + "; several compressions in this run, so the one-push figure is no floor")


def _filter_slop(ps: Any, T: float, filter_hz: float | None, tau_cmd: float) -> float:
    """Samples' cost by which a first-order velocity filter can move the observer's sum (0 without one).

    With ``omega_hat(k) = a omega_hat(k-1) + (1 - a) u(k)`` (``u`` the backward difference, ``a =
    exp(-2 pi f T)``, as the simulator filters) one has ``omega_hat - u = -a/(1-a) (omega_hat(k) -
    omega_hat(k-1))``, so summed by parts against the command ``c``,
    ``|sum c (omega_hat - u) T| <= a/(1-a) max|omega_hat| T (2 max|c| + sum |dc|)``: that many
    samples' cost, ``a/(1-a) (2 + TV(c)/max|c|)``, with the command ``S tau_h`` clipped at tau_max.
    """
    if not filter_hz or tau_cmd <= 0:
        return 0.0
    a = math.exp(-2 * math.pi * float(filter_hz) * T)
    c = np.clip(np.asarray(ps.series["S"]).reshape(-1) * np.asarray(ps.series["tau_h"]).reshape(-1), -tau_cmd, tau_cmd)
    return a / (1 - a) * (2.0 + float(np.sum(np.abs(np.diff(c)))) / tau_cmd)


def observer_delay(T: float, delay: int = 0, fractional_delay: float = 0.0) -> float:
    """How long before the displacement it is paired with the observer's motor command read the angle [s].

    The sec. 4.1 observer adds ``-c_h(k) dtheta*(k)`` at sample k: ``c_h(k) = (1 - w) c(k - d) +
    w c(k - d - 1)`` is the command held over [kT, (k+1)T) (the delay line's output, ``w = t_f / T``
    the fractional delay's share; ``engine_numpy._Loop.actuate``), ``dtheta*(k)`` the displacement over
    [(k-1)T, kT], centred at ``(k - 1/2) T``. The command read the angle at ``(k - d) T - t_f`` on
    average, so ``t_obs = d T + t_f - T/2``: the rendered spring's delay ``t_d = d T + t_f + T/2 +
    current_lag`` (Diolaiti et al. 2006) less the sample by which the observer's velocity precedes the
    held torque and less the current loop, which the observer, counting commands, does not see.

    Parameters
    ----------
    T : float
        Sampling period [s].
    delay : int
        Samples of computational delay.
    fractional_delay : float
        The fractional delay the run integrated [s] (``SimResult.fractional_delay``).

    Returns
    -------
    float
        ``t_obs`` [s]; <= 0 (the observer pairs the command with an earlier motion) without a delay
        and with a fractional delay of at most T/2.
    """
    return int(delay) * T + float(fractional_delay) - 0.5 * T


def _counted_slope(ps: Any, side: int = 1) -> np.ndarray:
    """Per sample, the slope [N m/rad] along the penetration of the motor command the observer counts.

    The spring's law is ``tau_h = -k (theta* - theta_w)``, its k (k1 or k2) chosen by the sign of
    omega_hat (the simulator's ``kchoice``), so ``|tau_h| / |theta* - theta_w|`` is the k in use; the
    motor renders ``S tau_h`` (eq. 10) clipped at tau_max, and where that is below ``|tau_h|`` (the
    share saturated at tau_sat, or clipped) the counted command does not move with the angle: slope 0.
    """
    p = ps.params
    th_q = np.asarray(ps.series["theta_q"]).reshape(-1)
    tau_h = np.abs(np.asarray(ps.series["tau_h"]).reshape(-1))
    S = np.asarray(ps.series["S"]).reshape(-1)
    x = side * (th_q - float(np.ravel(p["theta_w"])[0]))
    cmd = np.minimum(np.abs(S) * tau_h, float(np.ravel(p["tau_max"])[0]))
    full = (x > 0) & (tau_h > 0) & (cmd >= tau_h * (1.0 - 1e-12))
    return np.where(full, tau_h / np.where(x > 0, x, 1.0), 0.0)


def delayed_spring_creation(ps: Any, T: float, delay: int = 0, side: int = 1) -> tuple[float, float, float]:
    """What a delayed command makes the observer count created beyond the static integrals [J].

    Returns ``(t_obs, first, remainder)``; the observer's excess over ``W_ret - W_in`` is ``first``
    within ``remainder`` (``first = remainder = 0`` when ``t_obs <= 0``, see below).

    On a piece of the law linear in the angle, of slope k along the penetration x, the static
    integrals sum ``k xbar_k dx_k`` (``xbar_k`` the mean of x over the sample: exact, trapezoid), the
    observer ``k x_h(k) dx_k`` with ``x_h`` the held command's angle, read :func:`observer_delay`
    ``t_obs`` earlier. Expanding ``x(s) = x(c) + omega(c) (s - c) + r(s)`` about ``c = (k - 1/2) T``
    gives ``xbar_k - x_h(k) = t_obs omega + r``: the delay acts as a negative damper k t_obs (Diolaiti
    et al. 2006), which absorbs less while compressing and returns more while releasing, so

        first = t_obs sum_k k_e(k) omega(kT)^2 T  ~  t_obs (k1 int_compress omega^2 dt + k2 int_release omega^2 dt),

    ``k_e`` the counted slope (:func:`_counted_slope`: 0 where the motor's share saturates). First order
    in t_obs; the rest is bounded, not neglected:

    * ``|r(s)| <= |s - c| TV(omega)`` over the samples the pairing spans (the weights' distances from c
      sum to ``d T + t_f``), and pairing ``omega(c) dx_k`` for ``omega(kT)^2 T`` costs ``2 t_obs T
      (|omega| + TV) TV`` more: ``(d T + t_f + 2 t_obs) sum_k k_e (|omega| + TV_k) TV_k T``, TV_k the variation of the
      sampled true velocity over samples k - d - 3 .. k + 1;
    * a kink of the law inside the pairing's span ``(d + 1) T + t_f`` (contact, saturation) changes the
      slope by ``|dk|`` over a motion of at most ``|omega|`` times that span: ``sum |dk| omega^2 ((d + 1) T
      + t_f)^2``, with the larger omega^2 of the two samples beside the kink;
    * the law switching between k1 and k2 (and S between beta and 1) with the sign of omega_hat
      switches late, when the motion has already turned: the held command of the old law absorbs
      more or returns less, raising the observer, so it needs no term.

    Quantization and the velocity filter are the verdict's own allowances (one sample's cost,
    :func:`_filter_slop`). With ``t_obs <= 0`` (no delay) the observer pairs the command with a later
    angle than the static integrals and counts less than they do: nothing is added, the floor is the
    undelayed one.

    Parameters
    ----------
    ps : SimResult
        Scalar power-sharing run with series (``theta_q``, ``omega``, ``tau_h``, ``S``).
    T : float
        Sampling period [s].
    delay : int
        Samples of computational delay.
    side : int
        The active spring's side (+1: it acts at theta > theta_w).

    Returns
    -------
    tuple of float
        ``(t_obs [s], first [J], remainder [J])``.
    """
    d, t_f = int(delay), float(getattr(ps, "fractional_delay", 0.0) or 0.0)
    t_obs = observer_delay(T, d, t_f)
    if t_obs <= 0.0:
        return t_obs, 0.0, 0.0
    k_e = _counted_slope(ps, side)
    om = np.asarray(ps.series["omega"]).reshape(-1)
    first = t_obs * float(np.sum(k_e * om * om)) * T
    # total variation of the sampled velocity over samples k - d - 3 .. k + 1 (the pairing's span, and a sample more each side)
    cum = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(om, prepend=om[0])))])
    i = np.arange(om.size)
    tv = cum[np.minimum(i + 2, om.size)] - cum[np.clip(i - d - 2, 0, om.size)]
    smooth = (d * T + t_f + 2.0 * t_obs) * float(np.sum(k_e * (np.abs(om) + tv) * tv)) * T
    j = np.nonzero(np.diff(k_e))[0]
    kinks = float(np.sum(np.abs(np.diff(k_e))[j] * np.maximum(om[j] ** 2, om[j + 1] ** 2))) * ((d + 1) * T + t_f) ** 2
    return t_obs, first, smooth + kinks


def _spring_work(k: float, limit: float, x: float) -> float:
    """int_0^x min(k s, limit) ds: the work of a spring of stiffness k saturated at ``limit`` over [0, x]."""
    xs = min(x, limit / k) if k > 0 else x
    return 0.5 * k * xs * xs + limit * (x - xs)


def _power_sharing_gain_verdict(ps: Any, side: int = 1) -> Verdict:
    """Power sharing alone lets the operator gain energy, where the motor can return more than is lost.

    In one push and release of the active spring the motor absorbs at least
    ``W_in = int min(k1 x, tau_sat) dx`` while compressing (the brake takes the
    rest, eq. 10) and returns at most ``W_ret = int min(k2 x, tau_max) dx``
    while decompressing; the operator can come out ahead only if
    ``W_ret - W_in`` exceeds what the device dissipated (brake, viscous,
    Coulomb; the run's ledger). A weak motor on a lossy device may not
    (analyses/knob4k.toml): then the row is not applicable, with the numbers.
    With several contacts the bound does not hold and the row stays.
    """
    name = "power-flow sharing alone: the operator gains net energy"
    p = ps.params
    k1, k2 = (float(np.ravel(p[k])[0]) for k in ("k1", "k2"))
    x, w_in, w_ret, _ = _one_push(ps, side)
    led = ps.final_ledger
    lost = float(led["D_brake"] + led["D_viscous"] + led["D_coulomb"])
    contacts = sum(1 for _, n in ps.member_events(0) if n == "contact")
    if contacts == 1 and w_ret - w_in <= lost:
        return not_applicable(name, f"the motor can return at most int min(k2 x, tau_max) dx = {w_ret:.4g} J over the "
                                    f"x_max = {x:.4g} of the push, it took at least {w_in:.4g} J while compressing, "
                                    f"and the device dissipated {lost:.4g} J: no net gain is possible")
    return Verdict(
        name=name,
        predicted="not passive",
        measured=f"min operator work {float(ps.min_operator_work):.4g} J",
        tolerance="min_t W_operator < -KE(0) - 1e-9 of the ledger's scale (exact ledger: SimResult.passive is False)",
        agree=bool(not np.all(ps.passive)),
        detail=f"the active spring (k1 = {k1:.4g}, k2 = {k2:.4g}) is not passive (paper sec. 5.1, E_ve < 0); one push can "
               f"return up to W_ret - W_in - losses = {w_ret - w_in - lost:.4g} J",
    )


def stiffness_bounding_verdicts(sb: Any, motor_only: Any | None, K: float, k_lim: float, theta_w: float,
                                resolution: float | None, brake_tau_max: float | None = None,
                                delay: int = 0, unloading_stiffness: float | None = None,
                                side: float = 1.0) -> list[Verdict]:
    """Fig. 9 verdicts from the torque displayed at the shaft of the stiffness-bounding run.

    The displayed torque is the motor's as applied (``tau_m``: saturated,
    through the current loop) plus the brake's as the simulator applied it
    (:func:`stabkit.simulation.shaft.brake_torque`, its sign from the motion
    or the stick state), fitted against the measured penetration over
    loading and unloading apart (:func:`stabkit.simulation.shaft.shaft_stiffness`).

    Parameters
    ----------
    sb, motor_only : SimResult
        The stiffness-bounding run and the motor-only run of the same wall
        (None: its verdict is left out); scalar runs with series.
    K, k_lim : float
        The wall's stiffness and the controller's bound [N m/rad].
    theta_w : float
        The wall's position [rad].
    resolution : float or None
        The encoder's step [rad] (the oscillation threshold).
    brake_tau_max : float, optional
        The brake's limit: the loading fits stop where it is reached.
    delay : int
        Samples of computational delay.
    unloading_stiffness : float, optional
        The predicted displayed stiffness while leaving the wall with the
        motor unsaturated; default ``k_lim``: the brake is off (P < 0) and
        the motor goes back along its k_lim spring (StiffnessBounding docstring).
    side : float
        +1 for a wall at theta > theta_w.

    Returns
    -------
    list of Verdict
        A range left too short to fit gives a failing verdict with a nan measurement.
    """
    out: list[Verdict] = []
    p = sb.params
    m0 = sb.member(0)
    lag = float(np.ravel(p.get("current_lag", 0.0))[0])
    t_f = float(getattr(sb, "fractional_delay", 0.0) or 0.0)
    T = float(sb.t[1] - sb.t[0])
    # the law's slope is exact against the angle its applied torque answers (encoder, delay, hold with the
    # fractional delay, current loop); against the penetration itself a lag reads steeper while the shaft
    # slows down (an untuned 2 kHz wheel, d = 1 + 100 us, 250 us loop: 27.0 for k_lim = 26.67)
    ref = answered_angle(m0["theta_q"], T, delay, lag, t_f)
    # with a fractional delay the brake's limit sampled at kT is still the previous command's (the new one
    # acts from kT + t_f): it answers the reading of k - d - 1 (an untuned 500 Hz knee, d = 1 + 0.5 ms:
    # 1675 against K - k_lim = 1775 at k - d, 1774 at k - d - 1)
    fit = shaft_stiffness(m0, side, theta_w, float(p["tau_max"]), brake_tau_max, delay,
                          float(p["viscous"]), float(p["coulomb"]), motor_reference=ref,
                          brake_delay=delay + (1 if t_f > 0 else 0))
    if fit is None:
        return [Verdict("Fig. 9 wall contact", "contact", "no contact", "contact", False)]
    # the label of the default k_lim: never 2b/T on a delayed device (Colgate & Schenkel 1997)
    if t_f > 0:
        which = f"the controller's, or the passive limit of a spring delayed dT + t_f = {delay}T + {t_f:.3g} s"
    elif delay == 0:
        which = "2b/T for no delay"
    else:
        which = f"the controller's, or 2b/({2 * delay + 1}T) with d = {delay}"
    k_unl = k_lim if unloading_stiffness is None else unloading_stiffness
    rel = 1e-6 if lag == 0 and t_f == 0 else 1e-4  # the lag's recursion against the simulator's sub-steps
    answered = "the encoder angle" + (f" {delay} samples before" if delay else "") + (
        f", through the {lag:g} s current loop" if lag else "") + (f" and the {t_f:g} s fractional delay" if t_f else "")
    # with the bound engaged (K > k_lim) the law renders k_lim itself, not less (eq. 13-14); 1 % below for
    # the samples where the energy bound (eq. 11) or the first contact sample take the motor off its slope
    engaged = K > k_lim
    low = 1e-2
    ok = fit.motor <= k_lim * (1 + rel) and (not engaged or fit.motor >= k_lim * (1 - low))
    out.append(Verdict(
        name=f"Fig. 9: motor's stiffness {'=' if engaged else '<='} k_lim ({which}) = {k_lim:.4g} N m/rad",
        predicted=k_lim, measured=fit.motor,
        tolerance=(f"k_lim (1 - {low:g}) ... k_lim (1 + {rel:g})" if engaged else f"<= k_lim (1 + {rel:g})"),
        agree=bool(ok), unit="N m/rad",
        detail=f"least squares of the applied motor torque against the angle it answers ({answered}), "
               "contact to motor saturation",
    ))
    short = _short_loading(m0, brake_tau_max)
    if K > k_lim and fit.n_brake < _MIN_FIT_SAMPLES:
        out.append(not_applicable("Fig. 9: brake supplies the difference K - k_lim",
                                  f"only {fit.n_brake} samples (fewer than {_MIN_FIT_SAMPLES}) from the brake's first "
                                  f"reading in the wall to motor saturation{short}: no brake slope to fit"))
    elif K > k_lim:
        out.append(relative_verdict("Fig. 9: brake supplies the difference K - k_lim", K - k_lim, fit.brake, 0.05,
                                    unit="N m/rad",
                                    detail="applied brake torque, same range; the paper reports about 60"))
    else:  # the bound never engages: nothing is left for the brake to supply (the paper's wall is above k_lim)
        out.append(not_applicable("Fig. 9: brake supplies the difference K - k_lim",
                                  f"the wall K = {K:.4g} is not above k_lim = {k_lim:.4g}: the bound never engages and "
                                  "the motor renders the whole wall (the displayed-stiffness rows test it)"))
    if fit.n_loading < _MIN_FIT_SAMPLES:
        out.append(not_applicable("Fig. 9: displayed stiffness while loading",
                                  f"only {fit.n_loading} samples (fewer than {_MIN_FIT_SAMPLES}) from contact to the "
                                  f"deepest point{short}: no loading slope to fit"))
    else:
        out.append(relative_verdict("Fig. 9: displayed stiffness while loading", K, fit.loading, 0.05,
                                    unit="N m/rad", detail="motor + brake as applied, contact to the deepest point"))
    events = sb.member_events(0)
    t_c = first_after(events, "contact", 0.0)
    if first_after(events, "motor_saturated", t_c) < first_after(events, "reversal", t_c):
        # only when the motor did saturate while compressing (a soft k_lim may never get there)
        out.append(relative_verdict("Fig. 9: after motor saturation the brake carries the whole stiffness", K,
                                    fit.brake_after_saturation, 0.05, unit="N m/rad",
                                    detail="applied brake torque, motor saturation to the deepest point"))
    else:
        peak = float(np.max(np.abs(sb.member(0)["tau_m"])))
        out.append(not_applicable("Fig. 9: after motor saturation the brake carries the whole stiffness",
                                  f"the motor did not saturate while compressing (peak |tau_m| = {peak:.4g} "
                                  f"< tau_max = {float(np.ravel(p['tau_max'])[0]):.4g})"))
    if fit.n_unloading < _MIN_FIT_SAMPLES:
        tau_m = float(np.ravel(p["tau_max"])[0])
        why = (f"only {fit.n_unloading} samples (fewer than {_MIN_FIT_SAMPLES}) leave the wall with the motor below "
               f"tau_max = {tau_m:.4g} and the shaft moving out: no unloading slope to fit in this scenario")
        out += [not_applicable("Fig. 9: displayed stiffness while unloading", why),
                not_applicable("Fig. 9: while unloading the shaft never pushes harder than the wall", why)]
        return out + _motor_only_rows(motor_only, K, resolution)
    out.append(relative_verdict("Fig. 9: displayed stiffness while unloading", k_unl, fit.unloading, 0.05,
                                unit="N m/rad",
                                detail=f"motor + brake as applied while leaving, motor unsaturated "
                                       f"({fit.n_unloading} samples); brake off, motor back along k_lim"))
    out.append(Verdict(
        name="Fig. 9: while unloading the shaft never pushes harder than the wall",
        predicted="<= |tau_h|", measured=fit.unloading_excess, tolerance="excess <= 1e-9 N m",
        agree=bool(fit.unloading_excess <= 1e-9), unit="N m",
        detail="max of displayed minus wall torque while leaving (eq. 14: S <= 1)",
    ))
    return out + _motor_only_rows(motor_only, K, resolution)


#: fewer unloading samples than this leave no slope to fit
_MIN_FIT_SAMPLES = 5


def _short_loading(m: Any, brake_tau_max: float | None) -> str:
    """Why a loading range is short, for the not-applicable reasons: the brake's limit ends it."""
    reached = brake_tau_max is not None and np.any(np.asarray(m["tau_b"], float) >= (1 - 1e-9) * brake_tau_max)
    return f" (the fit stops where the brake reaches its tau_max = {brake_tau_max:.4g})" if reached else ""


def _motor_only_rows(motor_only: Any | None, K: float, resolution: float | None) -> list[Verdict]:
    """The motor-only twin's row of the Fig. 9 group (none without a twin)."""
    out: list[Verdict] = []
    if motor_only is not None:
        q = resolution if resolution else 0.0
        osc_mo = contact_oscillation(motor_only.t, motor_only.member(0)["theta"], motor_only.member_events(0))
        threshold = max(2 * q, 1e-4)
        out.append(Verdict(
            name="the same wall by the motor alone is unstable (sustained oscillation)",
            predicted=f"oscillates (K = {K:g} > stable K_max)",
            measured=f"peak-to-peak {osc_mo:.3g} rad in contact",
            tolerance=f"> {threshold:.3g} rad (2 encoder counts)",
            agree=bool(osc_mo > threshold),
            unit="",
            detail="peak-to-peak of theta minus its 25 ms moving average, middle half of the contact",
        ))

    return out
