"""``stabkit sweep``: a grid of simulations beside the analytic predictions.

``stabkit sweep [SPEC] --scenario NAME --param NAME=START:STOP:NUM [--param ...]
[--duration S] [--scheduler tcp://HOST:PORT] [--workers N] [--json | --csv FILE]``
"""
from __future__ import annotations

import argparse
import sys

from ..errors import InputError
from .common import (MAX_CONNECT_TIMEOUT, add_hardware_flags, add_spec_argument, builtin_note, check_seconds,
                     dump_json, integer, located, number, spec_with_overrides)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="simulate a parameter grid of a scenario beside the analytic predictions",
        description="Run the grid of a scenario (e.g. --param K=1:200:100 --param B=0:0.01:50 on virtual-wall), "
        "measure for each point whether the released device stayed bounded (no growth), came to rest (no "
        "sustained cycle above ~1.5 encoder counts) and was passive, and put the analytic predictions beside "
        "them: bounded from the exact linear boundary (and the motor's saturation cycle), at rest from the "
        "describing functions of the quantizer and saturation followed from the release (and Coulomb friction; "
        "a linearly stable quantized loop: whether the release is caught on an exact quantizer orbit, null where "
        "undecided), passive from Colgate-Schenkel (and the amplitudes Coulomb friction keeps passive). 'stable' (= at_rest) and 'predicted_stable' (= predicted_at_rest) are "
        "kept for older callers; 'linear_stable' is the exact linear boundary. Any other scenario of the spec (an operator, a controller, an environment) "
        "is run as 'stabkit simulate' runs it and measured bounded, stable (no sustained oscillation), passive "
        "and its energies, beside the predictions that apply (null elsewhere). A --param may also be a path "
        "SECTION.FIELD into the spec (device.T, environment.k2, operator.stiffness, controller.k_lim, "
        "scenario.velocity_filter_hz...). Local processes by default, or an existing "
        "dask.distributed cluster with --scheduler.",
        epilog="Flags (JSON/CSV column 'flags', one warning line per kind on stderr): 'short-release' - the "
        "release is under 2 encoder counts from the wall, rest and chatter look alike: release farther (theta0 "
        "of the scenario's operator, or --param theta0=...) or use a finer encoder; 'motor-saturates' - "
        "tau_max < K * release or < K * 2 counts, the linear loop is never rendered: release closer, lower K or "
        "raise tau_max (--param tau_max=... or [motor] tau_max); 'slow-transient' - the predicted motion "
        "settles (predicted_settle_time) or reaches its cycle only after the measured tail starts, so the run "
        "measures the transient: lengthen --duration to test the end state (predicted_final_*); 'undecided' - "
        "capture on a quantizer orbit and rest are about equally likely: predicted_at_rest is null there and left "
        "out of the agreement; 'capture-saturates' - the quantizer orbit the release is likeliest caught on "
        "saturates the motor (K * capture_amplitude > tau_max), where the capture criterion's linear loop is not "
        "what runs: read predicted_at_rest there with care, or lower K or raise tau_max.",
    )
    add_spec_argument(p)
    add_hardware_flags(p)
    p.add_argument("--scenario", required=True,
                   help="scenario name ([scenarios.NAME] in the spec); without such a table, virtual-wall is the "
                   "built-in released-device scenario (a note on stderr says so)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=START:STOP:NUM",
                   help="swept parameter, NUM values from START to STOP inclusive; NAME is a parameter of the "
                   "scenario (K, B...) or a path SECTION.FIELD into the spec (device.T, environment.k2...); repeat "
                   "for more axes (the first is the slowest grid index)")
    p.add_argument("--duration", type=number, help="simulated time per point [s] (default: the scenario's)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--workers", type=integer, help="local worker processes (default: all cores)")
    p.add_argument("--chunk-size", dest="chunk_size", type=integer, help="points per batched simulation")
    p.add_argument("--connect-timeout", dest="connect_timeout", type=number, default=5.0,
                   help="seconds to wait for the scheduler (default 5, at most 3600)")
    p.add_argument("--worker-timeout", dest="worker_timeout", type=number, default=300.0,
                   help="with --scheduler: seconds with no worker before the sweep fails (default 300)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar on stderr")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="one JSON object on stdout")
    out.add_argument("--csv", metavar="FILE", help="write one row per point to FILE")
    p.add_argument("--html", metavar="FILE", help="write the agreement maps (bounded, at rest, passive, with the "
                   "predicted boundaries) of a 2-D grid to FILE: a self-contained HTML page")
    p.add_argument("--png", metavar="FILE", help="write the agreement maps of a 2-D grid to FILE as a PNG image")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ..sweep import executors
    from ..sweep import run as _sweep_machinery  # noqa: F401  (before the fork: the worker inherits it)

    # the local worker starts numba (its import and first cache load) while this process reads the spec and plans
    spare = args.scheduler is None and args.workers is None and executors.prestart()
    try:
        return _run(args)
    finally:
        if spare:
            executors.drop_spare()


def _run(args: argparse.Namespace) -> int:
    from ..output import check_target
    from ..sweep import iter_sweep, run_sweep
    from ..models.units import units_of

    spec = spec_with_overrides(args)
    if not args.param:
        raise InputError("--param", "give at least one NAME=START:STOP:NUM")
    csv_target = check_target(args.csv, "--csv") if args.csv is not None else None  # before the run
    maps = {flag: check_target(getattr(args, flag[2:]), flag) for flag in ("--html", "--png")
            if getattr(args, flag[2:]) is not None}
    if maps and len(args.param) != 2:
        raise InputError(next(iter(maps)), f"the agreement maps need a 2-D grid: give exactly two --param, "
                         f"got {len(args.param)}")
    on_stdout = [f for f, t in [("--json", None), ("--csv", csv_target), *maps.items()]
                 if (f == "--json" and args.json) or (t is not None and t.is_stdout)]
    if len(on_stdout) > 1:
        raise InputError(on_stdout[1], f"'-' (stdout) cannot be combined with {on_stdout[0]}: both write to stdout")
    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers", "sets local processes; with --scheduler the cluster's workers run the sweep "
                         "(start them with 'dask worker ... --nthreads 1')")
    if args.connect_timeout is not None:
        check_seconds("--connect-timeout", args.connect_timeout, MAX_CONNECT_TIMEOUT)
    if args.duration is not None:
        from ..spec.study import check_duration

        check_duration("--duration", args.duration, spec.device.T)
    builtin_note(spec, args.scenario, "sweeping")
    kw = dict(duration=args.duration, scheduler=args.scheduler, n_workers=args.workers, chunk_size=args.chunk_size,
              progress=args.progress, connect_timeout=args.connect_timeout, worker_timeout=args.worker_timeout)
    streamed = csv_target is not None and not maps
    with located(spec, spec.scenarios.get(args.scenario), args):
        if streamed:  # rows go to the file as the chunks come in: a grid of any size in bounded memory
            from ..output import write_output
            from ..sweep.result import stream_csv

            run_ = iter_sweep(spec, args.scenario, args.param, **kw)
            write_output(csv_target, stream_csv(run_))
            result = run_.result
        else:
            result = run_sweep(spec, args.scenario, args.param, **kw)
    for line in result.warnings:
        sys.stderr.write(f"stabkit sweep: warning: {line}\n")
    if maps:
        write_maps(result, maps, spec)
    if args.json:
        # one row per grid point: compact, a 100 x 100 grid indented costs ~0.4 s to write
        sys.stdout.write(dump_json(result.to_json_dict(), compact=True, units=units_of(spec)) + "\n")
    elif csv_target is not None:
        if not streamed:
            result.write_csv(csv_target)
        # with the rows on stdout, the summary goes to stderr so that stdout stays one CSV
        text_out = sys.stderr if csv_target.is_stdout else sys.stdout
        text_out.write(result.as_text() + f"\n  wrote {result.n_points} rows to {args.csv}\n")
    elif not any(t.is_stdout for t in maps.values()):
        sys.stdout.write(result.as_text() + "\n")
    else:
        sys.stderr.write(result.as_text() + "\n")
    return 0


def write_maps(result, targets: dict, spec) -> None:
    """Write the agreement maps to each ``--html`` / ``--png`` target."""
    import shlex

    from ..output import write_output
    from ..report.sweep_maps import maps_page, maps_png
    from ..models.units import units_of

    u = units_of(spec)
    command = "stabkit " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "stabkit sweep"
    for flag, target in targets.items():
        data = maps_page(result, u, command) if flag == "--html" else maps_png(result, u)
        write_output(target, data)
