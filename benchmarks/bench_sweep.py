"""Peak memory and throughput of the README's reference sweep: virtual-wall, K x B = 100 x 100, 2 s at 5 kHz.

``python benchmarks/bench_sweep.py [--n 100] [--duration 2] [--workers N] [--engine auto|numpy|numba]``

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="points per axis (default 100)")
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--engine", default=None, help="simulate engine (default: simulate's)")
    args = ap.parse_args()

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
