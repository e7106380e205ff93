"""``stabkit simulate [SPEC] --scenario NAME [--duration S] [--csv FILE] [--json]``."""
from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from typing import Any, Iterator

import numpy as np

from ..errors import InputError
from ..spec import load_spec
from .common import note, BUILTIN_SCENARIOS, add_spec_argument, dump_json, located, number, resolve_scenario

#: Oscillation in contact above this many encoder counts is "sustained" (not stable).
OSCILLATION_COUNTS = 2.0
#: Without ``--csv`` a run longer than this many samples keeps summaries only: the series-based
#: measurements (contact oscillation, displayed stiffness) are then null with the reason.
SUMMARY_ONLY_SAMPLES = 2_000_000


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate one scenario of a spec",
                       description="Simulate one scenario of the spec (default: the embedded bench).")
    add_spec_argument(p)
    p.add_argument("--scenario", required=True,
                   help="scenario name ([scenarios.NAME] in the spec); without such a table, "
                   f"{', '.join(BUILTIN_SCENARIOS)} is the built-in released-device scenario (a note on stderr says so)")
    p.add_argument("--duration", type=number, help="override the scenario's duration [s]")
    p.add_argument("--csv", metavar="FILE", help="write the time series to FILE (CSV)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(handler=run)


def summarize(spec: Any, scenario: Any, res: Any) -> dict[str, Any]:
    """The CLI contract's summary of a scalar run."""
    from ..models.environment import UnilateralWall
    from ..validation.measure import contact_oscillation, wall_stiffness

    kept = res.series is not None
    m = res.member(0) if kept else None
    events = res.member_events(0)
    q = spec.encoder.resolution if spec.encoder is not None else 0.0
    threshold = max(OSCILLATION_COUNTS * q, 1e-4)
    osc = contact_oscillation(res.t, m["theta"], events) if kept else None
    diverged = not bool(np.all(res.stable))
    sustained = bool(osc is not None and math.isfinite(osc) and osc > threshold)
    known = res.passive_known is None or bool(np.all(res.passive_known))
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "controller": scenario.controller_name,
        "environment": scenario.environment_name,
        "operator": scenario.operator_name,
        "duration": res.duration,
        "stable": not diverged and not sustained,
        "diverged": diverged,
        "diverged_at": float(res.diverged_at) if diverged else None,
        "sustained_oscillation": sustained if kept else None,
        "contact_oscillation_ptp": osc,
        "series": None if kept else (f"not kept: {round(res.duration / res.T) + 1} samples is more than {SUMMARY_ONLY_SAMPLES} "
                                     "without --csv; the contact oscillation and the stiffness fit need them"),
        "passive": bool(np.all(res.passive)) if known else None,  # null: not judged (see "reason")
        "reason": str(res.reason) if res.reason is not None and str(res.reason) else None,
        "min_operator_work": float(res.min_operator_work),
        "min_observer": float(res.min_observer),  # the names of SimResult's summaries
        "min_motor_energy": float(res.min_motor_energy),
        "max_penetration": float(res.max_penetration),
        "ledger_error": float(res.ledger_error),
        "final_ledger": {k: float(v) for k, v in res.final_ledger.items()},
        "events": [{"time": float(t), "name": n} for t, n in events],
    }
    if isinstance(scenario.environment, UnilateralWall) and not kept:
        out.update(motor_stiffness=None, brake_stiffness=None, total_stiffness=None, wall_contact=None)
    elif isinstance(scenario.environment, UnilateralWall):
        fit = wall_stiffness(res.t, m, events, spec.brake.tau_max if spec.brake else None, spec.device.delay)
        for key in ("motor", "brake", "total"):  # null: no contact, or a contact too short to fit
            x = getattr(fit, key) if fit else None
            out[f"{key}_stiffness"] = x if x is not None and math.isfinite(x) else None
        out["wall_contact"] = fit is not None
    return out


#: Controllers that never command the brake (its share of a wall's stiffness does not apply).
_NO_BRAKE = ("MotorOnly", "PassivityController", "KimRyuEnergyBounding")


def stiffness_line(spec: Any, scenario: Any, summary: dict[str, Any]) -> str:
    """The text line of the fitted wall stiffness: only the shares that apply, or why none was measured."""
    if summary.get("series"):
        return "stiffness: not measured (the series was not kept; --csv FILE records it)"
    if not summary.get("wall_contact"):
        return "stiffness: not measured (the device never entered the wall)"
    uses_brake = spec.brake is not None and type(scenario.controller).__name__ not in _NO_BRAKE
    keys = ("motor", "brake", "total") if uses_brake else ("motor",)
    if all(summary[f"{k}_stiffness"] is None for k in keys):
        return ("stiffness: not measured (from the first contact to the first reversal or motor saturation "
                "there are too few samples to fit a slope)")
    parts = [f"{k} {summary[f'{k}_stiffness']:.4g}" if summary[f"{k}_stiffness"] is not None else f"{k} n/a (too short)"
             for k in keys]
    why = "" if uses_brake else " (motor alone: the controller does not use the brake)"
    return f"stiffness (contact to motor saturation): {', '.join(parts)} N m/rad{why}"


def _oscillation_text(ptp: float) -> str:
    """The contact oscillation, or why there is none to measure (never "nan")."""
    if ptp is None or not math.isfinite(ptp):
        return "no oscillation in contact measured: no contact long enough"
    return f"{ptp:.3g} rad peak-to-peak in contact"


def series_csv(res: Any, rows_per_chunk: int = 4096) -> Iterator[str]:
    """The time series of member 0 as CSV text, in chunks (a long run is not one giant string)."""
    m = res.member(0)
    names = ["t"] + [k for k in m if k != "t"]
    cols = [np.asarray(res.t)] + [np.asarray(m[k]) for k in names[1:]]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for start in range(0, len(cols[0]), rows_per_chunk):
        for row in zip(*(c[start:start + rows_per_chunk] for c in cols)):
            w.writerow([f"{x:.10g}" for x in row])
        yield buf.getvalue()
        buf.seek(0)
        buf.truncate()
    if buf.tell():
        yield buf.getvalue()  # header of an empty series


def run(args: argparse.Namespace) -> int:
    from ..output import check_target, write_output
    from ..validation.run import run_scenario  # lazy: keep start-up of other commands fast
    from ..models.units import units_of

    spec = load_spec(args.spec)
    scenario = resolve_scenario(spec, args.scenario)
    from .spec_reference import default_notes

    for text in default_notes(spec, scenario.name):
        note(text)
    overrides = {}
    if args.duration is not None:
        import dataclasses

        from ..spec.study import check_duration

        check_duration("--duration", args.duration, spec.device.T)
        scenario = dataclasses.replace(scenario, duration=args.duration)
    csv_target = check_target(args.csv, "--csv") if args.csv is not None else None  # before the run
    to_stdout = csv_target is not None and csv_target.is_stdout
    if to_stdout and args.json:
        raise InputError("--csv", "'-' (stdout) cannot be combined with --json: both write to stdout")
    if csv_target is None and scenario.duration / spec.device.T + 1 > SUMMARY_ONLY_SAMPLES:
        overrides["keep_series"] = False  # bounded memory: nobody asked for the series
    with located(spec, scenario, args):
        res = run_scenario(spec, scenario, **overrides)
        summary = summarize(spec, scenario, res)
    if csv_target is not None:
        write_output(csv_target, series_csv(res))
    # with the series on stdout, the summary goes to stderr so that stdout stays one CSV
    text_out = sys.stderr if to_stdout else sys.stdout
    if args.json:
        sys.stdout.write(dump_json(summary, units=units_of(spec)) + "\n")
    else:
        ev = ", ".join(f"{e['name']} {e['time']:.3f} s" for e in summary["events"][:12])
        more = " ..." if len(summary["events"]) > 12 else ""
        lines = [
            f"scenario {scenario.name}: {scenario.controller_name} on {scenario.environment_name}, "
            f"operator {scenario.operator_name}, {res.duration:g} s",
            f"stable: {summary['stable']} (diverged: {summary['diverged']}, sustained oscillation: "
            + (f"{summary['sustained_oscillation']}, {_oscillation_text(summary['contact_oscillation_ptp'])})"
               if summary["series"] is None else f"not measured: series {summary['series']})"),
            f"passive: {'not judged' if summary['passive'] is None else summary['passive']} (min operator work "
            f"{summary['min_operator_work']:.4g} J)",
            f"motor energy observer min: {summary['min_observer']:.4g} J (motor port energy min "
            f"{summary['min_motor_energy']:.4g} J)",
            f"max penetration: {summary['max_penetration']:.4g} rad",
        ]
        if "total_stiffness" in summary:
            lines.append(stiffness_line(spec, scenario, summary))
        if summary["reason"]:
            lines.append(f"reason: {summary['reason']}")
        lines.append(f"events: {ev}{more}")
        text_out.write("\n".join(lines) + "\n")
    return 0
