"""``stabkit report [SPEC] [-o FILE] [--quiet]``: the main job (README's first command)."""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from ..spec import load_spec
from .common import add_progress_flags, add_spec_argument, located, show_progress


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="write the self-contained HTML stability report",
                       description="Compute every analysis, simulate, validate, and write one HTML file "
                                   "(default: reports/<spec name>.html).")
    add_spec_argument(p)
    p.add_argument("-o", "--output", metavar="FILE", help="output file (default: reports/<spec name>.html)")
    add_progress_flags(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..validation.warmup import fewer_collections

    with fewer_collections():  # the imports below too (a report's module graph)
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from ..output import check_target
    from ..report import write_report  # lazy: keep start-up of other commands fast
    from ..validation.study import run_study

    spec = load_spec(args.spec)
    # checked before the (long) computation; only the default location may create its folder
    if args.output is not None:
        out = check_target(args.output, "-o")
    else:
        out = check_target(Path("reports") / f"{spec.name}.html", create_parent=True)
    bar = None
    if show_progress(args):
        from tqdm import tqdm

        bar = tqdm(total=8 if spec.report_sweep is not None else 7, desc="report", unit="step", file=sys.stderr,
                   leave=False)

    def progress(msg: str) -> None:
        if bar is not None:
            bar.set_postfix_str(msg)
            bar.update(1)

    try:
        with located(spec):
            study = run_study(spec, progress=progress)
        command = "stabkit " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "stabkit report"
        progress("writing")
        path = write_report(study, out, command=command)
    finally:
        if bar is not None:
            bar.close()
    if not args.quiet:
        from ..validation.formatting import verdict_summary

        size = f" ({path.stat().st_size / 1024:.0f} KiB)" if out.is_file else ""
        print(f"wrote {path}{size}: {verdict_summary(study.verdicts)}", file=sys.stderr)
    return 0

