"""Verdicts (a): the linear simulator against the exact discrete-time analysis.

With every nonlinearity off (no encoder, no saturation, no friction, no
brake) the simulator must *be* the ZOH model:

* its sampled positions equal python-control's response of
  ``feedback(c2d(1/(J s^2 + b s), T, 'zoh'), z^-d (K + B(1 - z^-1)/T))``
  to 1e-9 (relative to the peak);
* the stiffness at which simulated oscillations stop decaying (measured by a
  growth-rate test on batched runs, without looking at the prediction) equals
  the exact stability boundary of :func:`stabkit.analysis.stability.stability_boundary`
  within 0.5 %.
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis.stability import stability_boundary
from ..analysis.transfer import delayed, wall_tf
from ..models import Device, Motor
from ..models.controllers import MotorOnly
from ..models.environment import SpringDamperWall
from ..models.operator import NoOperator
from ..simulation import simulate
from ..simulation.measure import growth_rate
from .verdict import Verdict, relative_verdict

_IDEAL_MOTOR = Motor(tau_max=1e12)  # never saturates: the linear case


def _fmt_case(device: Device, B: float, delay: int) -> str:
    return f"B = {B:g} N m s/rad, d = {delay}"


def forced_response_verdict(device: Device, K: float, B: float = 0.0, delay: int | None = None, n: int = 1500) -> Verdict:
    """Simulated theta(kT) vs python-control's initial response of the ZOH loop."""
    import control

    d = device.delay if delay is None else delay
    dev = Device(device.J, device.b, device.T, d, 0.0)
    omega0 = 1.0
    res = simulate(dev, _IDEAL_MOTOR, None, None, NoOperator(0.0, omega0), SpringDamperWall(K=K, B=B),
                   MotorOnly(), duration=n * dev.T, events=False)
    A = np.array([[0.0, 1.0], [0.0, -dev.b / dev.J]])
    G = control.c2d(control.ss(A, [[0.0], [1.0 / dev.J]], [[1.0, 0.0]], [[0.0]]), dev.T, method="zoh")
    H = control.ss(control.tf(*delayed(*wall_tf(K, B, dev.T), d), dev.T))
    loop = control.feedback(G, H)
    x0 = np.zeros(loop.nstates)
    x0[:2] = [0.0, omega0]  # released at the wall's rest position: H starts at rest
    t = np.arange(n + 1) * dev.T
    ref = control.initial_response(loop, T=t, X0=x0).outputs
    sim = res.series["theta"]
    err = float(np.max(np.abs(sim - ref)) / np.max(np.abs(ref)))
    return Verdict(
        name=f"linear response = python-control ZOH model (K = {K:g}, {_fmt_case(dev, B, d)})",
        predicted=0.0,
        measured=err,
        tolerance="max error <= 1e-9 of the peak",
        agree=bool(err <= 1e-9),
        unit="",
        detail=f"{n} samples released with omega0 = {omega0:g} rad/s; python-control c2d('zoh') + feedback + initial_response",
    )


def growth_rates(dev: Device, B: float, Ks: np.ndarray, n: int) -> np.ndarray:
    """Growth rate per sample of the released linear loop for each K (inf if it diverged)."""
    res = simulate(dev, _IDEAL_MOTOR, None, None, NoOperator(0.0, 1.0), SpringDamperWall(K=1.0, B=B),
                   MotorOnly(), duration=n * dev.T, batch={"K": Ks}, events=False)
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


def simulated_stability_limit(device: Device, B: float, delay: int, n_coarse: int = 32, n_fine: int = 12,
                              samples: int = 30000) -> float:
    """Stiffness where simulated oscillations stop decaying, found by batched runs.

    A geometric scan of K (0.01 to 100 times 2(b + |B|)/((2d + 1) T)) brackets
    the first K whose run grows; a finer linear scan inside the bracket gives
    growth rates that are linear in K near the boundary, and the zero of their
    interpolant is the measured limit. Returns nan if nothing is unstable in the
    scanned range.
    """
    dev = Device(device.J, device.b, device.T, delay, 0.0)

    def rates(Ks: np.ndarray, n: int) -> np.ndarray:
        return growth_rates(dev, B, Ks, n)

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
        if gf[j] <= 0 or j == 0:
            return math.nan
        lo, hi = Kf[j - 1], Kf[j]
        g_lo, g_hi = gf[j - 1], gf[j]
    if math.isinf(g_hi):
        return 0.5 * (lo + hi)
    return float(lo + (hi - lo) * (-g_lo) / (g_hi - g_lo))


def stability_limit_verdict(device: Device, B: float = 0.0, delay: int | None = None) -> Verdict:
    """Measured stability limit (growth-rate bisection) vs the exact boundary, 0.5 %.

    When the analysis finds no stabilising K (e.g. b + B <= 0), the verdict
    instead checks that every run of the K scan grows.
    """
    d = device.delay if delay is None else delay
    boundary = stability_boundary(device.J, device.b, device.T, B=B, delay=d)
    name = f"stability limit K_max ({_fmt_case(device, B, d)})"
    if not boundary.stabilizable:
        dev = Device(device.J, device.b, device.T, d, 0.0)
        Ks = _scan(dev, B, d, 32)
        g = growth_rates(dev, B, Ks, 12000)
        n_grow = int(np.count_nonzero(g > 0))
        return Verdict(name, "no K > 0 is stable", f"{n_grow} of {Ks.size} scanned K grow",
                       "every scanned K grows", bool(n_grow == Ks.size), "",
                       f"K from {Ks[0]:.3g} to {Ks[-1]:.3g} N m/rad, batched linear runs")
    measured = simulated_stability_limit(device, B, d)
    return relative_verdict(name, boundary.K_max, measured, 5e-3, unit="N m/rad",
                            detail="batched linear runs, growth rate of the log-envelope, zero crossing in K")
