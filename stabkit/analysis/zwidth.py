"""Z-width: the range of displacement impedance a device can render (paper Fig. 1).

Colgate & Brown (1994, "Factors affecting the Z-width of a haptic display")
define the Z-width as the dynamic range of impedances a haptic display can
render while staying passive; its lower end is the device's own impedance
("free space"), its upper end the stiffest passive virtual wall. The paper's
Fig. 1 draws this range against frequency for an MR brake and a DC motor
(displacement impedance |tau/theta| [N m/rad]). This module builds that figure
for a device, its motor and brake at one displacement amplitude ``theta0``.

Model (first-harmonic / describing-function level)
--------------------------------------------------
The operator imposes ``theta(t) = theta0 sin(omega t)``. Every element is
written like an environment, ``tau = -N theta`` (docs/conventions.md, "Signs"; the phasor
convention of :mod:`.describing`: ``sin <-> 1``, ``cos <-> j``), so the
torque the operator must apply is ``Z theta`` with

    Z(j w) = J (j w)^2 + (b + b_v) j w + N_friction + N_actuators,

``b_v`` the brake's always-on viscous part. Then:

* **lower edge** ``z_min`` (every configuration, actuators off): the free
  device plus Coulomb friction ``f = coulomb + residual`` (mechanism and the
  brake's off-state torque) as the Coulomb describing function
  ``N = j 4 f / (pi theta0)`` (Gelb & Vander Velde 1968, relay; a torque in
  phase with velocity, i.e. dissipative). Without friction this is exactly
  ``|1/P(j w)|`` with ``P = 1/(J s^2 + b s)`` the device's admittance from
  torque to position.
* **motor** ``z_motor``: the stiffest *passive* sampled spring,
  ``K_p = passive_K_max(b + b_v + B_brake, 0, T, d) = 2 (b + b_v + B_brake) / ((2d + 1) T)``
  (Colgate & Schenkel 1997; paper eq. 1 for ``d = 0``, and ``b + B > TK/2``
  with the brake as physical damping, paper sec. 2; with the motor's current
  loop and a fractional delay the exact limit of :mod:`.passivity_lag`), limited by the motor's
  torque: the saturation describing function of the commanded torque of
  amplitude ``K_p theta0`` gives ``K_eff = K_p N_sat(K_p theta0; tau_m)``
  (Gelb & Vander Velde 1968, sec. 2.3). The torque reaches the shaft through
  the ZOH and ``d`` samples of delay: its fundamental is
  ``K_eff e^{-j w d T} (1 - e^{-j w T}) / (j w T)`` (the hold's first
  harmonic, magnitude ``sinc(wT/2)``, phase ``-(d + 1/2) w T``), the
  fractional delay ``e^{-j w t_f}``, and the current loop ``1 / (1 + j w tau_c)``
  when ``Motor.current_lag > 0``.
  When ``brake_damping`` is given the brake adds that damping as a saturated
  damper (torque amplitude ``B_brake w theta0`` limited to ``tau_b``).
* **brake** ``z_brake``: a passive actuator has no sampling limit (paper sec.
  2, Fig. 3: the brake's locus never meets V). The largest first harmonic any
  torque bounded by ``tau_b`` can have is the relay's, ``4 tau_b / pi``, in
  phase with velocity: the brake slipping at full torque,
  ``N_b = j 4 tau_b / (pi theta0)`` (same describing function as the residual
  torque). The full torque is ``max(tau_b, residual)``, as the simulator
  applies it: the off-state residual already in the free device is part of
  it, not added to it. ``brake_K_effective`` is ``|N_b|``.
* **hybrid** (paper sec. 3-4, motor and brake in parallel): the brake at full
  torque plus the motor's spring; the describing functions add (first
  harmonics are linear in the torques). The motor keeps the ``K_p`` of the
  motor configuration: where the brake damper of that configuration is not
  saturated (``B_brake w theta0 <= tau_b``) the slipping brake dissipates
  ``4 tau_b theta0`` per cycle, at least the damper's ``pi B_brake w theta0^2``.

Upper edges are maxima over what the actuator can render: for a spring ``K``
in ``[0, K_eff]`` the magnitude ``|Z_0 + K h|`` is convex in ``K``, so its
maximum is at ``K = 0`` or ``K = K_eff``. Taking the maximum keeps every
upper edge >= the lower edge; plain ``|Z_0 + K_eff|`` would dip below the
free device above the spring-mass resonance ``sqrt(K/J)``, where a spring
cancels inertia (the impedance is real there, but the device need not render
it: switching the spring off gives more).

Limitations (documented choices)
--------------------------------
* Only springs for the motor: virtual damping, which Colgate & Brown also
  vary, is left out. For ``d = 0`` no passive wall ``K + B (1 - z^-1)/T``
  (``KT/2 + |B| <= b``, paper eq. 1) has a gain above ``2b/T`` at any
  frequency (convexity: the maximum is at a vertex of that triangle), but its
  phase differs, so ``|Z|`` could be somewhat larger with damping.
* ``K_p`` is the linear Colgate-Schenkel bound; it ignores the current lag
  (which makes it optimistic) and the stabilising Coulomb friction
  (Diolaiti et al. 2006; which makes it conservative).
* Encoder quantization does not enter (see :mod:`.quantization`).
* Describing functions are evaluated on the continuous sinusoid; the sampled
  amplitude differs by at most ``1 - cos(wT/2)``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._checks import nonnegative, positive
from ..errors import InputError
from ..models import Brake, Device, Motor
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result
from .describing import coulomb_df, saturation_df
from .passivity import passive_K_max

__all__ = ["ZWidthResult", "zwidth", "hold_factor"]

_EDGES = ("motor", "brake", "hybrid")
_TINY = np.finfo(float).tiny  # amplitudes that underflow: linear range of the saturation


@dataclasses.dataclass(frozen=True)
class ZWidthResult(Result):
    """Impedance range of motor, brake and hybrid rendering against frequency.

    Attributes
    ----------
    omega : ndarray
        Frequencies [rad/s].
    theta0 : float
        Displacement amplitude the describing functions are taken at [rad].
    z_min : ndarray
        Lower edge |Z| of every configuration (free device with its Coulomb
        and residual friction) [N m/rad].
    z_motor, z_brake, z_hybrid : ndarray or None
        Upper edges |Z| [N m/rad]; ``None`` when the device lacks the actuator
        (``z_hybrid`` needs both).
    motor_K_passive : float
        Stiffest passive spring of the sampled loop, ``2 b_tot / ((2d+1) T)``,
        before saturation [N m/rad] (nan without a motor).
    motor_K_effective : float
        Its describing-function gain under the motor's torque limit at
        ``theta0`` [N m/rad] (nan without a motor).
    brake_K_effective : float
        Magnitude ``4 tau_b / (pi theta0)`` of the brake's describing function
        at full torque [N m/rad] (nan without a brake).
    friction_torque : float
        Coulomb torque in the lower edge, mechanism plus brake residual [N m].
    brake_damping : float
        Brake damping used for the motor configuration [N m s/rad].
    """

    omega: np.ndarray
    theta0: float
    z_min: np.ndarray
    z_motor: Any
    z_brake: Any
    z_hybrid: Any
    motor_K_passive: float
    motor_K_effective: float
    brake_K_effective: float
    friction_torque: float = 0.0
    brake_damping: float = 0.0

    _units = {
        "theta0": "rad",
        "motor_K_passive": "N m/rad",
        "motor_K_effective": "N m/rad",
        "brake_K_effective": "N m/rad",
        "friction_torque": "N m",
        "brake_damping": "N m s/rad",
    }

    def dynamic_range_db(self, which: str = "hybrid") -> np.ndarray:
        """``20 log10(z_upper / z_min)`` for ``which`` in motor / brake / hybrid [dB].

        All nan when the device lacks that configuration.

        Parameters
        ----------
        which : {"motor", "brake", "hybrid"}
            The configuration whose upper edge is compared with ``z_min``.

        Returns
        -------
        ndarray
            Dynamic range [dB] at each of ``omega`` (the paper's Fig. 1 reads
            as the gap between the edges on its log axes).

        Raises
        ------
        InputError
            ``which`` is not one of the three.
        """
        if which not in _EDGES:
            raise InputError("which", f"expected one of {', '.join(_EDGES)}, got {which!r}")
        upper = getattr(self, f"z_{which}")
        if upper is None:
            return np.full_like(self.omega, np.nan, dtype=float)
        return 20.0 * np.log10(upper / self.z_min)

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Paper Fig. 1: impedance magnitude bands against frequency (log-log).
        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the upper edges.

        Returns
        -------
        PlotHandle
            ``lines``: the upper edges.
        """
        ax = axes_or_new(ax)
        lines = []
        f = self.omega / (2 * math.pi)
        styles = (("hybrid", "#6a3d9a", 0.15), ("brake", "#e66101", 0.25), ("motor", "#1f78b4", 0.35))
        for name, color, alpha in styles:
            upper = getattr(self, f"z_{name}")
            if upper is None:
                continue
            ax.fill_between(f, self.z_min, upper, color=color, alpha=alpha, lw=0)
            lines += ax.loglog(f, upper, **merged({"color": color, "lw": 1.8, "label": f"{name}: upper edge"}, kwargs))
        ax.loglog(f, self.z_min, color="k", lw=1.4, label="free device (lower edge)")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(r"$|Z(j\omega)| = |\tau/\theta|$ [N m/rad]")
        ax.set_title(f"Z-width at displacement amplitude {self.theta0:g} rad")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        return PlotHandle(ax, lines)


def hold_factor(omega: Any, T: float, delay: int = 0) -> np.ndarray:
    """First harmonic of a sampled, delayed and ZOH-held sinusoid.

    ``e^{-j w d T} (1 - e^{-j w T}) / (j w T)``: the gain from ``theta`` to
    the fundamental of the held torque of a static gain 1 (ZOH(s)/T with the
    impulse sampler's 1/T; Colgate & Schenkel 1997, sec. on the sampled-data
    model). Magnitude ``|sin(wT/2) / (wT/2)|``, phase ``-(d + 1/2) w T``.

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s] > 0.
    T : float
        Sampling period [s].
    delay : int
        Samples of delay d.

    Returns
    -------
    ndarray of complex
        The factor at each ``omega``, same shape; it tends to 1 as w -> 0,
        but w = 0 itself gives nan (0/0).
    """
    w = np.asarray(omega, dtype=float)
    x = w * T
    return np.exp(-1j * delay * x) * (1.0 - np.exp(-1j * x)) / (1j * x)


def _omega(omega: Any, T: float) -> np.ndarray:
    if omega is None:
        return 2 * math.pi * np.logspace(-1, math.log10(0.5 / T), 300)
    try:
        w = np.asarray(omega, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("omega", f"expected frequencies [rad/s], got {omega!r}") from None
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError("omega", "expected at least one finite frequency > 0 [rad/s]")
    return w


def zwidth(
    device: Device,
    motor: Motor | None = None,
    brake: Brake | None = None,
    theta0: float = 0.05,
    omega: Any = None,
    brake_damping: float = 0.0,
) -> ZWidthResult:
    """Impedance range of the device with its actuators (paper Fig. 1).

    See the module docstring for the model (Colgate & Brown 1994; Colgate &
    Schenkel 1997; paper eq. 1 and sec. 2; Gelb & Vander Velde 1968).

    Parameters
    ----------
    device : Device
        Mechanism (J, b, T, delay, coulomb).
    motor, brake : Motor or Brake, optional
        The actuators; ``None`` when absent.
    theta0 : float
        Displacement amplitude [rad] > 0 at which the describing functions
        (friction, saturation, brake) are evaluated.
    omega : array_like, optional
        Frequencies [rad/s] > 0; default 300 points log-spaced from 0.1 Hz to
        the Nyquist frequency ``1/(2T)``.
    brake_damping : float
        Physical damping the brake adds while the motor renders [N m s/rad]
        (paper sec. 2, ``b + B > TK/2``); needs a brake.

    Returns
    -------
    ZWidthResult

    Raises
    ------
    InputError
        ``theta0`` not > 0, bad ``omega``, negative ``brake_damping`` or
        ``brake_damping > 0`` without a brake.
    """
    theta0 = positive("theta0", theta0)
    brake_damping = nonnegative("brake_damping", brake_damping)
    if brake_damping > 0 and brake is None:
        raise InputError("brake_damping", "needs a brake (got brake_damping > 0 and no brake)")
    w = _omega(omega, device.T)
    jw = 1j * w

    viscous = brake.viscous if brake is not None else 0.0
    friction = device.coulomb + (brake.residual if brake is not None else 0.0)
    z_free = device.J * jw**2 + (device.b + viscous) * jw
    if friction > 0:
        z_free = z_free + complex(coulomb_df(theta0, friction))
    z_min = np.abs(z_free)

    z_motor = z_brake = z_hybrid = None
    k_pass = k_eff = k_brake = math.nan
    n_motor = None
    if motor is not None:
        # the passive spring of the loop the simulator integrates: current loop and fractional delay included
        k_pass = passive_K_max(device.b + viscous + brake_damping, 0.0, device.T, device.delay,
                               current_lag=motor.current_lag, fractional_delay=device.fractional_delay)
        if math.isfinite(k_pass) and k_pass > 0:
            with np.errstate(over="ignore"):  # limit/A -> inf for tiny A is clipped to 1
                k_eff = k_pass * float(np.real(saturation_df(max(k_pass * theta0, _TINY), motor.tau_max)))
        else:
            k_pass = k_eff = 0.0
        n_motor = k_eff * hold_factor(w, device.T, device.delay)
        if device.fractional_delay > 0:
            n_motor = n_motor * np.exp(-jw * device.fractional_delay)
        if motor.current_lag > 0:
            n_motor = n_motor / (1.0 + jw * motor.current_lag)
        base = z_free
        if brake_damping > 0:
            # saturated damper: torque amplitude B w theta0, limit tau_b
            with np.errstate(over="ignore"):
                sat = np.real(saturation_df(np.maximum(brake_damping * w * theta0, _TINY), brake.tau_max))
            base = z_free + jw * brake_damping * sat
        z_motor = np.maximum(np.abs(base), np.abs(base + n_motor))
    if brake is not None:
        # fully on, the brake holds max(tau_max, residual), as in the simulator: the residual is part of
        # that torque, not added to it. z_free already has the residual, and the Coulomb DF is linear in
        # the torque level, so only the difference is added.
        on = max(brake.tau_max, brake.residual)
        k_brake = abs(complex(coulomb_df(theta0, on)))
        n_brake = complex(coulomb_df(theta0, on - brake.residual)) if on > brake.residual else 0j
        z_brake = np.abs(z_free + n_brake)
        if n_motor is not None:
            z_hybrid = np.maximum(z_brake, np.abs(z_free + n_brake + n_motor))
    return ZWidthResult(
        w, theta0, z_min, z_motor, z_brake, z_hybrid,
        float(k_pass), float(k_eff), float(k_brake), float(friction), float(brake_damping),
    )
