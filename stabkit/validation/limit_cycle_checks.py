"""Validation of the describing-function limit-cycle predictions by simulation.

Each check predicts a limit cycle by harmonic balance
(:mod:`stabkit.analysis.limit_cycles`, Gelb & Vander Velde 1968, ch. 1-2),
simulates the sampled-data loop with :func:`stabkit.simulation.simulate`
(continuous plant, ZOH motor, quantizing encoder, Karnopp friction) and
returns :class:`~stabkit.validation.verdict.Verdict` rows, amplitude and
frequency each compared within 15 % (relative). Each states its
preconditions in its detail, and is not applicable, with the numbers, when
they fail:

* :func:`saturation_limit_cycle_verdicts` -- a wall stiffer than the exact
  stability limit K_max (Gil et al. 2004) on a saturating motor: the
  saturation DF gives a *stable* cycle; releases below and above its
  amplitude converge to it. The predicted amplitudes and frequency are the
  harmonic balance of the odd harmonics 1..7 continued from the DF's cycle
  (:func:`~stabkit.analysis.harmonic_balance.saturation_balance`; the DF
  alone, quoted in the details, is 6-7 % small on the bench and the voice
  coil); the releases stay at multiples of the DF's amplitude.
* :func:`quantization_limit_cycle_verdicts`
  (:mod:`stabkit.validation.quantization_checks`) -- a linearly stable wall
  with a rounding encoder: stable cycles of one or two counts, reached from
  releases away from them (Abbott & Okamura 2005; Diolaiti et al. 2006).
* :func:`coulomb_limit_cycle_verdicts` -- a wall above K_max with Coulomb
  friction of the mechanism: the Coulomb DF ``N = j 4 f_c/(pi A)`` gives an
  *unstable* cycle, the amplitude that separates releases that stick from
  releases that grow (Diolaiti et al. 2006). Its amplitude is measured as a
  threshold on a batch of releases; with a saturating motor the growth ends
  on the stable cycle of Coulomb + saturation, checked as well. When the
  motor saturates below the friction threshold no cycle exists: every
  release is predicted to stick, and that is checked instead.
* :func:`motor_alone_verdicts` (:mod:`stabkit.validation.motor_alone_checks`)
  -- the motor alone on a wall above K_max, with the friction threshold.

The measurement :func:`measure_oscillation` is in
:mod:`stabkit.validation.cycle_measure`; python-control's (wrong) discrete
answer, quoted in the details, in :mod:`stabkit.validation.python_control_df`.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from .._checks import as_float, positive, positive_int
from ..analysis.coulomb_saturation import CombinedCycle, coulomb_saturation_cycles
from ..analysis.harmonic_balance import HARMONICS, coulomb_saturation_balance, saturation_balance
from ..analysis.limit_cycles import predict_limit_cycles, wall_saturation_loop
from ..analysis.stability import stability_boundary
from ..errors import InputError
from ..models.actuators import Device, Encoder, Motor
from ..simulation.measure import sustained_oscillation
from .cycle_measure import (actuator_terms, REL_TOL, _UNSATURATED, Oscillation, _check_models, _fmt_list, _sim, _worst,
                            saturation_margin_reason,
                            measure_oscillation)
from .motor_alone_checks import motor_alone_verdicts
from .python_control_df import _pc_both, _pc_summary, python_control_discrete_cycles
from .quantization_checks import quantization_limit_cycle_verdicts
from .verdict import Verdict, not_applicable, relative_verdict

__all__ = [
    "Oscillation",
    "measure_oscillation",
    "CombinedCycle",
    "coulomb_saturation_cycles",
    "python_control_discrete_cycles",
    "saturation_limit_cycle_verdicts",
    "quantization_limit_cycle_verdicts",
    "coulomb_limit_cycle_verdicts",
    "motor_alone_verdicts",
    "REL_TOL",
]


# --------------------------------------------------------------------------- saturation
def saturation_limit_cycle_verdicts(device: Device, K: float, motor: Motor | None = None, B: float = 0.0, *,
                                    releases: Sequence[float] = (0.3, 3.0), periods: int = 60,
                                    rel_tol: float = REL_TOL) -> list[Verdict]:
    """Stable saturation cycle of a wall above the stability limit.

    Prediction: :func:`~stabkit.analysis.limit_cycles.wall_saturation_loop`
    (saturation DF, Gelb & Vander Velde 1968, on ``L = H(z) G_d(z)``, paper
    sec. 2), refined by :func:`~stabkit.analysis.harmonic_balance.saturation_balance`
    (the DF where the balance does not converge). Simulation: ideal sensor, no Coulomb friction, released at rest
    at ``releases`` times the describing function's position amplitude (below: it must
    grow onto the cycle, above: decay onto it), ``periods`` predicted
    periods; the last third of the run is measured. Verdicts: the commanded
    torque amplitude (the saturation's input, ``tau_h``), the position
    amplitude and the frequency, each the release farthest from the
    prediction, within ``rel_tol`` relative. Preconditions (else one
    not-applicable row with the numbers): no Coulomb friction, a stable
    cycle predicted (``K`` above K_max).

    Parameters
    ----------
    device : Device
        Without Coulomb friction (see :func:`coulomb_limit_cycle_verdicts`).
    K, B : float
        Wall (``K`` above the exact stability limit).
    motor : Motor, optional
        Default: ``Motor(tau_max=0.302)`` (the bench motor).
    releases : sequence of float
        Initial positions as multiples of the describing function's amplitude.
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
    K, B = as_float("K", K), as_float("B", B)
    periods = positive_int("periods", periods)
    J, b, T, d = device.J, device.b, device.T, device.delay
    name = f"saturation limit cycle, K={K:g}, B={B:g}, d={d}, tau_max={motor.tau_max:g}"
    if device.coulomb > 0:
        return [not_applicable(name, f"the device has Coulomb friction f_c = {device.coulomb:g} N m: the Coulomb "
                               "+ saturation check applies instead")]
    act = actuator_terms(device, motor)
    loop = wall_saturation_loop(J, b, T, K, B, d, motor.tau_max, **act)
    pred = [c for c in predict_limit_cycles(loop).cycles if c.stable]
    if not pred:
        K_max = stability_boundary(J, b, T, B=B, delay=d, **actuator_terms(device, motor)).K_max
        return [not_applicable(name, f"no limit cycle is predicted: the saturation DF has none for K = {K:.4g} "
                               f"(K_max = {K_max:.4g} N m/rad; a stable cycle needs K > K_max)")]
    c = pred[0]
    rel = np.asarray([positive("releases", r) for r in releases], float)
    period = 2 * math.pi / c.omega
    r = _sim(device, motor, None, K, B, periods * period, rel * c.position_amplitude)
    meas_tau, meas_th = [], []
    for i in range(rel.size):
        m = r.member(i)
        meas_tau.append(measure_oscillation(r.t, m["tau_h"], fraction=1 / 3))
        meas_th.append(measure_oscillation(r.t, m["theta"], fraction=1 / 3))
    import control

    pc = _pc_both(loop.system, control.saturation_nonlinearity(motor.tau_max),
                  np.geomspace(motor.tau_max * 1.01, motor.tau_max * 100, 150), T)
    how = (f"preconditions: no Coulomb friction, a stable cycle is predicted (K above K_max), no release on it: "
           f"released at rest at {_fmt_list(rel)} x the describing function's position amplitude, ideal sensor; last third "
           f"of {r.t[-1]:.3g} s")
    f_all = [o.frequency_hz for o in meas_th]
    # the predictions: harmonic balance of the odd harmonics continued from the DF's cycle (the DF's 3rd and
    # 5th harmonics of a deeply saturated torque shift its switching: 6-7 % small on the bench and the voice coil)
    hb = saturation_balance(loop, c, HARMONICS)
    first = (f"the first harmonic alone (describing function): {c.amplitude:.4g} N m, {c.position_amplitude:.4g} rad, "
             f"{c.frequency_hz:.4g} Hz")
    if hb is None:
        p_tau, p_th, p_f, method = c.amplitude, c.position_amplitude, c.frequency_hz, (
            f"predicted by {first}; the harmonic balance of harmonics {', '.join(map(str, HARMONICS))} did not converge")
    else:
        p_tau, p_th, p_f, method = hb.input_amplitude, hb.amplitude, hb.frequency_hz, (
            f"predicted by harmonic balance of the odd harmonics {', '.join(map(str, HARMONICS))} ({first})")
    return [
        relative_verdict(name + ": commanded torque amplitude", p_tau, _worst([o.amplitude for o in meas_tau], p_tau),
                         rel_tol, "N m", f"first harmonic of tau_h, {how}; per release: "
                         f"{_fmt_list([o.amplitude for o in meas_tau])} N m; {method}"),
        relative_verdict(name + ": position amplitude", p_th,
                         _worst([o.amplitude for o in meas_th], p_th), rel_tol, "rad",
                         f"first harmonic of theta, {how}; per release: {_fmt_list([o.amplitude for o in meas_th])} rad"
                         f"; {method}"),
        relative_verdict(name + ": frequency", p_f, _worst(f_all, p_f), rel_tol, "Hz",
                         f"zero crossings of theta, {how}; per release: {_fmt_list(f_all)} Hz; {method}. "
                         + _pc_summary(*pc, c.omega, T)),
    ]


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
    times the predicted amplitude (below the stable cycle next above the
    threshold, where one is predicted: a release above it shrinks to it),
    ``periods`` predicted periods; a release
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
    act = actuator_terms(device, motor)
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
    name = f"Coulomb threshold cycle, K={K:g}, B={B:g}, d={d}, f_c={fc:g}" + (f", tau_max={tm:g}" if tm else "")
    if not fc > 0:
        return [not_applicable(name, "no Coulomb friction (f_c = 0): there is no threshold to find")]
    cycles = coulomb_saturation_cycles(J, b, T, K, B, d, fc, tm, **act)
    unstable = [c for c in cycles if not c.stable]
    if not unstable:
        return _no_threshold(name, dev, sim_motor, encoder, K, B, fc, tm, periods)
    c = unstable[0]
    period = 2 * math.pi / c.omega
    # a release above the stable cycle next above the threshold shrinks to it: it grew from the threshold but
    # not from where it started, so the releases stay below that cycle (still above the threshold)
    above = [s.amplitude for s in cycles if s.stable and s.amplitude > c.amplitude]
    if above and hi * c.amplitude >= min(above):
        hi = max(0.95 * min(above) / c.amplitude, math.sqrt(min(above) / c.amplitude))
        lo = min(lo, 0.5 * hi)
    factors = np.geomspace(lo, hi, n_releases)
    r = _sim(dev, sim_motor, encoder, K, B, periods * period, factors * c.amplitude)
    last = r.t >= r.t[-1] - period
    final = np.array([np.max(np.abs(r.member(i)["theta"][last])) for i in range(n_releases)])
    grew = final > factors * c.amplitude
    at_rest = int(np.sum(np.asarray(r.series["omega"])[:, -1] == 0.0))
    how = (f"preconditions: Coulomb friction, a threshold cycle is predicted (K above K_max, the motor not saturated "
           f"below it); {n_releases} releases at rest at {lo:g}..{hi:g} x the predicted amplitude "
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
        # from inside its basin on both sides: between the threshold and the cycle (grows onto it), and above
        rel = np.array([math.sqrt(c.amplitude / s.amplitude), 3.0])
        r2 = _sim(dev, motor, encoder, K, B, 1.5 * periods * speriod, rel * s.amplitude)
        m = [measure_oscillation(r2.t, r2.member(i)["theta"], fraction=1 / 3) for i in range(rel.size)]
        sname = f"Coulomb + saturation stable cycle, K={K:g}, f_c={fc:g}, tau_max={tm:g}"
        shw = (f"preconditions: a stable cycle is predicted above the threshold, no release on it: released at rest "
               f"at {_fmt_list(rel)} x the describing function's amplitude (the first between the threshold and the cycle), "
               f"last third of {int(1.5 * periods)} predicted periods")
        # the stable cycle's numbers by harmonic balance of the odd harmonics (as the motor-alone rows)
        hb = coulomb_saturation_balance(J, b, T, K, B, d, fc, tm, s, HARMONICS, **act)
        first = f"the first harmonic alone (describing function): {s.amplitude:.4g} rad, {s.frequency_hz:.4g} Hz"
        p_a, p_f, method = ((s.amplitude, s.frequency_hz, f"predicted by {first}; the harmonic balance did not converge")
                            if hb is None else (hb.amplitude, hb.frequency_hz, "predicted by harmonic balance of the "
                                                f"odd harmonics {', '.join(map(str, HARMONICS))} ({first})"))
        out += [
            relative_verdict(sname + ": position amplitude", p_a, _worst([o.amplitude for o in m], p_a),
                             rel_tol, "rad", f"first harmonic of theta, {shw}; per release "
                             f"{_fmt_list([o.amplitude for o in m])} rad; {method}"),
            relative_verdict(sname + ": frequency", p_f, _worst([o.frequency_hz for o in m], p_f),
                             rel_tol, "Hz", f"zero crossings of theta, {shw}; per release "
                             f"{_fmt_list([o.frequency_hz for o in m])} Hz; {method}"),
        ]
    return out


def _no_threshold(name: str, dev: Device, motor: Motor, encoder: Encoder | None, K: float, B: float, fc: float,
                  tm: float | None, periods: int) -> list[Verdict]:
    """No threshold cycle: not applicable below K_max; above it the motor saturates below the friction threshold,
    so every release is predicted to stick (checked at 2 x the friction-only threshold)."""
    J, b, T, d = dev.J, dev.b, dev.T, dev.delay
    alone = [c for c in coulomb_saturation_cycles(J, b, T, K, B, d, fc, None, **actuator_terms(dev, motor)) if not c.stable]
    if tm is None or not alone:
        K_max = stability_boundary(J, b, T, B=B, delay=d, **actuator_terms(dev, motor)).K_max
        return [not_applicable(name, f"no threshold cycle is predicted: K = {K:.4g} <= K_max = {K_max:.4g} N m/rad, "
                               "the linear loop is stable and every release sticks")]
    c = alone[0]
    a = 2 * c.amplitude
    undecided = saturation_margin_reason(c.torque_amplitude, tm)
    if undecided is not None:
        return [not_applicable(f"{name}: no cycle, a release at 2 x the friction-only threshold sticks", undecided)]
    r = _sim(dev, motor, encoder, K, B, 4 * periods * 2 * math.pi / c.omega, [a])
    s = sustained_oscillation(r.member(0)["theta"], T, None if encoder is None else encoder.resolution)
    return [Verdict(f"{name}: no cycle, a release at 2 x the friction-only threshold sticks", "no sustained oscillation",
                    f"{'sustained' if s.sustained else 'none'}: amplitude {s.amplitude:.3g} rad, {s.n_swings} swings "
                    f"across +-{s.threshold:.3g} rad", "no sustained oscillation in the last quarter", not s.sustained,
                    "", f"preconditions: Coulomb friction, K above K_max; the friction-only threshold "
                    f"{c.amplitude:.4g} rad needs a commanded torque {c.torque_amplitude:.4g} N m > tau_max = {tm:.4g} N m: "
                    f"the motor saturates below it and harmonic balance has no cycle; released at rest at {a:.4g} rad, "
                    f"{4 * periods} periods of the friction-only cycle")]
