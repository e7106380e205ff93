"""The brake as the simulator commands it: a delayed, held friction limit, not a damper.

The paper (sec. 2, after eq. 1) treats the brake as a continuous physical
damper, ``b + B_brake > T K / 2``; :mod:`.brake_damping` reports that bound.
The brake-damping controller (:class:`~stabkit.models.controllers.BrakeDamping`,
``direct_np`` / ``direct_nb`` in ``stabkit/simulation/control_laws.py``) does
something else: at sample ``k`` it commands the friction *limit*
``B_brake |omega_hat(k)|`` with the backward difference
``omega_hat(k) = (theta(k) - theta(k-1)) / T``, which is applied from sample
``k + d`` and held for one period, and the brake opposes the *true* velocity
(``tau_b = -F sign(omega)`` while sliding, docs/conventions.md). On the
interval ``[jT, (j+1)T)`` it therefore dissipates

    D_brake,j = (B_brake / T) |theta(j-d) - theta(j-d-1)| int_j |omega| dt,

never negative, but not ``B_brake int omega^2``: the estimate is attenuated
near Nyquist and lags the motion by the hold and the delay. The motor renders
the spring through the same ZOH and delay, so on that interval it does the work
``W_motor,j = -K theta(j-d) (theta(j+1) - theta(j))`` and the physical damping
dissipates ``b int_j omega^2 dt``.

For an imposed motion every one of these is known exactly. A motion gains
energy when ``K sum m_j > sum (b D_b,j + B_brake D_r,j)``, with
``m_j = -theta(j-d) (theta(j+1) - theta(j))``; so for one motion the largest
passive ``K`` is ``sum (b D_b + B D_r) / sum m`` (``inf`` when ``sum m <= 0``).

Two families of motions of unit amplitude are searched, each over all
frequencies ``0 < w T <= pi`` and phases ``phi`` against the sampler:

* **sinusoids** ``theta(t) = sin(w t + phi)``: at a frequency that is not
  locked to the sampler the phase drifts and the sums are averages over
  ``x = w jT + phi`` uniform; at ``w T = 2 pi p / q`` the motion repeats every
  ``q`` samples and the worst phase counts (``q <= Q_MAX``). The bench's worst
  is the sinusoid at a quarter of the sampling rate, 45 degrees off the
  samples, whose backward difference is small exactly while the shaft moves.
* **sampled-linear** motions (constant velocity within each sample, the worst
  case of Colgate & Schenkel's 1997 proof): ``int omega^2 = Delta^2 / T``,
  ``int |omega| = |Delta|``. With ``d = 0`` the sampled sinusoid at ``fs/4``
  and 45 degrees moves on every other sample only, the brake's held estimate
  is 0 on exactly those samples, and the brake adds nothing: the bound is the
  motor's own ``2 b / T``.

A rigorous lower bound on any motion is the motor alone's, since the brake's
torque never does positive work (``passive_K_max(b, 0, T, d)``).  The model
is linear: it assumes the brake does not saturate (``B_brake |omega_hat| <=
tau_max``) and leaves out the brake's residual torque and Coulomb friction,
which only dissipate more.
"""
from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import numpy as np

from .._checks import nonnegative, positive
from ._delay import delay_samples
from ._result import Result

__all__ = ["CommandedBrakeBound", "commanded_brake_bound", "motion_energy", "sinusoid_K_max", "Q_MAX"]

#: Largest period (in samples) of the locked sinusoids whose worst phase is searched.
Q_MAX = 24
_N_PHASE = 64       # phases per locked frequency, then refined around the worst
_N_X = 512          # points of the phase average of an unlocked frequency (periodic: spectrally accurate)
_N_THETA = 400      # unlocked frequencies on (0, pi], then refined around the smallest


def _tv_sin(x: np.ndarray) -> np.ndarray:
    """``int_0^x |cos u| du``, so that ``int_t0^t1 |d/dt sin(w t + phi)| dt = G(x1) - G(x0)``."""
    n = np.floor(x / np.pi)
    r = x - n * np.pi
    return 2.0 * n + np.where(r <= np.pi / 2, np.sin(r), 2.0 - np.sin(r))


def motion_energy(theta: float, x: np.ndarray, T: float, delay: int = 0,
                  smooth: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-interval energies of the unit sinusoid whose sample ``j`` is at phase ``x``.

    Parameters
    ----------
    theta : float
        Frequency per sample ``w T`` [rad/sample], in (0, pi].
    x : ndarray
        ``w jT + phi`` of the interval's first sample [rad] (any shape).
    T : float
        Sampling period [s].
    delay : int
        Samples of computational delay ``d`` of both actuators.
    smooth : bool
        True: ``theta(t) = sin(w t + phi)``; False: its samples joined linearly.

    Returns
    -------
    D_b, D_r, m : ndarray
        ``int omega^2 dt`` [rad^2/s] (times ``b``: the physical damping's
        dissipation), ``|omega_hat(j-d)| int |omega| dt`` [rad^2/s] (times
        ``B_brake``: the commanded brake's) and ``-theta(j-d) (theta(j+1) -
        theta(j))`` [rad^2] (times ``K``: the motor's work on the shaft).
    """
    d = delay_samples(delay)
    s = lambda k: np.sin(x + k * theta)  # noqa: E731 - sample j + k
    step = s(1) - s(0)
    v_est = np.abs(s(-d) - s(-d - 1)) / T
    if smooth:
        w = theta / T
        D_b = w * (theta / 2 + (np.sin(2 * (x + theta)) - np.sin(2 * x)) / 4)
        tv = _tv_sin(x + theta) - _tv_sin(x)
    else:
        D_b = step**2 / T
        tv = np.abs(step)
    return D_b, v_est * tv, -s(-d) * step


def _ratio(b: float, B: float, sums: tuple[np.ndarray, ...]) -> np.ndarray:
    D_b, D_r, m = sums
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m > 0, (b * D_b + B * D_r) / np.where(m > 0, m, 1.0), np.inf)


def sinusoid_K_max(b: float, B_brake: float, T: float, omega: float, phase: float | None = None,
                   delay: int = 0, smooth: bool = True) -> float:
    """Largest motor stiffness one sinusoid of frequency ``omega`` extracts no energy from.

    Parameters
    ----------
    b, B_brake, T, delay :
        As :func:`commanded_brake_bound`.
    omega : float
        Frequency [rad/s], ``0 < omega T <= pi``.
    phase : float, optional
        Phase against the sampler [rad], for a frequency locked to it
        (``omega T / 2 pi = p/q``: the sums run over one period of ``q``
        samples). None: the phase drifts, the sums are phase averages.
    smooth : bool
        The sinusoid itself (True) or its samples joined linearly.

    Returns
    -------
    float
        ``sum (b D_b + B_brake D_r) / sum m`` [N m/rad] (``inf`` if the motor
        does no net work on the motion).
    """
    theta = positive("omega", omega) * positive("T", T)
    if phase is None:
        x = 2 * math.pi * np.arange(_N_X) / _N_X
    else:
        q = Fraction(theta / (2 * math.pi)).limit_denominator(10 * Q_MAX).denominator
        x = phase + 2 * math.pi * np.arange(q) / q
    sums = tuple(np.atleast_1d(t.mean()) for t in motion_energy(theta, x, T, delay, smooth))
    return float(_ratio(nonnegative("b", b), nonnegative("B_brake", B_brake), sums)[0])


def _unlocked(b: float, B: float, T: float, d: int, smooth: bool) -> tuple[float, float]:
    """Smallest phase-averaged K_max over a grid of frequencies (K, theta)."""
    x = 2 * math.pi * np.arange(_N_X) / _N_X
    step = math.pi / _N_THETA
    thetas = np.linspace(step, math.pi, _N_THETA)
    for _ in range(2):  # the grid, then 2 cells either side of its smallest, 100 times finer
        sums = tuple(t.mean(axis=1) for t in motion_energy(thetas[:, None], x[None, :], T, d, smooth))
        K = _ratio(b, B, sums)
        i = int(np.argmin(K))
        best = (float(K[i]), float(thetas[i]))
        thetas = np.linspace(max(thetas[i] - 2 * step, step / 100), min(thetas[i] + 2 * step, math.pi), 400)
        step = step / 100
    return best


def _locked(b: float, B: float, T: float, d: int, smooth: bool) -> tuple[float, float, float]:
    """Smallest worst-phase K_max over the frequencies ``2 pi p/q``, ``q <= Q_MAX`` (K, theta, phi)."""
    def worst(q: int, theta: float, phi: np.ndarray) -> tuple[float, float, float]:
        x = phi[:, None] + 2 * math.pi * np.arange(q)[None, :] / q  # one period of samples per phase
        K = _ratio(b, B, tuple(t.mean(axis=1) for t in motion_energy(theta, x, T, d, smooth)))
        i = int(np.argmin(K))
        return float(K[i]), theta, float(phi[i])

    best, q_best = (math.inf, math.nan, math.nan), 0
    for f in sorted({Fraction(p, q) for q in range(2, Q_MAX + 1) for p in range(1, q // 2 + 1)}):
        q = f.denominator
        r = worst(q, 2 * math.pi * float(f), np.linspace(0.0, 2 * math.pi / q, _N_PHASE, endpoint=False))
        if r[0] < best[0]:
            best, q_best = r, q
    if q_best:  # the worst phase to 1/100 of the scan's step
        step = 2 * math.pi / (q_best * _N_PHASE)
        best = min(best, worst(q_best, best[1], best[2] + np.linspace(-step, step, 201)))
    return best


@dataclasses.dataclass(frozen=True)
class CommandedBrakeBound(Result):
    """Largest passive motor stiffness with the brake as commanded (module docstring).

    Attributes
    ----------
    b, B_brake, T, delay :
        The device's physical damping [N m s/rad], the commanded brake
        damping [N m s/rad], the period [s] and the delay [samples].
    K_max : float
        Sinusoidal motions, every frequency and phase [N m/rad].
    omega_worst, phase_worst : float
        The sinusoid that attains it: ``sin(omega_worst t + phase_worst)``
        [rad/s, rad] (``phase_worst`` is nan for an unlocked frequency, whose
        phase drifts).
    K_max_unlocked : float
        Sinusoids not locked to the sampler only (phase averaged) [N m/rad].
    K_max_sampled_linear : float
        Sampled-linear sinusoids, every frequency and phase [N m/rad].
    K_max_lower : float
        Rigorous for any motion: the motor alone's bound (the brake never
        does positive work) [N m/rad].
    K_max_ideal : float
        The ideal continuous damper's bound ``2 (b + B_brake) / ((2d+1) T)``
        family (:func:`.brake_damping.motor_K_max_with_brake`) [N m/rad].
    model : str
        What each number assumes.
    """

    b: float
    B_brake: float
    T: float
    delay: int
    K_max: float
    omega_worst: float
    phase_worst: float
    K_max_unlocked: float
    K_max_sampled_linear: float
    K_max_lower: float
    K_max_ideal: float
    model: str

    _units = {"b": "N m s/rad", "B_brake": "N m s/rad", "T": "s", "delay": "samples", "K_max": "N m/rad",
              "omega_worst": "rad/s", "phase_worst": "rad", "K_max_unlocked": "N m/rad",
              "K_max_sampled_linear": "N m/rad", "K_max_lower": "N m/rad", "K_max_ideal": "N m/rad"}


MODEL = ("brake as commanded: friction limit B_brake |backward-difference velocity|, held and delayed d samples, "
         "opposing the true velocity (no saturation, residual or Coulomb friction); K_max: worst sinusoid over "
         f"frequency and phase (locked to the sampler up to {Q_MAX} samples per period); K_max_sampled_linear: "
         "the same for sinusoids sampled and joined linearly (Colgate & Schenkel's worst case); K_max_lower: "
         "rigorous for any motion, the motor alone's bound; K_max_ideal: the brake as a continuous damper (paper sec. 2)")


def commanded_brake_bound(b: float, B_brake: float, T: float, delay: int = 0) -> CommandedBrakeBound:
    """Largest motor stiffness no sinusoid extracts energy from, brake as commanded.

    Parameters
    ----------
    b : float
        Physical viscous damping of the device (with the brake's own viscous
        part) [N m s/rad], >= 0.
    B_brake : float
        Damping gain the brake-damping controller commands [N m s/rad], >= 0.
    T : float
        Sampling period [s], > 0.
    delay : int
        Samples of computational delay of both actuators.

    Returns
    -------
    CommandedBrakeBound

    Examples
    --------
    The paper's bench sized for its 85 N m/rad wall (B_brake = 6e-3): the ideal
    damper promises 85 N m/rad, the commanded brake holds 55.7 against a
    sinusoid at fs/4 = 1250 Hz.

    >>> r = commanded_brake_bound(2.5e-3, 6e-3, 2e-4)
    >>> round(r.K_max_ideal, 6), round(r.K_max, 1), round(r.omega_worst / (2 * math.pi)), r.K_max_lower
    (85.0, 55.7, 1250, 25.0)
    """
    from .limits import spring_K_max  # cached: the headline asks for the same numbers

    b = nonnegative("b", b)
    B_brake = nonnegative("B_brake", B_brake)
    T = positive("T", T)
    d = delay_samples(delay)
    K_u, th_u = _unlocked(b, B_brake, T, d, True)
    K_l, th_l, ph_l = _locked(b, B_brake, T, d, True)
    K_s = min(_unlocked(b, B_brake, T, d, False)[0], _locked(b, B_brake, T, d, False)[0])
    K, th, ph = (K_l, th_l, ph_l) if K_l < K_u else (K_u, th_u, math.nan)
    lower = spring_K_max(b, T, d)
    return CommandedBrakeBound(b=b, B_brake=B_brake, T=T, delay=d, K_max=K, omega_worst=th / T, phase_worst=ph,
                               K_max_unlocked=K_u, K_max_sampled_linear=max(K_s, lower), K_max_lower=lower,
                               K_max_ideal=spring_K_max(b + B_brake, T, d), model=MODEL)
