"""The spec reference (``docs/spec.md``), generated from the loader's own tables.

``python -m stabkit.cli.spec_reference > docs/spec.md`` writes it. The field
names, the required fields and the defaults come from the loader
(:mod:`stabkit.spec.schema`, :mod:`stabkit.spec.study`,
:mod:`stabkit.spec.report_table`) and from the model classes' signatures; the
valid ranges from :data:`stabkit.models.actuators.RANGES` and
:data:`stabkit.spec.study.STUDY_RANGES`. Only units and meanings are written
here (:data:`MEANINGS`), and :func:`reference_text` refuses a field the loader
accepts that has no meaning here, or a meaning of a field the loader does not
accept: the page cannot drift from the loader (``tests/test_spec_reference.py``
compares the committed file with this text).

Defaults that change what a simulation does (:data:`ANNOUNCED`) are
announced by ``stabkit simulate`` on stderr (:func:`default_notes`).
"""
from __future__ import annotations

import dataclasses
import inspect
import sys
from typing import Any, Callable, Iterator, Mapping

from ..analysis.limits import default_k_lim
from ..models import actuators as A
from ..models import controllers as C
from ..models import operator as O
from ..spec import report_table as R
from ..spec import schema as S
from ..spec import study as ST

#: the sec. 4.1 observer's two forms (stabkit.models.controllers.EnergyBounding)
_OBSERVER = ("The sec. 4.1 energy observer: `\"paper\"` pairs the torques held from kT with omega_hat(k) T, "
             "the velocity before kT (it credits a brake that stops the shaft at the speed before it engaged); "
             "`\"displacement\"` pairs each torque with the encoder displacement over the sample it was held "
             "(Hannaford & Ryu 2002), so that a shaft the brake holds still credits no brake work.")

# ----------------------------------------------------------------------------- meanings
#: table kind -> field -> (unit, meaning). A kind is a section ("device"), or
#: "collection:type" ("environments:spring-damper"), or "trajectory:TYPE".
MEANINGS: dict[str, dict[str, tuple[str, str]]] = {
    "top": {
        "title": ("", "Title of the report (default: the file name without .toml)."),
        "description": ("", "Free text shown under the hardware table of the report."),
        "axis": ("", "`\"rotary\"` or `\"linear\"`: the units every table, caption and figure uses "
                     "(rad, N m, N m/rad, N m s/rad, kg m^2 or m, N, N/m, N s/m, kg); the numbers are the same."),
    },
    "device": {
        "J": ("kg m^2", "Inertia of the moving parts (mass for a linear axis)."),
        "b": ("N m s/rad", "Physical viscous damping of the mechanism: the b of k_lim = 2b/T."),
        "T": ("s", "Sampling period of the control loop."),
        "delay": ("samples", "Computational delay d: the torque of sample k acts on the position of sample k - d."),
        "coulomb": ("N m", "Coulomb friction of the mechanism."),
        "fractional_delay": ("s", "Computational delay below one sample (0 <= value < T), added to `delay`: "
                                  "the command of sample k reaches the motor delay * T + fractional_delay after it."),
    },
    "motor": {
        "tau_max": ("N m", "Saturation torque of the motor (1e12: an ideal motor that never saturates)."),
        "current_lag": ("s", "Time constant of the current loop; 0 is an ideal torque source."),
    },
    "brake": {
        "tau_max": ("N m", "Largest friction torque the brake can command."),
        "residual": ("N m", "Off-state friction torque (always present)."),
        "viscous": ("N m s/rad", "Viscous part of the brake (always on; adds to b)."),
    },
    "encoder": {
        "counts_per_rev": ("counts", "Counts per revolution after decoding (500 ppr x4 = 2000); "
                                     "give this or `resolution`."),
        "resolution": ("rad", "Position step of one count (m for a linear scale); give this or `counts_per_rev`."),
    },
    "operators:none": {
        "theta0": ("rad", "Position the isolated device is released from."),
        "omega0": ("rad/s", "Initial velocity."),
    },
    "operators:impedance": {
        "trajectory": ("", "Intended motion of the hand: `\"push-release\"`, `\"sinusoid\"` or `\"samples\"` "
                           "(its fields below go in the same table)."),
        "mass": ("kg m^2", "Hand inertia, added to the device's."),
        "damping": ("N m s/rad", "Hand damping."),
        "stiffness": ("N m/rad", "Grip stiffness pulling the device towards the intended position."),
        "theta0": ("rad", "Initial position (default: the trajectory's at t = 0)."),
        "omega0": ("rad/s", "Initial velocity (default: the trajectory's at t = 0)."),
    },
    "operators:torque": {
        "times": ("s", "Sample times of the torque profile (increasing)."),
        "torques": ("N m", "Torque applied to the shaft at those times (not a passive operator)."),
        "hold": ("", "`\"linear\"` interpolation between samples or `\"zoh\"` (last sample held)."),
        "theta0": ("rad", "Initial position."),
        "omega0": ("rad/s", "Initial velocity."),
    },
    "trajectory:push-release": {
        "theta_start": ("rad", "Rest position before and after the push."),
        "theta_end": ("rad", "Deepest intended position."),
        "t_start": ("s", "Time the ramp in starts."),
        "t_in": ("s", "Duration of the ramp in."),
        "t_hold": ("s", "Duration of the hold at `theta_end`."),
        "t_out": ("s", "Duration of the ramp out."),
        "shape": ("", "Shape of the ramps: `\"cosine\"`, `\"minjerk\"` or `\"linear\"`."),
    },
    "trajectory:sinusoid": {
        "amplitude": ("rad", "Amplitude of theta_d = offset + amplitude sin(2 pi freq_hz t + phase)."),
        "freq_hz": ("Hz", "Frequency."),
        "offset": ("rad", "Mean position."),
        "phase": ("rad", "Phase at t = 0."),
    },
    "trajectory:samples": {
        "times": ("s", "Sample times of the intended position (increasing)."),
        "positions": ("rad", "Intended positions at those times, interpolated linearly."),
    },
    "environments:spring-damper": {
        "K": ("N m/rad", "Stiffness of the bilateral wall K + B (1 - z^-1)/T (paper eq. 1)."),
        "B": ("N m s/rad", "Virtual damping (backward difference of the measured position); may be negative."),
        "theta_w": ("rad", "Rest position of the wall."),
    },
    "environments:unilateral-wall": {
        "K": ("N m/rad", "Stiffness while penetrating."),
        "B": ("N m s/rad", "Damping while penetrating (estimated velocity)."),
        "theta_w": ("rad", "Position of the wall's surface."),
        "side": ("", "+1: the wall occupies theta > theta_w; -1: theta < theta_w."),
    },
    "environments:high-stiffness-wall": {
        "K": ("N m/rad", "Stiffness of the paper's wall (Fig. 6b, Fig. 9), a unilateral wall on side +1."),
        "B": ("N m s/rad", "Damping while penetrating."),
        "theta_w": ("rad", "Position of the wall's surface."),
    },
    "environments:active-spring": {
        "k1": ("N m/rad", "Stiffness while compressing (the paper's Fig. 6a active spring)."),
        "k2": ("N m/rad", "Stiffness while decompressing: k2 > k1 creates energy (k2 - k1) x^2/2 per cycle."),
        "theta_w": ("rad", "Position of the spring's surface."),
        "side": ("", "+1: the spring occupies theta > theta_w; -1: theta < theta_w."),
    },
    "environments:lti": {
        "num": ("", "Numerator of H(z) [N m/rad], descending powers of z."),
        "den": ("", "Denominator of H(z), descending powers of z."),
        "theta_w": ("rad", "Position H(z) acts about."),
    },
    "controllers:motor-only": {},
    "controllers:brake-only": {},
    "controllers:brake-damping": {
        "B_brake": ("N m s/rad", "Damping the brake renders, B_brake |omega| (paper sec. 2: b + B_brake > TK/2)."),
    },
    "controllers:power-sharing": {"tau_sat": ("N m", "Motor saturation the controller assumes (eq. 8-10).")},
    "controllers:energy-bounding": {
        "tau_sat": ("N m", "Motor saturation the controller assumes (eq. 11-12)."),
        "observer": ("", _OBSERVER),
    },
    "controllers:stiffness-bounding": {
        "k_lim": ("N m/rad", "Largest incremental stiffness the motor renders (eq. 13-14)."),
        "tau_sat": ("N m", "Motor saturation the controller assumes."),
    },
    "controllers:energy-stiffness-bounding": {
        "k_lim": ("N m/rad", "Largest incremental stiffness the motor renders (eq. 13-14, with eq. 11)."),
        "tau_sat": ("N m", "Motor saturation the controller assumes."),
        "observer": ("", _OBSERVER),
    },
    "controllers:passivity-controller": {},
    "controllers:kim-ryu": {"b_eff": ("N m s/rad", "Damping whose dissipation bounds the hold's energy (Kim & Ryu 2004).")},
    "scenarios": {
        "operator": ("", "Name of an `[operators.NAME]` table."),
        "environment": ("", "Name of an `[environments.NAME]` table."),
        "controller": ("", "Name of a `[controllers.NAME]` table."),
        "duration": ("s", "Simulated time: at least one sample, at most 1e8 samples."),
        "velocity_filter_hz": ("Hz", "Corner of a first-order filter on the velocity estimate (backward difference "
                                     "of the measured position) that the controllers, the unilateral wall's B and "
                                     "the active spring use. A `spring-damper` environment is the H(z) of paper "
                                     "eq. (1) on the encoder reading: its B uses the unfiltered difference."),
        "quantizer": ("", "How the encoder quantizes: `\"round\"` or `\"floor\"`."),
        "substeps": ("", "Integration sub-steps per sample, 1 to 10000."),
        "description": ("", "Free text shown in the report's scenario table."),
    },
    "report.sweep": {
        "scenario": ("", "A `[scenarios.NAME]` of the spec (a released device against a spring-damper wall "
                         "rendered by the motor alone), or the built-in `virtual-wall`."),
        "params": ("", "Exactly two `NAME=START:STOP:NUM` (as `stabkit sweep --param`; the first is the slowest "
                       f"axis), at most {R.MAX_REPORT_POINTS} points."),
        "duration": ("s", "Simulated time per point."),
    },
}

#: Defaults that change what a simulation does: ``stabkit simulate`` announces each one used.
ANNOUNCED = {
    ("operators:impedance", "trajectory"), ("operators:impedance", "mass"), ("operators:impedance", "damping"),
    ("operators:impedance", "stiffness"),
    *(("trajectory:push-release", f) for f in ST._TRAJECTORY_FIELDS["push-release"]),
    ("environments:active-spring", "k2"), ("environments:high-stiffness-wall", "K"),
    ("environments:high-stiffness-wall", "theta_w"),
    ("controllers:brake-damping", "B_brake"),
    *((f"controllers:{k}", "tau_sat") for k in ("power-sharing", "energy-bounding", "stiffness-bounding",
                                                "energy-stiffness-bounding")),
    ("controllers:stiffness-bounding", "k_lim"), ("controllers:energy-stiffness-bounding", "k_lim"),
    ("controllers:kim-ryu", "b_eff"),
    ("scenarios", "operator"), ("scenarios", "velocity_filter_hz"),
}

#: Defaults the models leave as None and resolve from the hardware.
_DERIVED = {
    "tau_sat": "the motor's `tau_max`",
    "k_lim": "2b/((2d+1)T) of the device (with a fractional delay, the exact passive limit of a spring so delayed)",
    "b_eff": "the device's `b`",
    "k2": "10 k1",
    "theta0": "the trajectory's at t = 0",
    "omega0": "the trajectory's at t = 0",
    "substeps": "chosen by the simulator from J, b and T",
    "velocity_filter_hz": "none (unfiltered backward difference)",
    "operator": "none: the isolated device, at rest at 0",
}


# ----------------------------------------------------------------------------- the loader's tables
@dataclasses.dataclass(frozen=True)
class FieldRef:
    """One field of one table, as the reference prints it."""

    name: str
    unit: str
    default: str  # "required", or the default value as text
    valid: str
    meaning: str
    announced: bool


def _signature_defaults(factory: Callable[..., Any]) -> dict[str, Any]:
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # pragma: no cover - every factory has a signature
        return {}
    return {n: p.default for n, p in params.items() if p.default is not inspect.Parameter.empty}


def _loader_tables() -> dict[str, tuple[list[str], tuple[str, ...], dict[str, Any]]]:
    """table kind -> (fields the loader accepts, required fields, spec field -> default)."""
    out: dict[str, tuple[list[str], tuple[str, ...], dict[str, Any]]] = {}
    out["top"] = (list(S.TOP_LEVEL_STRINGS) + ["axis"], (), {"title": "the file name", "description": "",
                                                            "axis": S.AXES[0]})
    for sec, fields in S.HARDWARE_FIELDS.items():
        defaults = _signature_defaults(getattr(A, sec.capitalize()))
        out[sec] = (list(fields), S.REQUIRED_FIELDS[sec], {k: defaults.get(a, "required") for k, a in fields.items()})
    out["encoder"][2].update(counts_per_rev="one of the two", resolution="one of the two")
    classes = {"none": O.NoOperator, "impedance": O.ImpedanceOperator, "torque": O.TorqueOperator}
    for kind, fields in ST._OPERATOR_FIELDS.items():
        d = _signature_defaults(classes[kind])
        names = list(fields) + (["trajectory"] if kind == "impedance" else [])
        defaults = {k: d.get(a, "required") for k, (_, a) in fields.items()}
        if kind == "impedance":
            defaults["trajectory"] = "push-release"
        out[f"operators:{kind}"] = (names, ST._REQUIRED_OPERATOR[kind], defaults)
    for kind, fields in ST._TRAJECTORY_FIELDS.items():
        d = _signature_defaults(ST._TRAJECTORY_CLASSES[kind])
        out[f"trajectory:{kind}"] = (list(fields), ST._REQUIRED_TRAJECTORY[kind],
                                     {k: d.get(a, "required") for k, (_, a) in fields.items()})
    for kind, (factory, fields, required) in ST._ENVIRONMENTS.items():
        d = _signature_defaults(factory)
        out[f"environments:{kind}"] = (list(fields), required, {k: d.get(a, "required") for k, (_, a) in fields.items()})
    for kind, (factory, fields) in ST._CONTROLLERS.items():
        d = _signature_defaults(factory)
        out[f"controllers:{kind}"] = (list(fields), (), {k: d.get(a, "required") for k, (_, a) in fields.items()})
    sim = _signature_defaults(_simulate())
    out["scenarios"] = (list(ST._SCENARIO_FIELDS), ST._SCENARIO_REQUIRED,
                        {k: sim.get(k, "required" if k in ST._SCENARIO_REQUIRED else "")
                         for k in ST._SCENARIO_FIELDS} | {"operator": None, "description": ""})
    out["report.sweep"] = (list(R.REPORT_SWEEP_FIELDS), tuple(k for k, r in R.REPORT_SWEEP_FIELDS.items() if r),
                           {k: "required" if r else "the scenario's" for k, r in R.REPORT_SWEEP_FIELDS.items()})
    return out


def _simulate() -> Callable[..., Any]:
    from ..simulation.simulate import simulate

    return simulate


def _default_text(field: str, value: Any) -> str:
    if value is None:
        return _DERIVED.get(field, "none")
    if isinstance(value, str):
        return value if value in ("required", "one of the two", "the file name", "the scenario's") or not value \
            else f'"{value}"'
    if isinstance(value, bool):
        return str(value).lower()
    return f"{value:g}" if isinstance(value, float) else str(value)


def _num(x: float) -> str:
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def _valid(kind: str, field: str) -> str:
    from ..simulation.simulate import BATCH_PARAMS

    sec = kind.split(":")[0]
    if (sec, field) == ("device", "fractional_delay"):  # its range depends on T
        return "0 to below T"
    if sec in A.RANGES and field in A.RANGES[sec]:
        lo, hi, _ = A.RANGES[sec][field]
    elif sec in ("operators", "trajectory", "environments", "controllers") and field in ST.STUDY_RANGES:
        lo, hi, _ = ST.STUDY_RANGES[field]
        if BATCH_PARAMS.get(field, ("",))[0] == "nonnegative":  # the model's own sign check
            lo = max(lo, 0.0)
    else:
        return ""
    return f"{_num(lo)} to {_num(hi)}"


def fields_of(kind: str) -> list[FieldRef]:
    """The fields of one table kind, checked against the loader (``ValueError`` on drift)."""
    tables = _loader_tables()
    names, required, defaults = tables[kind]
    doc = MEANINGS.get(kind)
    if doc is None or set(doc) != set(names):
        missing = sorted(set(names) - set(doc or {}))
        extra = sorted(set(doc or {}) - set(names))
        raise ValueError(f"the spec reference is out of date for {kind}: undocumented {missing}, not in the loader {extra}")
    out = []
    for name in names:
        unit, meaning = doc[name]
        default = "required" if name in required else _default_text(name, defaults.get(name))
        out.append(FieldRef(name, unit, default, _valid(kind, name), meaning, (kind, name) in ANNOUNCED))
    return out


def table_kinds() -> list[str]:
    """Every table kind the loader knows (the reference's sections), in reading order."""
    kinds = list(_loader_tables())
    stray = sorted(set(MEANINGS) - set(kinds))
    if stray:
        raise ValueError(f"the spec reference documents tables the loader does not know: {stray}")
    return kinds


# ----------------------------------------------------------------------------- the page
_TITLES = {
    "top": "Top-level keys",
    "device": "`[device]`: the mechanism (required)",
    "motor": "`[motor]` (optional: without it the device is passive-only)",
    "brake": "`[brake]` (optional: without it the device is active-only)",
    "encoder": "`[encoder]` (optional: without it the position sensor is ideal)",
    "scenarios": "`[scenarios.NAME]`: one runnable experiment",
    "report.sweep": "`[report] sweep = { ... }`: a sweep the report includes",
}


def _title(kind: str) -> str:
    if kind in _TITLES:
        return _TITLES[kind]
    coll, _, typ = kind.partition(":")
    if coll == "trajectory":
        return f"Trajectory `\"{typ}\"` (fields of an impedance operator with `trajectory = \"{typ}\"`)"
    return f"`[{coll}.NAME]` with `type = \"{typ}\"`"


#: Fields whose unit is the same on a linear axis (a phase is an angle either way).
_SAME_ON_LINEAR = ("phase",)


def _unit(unit: str, field: str = "") -> str:
    from ..models.units import Units

    lin = unit if field in _SAME_ON_LINEAR else Units("linear").text(unit)
    return f"{unit} ({lin})" if unit and lin != unit else unit


_INTRO = """# Spec reference

Generated by `python -m stabkit.cli.spec_reference > docs/spec.md` from the loader's own tables
(`stabkit/spec/schema.py`, `stabkit/spec/study.py`, `stabkit/spec/report_table.py`), the model classes'
defaults and the valid ranges (`stabkit.models.actuators.RANGES`, `stabkit.spec.study.STUDY_RANGES`);
`tests/test_spec_reference.py` fails when this file and the loader differ. Do not edit by hand.

A spec is one TOML file. SI units throughout, rotary names by default; with `axis = "linear"` read the
unit in parentheses (the numbers are the same). Every problem is one line naming the file, the table and
the field, e.g. `error: bench.toml: [device]: J: must be > 0, got 0`. Unknown tables and fields are refused.

Named tables: `[operators.NAME]`, `[environments.NAME]`, `[controllers.NAME]` and `[scenarios.NAME]`
hold tables under names you choose; each operator, environment and controller has a `type` that decides
its fields (listed below, per type). A scenario combines one of each by name.

Defaults marked **announced** change what a simulation does: `stabkit simulate` prints one line on stderr
for each one it uses (`note: [operators.hand] stiffness not given: using 0 N m/rad ...`), so that nothing
happens silently.

`stabkit simulate --scenario NAME` and `stabkit sweep --scenario NAME` resolve NAME the same way: the
spec's `[scenarios.NAME]` first; otherwise `virtual-wall` is the built-in scenario (the device released at
rest from 0.05 rad into a spring-damper wall at 0, rendered by the motor alone, 2 s; `sweep` sets K and B
from `--param`, `simulate` renders K = half the passive limit 2b/((2d+1)T), B = 0), announced on stderr.
"""


def reference_text() -> str:
    """The Markdown of ``docs/spec.md``."""
    parts = [_INTRO]
    groups = {"operators": "`type`: " + ", ".join(f'`"{t}"`' for t in ST.OPERATOR_TYPES),
              "environments": "`type`: " + ", ".join(f'`"{t}"`' for t in ST.ENVIRONMENT_TYPES),
              "controllers": "`type`: " + ", ".join(f'`"{t}"`' for t in ST.CONTROLLER_TYPES)}
    seen = set()
    for kind in table_kinds():
        coll = kind.partition(":")[0]
        if coll in groups and coll not in seen:
            seen.add(coll)
            parts.append(f"## `[{coll}.NAME]`\n\nRequired field {groups[coll]}.\n")
        if kind == "trajectory:push-release":
            parts.append("## Trajectories of an impedance operator\n\n`trajectory = "
                         + " | ".join(f'"{t}"' for t in ST._TRAJECTORY_FIELDS) + "` (default `\"push-release\"`).\n")
        if kind == "report.sweep":
            parts.append("## `[report]`\n\nWhat `stabkit report` adds to its standard sections. One field: "
                         "`sweep`, an inline table; the report then shows the sweep's agreement maps "
                         "(stable, passive; simulation against analysis), as `stabkit sweep --html` does.\n\n"
                         "```toml\n[report]\nsweep = { scenario = \"virtual-wall\", params = [\"K=1:60:30\", "
                         "\"B=0:0.005:20\"], duration = 2.0 }\n```\n")
        level = "###" if coll in groups or coll == "trajectory" or kind == "report.sweep" else "##"
        fields = fields_of(kind)
        parts.append(f"{level} {_title(kind)}\n")
        if not fields:
            parts.append("No parameters.\n")
            continue
        rows = ["| field | unit | default | valid | meaning |", "|---|---|---|---|---|"]
        for f in fields:
            default = f.default + (" (**announced**)" if f.announced and f.default != "required" else "")
            meaning = f.meaning.replace("|", "\\|")  # a bar inside a Markdown table cell
            rows.append(f"| `{f.name}` | {_unit(f.unit, f.name)} | {default} | {f.valid} | {meaning} |")
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


# ----------------------------------------------------------------------------- notes of `simulate`
def _given(spec: Any, coll: str, name: str) -> Mapping[str, Any]:
    return (getattr(spec, "tables", {}) or {}).get(coll, {}).get(name, {}) or {}


def _notes_for(where: str, kind: str, table: Mapping[str, Any], values: Mapping[str, str]) -> Iterator[str]:
    for f in fields_of(kind):
        if (kind, f.name) in ANNOUNCED and f.name not in table and f.default != "required":
            value = values.get(f.name) or (f"{f.default} {f.unit}".strip())
            yield f"[{where}] {f.name} not given: using {value}"


def default_notes(spec: Any, scenario: str) -> list[str]:
    """One line per announced default the scenario ``scenario`` of ``spec`` uses (see :data:`ANNOUNCED`)."""
    sc_table = _given(spec, "scenarios", scenario)
    sc = getattr(spec, "scenarios", {}).get(scenario)
    if sc is None or not sc_table:
        return []  # a built-in scenario, announced by the CLI
    out: list[str] = []
    if "operator" not in sc_table:
        out.append(f"[scenarios.{scenario}] operator not given: the device is isolated (no hand), at rest at 0")
    elif isinstance(sc.operator, O.ImpedanceOperator):
        name = sc_table["operator"]
        table = _given(spec, "operators", name)
        where = f"operators.{name}"
        if "trajectory" not in table:
            tr = sc.operator.trajectory
            fields = ", ".join(f"{f} = {getattr(tr, a)}" for f, (_, a) in ST._TRAJECTORY_FIELDS["push-release"].items()
                               if f not in table)
            out.append(f"[{where}] trajectory not given: using push-release ({fields})")
            out += [n for n in _notes_for(where, "operators:impedance", table, {}) if " trajectory " not in n]
        else:
            out += list(_notes_for(where, "operators:impedance", table, {}))
            if table.get("trajectory") == "push-release":
                out += list(_notes_for(where, "trajectory:push-release", table, {}))
    env_name = sc_table.get("environment", "")
    env_table = _given(spec, "environments", env_name)
    env_kind = f"environments:{env_table.get('type', '')}"
    if env_kind in MEANINGS:
        env = sc.environment
        out += list(_notes_for(f"environments.{env_name}", env_kind, env_table,
                               {"k2": f"10 k1 = {getattr(env, 'k2', 0):g} N m/rad"}))
    ctl_name = sc_table.get("controller", "")
    ctl_table = _given(spec, "controllers", ctl_name)
    ctl_kind = f"controllers:{ctl_table.get('type', '')}"
    if ctl_kind in MEANINGS:
        d = spec.device
        k_lim = float(default_k_lim(d.b, d.T, d.delay, d.fractional_delay))
        values = {"k_lim": (f"the passive limit of a spring delayed {d.delay}T + {d.fractional_delay:g} s = "
                            f"{k_lim:.4g} N m/rad" if d.fractional_delay > 0 else f"2b/((2d+1)T) = {k_lim:.4g} N m/rad"),
                  "b_eff": f"the device's b = {d.b:g} N m s/rad"}
        if spec.motor is not None:
            values["tau_sat"] = f"the motor's tau_max = {spec.motor.tau_max:g} N m"
        out += list(_notes_for(f"controllers.{ctl_name}", ctl_kind, ctl_table, values))
    if "velocity_filter_hz" not in sc_table and not isinstance(sc.controller, C.MotorOnly):
        out.append(f"[scenarios.{scenario}] velocity_filter_hz not given: the controller uses the unfiltered "
                   "backward difference of the measured position")
    return out


def main() -> int:
    """``python -m stabkit.cli.spec_reference``: the reference on stdout."""
    sys.stdout.write(reference_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
