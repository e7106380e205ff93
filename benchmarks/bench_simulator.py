"""Steps per second of the same virtual-wall scenario in four implementations, and a sweep.

Scenario: bench device (J = 1e-4 kg m^2, b = 2.5e-3 N m s/rad, T = 2e-4 s),
motor 0.302 N m (saturating), 2000-count encoder, unilateral spring wall
K = 20 N m/rad at 0, released from theta0 = 0.01 rad, omega0 = 0.

* stabkit numba: ``simulate(..., engine="numba")`` batched over 1000 members
  (K spread 5..50 N m/rad), summaries only; the JIT start-up (compile, or
  load from numba's on-disk cache) is timed separately by a first small call.
  This shape runs on the dedicated kernel :mod:`stabkit.simulation.kernel_wall`;
  the last row is the same run on the general kernel (for comparison).
* stabkit numpy: the same with ``engine="numpy"`` (the reference engine).
* python-control: ``input_output_response`` of a discrete nonlinear iosys of
  the same sampled loop (exact ZOH update matrix), few steps (it is slow).
* plain Python: a per-step scalar loop.
* hand-written compiled loop: the sweep's linear wall (spring-damper on the
  quantized position, saturated motor, exact ZOH) as a bare ``numba.njit``
  loop over 1000 of the sweep's (K, B) points, 5 s each, on one core (the
  baseline: the sweep's target is half of two such cores).

Per core: the sweep's kernels on the same 1000 points (the virtual-wall
scenario's run: in-kernel measurements, no ledger), the scalar one
(``kernel_wall._kernel_sweep``) and the blocked one
(:mod:`stabkit.simulation.kernel_sweep_block`, blocks of members in lockstep),
next to the hand-written loop and to the same loop interleaved the same way
(blocks of members in lockstep, vectorised): one numba thread, CPU time, the
four alternated, medians of 5. The blocked kernel's gain over the scalar one
comes from the interleaving, not from less work, and the interleaved hand loop
shows what that trick does to the bare loop, so both ratios are printed.

Sweep (run in a fresh Python process, so that start-up is honest): a
100 x 100 grid of (K, B) (K 0..100 N m/rad, B -0.01..0.05 N m s/rad) x 5 s of
the linear wall (SpringDamperWall, quantized encoder, saturated motor,
motor-only), released from theta0 = 0.01 rad, summaries only
(``keep_series=False, events=False``), end to end: process start, imports,
first-call JIT start-up, setup, kernel, SimResult. Then the full hybrid loop
(energy + stiffness bounding, 2 N m brake with Karnopp stick-slip, default
8 sub-steps) on the same grid and duration, and the ratio hybrid / linear.

Product path: ``stabkit sweep --scenario virtual-wall --param K=0:100:100
--param B=-0.01:0.05:100 --duration 5 --json`` timed around the whole command
(a fresh process: interpreter start, imports, spec, one worker process running
the grid's chunks in batches on all cores' numba threads (the grid shares one
setup, :mod:`stabkit.sweep.run`), its numba cache load, the wall
kernel without the energy ledger (:mod:`stabkit.sweep.lean`) with the
in-kernel measurements, the imposed-motion probes, the analytic predictions,
the JSON on stdout); the wall sweep's target of 5e7 scenario-steps/s applies
to this number, and it is printed as a ratio to the one-core hand-written
compiled loop (``sweep end-to-end / one-core compiled loop``, target 1.6 on
2 cores). The fresh-process child also times the virtual-wall scenario's
analytic predictions of the same grid (``predict``, imports included), which
the command computes in its parent while the worker simulates. The "one
simulate call" row runs the whole ledger (``simulate`` itself), which the
command's kernel skips.

In-process timings are the best of ``REPEAT`` = 3 runs (the per-core rows: medians of 5 alternated
runs in CPU time); the fresh-process ``simulate`` sweep runs once, the command ``--cli-runs`` times
(default 3; the median run is used). stabkit's ``.pyc`` files are written first, as an installed
package has them (where ``PYTHONDONTWRITEBYTECODE`` is set, a fresh process would otherwise compile
stabkit's modules from source).

Run: ``python benchmarks/bench_simulator.py`` (``--quick`` for a 1 s sweep; ``--help`` for sizes).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import control
import numpy as np
import scipy.linalg

from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import UnilateralWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate

J, b, T, TAU, COUNTS, K, TH0 = 1e-4, 2.5e-3, 2e-4, 0.302, 2000, 20.0, 0.01
Q = 2 * math.pi / COUNTS
A = np.array([[0.0, 1.0, 0.0], [0.0, -b / J, 1.0 / J], [0.0, 0.0, 0.0]])
PHI = scipy.linalg.expm(A * T)  # ZOH: [theta, omega, tau] held torque


#: each in-process timing is the best of this many runs (the machine is shared: the minimum is
#: the least disturbed run, as timeit does)
REPEAT = 3


def _best(fn) -> float:
    """Shortest wall time of REPEAT calls of fn() [s]."""
    best = math.inf
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _torque(theta):
    thq = Q * math.floor(theta / Q + 0.5)
    tau = -K * thq if thq > 0 else 0.0
    return min(max(tau, -TAU), TAU)


def _run_stabkit(engine, n_members, n_steps):
    dev = Device(J=J, b=b, T=T)
    Ks = np.linspace(5.0, 50.0, n_members)
    return simulate(dev, Motor(TAU), None, Encoder(COUNTS), NoOperator(theta0=TH0), UnilateralWall(K=K),
                    MotorOnly(), n_steps * T, batch={"K": Ks}, keep_series=False, events=False, engine=engine)


def bench_stabkit(engine, n_members=1000, n_steps=5000):
    t0 = time.perf_counter()
    _run_stabkit(engine, 2, 10)  # start-up: JIT compile or cache load (numba)
    t_start = time.perf_counter() - t0
    dt = _best(lambda: _run_stabkit(engine, n_members, n_steps))
    return n_members * n_steps / dt, t_start


def bench_general_kernel(n_members=1000, n_steps=5000):
    """The same run on the general numba kernel (the dedicated wall kernel switched off)."""
    sim = sys.modules["stabkit.simulation.simulate"]
    sim._WALL_FASTPATH = False
    try:
        return bench_stabkit("numba", n_members, n_steps)
    finally:
        sim._WALL_FASTPATH = True


def bench_python_control(n_steps=1000):
    def upd(t, x, u, params):
        tau = _torque(x[0])
        z = PHI @ np.array([x[0], x[1], tau])
        return z[:2]

    sys_ = control.nlsys(upd, lambda t, x, u, params: x[:1], states=2, inputs=1, outputs=1, dt=T)
    tt = np.arange(n_steps) * T
    dt = _best(lambda: control.input_output_response(sys_, tt, np.zeros(n_steps), X0=[TH0, 0.0]))
    return n_steps / dt


def bench_plain(n_steps=20000):
    p = PHI.tolist()

    def loop():
        th, om = TH0, 0.0
        for _ in range(n_steps):
            tau = _torque(th)
            th, om = (p[0][0] * th + p[0][1] * om + p[0][2] * tau,
                      p[1][0] * th + p[1][1] * om + p[1][2] * tau)

    return n_steps / _best(loop)


_LOOPS = {}


def _hand_loops():
    """The hand-written loops (numba, compiled on first use): ``(one member after another, interleaved)``.

    Both run the sweep's linear wall (spring-damper wall ``K x + B (x_k - x_{k-1})/T`` on the quantized
    position, saturated motor, exact ZOH of the device) from the release, members ``Ks[i], Bs[i]``, and
    return the sum of the final angles. No measurements, no ledger, no divergence checks: the bare dynamics.
    The interleaved one takes blocks of ``lanes`` members through each sample together (their state in
    the rows of a small array, the sample a loop over the lanes that LLVM vectorises): the trick of
    :mod:`stabkit.simulation.kernel_sweep_block`, applied to the bare loop.
    """
    if not _LOOPS:
        from numba import njit

        @njit(cache=False)
        def loop(Ks, Bs, n, q, tau_max, T, th0, p00, p01, p02, p10, p11, p12):
            qi = 1.0 / q
            acc = 0.0
            for i in range(Ks.size):
                k, bb = Ks[i], Bs[i]
                th, om = th0, 0.0
                x_prev = q * np.floor(th * qi + 0.5)
                for _ in range(n):
                    x = q * np.floor(th * qi + 0.5)
                    tau = -(k * x + bb * (x - x_prev) / T)
                    x_prev = x
                    tau = min(max(tau, -tau_max), tau_max)
                    th, om = p00 * th + p01 * om + p02 * tau, p10 * th + p11 * om + p12 * tau
                acc += th
            return acc

        @njit(cache=False)
        def interleaved(Ks, Bs, n, q, tau_max, T, th0, p00, p01, p02, p10, p11, p12, lanes):
            qi = 1.0 / q
            acc = 0.0
            for i0 in range(0, Ks.size, lanes):
                L = min(lanes, Ks.size - i0)
                st = np.empty((5, L))  # th, om, x_prev, K, B
                for j in range(L):
                    st[0, j], st[1, j], st[2, j] = th0, 0.0, q * np.floor(th0 * qi + 0.5)
                    st[3, j], st[4, j] = Ks[i0 + j], Bs[i0 + j]
                for _ in range(n):
                    for j in range(L):
                        th, om = st[0, j], st[1, j]
                        x = q * np.floor(th * qi + 0.5)
                        tau = -(st[3, j] * x + st[4, j] * (x - st[2, j]) / T)
                        st[2, j] = x
                        tau = min(max(tau, -tau_max), tau_max)
                        st[0, j], st[1, j] = p00 * th + p01 * om + p02 * tau, p10 * th + p11 * om + p12 * tau
                for j in range(L):
                    acc += st[0, j]
            return acc

        _LOOPS.update(loop=loop, interleaved=interleaved)
    return _LOOPS["loop"], _LOOPS["interleaved"]


def _grid_points(n_K, n_B):
    """The ``n_K x n_B`` subset of the sweep's (K, B) grid the per-core rows run, flattened."""
    Kg, Bg = np.meshgrid(np.linspace(0.0, 100.0, n_K), np.linspace(-0.01, 0.05, n_B), indexing="ij")
    return Kg.ravel(), Bg.ravel()


def _loop_args():
    return (Q, TAU, T, 0.01, PHI[0, 0], PHI[0, 1], PHI[0, 2], PHI[1, 0], PHI[1, 1], PHI[1, 2])


def bench_compiled_loop(n_K=10, n_B=100, duration=5.0):
    """A hand-written numba loop of the sweep's dynamics, one core: the baseline of the sweep target.

    The linear wall of the sweep (:func:`_hand_loops`), released from 0.01 rad, for an ``n_K x n_B``
    subset of the sweep's (K, B) grid, ``duration`` each, members one after the other on one core.
    """
    loop = _hand_loops()[0]
    Ks, Bs = _grid_points(n_K, n_B)
    n = int(round(duration / T))
    loop(Ks[:2], Bs[:2], 10, *_loop_args())  # compile
    return Ks.size * n / _best(lambda: loop(Ks, Bs, n, *_loop_args()))


def _sweep_kernel_inputs(n_K, n_B, duration):
    """The wall kernel's inputs of the sweep's run (virtual-wall scenario of the bench spec, in-kernel
    measurements, no ledger) on the ``n_K x n_B`` points: ``(C, MC, WallRun)``."""
    from stabkit.simulation import engine_numba as EN
    from stabkit.simulation import kernel_wall as KW
    from stabkit.simulation.setup import build_setup
    from stabkit.spec import load_default
    from stabkit.sweep import virtual_wall_scenario
    from stabkit.sweep.lean import _DEFAULTS
    from stabkit.sweep.run import _n_steps, _sim_options

    sc = virtual_wall_scenario(load_default())
    Ks, Bs = _grid_points(n_K, n_B)
    opts = _sim_options(sc, _n_steps(sc, duration))
    s = build_setup(sc.device, sc.motor, sc.brake, sc.encoder, sc.operator, sc.environment, sc.controller,
                    duration, **{**_DEFAULTS, **opts, "batch": {"K": Ks, "B": Bs}})
    C = EN._wall_coefficients(s, EN._reduce(s))
    run = KW.WallRun(n_steps=s.n_steps, delay=s.delay, qmode=EN._qmode(s), record_every=s.record_every, maxev=0,
                     keep=False, T=s.T, q=s.q, a_f=s.a_f, theta_limit=s.theta_limit, omega_limit=s.omega_limit,
                     m=s.lti[1].shape[1], n_rec=s.n_rec, ledger=False)
    return C, EN._measure_coefficients(s.p, s.Jt, s.T), run


def bench_per_core(n_K=10, n_B=100, duration=5.0, repeat=5):
    """Per-core steps/s of the sweep's kernels and of the hand-written loops, on the same points.

    The scalar ledger-free wall kernel (``kernel_wall._kernel_sweep``, what ``run_wall`` runs), the blocked
    one (:mod:`stabkit.simulation.kernel_sweep_block`), the hand-written loop and the interleaved hand-written
    loop (:func:`_hand_loops`, blocks of the kernel's ``LANES``), on one numba thread, CPU time
    (``time.process_time``), the four alternated ``repeat`` times: the medians, as a dict of steps/s.
    The kernels do what the sweep needs (the measurements every 1 ms, divergence, tail, runaway work); the
    hand loops only the dynamics.
    """
    import numba

    from stabkit.simulation import kernel_sweep_block as KB
    from stabkit.simulation import kernel_wall as KW

    C, MC, run = _sweep_kernel_inputs(n_K, n_B, duration)
    Ks, Bs = _grid_points(n_K, n_B)
    loop, interleaved = _hand_loops()
    n = run.n_steps
    fns = {"scalar kernel": lambda: KW.run_wall(C, run, MC), "blocked kernel": lambda: KB.run_block(C, run, MC),
           "hand loop": lambda: loop(Ks, Bs, n, *_loop_args()),
           "interleaved hand loop": lambda: interleaved(Ks, Bs, n, *_loop_args(), KB.LANES)}
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for f in fns.values():  # compile / load from the cache
            f()
        times = {k: [] for k in fns}
        for _ in range(repeat):
            for k, f in fns.items():
                t0 = time.process_time()
                f()
                times[k].append(time.process_time() - t0)
    finally:
        numba.set_num_threads(threads)
    # the hand loops take n samples per member, the kernels n + 1 readings and n steps: count n for all
    return {k: Ks.size * n / float(np.median(v)) for k, v in times.items()}


def bench_cli_sweep(duration=5.0, n=100, runs=3):
    """``stabkit sweep`` end to end in fresh processes, ``runs`` times.

    Returns (scenario-steps/s, wall s, its own steps/s, workers) of the median run, and every run's wall time.
    """
    argv = [sys.executable, "-m", "stabkit", "sweep", "--scenario", "virtual-wall", "--param", f"K=0:100:{n}",
            "--param", f"B=-0.01:0.05:{n}", "--no-progress", "--json", "--duration", str(duration)]
    done = []
    for _ in range(max(1, runs)):
        t0 = time.perf_counter()
        out = subprocess.run(argv, capture_output=True, text=True, check=True)
        done.append((time.perf_counter() - t0, json.loads(out.stdout)))
    wall, res = sorted(done, key=lambda d: d[0])[len(done) // 2]
    steps = res["n_points"] * res["n_steps"]
    return (steps / wall, wall, res["scenario_steps_per_s"], res["n_workers"]), [d[0] for d in done]


def compile_bytecode() -> bool:
    """Write stabkit's ``.pyc`` files (as an installed package has them) before the fresh-process timings.

    Where ``PYTHONDONTWRITEBYTECODE`` is set (this machine sets it), every fresh process would
    compile stabkit's modules from source, about 0.2 s that a user's install does not pay.
    Returns whether the variable was set.
    """
    import compileall

    import stabkit

    compileall.compile_dir(os.path.dirname(stabkit.__file__), quiet=1)
    return bool(os.environ.get("PYTHONDONTWRITEBYTECODE"))


# the sweep runs in a child process (fresh interpreter: start-up included)
_SWEEP_CHILD = r"""
import json, sys, time
t_proc = time.perf_counter()
import numpy as np
from stabkit.models.actuators import Brake, Device, Encoder, Motor
from stabkit.models.controllers import EnergyStiffnessBounding, MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
t_import = time.perf_counter() - t_proc
duration, n = float(sys.argv[1]), int(sys.argv[2])
dev = Device(J=1e-4, b=2.5e-3, T=2e-4)
K, B = np.meshgrid(np.linspace(0.0, 100.0, n), np.linspace(-0.01, 0.05, n), indexing="ij")
common = dict(batch={"K": K, "B": B}, keep_series=False, events=False, engine="numba")
def run(brake, ctrl, dur):
    return simulate(dev, Motor(0.302), brake, Encoder(2000), NoOperator(theta0=0.01), SpringDamperWall(K=1.0),
                    ctrl, dur, **common)
t0 = time.perf_counter()
simulate(dev, Motor(0.302), None, Encoder(2000), NoOperator(theta0=0.01), SpringDamperWall(K=1.0), MotorOnly(),
         0.001, engine="numba")
# runs above parallel_form.PARALLEL_WORK use the kernels' parallel form: load (or compile) it before timing,
# for both kernels, so that neither timed run below pays for it
from stabkit.simulation.parallel_form import PARALLEL_WORK as _PARALLEL_WORK
d_warm = max(0.001, 1.1 * _PARALLEL_WORK / K.size * dev.T)
run(None, MotorOnly(), d_warm)
run(Brake(2.0), EnergyStiffnessBounding(), d_warm / 8)  # 8 sub-steps with friction
t_jit = time.perf_counter() - t0
t0 = time.perf_counter()
r = run(None, MotorOnly(), duration)
t_lin = time.perf_counter() - t0
t_e2e = time.perf_counter() - t_proc
t0 = time.perf_counter()
rh = run(Brake(2.0), EnergyStiffnessBounding(), duration)
t_hyb = time.perf_counter() - t0
# the analytic predictions the sweep command computes beside its workers (imports of what they need included)
from stabkit.spec import load_default
from stabkit.spec.grid import make_grid
from stabkit.sweep.scenario import get_scenario
t0 = time.perf_counter()
sc = get_scenario(load_default(), "virtual-wall", None)
pts = make_grid([f"K=0:100:{n}", f"B=-0.01:0.05:{n}"], sc.sweepable).points()
sc.predict(pts)
t_pred = time.perf_counter() - t0
# the imposed-motion probes the workers add to each point's measurement (stabkit.sweep.scenario.measure_released)
from stabkit.sweep.probe import probe_wall_work
t0 = time.perf_counter()
z = np.zeros(pts["K"].size)
for lo in range(0, z.size, 1250):  # the sweep's chunks
    sl = slice(lo, lo + 1250)
    probe_wall_work({"K": pts["K"][sl], "B": pts["B"][sl], "tau_max": z[sl] + sc.motor.tau_max, "theta_w": z[sl],
                     "b": z[sl] + sc.device.b, "coulomb": z[sl], "current_lag": z[sl]}, sc.device.T, sc.device.delay,
                    sc.encoder.resolution, "round", amplitude_ref=z[sl] + sc.operator.theta0)
t_probe = time.perf_counter() - t0
print(json.dumps(dict(t_import=t_import, t_jit=t_jit, t_lin=t_lin, t_e2e=t_e2e, t_hyb=t_hyb, t_pred=t_pred,
                      t_probe=t_probe,
                      steps=int(round(duration / 2e-4)) * n * n, substeps=rh.substeps,
                      n_stable=int(r.stable.sum()), n_stable_h=int(rh.stable.sum()),
                      n_passive=int(r.passive.sum()), n_passive_h=int(rh.passive.sum()))))
"""


def bench_sweep(duration=5.0, n=100):
    out = subprocess.run([sys.executable, "-c", _SWEEP_CHILD, str(duration), str(n)], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 s sweeps instead of 5 s")
    ap.add_argument("--grid", type=int, default=100, help="sweep points per axis (default 100)")
    ap.add_argument("--duration", type=float, default=None, help="sweep seconds per point (default 5, --quick 1)")
    ap.add_argument("--members", type=int, default=1000, help="batch size of the in-process rows (default 1000)")
    ap.add_argument("--steps", type=int, default=5000, help="samples of the in-process rows (default 5000)")
    ap.add_argument("--cli-runs", type=int, default=3, help="runs of the sweep command (its median is used)")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    duration = args.duration if args.duration is not None else (1.0 if args.quick else 5.0)
    n, nm, ns = args.grid, args.members, args.steps
    no_pyc = compile_bytecode()
    sw = bench_sweep(duration, n)  # first, in a fresh process (the cache state is what it is)
    (cli_sps, cli_wall, cli_pool, cli_workers), cli_walls = bench_cli_sweep(duration, n, args.cli_runs)
    jit, jit_start = bench_stabkit("numba", nm, ns)
    npy, _ = bench_stabkit("numpy", n_members=nm, n_steps=max(ns // 5, 1))
    rows = [(f"stabkit simulate (numba, batch {nm})", jit),
            (f"stabkit simulate (numpy, batch {nm})", npy),
            ("python-control input_output_response", bench_python_control(min(1000, ns))),
            ("plain Python per-step loop", bench_plain(4 * ns)),
            ("hand-written compiled loop (numba, 1 core)", bench_compiled_loop(n_K=max(n // 10, 1), n_B=n,
                                                                           duration=duration)),
            (f"  (numba, general kernel, batch {nm})", bench_general_kernel(nm, ns)[0])]
    ref, compiled = rows[2][1], rows[4][1]
    print(f"{'implementation':42s} {'steps/s':>14s} {'x python-control':>18s}")
    for name, sps in rows:
        print(f"{name:42s} {sps:14.4g} {sps / ref:18.3g}")
    print(f"numba / numpy: {jit / npy:.1f}x   numba / plain loop: {jit / rows[3][1]:.1f}x   "
          f"(numba start-up in this process: {jit_start:.2f} s, excluded above)")
    print(f"dedicated wall kernel / general kernel: {jit / rows[5][1]:.2f}x")
    pc = bench_per_core(n_K=max(n // 10, 1), n_B=n, duration=duration)
    hand, inter = pc["hand loop"], pc["interleaved hand loop"]
    print(f"per core (one numba thread, CPU time, medians of 5 alternated runs; {max(n // 10, 1) * n} sweep points "
          f"x {duration:g} s):")
    for name in ("scalar kernel", "blocked kernel", "hand loop", "interleaved hand loop"):
        print(f"  {name:40s} {pc[name]:14.4g} = {pc[name] / hand:.2f} x hand loop, "
              f"{pc[name] / inter:.2f} x interleaved hand loop")
    print(f"  blocked / scalar sweep kernel = {pc['blocked kernel'] / pc['scalar kernel']:.2f}; the gain is the "
          f"interleaving of members: the same trick speeds the bare hand loop by {inter / hand:.2f}")
    steps = sw["steps"]
    print(f"sweep: {n}x{n} (K, B) grid x {duration:g} s at T = 2e-4 s = {steps:.3g} scenario-steps, "
          "summaries only")
    print(f"  linear wall (quantized, saturated, motor only): kernel+setup {sw['t_lin']:.2f} s "
          f"= {steps / sw['t_lin']:.3g} steps/s; end to end {sw['t_e2e']:.2f} s = {steps / sw['t_e2e']:.3g} steps/s "
          f"(imports {sw['t_import']:.2f} s, first-call JIT start-up {sw['t_jit']:.2f} s); "
          f"{sw['n_stable']} of {n * n} did not diverge")
    print(f"  stabkit sweep CLI (measurements + predictions + JSON, {cli_workers} cores): end to end "
          f"{cli_wall:.2f} s = {cli_sps:.3g} steps/s (target 5e7 on 100x100 x 5 s; pool phase alone {cli_pool:.3g}) "
          f"= {cli_sps / (2 * compiled):.3g} x two cores of the hand-written compiled loop, "
          f"{cli_sps / ref:.3g} x python-control, {cli_sps / rows[3][1]:.3g} x the plain Python loop")
    print(f"  the command's {len(cli_walls)} runs: " + ", ".join(f"{w:.2f}" for w in cli_walls) + " s (the median used; "
          + ("stabkit's .pyc written first: this machine sets PYTHONDONTWRITEBYTECODE)" if no_pyc else
             "stabkit's .pyc written first)"))
    print(f"  sweep end-to-end / one-core compiled loop = {cli_sps / compiled:.2f} (target >= 1.6 on this 2-core "
          f"machine; the CLI's predictions alone take {sw['t_pred']:.2f} s in a fresh process, beside the workers, "
          f"and the grid's imposed-motion probes {sw['t_probe']:.2f} s on one core, in the worker)")
    print(f"  where the sweep command's time goes: one core of the compiled loop would take {steps / compiled:.2f} s; "
          f"the same grid as one simulate call (both cores) {sw['t_lin']:.2f} s; the command {cli_wall:.2f} s, of "
          f"which its pool phase {steps / cli_pool:.2f} s")
    print(f"  hybrid loop (energy+stiffness bounding, brake stick-slip, {sw['substeps']} sub-steps): "
          f"{sw['t_hyb']:.2f} s = {steps / sw['t_hyb']:.3g} steps/s = {steps / sw['t_hyb'] / ref:.3g} x python-control; "
          f"full hybrid loop / linear wall = {sw['t_hyb'] / sw['t_lin']:.2f} x the time per scenario-step "
          f"(hybrid / linear; limit 3); {sw['n_stable_h']} of {n * n} did not diverge")


if __name__ == "__main__":
    main()
