"""Sweeps of any scenario of a spec: an operator, a controller and an environment, as ``stabkit simulate`` runs them.

The released device against a motor-rendered wall has a scenario of its own
(:func:`stabkit.sweep.scenario.virtual_wall_scenario`: rest, probes, the
describing functions). Every other ``[scenarios.NAME]`` is swept by
:func:`spec_scenario`: each point is the scenario run exactly as
:func:`stabkit.simulation.simulate` runs it with the spec's options, and is
measured from its own summaries.

Measured (one value per point)
------------------------------
*bounded* -- :attr:`~stabkit.simulation.SimResult.stable`: no divergence and
no runaway. *stable* -- bounded **and** no sustained oscillation in the last
quarter of the run (:func:`stabkit.simulation.measure.sustained_oscillation`
above 2 encoder counts, or 5 % of the largest excursion without an encoder:
the rule of ``stabkit validate``'s scenario verdicts). *passive* --
:attr:`~stabkit.simulation.SimResult.passive`: the operator never got back
more energy than it put in; not judged (``passive_known`` False) for a
member that blew up before showing it, and meaningless without an operator.
Also ``min_operator_work`` [J], ``min_motor_energy`` [J], ``min_observer``
[J] (energy bounding and its stiffness-bounded form: the observer's lowest value, eq. 11),
``max_penetration`` [rad] (environments with a surface), ``tail_ptp``
[rad] and, for a spring-damper or unilateral wall rendered by the motor
alone, ``displayed_K``: the least-squares stiffness of the motor's torque
on the penetration and velocity over the samples in contact (what the hand
felt; nan if it never touched). With a brake in the loop the torque against
position is a hysteresis loop (the brake holds on unloading, paper Fig. 9),
which one stiffness does not describe: no ``displayed_K`` there.

Predicted, where an analysis applies (else null, and no agreement)
-------------------------------------------------------------------
*predicted_stable* -- a motor-only controller rendering a (bilateral)
spring-damper wall: K below the exact stability limit of the device's
linear loop (:class:`~stabkit.models.plant.LinearPlant` with the hand's
mass, damping and stiffness, the current loop, the brake's drag and the
delay; :func:`stabkit.analysis.stability.plant_stability_boundary`). Not for
a unilateral wall: it is that loop only while in contact, and *stable*
reads the last quarter of the run, which a push-release spends off the wall
(an untuned 3 kHz axis pushed into walls up to 20 times its limit read
stable there). A brake-only
controller: stable (a brake only dissipates). Nothing for the other
controllers (their loops switch; no linear boundary describes them).

*predicted_passive* -- with an operator only, and only ever True: a bound
says every motion is passive, while the run is one motion, which need not
extract energy where the bound fails (the released wall's sweep adds
imposed motions for that; here there is none). Motor-only spring-damper or
unilateral wall: passive when K is at most the passive limit of the wall
(Colgate & Schenkel 1997, paper eq. 1, with the current loop, fractional
delay and filter: :func:`stabkit.analysis.passivity.passive_K_max`) and
the run starts with the wall unloaded (a wall that starts compressed gives
its stored energy to the operator whatever K), else no prediction. Energy bounding and its
stiffness-bounded form: passive only where the observer of eq. 11 measures
the actuators' port energy, which the guarantee of eq. 11-12 assumes: with
``observer = "displacement"`` (each held torque times the encoder
displacement over its sample, Hannaford & Ryu 2002), no current-loop lag
and no fractional delay, its motor term is minus the motor's work (to the
encoder's resolution) and its brake term at most the brake's dissipation.
With the paper's observer, no prediction: it pairs the torques held over
[kT, (k+1)T) with omega_hat(k), the velocity before kT, and credits a brake
that stops the shaft within the sample at the speed before it engaged (the
bench's energy-bounding scenario with a 5 N m/rad hand: E stays at 0 while
the operator gets 21.5 mJ back; tests/test_energy_bounding_observer.py).
With a lag or a fractional delay the held command is not the torque over
the sample: no prediction either. Stiffness bounding: passive when the stiffness it can
render, ``k_lim`` or a pure spring wall's own K if lower, is at most the
passive limit of a pure spring (eq. 13-14), else no prediction (the bound
does not say the wall is not passive). Brake only: passive. Others:
nothing.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Optional

import numpy as np

from ..models.controllers import BrakeOnly, EnergyBounding, EnergyStiffnessBounding, MotorOnly, StiffnessBounding
from ..models.environment import SpringDamperWall, UnilateralWall
from ..models.operator import NoOperator
from ..simulation.setup import BATCH_PARAMS

__all__ = ["spec_scenario", "measure_scenario", "ScenarioPredictor"]

#: series kept per point for the oscillation test: one sample per this many seconds (at least every sample)
_RECORD_DT = 2.5e-4


def measure_scenario(result: Any, points: Mapping[str, np.ndarray], setup: Any) -> dict:
    """The measurements of a general scenario's points (the module's list), from the chunk's result.

    Parameters
    ----------
    result : SimResult
        The chunk's batched run (series of ``theta`` kept).
    points : dict
        The chunk's batch parameters.
    setup : ScenarioSetup

    Returns
    -------
    dict
        Column name -> 1-D array, one entry per point.
    """
    from ..simulation.measure import sustained_oscillation

    n = int(np.size(result.stable))
    flat = {k: np.asarray(getattr(result, k)).reshape(n) for k in
            ("stable", "passive", "min_operator_work", "min_motor_energy", "min_observer", "max_penetration",
             "tail_ptp")}
    known = (np.ones(n, bool) if result.passive_known is None else np.asarray(result.passive_known).reshape(n))
    q = setup.encoder.quantum if setup.encoder is not None else None
    T = float(result.t[1] - result.t[0]) if result.t is not None and result.t.size > 1 else setup.device.T
    theta = np.asarray(result.series["theta"]).reshape(n, -1)
    osc = np.array([flat["stable"][i] and sustained_oscillation(theta[i], T, q).sustained for i in range(n)])
    out = {"bounded": flat["stable"].astype(bool), "stable": flat["stable"].astype(bool) & ~osc,
           "passive": flat["passive"].astype(bool), "passive_known": known.astype(bool),
           "min_operator_work": flat["min_operator_work"], "min_motor_energy": flat["min_motor_energy"],
           "tail_ptp": flat["tail_ptp"]}
    if isinstance(setup.controller, (EnergyBounding, EnergyStiffnessBounding)):
        out["min_observer"] = flat["min_observer"]
    if hasattr(setup.environment, "theta_w") and not isinstance(setup.environment, SpringDamperWall):
        out["max_penetration"] = flat["max_penetration"]
    if isinstance(setup.environment, (SpringDamperWall, UnilateralWall)) and isinstance(setup.controller, MotorOnly):
        out["displayed_K"] = _displayed_K(result, setup, n, flat["stable"].astype(bool))
    return out


def _displayed_K(result: Any, setup: Any, n: int, alive: np.ndarray) -> np.ndarray:
    """The stiffness the hand felt: least squares of the actuators' torque on the penetration and velocity.

    ``-(tau_m + tau_b) = K_d x + B_d omega`` over the recorded samples in
    contact (``x = side (theta - theta_w) > 0``; every sample for a
    bilateral spring-damper wall); nan for a point that never touched or
    blew up.
    """
    from .scenario import fit_stiffness, fit_sums

    env = setup.environment
    side = float(getattr(env, "side", 1))
    th = np.asarray(result.series["theta"]).reshape(n, -1)
    om = np.asarray(result.series["omega"]).reshape(n, -1) * side
    tau = (np.asarray(result.series["tau_m"]) + np.asarray(result.series["tau_b"])).reshape(n, -1) * side
    theta_w = np.broadcast_to(np.asarray(result.params.get("theta_w", env.theta_w), float), result.batch_shape)
    x = side * (th - theta_w.reshape(n)[:, None])
    if isinstance(env, UnilateralWall):
        x = np.where(x > 0, x, np.nan)
    return np.where(alive, fit_stiffness(*fit_sums(x, om, tau)), np.nan)


def _point(points: Mapping[str, np.ndarray], name: str, default: float, i: int) -> float:
    v = points.get(name)
    return float(default) if v is None else float(np.asarray(v)[i])


@dataclasses.dataclass(frozen=True)
class ScenarioPredictor:
    """``predict(points)`` of a general scenario: the module's predictions, per point (picklable).

    Points differ in batch parameters only (:mod:`stabkit.sweep.plan`): the
    device's T, delay and filter are those of the setup's spec.
    """

    device: Any
    motor: Any
    brake: Any
    operator: Any
    environment: Any
    controller: Any
    velocity_filter_hz: Optional[float]

    def __call__(self, points: Mapping[str, np.ndarray]) -> dict:
        n = len(next(iter(points.values()))) if points else 1
        stable = np.full(n, None, dtype=object)
        passive = np.full(n, None, dtype=object)
        cache: dict = {}
        for i in range(n):
            stable[i], passive[i] = self._one(points, i, cache)
        return {"predicted_stable": stable, "predicted_passive": passive}

    def _one(self, points: Mapping[str, np.ndarray], i: int, cache: dict) -> tuple:
        c, env = self.controller, self.environment
        has_operator = not isinstance(self.operator, NoOperator)
        if type(c) is BrakeOnly:
            return True, (True if has_operator else None)
        linear_wall = (type(c) is MotorOnly and self.motor is not None
                       and isinstance(env, (SpringDamperWall, UnilateralWall)))
        if linear_wall:
            K = _point(points, "K", env.K, i)
            B = _point(points, "B", env.B, i)
            k_max, k_pass = self._wall_limits(points, i, B, cache)
            # one motion can refute passivity, not prove its absence: above the limit, no prediction.
            # A unilateral wall is the linear loop only in contact, and the measured 'stable' reads the last
            # quarter of the run, which the operator may spend off the wall: no stability prediction there.
            stable = bool(K < k_max) if isinstance(env, SpringDamperWall) else None
            return stable, (True if has_operator and K <= k_pass and self._starts_unloaded(points, i) else None)
        if not has_operator:
            return None, None
        if isinstance(c, EnergyBounding) or type(c) is EnergyStiffnessBounding:
            return None, (True if self._observer_is_port_energy(points, i) else None)
        if type(c) is StiffnessBounding:
            from ..analysis.limits import default_k_lim

            own = getattr(c, "k_lim", None)
            b = _point(points, "b", self.device.b, i) + _point(points, "viscous", self._viscous(), i)
            dev = self.device  # the simulator's default bound (analysis.limits.default_k_lim), not a copy of it
            default = float(default_k_lim(_point(points, "b", dev.b, i), dev.T, dev.delay, dev.fractional_delay))
            k_lim = _point(points, "k_lim", default if own is None else own, i)
            if isinstance(env, (SpringDamperWall, UnilateralWall)) and _point(points, "B", env.B, i) == 0:
                k_lim = min(k_lim, _point(points, "K", env.K, i))  # a pure spring below the bound is rendered as is
            limit = self._passive_limit(b, 0.0, _point(points, "current_lag", self._lag(), i), None, cache)
            return None, (True if k_lim <= limit * (1 + 1e-9) else None)  # k_lim may be that limit to rounding
        return None, None

    def _observer_is_port_energy(self, points: Mapping[str, np.ndarray], i: int) -> bool:
        """Does the sec. 4.1 observer measure the energy the actuators gave the shaft at point i?

        Only in its displacement form (each torque held over a sample times
        the encoder's displacement over it), with the motor's torque the held
        command over the whole sample: no current-loop lag, no fractional
        delay (the module's docstring says why the paper's form does not).
        """
        return (getattr(self.controller, "observer", "paper") == "displacement"
                and _point(points, "current_lag", self._lag(), i) == 0 and self.device.fractional_delay == 0)

    def _starts_unloaded(self, points: Mapping[str, np.ndarray], i: int) -> bool:
        """Does the wall hold no energy at t = 0? Passivity counts the operator's work from zero storage
        (:class:`~stabkit.simulation.SimResult` ``passive``: only the initial kinetic energy is allowed), so a
        wall that starts compressed gives its spring energy to the operator whatever its stiffness."""
        env = self.environment
        start = (self.operator.initial_state()[0] if hasattr(self.operator, "initial_state")
                 else getattr(self.operator, "theta0", 0.0))
        x0 = float(getattr(env, "side", 1)) * (_point(points, "theta0", start, i) - _point(points, "theta_w",
                                                                                            env.theta_w, i))
        return x0 == 0.0 if isinstance(env, SpringDamperWall) else x0 <= 0.0

    def _viscous(self) -> float:
        return self.brake.viscous if self.brake is not None else 0.0

    def _lag(self) -> float:
        return self.motor.current_lag if self.motor is not None else 0.0

    def _passive_limit(self, b: float, B: float, lag: float, filt: Optional[float], cache: dict) -> float:
        from ..analysis.passivity import passive_K_max

        key = ("pass", b, B, lag, filt)
        if key not in cache:
            dev = self.device
            cache[key] = passive_K_max(b, B, dev.T, dev.delay, current_lag=lag, fractional_delay=dev.fractional_delay,
                                       velocity_filter_hz=filt)
        return cache[key]

    def _wall_limits(self, points: Mapping[str, np.ndarray], i: int, B: float, cache: dict) -> tuple:
        """(stability limit of the loop with the hand, passive limit of the wall) at point i."""
        from ..analysis.stability import plant_stability_boundary
        from ..models.plant import LinearPlant

        filt = self.velocity_filter_hz if isinstance(self.environment, UnilateralWall) else None
        vals = {k: _point(points, k, d, i) for k, d in (
            ("J", self.device.J), ("b", self.device.b), ("viscous", self._viscous()), ("current_lag", self._lag()),
            ("m_h", getattr(self.operator, "m_h", 0.0) or 0.0), ("b_h", getattr(self.operator, "b_h", 0.0) or 0.0),
            ("k_h", getattr(self.operator, "k_h", 0.0) or 0.0))}
        key = ("wall", B, tuple(vals.values()))
        if key not in cache:
            dev = self.device
            plant = LinearPlant(J=vals["J"] + vals["m_h"], b=vals["b"] + vals["viscous"] + vals["b_h"], T=dev.T,
                                k=vals["k_h"], current_lag=vals["current_lag"], delay=dev.delay,
                                fractional_delay=dev.fractional_delay, velocity_filter_hz=filt)
            k_max = plant_stability_boundary(plant, B, closed_form=False).K_max
            k_pass = self._passive_limit(vals["b"] + vals["viscous"], B, vals["current_lag"], filt, cache)
            cache[key] = (k_max, k_pass)
        return cache[key]


def _sweepable(operator: Any, environment: Any, controller: Any, motor: Any, brake: Any) -> dict:
    """The batch parameters that mean something for these models."""
    names = ["J", "b", "coulomb", "theta0", "omega0"]
    if motor is not None:
        names += ["tau_max", "current_lag"]
    if brake is not None:
        names += ["brake_tau_max", "residual", "viscous"]
    if hasattr(operator, "m_h"):
        names += ["m_h", "b_h", "k_h"]
    if isinstance(environment, (SpringDamperWall, UnilateralWall)):
        names += ["K", "B", "theta_w"]
    elif hasattr(environment, "k1"):
        names += ["k1", "k2", "theta_w"]
    for attr in ("B_brake", "tau_sat", "k_lim", "b_eff"):
        if hasattr(controller, attr):
            names.append(attr)
    return {k: BATCH_PARAMS[k][1] for k in names}


def spec_scenario(spec: Any, name: str) -> Any:
    """The sweep setup of the spec's ``[scenarios.NAME]``, run as :func:`stabkit.simulation.simulate` runs it.

    Parameters
    ----------
    spec : Spec
    name : str
        A scenario of the spec.

    Returns
    -------
    ScenarioSetup
    """
    from .scenario import ScenarioSetup

    sc = spec.scenario(name)
    filt = sc.options.get("velocity_filter_hz")
    predict = ScenarioPredictor(spec.device, spec.motor, spec.brake, sc.operator, sc.environment, sc.controller, filt)
    record = max(1, int(round(_RECORD_DT / spec.device.T)))
    options = {**sc.options, "keep_series": True, "record_every": record}
    return ScenarioSetup(
        name=name, device=spec.device, motor=spec.motor, brake=spec.brake, encoder=spec.encoder,
        operator=sc.operator, environment=sc.environment, controller=sc.controller, duration=sc.duration,
        sweepable=_sweepable(sc.operator, sc.environment, sc.controller, spec.motor, spec.brake),
        predict=predict, measure=measure_scenario, sim_options=options)
