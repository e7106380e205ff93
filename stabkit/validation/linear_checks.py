"""Verdicts (a): the linear simulator against the exact discrete-time analysis.

With every nonlinearity off (no encoder, no saturation, no Coulomb friction,
no brake residual) the simulator must *be* the linear model of the device the
spec describes (:class:`stabkit.models.plant.LinearPlant`): inertia, ``b`` plus
the brake's always-on viscous drag, the motor's current loop, the whole and
fractional computational delay and, where a scenario sets one, the
velocity filter:

* its sampled positions equal python-control's response of the same
  interconnection built independently (``c2d`` of the plant with the current
  loop, the fractional delay by two ``c2d`` over the two parts of the sample,
  ``feedback`` with ``z^-d (K + B V(z))``) to 1e-9 of the peak;
* the stiffness at which simulated oscillations stop decaying (measured by a
  growth-rate test on batched runs, without looking at the prediction) equals
  the exact stability boundary of
  :func:`stabkit.analysis.stability.plant_stability_boundary` within 0.5 %.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..analysis.stability import plant_stability_boundary
from ..errors import SimulationError
from ..models import Brake, Device, Motor
from ..models.controllers import MotorOnly
from ..models.environment import SpringDamperWall
from ..models.operator import NoOperator
from ..models.plant import LinearPlant
from ..simulation import simulate
from ..simulation.measure import growth_rate
from .verdict import Verdict, relative_verdict

_IDEAL_TAU_MAX = 1e12  # never saturates: the linear case


def linear_hardware(device: Device, delay: int, motor: Motor | None = None,
                    brake: Brake | None = None) -> tuple[Device, Motor, Brake | None]:
    """The spec's hardware with every nonlinearity off, at ``delay`` samples.

    Coulomb friction and the brake's residual are removed, the motor keeps its
    current loop but never saturates, the brake keeps only its viscous drag
    (the motor-only controller commands it 0).

    Parameters
    ----------
    device : Device
    delay : int
        Whole samples of delay of the copy.
    motor, brake : Motor, Brake or None

    Returns
    -------
    (Device, Motor, Brake or None)
    """
    dev = Device(device.J, device.b, device.T, delay, 0.0, device.fractional_delay)
    mot = Motor(tau_max=_IDEAL_TAU_MAX, current_lag=motor.current_lag if motor is not None else 0.0)
    brk = Brake(tau_max=brake.tau_max, residual=0.0, viscous=brake.viscous) if brake is not None and brake.viscous > 0 else None
    return dev, mot, brk


def _fmt_case(plant: LinearPlant, B: float, brake: Brake | None) -> str:
    drag = f", brake drag {brake.viscous:g} N m s/rad" if brake is not None else ""
    return f"B = {B:g} N m s/rad, {plant.describe()}{drag}"


def _reference_loop(dev: Device, lag: float, drag: float, K: float, B: float, filter_hz: float | None) -> object:
    """python-control's closed loop, built without :mod:`stabkit.models.plant`."""
    import control

    c, J, T, tf_ = dev.b + drag, dev.J, dev.T, dev.fractional_delay
    if lag > 0:
        sysc = control.ss([[0, 1, 0], [0, -c / J, 1 / J], [0, 0, -1 / lag]], [[0], [0], [1 / lag]], [[1, 0, 0]], 0)
    else:
        sysc = control.ss([[0, 1], [0, -c / J]], [[0], [1 / J]], [[1, 0]], 0)
    if tf_ > 0:  # the older command for tf_, the newer for T - tf_: two ZOH discretisations
        S1, S2 = control.c2d(sysc, T - tf_, "zoh"), control.c2d(sysc, tf_, "zoh")
        n = sysc.nstates
        Ad = np.block([[S1.A @ S2.A, S1.A @ S2.B], [np.zeros((1, n + 1))]])
        Bd = np.vstack([S1.B, [[1.0]]])
        G = control.ss(Ad, Bd, np.hstack([sysc.C, [[0.0]]]), 0, T)
    else:
        G = control.c2d(sysc, T, "zoh")
    if filter_hz:
        af = math.exp(-2 * math.pi * filter_hz * T)
        V = control.tf([1 - af, -(1 - af)], [T, -T * af], T)
    else:
        V = control.tf([1, -1], [T, 0], T)
    H = (K + B * V) * control.tf([1], [1] + [0] * dev.delay, T)
    return control.feedback(G, control.ss(H))


def forced_response_verdict(device: Device, K: float, B: float = 0.0, delay: int | None = None, n: int = 1500, *,
                            motor: Motor | None = None, brake: Brake | None = None,
                            velocity_filter_hz: float | None = None) -> Verdict:
    """Simulated theta(kT) vs python-control's initial response of the same linear loop.

    Parameters
    ----------
    device : Device
        The mechanism (its Coulomb friction is removed).
    K, B : float
        The wall [N m/rad, N m s/rad].
    delay : int or None
        Whole samples of delay (default the device's).
    n : int
        Samples compared.
    motor, brake : Motor, Brake or None
        The current loop and the brake's viscous drag are kept.
    velocity_filter_hz : float or None
        The velocity filter B multiplies.

    Returns
    -------
    Verdict
    """
    import control

    d = device.delay if delay is None else delay
    dev, mot, brk = linear_hardware(device, d, motor, brake)
    omega0 = 1.0
    res = simulate(dev, mot, brk, None, NoOperator(0.0, omega0), SpringDamperWall(K=K, B=B),
                   MotorOnly(), duration=n * dev.T, events=False, velocity_filter_hz=velocity_filter_hz)
    # the reference integrates the fractional delay the simulator put on its sub-step grid
    tf_sim = float(getattr(res, "fractional_delay", dev.fractional_delay))
    ref_dev = dataclasses.replace(dev, fractional_delay=tf_sim) if tf_sim != dev.fractional_delay else dev
    loop = _reference_loop(ref_dev, mot.current_lag, brk.viscous if brk else 0.0, K, B, velocity_filter_hz)
    x0 = np.zeros(loop.nstates)
    x0[:2] = [0.0, omega0]  # released at the wall's rest position, motor and H at rest
    t = np.arange(n + 1) * dev.T
    ref = control.initial_response(loop, T=t, X0=x0).outputs
    sim = res.series["theta"]
    err = float(np.max(np.abs(sim - ref)) / np.max(np.abs(ref)))
    plant = LinearPlant.of(dev, mot, brk, velocity_filter_hz=velocity_filter_hz)
    return Verdict(
        name=f"linear response = python-control model (K = {K:g}, {_fmt_case(plant, B, brk)})",
        predicted=0.0,
        measured=err,
        tolerance="max error <= 1e-9 of the peak",
        agree=bool(err <= 1e-9),
        unit="",
        detail=f"{n} samples released with omega0 = {omega0:g} rad/s; python-control c2d('zoh') of the plant"
               f"{' with its current loop' if mot.current_lag else ''} + feedback + initial_response"
               + (f"; the simulator's sub-steps put the fractional delay at {tf_sim:.6g} s"
                  if tf_sim != dev.fractional_delay else ""),
    )


def growth_rates(dev: Device, B: float, Ks: np.ndarray, n: int, motor: Motor | None = None,
                 brake: Brake | None = None, velocity_filter_hz: float | None = None) -> np.ndarray:
    """Growth rate per sample of the released linear loop for each K (inf if it diverged).

    One batched run of the motor-only wall ``SpringDamperWall(K, B)``, the
    device released from theta = 0 at omega = 1 rad/s, no encoder, no
    operator; each member's angle goes through
    :func:`~stabkit.simulation.measure.growth_rate`.

    Parameters
    ----------
    dev : Device
        The linear device (:func:`linear_hardware`).
    B : float
        Wall damping [N m s/rad].
    Ks : ndarray, shape (m,)
        Wall stiffnesses [N m/rad].
    n : int
        Samples per run (at least 6 windows of 256: the fit needs 3 after
        skipping half).
    motor, brake : Motor, Brake, optional
        The linear hardware; without a motor one that never saturates.
    velocity_filter_hz : float, optional
        Low-pass on the velocity estimate [Hz].

    Returns
    -------
    ndarray, shape (m,)
        Growth rate [1/sample] per K: > 0 growing, < 0 decaying; inf where
        the member diverged.
    """
    motor = motor if motor is not None else Motor(tau_max=_IDEAL_TAU_MAX)
    res = simulate(dev, motor, brake, None, NoOperator(0.0, 1.0), SpringDamperWall(K=1.0, B=B),
                   MotorOnly(), duration=n * dev.T, batch={"K": Ks}, events=False,
                   velocity_filter_hz=velocity_filter_hz)
    th = res.series["theta"]
    out = np.array([growth_rate(th[i]) for i in range(Ks.size)])
    out[~np.asarray(res.stable)] = math.inf
    return out


def _scan(dev: Device, B: float, delay: int, n: int) -> np.ndarray:
    """Geometric K scan around 2(b + |B|)/((2d + 1) T), from 1/100 to 100 times it."""
    k_ref = 2.0 * (dev.b + abs(B)) / ((2 * delay + 1) * dev.T)
    # b + |B| = 0: the damping of a bench-like delta = bT/J = 0.005 sets the scale
    k_ref = k_ref if k_ref > 0 else 2.0 * 0.005 * dev.J / dev.T**2 / (2 * delay + 1)
    return k_ref * np.geomspace(1e-2, 1e2, n)


class ScanBracketError(SimulationError):
    """A finer K scan of :func:`simulated_stability_limit` does not reproduce the coarser bracket.

    The message says which end failed and gives the growth rates. Attributes:
    ``lo``, ``hi`` (the bracket scanned [N m/rad]), ``K`` and ``rates`` (the
    scan's stiffnesses [N m/rad] and growth rates [1/sample]).
    """

    def __init__(self, lo: float, hi: float, K: np.ndarray, rates: np.ndarray):
        self.lo, self.hi, self.K, self.rates = float(lo), float(hi), K, rates
        if rates[0] > 0:
            why = f"its first point K = {K[0]:.6g} already grows ({rates[0]:.3g}/sample)"
        else:
            why = f"none of its {K.size} points grows (largest growth rate {np.max(rates):.3g}/sample)"
        super().__init__(f"the finer scan of K in [{lo:.6g}, {hi:.6g}] N m/rad does not reproduce the coarser "
                         f"bracket: {why}")


def simulated_stability_limit(device: Device, B: float, delay: int, n_coarse: int = 32, n_fine: int = 12,
                              samples: int = 30000, *, motor: Motor | None = None, brake: Brake | None = None,
                              velocity_filter_hz: float | None = None) -> float:
    """Stiffness where simulated oscillations stop decaying, found by batched runs.

    A geometric scan of K (0.01 to 100 times 2(b + |B|)/((2d + 1) T)) brackets
    the first K whose run grows; a finer linear scan inside the bracket gives
    growth rates that are linear in K near the boundary, and the zero of their
    interpolant is the measured limit. Returns nan if nothing is unstable in the
    scanned range, and raises :class:`ScanBracketError` when a finer scan
    contradicts the coarser one. ``motor``, ``brake``, ``velocity_filter_hz``:
    as in :func:`forced_response_verdict`.

    Parameters
    ----------
    device : Device
        The spec's device (made linear by :func:`linear_hardware`).
    B : float
        Wall damping [N m s/rad].
    delay : int
        Computational delay [samples], replacing ``device.delay``.
    n_coarse, n_fine : int
        Points of the geometric scan and of each of the two linear scans.
    samples : int
        Samples per run of the linear scans (the coarse scan runs a sixth).
    motor, brake, velocity_filter_hz
        As in :func:`forced_response_verdict`.

    Returns
    -------
    float
        The measured limit [N m/rad]; nan when no scanned K grows; the
        bracket's midpoint when the unstable end diverged (growth rate inf).

    Raises
    ------
    ScanBracketError
        A finer scan does not reproduce the coarser bracket: none of its
        points grows, or its first one already does (e.g. every K grows,
        K = 0 included, when b + B < 0).
    """
    dev, mot, brk = linear_hardware(device, delay, motor, brake)

    def rates(Ks: np.ndarray, n: int) -> np.ndarray:
        return growth_rates(dev, B, Ks, n, mot, brk, velocity_filter_hz)

    Ks = _scan(dev, B, delay, n_coarse)
    g = rates(Ks, samples // 6)
    unstable = np.nonzero(g > 0)[0]
    if unstable.size == 0:
        return math.nan
    i = int(unstable[0])
    lo = Ks[i - 1] if i > 0 else 0.0
    hi = Ks[i]
    for _ in range(2):
        Kf = np.linspace(lo, hi, n_fine)
        gf = rates(Kf, samples)
        j = int(np.argmax(gf > 0))
        if gf[j] <= 0 or j == 0:  # not a measurement failure to hide behind "nothing grows"
            raise ScanBracketError(lo, hi, Kf, gf)
        lo, hi = Kf[j - 1], Kf[j]
        g_lo, g_hi = gf[j - 1], gf[j]
    if math.isinf(g_hi):
        return 0.5 * (lo + hi)
    return float(lo + (hi - lo) * (-g_lo) / (g_hi - g_lo))


def stability_limit_verdict(device: Device, B: float = 0.0, delay: int | None = None, *, motor: Motor | None = None,
                            brake: Brake | None = None, velocity_filter_hz: float | None = None) -> Verdict:
    """Measured stability limit (growth-rate bisection) vs the exact boundary, 0.5 %.

    The boundary is that of the spec's linear loop
    (:class:`~stabkit.models.plant.LinearPlant`: current loop, brake drag,
    fractional delay, velocity filter). When the analysis finds no stabilising
    K (e.g. b + B <= 0), the verdict instead checks that every run of the K
    scan grows. Parameters as in :func:`forced_response_verdict`.

    Returns
    -------
    Verdict
    """
    d = device.delay if delay is None else delay
    dev, mot, brk = linear_hardware(device, d, motor, brake)
    plant = LinearPlant.of(dev, mot, brk, velocity_filter_hz=velocity_filter_hz)
    boundary = plant_stability_boundary(plant, B)
    name = f"stability limit K_max ({_fmt_case(plant, B, brk)})"
    if not boundary.stabilizable:
        Ks = _scan(dev, B, d, 32)
        g = growth_rates(dev, B, Ks, 12000, mot, brk, velocity_filter_hz)
        n_grow = int(np.count_nonzero(g > 0))
        return Verdict(name, "no K > 0 is stable", f"{n_grow} of {Ks.size} scanned K grow",
                       "every scanned K grows", bool(n_grow == Ks.size), "",
                       f"K from {Ks[0]:.3g} to {Ks[-1]:.3g} N m/rad, batched linear runs")
    detail = "batched linear runs, growth rate of the log-envelope, zero crossing in K"
    try:
        measured = simulated_stability_limit(dev, B, d, motor=mot, brake=brk, velocity_filter_hz=velocity_filter_hz)
    except ScanBracketError as exc:  # the row says why there is no number
        measured, detail = math.nan, f"{detail}; no limit measured: {exc}"
    else:
        if math.isnan(measured):
            Ks = _scan(dev, B, d, 32)
            detail += f"; no limit measured: no scanned K from {Ks[0]:.3g} to {Ks[-1]:.3g} N m/rad grows"
    return relative_verdict(name, boundary.K_max, measured, 5e-3, unit="N m/rad", detail=detail)
