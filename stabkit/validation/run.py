"""Run every verdict a spec supports (``stabkit validate``, the report's table).

What runs depends on what the spec has:

* always (a ``[device]`` is enough): the linear simulation against
  python-control, the simulated stability limit against the exact boundary
  for several B and delays, and passivity below / above ``passive_K_max``;
* with a motor: the saturation limit cycle; with an encoder and no Coulomb
  friction: quantization limit cycles; with Coulomb friction: the friction
  growth threshold (describing functions, section 2 of the paper); with a
  Fig. 9 wall or a brake that rubs (``residual``): the motor alone on that
  wall, released below and above its friction threshold;
* with a motor and a brake: the brake as the brake-damping controller
  commands it, against imposed sinusoids (:mod:`.brake_checks`), for a
  brake-damping controller's gain or the damping sized for the stiffest wall;
* with scenarios: every energy-bounding scenario on an active spring (paired
  with a power-sharing scenario of the same motion, if any) gets the Fig. 8
  verdicts, every stiffness-bounding scenario on a unilateral wall (paired
  with a motor-only scenario on the same wall) the Fig. 9 verdicts.

Simulations of the spec's scenarios are kept (``ValidationRun.runs``) so the
report can draw them without simulating twice.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from ..analysis.stability import plant_stability_boundary, stability_boundary
from ..models.plant import LinearPlant
from ..models.controllers import (BrakeDamping, EnergyBounding, EnergyStiffnessBounding, MotorOnly, PowerSharing,
                                  StiffnessBounding)
from ..models.environment import ActiveSpring, SpringDamperWall, UnilateralWall
from ..errors import SimulationError, SpecError
from ..simulation import simulate
from ..simulation.simulate import WORK_BUDGET
from ..spec import Spec
from ..spec.study import Scenario
from .applicability import not_applicable_verdicts
from .brake_checks import commanded_brake_verdicts
from .limit_cycle_checks import (coulomb_limit_cycle_verdicts, motor_alone_verdicts, quantization_limit_cycle_verdicts,
                                 saturation_limit_cycle_verdicts)
from .linear_checks import forced_response_verdict, stability_limit_verdict
from .paper_checks import energy_bounding_verdicts, stiffness_bounding_verdicts
from .passivity_checks import passivity_verdicts
from .formatting import verdicts_text
from .formatting_html import verdicts_html
from .verdict import Verdict, not_applicable


@dataclasses.dataclass(frozen=True)
class ValidationRun:
    """Verdicts of a spec and the scenario simulations they used."""

    spec: Spec
    verdicts: tuple[Verdict, ...]
    runs: dict[str, Any]

    @property
    def all_agree(self) -> bool:
        """Whether every verdict agrees (a check that does not apply is not a failure)."""
        return all(v.agree for v in self.verdicts)

    def __repr__(self) -> str:
        return verdicts_text(self.verdicts, f"ValidationRun of {self.spec.source}")

    def _repr_pretty_(self, p: Any, cycle: bool) -> None:
        p.text("ValidationRun(...)" if cycle else repr(self))

    def _repr_html_(self) -> str:
        return verdicts_html(self.verdicts, f"ValidationRun of {self.spec.source}")

    def as_dict(self) -> dict[str, Any]:
        """The JSON of ``stabkit validate --json``.

        Returns
        -------
        dict
            ``spec`` (its source), ``all_agree``, ``n_verdicts``,
            ``n_disagree`` and ``verdicts`` (:meth:`Verdict.as_dict
            <stabkit.validation.verdict.Verdict.as_dict>` rows).
        """
        return {
            "spec": self.spec.source,
            "all_agree": self.all_agree,
            "n_verdicts": len(self.verdicts),
            "n_disagree": sum(not v.agree for v in self.verdicts),
            "verdicts": [v.as_dict() for v in self.verdicts],
        }


def run_scenario(spec: Spec, scenario: Scenario, **overrides: Any) -> Any:
    """Simulate one scenario of ``spec`` with its hardware and options.

    Parameters
    ----------
    spec : Spec
        Gives the device, motor, brake and encoder.
    scenario : Scenario
        Gives operator, environment, controller, duration and options.
    **overrides
        Keyword arguments of :func:`stabkit.simulation.simulate` that replace
        the scenario's options.

    Returns
    -------
    SimResult
    """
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
    """The verdict groups the spec supports, as (label, thunk) pairs; thunks fill ``runs``.

    Parameters
    ----------
    spec : Spec
        Its hardware and scenarios decide the groups (module docstring).

    Returns
    -------
    list of (str, callable)
        ``thunk(runs)`` computes the group's verdicts (a list of Verdict);
        ``runs`` is a dict of scenario simulations by name, which a thunk
        reads and adds to, so that scenarios are simulated once.
    """
    dev = spec.device
    d = dev.delay
    tasks: list[tuple[str, Callable[[dict[str, Any]], list[Verdict]]]] = []
    # A reference damping for the B values: the device's own, or (b = 0) that of
    # a bench-like delta = bT/J = 0.005, so the cases stay distinct.
    b_ref = dev.b if dev.b > 0 else 0.005 * dev.J / dev.T
    # the linear loop of the spec's hardware: current loop, brake drag, fractional delay
    hw = {"motor": spec.motor, "brake": spec.brake}
    K_stab = plant_stability_boundary(LinearPlant.of(dev, spec.motor, spec.brake)).K_max
    K_lin = 0.8 * K_stab if K_stab > 0 else b_ref / dev.T
    # a brake-only device renders no sampled spring (not_applicable_verdicts); a bare [device] is
    # analysed with an ideal motor
    if spec.motor is not None or spec.brake is None:
        tasks.append(("linear response", lambda runs: [forced_response_verdict(dev, K_lin, 0.2 * b_ref, d, **hw)]))
        for B, dd in ((0.0, d), (0.5 * b_ref, d), (-0.3 * b_ref, d), (0.5 * b_ref, d + 1)):
            tasks.append((f"stability limit B={B:g} d={dd}",
                          lambda runs, B=B, dd=dd: [stability_limit_verdict(dev, B, dd, **hw)]))
        for B in (0.0, 0.3 * dev.b):
            tasks.append((f"passivity B={B:g}", lambda runs, B=B: passivity_verdicts(dev, B, motor=spec.motor,
                                                                                        brake=spec.brake)))
    # the limit-cycle checks simulate the motor (with its current loop) without the brake
    K_max = stability_boundary(dev.J, dev.b, dev.T, B=0.0, delay=d, fractional_delay=dev.fractional_delay,
                               current_lag=spec.motor.current_lag if spec.motor is not None else 0.0).K_max
    if K_max <= 0:  # b = 0: no K > 0 is stable, so there is no stiffness near the boundary to test at
        why = (f"the mechanism alone (b = {dev.b:g}, without the brake) renders no K > 0 stably: "
               "no test stiffness relative to K_max")
        names = (["saturation limit cycle"] if spec.motor is not None and dev.coulomb == 0 else []) + (
            ["quantization limit cycles"] if spec.encoder is not None and dev.coulomb == 0 else []) + (
            ["Coulomb threshold cycle"] if dev.coulomb > 0 else [])
        tasks.append(("limit cycles", lambda runs: [not_applicable(n, why) for n in names]))
    if K_max > 0 and spec.motor is not None and dev.coulomb == 0:  # with friction: the Coulomb + saturation cycle
        tasks.append(("saturation limit cycle",
                      lambda runs: saturation_limit_cycle_verdicts(dev, 1.6 * K_max, spec.motor)))
    if K_max > 0 and spec.encoder is not None and dev.coulomb == 0:
        tasks.append(("quantization limit cycles",
                      lambda runs: quantization_limit_cycle_verdicts(dev, spec.encoder, 0.94 * K_max, motor=spec.motor)))
    if K_max > 0 and dev.coulomb > 0:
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
            _get(runs, eb), _get(runs, ps), spec.motor.tau_max, dev.T, dev.delay, dev.fractional_delay,
            getattr(eb.controller, "observer", "paper"), getattr(eb.environment, "side", 1),
            ps.options.get("velocity_filter_hz") if ps is not None else None)))
    for sb, mo in fig9:
        env = sb.environment
        resolution = spec.encoder.resolution if spec.encoder else None
        # the motor-only twin's "unstable" claim is made by motor_alone_verdicts below, with its friction threshold
        tasks.append((f"Fig. 9: {sb.name}", lambda runs, sb=sb, env=env, res=resolution: stiffness_bounding_verdicts(
            _get(runs, sb), None, env.K, _controller_k_lim(sb.controller, dev), env.theta_w, res,
            spec.brake.tau_max, dev.delay)))
    walls = sorted({sb.environment.K for sb, mo in fig9 if mo is not None})
    if spec.motor is not None and not walls and spec.brake is not None and spec.brake.residual > 0:
        b_all = dev.b + spec.brake.viscous
        walls = [1.6 * stability_boundary(dev.J, b_all, dev.T, B=0.0, delay=d).K_max]
    for K_w in walls:
        tasks.append((f"motor alone K={K_w:g}", lambda runs, K_w=K_w: motor_alone_verdicts(
            dev, spec.motor, K_w, spec.brake, spec.encoder)))
    B_cmd = _commanded_brake_gain(spec)
    if B_cmd:
        tasks.append(("brake as commanded", lambda runs: commanded_brake_verdicts(dev, spec.brake, B_cmd)))
    tasks.append(("not applicable", lambda runs: not_applicable_verdicts(spec)))
    q = spec.encoder.resolution if spec.encoder is not None else None
    for sc in spec.scenarios.values():
        tasks.append((f"scenario {sc.name}", lambda runs, sc=sc: [_bounded_verdict(sc, _get(runs, sc), q,
                                                                                    _linear_limit(spec, sc))]))
    return tasks


def _commanded_brake_gain(spec: Spec) -> float | None:
    """The brake-damping gain to judge (:func:`stabkit.analysis.limits.brake_damping_gain`: a brake-damping
    controller's own, else the damping sized for the stiffest wall, as the headline sizes it); None without
    a motor and a brake, or when no damping is needed."""
    from ..analysis.limits import brake_damping_gain

    if spec.motor is None or spec.brake is None:
        return None
    B = brake_damping_gain(spec)[0]
    return B if B > 0 else None


def _controller_k_lim(controller: Any, dev: Any) -> float:
    """The stiffness bound the controller applies: its own, or the simulator's default
    (:func:`stabkit.analysis.limits.default_k_lim`, the passive limit of a pure spring with the
    device's delay; 2b/T for d = 0)."""
    from ..analysis.limits import default_k_lim

    own = getattr(controller, "k_lim", None)
    return float(own) if own is not None else float(default_k_lim(dev.b, dev.T, dev.delay, dev.fractional_delay))


def _linear_limit(spec: Spec, sc: Scenario) -> tuple[float, float, str] | None:
    """(K_max, its crossing frequency [Hz], what loop) of a linear wall scenario, None for any other.

    A wall rendered by the motor alone, or by the motor with the brake-damping
    controller's ``B_brake`` taken as an ideal physical damper added to b
    (paper sec. 2; its command is in fact a filtered, delayed, held friction
    limit, :mod:`stabkit.analysis.brake_commanded`, so this is the first
    approximation), in the device's loop: current loop, delays, brake drag, and the
    scenario's operator where it is a linear one (an impedance operator's mass,
    damping and grip stiffness hold the handle while it presses the wall).
    """
    env = sc.environment
    if spec.motor is None or not isinstance(env, (SpringDamperWall, UnilateralWall)):
        return None
    if _is(sc.controller, MotorOnly):
        extra, what = 0.0, "the device's loop"
    elif _is(sc.controller, BrakeDamping) and spec.brake is not None:
        extra = float(sc.controller.B_brake)
        what = f"the device's loop with the brake as an ideal damper B_brake = {extra:g}"
    else:
        return None
    filt = sc.options.get("velocity_filter_hz") if isinstance(env, UnilateralWall) else None
    plant = LinearPlant.of(spec.device, spec.motor, spec.brake, operator=sc.operator, velocity_filter_hz=filt)
    if plant.J > spec.device.J:
        what += " and the operator's mass, damping and grip"
    if extra:
        plant = dataclasses.replace(plant, b=plant.b + extra)
    r = plant_stability_boundary(plant, env.B, closed_form=False)
    return r.K_max, r.omega_cross / (2 * math.pi), what


def _bounded_verdict(sc: Scenario, res: Any, quantum: float | None = None,
                     limit: tuple[float, float, str] | None = None) -> Verdict:
    """Every scenario must simulate to the end without diverging and without a sustained oscillation.

    ``SimResult.stable`` only says no state crossed the divergence limits: a
    cycle bounded by the motor's saturation passes it. The tail of each
    member is also read by :func:`~stabkit.simulation.measure.sustained_oscillation`
    (above 2 encoder counts, or 5 % of the largest excursion without an encoder).
    A wall stiffer than its linear stability limit (``limit``, from
    :func:`_linear_limit`) is predicted to oscillate: then only divergence disagrees.
    """
    K_stable, f_cross, loop = limit if limit is not None else (None, math.nan, "")
    env_K = getattr(sc.environment, "K", None)
    unstable = K_stable is not None and env_K is not None and env_K > K_stable
    import numpy as np

    from ..simulation.measure import sustained_oscillation

    ok = bool(np.all(res.stable))
    measured = "bounded to the end" if ok else f"diverged at t = {float(np.min(res.diverged_at)):.4g} s"
    if ok and res.t.size >= 8:
        T = float(res.t[1] - res.t[0])
        osc = [sustained_oscillation(res.member(i)["theta"], T, quantum) for i in range(np.size(res.stable))]
        bad = [o for o in osc if o.sustained]
        if bad:
            ok, o = unstable, bad[0]
            measured = (f"bounded, but a sustained oscillation in the last quarter: {o.amplitude:.3g} rad "
                        f"(half peak-to-peak) at {o.frequency_hz:.4g} Hz")
        else:
            o = max(osc, key=lambda o: o.n_swings)
            measured = (f"bounded to the end, no sustained oscillation ({o.n_swings} swings across "
                        f"+-{o.threshold:.3g} rad in the last quarter)")
    band = "2 encoder counts" if quantum else "5 % of the largest excursion"
    if unstable:
        return Verdict(f"scenario '{sc.name}' runs to the end without diverging", "bounded, oscillating", measured,
                       "no state beyond the divergence limits", ok, "",
                       f"{sc.controller_name} on {sc.environment_name}, {sc.duration:g} s; K = {env_K:g} is above the "
                       f"linear stability limit {K_stable:.4g} of {loop} (lost at {f_cross:.4g} Hz), so a "
                       "(saturation-bounded) oscillation is expected")
    return Verdict(f"scenario '{sc.name}' runs to the end without diverging or a sustained oscillation", "bounded",
                   measured, f"no state beyond the divergence limits; no oscillation above {band} in the last quarter",
                   ok, "", f"{sc.controller_name} on {sc.environment_name}, {sc.duration:g} s")


#: Sub-steps per sample above which a validation is refused: its simulations would take hours
#: (the bench, b T / J = 0.005, needs 1; J = 1e-9 on it needs 1000).
VALIDATE_MAX_SUBSTEPS = 64
#: Work of all the validation's simulations together [sub-steps x samples x members]: the bench
#: needs 2.5e7 (about a minute on 2 cores), this allows 40 times that.
VALIDATE_MAX_WORK = 1e9


def _substeps_needed(spec: Spec) -> tuple[int, float]:
    """Sub-steps per sample the simulator takes for the device (with friction: |eig(M)| T <= 0.5)."""
    import numpy as np

    from ..simulation import linear as L

    dev = spec.device
    lag = spec.motor.current_lag if spec.motor is not None else 0.0
    visc = spec.brake.viscous if spec.brake is not None else 0.0
    M, _ = L.system_matrices(np.array([dev.J]), np.array([dev.b + visc]), np.array([0.0]),
                             np.array([1.0 / lag if lag > 0 else 0.0]))
    rho = L.spectral_step(M, dev.T)
    return max(1, math.ceil(rho / 0.5)), rho


def check_practical(spec: Spec) -> None:
    """Refuse (SpecError naming ``[device] J``) a device whose sub-stepping makes validation impractical.

    The rule: at most :data:`VALIDATE_MAX_SUBSTEPS` sub-steps per sample,
    i.e. ``|eig| T <= 32`` (``(b + brake viscous) T / J <= 32`` and
    ``T / current_lag <= 32``); the validation's work grows with it.

    Parameters
    ----------
    spec : Spec
        Its device, the motor's current lag and the brake's viscous part.

    Raises
    ------
    SpecError
        More than ``VALIDATE_MAX_SUBSTEPS`` sub-steps per sample.
    """
    N, rho = _substeps_needed(spec)
    if N > VALIDATE_MAX_SUBSTEPS:
        dev = spec.device
        raise SpecError(spec.source, "device",
                        f"J = {dev.J:g} kg m^2: with b = {dev.b:g} N m s/rad and T = {dev.T:g} s the simulator needs "
                        f"{N} sub-steps per sample (|eig| T = {rho:.3g}), about {N * 2.5e7:.2g} sub-steps for the "
                        f"validation ({N} times the bench's, hours); validate accepts at most "
                        f"{VALIDATE_MAX_SUBSTEPS} (|eig| T <= {VALIDATE_MAX_SUBSTEPS // 2}): a larger J or a shorter T")


def validate(spec: Spec, progress: bool = False, runs: dict[str, Any] | None = None) -> ValidationRun:
    """Run every verdict ``spec`` supports; ``progress`` shows a tqdm bar on stderr.

    Refused up front when the device needs too many sub-steps
    (:func:`check_practical`); each simulation is checked against the memory
    limit and the remaining work budget (:data:`VALIDATE_MAX_WORK`) before it
    allocates, and a refusal names ``[device] T`` (or ``J``) of the spec.
    With a CPU idle, a forked child shares the verdict groups
    (:func:`stabkit.validation.warmup.share_tasks`); the verdicts, their
    order and ``runs`` are those of one process.

    Parameters
    ----------
    spec : Spec
    progress : bool
        Show a progress bar on stderr.
    runs : dict, optional
        Scenario simulations already made (by name); the ones made here are
        added to it, so that the report can reuse them.

    Returns
    -------
    ValidationRun
        ``verdicts``, ``all_agree``, ``as_dict()``; shown as a table in a notebook.
    """
    return validate_beside(spec, None, progress, runs)[0]


def validate_beside(spec: Spec, beside: Callable[[], Any] | None, progress: bool = False,
                    runs: dict[str, Any] | None = None) -> tuple[ValidationRun, tuple[bool, Any]]:
    """:func:`validate`, with ``beside()`` computed first by the forked child that shares the verdict groups.

    Parameters
    ----------
    spec : Spec
    beside : callable or None
        Independent work for the child before its first group (the report's analyses).
    progress : bool
    runs : dict, optional
        As :func:`validate`'s.

    Returns
    -------
    (ValidationRun, (bool, object))
        The validation, and ``(True, beside())`` from the child, or ``(False, None)``
        when no child computed it (none started, or it failed): then compute it here.
    """
    from . import warmup

    check_practical(spec)
    tasks = validation_tasks(spec)
    runs = {} if runs is None else runs
    local = _Touched(runs)  # each process's own: the child's is its copy at the fork
    shared = warmup.can_fork()
    if shared:  # what both processes need, loaded once before the fork
        _import_control()
        warmup.preload()
    # the budget shared with the child when there is one (one process's budget either way)
    budget = warmup.SharedBudget(VALIDATE_MAX_WORK) if shared else [VALIDATE_MAX_WORK]
    token = WORK_BUDGET.set(budget)
    try:
        with warmup.fewer_collections():
            done, head = _run_tasks(spec, tasks, local, progress, beside)
    finally:
        WORK_BUDGET.reset(token)
    # the scenario runs in the order one process adds them: by group, each in the order it asks for them
    for i in range(len(tasks)):
        for name, res in done[i][1]:
            runs.setdefault(name, res)
    verdicts = tuple(v for i in range(len(tasks)) for v in done[i][0])
    return ValidationRun(spec, verdicts, runs), head


def _import_control() -> None:
    """python-control, imported before a fork so that the child inherits it (the cross-checks need it)."""
    try:
        import control  # noqa: F401 - imported for its side effect, the module cache
    except ImportError:  # the checks that need it say so themselves
        pass


class _Touched(dict):
    """Scenario runs by name that lists the names a verdict group asks for (``in``, ``[]``), in order."""

    def __init__(self, *a: Any) -> None:
        super().__init__(*a)
        self.asked: list[str] = []

    def __contains__(self, name: object) -> bool:
        self._ask(name)
        return super().__contains__(name)

    def __getitem__(self, name: str) -> Any:
        self._ask(name)
        return super().__getitem__(name)

    def _ask(self, name: Any) -> None:
        if name not in self.asked:
            self.asked.append(name)


def _run_tasks(spec: Spec, tasks: list, local: _Touched, progress: bool,
               beside: Callable[[], Any] | None) -> tuple[dict[int, tuple[list, list]], tuple[bool, Any]]:
    """Every group's (verdicts, scenario runs it used), by index; shared with a forked child if one helps."""
    from . import warmup

    def run(i: int) -> tuple[list, list]:
        return _run_group(spec, *tasks[i], local)

    share = warmup.share_tasks(len(tasks), run, beside)
    order = iter(range(len(tasks)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), desc="validating", unit="check", leave=False)
    done: dict[int, tuple[list, list]] = {}
    head: tuple[bool, Any] = (False, None)
    try:
        while (i := share.claim() if share is not None else next(order, None)) is not None:
            if bar is not None:
                bar.set_postfix_str(tasks[i][0])
            done[i] = run(i)
            if bar is not None:
                bar.update(1)
        if share is not None:
            head, theirs = share.result()
            share = None
            done.update(theirs)
            if bar is not None:
                bar.update(len(theirs))
        for i in range(len(tasks)):  # the groups a failed child left
            if i not in done:
                done[i] = run(i)
    except BaseException:
        if share is not None:
            share.stop()
        raise
    finally:
        if bar is not None:
            bar.close()
    return done, head


def _run_group(spec: Spec, label: str, thunk: Callable[[dict[str, Any]], list[Verdict]],
               runs: _Touched) -> tuple[list, list]:
    """One verdict group: its verdicts and the scenario runs it asked for; a work refusal names the spec field."""
    runs.asked = []
    try:
        verdicts = thunk(runs)
    except SimulationError as exc:
        field = getattr(exc, "field", None)
        if field is None:
            raise
        dev = spec.device
        what = (f"J = {dev.J:g} kg m^2" if field == "substeps" else f"T = {dev.T:g} s")
        raise SpecError(spec.source, "device", f"{what}: the validation's '{label}' cannot run: "
                        f"{str(exc).split(': ', 1)[1].split('; use ')[0]}; a longer T or a larger J") from None
    used = [(name, dict.__getitem__(runs, name)) for name in runs.asked if dict.__contains__(runs, name)]
    return list(verdicts), used
