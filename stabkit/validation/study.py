"""Everything the report shows, computed once: analyses, simulations, verdicts.

``run_study(spec)`` is the only place where the report's numbers are
computed; :mod:`stabkit.report` only lays them out (docs/architecture.md:
the report code computes nothing).
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from ..analysis.bounds import DeviceBounds, device_bounds
from ..analysis.limit_cycles import predict_limit_cycles, wall_saturation_loop
from ..analysis.passivity import passive_K_max
from ..analysis.regions import nyquist_regions
from ..analysis.stability import stability_boundary, stability_region
from ..analysis.transfer import wall_tf
from ..analysis.zwidth import zwidth
from ..models.environment import SpringDamperWall, UnilateralWall
from ..spec import Spec
from .headline import Headline, headline
from .run import ValidationRun, validate_beside


@dataclasses.dataclass(frozen=True)
class BoundsRow:
    """One line of the passivity-vs-stability table."""

    label: str
    b_total: float
    B: float
    delay: int
    passive_K_max: float
    stable_K_max: float


@dataclasses.dataclass(frozen=True)
class KBMap:
    """The (K, B) plane: analytic boundaries and simulated points."""

    region: Any
    passive_B: np.ndarray
    passive_K: np.ndarray
    points: dict[str, np.ndarray] | None
    agreement: dict[str, Any] | None


@dataclasses.dataclass(frozen=True)
class Study:
    spec: Spec
    wall_K: float | None
    bounds: DeviceBounds
    bounds_rows: tuple[BoundsRow, ...]
    brake_damping: float | None
    regions_active: Any
    regions_passive: Any
    limit_cycles: Any
    zwidth: Any
    kb: KBMap
    validation: ValidationRun
    headline: Headline | None = None
    #: Scenarios that are the paper's experiments (see :func:`paper_scenarios`).
    paper_scenarios: frozenset[str] = frozenset()
    #: The sweep the spec names in ``[report] sweep`` (a SweepResult), if any.
    sweep: Any = None

    @property
    def verdicts(self):
        return self.validation.verdicts

    @staticmethod
    def running_mean(x: Any, T: float, window: float = 5e-3) -> np.ndarray:
        """Mean of ``x`` over ``window`` seconds of samples of period ``T``.

        Fast switching (S(u) toggling between 0 and 1 every few samples) reads
        as the fraction of time on; the report draws it beside the raw signal.
        """
        x = np.asarray(x, dtype=float)
        n = max(1, int(round(window / T)))
        if n == 1 or x.size < n:
            return x.copy()
        k = np.ones(n)
        # centred window; near the ends the mean of the samples that exist
        return np.convolve(x, k, mode="same") / np.convolve(np.ones_like(x), k, mode="same")

    def run(self, controller_type: type, environment_type: type) -> tuple[str, Any] | None:
        """The first simulated scenario with this controller and environment type.

        Parameters
        ----------
        controller_type : type
            A controller class (exact type, e.g. ``StiffnessBounding``).
        environment_type : type
            An environment class (``isinstance``, e.g. ``UnilateralWall``).

        Returns
        -------
        (str, SimResult) or None
            The scenario's name and run, in the order the validation ran
            them; None when no run matches.
        """
        for name, res in self.validation.runs.items():
            sc = self.spec.scenarios[name]
            if type(sc.controller) is controller_type and isinstance(sc.environment, environment_type):
                return name, res
        return None


def _wall_stiffness(spec: Spec) -> float | None:
    Ks = [env.K for env in spec.environments.values() if isinstance(env, (UnilateralWall, SpringDamperWall))]
    return max(Ks) if Ks else None


def damped_device(spec: Spec) -> Any:
    """The spec's device with the brake's always-on viscous drag in ``b``, as the simulator integrates it.

    Parameters
    ----------
    spec : Spec

    Returns
    -------
    Device
    """
    visc = spec.brake.viscous if spec.brake is not None else 0.0
    return dataclasses.replace(spec.device, b=spec.device.b + visc) if visc else spec.device


def run_study(spec: Spec, progress: Callable[[str], None] | None = None, validation_progress: bool = False) -> Study:
    """Compute every analysis, simulation and verdict of the report for ``spec``.

    Parameters
    ----------
    spec : Spec
    progress : callable, optional
        Called with a short label before each stage ("analytic bounds",
        "Nyquist regions", ..., "validation").
    validation_progress : bool
        Show the validation's progress bar on stderr.

    Returns
    -------
    Study
        Everything :mod:`stabkit.report` lays out.

    Raises
    ------
    SpecError
        A device the validation refuses (:func:`~stabkit.validation.run.check_practical`,
        or a simulation over the memory limit or the work budget:
        :func:`~stabkit.validation.run.validate`).
    """
    from . import warmup

    say = progress or (lambda _msg: None)
    child = warmup.start()  # the general kernel compiles beside the analyses on a fresh install
    try:
        with warmup.fewer_collections():
            return _study(spec, say, validation_progress, child)
    finally:
        warmup.finish(child)


def _study(spec: Spec, say: Callable[[str], None], validation_progress: bool, child: Any) -> Study:
    """:func:`run_study`'s computation; ``child`` is :func:`warmup.start`'s (awaited before the validation).

    With the kernels compiled (no warm-up child) and a CPU idle, a forked
    child computes the analyses (about a second), then shares the
    validation's verdict groups with this process
    (:func:`~stabkit.validation.run.validate_beside`): they are independent.
    Otherwise (and if the child fails) the analyses run here first, as the
    progress messages say.
    """
    from . import warmup

    beside = None
    if child is None and warmup.can_fork():
        _warm_shared(spec)  # before the fork: then neither process repeats it
        beside = lambda: _analyses(spec, lambda _msg: None)  # noqa: E731
    an = _analyses(spec, say) if beside is None else None
    say("validation")
    warmup.finish(child)
    val, (ok, theirs) = validate_beside(spec, beside, progress=validation_progress)
    if beside is not None:
        an = theirs if ok else _analyses(spec, lambda _msg: None)
        for step in _STEPS + (("the spec's sweep",) if spec.report_sweep is not None else ()):
            say(step)  # the progress bar counts them
    head = headline(spec, an.bounds.quantization_K_max, an.brake_B, an.K_wall, an.zwidth, val.verdicts)
    return Study(spec, an.K_wall, an.bounds, an.rows, an.brake_B, an.regions_active, an.regions_passive,
                 an.limit_cycles, an.zwidth, an.kb, val, head, paper_scenarios(spec), an.sweep)


def _warm_shared(spec: Spec) -> None:
    """The first work the analyses and the validation share: python-control's import (about 0.5 s) and
    the stability test's sympy derivation for the device's loop (lru-cached), done once."""
    import control  # noqa: F401 - imported for its side effect, the module cache

    dev = damped_device(spec)
    lag = spec.motor.current_lag if spec.motor is not None else 0.0
    stability_boundary(dev.J, dev.b, dev.T, B=0.0, delay=dev.delay, current_lag=lag,
                       fractional_delay=dev.fractional_delay)


#: the analyses' progress messages, in order
_STEPS = ("analytic bounds", "Nyquist regions", "describing functions", "Z-width", "(K, B) plane")


@dataclasses.dataclass(frozen=True)
class _Analyses:
    """Everything of a :class:`Study` but the validation (what :func:`_analyses` returns)."""

    K_wall: float | None
    bounds: DeviceBounds
    rows: tuple[BoundsRow, ...]
    brake_B: float | None
    regions_active: Any
    regions_passive: Any
    limit_cycles: Any
    zwidth: Any
    kb: KBMap
    sweep: Any


def _analyses(spec: Spec, say: Callable[[str], None]) -> _Analyses:
    """The study's analytic results, the (K, B) map and the spec's sweep (no verdicts)."""
    dev = damped_device(spec)
    K_wall = _wall_stiffness(spec)
    say(_STEPS[0])
    # the loop the simulator integrates: the brake's drag in b, the current loop, the fractional delay
    lag = spec.motor.current_lag if spec.motor is not None else 0.0
    loop = {"current_lag": lag, "fractional_delay": dev.fractional_delay}
    bounds = device_bounds(dev, spec.encoder, K=K_wall, current_lag=lag,
                           brake_residual=spec.brake.residual if spec.brake is not None else 0.0)
    brake_B = bounds.brake_damping_min if spec.brake is not None and K_wall is not None else None
    rows = []
    for B in (0.0, 0.5 * dev.b, dev.b, -0.5 * dev.b):
        rows.append(BoundsRow("motor alone", dev.b, B, dev.delay, passive_K_max(dev.b, B, dev.T, dev.delay, **loop),
                              stability_boundary(dev.J, dev.b, dev.T, B=B, delay=dev.delay, **loop).K_max))
    if brake_B:
        b2 = dev.b + brake_B
        rows.append(BoundsRow(f"with the brake's damping B_brake = {brake_B:.3g} N m s/rad", b2, 0.0, dev.delay,
                              passive_K_max(b2, 0.0, dev.T, dev.delay, **loop),
                              stability_boundary(dev.J, b2, dev.T, B=0.0, delay=dev.delay, **loop).K_max))
    say(_STEPS[1])
    K_demo = 1.2 * dev.k_lim / (2 * dev.delay + 1)
    H = wall_tf(K_demo, 0.0, dev.T)
    regions_active = nyquist_regions(dev.J, dev.b, dev.T, H=H, delay=dev.delay, mode="active") if spec.motor else None
    regions_passive = nyquist_regions(dev.J, dev.b, dev.T, H=H, delay=dev.delay, mode="passive") if spec.brake else None
    say(_STEPS[2])
    K_max = stability_boundary(dev.J, dev.b, dev.T, B=0.0, delay=dev.delay, **loop).K_max
    lc = None
    if spec.motor is not None:
        lc = predict_limit_cycles(wall_saturation_loop(dev.J, dev.b, dev.T, 1.6 * K_max, 0.0, dev.delay,
                                                       spec.motor.tau_max, **loop))
    say(_STEPS[3])
    zw = zwidth(spec.device, spec.motor, spec.brake)  # it adds the brake's drag itself
    say(_STEPS[4])
    kb = _kb_map(spec, K_max)
    named = None
    if spec.report_sweep is not None:
        say("the spec's sweep")  # (also in _study's list of steps)
        rs = spec.report_sweep
        named = _sweep(spec, rs.scenario, rs.params, rs.duration)
    return _Analyses(K_wall, bounds, tuple(rows), brake_B, regions_active, regions_passive, lc, zw, kb, named)


def _sweep(spec: Spec, scenario: str, params: Any, duration: float | None) -> Any:
    """One sweep of the report, in this process (the report's runs are small)."""
    from ..sweep import run_sweep

    return run_sweep(spec, scenario, list(params), duration=duration, n_workers=1)


def paper_scenarios(spec: Spec) -> frozenset[str]:
    """Names of ``spec``'s scenarios that are the paper's experiments.

    A scenario is one when the hardware (device, motor, brake, encoder)
    equals the embedded bench's (``analyses/rossa2013.toml``) and the bench
    has a scenario of the same name with the same operator, environment,
    controller and duration. Only those are captioned "after the paper's
    Fig. 8/9"; on any other device the report names the scenario instead.

    Parameters
    ----------
    spec : Spec

    Returns
    -------
    frozenset of str
        Empty when the hardware differs from the bench's.
    """
    from ..spec import load_default

    bench = load_default()
    if (spec.device, spec.motor, spec.brake, spec.encoder) != (bench.device, bench.motor, bench.brake, bench.encoder):
        return frozenset()
    same = set()
    for name, sc in spec.scenarios.items():
        ref = bench.scenarios.get(name)
        if ref is not None and (sc.operator, sc.environment, sc.controller, sc.duration) == (
                ref.operator, ref.environment, ref.controller, ref.duration):
            same.add(name)
    return frozenset(same)


def _kb_map(spec: Spec, K_max: float) -> KBMap:
    dev = damped_device(spec)
    loop = {"current_lag": spec.motor.current_lag if spec.motor is not None else 0.0,
            "fractional_delay": dev.fractional_delay}
    B = np.linspace(-0.9 * dev.b, 3.0 * dev.b, 60)
    region = stability_region(dev.J, dev.b, dev.T, B, delay=dev.delay, **loop)
    # the lagged passivity test costs ~75 ms per B: every other B of the grid draws the same curve
    B_p = B if not any(loop.values()) else B[::2]
    Kp = np.array([passive_K_max(dev.b, x, dev.T, dev.delay, **loop) for x in B_p])
    points = agreement = None
    if spec.motor is not None:
        k_hi = 1.6 * float(np.nanmax(region.K_max))
        sw = _sweep(spec, "virtual-wall", [f"K={0.05 * k_hi:.6g}:{k_hi:.6g}:14", f"B={B[0]:.6g}:{B[-1]:.6g}:10"], 1.0)
        points = {"K": np.asarray(sw.points["K"]), "B": np.asarray(sw.points["B"]),
                  "stable": np.asarray(sw.points["stable"], bool), "passive": np.asarray(sw.points["passive"], bool),
                  # None: undecided (stabkit/sweep/capture.py), neither stable nor unstable
                  "predicted_stable": np.asarray(sw.points["predicted_stable"], object),
                  "predicted_passive": np.asarray(sw.points["predicted_passive"], bool)}
        agreement = dict(sw.agreement)
    return KBMap(region, B_p, Kp, points, agreement)
