"""Human operator models for the closed-loop simulator.

The operator acts on the shaft continuously (between controller samples).
Three kinds (docs/conventions.md, "Signs"; docs/architecture.md, "The simulator"):

* :class:`NoOperator` -- the isolated device, released from ``theta0``,
  ``omega0``.
* :class:`ImpedanceOperator` -- a passive impedance ``Z_0(s)`` (paper
  sec. 2, Fig. 2 and Fig. 4): hand mass ``m_h`` (added to the device
  inertia), damping ``b_h`` and stiffness ``k_h`` pulling the shaft towards an
  intended trajectory ``theta_d(t)``::

      tau_z = k_h (theta_d - theta) + b_h (omega_d - omega)

  (the usual mass-spring-damper hand model, e.g. Hannaford & Ryu 2002,
  Diolaiti et al. 2006).
* :class:`TorqueOperator` -- a pure torque profile ``tau_z(t)`` (an ideal
  torque source, not passive).

Inside one simulator sub-step the intended position is followed as the
piecewise-linear interpolant of its values on the sub-step grid (first-order
hold) and ``omega_d`` is that interpolant's slope, so the feed-forward torque
``f(t) = k_h theta_d(t) + b_h omega_d`` is linear in t and integrated
exactly; piecewise-linear trajectories sampled on the grid are reproduced
exactly (python-control's ``c2d(..., "foh")``). A torque profile is held
linearly or by ZOH.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from .._checks import as_float, nonnegative, positive
from ..errors import InputError

__all__ = [
    "Trajectory",
    "PushRelease",
    "Sinusoid",
    "SampledTrajectory",
    "NoOperator",
    "ImpedanceOperator",
    "TorqueOperator",
]


class Trajectory:
    """Intended position ``theta_d(t)`` of the operator's hand.

    Subclasses implement ``__call__(t) -> (theta_d, omega_d)`` for an array
    of times ``t`` [s]; results are arrays of the same shape [rad, rad/s].
    """

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError


def _blend(s: np.ndarray, shape: str) -> tuple[np.ndarray, np.ndarray]:
    """Smooth 0 -> 1 blend on s in [0, 1] and its derivative d/ds."""
    s = np.clip(s, 0.0, 1.0)
    if shape == "cosine":
        return 0.5 - 0.5 * np.cos(math.pi * s), 0.5 * math.pi * np.sin(math.pi * s)
    if shape == "minjerk":  # Flash & Hogan 1985 minimum-jerk profile
        return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2
    # linear
    return s, np.ones_like(s)


@dataclasses.dataclass(frozen=True)
class PushRelease(Trajectory):
    """Push into a wall and release: rest, ramp in, hold, ramp out, rest.

    Parameters
    ----------
    theta_start, theta_end : float
        Rest position and the deepest intended position [rad].
    t_start : float
        Time at which the ramp in starts [s].
    t_in, t_hold, t_out : float
        Durations of the ramp in, the hold and the ramp out [s].
    shape : {"cosine", "minjerk", "linear"}
        Shape of the ramps (cosine or minimum-jerk segments are smooth).
    """

    theta_start: float = 0.0
    theta_end: float = 0.3
    t_start: float = 0.1
    t_in: float = 0.5
    t_hold: float = 0.3
    t_out: float = 0.5
    shape: str = "cosine"

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta_start", as_float("theta_start", self.theta_start))
        object.__setattr__(self, "theta_end", as_float("theta_end", self.theta_end))
        object.__setattr__(self, "t_start", nonnegative("t_start", self.t_start))
        object.__setattr__(self, "t_in", positive("t_in", self.t_in))
        object.__setattr__(self, "t_hold", nonnegative("t_hold", self.t_hold))
        object.__setattr__(self, "t_out", positive("t_out", self.t_out))
        if self.shape not in ("cosine", "minjerk", "linear"):
            raise InputError("shape", f"expected 'cosine', 'minjerk' or 'linear', got {self.shape!r}")

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        a = self.theta_end - self.theta_start
        t1 = self.t_start + self.t_in
        t2 = t1 + self.t_hold
        up, dup = _blend((t - self.t_start) / self.t_in, self.shape)
        dn, ddn = _blend((t - t2) / self.t_out, self.shape)
        in_up = (t > self.t_start) & (t < t1)
        in_dn = (t > t2) & (t < t2 + self.t_out)
        theta = self.theta_start + a * (up - dn)
        omega = a * (np.where(in_up, dup / self.t_in, 0.0) - np.where(in_dn, ddn / self.t_out, 0.0))
        return theta, omega


@dataclasses.dataclass(frozen=True)
class Sinusoid(Trajectory):
    """theta_d = offset + amplitude sin(2 pi freq_hz t + phase)."""

    amplitude: float
    freq_hz: float
    offset: float = 0.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", as_float("amplitude", self.amplitude))
        object.__setattr__(self, "freq_hz", nonnegative("freq_hz", self.freq_hz))
        object.__setattr__(self, "offset", as_float("offset", self.offset))
        object.__setattr__(self, "phase", as_float("phase", self.phase))

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        w = 2 * math.pi * self.freq_hz
        return (self.offset + self.amplitude * np.sin(w * t + self.phase),
                self.amplitude * w * np.cos(w * t + self.phase))


def _samples(field: str, t: Sequence[float], y: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    try:
        t = np.asarray(t, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(field, "expected arrays of numbers") from None
    if t.size < 2 or t.size != y.size:
        raise InputError(field, f"expected >= 2 samples and len(t) == len(values), got {t.size} and {y.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise InputError(field, "samples must be finite")
    if np.any(np.diff(t) <= 0):
        raise InputError(field, "sample times must be strictly increasing")
    return t, y


class SampledTrajectory(Trajectory):
    """User-given samples ``(t, theta)`` interpolated linearly.

    ``omega_d`` is the slope of the interpolating segment; before the first
    and after the last sample the trajectory is held.
    """

    def __init__(self, t: Sequence[float], theta: Sequence[float]):
        self.t, self.theta = _samples("trajectory", t, theta)
        self._slope = np.diff(self.theta) / np.diff(self.t)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        th = np.interp(t, self.t, self.theta)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self._slope.size - 1)
        om = np.where((t >= self.t[0]) & (t < self.t[-1]), self._slope[i], 0.0)
        return th, om

    def __repr__(self) -> str:
        return f"SampledTrajectory({self.t.size} samples)"


@dataclasses.dataclass(frozen=True)
class NoOperator:
    """The isolated device, released from ``theta0`` [rad] with ``omega0`` [rad/s]."""

    theta0: float = 0.0
    omega0: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta0", as_float("theta0", self.theta0))
        object.__setattr__(self, "omega0", as_float("omega0", self.omega0))


@dataclasses.dataclass(frozen=True)
class ImpedanceOperator:
    """Passive hand impedance following an intended trajectory.

    Parameters
    ----------
    trajectory : Trajectory
        Intended position theta_d(t) (e.g. :class:`PushRelease`).
    m_h : float
        Hand mass (inertia) [kg m^2], added to the device inertia, >= 0.
    b_h : float
        Hand damping [N m s/rad], >= 0.
    k_h : float
        Hand (grip) stiffness [N m/rad], >= 0.
    theta0, omega0 : float, optional
        Initial state; default ``theta_d(0)`` and ``omega_d(0)``.
    """

    trajectory: Trajectory
    m_h: float = 0.0
    b_h: float = 0.0
    k_h: float = 0.0
    theta0: float | None = None
    omega0: float | None = None

    def __post_init__(self) -> None:
        if not callable(self.trajectory):
            raise InputError("trajectory", "expected a Trajectory (callable t -> (theta_d, omega_d))")
        object.__setattr__(self, "m_h", nonnegative("m_h", self.m_h))
        object.__setattr__(self, "b_h", nonnegative("b_h", self.b_h))
        object.__setattr__(self, "k_h", nonnegative("k_h", self.k_h))
        if self.theta0 is not None:
            object.__setattr__(self, "theta0", as_float("theta0", self.theta0))
        if self.omega0 is not None:
            object.__setattr__(self, "omega0", as_float("omega0", self.omega0))

    def initial_state(self) -> tuple[float, float]:
        """The state the device is released from: ``theta0``, ``omega0`` or the intention at t = 0.

        Returns
        -------
        (float, float)
            ``(theta0, omega0)`` [rad], [rad/s]; each not given is the
            trajectory's ``theta_d(0)`` or ``omega_d(0)``.
        """
        th, om = self.trajectory(np.array([0.0]))
        return (float(th[0]) if self.theta0 is None else self.theta0,
                float(om[0]) if self.omega0 is None else self.omega0)


class TorqueOperator:
    """Pure torque profile tau_z(t) applied to the shaft (not passive).

    Parameters
    ----------
    profile : callable or (t, tau) samples
        ``profile(t_array) -> tau_array`` [N m], or a pair of sample arrays.
    hold : {"linear", "zoh"}
        Interpolation of samples: linear, or zero-order hold (value of the
        last sample at or before t).
    theta0, omega0 : float
        Initial state.
    """

    def __init__(self, profile: Callable | tuple, hold: str = "linear",
                 theta0: float = 0.0, omega0: float = 0.0):
        if hold not in ("linear", "zoh"):
            raise InputError("hold", f"expected 'linear' or 'zoh', got {hold!r}")
        self.hold = hold
        self.theta0 = as_float("theta0", theta0)
        self.omega0 = as_float("omega0", omega0)
        if callable(profile):
            self._fn = profile
            self.t = self.tau = None
        else:
            try:
                t, tau = profile
            except (TypeError, ValueError):
                raise InputError("profile", "expected a callable or a (t, tau) pair") from None
            self.t, self.tau = _samples("profile", t, tau)
            self._fn = None

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self._fn is not None:
            return np.broadcast_to(np.asarray(self._fn(t), dtype=float), t.shape)
        if self.hold == "linear":
            return np.interp(t, self.t, self.tau)
        i = np.searchsorted(self.t, t * (1 + 1e-12) + 1e-15, side="right") - 1
        return np.where(i >= 0, self.tau[np.clip(i, 0, None)], 0.0)

    def __repr__(self) -> str:
        return f"TorqueOperator(hold={self.hold!r})"


def _reach(trajectory: Trajectory) -> tuple[float, float] | None:
    """Largest |theta_d| [rad] and |omega_d| [rad/s] of a built-in trajectory (None: unknown)."""
    if isinstance(trajectory, Sinusoid):
        return (abs(trajectory.offset) + abs(trajectory.amplitude),
                abs(trajectory.amplitude) * 2 * math.pi * trajectory.freq_hz)
    if isinstance(trajectory, PushRelease):
        a = abs(trajectory.theta_end - trajectory.theta_start)
        # the steepest slope of the blends: pi/2 (cosine), 15/8 (minimum jerk), 1 (linear) per unit of a / t_ramp
        k = {"cosine": 0.5 * math.pi, "minjerk": 1.875, "linear": 1.0}[trajectory.shape]
        return (max(abs(trajectory.theta_start), abs(trajectory.theta_end)),
                k * a / min(trajectory.t_in, trajectory.t_out))
    if isinstance(trajectory, SampledTrajectory):
        return float(np.max(np.abs(trajectory.theta))), float(np.max(np.abs(trajectory._slope)))
    return None


def check_resolvable(operator: object, T: float, substeps: int, theta_limit: float, omega_limit: float) -> None:
    """Refuse an operator motion the simulator cannot follow or account for.

    The hand's intended position is followed as the piecewise-linear
    interpolant of its values on the sub-step grid ``h = T / substeps``
    (module docstring): a sinusoid at or above that grid's Nyquist rate
    ``1 / (2 h)`` aliases into another motion, and an intended motion beyond
    the divergence limits would be declared diverged before anything is
    measured (or overflow the energy ledger).

    Raises
    ------
    InputError
        Naming ``freq_hz`` or the trajectory field that is out of reach.
    """
    if not isinstance(operator, ImpedanceOperator):
        return
    traj = operator.trajectory
    if isinstance(traj, Sinusoid):
        f_max = 0.5 * substeps / T
        if traj.freq_hz >= f_max:
            raise InputError("freq_hz", f"the operator's sinusoid must be below {f_max:g} Hz, the Nyquist rate of the "
                             f"simulator's sub-step grid (T = {T:g} s, {substeps} sub-steps per sample): faster, it "
                             f"aliases into another motion; got {traj.freq_hz:g} Hz (lower freq_hz or raise substeps)")
    reach = _reach(traj)
    if reach is None:
        return
    field = "amplitude" if isinstance(traj, Sinusoid) else ("theta_end" if isinstance(traj, PushRelease) else "positions")
    pos, vel = reach
    if not pos <= theta_limit:
        raise InputError(field, f"the operator's intended position reaches {pos:.4g} rad, beyond the divergence "
                         f"limit theta_limit = {theta_limit:g} rad")
    if not (math.isfinite(vel) and vel <= omega_limit):
        raise InputError(field, f"the operator's intended velocity reaches {vel:.4g} rad/s, beyond the divergence "
                         f"limit omega_limit = {omega_limit:g} rad/s")
