"""What the device renders, in a few numbers: the report's headline box.

For each configuration of the hardware (the motor alone, with the brake's
damping, with stiffness bounding) the largest stiffness rendered passively
and stably, and the limit that binds. The candidates and the choice come
from the analysis layer, :func:`stabkit.analysis.limits.configuration_limits`
and :func:`~stabkit.analysis.limits.binding_limit`, the same call
``stabkit bounds`` prints, so the report and the CLI say the same thing:

* sampling (and delay): passivity of the sampled spring, Colgate & Schenkel
  (1997), paper eq. 1: ``2b/T``, ``2b/((2d+1)T)`` with ``d`` samples of delay
  (printed with ``d`` filled in), ``2b/(T + 2 t_d)`` with a fractional delay
  (Diolaiti et al. 2006);
* exact stability of the isolated device;
* the current loop (listed, not yet computed);
* quantization with Coulomb friction, ``2 f_c/Delta`` (Abbott & Okamura 2005);
* motor saturation: the first-harmonic gain of the saturated spring over the
  Z-width's displacement amplitude ``theta0`` (Gelb & Vander Velde 1968);
* with the brake's damping: the brake as the controller commands it (a held,
  delayed friction limit, :mod:`stabkit.analysis.brake_commanded`) beside the
  ideal damper of the paper's sec. 2;
* with stiffness bounding: the brake's torque over ``theta0``.

Nothing here draws or formats: :mod:`stabkit.report` lays these numbers out.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..analysis.limits import ConfigurationLimits, configuration_limits


@dataclasses.dataclass(frozen=True)
class Headline:
    configurations: tuple[ConfigurationLimits, ...]
    theta0: float
    frequency_hz: float  # where the dynamic range is read (the Z-width's lowest frequency)
    dynamic_range_db: dict[str, float]  # motor / brake / hybrid, absent ones left out
    n_verdicts: int
    n_agree: int
    n_disagree: int
    n_not_applicable: int
    delay: int


def headline(spec: Any, quantization_K_max: float | None, brake_damping: float | None, wall_K: float | None,
             zwidth: Any, verdicts: Any) -> Headline:
    """The headline numbers of ``spec`` (see the module docstring).

    Parameters
    ----------
    spec : Spec
    quantization_K_max : float or None
        Unused: the analysis computes the quantization candidate from the spec (kept for the caller).
    brake_damping : float or None
        Unused: the brake's damping is sized by :func:`~stabkit.analysis.limits.brake_damping_gain`,
        as ``stabkit bounds`` sizes it (kept for the caller).
    wall_K : float or None
        Unused: the spec's stiffest wall, which the analysis finds itself (kept for the caller).
    zwidth : ZWidthResult
        Its ``theta0`` is the displacement of the saturation candidates; its range is shown.
    verdicts : sequence of Verdict
        Counted by status.

    Returns
    -------
    Headline
    """
    theta0 = float(zwidth.theta0)
    configs = configuration_limits(spec, theta0=theta0)  # what `stabkit bounds SPEC` prints
    ranges = {}
    for edge in ("motor", "brake", "hybrid"):
        dr = zwidth.dynamic_range_db(edge)
        if np.isfinite(dr[0]):
            ranges[edge] = float(dr[0])
    status = [v.status for v in verdicts]
    return Headline(configs, theta0, float(zwidth.omega[0] / (2 * math.pi)), ranges, len(status),
                    status.count("agree"), status.count("disagree"), status.count("not_applicable"),
                    spec.device.delay)
