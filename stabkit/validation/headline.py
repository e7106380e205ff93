"""What the device renders, in a few numbers: the report's headline box.

For each configuration of the hardware (the motor alone, the motor with the
brake as a physical damper, stiffness bounding) the largest stiffness that
is both passive and stable, and the limit that binds, chosen as the smallest
of the candidate limits computed by the analysis modules:

* passivity of the sampled spring, Colgate & Schenkel (1997), paper eq. 1:
  ``2b/T``, ``2b/((2d+1)T)`` with ``d`` samples of delay (:func:`passive_K_max`);
* exact stability of the isolated device (:func:`stability_boundary`);
* quantization with Coulomb friction, ``2 f_c/Delta`` (Abbott & Okamura 2005);
* the motor's torque over the displacement amplitude ``theta0`` of the
  Z-width: the first-harmonic gain of the saturated spring (Gelb & Vander
  Velde 1968), as :func:`stabkit.analysis.zwidth.zwidth` uses it.

With the brake as damper, its damping ``B_brake`` is the least that makes the
spec's stiffest wall passive (paper sec. 2, ``b + B_brake > TK/2``). With
stiffness bounding the motor's share is the controller's ``k_lim`` (its own
parameter, or the passive bound) and the brake renders the rest while
compressing; the brake's torque ``tau_b`` then binds. Nothing here draws or
formats: :mod:`stabkit.report` lays these numbers out.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..analysis.describing import saturation_df
from ..analysis.passivity import passive_K_max
from ..analysis.stability import stability_boundary
from ..models.controllers import StiffnessBounding

_TINY = np.finfo(float).tiny


@dataclasses.dataclass(frozen=True)
class Limit:
    """One candidate limit on the stiffness [N m/rad]."""

    key: str  # passivity / stability / quantization / saturation / brake
    label: str
    formula: str
    K: float


@dataclasses.dataclass(frozen=True)
class Configuration:
    """One way of using the hardware, and what it renders."""

    name: str
    applies: bool
    reason: str = ""  # why it does not apply
    limits: tuple[Limit, ...] = ()
    small_K: float | None = None  # largest passive and stable K at small displacements
    small_binding: Limit | None = None
    binding: Limit | None = None  # smallest limit, saturation over theta0 included
    facts: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Headline:
    configurations: tuple[Configuration, ...]
    theta0: float
    frequency_hz: float  # where the dynamic range is read (the Z-width's lowest frequency)
    dynamic_range_db: dict[str, float]  # motor / brake / hybrid, absent ones left out
    n_verdicts: int
    n_agree: int
    n_disagree: int
    n_not_applicable: int
    delay: int


def _passivity_formula(d: int, brake: bool = False) -> str:
    b = "2(b + B_brake)" if brake else "2b"
    return f"{b}/T" if d == 0 else f"{b}/((2d+1)T)"


def _saturated(K: float, theta0: float, tau_max: float) -> float:
    """First-harmonic gain of a spring K saturating at tau_max, at amplitude theta0."""
    if not (math.isfinite(K) and K > 0):
        return 0.0
    with np.errstate(over="ignore"):
        return K * float(np.real(saturation_df(max(K * theta0, _TINY), tau_max)))


def _linear_limits(spec: Any, b_total: float, quant: float | None, brake: bool) -> list[Limit]:
    dev = spec.device
    d = dev.delay
    out = [Limit("passivity", "passivity (Colgate–Schenkel)", _passivity_formula(d, brake),
                 passive_K_max(b_total, 0.0, dev.T, d)),
           Limit("stability", "exact stability of the isolated device", "",
                 stability_boundary(dev.J, b_total, dev.T, B=0.0, delay=d).K_max)]
    if quant is not None:
        out.append(Limit("quantization", "quantization with Coulomb friction (Abbott & Okamura)", "2f_c/Δ", quant))
    return out


def _motor_config(name: str, spec: Any, b_total: float, quant: float | None, theta0: float, brake: bool,
                  facts: dict[str, float]) -> Configuration:
    lin = _linear_limits(spec, b_total, quant, brake)
    small = min(lin, key=lambda x: x.K)
    tau = spec.motor.tau_max
    sat = Limit("saturation", "motor torque τ_max over ±θ0", "K N_sat(K θ0)", _saturated(small.K, theta0, tau))
    limits = tuple(lin) + (sat,)
    facts = dict(facts, tau_max=tau, theta_linear=tau / small.K if small.K > 0 else math.inf)
    return Configuration(name, True, "", limits, small.K, small, min(limits, key=lambda x: x.K), facts)


def _stiffness_bounding_k_lim(spec: Any) -> tuple[float, str]:
    for c in spec.controllers.values():
        if isinstance(c, StiffnessBounding) and c.k_lim is not None:
            return float(c.k_lim), "the controller's k_lim"
    dev = spec.device
    return passive_K_max(dev.b, 0.0, dev.T, dev.delay), _passivity_formula(dev.delay)


def _stiffness_bounding_tau_sat(spec: Any) -> float | None:
    for c in spec.controllers.values():
        if isinstance(c, StiffnessBounding) and getattr(c, "tau_sat", None) is not None:
            return float(c.tau_sat)
    return None


def headline(spec: Any, quantization_K_max: float | None, brake_damping: float | None, wall_K: float | None,
             zwidth: Any, verdicts: Any) -> Headline:
    """The headline numbers of ``spec`` (see the module docstring)."""
    dev = spec.device
    theta0 = float(zwidth.theta0)
    motor, brake = spec.motor, spec.brake
    configs = []
    viscous = brake.viscous if brake is not None else 0.0
    if motor is None:
        configs.append(Configuration("motor alone", False, "no [motor]: a passive-only device renders no spring"))
    else:
        configs.append(_motor_config("motor alone", spec, dev.b + viscous, quantization_K_max, theta0, False, {}))
    if motor is None or brake is None:
        configs.append(Configuration("with the brake as damper", False,
                                     "no [brake]" if brake is None else "no [motor] to render the spring"))
    elif not brake_damping:
        why = ("no wall in the spec to size the brake's damping for" if wall_K is None else
               "the device's own damping already makes the spec's stiffest wall passive")
        configs.append(Configuration("with the brake as damper", False, why))
    else:
        facts = {"B_brake": brake_damping, "omega_max": brake.tau_max / brake_damping, "wall_K": wall_K or math.nan}
        configs.append(_motor_config("with the brake as damper", spec, dev.b + viscous + brake_damping,
                                     quantization_K_max, theta0, True, facts))
    if motor is None or brake is None:
        configs.append(Configuration("with stiffness bounding", False,
                                     "needs both a motor and a brake" + (" (no [brake])" if brake is None else " (no [motor])")))
    else:
        k_lim, source = _stiffness_bounding_k_lim(spec)
        tau_m = _stiffness_bounding_tau_sat(spec) or motor.tau_max  # where the motor's share stops growing
        # peak torques over ±θ0: the motor's share k_lim θ clipped at tau_m, the brake's at most τ_b
        k_motor = min(k_lim, tau_m / theta0)
        K_brake = brake.tau_max / theta0
        lim = Limit("brake", "brake torque τ_b over ±θ0", "min(k_lim, τ_max/θ0) + τ_b/θ0", k_motor + K_brake)
        facts = {"k_lim": k_lim, "k_motor": k_motor, "K_brake": K_brake, "tau_b": brake.tau_max,
                 "wall_K": wall_K or math.nan}
        if wall_K and wall_K > k_lim:
            # where the brake's share K θ - min(k_lim θ, tau_m) reaches τ_b: it grows with θ and is at
            # least (K - k_lim) θ and K θ - tau_m, so its root is the smaller of the two roots
            facts["theta_brake"] = min(brake.tau_max / (wall_K - k_lim), (brake.tau_max + tau_m) / wall_K)
        configs.append(Configuration("with stiffness bounding", True, source, (lim,), math.inf, None, lim, facts))
    ranges = {}
    for edge in ("motor", "brake", "hybrid"):
        dr = zwidth.dynamic_range_db(edge)
        if np.isfinite(dr[0]):
            ranges[edge] = float(dr[0])
    status = [v.status for v in verdicts]
    return Headline(tuple(configs), theta0, float(zwidth.omega[0] / (2 * math.pi)), ranges, len(status),
                    status.count("agree"), status.count("disagree"), status.count("not_applicable"), dev.delay)
