"""Validation of the describing-function limit-cycle predictions by simulation.

Each check predicts a limit cycle by harmonic balance
(:mod:`stabkit.analysis.limit_cycles`, Gelb & Vander Velde 1968, ch. 1-2),
simulates the sampled-data loop with :func:`stabkit.simulation.simulate`
(continuous plant, ZOH motor, quantizing encoder, Karnopp friction) and
returns :class:`~stabkit.validation.verdict.Verdict` rows, amplitude and
frequency each compared within 15 % (relative):

* :func:`saturation_limit_cycle_verdicts` -- a wall stiffer than the exact
  stability limit K_max (Gil et al. 2004) on a saturating motor: the
  saturation DF gives a *stable* cycle; releases below and above its
  amplitude converge to it.
* :func:`quantization_limit_cycle_verdicts` -- a linearly stable wall
  (``K`` a little below K_max, gain margin below 4/pi) with a rounding
  encoder: the quantizer DF gives stable cycles of about one or two counts
  (Abbott & Okamura 2005; Diolaiti et al. 2006); releases around each stay
  there.
* :func:`coulomb_limit_cycle_verdicts` -- a wall above K_max with Coulomb
  friction of the mechanism: the Coulomb DF ``N = j 4 f_c/(pi A)`` gives an
  *unstable* cycle, the amplitude that separates releases that stick from
  releases that grow (Diolaiti et al. 2006). Its amplitude is measured as a
  threshold on a batch of releases; with a saturating motor the growth ends
  on the stable cycle of Coulomb + saturation, checked as well.

The sampled loops are evaluated on the unit circle. python-control 0.10.2's
``describing_function_response`` applied to the same discrete system
returns the wrong frequency (it takes ``Im e^{jwT} = sin(wT)`` for w); the
saturation and quantization verdicts carry its answer in their detail.

:func:`measure_oscillation` is the pure measurement: period from the upward
zero crossings over the last part of a run, amplitude as the first-harmonic
Fourier coefficient over those whole periods (what a describing function
predicts), plus the peak value.
"""
from __future__ import annotations

import dataclasses
import math
import warnings
from typing import Any, Sequence

import numpy as np

from .._checks import as_float, positive, positive_int
from ..analysis._result import Result
from ..analysis.coulomb_saturation import CombinedCycle, coulomb_saturation_cycles
from ..analysis.describing import quantizer_df
from ..analysis.limit_cycles import predict_limit_cycles, wall_quantization_loop, wall_saturation_loop
from ..analysis.stability import stability_boundary
from ..errors import InputError
from ..models.actuators import Device, Encoder, Motor
from .verdict import Verdict, relative_verdict

__all__ = [
    "Oscillation",
    "measure_oscillation",
    "CombinedCycle",
    "coulomb_saturation_cycles",
    "python_control_discrete_cycles",
    "saturation_limit_cycle_verdicts",
    "quantization_limit_cycle_verdicts",
    "coulomb_limit_cycle_verdicts",
    "REL_TOL",
]

REL_TOL = 0.15
_UNSATURATED = 1e9  # N m: a motor that never saturates in these checks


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


# --------------------------------------------------------------------------- python-control
def python_control_discrete_cycles(system: Any, nonlinearity: Any, amplitudes: Any, omega: Any,
                                   refine: bool = True) -> list[tuple[float, float]]:
    """What ``control.describing_function_response`` returns for a discrete loop.

    Shown beside our predictions: python-control 0.10.2 walks the contour
    ``e^{jwT}`` but reports ``Im e^{jwT} = sin(wT)`` as the frequency (and,
    when refining, evaluates the system at ``z = jw``), so its cycles of a
    sampled loop sit at the wrong frequency. Returns its ``(A, omega)`` list
    (empty if it raised).

    Parameters
    ----------
    system : control.TransferFunction
        Discrete loop (dt = T).
    nonlinearity : control.DescribingFunctionNonlinearity or callable
        As python-control accepts it.
    amplitudes, omega : array_like
        Its amplitude and frequency grids.
    refine : bool
        Its ``refine`` option.
    """
    import control

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            resp = control.describing_function_response(system, nonlinearity, np.asarray(amplitudes, float),
                                                        np.asarray(omega, float), refine=refine)
        return [(float(a), float(w)) for a, w in resp.intersections]
    except Exception:  # noqa: BLE001 - python-control failing is an answer too
        return []


def _pc_quantizer(q: float):
    import control

    class _RoundingQuantizer(control.DescribingFunctionNonlinearity):
        def __call__(self, x):
            return q * math.floor(x / q + 0.5)

        def _isstatic(self):
            return True

        def describing_function(self, A):
            return complex(np.ravel(quantizer_df(A, q))[0]) if A > 0.5 * q else 1e-300

    return _RoundingQuantizer()


def _pc_summary(raw: list[tuple[float, float]], refined: list[tuple[float, float]], omega_ours: float,
                T: float) -> str:
    """One sentence comparing python-control's answers with ours (for the verdict detail)."""

    def fmt(c):
        return "; ".join(f"A={a:.4g}, omega={w:.4g} rad/s" for a, w in c[:4]) if c else "no cycle"

    return (f"python-control 0.10.2 describing_function_response on the same discrete system: "
            f"refine=False -> {fmt(raw)}; refine=True (its default) -> {fmt(refined)}; "
            f"ours omega = {omega_ours:.6g} rad/s, and sin(omega T) = {math.sin(omega_ours * T):.6g} "
            f"is what python-control reports as the frequency")


def _pc_both(system: Any, F: Any, amplitudes: Any, T: float) -> tuple[list, list]:
    w = np.geomspace(1e-2, math.pi / T * 0.999, 1500)
    return (python_control_discrete_cycles(system, F, amplitudes, w, refine=False),
            python_control_discrete_cycles(system, F, amplitudes, w, refine=True))


# --------------------------------------------------------------------------- helpers
def _actuator(device: Any, motor: Any) -> dict[str, float]:
    """The loop terms the simulator integrates beyond the paper's: current loop, fractional delay."""
    return {"current_lag": motor.current_lag if motor is not None else 0.0,
            "fractional_delay": device.fractional_delay}


def _check_models(device: Any, motor: Any = None, encoder: Any = None) -> None:
    if not isinstance(device, Device):
        raise InputError("device", f"expected a Device, got {type(device).__name__}")
    if motor is not None and not isinstance(motor, Motor):
        raise InputError("motor", f"expected a Motor or None, got {type(motor).__name__}")
    if encoder is not None and not isinstance(encoder, Encoder):
        raise InputError("encoder", f"expected an Encoder or None, got {type(encoder).__name__}")


def _sim(device, motor, encoder, K, B, duration, theta0, quantizer="round"):
    from ..models.environment import SpringDamperWall
    from ..models.operator import NoOperator
    from ..simulation import simulate

    return simulate(device, motor, None, encoder, NoOperator(), SpringDamperWall(K, B), None, duration,
                    batch={"theta0": np.asarray(theta0, float)}, quantizer=quantizer, events=False)


def _median(x: Sequence[float]) -> float:
    a = np.asarray(x, float)
    return float(np.median(a)) if a.size and np.all(np.isfinite(a)) else math.nan


def _fmt_list(x: Sequence[float], scale: float = 1.0) -> str:
    return ", ".join(f"{v / scale:.3g}" for v in x)


# --------------------------------------------------------------------------- saturation
def saturation_limit_cycle_verdicts(device: Device, K: float, motor: Motor | None = None, B: float = 0.0, *,
                                    releases: Sequence[float] = (0.7, 1.4), periods: int = 60,
                                    rel_tol: float = REL_TOL) -> list[Verdict]:
    """Stable saturation cycle of a wall above the stability limit.

    Prediction: :func:`~stabkit.analysis.limit_cycles.wall_saturation_loop`
    (saturation DF, Gelb & Vander Velde 1968, on ``L = H(z) G_d(z)``, paper
    sec. 2). Simulation: ideal sensor, no Coulomb friction, released at rest
    at ``releases`` times the predicted position amplitude, ``periods``
    predicted periods; the last third is measured. Verdicts: the commanded
    torque amplitude (the saturation's input, ``tau_h``), the position
    amplitude and the frequency, each the median over the releases, within
    ``rel_tol`` relative.

    Parameters
    ----------
    device : Device
        Must have ``coulomb == 0`` (see :func:`coulomb_limit_cycle_verdicts`).
    K, B : float
        Wall (``K`` above the exact stability limit).
    motor : Motor, optional
        Default: ``Motor(tau_max=0.302)`` (the bench motor).
    releases : sequence of float
        Initial positions as multiples of the predicted amplitude.
    periods : int
        Run length in predicted periods.
    rel_tol : float
        Relative tolerance (default 15 %).

    Returns
    -------
    list of Verdict
    """
    motor = Motor(0.302) if motor is None else motor
    _check_models(device, motor)
    if device.coulomb > 0:
        raise InputError("device", "the saturation check needs coulomb = 0; use coulomb_limit_cycle_verdicts")
    K, B = as_float("K", K), as_float("B", B)
    periods = positive_int("periods", periods)
    J, b, T, d = device.J, device.b, device.T, device.delay
    act = _actuator(device, motor)
    loop = wall_saturation_loop(J, b, T, K, B, d, motor.tau_max, **act)
    pred = [c for c in predict_limit_cycles(loop).cycles if c.stable]
    name = f"saturation limit cycle, K={K:g}, B={B:g}, d={d}, tau_max={motor.tau_max:g}"
    if not pred:
        return [Verdict(name, "no stable cycle", "not simulated", "prediction exists", False, "",
                        "the saturation DF predicts no stable cycle for this wall (K below K_max?)")]
    c = pred[0]
    rel = np.asarray([positive("releases", r) for r in releases], float)
    period = 2 * math.pi / c.omega
    r = _sim(device, motor, None, K, B, periods * period, rel * c.position_amplitude)
    meas_tau, meas_th = [], []
    for i in range(rel.size):
        m = r.member(i)
        start = r.t[-1] - periods * period / 3
        meas_tau.append(measure_oscillation(r.t, m["tau_h"], start=start))
        meas_th.append(measure_oscillation(r.t, m["theta"], start=start))
    import control

    pc = _pc_both(loop.system, control.saturation_nonlinearity(motor.tau_max),
                  np.geomspace(motor.tau_max * 1.01, motor.tau_max * 100, 150), T)
    how = (f"released at rest at {_fmt_list(rel)} x the predicted position amplitude, ideal sensor; "
           f"last {periods // 3} predicted periods")
    f_all = [o.frequency_hz for o in meas_th]
    return [
        relative_verdict(name + ": commanded torque amplitude", c.amplitude, _median([o.amplitude for o in meas_tau]),
                         rel_tol, "N m", f"first harmonic of tau_h, {how}; per release: "
                         f"{_fmt_list([o.amplitude for o in meas_tau])} N m"),
        relative_verdict(name + ": position amplitude", c.position_amplitude,
                         _median([o.amplitude for o in meas_th]), rel_tol, "rad",
                         f"first harmonic of theta, {how}; per release: {_fmt_list([o.amplitude for o in meas_th])} rad"),
        relative_verdict(name + ": frequency", c.frequency_hz, _median(f_all), rel_tol, "Hz",
                         f"zero crossings of theta, {how}; per release: {_fmt_list(f_all)} Hz. "
                         + _pc_summary(*pc, c.omega, T)),
    ]


# --------------------------------------------------------------------------- quantization
def quantization_limit_cycle_verdicts(device: Device, encoder: Encoder, K: float | None = None, B: float = 0.0,
                                      motor: Motor | None = None, *, max_cycles: int = 2,
                                      releases: Sequence[float] = (0.9, 1.0, 1.1), periods: int = 80,
                                      rel_tol: float = REL_TOL) -> list[Verdict]:
    """Stable quantization cycles of a linearly stable wall with a rounding encoder.

    Prediction: the mid-tread quantizer DF (Gelb & Vander Velde 1968,
    sec. 2.3) on the wall loop ``L = H(z) G_d(z)``
    (:func:`~stabkit.analysis.limit_cycles.wall_quantization_loop`, q the
    encoder resolution). With a gain margin ``g = K_max/K`` between 1 and
    4/pi the equation ``N(A) = g`` has solutions on the falling branches of
    N(A): stable cycles of one or more counts, all at the phase crossover of
    L. Simulation: ``quantizer="round"``, no Coulomb friction, for each of
    the ``max_cycles`` smallest stable cycles releases at rest at
    ``releases`` times its amplitude; the last quarter of ``periods``
    predicted periods is measured on theta. Verdicts per cycle: amplitude
    and frequency (medians over the releases).

    Parameters
    ----------
    device : Device
        ``coulomb`` must be 0 (friction sticks a cycle of a few counts).
    encoder : Encoder
        Resolution q.
    K : float, optional
        Wall stiffness; default ``0.94 K_max`` (exact stability limit,
        :func:`~stabkit.analysis.stability.stability_boundary`).
    B : float
        Wall damping.
    motor : Motor, optional
        Default: a motor that does not saturate (the cycle's torque is a few
        counts times K).
    max_cycles : int
        How many predicted stable cycles to check (smallest first).
    releases : sequence of float
        Initial positions as multiples of each cycle's amplitude.
    periods : int
        Run length in predicted periods.
    rel_tol : float
        Relative tolerance.

    Returns
    -------
    list of Verdict
    """
    _check_models(device, motor, encoder)
    if not isinstance(encoder, Encoder):
        raise InputError("encoder", "the quantization check needs an Encoder")
    if device.coulomb > 0:
        raise InputError("device", "the quantization check needs coulomb = 0 (Coulomb friction sticks a "
                         "cycle of a few counts)")
    J, b, T, d = device.J, device.b, device.T, device.delay
    B = as_float("B", B)
    act = _actuator(device, motor)
    if K is None:
        K = 0.94 * stability_boundary(J, b, T, B=B, delay=d, **act).K_max
    K = as_float("K", K)
    max_cycles = positive_int("max_cycles", max_cycles)
    periods = positive_int("periods", periods)
    motor = Motor(_UNSATURATED) if motor is None else motor
    q = encoder.resolution
    loop = wall_quantization_loop(J, b, T, K, B, d, kind="quantizer", **act)
    res = predict_limit_cycles(loop, params={"q": q, "offset": 0.0},
                               amplitudes=np.geomspace(0.5 * q * (1 + 1e-9), 30 * q, 3000))
    stable = [c for c in res.cycles if c.stable][:max_cycles]
    base = f"quantization limit cycle, K={K:g}, B={B:g}, d={d}, q={q:.4g}"
    if not stable:
        return [Verdict(base, "no stable cycle", "not simulated", "prediction exists", False, "",
                        "the quantizer DF predicts no stable cycle (gain margin outside (1, 4/pi)?)")]
    rel = np.asarray([positive("releases", r) for r in releases], float)
    th0 = np.concatenate([rel * c.amplitude for c in stable])
    period = 2 * math.pi / stable[0].omega
    r = _sim(device, motor, encoder, K, B, periods * period, th0, quantizer="round")
    start = r.t[-1] - periods * period / 4
    meas = [measure_oscillation(r.t, r.member(i)["theta"], start=start) for i in range(th0.size)]
    pc = _pc_both(loop.system, _pc_quantizer(q), np.geomspace(0.51 * q, 5 * q, 200), T)
    all_A = ", ".join(f"{c.amplitude / q:.3g}{'s' if c.stable else 'u'}" for c in res.cycles)
    out = []
    for i, c in enumerate(stable):
        mi = meas[i * rel.size:(i + 1) * rel.size]
        amps = [o.amplitude for o in mi]
        fs = [o.frequency_hz for o in mi]
        name = f"{base}: cycle {i + 1} (A = {c.amplitude / q:.3g} q)"
        how = (f"rounding encoder; released at rest at {_fmt_list(rel)} x the predicted amplitude; last "
               f"{periods // 4} predicted periods")
        out.append(relative_verdict(
            name + " amplitude", c.amplitude, _median(amps), rel_tol, "rad",
            f"first harmonic of theta, {how}; per release: {_fmt_list(amps, q)} q "
            f"(predicted cycles, s = stable, u = unstable: {all_A} q)"))
        out.append(relative_verdict(
            name + " frequency", c.frequency_hz, _median(fs), rel_tol, "Hz",
            f"zero crossings of theta, {how}; per release: {_fmt_list(fs)} Hz. " + _pc_summary(*pc, c.omega, T)))
    return out


# --------------------------------------------------------------------------- Coulomb
def coulomb_limit_cycle_verdicts(device: Device, K: float | None = None, coulomb: float | None = None,
                                 motor: Motor | None = None, B: float = 0.0, encoder: Encoder | None = None, *,
                                 span: tuple[float, float] = (0.5, 2.0), n_releases: int = 21,
                                 periods: int = 40, rel_tol: float = REL_TOL) -> list[Verdict]:
    """Coulomb friction on a wall above the stability limit: threshold (unstable) cycle.

    Prediction: :func:`coulomb_saturation_cycles` (the Coulomb DF
    ``j 4 f_c/(pi A)`` with the held wall torque, Diolaiti et al. 2006;
    plus the motor's saturation DF when a motor is given). The smallest
    cycle is unstable: released below its amplitude the device loses
    energy to friction and sticks, above it the negative damping of the
    sampled wall (``b + B < KT/2``, Colgate & Schenkel 1997) wins and the
    oscillation grows.

    Measurement: ``n_releases`` releases at rest at ``geomspace(*span)``
    times the predicted amplitude, ``periods`` predicted periods; a release
    *grew* if the largest |theta - theta_w| over the last predicted period
    exceeds its initial value. The measured threshold is the geometric mean
    of the largest release that decayed and the smallest that grew (nan if
    the classification is not monotone). The frequency is measured over
    the whole run of the release whose final amplitude changed least
    (the one that lingers near the cycle).

    With a motor the growth ends on the stable cycle of Coulomb +
    saturation; releases at 0.8 and 1.25 times its predicted amplitude
    check its amplitude and frequency as in
    :func:`saturation_limit_cycle_verdicts`.

    Parameters
    ----------
    device : Device
    K : float, optional
        Wall stiffness; default ``1.5 K_max``.
    coulomb : float, optional
        Coulomb torque [N m]; default ``device.coulomb`` (must be > 0).
    motor : Motor, optional
        None: a motor that never saturates (threshold only).
    B : float
        Wall damping.
    encoder : Encoder, optional
        None: ideal sensor (rounding encoder otherwise).
    span : (float, float)
        Range of the releases relative to the predicted threshold.
    n_releases : int
        Batch size of the threshold search (resolution ``span`` ratio
        ``^(1/(n-1))``).
    periods : int
        Run length in predicted periods.
    rel_tol : float
        Relative tolerance.

    Returns
    -------
    list of Verdict
    """
    _check_models(device, motor, encoder)
    J, b, T, d = device.J, device.b, device.T, device.delay
    B = as_float("B", B)
    fc = device.coulomb if coulomb is None else positive("coulomb", coulomb)
    if not fc > 0:
        raise InputError("coulomb", "needs Coulomb friction > 0 (device.coulomb or coulomb=)")
    act = _actuator(device, motor)
    if K is None:
        K = 1.5 * stability_boundary(J, b, T, B=B, delay=d, **act).K_max
    K = as_float("K", K)
    n_releases = positive_int("n_releases", n_releases)
    periods = positive_int("periods", periods)
    lo, hi = (positive("span", s) for s in span)
    if not hi > lo:
        raise InputError("span", f"expected (low, high) with high > low, got {span!r}")
    dev = dataclasses.replace(device, coulomb=fc)
    tm = None if motor is None else motor.tau_max
    sim_motor = Motor(_UNSATURATED) if motor is None else motor
    cycles = coulomb_saturation_cycles(J, b, T, K, B, d, fc, tm, **act)
    name = f"Coulomb threshold cycle, K={K:g}, B={B:g}, d={d}, f_c={fc:g}" + (f", tau_max={tm:g}" if tm else "")
    unstable = [c for c in cycles if not c.stable]
    if not unstable:
        return [Verdict(name, "no unstable cycle", "not simulated", "prediction exists", False, "",
                        "harmonic balance gives no threshold cycle (wall below K_max?)")]
    c = unstable[0]
    period = 2 * math.pi / c.omega
    factors = np.geomspace(lo, hi, n_releases)
    r = _sim(dev, sim_motor, encoder, K, B, periods * period, factors * c.amplitude)
    last = r.t >= r.t[-1] - period
    final = np.array([np.max(np.abs(r.member(i)["theta"][last])) for i in range(n_releases)])
    grew = final > factors * c.amplitude
    at_rest = int(np.sum(np.asarray(r.series["omega"])[:, -1] == 0.0))
    how = (f"{n_releases} releases at rest at {lo:g}..{hi:g} x the predicted amplitude "
           f"({'ideal sensor' if encoder is None else 'rounding encoder'}), {periods} predicted periods")
    if grew.all() or not grew.any() or np.any(np.diff(grew.astype(int)) < 0):
        measured = math.nan
        detail = (f"{how}: no single threshold (grew: {''.join('1' if g else '0' for g in grew)})")
    else:
        k = int(np.argmax(grew))
        measured = float(math.sqrt(factors[k - 1] * factors[k]) * c.amplitude)
        detail = (f"{how}: largest release that decayed {factors[k - 1] * c.amplitude:.4g} rad, smallest that grew "
                  f"{factors[k] * c.amplitude:.4g} rad; threshold = their geometric mean; {at_rest} of "
                  f"{int(np.sum(~grew))} decayed releases ended stuck at rest")
    ratio = np.abs(np.log(final / (factors * c.amplitude)))
    j = int(np.argmin(ratio))
    osc = measure_oscillation(r.t, r.member(j)["theta"], start=0.0)
    out = [
        relative_verdict(name + ": amplitude (growth threshold)", c.amplitude, measured, rel_tol, "rad", detail),
        relative_verdict(name + ": frequency", c.frequency_hz, osc.frequency_hz, rel_tol, "Hz",
                         f"zero crossings of theta of the release at {factors[j]:.3g} x (amplitude changed by "
                         f"{100 * (math.exp(ratio[j]) - 1):.2g} % over the run), {osc.n_periods} periods"),
    ]
    stable = [s for s in cycles if s.stable]
    if motor is not None and stable:
        s = stable[0]
        speriod = 2 * math.pi / s.omega
        rel = np.array([0.8, 1.25])
        r2 = _sim(dev, motor, encoder, K, B, 1.5 * periods * speriod, rel * s.amplitude)
        start = r2.t[-1] - periods * speriod / 2
        m = [measure_oscillation(r2.t, r2.member(i)["theta"], start=start) for i in range(rel.size)]
        sname = f"Coulomb + saturation stable cycle, K={K:g}, f_c={fc:g}, tau_max={tm:g}"
        shw = (f"released at rest at 0.8, 1.25 x the predicted amplitude, last {periods // 2} of "
               f"{int(1.5 * periods)} predicted periods")
        out += [
            relative_verdict(sname + ": position amplitude", s.amplitude, _median([o.amplitude for o in m]), rel_tol,
                             "rad", f"first harmonic of theta, {shw}; per release "
                             f"{_fmt_list([o.amplitude for o in m])} rad"),
            relative_verdict(sname + ": frequency", s.frequency_hz, _median([o.frequency_hz for o in m]), rel_tol,
                             "Hz", f"zero crossings of theta, {shw}; per release "
                             f"{_fmt_list([o.frequency_hz for o in m])} Hz"),
        ]
    return out
