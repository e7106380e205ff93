"""Start-up time of ``stabkit report``: import, first report on a fresh install, later reports.

``python benchmarks/bench_startup.py [--spec FILE] [--repeat N] [--no-old] [--json]``

Every figure is the wall time of a fresh ``python`` process (this checkout
first on ``PYTHONPATH``):

* baseline: ``python -c "import numpy, scipy"`` (the floor of any start-up);
* import: ``import stabkit.cli.main, stabkit.validation.study, stabkit.report``;
* cold report: ``stabkit report`` with ``NUMBA_CACHE_DIR`` and
  ``STABKIT_CACHE_DIR`` pointing to new empty directories (numba compiles
  every kernel the report runs, the formulas are derived with sympy);
* warm report: the same command again, caches filled (the median of ``--repeat``,
  alternated with the pre-change path's warm runs);
* a cold report without the warm-up child (``STABKIT_NO_WARMUP=1``: the
  general kernel compiles in the report's own process, after the wall kernel);
* the pre-change path, in the same run (unless ``--no-old``): the kernels'
  parallel form for every run (``engine_numba._PARALLEL_WORK = 0``), no
  warm-up child and no formula cache (``STABKIT_CACHE_DIR=""``), cold and warm.

Each line prints the seconds and the ratio to the baseline; the old path's
lines also the ratio new / old. The machine is shared: run it when it is idle
(``uptime``), the load average is printed with the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_REPORT = ("import sys; {pre}sys.argv = ['stabkit', 'report'{spec}, '-o', {out!r}, '--quiet']; "
           "from stabkit.cli.main import main; sys.exit(main())")
_OLD = "import stabkit.simulation.engine_numba as e; e._PARALLEL_WORK = 0; "


def _timed(code: str, env: dict) -> float:
    """Wall time of ``python -c code`` in a fresh process (raises if it fails)."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _env(numba_dir: str, cache_dir: str, warmup: bool = True) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=numba_dir, STABKIT_CACHE_DIR=cache_dir)
    env.pop("STABKIT_NO_WARMUP", None)
    if not warmup:
        env["STABKIT_NO_WARMUP"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return env


class _Path:
    """One way of running ``stabkit report``, with its own new, empty caches under ``tmp``."""

    def __init__(self, tmp: Path, tag: str, spec: str | None, old: bool = False, warmup: bool = True) -> None:
        nb, sc = tmp / f"numba-{tag}", tmp / f"cache-{tag}"
        nb.mkdir()
        sc.mkdir()
        self.env = _env(str(nb), "" if old else str(sc), warmup=warmup and not old)
        self.code = _REPORT.format(pre=_OLD if old else "", spec=f", {spec!r}" if spec else "",
                                   out=str(tmp / f"{tag}.html"))

    def run(self) -> float:
        return _timed(self.code, self.env)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=None, help="spec file (default: the embedded bench)")
    ap.add_argument("--repeat", type=int, default=2, help="warm reports per path (median; default 2)")
    ap.add_argument("--no-old", action="store_true", help="skip the pre-change path")
    ap.add_argument("--json", action="store_true", help="also print the figures as one JSON object")
    args = ap.parse_args()
    args.repeat = max(1, args.repeat)
    spec = str(Path(args.spec).resolve()) if args.spec else None
    rows: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="stabkit-bench-startup-") as d:
        tmp = Path(d)
        env = _env(str(tmp / "numba-none"), "")
        rows["baseline: python -c 'import numpy, scipy'"] = statistics.median(
            _timed("import numpy, scipy", env) for _ in range(3))
        rows["import stabkit (cli, validation.study, report)"] = statistics.median(
            _timed("import stabkit.cli.main, stabkit.validation.study, stabkit.report", env) for _ in range(3))
        new = _Path(tmp, "new", spec)
        rows["stabkit report, cold (empty numba and stabkit caches)"] = new.run()
        rows["stabkit report, cold, no warm-up child"] = _Path(tmp, "nochild", spec, warmup=False).run()
        old = None if args.no_old else _Path(tmp, "old", spec, old=True)
        if old is not None:
            rows["pre-change path, cold"] = old.run()
        warm: dict[str, list[float]] = {"new": [], "old": []}
        for _ in range(args.repeat):  # alternated, so that a change of the machine's load hits both
            warm["new"].append(new.run())
            if old is not None:
                warm["old"].append(old.run())
        rows["stabkit report, warm"] = statistics.median(warm["new"])
        if old is not None:
            rows["pre-change path, warm"] = statistics.median(warm["old"])
    base = rows["baseline: python -c 'import numpy, scipy'"]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'figure':58s} {'seconds':>8s} {'x baseline':>10s}")
    for name, t in rows.items():
        extra = ""
        if name.startswith("pre-change"):
            ref = rows["stabkit report, cold (empty numba and stabkit caches)" if "cold" in name
                       else "stabkit report, warm"]
            extra = f"   new / old = {ref / t:.2f}"
        print(f"{name:58s} {t:8.2f} {t / base:10.1f}{extra}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
