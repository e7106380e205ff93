"""Study tables of a spec -> model objects (operators, environments, controllers, scenarios).

A study reads like a lab notebook: named operators, environments and
controllers, and scenarios that combine one of each with a duration::

    [operators.hand]
    type = "impedance"        # none | impedance | torque
    mass = 1e-4               # kg m^2, hand inertia
    damping = 0.2             # N m s/rad
    stiffness = 50.0          # N m/rad, grip stiffness
    trajectory = "push-release"
    theta_end = 0.5

    [environments.spring]
    type = "active-spring"    # spring-damper | unilateral-wall | active-spring | high-stiffness-wall | lti
    k1 = 1.0

    [controllers.eb]
    type = "energy-bounding"

    [scenarios.energy-bounding]
    operator = "hand"
    environment = "spring"
    controller = "eb"
    duration = 2.5

Every table is checked field by field; errors are :class:`SpecError` naming
the file, the table (``operators.hand``) and the field, and list the valid
choices for names and types.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Mapping

from .._checks import positive, within
from ..errors import InputError, SpecError
from ..models import controllers as C
from .schema import describe_value
from ..models import environment as E
from ..models import operator as O


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One runnable experiment: operator + environment + controller + duration.

    Attributes
    ----------
    name : str
    operator, environment, controller : model objects
    operator_name, environment_name, controller_name : str
        The table names they came from (for reports).
    duration : float
        Simulated time [s].
    options : dict
        Extra keyword arguments of :func:`stabkit.simulation.simulate`
        (``velocity_filter_hz``, ``quantizer``, ``substeps``).
    description : str
    """

    name: str
    operator: Any
    environment: Any
    controller: Any
    operator_name: str
    environment_name: str
    controller_name: str
    duration: float
    options: Mapping[str, Any]
    description: str = ""


# ------------------------------------------------------------------ field readers
def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError("", f"expected a number, got {describe_value(v)}")
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the range of a float
        raise InputError("", f"expected a finite number, got {describe_value(v)}") from None
    if not math.isfinite(x):
        raise InputError("", f"expected a finite number, got {v!r}")
    return x


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError("", f"expected an integer, got {describe_value(v)}")
    return int(v)


def _string(v: Any) -> str:
    if not isinstance(v, str):
        raise InputError("", f"expected a string, got {describe_value(v)}")
    return v


def _numbers(v: Any) -> list[float]:
    if not isinstance(v, list):
        raise InputError("", f"expected an array of numbers, got {describe_value(v)}")
    return [_number(x) for x in v]



Reader = Callable[[Any], Any]

_POS, _TIME = (-1e6, 1e6, "rad"), (0.0, 1e9, "s")
#: Valid range (lo, hi, unit) of study fields, by spec field name (a name means
#: one quantity in every table): beyond these the simulator's matrices overflow.
#: Signs the models restrict (e.g. a hand's damping >= 0) are checked by them.
STUDY_RANGES: dict[str, tuple[float, float, str]] = {
    "mass": (0.0, 1e6, "kg m^2"), "damping": (0.0, 1e6, "N m s/rad"), "stiffness": (0.0, 1e9, "N m/rad"),
    "theta0": _POS, "omega0": (-1e6, 1e6, "rad/s"), "theta_start": _POS, "theta_end": _POS,
    "offset": _POS, "phase": (-1e6, 1e6, "rad"), "positions": _POS, "times": (-1e9, 1e9, "s"),
    "t_start": _TIME, "t_in": _TIME, "t_hold": _TIME, "t_out": _TIME,
    "K": (-1e9, 1e9, "N m/rad"), "B": (-1e6, 1e6, "N m s/rad"), "k1": (0.0, 1e9, "N m/rad"),
    "k2": (0.0, 1e9, "N m/rad"), "theta_w": _POS,
    "B_brake": (0.0, 1e6, "N m s/rad"), "tau_sat": (0.0, 1e12, "N m"), "k_lim": (0.0, 1e9, "N m/rad"),
    "b_eff": (0.0, 1e6, "N m s/rad"),
}


def _in_range(key: str, value: Any) -> None:
    if key not in STUDY_RANGES:
        return
    lo, hi, unit = STUDY_RANGES[key]
    for x in value if isinstance(value, list) else (value,):
        # readers give floats for numbers, lists of them for arrays; a negative value of a
        # field whose range starts at 0 is left to the model's own sign check and message
        if isinstance(x, float) and (x > hi or (lo < 0 and x < lo)):
            within("", x, lo, hi, unit)

# type -> {spec field: (reader, model argument)}
_TRAJECTORY_FIELDS: dict[str, dict[str, tuple[Reader, str]]] = {
    "push-release": {
        "theta_start": (_number, "theta_start"), "theta_end": (_number, "theta_end"),
        "t_start": (_number, "t_start"), "t_in": (_number, "t_in"), "t_hold": (_number, "t_hold"),
        "t_out": (_number, "t_out"), "shape": (_string, "shape"),
    },
    "sinusoid": {
        "amplitude": (_number, "amplitude"), "freq_hz": (_number, "freq_hz"),
        "offset": (_number, "offset"), "phase": (_number, "phase"),
    },
    "samples": {"times": (_numbers, "t"), "positions": (_numbers, "theta")},
}
_TRAJECTORY_CLASSES = {"push-release": O.PushRelease, "sinusoid": O.Sinusoid, "samples": O.SampledTrajectory}
_REQUIRED_TRAJECTORY = {"push-release": (), "sinusoid": ("amplitude", "freq_hz"), "samples": ("times", "positions")}

_ENVIRONMENTS: dict[str, tuple[Callable[..., Any], dict[str, tuple[Reader, str]], tuple[str, ...]]] = {
    "spring-damper": (E.SpringDamperWall, {"K": (_number, "K"), "B": (_number, "B"), "theta_w": (_number, "theta_w")}, ("K",)),
    "unilateral-wall": (
        E.UnilateralWall,
        {"K": (_number, "K"), "B": (_number, "B"), "theta_w": (_number, "theta_w"), "side": (_integer, "side")},
        ("K",),
    ),
    "high-stiffness-wall": (
        E.high_stiffness_wall, {"K": (_number, "K"), "B": (_number, "B"), "theta_w": (_number, "theta_w")}, (),
    ),
    "active-spring": (
        E.ActiveSpring,
        {"k1": (_number, "k1"), "k2": (_number, "k2"), "theta_w": (_number, "theta_w"), "side": (_integer, "side")},
        ("k1",),
    ),
    "lti": (
        lambda num, den, theta_w=0.0: E.LTIEnvironment((num, den), theta_w),
        {"num": (_numbers, "num"), "den": (_numbers, "den"), "theta_w": (_number, "theta_w")},
        ("num", "den"),
    ),
}

_CONTROLLERS: dict[str, tuple[Callable[..., Any], dict[str, tuple[Reader, str]]]] = {
    "motor-only": (C.MotorOnly, {}),
    "brake-only": (C.BrakeOnly, {}),
    "brake-damping": (C.BrakeDamping, {"B_brake": (_number, "B_brake")}),
    "power-sharing": (C.PowerSharing, {"tau_sat": (_number, "tau_sat")}),
    "energy-bounding": (C.EnergyBounding, {"tau_sat": (_number, "tau_sat"), "observer": (_string, "observer")}),
    "stiffness-bounding": (C.StiffnessBounding, {"k_lim": (_number, "k_lim"), "tau_sat": (_number, "tau_sat")}),
    "energy-stiffness-bounding": (
        C.EnergyStiffnessBounding, {"k_lim": (_number, "k_lim"), "tau_sat": (_number, "tau_sat"),
                                    "observer": (_string, "observer")},
    ),
    "passivity-controller": (C.PassivityController, {}),
    "kim-ryu": (C.KimRyuEnergyBounding, {"b_eff": (_number, "b_eff")}),
}

_OPERATOR_TYPES = ("none", "impedance", "torque")
#: Fields of each operator type (an impedance operator adds its trajectory's fields and ``trajectory``).
_OPERATOR_FIELDS: dict[str, dict[str, tuple[Reader, str]]] = {
    "none": {"theta0": (_number, "theta0"), "omega0": (_number, "omega0")},
    "torque": {"times": (_numbers, "t"), "torques": (_numbers, "tau"), "hold": (_string, "hold"),
               "theta0": (_number, "theta0"), "omega0": (_number, "omega0")},
    "impedance": {"mass": (_number, "m_h"), "damping": (_number, "b_h"), "stiffness": (_number, "k_h"),
                  "theta0": (_number, "theta0"), "omega0": (_number, "omega0")},
}
_REQUIRED_OPERATOR = {"none": (), "torque": ("times", "torques"), "impedance": ()}
_SCENARIO_REQUIRED = ("environment", "controller", "duration")
_SCENARIO_FIELDS = {
    "operator": _string, "environment": _string, "controller": _string, "duration": _number,
    "velocity_filter_hz": _number, "quantizer": _string, "substeps": _integer, "description": _string,
}

#: Longest run accepted, in samples of the device (10^8: an hour at 20 kHz
#: with room); the simulator's memory guard bounds what it records.
MAX_DURATION_SAMPLES = 10**8
#: Most sub-steps per sample, as the simulator's ``MAX_SUBSTEPS``.
MAX_SUBSTEPS = 10_000
#: Highest corner frequency of the velocity filter [Hz] (above any sampling rate in range).
MAX_FILTER_HZ = 1e9


def check_duration(field: str, duration: float, T: float) -> float:
    """``duration`` [s] between one and :data:`MAX_DURATION_SAMPLES` samples of period ``T``.

    ``field`` is how the caller names the value (``"duration"``, ``"--duration"``).

    Parameters
    ----------
    field : str
        Name of the value in the error.
    duration : float
        Simulated time [s].
    T : float
        Sampling period [s], > 0.

    Returns
    -------
    float
        ``duration``, unchanged.

    Raises
    ------
    InputError
        ``duration <= 0``, more than ``MAX_DURATION_SAMPLES`` samples, or
        ``round(duration / T) < 1``.
    """
    if not duration > 0:
        raise InputError(field, f"must be > 0, got {duration:g}")
    n = duration / T
    if n > MAX_DURATION_SAMPLES:
        raise InputError(field, f"must be at most {MAX_DURATION_SAMPLES:.0e} samples "
                         f"({MAX_DURATION_SAMPLES * T:g} s at T = {T:g} s), got {duration:g} s")
    if round(n) < 1:
        raise InputError(field, f"must be at least one sample (T = {T:g} s), got {duration:g} s")
    return duration


ENVIRONMENT_TYPES = tuple(_ENVIRONMENTS)
CONTROLLER_TYPES = tuple(_CONTROLLERS)
OPERATOR_TYPES = _OPERATOR_TYPES


class _Ctx:
    """Where we are in the spec, for error messages."""

    def __init__(self, source: str, where: str):
        self.source, self.where = source, where

    def error(self, message: str) -> SpecError:
        return SpecError(self.source, self.where, message)

    def read(self, table: Mapping[str, Any], fields: Mapping[str, tuple[Reader, str]], skip: tuple[str, ...] = ()) -> dict[str, Any]:
        kwargs: dict[str, Any] = {}
        for key, value in table.items():
            if key in skip:
                continue
            if key not in fields:
                valid = ", ".join(list(skip) + list(fields)) or "(none)"
                raise self.error(f"unknown field '{key}' (expected one of: {valid})")
            reader, arg = fields[key]
            try:
                kwargs[arg] = reader(value)
                _in_range(key, kwargs[arg])
            except InputError as exc:
                raise self.error(f"{key}: {exc.message}") from None
        return kwargs

    def build(self, factory: Callable[..., Any], kwargs: Mapping[str, Any], arg_to_field: Mapping[str, str]) -> Any:
        try:
            return factory(**kwargs)
        except InputError as exc:
            field = arg_to_field.get(exc.field, exc.field)
            raise self.error(f"{field}: {exc.message}") from None


def _type_of(ctx: _Ctx, table: Mapping[str, Any], valid: tuple[str, ...]) -> str:
    if "type" not in table:
        raise ctx.error(f"missing field 'type' (expected one of: {', '.join(valid)})")
    kind = table["type"]
    if not isinstance(kind, str) or kind not in valid:
        what = repr(kind) if isinstance(kind, str) else describe_value(kind)
        raise ctx.error(f"type: unknown type {what} (expected one of: {', '.join(valid)})")
    return kind


def _required(ctx: _Ctx, table: Mapping[str, Any], names: tuple[str, ...]) -> None:
    for n in names:
        if n not in table:
            raise ctx.error(f"missing field '{n}'")


def build_operator(source: str, name: str, table: Mapping[str, Any]) -> Any:
    """``[operators.NAME]`` -> NoOperator / ImpedanceOperator / TorqueOperator.

    Parameters
    ----------
    source : str
        The spec's file name, for error messages.
    name : str
        The table's NAME.
    table : mapping
        The table as read from TOML: ``type`` ("none", "impedance" or
        "torque") and that type's fields (an impedance operator's
        ``trajectory``: "push-release" by default, "sinusoid" or "samples").

    Returns
    -------
    NoOperator, ImpedanceOperator or TorqueOperator

    Raises
    ------
    SpecError
        A missing or unknown type or trajectory, an unknown or missing field,
        or a value the model refuses, named ``source: [operators.NAME]: field``.
    """
    ctx = _Ctx(source, f"operators.{name}")
    kind = _type_of(ctx, table, _OPERATOR_TYPES)
    if kind == "none":
        kw = ctx.read(table, _OPERATOR_FIELDS["none"], skip=("type",))
        return ctx.build(O.NoOperator, kw, {})
    if kind == "torque":
        kw = ctx.read(table, _OPERATOR_FIELDS["torque"], skip=("type",))
        _required(ctx, table, _REQUIRED_OPERATOR["torque"])
        profile = (kw.pop("t"), kw.pop("tau"))
        return ctx.build(lambda **k: O.TorqueOperator(profile, **k), kw, {"profile": "times"})
    # impedance
    traj_kind = table.get("trajectory", "push-release")
    if not isinstance(traj_kind, str) or traj_kind not in _TRAJECTORY_FIELDS:
        what = repr(traj_kind) if isinstance(traj_kind, str) else describe_value(traj_kind)
        raise ctx.error(f"trajectory: unknown trajectory {what} (expected one of: {', '.join(_TRAJECTORY_FIELDS)})")
    own = _OPERATOR_FIELDS["impedance"]
    traj_fields = _TRAJECTORY_FIELDS[traj_kind]
    kw = ctx.read(table, {**own, **traj_fields}, skip=("type", "trajectory"))
    _required(ctx, table, _REQUIRED_TRAJECTORY[traj_kind])
    traj_kw = {arg: kw.pop(arg) for _, arg in traj_fields.values() if arg in kw}
    traj_map = {arg: f for f, (_, arg) in traj_fields.items()}
    if traj_kind == "samples":
        traj_map = {"trajectory": "times"}
    trajectory = ctx.build(_TRAJECTORY_CLASSES[traj_kind], traj_kw, traj_map)
    return ctx.build(
        lambda **k: O.ImpedanceOperator(trajectory, **k), kw,
        {"m_h": "mass", "b_h": "damping", "k_h": "stiffness"},
    )


def build_environment(source: str, name: str, table: Mapping[str, Any]) -> Any:
    """``[environments.NAME]`` -> an environment model object.

    Parameters
    ----------
    source, name, table
        As in :func:`build_operator`; ``table["type"]`` is one of ``ENVIRONMENT_TYPES``.

    Returns
    -------
    object
        The model of ``stabkit.models.environment`` that the type names
        (``SpringDamperWall``, ``UnilateralWall``, ``ActiveSpring``, ...).

    Raises
    ------
    SpecError
        A missing or unknown type, an unknown or missing field, or a value
        the model refuses, named ``source: [environments.NAME]: field``.
    """
    ctx = _Ctx(source, f"environments.{name}")
    kind = _type_of(ctx, table, ENVIRONMENT_TYPES)
    factory, fields, required = _ENVIRONMENTS[kind]
    kw = ctx.read(table, fields, skip=("type",))
    _required(ctx, table, required)
    return ctx.build(factory, kw, {arg: f for f, (_, arg) in fields.items()} | {"H": "num", "numerator": "num", "denominator": "den"})


def build_controller(source: str, name: str, table: Mapping[str, Any]) -> Any:
    """``[controllers.NAME]`` -> a controller dataclass.

    Parameters
    ----------
    source, name, table
        As in :func:`build_operator`; ``table["type"]`` is one of ``CONTROLLER_TYPES``.

    Returns
    -------
    object
        The dataclass of ``stabkit.models.controllers`` that the type names.

    Raises
    ------
    SpecError
        A missing or unknown type, an unknown field, or a value the
        controller refuses, named ``source: [controllers.NAME]: field``.
    """
    ctx = _Ctx(source, f"controllers.{name}")
    kind = _type_of(ctx, table, CONTROLLER_TYPES)
    factory, fields = _CONTROLLERS[kind]
    kw = ctx.read(table, fields, skip=("type",))
    return ctx.build(factory, kw, {arg: f for f, (_, arg) in fields.items()})


def build_scenarios(
    source: str,
    tables: Mapping[str, Mapping[str, Any]],
    operators: Mapping[str, Any],
    environments: Mapping[str, Any],
    controllers: Mapping[str, Any],
    T: float | None = None,
) -> dict[str, Scenario]:
    """``[scenarios.NAME]`` tables, with references resolved by name.

    ``T`` (the device's sampling period [s]) bounds each ``duration`` to
    between one and :data:`MAX_DURATION_SAMPLES` samples.

    Parameters
    ----------
    source : str
        The spec's file name, for error messages (as in :func:`build_operator`).
    tables : mapping of str to mapping
        The ``[scenarios.NAME]`` tables as read from TOML.
    operators, environments, controllers : mapping of str to object
        The built study tables (:func:`build_operator` ...), by name; a
        scenario without ``operator`` gets ``NoOperator()``.
    T : float, optional
        Sampling period [s]; ``None``: only ``duration > 0`` is checked.

    Returns
    -------
    dict of str to Scenario
        By name, in the tables' order.

    Raises
    ------
    SpecError
        An unknown or missing field, a reference to an undefined table, or
        a duration, ``quantizer``, ``velocity_filter_hz`` or ``substeps`` out
        of range, named ``source: [scenarios.NAME]: field``.
    """
    out: dict[str, Scenario] = {}
    for name, table in tables.items():
        ctx = _Ctx(source, f"scenarios.{name}")
        kw = ctx.read(table, {k: (r, k) for k, r in _SCENARIO_FIELDS.items()})
        _required(ctx, table, _SCENARIO_REQUIRED)
        op_name = kw.get("operator", "")
        refs = (
            ("operator", op_name, operators),
            ("environment", kw["environment"], environments),
            ("controller", kw["controller"], controllers),
        )
        for field, ref, pool in refs:
            if field == "operator" and ref == "":
                continue
            if ref not in pool:
                valid = ", ".join(sorted(pool)) or f"none defined: add a [{field}s.NAME] table"
                raise ctx.error(f"{field}: unknown {field} {ref!r} (expected one of: {valid})")
        try:  # without T only the sign can be checked
            if T is None:
                positive("duration", kw["duration"])
            else:
                check_duration("duration", kw["duration"], T)
        except InputError as exc:
            raise ctx.error(f"duration: {exc.message}") from None
        options = {k: kw[k] for k in ("velocity_filter_hz", "quantizer", "substeps") if k in kw}
        if "quantizer" in options and options["quantizer"] not in ("round", "floor"):
            raise ctx.error(f"quantizer: expected 'round' or 'floor', got {options['quantizer']!r}")
        if "velocity_filter_hz" in options and not 0 < options["velocity_filter_hz"] <= MAX_FILTER_HZ:
            raise ctx.error(f"velocity_filter_hz: must be > 0 and at most {MAX_FILTER_HZ:g} Hz, "
                            f"got {options['velocity_filter_hz']:g}")
        if "substeps" in options and not 1 <= options["substeps"] <= MAX_SUBSTEPS:
            raise ctx.error(f"substeps: must be an integer from 1 to {MAX_SUBSTEPS}, got {describe_value(options['substeps'])}")
        out[name] = Scenario(
            name=name,
            operator=operators[op_name] if op_name else O.NoOperator(),
            environment=environments[kw["environment"]],
            controller=controllers[kw["controller"]],
            operator_name=op_name or "(none: isolated device)",
            environment_name=kw["environment"],
            controller_name=kw["controller"],
            duration=kw["duration"],
            options=options,
            description=kw.get("description", ""),
        )
    return out
