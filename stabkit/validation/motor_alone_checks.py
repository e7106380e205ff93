""""The motor alone is unstable": which regime a release is in, and whether the run is in it.

Above the exact stability limit K_max the linear loop grows, but friction
stops growth below a threshold amplitude: the Coulomb describing function
``j 4 f_c/(pi A)`` (Diolaiti et al. 2006) with ``f_c`` the mechanism's
Coulomb friction plus the brake's off-state ``residual`` (commanded 0, the
brake still rubs with ``residual``: ``F = max(min(u_b, tau_b), residual)``,
:mod:`stabkit.simulation.simulate`), solved together with the motor's
saturation (:func:`~stabkit.analysis.coulomb_saturation.coulomb_saturation_cycles`,
the brake's ``viscous`` drag added to ``b``). Its unstable cycle is the
threshold: a release below it sticks, one above grows to the stable
saturation-bounded cycle. Each verdict names the regime predicted for its
release and measures it (:func:`~stabkit.simulation.measure.sustained_oscillation`
on the last quarter, then amplitude and frequency).

The stable cycle's amplitude and frequency are predicted by harmonic balance
of the odd harmonics 1, 3, 5, 7
(:func:`~stabkit.analysis.harmonic_balance.coulomb_saturation_balance`,
continued from the first-harmonic solution): a deeply saturated torque's
third and fifth harmonics shift its switching instants, and where the loop's
phase crosses -180 degrees almost tangentially (a small damping lead against
a small delay lag) that moves the frequency, and the amplitude with it as
``1/w^2``. On analyses/voicecoil10k.toml the first harmonic alone is 16 %
small (0.00103 against 0.00123 m measured), the harmonic balance 1 % small.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._checks import as_float, positive, positive_int
from ..analysis.coulomb_saturation import coulomb_saturation_cycles
from ..analysis.harmonic_balance import HARMONICS, coulomb_saturation_balance
from ..analysis.stability import spectral_radius, stability_boundary
from ..simulation.measure import sustained_oscillation
from .cycle_measure import (actuator_terms, MAX_SAMPLES, REL_TOL, _check_models, _sim, measure_oscillation,
                            saturation_margin_reason,
                            saturates_above_one_count)
from .verdict import Verdict, not_applicable, relative_verdict

__all__ = ["motor_alone_verdicts"]


def _stuck_row(name: str, a: float, thr: float, theta: np.ndarray, T: float, q: float | None, why: str) -> Verdict:
    s = sustained_oscillation(theta, T, q)
    return Verdict(f"{name}: released at {a:.4g} rad, below the friction threshold {thr:.4g} rad, it sticks",
                   "no sustained oscillation", f"{'sustained' if s.sustained else 'none'}: amplitude {s.amplitude:.3g} rad, "
                   f"{s.n_swings} swings across +-{s.threshold:.3g} rad", "no sustained oscillation in the last quarter",
                   not s.sustained, "", why)


def _grow_rows(name: str, a: float, c: Any, t: np.ndarray, th: np.ndarray, T: float, q: float | None,
               rel_tol: float, why: str) -> list[Verdict]:
    s = sustained_oscillation(th, T, q)
    o = measure_oscillation(t, th, fraction=0.25)
    head = f"{name}: released at {a:.4g} rad, above the friction threshold, it grows to the saturation cycle"
    return [Verdict(head, "sustained oscillation", f"{'sustained' if s.sustained else 'none'}: amplitude "
                    f"{s.amplitude:.3g} rad, {s.n_swings} swings across +-{s.threshold:.3g} rad",
                    "sustained in the last quarter", s.sustained, "", why),
            relative_verdict(head + ": amplitude", c.amplitude, o.amplitude, rel_tol, "rad",
                             "first harmonic of theta on the last quarter of the run; " + why),
            relative_verdict(head + ": frequency", c.frequency_hz, o.frequency_hz, rel_tol, "Hz",
                             "zero crossings of theta on the last quarter of the run; " + why)]


def _saturation_cycle(device: Any, motor: Any, K: float, B: float, b: float, fc: float, df: Any,
                      q: float | None) -> tuple[Any, str]:
    """The stable cycle's prediction and its method: harmonic balance continued from the DF cycle ``df``,
    the DF itself where it does not converge. Both take an ideal sensor: a cycle of a few counts ``q``
    (the bench's 5) is shaped by the quantizer, whose orbits lock to the samples (the balance with the
    quantizer's harmonics, ``quantum=q``, moves the bench's 0.01725 rad only to 0.01707, against 0.01583 simulated)."""
    hb = coulomb_saturation_balance(device.J, b, device.T, K, B, device.delay, fc, motor.tau_max, df,
                                    HARMONICS, **actuator_terms(device, motor))
    first = f"the first harmonic alone (describing function): {df.amplitude:.4g} rad at {df.frequency_hz:.4g} Hz"
    if hb is None:
        return df, f"amplitude and frequency by {first}; the harmonic balance of harmonics " \
                   f"{', '.join(map(str, HARMONICS))} did not converge"
    counts = "" if q is None else f"; an ideal sensor: the cycle spans {hb.amplitude / q:.3g} counts"
    return hb, (f"amplitude and frequency by harmonic balance of the odd harmonics "
                f"{', '.join(map(str, HARMONICS))} ({first}){counts}")


def motor_alone_verdicts(device: Any, motor: Any, K: float, brake: Any = None, encoder: Any = None, B: float = 0.0, *,
                         below: float = 0.5, above: float = 2.0, periods: int = 60,
                         rel_tol: float = REL_TOL) -> list[Verdict]:
    """The motor alone on a spring wall ``K`` above K_max, released below and above the friction threshold.

    Preconditions (else one not-applicable row with the numbers): a motor;
    the motor saturates above one encoder count (``tau_max > K q``); ``K``
    above the exact stability limit (of ``b`` plus the brake's viscous
    drag). Prediction: the cycles of :func:`coulomb_saturation_cycles` with
    ``f_c = device.coulomb + brake.residual``, the stable one's amplitude and
    frequency refined by harmonic balance of the harmonics 1, 3, 5, 7 (module
    docstring; the row's detail names the method that predicted them). Releases at rest: ``below``
    times the threshold (predicted to stick; only when friction gives a
    threshold of at least one count) and ``max(above x threshold, 0.3 A_s,
    2 q)``, ``A_s`` the stable cycle (predicted to grow onto it). When the
    motor saturates below the friction threshold no cycle exists and every
    release is predicted to stick.

    Parameters
    ----------
    device : Device
        The mechanism (J, b, T, delay, coulomb).
    motor : Motor or None
        The motor (None: not applicable).
    K : float
        Wall stiffness [N m/rad] (a bilateral spring, ``K + B (1 - z^-1)/T``).
    brake : Brake, optional
        Commanded 0: its ``residual`` rubs and its ``viscous`` drag damps.
    encoder : Encoder, optional
        None: ideal sensor.
    B : float
        Wall damping.
    below, above : float
        Releases relative to the threshold amplitude.
    periods : int
        Run length in periods of the predicted stable cycle (longer if growth is slow).
    rel_tol : float
        Relative tolerance of amplitude and frequency.

    Returns
    -------
    list of Verdict
    """
    _check_models(device, motor, encoder)
    K, B = as_float("K", K), as_float("B", B)
    below, above, periods = positive("below", below), positive("above", above), positive_int("periods", periods)
    name = f"the motor alone is unstable on K={K:g}"
    if motor is None:
        return [not_applicable(name, "no [motor]")]
    q = None if encoder is None else encoder.resolution
    why = saturates_above_one_count(motor.tau_max, K, q)
    if why:
        return [not_applicable(name, why)]
    J, T, d = device.J, device.T, device.delay
    b = device.b + (brake.viscous if brake is not None else 0.0)
    fc = device.coulomb + (brake.residual if brake is not None else 0.0)
    K_max = stability_boundary(J, b, T, B=B, delay=d, **actuator_terms(device, motor)).K_max
    if not K > K_max:
        return [not_applicable(name, f"K = {K:.4g} <= K_max = {K_max:.4g} N m/rad (b + viscous = {b:.4g}): the "
                               "linear loop is stable")]
    pre = (f"preconditions: K = {K:.4g} > K_max = {K_max:.4g} N m/rad, tau_max = {motor.tau_max:.4g} N m > K q"
           f"{'' if q is None else f' = {K * q:.4g} N m'}; friction f_c = coulomb + residual = {fc:.4g} N m")
    cycles = coulomb_saturation_cycles(J, b, T, K, B, d, fc, motor.tau_max, **actuator_terms(device, motor))
    thr = next((c for c in cycles if not c.stable), None)
    stable = next((c for c in cycles if c.stable), None)
    rho = spectral_radius(J, b, T, K, B, d)
    if stable is None:
        return _no_cycle(name, device, motor, brake, encoder, K, B, fc, b, pre)
    a_thr = thr.amplitude if thr is not None and thr.amplitude < stable.amplitude else 0.0
    a_hi = max(above * a_thr, 0.3 * stable.amplitude, 2 * (q or 0.0))
    a_lo = below * a_thr
    grow = math.log(max(stable.amplitude / a_hi, 1.0)) / math.log(rho) if rho > 1 else 0.0
    period = 2 * math.pi / stable.omega
    r = _sim(device, motor, encoder, K, B,
             min(max(periods * period, 3 * grow * T + periods * period / 2), MAX_SAMPLES * T), [a_lo, a_hi],
             brake=brake)
    pred, method = _saturation_cycle(device, motor, K, B, b, fc, stable, q)
    how = (f"{pre}; the release above the threshold is at least 2 counts"
           f"{'' if q is None else f' ({a_hi / q:.3g} counts)'}; predicted threshold {a_thr:.4g} rad and stable "
           f"cycle {pred.amplitude:.4g} rad at {pred.frequency_hz:.4g} Hz, {method}; run {r.t[-1]:.3g} s")
    out = []
    if a_thr > 0 and a_lo >= (q or 0.0):
        out.append(_stuck_row(name, a_lo, a_thr, r.member(0)["theta"], T, q, how))
    else:
        out.append(not_applicable(f"{name}: a release below the friction threshold sticks",
                                  f"the threshold {a_thr:.3g} rad x {below:g} is below one count "
                                  f"({q or 0.0:.3g} rad): nothing to tell from the encoder's rest" if a_thr > 0 else
                                  "no friction threshold (f_c = coulomb + residual = 0): every release grows"))
    return out + _grow_rows(name, a_hi, pred, r.t, r.member(1)["theta"], T, q, rel_tol, how)


def _no_cycle(name: str, device: Any, motor: Any, brake: Any, encoder: Any, K: float, B: float, fc: float,
              b: float, pre: str) -> list[Verdict]:
    """The motor saturates below the friction threshold: every release sticks (checked at 2 x that threshold)."""
    J, T, d = device.J, device.T, device.delay
    alone = [c for c in coulomb_saturation_cycles(J, b, T, K, B, d, fc, None, **actuator_terms(device, motor)) if not c.stable]
    if not alone:
        return [not_applicable(name, "harmonic balance gives no cycle at all for this wall")]
    c = alone[0]
    a = 2 * c.amplitude
    undecided = saturation_margin_reason(c.torque_amplitude, motor.tau_max)
    if undecided is not None:
        return [not_applicable(f"{name}: no cycle, a release at {a:.4g} rad (2 x the friction-only threshold) sticks",
                               f"{pre}; {undecided}")]
    q = None if encoder is None else encoder.resolution
    r = _sim(device, motor, encoder, K, B, 60 * 2 * math.pi / c.omega, [a], brake=brake)
    s = sustained_oscillation(r.member(0)["theta"], T, q)
    return [Verdict(f"{name}: no cycle, a release at {a:.4g} rad (2 x the friction-only threshold) sticks",
                    "no sustained oscillation", f"{'sustained' if s.sustained else 'none'}: amplitude {s.amplitude:.3g} "
                    f"rad", "no sustained oscillation in the last quarter", not s.sustained, "",
                    f"{pre}; the friction-only threshold {c.amplitude:.4g} rad needs a torque {c.torque_amplitude:.4g} N m "
                    f"> tau_max = {motor.tau_max:.4g} N m: the motor saturates below it, harmonic balance has no cycle")]
