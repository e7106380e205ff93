"""Quantization limit cycles of a linearly stable wall, reached from releases away from them.

First approximation: the mid-tread quantizer describing function (Gelb &
Vander Velde 1968, sec. 2.3) on the wall loop ``L = H(z) G_d(z)`` predicts,
for a gain margin ``g = K_max/K`` between 1 and 4/pi, alternating unstable
and stable cycles of about one, two... counts (Abbott & Okamura 2005;
Diolaiti et al. 2006), at the loop's phase crossover. It places the releases
(away from its orbits, in each predicted basin) and predicts the frequency.
It misses cycles: the sampled loop has exact periodic orbits at nearly every
amplitude from about half a count up, each Lyapunov stable
(:mod:`stabkit.analysis.quantizer_orbits`), so a release can stop on a 3-4
count cycle the describing function does not have. The amplitude and the
existence of a cycle are therefore predicted exactly, per release, by the
periodic-orbit search of the sampled loop
(:func:`~stabkit.analysis.quantizer_orbits.release_orbit`: the sampled map
iterated from the release, its periodic reading solved and checked for
consistency; Tsypkin 1984), within its stated bounds. The check measures
where each release ends, on the last quarter of the run, without the
prediction: a wrong prediction disagrees.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .._checks import as_float, positive, positive_int
from ..analysis.limit_cycles import predict_limit_cycles, wall_quantization_loop
from ..analysis.quantizer_orbits import QuantizerOrbit, release_orbit, sampled_wall
from ..analysis.stability import spectral_radius, stability_boundary
from ..errors import InputError
from ..models.actuators import Device, Encoder, Motor
from ..models.plant import LinearPlant
from ..simulation.measure import sustained_oscillation
from .cycle_measure import (actuator_terms, MAX_SAMPLES, REL_TOL, _UNSATURATED, _check_models, _fmt_list, _sim, _worst,
                            measure_oscillation)
from .python_control_df import _pc_both, _pc_quantizer, _pc_summary
from .verdict import Verdict, not_applicable, relative_verdict

__all__ = ["quantization_limit_cycle_verdicts", "attractor"]


def attractor(a: float, cycles: Sequence[Any]) -> Any:
    """The predicted cycle a release at rest at amplitude ``a`` ends on (None: at rest).

    The cycles alternate, unstable ones bounding the basins of the stable
    ones (Loeb criterion): the answer is the stable cycle reached from ``a``
    without crossing an unstable one; None below the smallest unstable cycle.

    Parameters
    ----------
    a : float
        Release amplitude [rad].
    cycles : sequence of LimitCycle
        The predicted cycles (any order), each with ``amplitude`` and ``stable``.

    Returns
    -------
    LimitCycle or None
    """
    cs = sorted(cycles, key=lambda c: c.amplitude)
    below = [c for c in cs if c.amplitude <= a]
    above = [c for c in cs if c.amplitude > a]
    if below and below[-1].stable:
        return below[-1]
    if above and above[0].stable:
        return above[0]
    return None


def _releases(stable: Sequence[Any], cycles: Sequence[Any], q: float, far: tuple[float, float],
              min_counts: float) -> list[float]:
    """Release amplitudes: far below the smallest stable cycle, inside each basin on both sides, far above."""
    amps = sorted(c.amplitude for c in cycles)
    out = [far[0] * stable[0].amplitude]
    top = max(c.amplitude for c in cycles if c.stable)
    for c in stable:
        lo = max([x for x in amps if x < c.amplitude] or [0.5 * q])
        hi = min([x for x in amps if x > c.amplitude] or [math.inf])
        out.append(math.sqrt(lo * c.amplitude))
        if math.isfinite(hi):
            out.append(math.sqrt(c.amplitude * hi))
    out.append(max(far[1] * top, top + min_counts * q))
    return sorted(set(out))


def _exact_text(o: QuantizerOrbit, q: float) -> str:
    return (f"{o.amplitude / q:.3g} q (period {o.period_samples} samples, {o.n_oscillations} swings, "
            f"{o.margin / q:.2g} q from a count edge{', symmetric' if o.symmetric else ''})")


def _cycle_rows(name: str, c: Any, rel: list[float], meas: list[Any], exact: list[QuantizerOrbit], q: float,
                rel_tol: float, how: str, pc: str) -> list[Verdict]:
    """Amplitude (exact orbit per release) and frequency (describing function) of releases that end on a cycle.

    The worst release counts: the amplitude row shows the release farthest
    (relatively) from its own exact orbit, the frequency row the one farthest
    from the describing function's frequency.
    """
    amps = [o.amplitude for o in meas]
    fs = [o.frequency_hz for o in meas]
    err = [abs(m - e.amplitude) / e.amplitude if math.isfinite(m) else math.inf for m, e in zip(amps, exact)]
    w = int(np.argmax(err))
    rels = ", ".join(f"{a / q:.3g} q" for a in rel)
    detail = (f"preconditions: a limit cycle is predicted, no release on it (released at rest at {rels}, "
              f"{', '.join(f'{abs(a - c.amplitude) / q:.2g}' for a in rel)} counts from it); {how}")
    exact_txt = ("exact orbit of the sampled loop per release (quantizer_orbits.release_orbit): "
                 + "; ".join(_exact_text(e, q) for e in exact)
                 + f"; the describing function's cycle (first approximation) is {c.amplitude / q:.3g} q")
    return [relative_verdict(f"{name} amplitude", exact[w].amplitude, amps[w], rel_tol, "rad",
                             f"first harmonic of theta against the exact orbit, worst release; per release "
                             f"{_fmt_list(amps, q)} q measured; " + exact_txt + "; " + detail),
            relative_verdict(f"{name} frequency", c.frequency_hz, _worst(fs, c.frequency_hz), rel_tol, "Hz",
                             f"zero crossings of theta, farthest release; per release {_fmt_list(fs)} Hz; "
                             + detail + ". " + pc)]


def _rest_row(base: str, a: float, u: float, theta: np.ndarray, T: float, q: float) -> Verdict:
    s = sustained_oscillation(theta, T, q, counts=0.5)
    return Verdict(f"{base}: released at {a / q:.3g} q, stays at rest", "at rest",
                   f"{s.n_swings} swings of +-0.5 q, amplitude {s.amplitude / q:.3g} q",
                   "no swing across +-0.5 count in the last quarter", not s.sustained, "",
                   "preconditions: a limit cycle is predicted; the exact orbit search of the sampled loop "
                   "(quantizer_orbits.release_orbit) reaches the rest orbit (count 0) from this release; the "
                   f"describing function's smallest unstable cycle is {u / q:.3g} q; measured on the last quarter "
                   "of the run (sustained_oscillation, 0.5-count band)")


def _exact_rows(base: str, rel: Sequence[float], exact: Sequence[Any], ends: Sequence[Any], r: Any, q: float,
                rel_tol: float, how: str, pc: Any, T: float, n: int, u: float) -> list[Verdict]:
    """Rows per release from its exact orbit: at rest, on a cycle (grouped by the DF cycle of its basin), or none found."""
    out: list[Verdict] = []
    groups: dict[int, tuple[Any, list[int]]] = {}
    for i, (a, e) in enumerate(zip(rel, exact)):
        if e is None:
            out.append(not_applicable(f"{base}: released at {a / q:.3g} q", (
                f"the sampled loop's reading does not repeat within the search bounds ({n} samples, the last "
                f"quarter holding at least 4 periods up to {n // 16} samples), so no exact orbit is predicted")))
        elif e.amplitude == 0.0:
            out.append(_rest_row(base, a, u, r.member(i)["theta"], T, q))
        elif ends[i] is None:
            m = measure_oscillation(r.t, r.member(i)["theta"], fraction=0.25)
            out.append(relative_verdict(f"{base}: released at {a / q:.3g} q, exact cycle amplitude", e.amplitude,
                                        m.amplitude, rel_tol, "rad",
                                        f"first harmonic of theta against the exact orbit {_exact_text(e, q)}; "
                                        f"the describing function predicts rest from here; {how}"))
        else:
            groups.setdefault(id(ends[i]), (ends[i], []))[1].append(i)
    for c, idx in sorted(groups.values(), key=lambda g: g[0].amplitude):
        meas = [measure_oscillation(r.t, r.member(i)["theta"], fraction=0.25) for i in idx]
        out += _cycle_rows(f"{base}: cycle A = {c.amplitude / q:.3g} q", c, [rel[i] for i in idx], meas,
                           [exact[i] for i in idx], q, rel_tol, how, _pc_summary(*pc, c.omega, T) if pc else "")
    return out


def quantization_limit_cycle_verdicts(device: Device, encoder: Encoder, K: float | None = None, B: float = 0.0,
                                      motor: Motor | None = None, *, max_cycles: int = 2,
                                      far: tuple[float, float] = (0.3, 3.0), min_counts: float = 2.0,
                                      periods: int = 300, rel_tol: float = REL_TOL,
                                      python_control: bool = True) -> list[Verdict]:
    """Stable quantization cycles of a linearly stable wall, reached from releases away from them.

    First approximation: :func:`~stabkit.analysis.limit_cycles.predict_limit_cycles`
    on :func:`~stabkit.analysis.limit_cycles.wall_quantization_loop` (q the
    encoder resolution) places the releases and predicts the frequency; the
    amplitude each release ends on, or rest, is predicted exactly by
    :func:`~stabkit.analysis.quantizer_orbits.release_orbit` on the sampled
    loop (:func:`~stabkit.analysis.quantizer_orbits.sampled_wall` of the
    device's :class:`~stabkit.models.plant.LinearPlant`: current loop,
    fractional delay, delay, saturation), iterated as many samples as the
    simulation runs; a release whose reading does not repeat within that
    bound is listed not applicable. Releases at rest, rounding encoder, no Coulomb
    friction: ``far[0]`` times the smallest stable cycle (below every
    basin: predicted at rest), on both sides of each of the ``max_cycles``
    smallest stable cycles inside its predicted basin (geometric means with
    the neighbouring unstable cycles), and ``max(far[1] A, A + min_counts q)``
    above the largest stable cycle A (predicted to decay onto it). Each
    release's end (amplitude, frequency: :func:`measure_oscillation` on the
    last quarter of the run) is compared with its exact orbit (amplitude)
    and with the describing function's cycle :func:`attractor` gives for it
    (frequency).

    Parameters
    ----------
    device : Device
        Without Coulomb friction (else not applicable: friction sticks a cycle of a few counts).
    encoder : Encoder
        Resolution q.
    K : float, optional
        Wall stiffness; default ``0.94 K_max`` (:func:`~stabkit.analysis.stability.stability_boundary`).
    B : float
        Wall damping.
    motor : Motor, optional
        Default one that never saturates; it must not saturate on the checked cycles.
    max_cycles : int
        How many predicted stable cycles to check (smallest first).
    far : (float, float)
        Far releases as multiples of the smallest and largest stable cycle.
    min_counts : float
        The release above the largest cycle is at least this many counts from it.
    periods : int
        Minimum run length in predicted periods (longer when the linear loop decays slowly).
    rel_tol : float
        Relative tolerance.
    python_control : bool
        Quote python-control's discrete answer in the frequency details (15 s on the bench).

    Returns
    -------
    list of Verdict
    """
    _check_models(device, motor, encoder)
    if not isinstance(encoder, Encoder):
        raise InputError("encoder", "the quantization check needs an Encoder")
    J, b, T, d = device.J, device.b, device.T, device.delay
    B = as_float("B", B)
    K_max = stability_boundary(J, b, T, B=B, delay=d, **actuator_terms(device, motor)).K_max
    K = 0.94 * K_max if K is None else as_float("K", K)
    max_cycles, periods = positive_int("max_cycles", max_cycles), positive_int("periods", periods)
    far = (positive("far", far[0]), positive("far", far[1]))
    q = encoder.resolution
    base = f"quantization limit cycle, K={K:g}, B={B:g}, d={d}, q={q:.4g}"
    if device.coulomb > 0:
        return [not_applicable(base, f"the device has Coulomb friction f_c = {device.coulomb:g} N m, which the "
                               "frictionless quantizer prediction leaves out (friction sticks a cycle of a few counts)")]
    loop = wall_quantization_loop(J, b, T, K, B, d, kind="quantizer", **actuator_terms(device, motor))
    res = predict_limit_cycles(loop, params={"q": q, "offset": 0.0},
                               amplitudes=np.geomspace(0.5 * q * (1 + 1e-9), 30 * q, 3000))
    stable = [c for c in res.cycles if c.stable][:max_cycles]
    if not stable:
        return [not_applicable(base, f"no limit cycle is predicted: the gain margin K_max/K = {K_max:.4g}/{K:.4g} = "
                               f"{K_max / K:.3g} is outside (1, 4/pi = 1.273), where the quantizer DF can meet it")]
    top = max(c.amplitude for c in res.cycles if c.stable)
    tm = None if motor is None else motor.tau_max
    if tm is not None and tm < K * (top + q):
        return [not_applicable(base, f"the motor saturates on the predicted cycles: tau_max = {tm:.4g} N m < "
                               f"K (A + q) = {K * (top + q):.4g} N m")]
    rel = _releases(stable, res.cycles, q, far, min_counts)
    period = 2 * math.pi / stable[0].omega
    rho = spectral_radius(J, b, T, K, B, d)
    n10 = math.log(10) / -math.log(rho) if 0 < rho < 1 else 0.0
    r = _sim(device, Motor(_UNSATURATED) if motor is None else motor, encoder, K, B,
             min(max(periods * period, 2 * n10 * T), MAX_SAMPLES * T), rel, quantizer="round")
    how = (f"rounding encoder; measured on the last quarter of {r.t[-1]:.3g} s; predicted cycles "
           f"(s stable, u unstable): " + ", ".join(f"{c.amplitude / q:.3g}{'s' if c.stable else 'u'}" for c in res.cycles)
           + " q")
    pc = _pc_both(loop.system, _pc_quantizer(q), np.geomspace(0.51 * q, 5 * q, 200), T) if python_control else None
    ends = [attractor(a, res.cycles) for a in rel]
    sw = sampled_wall(LinearPlant.of(device, motor), K, B, q, tm)
    exact = release_orbit(sw, rel, r.t.size)
    return _exact_rows(base, rel, exact, ends, r, q, rel_tol, how, pc, T, r.t.size,
                       min(c.amplitude for c in res.cycles))
