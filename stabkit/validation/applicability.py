"""Checks a spec does not support, listed as "not applicable" with the reason.

:func:`stabkit.validation.run.validation_tasks` runs a check only when the
device has what it needs; these rows keep the verdict table complete, so a
reader sees what was not checked and why instead of a silent gap.
"""
from __future__ import annotations

from ..models.controllers import EnergyBounding, EnergyStiffnessBounding, MotorOnly, StiffnessBounding
from ..models.environment import ActiveSpring, UnilateralWall
from ..spec import Spec
from .verdict import Verdict, not_applicable


def _has(spec: Spec, controllers: tuple[type, ...], environment: type) -> bool:
    return any(type(s.controller) in controllers and isinstance(s.environment, environment)
               for s in spec.scenarios.values())


def not_applicable_verdicts(spec: Spec) -> list[Verdict]:
    """One row per verdict group that ``validation_tasks`` skips for ``spec``.

    Parameters
    ----------
    spec : Spec
        Its hardware sections and scenarios decide which groups apply.

    Returns
    -------
    list of Verdict
        Rows with ``status = "not_applicable"``, each with the reason (a
        missing ``[motor]``, ``[brake]`` or ``[encoder]``, Coulomb friction,
        no scenario of the kind the paper's experiments need); empty when
        every group applies.
    """
    dev = spec.device
    out: list[Verdict] = []
    if spec.motor is None and spec.brake is not None:
        for name in ("linear response and stability limit of the sampled wall", "passivity of the sampled wall"):
            out.append(not_applicable(name, "a [brake] and no [motor]: a passive-only device renders no sampled "
                                      "spring (Colgate & Schenkel's loop needs an active actuator)"))
        out.append(not_applicable("saturation limit cycle (describing function)", "no [motor]: nothing saturates"))
    elif dev.coulomb > 0:
        out.append(not_applicable("saturation limit cycle without friction (describing function)",
                                  f"the device has Coulomb friction ([device] coulomb = {dev.coulomb:g}): "
                                  "the Coulomb + saturation threshold is checked instead"))
    if spec.encoder is None:
        out.append(not_applicable("quantization limit cycles", "no [encoder]: ideal position sensor"))
    elif dev.coulomb > 0:
        out.append(not_applicable("quantization limit cycles without friction",
                                  f"the device has Coulomb friction ([device] coulomb = {dev.coulomb:g}), "
                                  "which the frictionless prediction leaves out"))
    if dev.coulomb == 0:
        out.append(not_applicable("Coulomb-friction growth threshold", "no Coulomb friction in [device]"))
    fig9_twin = _has(spec, (StiffnessBounding, EnergyStiffnessBounding), UnilateralWall) and _has(
        spec, (MotorOnly,), UnilateralWall)
    rubs = spec.brake is not None and spec.brake.residual > 0
    if spec.motor is None or spec.brake is None or not (fig9_twin or rubs):
        out.append(not_applicable("the motor alone is unstable (friction threshold)",
                                  "no [motor]" if spec.motor is None else "no [brake]" if spec.brake is None else
                                  "no stiffness-bounding wall with a motor-only twin and no brake residual: "
                                  "the frictionless saturation cycle above covers the motor alone"))
    hybrid = spec.motor is not None and spec.brake is not None
    missing = "no [brake]" if spec.brake is None else "no [motor]" if spec.motor is None else ""
    if not hybrid or not _has(spec, (EnergyBounding,), ActiveSpring):
        out.append(not_applicable("energy bounding on an active spring",
                                  missing or "no [scenarios] table runs an energy-bounding controller on an "
                                  "active-spring environment"))
    if not hybrid or not _has(spec, (StiffnessBounding, EnergyStiffnessBounding), UnilateralWall):
        out.append(not_applicable("stiffness bounding on a unilateral wall",
                                  missing or "no [scenarios] table runs a stiffness-bounding controller on a "
                                  "unilateral-wall environment"))
    return out
