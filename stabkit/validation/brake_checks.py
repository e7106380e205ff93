"""Verdict: the brake as the controller commands it, not the ideal damper.

:func:`stabkit.analysis.brake_commanded.commanded_brake_bound` predicts the
largest motor stiffness that no sinusoid extracts energy from when the brake
applies the held, delayed friction limit ``B_brake |omega_hat|`` of the
brake-damping controller. The probe is that of
:mod:`.passivity_checks`: a stiff passive hand imposes Hann-windowed
sinusoids (here smooth ones, sampled 32 times per period of the loop) that
start and end at rest, so the operator's work is what the interface
dissipated or returned. At ``(1 - margin) K_max`` no motion may extract
energy; at ``(1 + margin) K_max`` the worst sinusoid of the analysis must.
The motor is ideal, the encoder ideal, the mechanism without Coulomb friction
and the brake unsaturated, as the analysis assumes.
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis.brake_commanded import commanded_brake_bound
from ..models import Brake, Device, Motor
from ..models.controllers import BrakeDamping
from ..models.environment import SpringDamperWall
from ..models.operator import ImpedanceOperator, SampledTrajectory
from ..simulation import simulate
from .verdict import Verdict

_IDEAL_MOTOR = Motor(tau_max=1e12)
_FINE = 32  # trajectory points per sample: smooth to the simulator's sub-steps


def sinusoid_motion(device: Device, freq_hz: float, phase: float, cycles: int, amplitude: float = 1e-3,
                    grip: float = 4.0) -> tuple[ImpedanceOperator, float]:
    """A stiff passive hand imposing ``amplitude sin(2 pi f t + phase)`` under a Hann window.

    Parameters
    ----------
    device : Device
    freq_hz : float
        Frequency [Hz], below the Nyquist rate.
    phase : float
        Phase against the sampler [rad] (sample k at ``2 pi f kT + phase``).
    cycles : int
        Cycles under the window; then 20 % of rest.
    amplitude : float
        [rad].
    grip : float
        The hand's critically damped grip, in multiples of the sampling rate.

    Returns
    -------
    (ImpedanceOperator, float)
        The operator and the run's duration [s].
    """
    T = device.T
    n_move = int(math.ceil(cycles / (freq_hz * T)))
    t = np.arange(int(1.2 * n_move) * _FINE + 1) * (T / _FINE)
    window = np.where(t < n_move * T, np.sin(np.pi * t / (n_move * T)) ** 2, 0.0)
    theta_d = amplitude * window * np.sin(2 * np.pi * freq_hz * t + phase)
    w_h = grip * 2 * np.pi / T
    op = ImpedanceOperator(SampledTrajectory(t, theta_d), m_h=0.0, b_h=2 * device.J * w_h,
                           k_h=device.J * w_h**2, theta0=0.0, omega0=0.0)
    return op, float(t[-1])


def _min_work(device: Device, brake: Brake, B_brake: float, Ks: np.ndarray,
              motion: tuple[ImpedanceOperator, float]) -> tuple[np.ndarray, np.ndarray]:
    """min_t W_operator per K, and the energy the brake and b dissipated (the tolerance's scale)."""
    op, duration = motion
    res = simulate(device, _IDEAL_MOTOR, brake, None, op, SpringDamperWall(K=1.0, B=0.0), BrakeDamping(B_brake=B_brake),
                   duration=duration, batch={"K": Ks}, events=False, keep_series=False)
    led = res.final_ledger
    return (np.asarray(res.min_operator_work, float),
            np.abs(np.asarray(led["D_viscous"], float)) + np.abs(np.asarray(led["D_brake"], float)))


def commanded_brake_verdicts(device: Device, brake: Brake, B_brake: float, margin: float = 0.05,
                             K_predicted: float | None = None, n_random: int = 3, seed: int = 0) -> list[Verdict]:
    """Two verdicts: no sinusoid extracts energy at (1 - margin) K_max; the worst one does at (1 + margin) K_max.

    Parameters
    ----------
    device : Device
        Its J, b, T and delay (Coulomb friction is left out).
    brake : Brake
        Its viscous part adds to b; its capacity is raised so that it never saturates.
    B_brake : float
        The brake-damping controller's gain [N m s/rad], > 0.
    margin : float
        Relative distance of the two probes from the prediction.
    K_predicted : float, optional
        The prediction to judge (default: the commanded-brake bound). A test
        passes a wrong one to see the verdict fail.
    n_random, seed :
        Further windowed sinusoids, log-uniform from 0.05/T to 0.49/T (the
        commanded brake loses to the motor's spring near Nyquist; slower
        motions are far from the bound and cost long runs).

    Returns
    -------
    list[Verdict]
    """
    bound = commanded_brake_bound(device.b + brake.viscous, B_brake, device.T, device.delay)
    K_p = bound.K_max if K_predicted is None else float(K_predicted)
    dev = Device(device.J, device.b, device.T, device.delay, 0.0)
    # an unsaturated brake with no off-state torque: what the bound assumes
    brk = Brake(tau_max=1e12, residual=0.0, viscous=brake.viscous)
    f_w = bound.omega_worst / (2 * math.pi)
    phase = 0.0 if math.isnan(bound.phase_worst) else bound.phase_worst
    motions = [sinusoid_motion(dev, f_w, phase, 100)]
    rng = np.random.default_rng(seed)
    for _ in range(n_random):
        f = float(np.exp(rng.uniform(math.log(0.05 / dev.T), math.log(0.49 / dev.T))))
        motions.append(sinusoid_motion(dev, f, rng.uniform(0, 2 * math.pi), int(rng.integers(20, 41))))
    Ks = np.array([(1 - margin) * K_p, (1 + margin) * K_p])
    worst = np.full(2, math.inf)
    scale = np.zeros(2)
    for m in motions:
        w, s = _min_work(dev, brk, B_brake, Ks, m)
        worst, scale = np.minimum(worst, w), np.maximum(scale, s)
    tol = 1e-6 * scale  # round-off of the ledger is ~1e-12 of it; the extraction at 1 + margin is ~1e-2
    case = f"B_brake = {B_brake:g} N m s/rad, d = {dev.delay}"
    what = ("the commanded-brake bound (sinusoids)" if K_predicted is None else "the prediction given")
    detail = (f"{len(motions)} windowed smooth sinusoids imposed by a stiff passive hand, the first at "
              f"{f_w:.4g} Hz and phase {phase:.3g} rad (the analysis' worst); brake-damping controller, ideal "
              f"motor and encoder, no Coulomb friction, unsaturated brake; ideal damper would give "
              f"{bound.K_max_ideal:.4g} N m/rad")
    below = Verdict(
        name=f"brake as commanded: no sinusoid extracts energy at K = {Ks[0]:.4g} N m/rad ({case})",
        predicted="passive", measured=f"min operator work {worst[0]:.3g} J",
        tolerance="min_t W_operator >= -1e-6 of the dissipated energy", agree=bool(worst[0] >= -tol[0]),
        detail=f"{(1 - margin):g} x {what} {K_p:.4g} N m/rad; " + detail)
    above = Verdict(
        name=f"brake as commanded: some sinusoid extracts energy at K = {Ks[1]:.4g} N m/rad ({case})",
        predicted="not passive", measured=f"min operator work {worst[1]:.3g} J",
        tolerance="some run with min_t W_operator < -1e-6 of the dissipated energy", agree=bool(worst[1] < -tol[1]),
        detail=f"{(1 + margin):g} x {what} {K_p:.4g} N m/rad; " + detail)
    return [below, above]
