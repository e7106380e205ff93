"""Units of the device's axis, for every label of the report.

stabkit computes in SI with radians (docs/conventions.md, "Units"); a linear device
(``axis = "linear"`` in the spec) reads the same numbers as m, N, N/m,
N s/m and kg. Every table, caption and figure label goes through
:class:`Units`, so a linear device never shows rad or N m.
"""
from __future__ import annotations

import dataclasses
import re

# Longest first: "N m s/rad" before "N m/rad" before "N m".
__all__ = ["Units", "units_of"]

_LINEAR = (
    (re.compile(r"rad/\(N m\)"), "m/N"),  # an admittance (Nyquist regions)
    (re.compile(r"N m s/rad"), "N s/m"),
    (re.compile(r"N m/rad"), "N/m"),
    (re.compile(r"kg m(?:²|\^2)"), "kg"),
    (re.compile(r"N m\b"), "N"),
    (re.compile(r"counts/rev"), "counts/m"),
    (re.compile(r"\brad(?!/s)\b"), "m"),  # an angle; rad/s stays (angular frequency)
    (re.compile(r"\btorques\b"), "forces"),
    (re.compile(r"\btorque\b"), "force"),
    (re.compile(r"\bTorque\b"), "Force"),
    (re.compile(r"\bangle\b"), "position"),
)


@dataclasses.dataclass(frozen=True)
class Units:
    """Unit strings of a rotary (default) or linear axis."""

    axis: str = "rotary"

    @property
    def linear(self) -> bool:
        return self.axis == "linear"

    def text(self, s: str) -> str:
        """``s`` with rotary units and words (rad, N m, torque...) in this axis's terms.

        Parameters
        ----------
        s : str
            A label or caption written for a rotary axis.

        Returns
        -------
        str
            ``s`` unchanged on a rotary axis; in m, N, N/m, N s/m, kg on a linear one.
        """
        if not self.linear or not s:
            return s
        for pattern, repl in _LINEAR:
            s = pattern.sub(repl, s)
        return s

    @property
    def position(self) -> str:
        return self.text("rad")

    @property
    def velocity(self) -> str:
        return "m/s" if self.linear else "rad/s"

    @property
    def torque(self) -> str:
        return self.text("N m")

    @property
    def stiffness(self) -> str:
        return self.text("N m/rad")

    @property
    def damping(self) -> str:
        return self.text("N m s/rad")

    @property
    def inertia(self) -> str:
        return self.text("kg m²")

    @property
    def effort(self) -> str:
        """The actuator's output: "torque" or "force"."""
        return self.text("torque")


def units_of(spec) -> Units:
    """The units of a :class:`~stabkit.spec.Spec`'s axis.

    Parameters
    ----------
    spec : Spec
        A loaded spec (its ``axis``: ``"rotary"``, the default, or ``"linear"``).

    Returns
    -------
    Units
    """
    return Units(getattr(spec, "axis", "rotary"))
