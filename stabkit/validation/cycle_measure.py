"""Measurements and shared pieces of the limit-cycle verdicts.

:func:`measure_oscillation` is the pure measurement: period from the upward
zero crossings over the last part of a run, amplitude as the first-harmonic
Fourier coefficient over those whole periods (what a describing function
predicts), plus the peak value. The helpers below run the free release on a
spring-damper wall that every limit-cycle check simulates and state a shared
precondition (:func:`saturates_above_one_count`).
The checks are in :mod:`stabkit.validation.limit_cycle_checks`,
:mod:`stabkit.validation.quantization_checks` and
:mod:`stabkit.validation.motor_alone_checks`.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

from .._checks import as_float, positive, positive_int
from ..analysis._result import Result
from ..errors import InputError
from ..models.actuators import Device, Encoder, Motor

__all__ = ["Oscillation", "measure_oscillation", "saturates_above_one_count", "REL_TOL"]

REL_TOL = 0.15
_UNSATURATED = 1e9  # N m: a motor that never saturates in these checks
#: Longest run of a check that sizes its run from a decay or growth rate [samples]: a loop
#: barely (un)stable would otherwise ask for hours; a release that has not arrived by then disagrees.
MAX_SAMPLES = 100_000


# --------------------------------------------------------------------------- measurement
@dataclasses.dataclass(frozen=True)
class Oscillation(Result):
    """Steady oscillation measured on a sampled series.

    Attributes
    ----------
    frequency_hz, omega : float
        Mean frequency over whole periods [Hz], [rad/s] (nan if fewer than
        ``min_periods`` periods were found).
    amplitude : float
        First-harmonic amplitude ``2 |sum (y - mean) e^{-j w t}| / n`` over the
        whole periods (the describing function's A).
    peak : float
        Half the peak-to-peak of y over the same window.
    mean : float
        Mean of y over the window.
    n_periods : int
        Whole periods used.
    period_spread : float
        Relative standard deviation of the individual periods (0 for an
        exactly periodic signal; large for an irregular one).
    t_start, t_end : float
        The window [s].
    """

    frequency_hz: float
    omega: float
    amplitude: float
    peak: float
    mean: float
    n_periods: int
    period_spread: float
    t_start: float
    t_end: float

    _units = {"frequency_hz": "Hz", "omega": "rad/s", "t_start": "s", "t_end": "s"}


def measure_oscillation(t: Any, y: Any, *, start: float | None = None, fraction: float = 0.5,
                        min_periods: int = 2) -> Oscillation:
    """Frequency and first-harmonic amplitude of the steady part of a series.

    The window is ``t >= start`` (default: the last ``fraction`` of the
    run). Upward crossings of the window's mean are located by linear
    interpolation; the frequency is (number of whole periods) / (time from
    the first to the last crossing), and the amplitude the magnitude of the
    Fourier coefficient at that frequency over those whole periods,
    ``A = 2 |sum_k (y_k - ybar) e^{-j w t_k}| / n``.

    Parameters
    ----------
    t, y : array_like
        Sample times [s] (increasing) and values, same length.
    start : float, optional
        Start of the window [s].
    fraction : float
        Fraction of the run used when ``start`` is None (0 < fraction <= 1).
    min_periods : int
        Fewer whole periods give nan frequency and amplitude.

    Returns
    -------
    Oscillation
    """
    try:
        t = np.asarray(t, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("y", "expected arrays of numbers") from None
    if t.size != y.size:
        raise InputError("y", f"expected as many values as times, got {y.size} and {t.size}")
    if t.size < 4 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("t", "expected at least 4 increasing finite sample times")
    min_periods = positive_int("min_periods", min_periods)
    if start is None:
        fr = positive("fraction", fraction)
        if fr > 1:
            raise InputError("fraction", f"must be <= 1, got {fr:g}")
        start = t[-1] - fr * (t[-1] - t[0])
    start = as_float("start", start)
    m = t >= start
    tw, yw = t[m], y[m]
    nan = Oscillation(math.nan, math.nan, math.nan, math.nan, math.nan, 0, math.nan,
                      float(tw[0]) if tw.size else math.nan, float(t[-1]))
    if tw.size < 4 or not np.all(np.isfinite(yw)):
        return nan
    ybar = float(np.mean(yw))
    x = yw - ybar
    k = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    if k.size < min_periods + 1:
        return dataclasses.replace(nan, peak=float(np.ptp(yw) / 2), mean=ybar)
    tc = tw[k] - x[k] * (tw[k + 1] - tw[k]) / (x[k + 1] - x[k])
    periods = np.diff(tc)
    n = periods.size
    P = (tc[-1] - tc[0]) / n
    w = 2 * math.pi / P
    sel = (tw >= tc[0]) & (tw < tc[-1])
    ts, ys = tw[sel], yw[sel]
    ym = float(np.mean(ys))
    amp = 2.0 * abs(np.sum((ys - ym) * np.exp(-1j * w * ts))) / ts.size
    return Oscillation(
        frequency_hz=float(1 / P), omega=float(w), amplitude=float(amp), peak=float(np.ptp(ys) / 2),
        mean=ym, n_periods=int(n), period_spread=float(np.std(periods) / P),
        t_start=float(tc[0]), t_end=float(tc[-1]),
    )


# --------------------------------------------------------------------------- helpers
def _check_models(device: Any, motor: Any = None, encoder: Any = None) -> None:
    if not isinstance(device, Device):
        raise InputError("device", f"expected a Device, got {type(device).__name__}")
    if motor is not None and not isinstance(motor, Motor):
        raise InputError("motor", f"expected a Motor or None, got {type(motor).__name__}")
    if encoder is not None and not isinstance(encoder, Encoder):
        raise InputError("encoder", f"expected an Encoder or None, got {type(encoder).__name__}")


def _sim(device, motor, encoder, K, B, duration, theta0, quantizer="round", brake=None):
    from ..models.environment import SpringDamperWall
    from ..models.operator import NoOperator
    from ..simulation import simulate

    return simulate(device, motor, brake, encoder, NoOperator(), SpringDamperWall(K, B), None, duration,
                    batch={"theta0": np.asarray(theta0, float)}, quantizer=quantizer, events=False)


def _worst(x: Sequence[float], predicted: float) -> float:
    """The measurement farthest from the prediction (every release must agree; nan counts as farthest)."""
    vals = [v if math.isfinite(v) else math.inf for v in x]
    return max(vals, key=lambda v: abs(v - predicted)) if vals else math.nan


def _fmt_list(x: Sequence[float], scale: float = 1.0) -> str:
    return ", ".join(f"{v / scale:.3g}" for v in x)


def saturates_above_one_count(tau_max: float | None, K: float, quantum: float | None) -> str:
    """Empty if the motor saturates above one encoder count (``tau_max > K q``), else the reason it does not.

    Below it a saturation cycle would sit inside the encoder's one-count
    chatter, which no verdict can tell apart.

    Parameters
    ----------
    tau_max : float or None
        Motor torque limit [N m] (None: unlimited).
    K : float
        Wall stiffness [N m/rad].
    quantum : float or None
        Encoder resolution [rad] (None: ideal sensor).

    Returns
    -------
    str
        ``""`` when the precondition holds, else e.g. ``"tau_max = 0.1 N m < K q = 0.3 N m: the motor
        saturates within one count"``.
    """
    if tau_max is None or quantum is None or tau_max > K * quantum:
        return ""
    return (f"tau_max = {tau_max:.4g} N m <= K q = {K:.4g} x {quantum:.4g} = {K * quantum:.4g} N m: "
            f"the motor saturates within one count")


def actuator_terms(device: Any, motor: Any) -> dict[str, float]:
    """The loop terms the simulator integrates beyond the paper's: the motor's current
    loop and the delay below one sample, as keyword arguments of the analyses."""
    return {"current_lag": motor.current_lag if motor is not None else 0.0,
            "fractional_delay": device.fractional_delay}


def saturation_margin_reason(threshold_torque: float, tau_max: float, rel_tol: float = REL_TOL) -> str | None:
    """Why "the motor saturates below the friction threshold, no cycle" cannot be judged, or None if it can.

    Harmonic balance predicts the Coulomb threshold's amplitude to about ``rel_tol`` (the tolerance
    of the amplitude verdicts); where the torque that threshold needs exceeds ``tau_max`` by less,
    the motor may still reach it unsaturated and a cycle at the knee ``tau_max / K`` may live
    (analyses/throttle5k_untuned.toml: 21.7 N needed against 20 N, a sustained 0.36 mm
    cycle; with tau_max = 18 N, 21 % below, the release sticks as predicted).

    Parameters
    ----------
    threshold_torque : float
        The commanded torque amplitude of the friction-only threshold cycle [N m].
    tau_max : float
        The motor's limit [N m].
    rel_tol : float
        The harmonic balance's accuracy.

    Returns
    -------
    str or None
        The not-applicable reason, with the numbers.
    """
    if threshold_torque > (1.0 + rel_tol) * tau_max:
        return None
    return (f"the friction-only threshold needs {threshold_torque:.4g} N m, within {100 * rel_tol:g} % of tau_max = "
            f"{tau_max:.4g} N m (harmonic balance's accuracy): whether the motor saturates below it is not decided")

