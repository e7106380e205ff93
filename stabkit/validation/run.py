"""Run every verdict a spec supports (``stabkit validate``, the report's table).

What runs depends on what the spec has:

* always (a ``[device]`` is enough): the linear simulation against
  python-control, the simulated stability limit against the exact boundary
  for several B and delays, and passivity below / above ``passive_K_max``;
* with a motor: the saturation limit cycle; with an encoder and no Coulomb
  friction: quantization limit cycles; with Coulomb friction: the friction
  growth threshold (describing functions, section 2 of the paper);
* with scenarios: every energy-bounding scenario on an active spring (paired
  with a power-sharing scenario of the same motion, if any) gets the Fig. 8
  verdicts, every stiffness-bounding scenario on a unilateral wall (paired
  with a motor-only scenario on the same wall) the Fig. 9 verdicts.

Simulations of the spec's scenarios are kept (``ValidationRun.runs``) so the
report can draw them without simulating twice.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable

from ..analysis.stability import stability_boundary
from ..models.controllers import EnergyBounding, EnergyStiffnessBounding, MotorOnly, PowerSharing, StiffnessBounding
from ..models.environment import ActiveSpring, UnilateralWall
from ..simulation import simulate
from ..spec import Spec
from ..spec.study import Scenario
from .applicability import not_applicable_verdicts
from .limit_cycle_checks import (coulomb_limit_cycle_verdicts, quantization_limit_cycle_verdicts,
                                 saturation_limit_cycle_verdicts)
from .linear_checks import forced_response_verdict, stability_limit_verdict
from .paper_checks import energy_bounding_verdicts, stiffness_bounding_verdicts
from .passivity_checks import passivity_verdicts
from .verdict import Verdict


@dataclasses.dataclass(frozen=True)
class ValidationRun:
    """Verdicts of a spec and the scenario simulations they used."""

    spec: Spec
    verdicts: tuple[Verdict, ...]
    runs: dict[str, Any]

    @property
    def all_agree(self) -> bool:
        return all(v.agree for v in self.verdicts)

    def _repr_html_(self) -> str:
        from ..report.render import render_verdicts_html  # presentation only, imported lazily

        return render_verdicts_html(self.verdicts)

    def as_dict(self) -> dict[str, Any]:
        return {
            "spec": self.spec.source,
            "all_agree": self.all_agree,
            "n_verdicts": len(self.verdicts),
            "n_disagree": sum(not v.agree for v in self.verdicts),
            "verdicts": [v.as_dict() for v in self.verdicts],
        }


def run_scenario(spec: Spec, scenario: Scenario, **overrides: Any) -> Any:
    """Simulate one scenario of ``spec`` with its hardware and options."""
    kw = dict(scenario.options)
    kw.update(overrides)
    return simulate(spec.device, spec.motor, spec.brake, spec.encoder, scenario.operator, scenario.environment,
                    scenario.controller, scenario.duration, **kw)


def _is(controller: Any, *classes: type) -> bool:
    return type(controller) in classes


def _paper_groups(spec: Spec) -> tuple[list[tuple[Scenario, Scenario | None]], list[tuple[Scenario, Scenario | None]]]:
    fig8, fig9 = [], []
    scen = list(spec.scenarios.values())
    for s in scen:
        if _is(s.controller, EnergyBounding) and isinstance(s.environment, ActiveSpring) and spec.brake and spec.motor:
            twin = next((o for o in scen if _is(o.controller, PowerSharing) and o.environment_name == s.environment_name
                         and o.operator_name == s.operator_name), None)
            fig8.append((s, twin))
        if (_is(s.controller, StiffnessBounding, EnergyStiffnessBounding) and isinstance(s.environment, UnilateralWall)
                and spec.brake and spec.motor):
            twin = next((o for o in scen if _is(o.controller, MotorOnly) and o.environment_name == s.environment_name), None)
            fig9.append((s, twin))
    return fig8, fig9


def validation_tasks(spec: Spec) -> list[tuple[str, Callable[[dict[str, Any]], list[Verdict]]]]:
    """The verdict groups the spec supports, as (label, thunk) pairs; thunks fill ``runs``."""
    dev = spec.device
    d = dev.delay
    tasks: list[tuple[str, Callable[[dict[str, Any]], list[Verdict]]]] = []
    # A reference damping for the B values: the device's own, or (b = 0) that of
    # a bench-like delta = bT/J = 0.005, so the cases stay distinct.
    b_ref = dev.b if dev.b > 0 else 0.005 * dev.J / dev.T
    K_stab = stability_boundary(dev.J, dev.b, dev.T, B=0.0, delay=d).K_max
    K_lin = 0.8 * K_stab if K_stab > 0 else b_ref / dev.T
    tasks.append(("linear response", lambda runs: [forced_response_verdict(dev, K_lin, 0.2 * b_ref, d)]))
    for B, dd in ((0.0, d), (0.5 * b_ref, d), (-0.3 * b_ref, d), (0.5 * b_ref, d + 1)):
        tasks.append((f"stability limit B={B:g} d={dd}", lambda runs, B=B, dd=dd: [stability_limit_verdict(dev, B, dd)]))
    for B in (0.0, 0.3 * dev.b):
        tasks.append((f"passivity B={B:g}", lambda runs, B=B: passivity_verdicts(dev, B)))
    K_max = stability_boundary(dev.J, dev.b, dev.T, B=0.0, delay=d).K_max
    if spec.motor is not None and dev.coulomb == 0:  # with friction: the Coulomb + saturation cycle below
        tasks.append(("saturation limit cycle",
                      lambda runs: saturation_limit_cycle_verdicts(dev, 1.6 * K_max, spec.motor)))
    if spec.encoder is not None and dev.coulomb == 0:
        tasks.append(("quantization limit cycles",
                      lambda runs: quantization_limit_cycle_verdicts(dev, spec.encoder, 0.94 * K_max, motor=spec.motor)))
    if dev.coulomb > 0:
        tasks.append(("Coulomb threshold",
                      lambda runs: coulomb_limit_cycle_verdicts(dev, 1.5 * K_max, dev.coulomb, motor=spec.motor)))
    fig8, fig9 = _paper_groups(spec)

    def _get(runs: dict[str, Any], s: Scenario | None) -> Any:
        if s is None:
            return None
        if s.name not in runs:
            runs[s.name] = run_scenario(spec, s)
        return runs[s.name]

    for eb, ps in fig8:
        tasks.append((f"Fig. 8: {eb.name}", lambda runs, eb=eb, ps=ps: energy_bounding_verdicts(
            _get(runs, eb), _get(runs, ps), spec.motor.tau_max, dev.T)))
    for sb, mo in fig9:
        env = sb.environment
        resolution = spec.encoder.resolution if spec.encoder else None
        tasks.append((f"Fig. 9: {sb.name}", lambda runs, sb=sb, mo=mo, env=env, res=resolution: stiffness_bounding_verdicts(
            _get(runs, sb), _get(runs, mo), env.K, _controller_k_lim(sb.controller, dev), env.theta_w, res,
            spec.brake.tau_max, dev.delay)))
    tasks.append(("not applicable", lambda runs: not_applicable_verdicts(spec)))
    for sc in spec.scenarios.values():
        tasks.append((f"scenario {sc.name}", lambda runs, sc=sc: [_bounded_verdict(sc, _get(runs, sc))]))
    return tasks


def _controller_k_lim(controller: Any, dev: Any) -> float:
    """The stiffness bound the controller applies: its own, or the passive limit of a
    pure spring with the device's delay (Colgate & Schenkel 1997), 2b/T for d = 0."""
    from ..analysis.passivity import passive_K_max

    own = getattr(controller, "k_lim", None)
    return float(own) if own is not None else passive_K_max(dev.b, 0.0, dev.T, dev.delay)


def _bounded_verdict(sc: Scenario, res: Any) -> Verdict:
    """Every scenario must at least simulate to the end without diverging."""
    import numpy as np

    ok = bool(np.all(res.stable))
    measured = "bounded to the end" if ok else f"diverged at t = {float(np.min(res.diverged_at)):.4g} s"
    return Verdict(f"scenario '{sc.name}' runs to the end without diverging", "bounded", measured,
                   "no state beyond the divergence limits", ok, "",
                   f"{sc.controller_name} on {sc.environment_name}, {sc.duration:g} s")


def validate(spec: Spec, progress: bool = False, runs: dict[str, Any] | None = None) -> ValidationRun:
    """Run every verdict ``spec`` supports; ``progress`` shows a tqdm bar on stderr."""
    tasks = validation_tasks(spec)
    runs = {} if runs is None else runs
    verdicts: list[Verdict] = []
    iterator: Iterable = tasks
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(tasks, desc="validating", unit="check", leave=False)
        iterator = bar
    for label, thunk in iterator:
        if bar is not None:
            bar.set_postfix_str(label)
        verdicts.extend(thunk(runs))
    return ValidationRun(spec, tuple(verdicts), runs)
