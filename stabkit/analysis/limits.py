"""Which limit binds: the candidate limits on the rendered stiffness, and the smallest.

One answer per configuration of the hardware, printed alike by ``stabkit
bounds`` (text and JSON) and the report's headline:

* **motor alone**: the motor renders the spring;
* **with the brake's damping**: the brake-damping controller adds ``B_brake``,
  sized for the spec's stiffest wall (paper sec. 2, ``b + B_brake > T K / 2``);
* **with stiffness bounding**: the motor renders at most ``k_lim``, the brake
  the rest while compressing (paper eq. 13).

Each configuration lists its candidates (:class:`Candidate`: a name, a value
[N m/rad] and why), all computed in :func:`limit_candidates`, and
:func:`binding_limit` returns the smallest, the runner-up and the margin.
The candidates, by name:

* ``sampling`` (``d = 0``) or ``sampling and delay``: passivity of the sampled
  spring, Colgate & Schenkel (1997), paper eq. 1: ``2b/T``; with ``d``
  samples ``2b/((2d+1)T)`` (:func:`.passivity.passive_K_max`); with a
  fractional delay ``t_f`` the exact bound of :mod:`.passivity_lag`, printed
  beside the approximation ``2b/(T + 2 t_d)``, ``t_d = dT + t_f`` (Diolaiti
  et al. 2006);
* ``stability``: the exact discrete-time boundary of the isolated device
  with its current loop and fractional delay
  (:func:`.stability.stability_boundary`);
* ``current loop``: the exact passive limit with the motor's current-loop lag
  (:mod:`.passivity_lag`: the lagged torque is not held, so intersample
  motion matters);
* ``quantization with friction``: ``2 f_c/Delta`` (Abbott & Okamura 2005),
  ``f_c`` the mechanism's Coulomb friction plus the brake's residual;
* ``motor saturation``: the first-harmonic gain of the spring saturating at
  ``tau_max`` over ``+-theta0`` (Gelb & Vander Velde 1968);
* ``brake as commanded``: the commanded brake's bound against sinusoids
  (:mod:`.brake_commanded`) beside the ideal damper's ``2(b + B_brake)/T``;
* ``brake torque``: stiffness bounding's ``min(k_lim, tau_m/theta0) + tau_b/theta0``.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Iterable, Optional

from ._result import Result
from .passivity import passive_K_max
from .stability import stability_boundary

__all__ = ["Candidate", "Binding", "ConfigurationLimits", "binding_limit", "limit_candidates",
           "configuration_limits", "spring_limit", "as_json", "brake_damping_gain", "stiffest_wall", "THETA0"]

#: Displacement amplitude [rad] of the saturation candidates: the Z-width's default.
THETA0 = 0.05
_TIE_RTOL = 1e-9


@functools.lru_cache(maxsize=256)
def spring_K_max(b: float, T: float, delay: int = 0) -> float:
    """:func:`.passivity.passive_K_max` of a pure spring (B = 0), cached.

    The candidates of the three configurations, the brake's two bounds and
    :func:`.bounds.device_bounds` ask for the same few numbers, which cost
    seconds at a delay of 1000 samples.

    Parameters
    ----------
    b : float
        Physical damping [N m s/rad].
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.

    Returns
    -------
    float
        [N m/rad]
    """
    return passive_K_max(b, 0.0, T, delay)


@functools.lru_cache(maxsize=256)
def isolated_stability(J: float, b: float, T: float, delay: int = 0) -> Any:
    """:func:`.stability.stability_boundary` of the isolated device with B = 0, cached (as :func:`spring_K_max`).

    Parameters
    ----------
    J, b, T : float
        Inertia [kg m^2], damping [N m s/rad], period [s].
    delay : int
        Samples of delay.

    Returns
    -------
    StabilityResult
    """
    return stability_boundary(J, b, T, B=0.0, delay=delay)


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One candidate limit on the stiffness: ``name``, ``value`` [N m/rad] (nan: not computed), ``why``.

    ``kind`` is ``"passive"`` (small-displacement passivity), ``"stable"``
    (stability) or ``"amplitude"`` (over the displacement ``+-theta0``).
    """

    name: str
    value: float
    why: str
    kind: str = "passive"


@dataclasses.dataclass(frozen=True)
class Binding(Result):
    """The smallest candidate (:func:`binding_limit`).

    Attributes
    ----------
    value : float
        The smallest value [N m/rad] (``inf`` if nothing limits, nan if no candidate has a value).
    binds : str
        Its name; tied candidates joined with " = ".
    why : str
        Its explanation (the first of the tied ones).
    runner_up : str or None
        The smallest candidate above it.
    runner_up_value : float
        Its value [N m/rad] (nan if none).
    margin : float
        ``runner_up_value / value - 1`` (nan if none).
    tied : tuple of str
        The names of every candidate at the minimum.
    """

    value: float
    binds: str
    why: str
    runner_up: Optional[str]
    runner_up_value: float
    margin: float
    tied: tuple[str, ...] = ()

    _units = {"value": "N m/rad", "runner_up_value": "N m/rad"}

    def summary(self, unit: str = "N m/rad") -> str:
        """``binds: why = value``, then the runner-up and the margin: what every output prints.

        Parameters
        ----------
        unit : str
            The stiffness unit written after the numbers (rotary; :class:`~stabkit.models.units.Units` converts).

        Returns
        -------
        str
        """
        if not self.tied:
            return "no limit computed"
        out = f"{self.binds}: {self.why} = {_num(self.value)} {unit}"
        if self.runner_up is not None:
            out += f"; next {self.runner_up} at {_num(self.runner_up_value)} {unit} ({_pct(self.margin)} above)"
        return out


def _num(x: float) -> str:
    return "inf" if math.isinf(x) else ("n/a" if math.isnan(x) else f"{x:.4g}")


def _pct(m: float) -> str:
    return "inf" if math.isinf(m) else f"{100 * m:.3g} %"


def binding_limit(candidates: Iterable[Candidate], rtol: float = _TIE_RTOL) -> Binding:
    """The candidate that binds: the smallest value, its ties, the runner-up and the margin.

    Parameters
    ----------
    candidates : iterable of Candidate
        Candidates with a nan value are not computed and are skipped; ``inf``
        is a limit that never binds.
    rtol : float
        Values within ``rtol`` of the minimum are tied; they are named in the given order.

    Returns
    -------
    Binding

    Examples
    --------
    >>> b = binding_limit([Candidate("sampling", 25.0, "2b/T"), Candidate("stability", 25.02, "exact")])
    >>> b.binds, b.runner_up, round(b.margin, 4)
    ('sampling', 'stability', 0.0008)
    """
    have = [c for c in candidates if not math.isnan(c.value)]
    if not have:
        return Binding(math.nan, "none", "no candidate has a value", None, math.nan, math.nan, ())
    low = min(c.value for c in have)
    close = (lambda v: v == low) if math.isinf(low) else (lambda v: abs(v - low) <= rtol * abs(low))
    tied = [c for c in have if close(c.value)]  # in the given order
    rest = [c for c in have if not close(c.value)]
    up = min(rest, key=lambda c: c.value) if rest else None
    margin = math.nan if up is None else (math.inf if low == 0 else up.value / low - 1.0)
    return Binding(low, " = ".join(c.name for c in tied), tied[0].why, up.name if up else None,
                   up.value if up else math.nan, margin, tuple(c.name for c in tied))


def spring_limit(b: float, T: float, delay: int = 0, fractional_delay: float = 0.0) -> tuple[float, str, str]:
    """Passive limit of a sampled spring with the device's delay: (value, name, formula with d filled in).

    Parameters
    ----------
    b : float
        Physical damping [N m s/rad].
    T : float
        Sampling period [s].
    delay : int
        Whole samples of delay ``d``.
    fractional_delay : float
        Delay below one sample ``t_f`` [s].

    Returns
    -------
    (float, str, str)
        ``2b/T`` for ``d = 0``; ``2b/((2d+1)T)`` for ``d`` samples (exact,
        :func:`.passivity.passive_K_max`; "2b/(5T)" for ``d = 2``); with
        ``t_f > 0`` the approximation ``2b/(T + 2 t_d)``, ``t_d = dT + t_f``
        (Diolaiti et al. 2006), labelled as such.
    """
    if fractional_delay > 0:
        from .passivity import passive_K_max

        t_d = delay * T + fractional_delay
        approx = 2.0 * b / (T + 2.0 * t_d)
        return (passive_K_max(b, 0.0, T, delay, fractional_delay=fractional_delay), "sampling and delay",
                f"spring with t_d = dT + t_f = {t_d:.4g} s, exact (Diolaiti et al. 2006's 2b/(T + 2 t_d) = {approx:.4g})")
    value = spring_K_max(b, T, delay)
    if delay == 0:
        return value, "sampling", "2b/T"
    return value, "sampling and delay", f"2b/({2 * delay + 1}T)"


@functools.lru_cache(maxsize=256)
def _spring_limit_per_b(T: float, delay: int, fractional_delay: float) -> float:
    return passive_K_max(1.0, 0.0, T, delay, fractional_delay=fractional_delay)


def default_k_lim(b: Any, T: float, delay: int = 0, fractional_delay: float = 0.0) -> Any:
    """The stiffness bound stiffness bounding applies when its ``k_lim`` is not given [N m/rad].

    The passive limit of a pure sampled spring with the device's delay
    (:func:`spring_limit`): ``2b/T`` (paper sec. 4.2), ``2b/((2d+1)T)`` with
    ``d`` samples (Colgate & Schenkel 1997), and with a fractional delay the
    exact Colgate-Schenkel limit (near Diolaiti et al. 2006's
    ``2b/(T + 2 t_d)``), which is linear in ``b``. The simulator, the
    validation and :func:`configuration_limits` all take it from here.

    Parameters
    ----------
    b : float or ndarray
        Physical damping [N m s/rad] (an array for a batch).
    T : float
        Sampling period [s].
    delay : int
        Whole samples of delay.
    fractional_delay : float
        Delay below one sample [s].

    Returns
    -------
    float or ndarray
        Shaped as ``b``.
    """
    if fractional_delay > 0:
        return b * _spring_limit_per_b(float(T), int(delay), float(fractional_delay))
    return 2.0 * b / ((2 * delay + 1) * T)


@dataclasses.dataclass(frozen=True)
class ConfigurationLimits(Result):
    """What one configuration renders (:func:`configuration_limits`).

    Attributes
    ----------
    name : str
        "motor alone", "with the brake's damping" or "with stiffness bounding".
    applies : bool
        False when the hardware lacks what the configuration needs.
    reason : str
        Why it does not apply (or where its numbers come from).
    passive_K_max : float
        Largest stiffness rendered passively at small displacements: the
        smallest ``passive`` candidate [N m/rad] (nan if it does not apply).
    stable_K_max : float
        Largest stiffness rendered stably: the smallest ``stable`` candidate [N m/rad].
    K_max, binds, why, runner_up, runner_up_value, margin :
        The smallest of all candidates, over ``+-theta0`` included
        (:class:`Binding`).
    summary : str
        :meth:`Binding.summary`, the line every output prints.
    small_binds, small_summary : str
        The same at small displacements (the ``amplitude`` candidates left out).
    theta0 : float
        Displacement amplitude of the ``amplitude`` candidates [rad].
    candidates : tuple of Candidate
    binding : Binding or None
    facts : dict
        Numbers behind the candidates (``B_brake``, ``k_lim``...), for the report's text.
    """

    name: str
    applies: bool
    reason: str
    passive_K_max: float = math.nan
    stable_K_max: float = math.nan
    K_max: float = math.nan
    binds: str = ""
    why: str = ""
    runner_up: Optional[str] = None
    runner_up_value: float = math.nan
    margin: float = math.nan
    summary: str = ""
    small_binds: str = ""
    small_summary: str = ""
    theta0: float = THETA0
    candidates: tuple[Candidate, ...] = ()
    binding: Optional[Binding] = None
    small_binding: Optional[Binding] = None
    facts: dict = dataclasses.field(default_factory=dict)

    _units = {"passive_K_max": "N m/rad", "stable_K_max": "N m/rad", "K_max": "N m/rad",
              "runner_up_value": "N m/rad", "theta0": "rad"}


def _saturated(K: float, theta0: float, tau_max: float) -> float:
    """First-harmonic gain of a spring K saturating at tau_max, at amplitude theta0.

    ``K (2/pi) [asin(x) + x sqrt(1 - x^2)]``, ``x = min(1, tau_max/(K theta0))``
    (Gelb & Vander Velde 1968, sec. 2.3), as :func:`.describing.saturation_df`
    gives it, written out here because that function derives its closed form
    with sympy, seconds that ``stabkit bounds`` need not spend.
    """
    if not (math.isfinite(K) and K > 0):
        return 0.0
    x = min(1.0, tau_max / (K * theta0))
    return K * (2.0 / math.pi) * (math.asin(x) + x * math.sqrt(max(0.0, 1.0 - x * x)))


def _current_loop(spec: Any, b_total: float, beside: str = "") -> list[Candidate]:
    """The current loop's passive limit (none without a lag): the exact density of
    :mod:`.passivity_lag` with the motor's ``current_lag`` and the delays, on a shaft of viscous
    damping ``b_total``; ``beside`` is added to the reason."""
    from .passivity import passive_K_max

    dev, motor = spec.device, spec.motor
    if motor is None or motor.current_lag <= 0:
        return []
    K = passive_K_max(b_total, 0.0, dev.T, dev.delay, current_lag=motor.current_lag,
                      fractional_delay=dev.fractional_delay)
    return [Candidate("current loop", K, f"current_lag = {motor.current_lag:.4g} s: exact passivity of the lagged "
                      f"torque (intersample motion included){beside}")]


def _quantization(spec: Any) -> list[Candidate]:
    from .quantization import quantization_bound

    dev, enc = spec.device, spec.encoder
    # the brake's residual rubs always, like Coulomb friction
    f_c = dev.coulomb + (spec.brake.residual if spec.brake is not None else 0.0)
    if enc is None or f_c <= 0:
        return []
    q = quantization_bound(dev.b, dev.T, f_c, resolution=enc.resolution, delay=dev.delay).quantization_K_max
    what = "f_c = coulomb + brake residual" if f_c != dev.coulomb else "f_c = coulomb"
    return [Candidate("quantization with friction", q, f"2 f_c/Δ, {what} (Abbott & Okamura 2005)")]


def _stability(spec: Any, b_total: float, what: str = "exact, isolated device") -> Candidate:
    dev = spec.device
    lag = spec.motor.current_lag if spec.motor is not None else 0.0
    if lag or dev.fractional_delay:
        from .stability import stability_boundary

        r = stability_boundary(dev.J, b_total, dev.T, delay=dev.delay, closed_form=False, current_lag=lag,
                               fractional_delay=dev.fractional_delay)
        return Candidate("stability", r.K_max, f"{what}, {r.model}", kind="stable")
    r = isolated_stability(dev.J, b_total, dev.T, dev.delay)
    return Candidate("stability", r.K_max, what, kind="stable")


def stiffest_wall(spec: Any) -> float | None:
    """The largest K of the spec's spring-damper and unilateral walls.

    Parameters
    ----------
    spec : Spec

    Returns
    -------
    float or None
        [N m/rad]; None without such a wall.
    """
    from ..models.environment import SpringDamperWall, UnilateralWall

    Ks = [env.K for env in spec.environments.values() if isinstance(env, (UnilateralWall, SpringDamperWall))]
    return max(Ks) if Ks else None


def brake_damping_gain(spec: Any, wall_K: float | None = None) -> tuple[float, str]:
    """The brake damping of the "with the brake's damping" configuration, and where it comes from.

    A brake-damping controller's own ``B_brake`` (the largest); else the least
    damping that makes the wall ``wall_K`` (default: the spec's stiffest)
    passive with the brake as an ideal damper, ``b + B_brake >= wall_b_min``
    (paper sec. 2). 0 when no damping is needed or there is no wall.

    Parameters
    ----------
    spec : Spec
    wall_K : float, optional
        The stiffness to size for [N m/rad].

    Returns
    -------
    (float, str)
        ``B_brake`` [N m s/rad] and its source.
    """
    from ..models.controllers import BrakeDamping
    from .passivity import wall_b_min

    own = [c.B_brake for c in spec.controllers.values() if isinstance(c, BrakeDamping) and c.B_brake > 0]
    if own and wall_K is None:
        return float(max(own)), "the brake-damping controller's B_brake"
    K = stiffest_wall(spec) if wall_K is None else wall_K
    if K is None or spec.brake is None:
        return 0.0, "no wall to size the brake's damping for"
    dev = spec.device
    B = max(0.0, wall_b_min(K, 0.0, dev.T, dev.delay) - dev.b - spec.brake.viscous)
    return B, f"sized for the {K:.4g} N m/rad wall (b + B_brake > TK/2, paper sec. 2)"


def _stiffness_bounding(spec: Any) -> tuple[float, str, float]:
    """(k_lim, its source, tau_m where the motor's share stops growing) of stiffness bounding."""
    from ..models.controllers import StiffnessBounding

    k_lim = source = None
    tau_m = spec.motor.tau_max
    for c in spec.controllers.values():
        if isinstance(c, StiffnessBounding):
            if c.k_lim is not None and k_lim is None:
                k_lim, source = float(c.k_lim), "the controller's k_lim"
            if getattr(c, "tau_sat", None) is not None:
                tau_m = float(c.tau_sat)
                break
    if k_lim is None:  # the simulator's default (default_k_lim), labelled as spring_limit labels it
        dev = spec.device
        _, _, source = spring_limit(dev.b, dev.T, dev.delay, dev.fractional_delay)
        k_lim = float(default_k_lim(dev.b, dev.T, dev.delay, dev.fractional_delay))
    return k_lim, source, tau_m


def limit_candidates(spec: Any, configuration: str, B_brake: float = 0.0,
                     theta0: float = THETA0) -> tuple[list[Candidate], dict[str, float]]:
    """Every candidate limit of one configuration of ``spec`` (module docstring), and the facts behind them.

    Parameters
    ----------
    spec : Spec
        The hardware (device, motor, brake, encoder) and its controllers.
    configuration : str
        "motor alone", "with the brake's damping" or "with stiffness bounding".
    B_brake : float
        The brake's damping for "with the brake's damping" [N m s/rad].
    theta0 : float
        Displacement amplitude of the saturation candidates [rad].

    Returns
    -------
    (list of Candidate, dict)
    """
    from .brake_commanded import commanded_brake_bound

    dev, motor, brake = spec.device, spec.motor, spec.brake
    b = dev.b + (brake.viscous if brake is not None else 0.0)
    if configuration == "with stiffness bounding":
        k_lim, source, tau_m = _stiffness_bounding(spec)
        k_motor = min(k_lim, tau_m / theta0)
        facts = {"k_lim": k_lim, "k_motor": k_motor, "K_brake": brake.tau_max / theta0, "tau_b": brake.tau_max,
                 "tau_m": tau_m}
        return [Candidate("brake torque", k_motor + brake.tau_max / theta0,
                          f"min(k_lim, τ_m/θ0) + τ_b/θ0 over ±θ0 (k_lim = {k_lim:.4g} N m/rad, {source})",
                          kind="amplitude")], facts
    facts: dict[str, float] = {"tau_max": motor.tau_max}
    if configuration == "with the brake's damping":
        c = commanded_brake_bound(b, B_brake, dev.T, dev.delay)
        f = "2(b + B_brake)/T" if dev.delay == 0 else f"2(b + B_brake)/({2 * dev.delay + 1}T)"
        out = [Candidate("brake as commanded (sinusoidal motions)", c.K_max,
                         f"held, delayed B_brake |ω̂| against the worst sinusoid, {c.omega_worst / (2 * math.pi):.4g} Hz"),
               Candidate("brake as ideal damper", c.K_max_ideal, f"{f} (paper sec. 2)"),
               _stability(spec, b + B_brake, "exact, the brake as ideal damper")]
        facts.update(B_brake=B_brake, omega_max=brake.tau_max / B_brake if B_brake > 0 else math.inf,
                     K_max_commanded_sampled_linear=c.K_max_sampled_linear, K_max_commanded_lower=c.K_max_lower)
    else:
        value, name, formula = spring_limit(b, dev.T, dev.delay, dev.fractional_delay)
        out = [Candidate(name, value, f"{formula} (Colgate & Schenkel 1997, paper eq. 1)"), _stability(spec, b)]
    # with the brake's damping the lagged motor spring sits beside the brake as an ideal damper on the shaft
    # (the brake has no current loop): its passive limit takes b + B_brake
    lagged = (_current_loop(spec, b + B_brake, " beside B_brake as an ideal damper")
              if configuration == "with the brake's damping" else _current_loop(spec, b))
    out += lagged + _quantization(spec)
    small = binding_limit(out).value
    facts["theta_linear"] = motor.tau_max / small if small > 0 else math.inf
    if motor.tau_max >= small * theta0:  # the motor does not saturate within ±θ0: a limit that never binds
        out.append(Candidate("motor saturation", math.inf, f"τ_max = {motor.tau_max:.4g} N m ≥ K θ0 = "
                             f"{small * theta0:.4g} N m: no saturation within ±θ0 = {theta0:.4g} rad", kind="amplitude"))
    else:
        out.append(Candidate("motor saturation", _saturated(small, theta0, motor.tau_max),
                             f"τ_max = {motor.tau_max:.4g} N m over ±θ0 = {theta0:.4g} rad (first harmonic)",
                             kind="amplitude"))
    return out, facts


def _limits(name: str, candidates: list[Candidate], facts: dict, reason: str, theta0: float) -> ConfigurationLimits:
    def smallest(kind: str) -> float:
        values = [c.value for c in candidates if c.kind == kind and not math.isnan(c.value)]
        return min(values) if values else math.inf

    b = binding_limit(candidates)
    small = binding_limit(c for c in candidates if c.kind != "amplitude")
    return ConfigurationLimits(name, True, reason, smallest("passive"), smallest("stable"), b.value, b.binds, b.why,
                               b.runner_up, b.runner_up_value, b.margin, b.summary(), small.binds, small.summary(),
                               theta0, tuple(candidates), b, small, facts)


def as_json(c: ConfigurationLimits) -> dict[str, Any]:
    """``c.as_dict()`` with its candidates (each keyed by :class:`Candidate`'s attribute names).

    Parameters
    ----------
    c : ConfigurationLimits

    Returns
    -------
    dict
        What ``stabkit bounds --json`` writes for one configuration.
    """
    return dict(c.as_dict(), candidates=[dataclasses.asdict(x) for x in c.candidates])


def configuration_limits(spec: Any, wall_K: float | None = None, theta0: float = THETA0,
                         B_brake: float | None = None) -> tuple[ConfigurationLimits, ...]:
    """The headline of ``spec``: what each configuration renders and which limit binds.

    Parameters
    ----------
    spec : Spec
    wall_K : float, optional
        Stiffness to size the brake's damping for [N m/rad] (default: a
        brake-damping controller's gain, else the spec's stiffest wall).
    theta0 : float
        Displacement amplitude of the saturation and brake-torque candidates [rad].
    B_brake : float, optional
        The brake's damping, overriding the sizing [N m s/rad].

    Returns
    -------
    tuple of ConfigurationLimits
        "motor alone", "with the brake's damping", "with stiffness bounding".

    Examples
    --------
    >>> from stabkit.spec import load_default
    >>> alone = configuration_limits(load_default())[0]
    >>> alone.passive_K_max, alone.binds
    (25.0, 'motor saturation')
    """
    motor, brake = spec.motor, spec.brake
    out = []
    if motor is None:
        out.append(ConfigurationLimits("motor alone", False, "no [motor]: a passive-only device renders no spring"))
    else:
        out.append(_limits("motor alone", *limit_candidates(spec, "motor alone", theta0=theta0), "", theta0))
    name = "with the brake's damping"
    if motor is None or brake is None:
        out.append(ConfigurationLimits(name, False, "no [brake]" if brake is None else "no [motor] to render the spring"))
    else:
        B, source = (B_brake, "given") if B_brake is not None else brake_damping_gain(spec, wall_K)
        if B > 0:
            cands, facts = limit_candidates(spec, name, B_brake=B, theta0=theta0)
            out.append(_limits(name, cands, facts, source, theta0))
        else:
            why = (source if "no wall" in source else
                   "the device's damping (b plus the brake's always-on drag) already makes the stiffest wall passive")
            out.append(ConfigurationLimits(name, False, why))
    name = "with stiffness bounding"
    if motor is None or brake is None:
        out.append(ConfigurationLimits(name, False, "needs both a motor and a brake"
                                       + (" (no [brake])" if brake is None else " (no [motor])")))
    else:
        cands, facts = limit_candidates(spec, name, theta0=theta0)
        K = stiffest_wall(spec) if wall_K is None else wall_K
        if K and K > facts["k_lim"]:
            # where the brake's share K θ - min(k_lim θ, tau_m) reaches τ_b: it grows with θ and is at
            # least (K - k_lim) θ and K θ - tau_m, so its root is the smaller of the two roots
            facts.update(wall_K=K, theta_brake=min(brake.tau_max / (K - facts["k_lim"]),
                                                   (brake.tau_max + facts["tau_m"]) / K))
        out.append(_limits(name, cands, facts, "the brake only dissipates: its share has no sampling limit", theta0))
    return tuple(out)
