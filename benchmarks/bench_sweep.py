"""Peak memory and throughput of the README's reference sweep: virtual-wall, K x B = 100 x 100, 2 s at 5 kHz.

``python benchmarks/bench_sweep.py [--n 100] [--duration 2] [--workers N] [--engine auto|numpy|numba]``
``python benchmarks/bench_sweep.py --stream 1000000 [--duration 0.002]``

``--stream N``: instead, a 4-parameter grid of about N points (K x B x J x b
of the embedded bench's virtual wall) run by the ``stabkit sweep --csv``
command in a subprocess, which streams the rows to the file as the chunks
come in; reports its peak summed RSS (target: under 2 GiB at 10^6 points),
the rows written, and the same grid's held (``--json``-style) estimate
``estimate_sweep_memory`` for comparison.

Measures

* peak RSS: ``resource.getrusage`` (RUSAGE_SELF = the parent, RUSAGE_CHILDREN
  = the largest reaped child; with the ``forkserver`` start method -- used
  here because the sampler thread runs -- that child is the small fork
  server, the workers being its children) and, sampled every 0.1 s with psutil, the
  peak of the *summed* RSS of the whole process tree (parent + workers: the
  number to hold against the 2 GiB budget);
* scenario-steps/s = points x samples / wall time of the simulation phase
  (``SweepResult.scenario_steps_per_s``), and the end-to-end wall time;
* the agreement of measured and predicted stability / passivity.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import threading
import time


def _tree_rss_sampler(stop: threading.Event, out: dict) -> None:
    import psutil

    me = psutil.Process(os.getpid())
    peak, most = 0, 1
    while not stop.is_set():
        total = 0
        try:
            procs = [me] + me.children(recursive=True)
        except psutil.Error:
            procs = [me]
        for p in procs:
            try:
                total += p.memory_info().rss
            except psutil.Error:
                pass
        peak, most = max(peak, total), max(most, len(procs))
        stop.wait(0.1)
    out["peak_tree_rss"], out["most_processes"] = peak, most


def stream(points: int, duration: float, workers: int | None) -> dict:
    """Peak RSS of ``stabkit sweep --csv`` on a 4-parameter grid of about ``points`` points."""
    import subprocess
    import sys
    import tempfile

    import psutil

    n = max(2, round(points ** 0.25))
    params = [f"K=1:100:{n}", f"B=0:0.01:{n}", f"J=8e-5:1.2e-4:{n}", f"b=1e-3:4e-3:{n}"]
    with tempfile.TemporaryDirectory() as tmp:
        csv = os.path.join(tmp, "grid.csv")
        cmd = [sys.executable, "-m", "stabkit", "sweep", "--scenario", "virtual-wall", "--duration", str(duration),
               "--no-progress", "--csv", csv] + [a for p in params for a in ("--param", p)]
        if workers:
            cmd += ["--workers", str(workers)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        peak = most = 0
        ps = psutil.Process(proc.pid)
        while proc.poll() is None:
            try:
                procs = [ps] + ps.children(recursive=True)
                total = sum(p.memory_info().rss for p in procs)
                peak, most = max(peak, total), max(most, len(procs))
            except psutil.Error:
                pass
            time.sleep(0.1)
        out, err = proc.communicate()
        total = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"stabkit sweep failed ({proc.returncode}): {err.strip()}")
        with open(csv, "rb") as f:
            rows = sum(1 for _ in f) - 1
        size = os.path.getsize(csv)
    from stabkit.sweep.run import estimate_sweep_memory, PARENT_PER_POINT

    held = n ** 4 * PARENT_PER_POINT
    return {"grid": " x ".join([str(n)] * 4), "points": n ** 4, "rows_written": rows, "csv_MiB": size / 2**20,
            "duration_s": duration, "total_wall_s": total, "peak_rss_tree_sum_MiB": peak / 2**20,
            "most_processes": most, "rows_held_by_run_sweep_MiB (estimate)": held / 2**20,
            "ratio_peak_to_held_rows": peak / held if held else None, "summary": out.strip().splitlines()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="points per axis (default 100)")
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--engine", default=None, help="simulate engine (default: simulate's)")
    ap.add_argument("--stream", type=int, default=None, metavar="N",
                    help="measure the streamed CSV of a 4-parameter grid of about N points instead")
    args = ap.parse_args()
    if args.stream:
        print(json.dumps(stream(args.stream, args.duration if args.duration != 2.0 else 0.002, args.workers),
                         indent=2))
        return

    from stabkit.spec import load_spec
    from stabkit.sweep import run_sweep

    spec = load_spec(None)
    params = [f"K=1:200:{args.n}", f"B=0:0.01:{args.n}"]
    opts = {"engine": args.engine} if args.engine else None
    stop, out = threading.Event(), {}
    th = threading.Thread(target=_tree_rss_sampler, args=(stop, out), daemon=True)
    th.start()
    t0 = time.perf_counter()
    r = run_sweep(spec, "virtual-wall", params, duration=args.duration, n_workers=args.workers, progress=True,
                  simulate_options=opts)
    total = time.perf_counter() - t0
    stop.set()
    th.join()
    ru_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    ru_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    report = {
        "grid": f"{args.n} x {args.n}", "duration_s": r.duration, "n_steps": r.n_steps, "points": r.n_points,
        "executor": r.executor, "workers": r.n_workers, "chunk_size": r.chunk_size, "n_chunks": r.n_chunks,
        "engine": args.engine or "default",
        "scenario_steps_per_s": r.scenario_steps_per_s, "sim_wall_s": r.wall_time, "total_wall_s": total,
        "peak_rss_parent_MiB": ru_self / 2**20, "peak_rss_largest_worker_MiB": ru_child / 2**20,
        "peak_rss_tree_sum_MiB": out.get("peak_tree_rss", 0) / 2**20,
        # processes seen at once by the sampler (RUSAGE_CHILDREN counts only workers already reaped)
        "most_processes": out.get("most_processes", 1),
        "memory_estimate_MiB": r.memory_estimate / 2**20,
        "agreement": r.agreement,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
