"""Start-up time of ``stabkit report``: import, first report on a fresh install, later reports.

``python benchmarks/bench_startup.py [--spec FILE] [--repeat N] [--no-old] [--old-root DIR]
[--force-helpers] [--no-compile] [--json]``

First it byte-compiles the checkout(s) (``python -m compileall -q stabkit``,
unless ``--no-compile``): an installed stabkit has its ``.pyc`` files, but a
machine with ``PYTHONDONTWRITEBYTECODE=1`` never writes them, and every
fresh process would then compile stabkit's modules from source. That cost is
its own line (``stabkit's modules from source``): the warm report with the
``.pyc`` files of stabkit ignored (the other packages keep theirs).

Every figure is the wall time and the CPU time (user + system, with the
processes it waited for: the warm-up child, the forked analyses and sections) of a
fresh ``python`` process (this checkout first on ``PYTHONPATH``):

* baseline: ``python -c "import numpy, scipy"`` (the floor of any start-up);
* import: ``import stabkit.cli.main, stabkit.validation.study, stabkit.report``;
* cold report: ``stabkit report`` with ``NUMBA_CACHE_DIR`` and
  ``STABKIT_CACHE_DIR`` pointing to new empty directories (numba compiles
  every kernel the report runs, the formulas are derived with sympy);
* warm report: the same command again, caches filled (the median of ``--repeat``,
  alternated with the pre-change path's warm runs);
* a cold report without the warm-up child (``STABKIT_NO_WARMUP=1``: the
  general kernel compiles in the report's own process, after the wall kernel);
* a warm report in one process (``STABKIT_NO_FORK=1``: no forked child computing
  the analyses beside the validation, :func:`stabkit.validation.warmup.fork_call`,
  nor drawing half of the figures, :mod:`stabkit.report.parallel`);
* the pre-change path, in the same run (unless ``--no-old``): with
  ``--old-root DIR``, the checkout in DIR (say ``git worktree add DIR REV``)
  run the same way with its own empty caches; without, this checkout with the
  kernels' parallel form for every run (``parallel_form.PARALLEL_WORK = 0``),
  no warm-up child, no forked children and no formula cache
  (``STABKIT_CACHE_DIR=""``); cold and warm.

Each line prints the seconds and the ratio to the baseline; the old path's
lines also the ratio new / old. The machine is shared: run it when it is idle
(``uptime``), the load average is printed with the figures. The warm-up child
and the forked children start only when a CPU is idle (load average below the
CPUs minus one, :func:`stabkit.validation.warmup.spare_cpu`); ``--force-helpers``
starts them whatever the load, to measure what they buy on a busy machine.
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

# the console script's own entry (run(): its exit path included)
_REPORT = ("import sys; {pre}sys.argv = ['stabkit', 'report'{spec}, '-o', {out!r}, '--quiet']; "
           "from stabkit.cli.main import run; run()")
# the parallel form for every run: its threshold lives in parallel_form (engine_numba before)
_OLD = ("import importlib.util as _u, stabkit.simulation.engine_numba as e; e._PARALLEL_WORK = 0; "
        "p = __import__('stabkit.simulation.parallel_form', fromlist=['_']) "
        "if _u.find_spec('stabkit.simulation.parallel_form') else e; p.PARALLEL_WORK = 0; ")
# stabkit's .pyc files unread: SourceLoader.get_code skips the bytecode when path_stats raises OSError
_NO_PYC = ("import importlib._bootstrap_external as _E; _ps = _E.SourceFileLoader.path_stats; "
           "_E.SourceFileLoader.path_stats = lambda self, p: (_ for _ in ()).throw(OSError(p)) "
           "if p.startswith({root!r}) else _ps(self, p); ")
# (_spare_cpu: its name in checkouts before it was public)
_FORCE = "import stabkit.validation.warmup as w; w.spare_cpu = w._spare_cpu = lambda: True; "


def _timed(code: str, env: dict) -> tuple[float, float]:
    """Wall and CPU time of ``python -c code`` in a fresh process (raises if it fails).

    The CPU time is the user + system time of the process and of the children it waited for.
    """
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, code)
    return wall, usage.ru_utime + usage.ru_stime


def _median(runs: list[tuple[float, float]]) -> tuple[float, float]:
    return statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs)


def _env(numba_dir: str, cache_dir: str, warmup: bool = True, root: Path = ROOT) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=numba_dir, STABKIT_CACHE_DIR=cache_dir)
    for flag in ("STABKIT_NO_WARMUP", "STABKIT_NO_FORK"):
        env.pop(flag, None)
    if not warmup:
        env["STABKIT_NO_WARMUP"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(root)] + [p for p in [os.environ.get("PYTHONPATH")] if p])
    return env


class _Path:
    """One way of running ``stabkit report``, with its own new, empty caches under ``tmp``."""

    def __init__(self, tmp: Path, tag: str, spec: str | None, old: bool = False, warmup: bool = True,
                 force: bool = False, fork: bool = True, root: Path | None = None, pyc: bool = True) -> None:
        nb, sc = tmp / f"numba-{tag}", tmp / f"cache-{tag}"
        nb.mkdir()
        sc.mkdir()
        emulated = old and root is None  # the old path as flags of this checkout
        self.env = _env(str(nb), "" if emulated else str(sc), warmup=warmup and not emulated, root=root or ROOT)
        if emulated or not fork:
            self.env["STABKIT_NO_FORK"] = "1"
        pre = ((_OLD if emulated else "") + (_FORCE if force and not emulated else "")
               + ("" if pyc else _NO_PYC.format(root=str((root or ROOT) / "stabkit"))))
        self.code = _REPORT.format(pre=pre, spec=f", {spec!r}" if spec else "", out=str(tmp / f"{tag}.html"))

    def run(self) -> tuple[float, float]:
        return _timed(self.code, self.env)

    def share_cache(self, other: "_Path") -> "_Path":
        """Use ``other``'s (filled) caches: the same code path, warm."""
        self.env["NUMBA_CACHE_DIR"] = other.env["NUMBA_CACHE_DIR"]
        self.env["STABKIT_CACHE_DIR"] = other.env["STABKIT_CACHE_DIR"]
        return self


def _rows(tmp: Path, spec: str | None, repeat: int, no_old: bool, force: bool,
          old_root: Path | None) -> dict[str, tuple[float, float]]:
    """Every figure of the benchmark (seconds of wall and CPU), old and new paths alternated."""
    rows: dict[str, tuple[float, float]] = {}
    env = _env(str(tmp / "numba-none"), "")
    rows[BASELINE] = _median([_timed("import numpy, scipy", env) for _ in range(3)])
    rows["import stabkit (cli, validation.study, report)"] = _median(
        [_timed("import stabkit.cli.main, stabkit.validation.study, stabkit.report", env) for _ in range(3)])
    new = _Path(tmp, "new", spec, force=force)
    rows[COLD] = new.run()
    rows["stabkit report, cold, no warm-up child"] = _Path(tmp, "nochild", spec, warmup=False).run()
    old = None if no_old else _Path(tmp, "old", spec, old=True, force=force, root=old_root)
    if old is not None:
        rows["pre-change path, cold"] = old.run()
    serial = _Path(tmp, "serial", spec, force=force, fork=False).share_cache(new)
    source = _Path(tmp, "source", spec, force=force, pyc=False).share_cache(new)
    warm: dict[str, list[tuple[float, float]]] = {"new": [], "serial": [], "source": [], "old": []}
    for _ in range(repeat):  # alternated, so that a change of the machine's load hits every path
        warm["new"].append(new.run())
        warm["serial"].append(serial.run())
        warm["source"].append(source.run())
        if old is not None:
            warm["old"].append(old.run())
    rows[WARM] = _median(warm["new"])
    rows["stabkit report, warm, one process (STABKIT_NO_FORK)"] = _median(warm["serial"])
    rows["stabkit report, warm, stabkit's modules from source"] = _median(warm["source"])
    if old is not None:
        rows["pre-change path, warm"] = _median(warm["old"])
    return rows


BASELINE = "baseline: python -c 'import numpy, scipy'"
COLD = "stabkit report, cold (empty numba and stabkit caches)"
WARM = "stabkit report, warm"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=None, help="spec file (default: the embedded bench)")
    ap.add_argument("--repeat", type=int, default=3, help="warm reports per path (median; default 3)")
    ap.add_argument("--no-old", action="store_true", help="skip the pre-change path")
    ap.add_argument("--old-root", default=None, help="a checkout of the pre-change code (its own path)")
    ap.add_argument("--force-helpers", action="store_true",
                    help="start the warm-up child and the forked children whatever the load")
    ap.add_argument("--no-compile", action="store_true",
                    help="do not byte-compile the checkout(s) first (python -m compileall -q stabkit)")
    ap.add_argument("--json", action="store_true", help="also print the figures as one JSON object")
    args = ap.parse_args()
    spec = str(Path(args.spec).resolve()) if args.spec else None
    if not args.no_compile:
        for root in [ROOT] + ([Path(args.old_root).resolve()] if args.old_root else []):
            subprocess.run([sys.executable, "-m", "compileall", "-q", "stabkit"], cwd=root, check=True)
    with tempfile.TemporaryDirectory(prefix="stabkit-bench-startup-") as d:
        rows = _rows(Path(d), spec, max(1, args.repeat), args.no_old, args.force_helpers,
                     Path(args.old_root).resolve() if args.old_root else None)
    base_w, base_c = rows[BASELINE]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; stabkit "
          + ("byte-compiled first (compileall)" if not args.no_compile else "as found (no compileall)"))
    print(f"{'figure':52s} {'wall s':>7s} {'x base':>7s} {'CPU s':>7s} {'x base':>7s}")
    for name, (w, c) in rows.items():
        extra = ""
        if name.startswith("pre-change"):
            ref_w, ref_c = rows[COLD if "cold" in name else WARM]
            extra = f"   new / old: wall {ref_w / w:.2f}, CPU {ref_c / c:.2f}"
        print(f"{name:52s} {w:7.2f} {w / base_w:7.1f} {c:7.2f} {c / base_c:7.1f}{extra}")
    if args.json:
        print(json.dumps(rows))


if __name__ == "__main__":
    main()
