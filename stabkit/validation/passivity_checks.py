"""Verdict (b): a sampled virtual wall is passive exactly below ``passive_K_max``.

Random passive operators (hand mass, damping, grip stiffness) move the device
through windowed sinusoids that start and end at rest at the wall's rest
position, so the stored energy is zero at both ends and the operator's net
work ``W_operator(end)`` is what the interface dissipated (>= 0) or returned
(< 0). Below the bound no motion may extract energy (the minimum over time
of ``W_operator`` may not go below zero); above it, some motion must. The
encoder is ideal here: the bound is about sampling; quantization (Abbott &
Okamura) is a separate limit.

The device is tested as the spec has it: the bound is
:func:`~stabkit.analysis.passivity.passive_K_max` with the motor's
``current_lag``, the device's ``fractional_delay`` and all the viscous
damping on the shaft (device ``b`` plus the brake's always-on ``viscous``
part; the brake is simulated with ``residual = 0`` so the check stays
linear, and the motor-only controller commands it 0). With an ideal torque
source that is Colgate & Schenkel's (1997) bound (paper eq. 1), and motions
linear between samples are the worst case. With a current loop or a
fractional delay the shaft torque varies within a sample and the worst
motion is not linear in between: it is
``v = dtheta/T + (tau - taubar)/(2b)`` (:mod:`stabkit.analysis.passivity_lag`),
which the linear motions miss by a margin that grows with the lag (at
1.1 x the bound they may extract nothing). So such a device gets, besides
the random motions, :func:`worst_case_motions`: a windowed sinusoid near the
worst frequency of the exact density whose intended motion follows that
velocity for the torque of the wall above the bound, held by a stiff grip.
"""
from __future__ import annotations

import math

import numpy as np

from ..analysis.passivity import passive_K_max
from ..analysis.passivity_lag import lag_b_function, torque_model, velocity_tf
from ..models import Brake, Device, Motor
from ..models.controllers import MotorOnly
from ..models.environment import SpringDamperWall
from ..models.operator import ImpedanceOperator, SampledTrajectory
from ..simulation import simulate
from .verdict import Verdict

_IDEAL_MOTOR = Motor(tau_max=1e12)
#: sub-steps per sample of the worst-case motions' intended trajectory (and of their simulation)
WORST_SUBSTEPS = 64
#: grip of the worst-case motions: natural frequency in sampling rates (critically damped)
WORST_GRIP = 8.0
#: at most this many samples per cycle of a worst-case motion (its frequency is at least 2 pi / this)
WORST_MAX_PERIOD = 200


def random_motions(device: Device, n: int, seed: int = 0) -> list[tuple[ImpedanceOperator, float]]:
    """``n`` random passive operators with windowed-sinusoid intentions.

    The intended position is a Hann-windowed sinusoid *sampled at the sample
    instants and linear in between*: constant velocity within each sample is
    the motion that dissipates least in ``b`` for given sampled displacements,
    the worst case of Colgate & Schenkel's (1997) proof. Frequencies are
    log-uniform from 1 Hz to 0.49 of the sampling rate (the supremum may sit at
    w -> 0 or at Nyquist, so the first two motions are always the slowest and
    the fastest), 5 to 25 cycles (400 near Nyquist, where the hold's alias at
    1/T - f beats with the motion), then 20 % of rest. The hand is a critically
    damped grip, 3 to 5 times faster than the sampling rate, so the device
    follows the intention closely. Returns (operator, duration) pairs.

    Parameters
    ----------
    device : Device
        Its ``J`` and ``T`` set the hand's mass (up to J) and the frequencies.
    n : int
        Number of motions.
    seed : int
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    list of (ImpedanceOperator, float)
        Each operator (at rest at 0, amplitude 10^-3.5 to 10^-2 rad) and its
        duration [s].
    """
    rng = np.random.default_rng(seed)
    out = []
    f_max = 0.49 / device.T
    for i in range(n):
        u = rng.uniform(0.0, 1.0) if i >= 2 else (0.0 if i == 0 else 1.0)
        f = float(np.exp(u * math.log(f_max)))  # from 1 Hz to f_max
        cycles = int(rng.integers(5, 26)) if i != 1 else 400
        n_move = int(math.ceil(cycles / (f * device.T)))
        k = np.arange(int(1.2 * n_move) + 1)
        window = np.where(k < n_move, np.sin(np.pi * k / n_move) ** 2, 0.0)
        amp = 10 ** rng.uniform(-3.5, -2.0)
        theta_d = amp * window * np.sin(2 * np.pi * f * device.T * k)
        m_h = device.J * rng.uniform(0.0, 1.0)
        w_h = rng.uniform(3.0, 5.0) * 2 * np.pi / device.T
        J_t = device.J + m_h
        op = ImpedanceOperator(SampledTrajectory(k * device.T, theta_d), m_h=m_h, b_h=2 * J_t * w_h,
                               k_h=J_t * w_h**2, theta0=0.0, omega0=0.0)
        out.append((op, float(k[-1] * device.T)))
    return out


def shaft_torque(theta: np.ndarray, K: float, B: float, T: float, delay: int, current_lag: float,
                 fractional_delay: float, n_sub: int) -> np.ndarray:
    """Sub-step means of the motor torque on the shaft for the sample positions ``theta``, from rest.

    The wall's command ``u[n] = -K theta[n] - B (theta[n] - theta[n-1]) / T``
    (paper eq. 1, ``theta[-1] = 0``) reaches the motor ``delay`` samples plus
    ``fractional_delay`` (rounded to a sub-step) after sample n and is held;
    the motor follows it through ``d tau/dt = (c - tau) / current_lag``
    (exact per sub-step, on which ``c`` is constant).

    Parameters
    ----------
    theta : ndarray (N,)
        Positions at the sample instants 0 .. N-1 [rad].
    K, B : float
        Wall [N m/rad, N m s/rad].
    T : float
        Sampling period [s].
    delay : int
        Whole samples of delay.
    current_lag, fractional_delay : float
        [s]; 0 for an ideal torque source.
    n_sub : int
        Sub-steps per sample.

    Returns
    -------
    ndarray ((N - 1) * n_sub,)
        Mean torque on each sub-step of the intervals 0 .. N-2 [N m].
    """
    theta = np.asarray(theta, float)
    u = -K * theta - B * np.diff(theta, prepend=0.0) / T
    shift = delay * n_sub + int(round(fractional_delay / T * n_sub))
    cmd = np.concatenate([np.zeros(shift), np.repeat(u, n_sub)])[:(theta.size - 1) * n_sub]
    if current_lag == 0:
        return cmd
    h = T / n_sub
    e = math.exp(-h / current_lag)
    g = -current_lag * math.expm1(-h / current_lag) / h  # mean of e^{-t/lag} over a sub-step
    out = np.empty_like(cmd)
    tau = 0.0
    for k, c in enumerate(cmd):
        out[k] = c + (tau - c) * g
        tau = c + (tau - c) * e
    return out


def worst_intention(theta: np.ndarray, tau: np.ndarray, b: float, T: float, n_sub: int) -> np.ndarray:
    """Intended positions on the sub-step grid that dissipate least for given samples and torque.

    Within sample n, ``v = dtheta_n / T + (tau - taubar_n) / (2 b)``
    (module docstring of :mod:`stabkit.analysis.passivity_lag`); the
    positions still pass through the samples.

    Parameters
    ----------
    theta : ndarray (N,)
        Sample positions [rad].
    tau : ndarray ((N - 1) n_sub,)
        Sub-step mean torque (:func:`shaft_torque`) [N m].
    b : float
        Viscous damping on the shaft [N m s/rad], > 0.
    T : float
        Sampling period [s].
    n_sub : int
        Sub-steps per sample.

    Returns
    -------
    ndarray ((N - 1) n_sub + 1,)
        Positions at the sub-step instants [rad].
    """
    tau = tau.reshape(-1, n_sub)
    v = np.diff(theta)[:, None] / T + (tau - tau.mean(axis=1, keepdims=True)) / (2.0 * b)
    steps = (v * (T / n_sub)).reshape(-1)
    return np.concatenate([[theta[0]], theta[0] + np.cumsum(steps)])


def _worst_theta(K: float, B: float, b: float, device: Device, lag: float) -> float:
    """Frequency [rad/sample] of the largest exact ``b_min(w)`` with at most WORST_MAX_PERIOD samples per cycle."""
    nv, dv = velocity_tf(device.T)
    num = np.polyadd(K * dv, B * nv)
    th = np.linspace(2 * math.pi / WORST_MAX_PERIOD, math.pi, 2000)
    vals = lag_b_function(num, dv, device.T, device.delay, th, lag, device.fractional_delay)
    return float(th[int(np.argmax(vals))])


def worst_case_motions(device: Device, K: float, B: float, b: float, current_lag: float,
                       cycles: int = 6, amplitude: float = 1e-3) -> list[tuple[ImpedanceOperator, float]]:
    """Windowed sinusoids near the worst frequency, following the least-dissipating intersample motion.

    The samples are ``A w(n) sin(theta_c n)`` (Hann window ``w`` over
    ``cycles`` cycles, then 20 % of rest), ``theta_c`` the frequency of the
    largest exact ``b_min(w)`` of the wall at ``K`` (searched from
    ``2 pi / WORST_MAX_PERIOD``: the supremum is often the limit
    ``w -> 0``, where a motion extracts little per cycle). Between samples
    the intention is :func:`worst_intention` for the torque of the wall
    ``(K, B)``, one motion with the sinusoid's phase and one shifted by a
    quarter cycle; the grip is critically damped at :data:`WORST_GRIP`
    sampling rates, with no hand mass, so the device follows the shape.

    Parameters
    ----------
    device : Device
        The mechanism (its ``T``, ``delay`` and ``fractional_delay``).
    K, B : float
        The wall the intention is shaped for [N m/rad, N m s/rad].
    b : float
        Viscous damping on the shaft [N m s/rad], > 0.
    current_lag : float
        Current-loop time constant [s].
    cycles : int
        Cycles of the sinusoid.
    amplitude : float
        [rad].

    Returns
    -------
    list of (ImpedanceOperator, duration)
        Duration [s]; simulate with ``substeps=WORST_SUBSTEPS``.
    """
    T, n_sub = device.T, WORST_SUBSTEPS
    th_c = _worst_theta(K, B, b, device, current_lag)
    n_move = int(math.ceil(cycles * 2 * math.pi / th_c))
    k = np.arange(int(1.2 * n_move) + 1)
    window = np.where(k < n_move, np.sin(np.pi * k / n_move) ** 2, 0.0)
    w_h = WORST_GRIP * 2 * math.pi / T
    t = np.arange((k.size - 1) * n_sub + 1) * (T / n_sub)
    out = []
    for phase in (0.0, 0.5 * math.pi):
        theta = amplitude * window * np.sin(th_c * k + phase)
        tau = shaft_torque(theta, K, B, T, device.delay, current_lag, device.fractional_delay, n_sub)
        theta_d = worst_intention(theta, tau, b, T, n_sub)
        op = ImpedanceOperator(SampledTrajectory(t, theta_d), m_h=0.0, b_h=2 * device.J * w_h,
                               k_h=device.J * w_h**2, theta0=0.0, omega0=0.0)
        out.append((op, float(t[-1])))
    return out


def _hardware(device: Device, motor: Motor | None, brake: Brake | None) -> tuple[Device, Motor, Brake | None, float]:
    """The linear device of the check: no Coulomb friction, unsaturated motor, brake at residual 0."""
    lag = motor.current_lag if motor is not None else 0.0
    sim_motor = Motor(tau_max=1e12, current_lag=lag) if lag > 0 else _IDEAL_MOTOR
    # the brake at residual 0 is its viscous drag alone; without that it does nothing, and leaving it
    # out spares the friction sub-steps the simulator takes whenever a brake is present
    sim_brake = (Brake(tau_max=brake.tau_max, residual=0.0, viscous=brake.viscous)
                 if brake is not None and brake.viscous > 0 else None)
    # Colgate & Schenkel's bound counts only viscous damping: Coulomb friction
    # of the mechanism would dissipate on top (and hide the bound).
    dev = Device(device.J, device.b, device.T, device.delay, 0.0, device.fractional_delay)
    return dev, sim_motor, sim_brake, lag


def passivity_verdicts(device: Device, B: float = 0.0, n_motions: int = 12, margin: float = 0.1,
                       seed: int = 0, *, motor: Motor | None = None, brake: Brake | None = None) -> list[Verdict]:
    """Two verdicts: no energy extracted at (1 - margin) K_p; some extracted at (1 + margin) K_p.

    ``K_p`` is :func:`~stabkit.analysis.passivity.passive_K_max` for the device as given: the
    ``motor``'s current lag, ``device.fractional_delay``, and ``device.b`` plus the ``brake``'s
    viscous part (module docstring).

    Parameters
    ----------
    device : Device
        The spec's device (run without Coulomb friction, ideal encoder).
    B : float
        Wall damping [N m s/rad].
    n_motions : int
        Random operators (:func:`random_motions`); with a current lag or a
        fractional delay the worst-case intersample motions are added.
    margin : float
        Relative distance of the two test stiffnesses from ``K_p``.
    seed : int
        Seed of the random motions.
    motor, brake : Motor, Brake, optional
        The spec's actuators (the motor's current lag, the brake's viscous
        drag are kept; no saturation, no residual).

    Returns
    -------
    list of Verdict
        ``[below, above]``: ``min_t W_operator >= -1e-9`` of the dissipated
        energy at ``(1 - margin) K_p``, and ``< -1e-9`` of it at
        ``(1 + margin) K_p`` for some motion (Colgate & Schenkel 1997, paper
        eq. 1); empty when ``K_p`` is not finite and positive.
    """
    dev, sim_motor, sim_brake, lag = _hardware(device, motor, brake)
    b = dev.b + (sim_brake.viscous if sim_brake is not None else 0.0)
    tf = dev.fractional_delay
    K_p = passive_K_max(b, B, dev.T, dev.delay, current_lag=lag, fractional_delay=tf)
    if not (math.isfinite(K_p) and K_p > 0):
        return []
    Ks = np.array([(1 - margin) * K_p, (1 + margin) * K_p])
    runs = [(op, dur, None) for op, dur in random_motions(dev, n_motions, seed)]
    if lag > 0 or tf > 0:
        runs += [(op, dur, WORST_SUBSTEPS) for op, dur in worst_case_motions(dev, Ks[1], B, b, lag)]
    worst = np.full(2, math.inf)   # most negative min_t W_operator, per K
    scale = np.zeros(2)            # largest positive work done, for a tolerance
    for op, duration, substeps in runs:
        res = simulate(dev, sim_motor, sim_brake, None, op, SpringDamperWall(K=1.0, B=B), MotorOnly(),
                       duration=duration, batch={"K": Ks}, events=False, keep_series=False, substeps=substeps)
        worst = np.minimum(worst, np.asarray(res.min_operator_work, float))
        dissipated = np.asarray(res.final_ledger["D_viscous"], float) + np.asarray(res.final_ledger["D_brake"], float)
        scale = np.maximum(scale, np.abs(dissipated))
    tol = 1e-9 * scale
    model = torque_model(lag, tf)
    case = f"B = {B:g} N m s/rad, d = {dev.delay}" + ("" if model == "ideal torque source" else f", {model}")
    n_worst = len(runs) - n_motions
    motions = f"{n_motions} random passive operators" + (f" and {n_worst} worst-case intersample motions"
                                                         if n_worst else "")
    below = Verdict(
        name=f"passive below passive_K_max: no motion extracts energy at K = {Ks[0]:.4g} N m/rad ({case})",
        predicted="passive",
        measured=f"min operator work {worst[0]:.3g} J",
        tolerance="min_t W_operator >= -1e-9 of the dissipated energy",
        agree=bool(worst[0] >= -tol[0]),
        detail=f"{motions}, windowed sinusoids 1 Hz to {0.49 / dev.T:.0f} Hz, ideal encoder, no Coulomb friction, "
               f"b + brake viscous = {b:.4g} N m s/rad",
    )
    bound = "Colgate-Schenkel" if model == "ideal torque source" else f"exact, {model}"
    above = Verdict(
        name=f"not passive above passive_K_max: some motion extracts energy at K = {Ks[1]:.4g} N m/rad ({case})",
        predicted="not passive",
        measured=f"min operator work {worst[1]:.3g} J",
        tolerance="some run with min_t W_operator < 0",
        agree=bool(worst[1] < -tol[1]),
        detail=f"the same motions; passive_K_max = {K_p:.4g} N m/rad ({bound})",
    )
    return [below, above]
