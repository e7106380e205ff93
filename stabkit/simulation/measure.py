"""Measurements taken from simulation results (no analysis formulas here).

Each function reads one member's series (``SimResult.member(i)``) and returns
what a person would measure on the bench: growth rates, stiffness fits,
event orders, oscillation amplitudes.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np

from .._checks import as_float, positive_int
from ..errors import InputError


def growth_rate(theta: np.ndarray, window: int = 256, skip: float = 0.5) -> float:
    """Exponential growth rate per sample of an oscillation (log-envelope slope).

    The envelope is the peak |theta| in consecutive windows over the last
    ``1 - skip`` of the record; its logarithm is fitted by a straight line.
    Positive: growing (unstable); negative: decaying. For a linear loop this
    is log(spectral radius) once the faster modes have died out.

    Parameters
    ----------
    theta : array_like, shape (N,)
        One member's angle, one value per sample [rad].
    window : int
        Samples per envelope window (longer than the oscillation's period).
    skip : float
        Fraction of the record left out at the start (transients), 0 <= skip < 1.

    Returns
    -------
    float
        Slope of ln(peak |theta|) against the sample index [1/sample]. Where
        a window's peak is exactly 0 the logarithm has no value: -inf when
        the last window's peak is 0 (the motion is at rest at the end: it
        decayed to exactly 0, or never moved), +inf when the motion starts
        again from an exact 0 (a zero peak followed by a non-zero one at the
        end) or when some peak is not finite (it diverged).

    Raises
    ------
    InputError
        Fewer than 3 windows after ``skip``, ``window`` not an integer >= 1,
        or ``skip`` outside [0, 1).

    Examples
    --------
    A sinusoid decaying by a factor 0.999 per sample:

    >>> n = np.arange(4096)
    >>> rate = growth_rate(0.999 ** n * np.sin(0.3 * n))
    >>> bool(abs(rate - np.log(0.999)) < 1e-5)
    True
    """
    window = positive_int("window", window)
    skip = as_float("skip", skip)
    if not 0 <= skip < 1:
        raise InputError("skip", f"must be in [0, 1), got {skip!r}")
    x = np.abs(np.asarray(theta, dtype=float))
    start = int(skip * x.size)
    n_win = (x.size - start) // window
    if n_win < 3:
        raise InputError("theta", f"record too short for a growth-rate fit: {x.size} samples give {n_win} "
                                  f"windows of {window} after skipping {skip:g} of it (3 needed)")
    peaks = x[start : start + n_win * window].reshape(n_win, window).max(axis=1)
    if not np.all(np.isfinite(peaks)):
        return math.inf
    if np.any(peaks == 0):  # ln 0: the sign is whether the motion ends at rest
        return -math.inf if peaks[-1] == 0 else math.inf
    centres = start + window * (np.arange(n_win) + 0.5)
    slope = np.polyfit(centres, np.log(peaks), 1)[0]
    return float(slope)


def first_event_times(events: Sequence[tuple[float, str]]) -> dict[str, float]:
    """Time of the first occurrence of every event name.

    Parameters
    ----------
    events : sequence of (float, str)
        One member's events ``(t [s], name)`` in time order
        (:meth:`SimResult.member_events <stabkit.simulation.result.SimResult.member_events>`).

    Returns
    -------
    dict of str to float
        Name -> time [s] of its first occurrence; names that never occur are absent.
    """
    out: dict[str, float] = {}
    for t, name in events:
        out.setdefault(name, float(t))
    return out


def first_after(events: Sequence[tuple[float, str]], name: str, t0: float) -> float:
    """Time of the first ``name`` event at or after ``t0`` (inf if none).

    Parameters
    ----------
    events : sequence of (float, str)
        One member's events ``(t [s], name)`` in time order.
    name : str
        Event name (``models.codes.EVENT_NAMES``, e.g. ``"release"``).
    t0 : float
        Earliest time [s].

    Returns
    -------
    float
        Its time [s], or ``math.inf`` when there is none.
    """
    for t, n in events:
        if n == name and t >= t0:
            return float(t)
    return math.inf


@dataclasses.dataclass(frozen=True)
class StiffnessFit:
    """Stiffness shares of a wall contact (paper Fig. 9), fitted by least squares.

    ``motor``, ``brake`` and ``total`` are slopes [N m/rad] of resisting torque
    against the measured (quantized) angle over the compression range from
    contact to motor saturation; ``brake_after_saturation`` is the brake's
    slope from motor saturation to the deepest point.
    """

    motor: float
    brake: float
    total: float
    brake_after_saturation: float
    theta_contact: float
    theta_saturation: float

    def as_dict(self) -> dict[str, float]:
        """Every field as a plain dict.

        Returns
        -------
        dict of str to float
            motor, brake, total, brake_after_saturation [N m/rad];
            theta_contact, theta_saturation [rad].
        """
        return dataclasses.asdict(self)


def wall_stiffness(t: np.ndarray, m: Mapping[str, np.ndarray], events: Sequence[tuple[float, str]],
                   brake_tau_max: float | None = None, delay: int = 0) -> StiffnessFit | None:
    """Fit motor, brake and total stiffness of the first wall contact.

    Resisting torques: the motor's ``-tau_m`` (it pushes out of a wall at
    positive angles) and the brake's magnitude ``tau_b`` (it opposes the
    compressing velocity). Both fit ranges end where the brake reaches its
    torque limit ``brake_tau_max`` (beyond it nothing renders the wall's
    stiffness any more); a range too short to fit gives nan. With ``delay``
    samples of computational delay the torques at sample k answer the angle
    measured at k - delay, and are fitted against it. Returns None without
    contact.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s].
    m : mapping of str to ndarray
        One member's series (:meth:`SimResult.member
        <stabkit.simulation.result.SimResult.member>`): ``theta_q`` [rad],
        ``tau_m`` and ``tau_b`` [N m] are read.
    events : sequence of (float, str)
        That member's events; the fit runs from the first ``contact`` to the
        ``reversal`` after it (or the end), split at ``motor_saturated``.
    brake_tau_max : float, optional
        The brake's torque limit [N m]; ``None``: the ranges are not cut at it.
    delay : int
        Computational delay d [samples], >= 0.

    Returns
    -------
    StiffnessFit or None
        The slopes [N m/rad] (nan where a range has fewer than 3 samples or
        a constant angle) and the angles [rad] at contact and at motor
        saturation; None when there is no contact event.
    """
    ev = first_event_times(events)
    if "contact" not in ev:
        return None
    t_c = ev["contact"]
    t_rev = first_after(events, "reversal", t_c)
    t_sat = first_after(events, "motor_saturated", t_c)
    t_end = min(t_rev, t[-1])
    i0 = int(np.searchsorted(t, t_c))
    i_s = int(np.searchsorted(t, min(t_sat, t_end)))
    i_e = int(np.searchsorted(t, t_end))
    th = np.asarray(m["theta_q"])
    if delay:
        th = np.concatenate([np.full(delay, th[0]), th[:-delay]])
    resist_m = -np.asarray(m["tau_m"])
    resist_b = np.abs(np.asarray(m["tau_b"]))
    if brake_tau_max is not None:
        at_limit = np.nonzero(resist_b[i0:i_e] >= (1 - 1e-9) * brake_tau_max)[0]
        if at_limit.size:
            i_e = i0 + int(at_limit[0])
            i_s = min(i_s, i_e)

    def slope(y: np.ndarray, a: int, b: int) -> float:
        if b - a < 3 or np.ptp(th[a:b]) == 0:
            return math.nan
        return float(np.polyfit(th[a:b], y[a:b], 1)[0])

    return StiffnessFit(
        motor=slope(resist_m, i0, i_s),
        brake=slope(resist_b, i0, i_s),
        total=slope(resist_m + resist_b, i0, i_s),
        brake_after_saturation=slope(resist_b, i_s, i_e),
        theta_contact=float(th[i0]),
        theta_saturation=float(th[min(i_s, th.size - 1)]),
    )


def oscillation_ptp(t: Sequence[float] | np.ndarray, theta: Sequence[float] | np.ndarray, t0: float,
                    t1: float) -> float:
    """Peak-to-peak of ``theta`` between t0 and t1 (after removing a linear trend) [rad].

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    theta : array_like, shape (N,)
        Angle [rad].
    t0, t1 : float
        The window [s], both ends included.

    Returns
    -------
    float
        Peak-to-peak of the residual of a least-squares line [rad]; nan with
        fewer than 3 samples in the window.
    """
    t, theta = np.asarray(t, dtype=float), np.asarray(theta, dtype=float)  # lists too
    sel = (t >= t0) & (t <= t1)
    if np.count_nonzero(sel) < 3:
        return math.nan
    x = theta[sel]
    tt = t[sel]
    trend = np.polyval(np.polyfit(tt, x, 1), tt)
    return float(np.ptp(x - trend))


def highpass_ptp(t: np.ndarray, theta: np.ndarray, t0: float, t1: float, window_s: float) -> float:
    """Peak-to-peak of theta minus its centred moving average, between t0 and t1 [rad].

    The moving average over ``window_s`` removes the operator's slow motion
    (a push, a ramp) and keeps an oscillation faster than 1/window_s.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    theta : array_like, shape (N,)
        Angle [rad].
    t0, t1 : float
        The window [s], both ends included; samples within half a moving
        window of the record's ends are left out.
    window_s : float
        Length of the moving average [s].

    Returns
    -------
    float
        Peak-to-peak [rad]; nan when the record is shorter than three moving
        windows or fewer than 3 samples remain.
    """
    theta = np.asarray(theta, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    w = max(int(round(window_s / dt)), 1)
    if theta.size < 3 * w:
        return math.nan
    kernel = np.ones(w) / w
    smooth = np.convolve(theta, kernel, mode="same")
    sel = (t >= t0) & (t <= t1)
    half = w // 2 + 1
    idx = np.nonzero(sel)[0]
    idx = idx[(idx >= half) & (idx < theta.size - half)]
    if idx.size < 3:
        return math.nan
    return float(np.ptp(theta[idx] - smooth[idx]))


def contact_phase(events: Sequence[tuple[float, str]], t_end: float) -> tuple[float, float] | None:
    """(first contact, release after the last contact or ``t_end``); bouncing counts as contact.

    Parameters
    ----------
    events : sequence of (float, str)
        One member's events ``(t [s], name)`` in time order.
    t_end : float
        End of the record [s], the phase's end when no release follows the
        last contact.

    Returns
    -------
    (float, float) or None
        Start and end of the contact phase [s]; None without a contact event.
    """
    contacts = [t for t, n in events if n == "contact"]
    if not contacts:
        return None
    t_rel = first_after(events, "release", contacts[-1])
    return contacts[0], (t_rel if math.isfinite(t_rel) else t_end)


def contact_oscillation(t: np.ndarray, theta: np.ndarray, events: Sequence[tuple[float, str]],
                        window_s: float = 0.025) -> float:
    """Oscillation (high-passed peak-to-peak) in the middle half of the contact phase [rad].

    Parameters
    ----------
    t, theta : ndarray, shape (N,)
        Sample times [s] and angle [rad], as in :func:`highpass_ptp`.
    events : sequence of (float, str)
        That member's events (:func:`contact_phase` reads them).
    window_s : float
        Moving-average window of :func:`highpass_ptp` [s].

    Returns
    -------
    float
        :func:`highpass_ptp` over the middle half of the contact phase
        [rad]; 0.0 without contact, nan when the phase is too short.
    """
    phase = contact_phase(events, float(t[-1]))
    if phase is None:
        return 0.0
    t_c, t_e = phase
    span = t_e - t_c
    return highpass_ptp(t, theta, t_c + 0.25 * span, t_c + 0.75 * span, window_s)


@dataclasses.dataclass(frozen=True)
class SustainedOscillation:
    """Whether the tail of a run keeps oscillating (:func:`sustained_oscillation`).

    ``amplitude`` is half the peak-to-peak of the detrended tail [rad],
    ``frequency_hz`` the rate of full swings across the threshold band (nan
    with fewer than two), ``n_swings`` those swings (low -> high), ``threshold``
    the band's half-width [rad], ``decay`` the half peak-to-peak of the
    tail's second half over its first half's, and ``sustained`` the verdict.
    """

    amplitude: float
    frequency_hz: float
    n_swings: int
    threshold: float
    decay: float
    sustained: bool

    def as_dict(self) -> dict[str, float]:
        """The fields as a dict.

        Returns
        -------
        dict
        """
        return dataclasses.asdict(self)


def _swings(x: np.ndarray, thr: float) -> np.ndarray:
    """Indices where x enters ``x > thr`` having last been below ``-thr`` (hysteresis crossings)."""
    state = np.where(x > thr, 1, np.where(x < -thr, -1, 0))
    idx = np.nonzero(state)[0]
    if idx.size < 2:
        return np.zeros(0, dtype=int)
    s = state[idx]
    up = np.nonzero((s[1:] == 1) & (s[:-1] == -1))[0] + 1
    return idx[up]


def sustained_oscillation(theta: np.ndarray, T: float, quantum: float | None = None, *, tail: float = 0.25,
                          counts: float = 2.0, rel_threshold: float = 0.05,
                          min_swings: int = 4, min_decay: float = 0.5) -> SustainedOscillation:
    """Does the tail of a run keep oscillating above the encoder's chatter?

    The last ``tail`` of ``theta`` is detrended (a least-squares line: an
    operator's slow motion and a settled offset are not oscillations) and
    a swing counted each time it goes from below ``-thr`` to above ``+thr``
    (hysteresis, so noise and one-count chatter inside the band count
    nothing). ``thr`` is ``counts`` encoder counts with an encoder (a
    quantization cycle of one count, amplitude about one count, is chatter;
    Abbott & Okamura 2005), else ``rel_threshold`` times the run's largest
    excursion from the tail's mean. Sustained: at least ``min_swings``
    swings, at least ``min_swings // 2`` in each half of the tail, and the
    second half's amplitude at least ``min_decay`` times the first's (a
    decaying oscillation shrinks, then stops swinging). Non-finite values
    count as sustained (amplitude inf): such a run is not at rest.

    Parameters
    ----------
    theta : numpy.ndarray
        Position series of one member [rad], one value per sample.
    T : float
        Sample period [s].
    quantum : float, optional
        Encoder resolution [rad]; None for an ideal sensor.
    tail : float
        Fraction of the run examined (0 < tail <= 1).
    counts : float
        Chatter threshold in counts (amplitude, half peak-to-peak).
    rel_threshold : float
        Threshold relative to the largest excursion, without an encoder.
    min_swings : int
        Swings needed to call it sustained.
    min_decay : float
        Least ratio of the second half's amplitude to the first half's.

    Returns
    -------
    SustainedOscillation
    """
    x = np.asarray(theta, dtype=float).ravel()
    n = max(int(round(tail * x.size)), 4)
    if x.size < 8:
        raise InputError("theta", f"sustained_oscillation needs at least 8 samples, got {x.size}")
    if not 0 < tail <= 1:
        raise InputError("tail", f"must be in (0, 1], got {tail!r}")
    if not np.all(np.isfinite(x)):
        return SustainedOscillation(math.inf, math.nan, 0, math.nan, math.nan, True)
    w = x[-n:]
    k = np.arange(n, dtype=float)
    w = w - np.polyval(np.polyfit(k, w, 1), k)
    if quantum is not None and quantum > 0:
        thr = counts * quantum
    else:
        thr = rel_threshold * float(np.max(np.abs(x - np.mean(x[-n:]))))
    amp = float(np.ptp(w) / 2)
    up = _swings(w, thr) if thr > 0 else np.zeros(0, dtype=int)
    freq = (up.size - 1) / ((up[-1] - up[0]) * T) if up.size >= 2 else math.nan
    half = np.count_nonzero(up < n // 2)
    need = max(min_swings // 2, 1)
    a1, a2 = np.ptp(w[: n // 2]), np.ptp(w[n // 2:])
    decay = float(a2 / a1) if a1 > 0 else (1.0 if a2 == 0 else math.inf)
    ok = bool(thr > 0 and up.size >= min_swings and half >= need and up.size - half >= need and decay >= min_decay)
    return SustainedOscillation(amp, float(freq), int(up.size), float(thr), decay, ok)
