"""``stabkit validate [SPEC] [--json]``: every prediction against its simulation."""
from __future__ import annotations

import argparse
import sys

from ..spec import load_spec
from .common import add_progress_flags, add_spec_argument, dump_json, located, show_progress

EXIT_DISAGREE = 1


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="check every analytic prediction against simulation",
                       description="Run every verdict the spec supports; exit code 1 if any disagrees.")
    add_spec_argument(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    add_progress_flags(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..report.build import verdict_rows_of  # lazy: keep start-up of other commands fast
    from ..models.units import units_of
    from ..validation.formatting import verdict_summary
    from ..validation.run import validate

    spec = load_spec(args.spec)
    with located(spec):
        result = validate(spec, progress=show_progress(args))
    if args.json:
        sys.stdout.write(dump_json(result.as_dict(), units=units_of(spec)) + "\n")
    else:
        rows = []
        for v in verdict_rows_of(result.verdicts, units_of(spec)):  # the report's formatting (units only on numbers)
            if v.status == "not_applicable":
                rows.append(f"n/a {v.name}\n      not applicable: {v.reason or 'the device does not support this check'}")
                continue
            mark = "ok " if v.agree else "NO "
            rows.append(f"{mark} {v.name}\n      predicted {v.predicted_text} | measured {v.measured_text} | {v.tolerance}")
        rows.append(verdict_summary(result.verdicts))
        sys.stdout.write("\n".join(rows) + "\n")
    return 0 if result.all_agree else EXIT_DISAGREE
