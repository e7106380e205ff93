"""Argument helpers shared by sub-commands: numbers, spec loading, overrides."""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
from typing import Any, Iterator

from ..errors import InputError, SimulationError, SpecError
from ..spec import Spec, load_spec


def number(text: str) -> float:
    """argparse ``type=`` for a finite float (rejects nan, inf, words)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return x


def integer(text: str) -> int:
    """argparse ``type=`` for an integer."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None


#: Longest wait for a dask scheduler [s] (--connect-timeout).
MAX_CONNECT_TIMEOUT = 3600.0


def check_seconds(flag: str, value: float, hi: float) -> float:
    """A flag's duration in seconds: > 0 and at most ``hi``."""
    if not value > 0:
        raise InputError(flag, f"must be > 0, got {value:g}")
    if value > hi:
        raise InputError(flag, f"must be at most {hi:g} s, got {value:g}")
    return value


def add_spec_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", metavar="SPEC", help="spec file (TOML); default: the embedded paper bench")


def add_progress_flags(p: argparse.ArgumentParser) -> None:
    """``--progress`` / ``--quiet``: a progress bar on stderr only on a terminal unless asked for."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", action="store_true",
                   help="progress bar on stderr even when it is not a terminal (default: only on a terminal)")
    g.add_argument("--quiet", action="store_true", help="no progress bar and no messages on stderr")


def show_progress(args: argparse.Namespace) -> bool:
    """Whether to draw a progress bar: ``--progress``, or stderr is a terminal and not ``--quiet``."""
    if getattr(args, "quiet", False):
        return False
    return bool(getattr(args, "progress", False)) or sys.stderr.isatty()


#: CLI flag -> (spec section, model field)
HARDWARE_FLAGS = {
    "J": ("device", "J"),
    "b": ("device", "b"),
    "T": ("device", "T"),
    "delay": ("device", "delay"),
    "coulomb": ("device", "coulomb"),
    "counts_per_rev": ("encoder", "counts_per_rev"),
}


def add_hardware_flags(p: argparse.ArgumentParser) -> None:
    # metavars as the flags are spelled: argparse's default upper-cases --b to "B", the name of --B
    p.add_argument("--J", type=number, metavar="J", help="inertia of the device [kg m^2]")
    p.add_argument("--b", type=number, metavar="b",
                   help="PHYSICAL viscous damping of the device's mechanism [N m s/rad] (spec [device] b; "
                   "not the wall's --B)")
    p.add_argument("--T", type=number, metavar="T", help="sampling period [s]")
    p.add_argument("--delay", type=integer, metavar="d", help="computational delay [samples]")
    p.add_argument("--coulomb", type=number, metavar="FC", help="Coulomb friction of the mechanism [N m]")
    p.add_argument("--counts-per-rev", dest="counts_per_rev", type=integer, metavar="N",
                   help="encoder counts per revolution")


def spec_with_overrides(args: argparse.Namespace) -> Spec:
    """Load SPEC (or the default bench) and apply the hardware flags."""
    spec = load_spec(args.spec)
    for flag, (section, field) in HARDWARE_FLAGS.items():
        value = getattr(args, flag, None)
        if value is None:
            continue
        if section == "encoder":
            extra: dict[str, Any] = {"quantum": None}
        else:
            extra = {}
        try:
            spec = spec.replace_hardware(section, **{field: value}, **extra)
        except InputError as exc:
            opt = "--" + flag.replace("_", "-")
            raise InputError(opt, exc.message) from None
    return spec


#: Library parameters that only a flag sets (no spec field) -> the flag.
_OPTION_FLAGS = {"params": "--param", "scenario": "--scenario", "scheduler": "--scheduler", "n_workers": "--workers",
                 "chunk_size": "--chunk-size", "worker_timeout": "--worker-timeout"}

#: Model field (as InputError names it) -> spec section, when no flag set it.
_FIELD_SECTION = {
    "J": "device", "b": "device", "T": "device", "delay": "device", "coulomb": "device",
    "current_lag": "motor", "residual": "brake", "viscous": "brake",
    "counts_per_rev": "encoder", "resolution": "encoder",
}


def locate(exc: InputError | SimulationError, spec: Spec, scenario: Any = None,
           args: argparse.Namespace | None = None) -> InputError | SpecError | SimulationError:
    """Say where the value that a computation rejected came from, in the CLI's terms.

    A library ``InputError`` names a model field (``"J"``, ``"duration"``); on
    the command line the user set either a flag (``--J``) or a spec field
    (``FILE: [device]: J``). ``scenario`` is the scenario being run, if any.
    """
    if isinstance(exc, SimulationError):
        # the simulator names the field driving its estimate in .field; without one
        # (e.g. a lost dask cluster, already named by its flag) the message stands
        field = getattr(exc, "field", None)
        if not field:
            return exc
        message = str(exc).removeprefix(f"{field}: ")
    else:
        field, message = exc.field, exc.message
    if field.startswith("--") or field.startswith("<"):
        return exc if isinstance(exc, InputError) else InputError(field, message)
    if field in _OPTION_FLAGS:
        return InputError(_OPTION_FLAGS[field], message)
    flag = field.replace("_", "-")
    if args is not None and getattr(args, field, None) is not None:
        return InputError(f"--{flag}", message)
    if field in _FIELD_SECTION:
        return SpecError(spec.source, _FIELD_SECTION[field], f"{field}: {message}")
    if field == "substeps" and (scenario is None or "substeps" not in scenario.options):
        # sub-steps the simulator chose for the device (its inertia against damping and T)
        return SpecError(spec.source, "device", f"J: {message}")
    if scenario is not None:
        return SpecError(spec.source, f"scenarios.{scenario.name}", f"{field}: {message}" if field else message)
    return SpecError(spec.source, "", f"{field}: {message}" if field else message)


@contextlib.contextmanager
def located(spec: Spec, scenario: Any = None, args: argparse.Namespace | None = None) -> Iterator[None]:
    """Run a computation on ``spec``; its InputError/SimulationError are re-raised by :func:`locate`."""
    try:
        yield
    except (InputError, SimulationError) as exc:
        raise locate(exc, spec, scenario, args) from None


#: Scenario names stabkit knows without a spec table. ``simulate`` and ``sweep`` share one rule:
#: Notes of a command (defaults it applied, a built-in scenario it used), said on stderr after the
#: command succeeded: an input it refuses stays one line on stderr.
_NOTES: list[str] = []


def note(text: str) -> None:
    """Say ``note: text`` on stderr once the command has succeeded."""
    _NOTES.append(text)


def flush_notes() -> None:
    """Write the pending notes to stderr (one line each)."""
    for text in _NOTES:
        print(f"note: {text}", file=sys.stderr)
    _NOTES.clear()


def drop_notes() -> None:
    """Forget the pending notes (the command failed: its error line is all that is said)."""
    _NOTES.clear()


#: the spec's ``[scenarios.NAME]`` first; otherwise a built-in of that name, announced on stderr.
BUILTIN_SCENARIOS = ("virtual-wall",)
#: The built-in ``virtual-wall`` of ``simulate`` renders this fraction of the passive limit.
BUILTIN_WALL_FRACTION = 0.5


def _builtin_setup(spec: Spec, name: str) -> Any:
    from ..sweep.scenario import virtual_wall_scenario

    return virtual_wall_scenario(spec, name)


def builtin_note(spec: Spec, name: str, verb: str, wall: str = "") -> bool:
    """Say on stderr that ``name`` is the built-in scenario (the spec has no such table).

    Returns False (and says nothing) when the spec defines ``name`` or no built-in has that name.
    """
    if name in spec.scenarios or name not in BUILTIN_SCENARIOS:
        return False
    setup = _builtin_setup(spec, name)  # refuses a device without a motor, by name
    wall = wall or "a spring-damper wall (K, B the swept values; 0 where not swept)"
    note(f"the spec has no [scenarios.{name}]: {verb} the built-in {name}: the device released at rest from "
         f"theta0 = {setup.operator.theta0:g} rad into {wall} at theta_w = 0, rendered by the motor alone, "
         f"scenario duration {setup.duration:g} s")
    return True


def resolve_scenario(spec: Spec, name: str) -> Any:
    """The scenario ``name`` of ``spec`` for ``simulate``, or the built-in one (announced on stderr).

    The built-in ``virtual-wall`` renders the wall ``K = BUILTIN_WALL_FRACTION x`` the passive
    limit 2b/((2d+1)T), B = 0 (a sweep sets K and B itself).
    """
    if name in spec.scenarios:
        return spec.scenarios[name]
    if name not in BUILTIN_SCENARIOS:
        valid = sorted(spec.scenarios) + [f"{n} (built-in)" for n in BUILTIN_SCENARIOS]
        raise SpecError(spec.source, "scenarios", f"unknown scenario {name!r} (expected one of: {', '.join(valid)})")
    import dataclasses

    from ..analysis.passivity import passive_K_max
    from ..spec.study import Scenario

    d = spec.device
    setup = _builtin_setup(spec, name)
    K = BUILTIN_WALL_FRACTION * passive_K_max(d.b, 0.0, d.T, d.delay)
    env = dataclasses.replace(setup.environment, K=K, B=0.0)
    builtin_note(spec, name, "simulating",
                 f"a K = {K:.4g} N m/rad, B = 0 wall ({BUILTIN_WALL_FRACTION:g} x the passive limit)")
    return Scenario(name=name, operator=setup.operator, environment=env, controller=setup.controller,
                    operator_name="(built-in) released", environment_name="(built-in) spring-damper",
                    controller_name="(built-in) motor-only", duration=setup.duration, options={},
                    description="built-in: the device released into a spring-damper wall rendered by the motor")


def dump_json(obj: Any, compact: bool = False, units: Any = None) -> str:
    """JSON with inf/nan written as null (JSON has neither); ``compact`` for large outputs.

    ``units`` (a :class:`~stabkit.models.units.Units`): on a linear axis every string value
    (names, units, details, reasons) is written in m, N, N/m, N s/m and kg, as the text output;
    keys stay as they are (they are the library's names).
    """
    linear = units is not None and units.linear
    if compact and not linear:
        try:  # plain Python (e.g. SweepResult rows, 10^4 rows in 0.02 s against json's 0.15): no walk
            return _orjson_dumps(obj)
        except (TypeError, ValueError):  # numpy scalars, big ints, non-str keys...: the walk below
            pass
    clean = _clean(obj, _converter(units.text) if linear else None)
    if compact:
        return json.dumps(clean, separators=(",", ":"))
    return json.dumps(clean, indent=2, sort_keys=False)


def _orjson_dumps(obj: Any) -> str:
    """``obj`` as compact JSON by orjson, which writes what json.dumps would or refuses (then TypeError).

    No dataclass, datetime or subclass of its own (passed through, hence refused);
    its non-finite floats are null, as :func:`_clean` writes them.
    """
    import orjson  # (imported on use: most commands write no JSON)

    opt = orjson.OPT_PASSTHROUGH_DATACLASS | orjson.OPT_PASSTHROUGH_DATETIME | orjson.OPT_PASSTHROUGH_SUBCLASS
    return orjson.dumps(obj, option=opt).decode()


#: values that name something (a file, a spec table, an event): written as they are, never converted to
#: a linear axis's words (a scenario "angle-step" stays "angle-step", a path ".../rad/x.toml" stays)
_NAME_KEYS = frozenset({"spec", "source", "scenario", "environment", "controller", "operator", "executor",
                        "status", "flags"})


def _converter(text: Any) -> Any:
    """``text`` for the values of human text; None (no conversion) under a key of :data:`_NAME_KEYS`."""
    return lambda s, key=None: s if key in _NAME_KEYS else text(s)


def _clean(obj: Any, text: Any = None, key: Any = None) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, str):
        return text(obj, key) if text is not None else obj
    if isinstance(obj, dict):
        return {k: _clean(v, text, k) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v, text, key) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        return _clean(obj.item(), text, key)
    return obj


__all__ = ["add_progress_flags", "show_progress", "BUILTIN_SCENARIOS", "builtin_note", "resolve_scenario", "number", "integer", "check_seconds", "located", "locate", "add_spec_argument", "add_hardware_flags", "spec_with_overrides", "dump_json", "SpecError"]
