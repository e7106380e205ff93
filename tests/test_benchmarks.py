"""The benchmark scripts run and print every figure (sizes shrunk: speed itself is not tested here).

Speed targets live in the benchmarks (the machine is shared and noisy); this
only guards against a benchmark that no longer runs or silently drops a row.
"""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # each runs a benchmark script (about 7 s and 110 s measured)

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
ROWS = ("stabkit simulate (numba", "stabkit simulate (numpy", "python-control input_output_response",
        "plain Python per-step loop", "hand-written compiled loop", "(numba, general kernel")


def test_bench_simulator_prints_every_row_with_ratios():
    out = subprocess.run([sys.executable, str(BENCH / "bench_simulator.py"), "--grid", "6", "--duration", "0.02",
                          "--members", "8", "--steps", "100"], capture_output=True, text=True, check=True,
                         timeout=600).stdout
    lines = out.splitlines()
    for name in ROWS:
        row = [ln for ln in lines if ln.strip().startswith(name)]
        assert len(row) == 1, (name, out)
        sps, ratio = (float(x) for x in row[0].split()[-2:])
        assert math.isfinite(sps) and sps > 0 and ratio > 0
    for name in ("scalar kernel", "blocked kernel", "hand loop", "interleaved hand loop"):  # the per-core rows
        row = [ln for ln in lines if ln.startswith(f"  {name} ")]
        assert len(row) == 1 and float(row[0].split()[len(name.split())]) > 0, (name, out)
    assert re.search(r"blocked / scalar sweep kernel = [\d.]+; .* speeds the bare hand loop by [\d.]+", out)
    for needle in ("linear wall", "stabkit sweep CLI", "hybrid loop", "hybrid / linear"):
        assert needle in out, (needle, out)
    assert re.search(r"stabkit sweep CLI .* end to end [\d.]+ s = [\d.e+]+ steps/s", out)
    # the sweeps did the work they claim: 6 x 6 points x round(0.02 s / 2e-4 s) samples
    m = re.search(r"sweep: 6x6 \(K, B\) grid x 0.02 s at T = 2e-4 s = ([\d.e+]+) scenario-steps", out)
    assert m and float(m.group(1)) == 36 * 100


def test_bench_sweep_reports_memory_and_throughput():
    out = subprocess.run([sys.executable, str(BENCH / "bench_sweep.py"), "--n", "30", "--duration", "0.02",
                          "--workers", "2"], capture_output=True, text=True, check=True, timeout=600).stdout
    rep = json.loads(out)
    assert rep["points"] == 900 and rep["workers"] == 2 and rep["n_chunks"] >= 2
    assert rep["n_steps"] == 100 and rep["grid"] == "30 x 30"
    # the workers were counted: the sampler saw them beside the parent (getrusage of the children counts
    # only reaped workers, and the sampled tree sum is not ordered against the parent's peak)
    assert rep["most_processes"] >= 2 and rep["peak_rss_tree_sum_MiB"] > 0 and rep["peak_rss_parent_MiB"] > 0
    assert rep["scenario_steps_per_s"] > 0 and 0 <= rep["agreement"]["stable"] <= 1
