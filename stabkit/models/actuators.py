"""The hardware: device mechanism, motor, brake and encoder.

All values in SI units, inside the ranges of :data:`RANGES`. Objects are frozen and
validate themselves on construction, raising :class:`~stabkit.errors.InputError`
with the field name; the spec loader turns that into a ``SpecError`` naming
the file and section.
"""
from __future__ import annotations

import dataclasses
import math

from .._checks import nonnegative, nonnegative_int, positive, positive_int, within
from ..errors import InputError

#: Largest computational delay accepted [samples]. The analyses' cost grows
#: with the delay (the characteristic polynomial has degree d + 2 or more).
MAX_DELAY_SAMPLES = 1000

#: Valid range (lo, hi, unit) of every hardware field, keyed by section and
#: spec field name, SI units. Wide enough for every realistic device (a 20 kHz
#: knob of 1e-7 kg m^2 to a 1 kHz robot joint or a linear axis of 100 kg) with
#: room; beyond it the zero-order-hold plant and the simulator lose precision
#: or overflow. The README's "Valid ranges" table is this one.
RANGES: dict[str, dict[str, tuple[float, float, str]]] = {
    "device": {
        "J": (1e-12, 1e6, "kg m^2"),
        "b": (0.0, 1e6, "N m s/rad"),
        "T": (1e-7, 1.0, "s"),
        "delay": (0, MAX_DELAY_SAMPLES, "samples"),
        "coulomb": (0.0, 1e6, "N m"),
    },
    # up to 1e12 N m: the validation's ideal, never-saturating motor
    "motor": {"tau_max": (1e-9, 1e12, "N m"), "current_lag": (0.0, 1.0, "s")},
    "brake": {"tau_max": (1e-9, 1e12, "N m"), "residual": (0.0, 1e6, "N m"), "viscous": (0.0, 1e6, "N m s/rad")},
    "encoder": {"counts_per_rev": (1, 10**12, "counts"), "resolution": (1e-12, 1.0, "rad")},
}


def _ranged(section: str, field: str, x: float) -> float:
    lo, hi, unit = RANGES[section][field]
    return within(field, x, lo, hi, unit)


@dataclasses.dataclass(frozen=True)
class Device:
    """The mechanism: 1-DOF inertia with viscous and Coulomb friction, sampled.

    Parameters
    ----------
    J : float
        Inertia [kg m^2] (for a linear device read mass [kg]).
    b : float
        Physical viscous damping [N m s/rad]; ``b`` of the paper's eq. (1).
    T : float
        Sampling period [s].
    delay : int
        Computational delay in whole samples (d).
    coulomb : float
        Coulomb friction of the mechanism [N m].
    fractional_delay : float
        Computational delay below one sample [s], 0 <= value < T: the command
        computed at sample n reaches the motor ``delay * T + fractional_delay``
        after that sample (cf. Diolaiti et al. 2006, K < 2b/(T + 2 t_d)).
    """

    J: float
    b: float
    T: float
    delay: int = 0
    coulomb: float = 0.0
    fractional_delay: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "J", _ranged("device", "J", positive("J", self.J)))
        object.__setattr__(self, "b", _ranged("device", "b", nonnegative("b", self.b)))
        object.__setattr__(self, "T", _ranged("device", "T", positive("T", self.T)))
        object.__setattr__(self, "delay", _ranged("device", "delay", nonnegative_int("delay", self.delay)))
        object.__setattr__(self, "coulomb", _ranged("device", "coulomb", nonnegative("coulomb", self.coulomb)))
        # its range is [0, T): whole samples go in ``delay``
        fd = nonnegative("fractional_delay", self.fractional_delay)
        if fd >= self.T:
            raise InputError("fractional_delay", f"must be below one sample T = {self.T:g} s, got {fd:g} s; "
                             "whole samples of delay go in 'delay'")
        object.__setattr__(self, "fractional_delay", fd)

    @property
    def total_delay(self) -> float:
        """Computational delay from sampling to the motor, ``delay * T + fractional_delay`` [s]."""
        return self.delay * self.T + self.fractional_delay

    @property
    def k_lim(self) -> float:
        """Largest passive stiffness of a pure spring, 2b/T [N m/rad] (paper sec. 4.2)."""
        return 2.0 * self.b / self.T

    @property
    def delta(self) -> float:
        """Dimensionless damping per sample, bT/J."""
        return self.b * self.T / self.J


@dataclasses.dataclass(frozen=True)
class Motor:
    """DC motor driven through a ZOH; saturates at +-tau_max.

    Parameters
    ----------
    tau_max : float
        Saturation torque [N m].
    current_lag : float
        Time constant of the current loop [s]; 0 = ideal torque source.
    """

    tau_max: float
    current_lag: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_max", _ranged("motor", "tau_max", positive("tau_max", self.tau_max)))
        object.__setattr__(self, "current_lag", _ranged("motor", "current_lag", nonnegative("current_lag", self.current_lag)))


@dataclasses.dataclass(frozen=True)
class Brake:
    """Passive brake (e.g. MR brake), Karnopp stick-slip friction element.

    Parameters
    ----------
    tau_max : float
        Largest friction torque it can command [N m].
    residual : float
        Off-state friction torque [N m].
    viscous : float
        Viscous part [N m s/rad] (always on).
    """

    tau_max: float
    residual: float = 0.0
    viscous: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_max", _ranged("brake", "tau_max", positive("tau_max", self.tau_max)))
        object.__setattr__(self, "residual", _ranged("brake", "residual", nonnegative("residual", self.residual)))
        object.__setattr__(self, "viscous", _ranged("brake", "viscous", nonnegative("viscous", self.viscous)))


@dataclasses.dataclass(frozen=True)
class Encoder:
    """Incremental encoder: quantizes position to steps of ``resolution``.

    Give exactly one of ``counts_per_rev`` (rotary: resolution = 2 pi / counts)
    or ``quantum`` (the step itself, e.g. metres per count of a linear scale).

    Parameters
    ----------
    counts_per_rev : int, optional
        Counts per revolution after decoding (500 ppr x4 = 2000).
    quantum : float, optional
        Position step per count [rad] (or [m] for a linear axis).
    """

    counts_per_rev: int | None = None
    quantum: float | None = None

    def __post_init__(self) -> None:
        if (self.counts_per_rev is None) == (self.quantum is None):
            raise InputError("encoder", "give exactly one of counts_per_rev or resolution")
        if self.counts_per_rev is not None:
            object.__setattr__(self, "counts_per_rev", _ranged("encoder", "counts_per_rev", positive_int("counts_per_rev", self.counts_per_rev)))
        else:
            object.__setattr__(self, "quantum", _ranged("encoder", "resolution", positive("resolution", self.quantum)))

    @property
    def resolution(self) -> float:
        """Delta = 2 pi / counts_per_rev (or the given quantum) [rad]."""
        if self.quantum is not None:
            return float(self.quantum)
        return 2.0 * math.pi / self.counts_per_rev
