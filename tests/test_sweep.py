"""Sweep engine and ``stabkit sweep`` (README, "Sweeps").

Independent references: the grid order against numpy.meshgrid; the
predictions against paper eq. (1) written out here and against
python-control closed-loop poles; the measurements against the linear
theory of the unquantized, unsaturated wall (exact rendered stiffness,
Colgate-Schenkel margin); local / distributed / chunked runs against each
other (bit-identical); errors through the real CLI entry point.
"""
from __future__ import annotations

import dataclasses
import json
import math
import socket
import time

import control
import numpy as np
import pytest

from stabkit.cli import main as cli_main
from stabkit.errors import InputError
from stabkit.models.actuators import Motor
from stabkit.spec import load_spec
from stabkit.sweep import (Axis, estimate_sweep_memory, make_grid, parse_param, run_sweep,
                           virtual_wall_scenario)
from stabkit.sweep.run import _per_member_bytes, plan_chunks

from devices import BENCH, BENCH_SPEC

SPEC = BENCH_SPEC
DEV = BENCH  # the paper's bench: 2b/T = 25 N m/rad


def cli(argv, capsys):
    code = cli_main.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def linear_setup(**kw):
    """virtual-wall without quantization and saturation: the linear sampled loop."""
    s = virtual_wall_scenario(SPEC, **kw)
    return dataclasses.replace(s, encoder=None, motor=Motor(tau_max=1e6))


# ------------------------------------------------------------------ grid
def test_parse_param_valid():
    a = parse_param("K=1:200:100", ["K", "B"])
    assert (a.name, a.start, a.stop, a.num) == ("K", 1.0, 200.0, 100)
    np.testing.assert_array_equal(a.values, np.linspace(1, 200, 100))
    assert parse_param("B=0.5:0.5:1").values.tolist() == [0.5]


@pytest.mark.parametrize("text, needle", [
    ("Q=1:2:3", "not a parameter"),
    ("K=1:2:0", "must be >= 1"),
    ("K=3:2:5", "START > STOP"),
    ("K=1:2", "START:STOP:NUM"),
    ("K1:2:3", "NAME=START:STOP:NUM"),
    ("K=a:2:3", "must be a number"),
    ("K=1:nan:3", "finite"),
    ("K=1:2:2.5", "integer"),
    ("K=1:2:1", "START == STOP"),
])
def test_parse_param_errors(text, needle):
    with pytest.raises(InputError) as ei:
        parse_param(text, ["K", "B"])
    assert ei.value.field == "params" and needle in ei.value.message


def test_grid_order_is_meshgrid_ij():
    g = make_grid(["K=1:3:3", "B=0:1:2", "J=1e-4:2e-4:4"])
    assert g.shape == (3, 2, 4) and g.n_points == 24
    KK, BB, JJ = np.meshgrid(np.linspace(1, 3, 3), np.linspace(0, 1, 2), np.linspace(1e-4, 2e-4, 4), indexing="ij")
    p = g.points()
    np.testing.assert_array_equal(p["K"], KK.ravel())
    np.testing.assert_array_equal(p["B"], BB.ravel())
    np.testing.assert_array_equal(p["J"], JJ.ravel())
    sub = g.points(5, 11)
    np.testing.assert_array_equal(sub["J"], JJ.ravel()[5:11])
    with pytest.raises(InputError, match="given twice"):
        make_grid(["K=1:2:2", "K=1:2:3"])
    with pytest.raises(InputError, match="at least one"):
        make_grid([])


# ------------------------------------------------------------------ predictions
def test_predictions_match_eq1_and_python_control():
    setup = virtual_wall_scenario(SPEC)
    K = np.array([1.0, 10.0, 20.0, 24.0, 26.0, 30.0, 60.0, 90.0, 140.0, 4.0, 7.0, 15.0])
    B = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.005, 0.005, 0.005, 0.002, 0.002, 0.002])
    pred = setup.predict({"K": K, "B": B})
    J, b, T = DEV.J, DEV.b, DEV.T
    # paper eq. (1): b > K T / 2 + |B|
    np.testing.assert_array_equal(pred["predicted_passive"], b > K * T / 2 + np.abs(B))
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    for Ki, Bi, st in zip(K, B, pred["linear_stable"]):
        H = control.tf([Ki + Bi / T, -Bi / T], [1.0, 0.0], T)
        poles = control.poles(control.feedback(G, H))
        assert st == bool(np.max(np.abs(poles)) < 1.0), (Ki, Bi)
    # the saturating motor bounds every linear instability; at rest needs more than linear stability
    assert np.all(pred["predicted_bounded"]) and not np.any(pred["predicted_at_rest"] & ~pred["linear_stable"])
    # the old pair: predicted_stable predicts what `stable` measures (at_rest), not the linear boundary
    np.testing.assert_array_equal(pred["predicted_stable"], pred["predicted_at_rest"])
    assert np.any(pred["predicted_stable"] != pred["linear_stable"])  # K = 24: linearly stable, a quantizer cycle


# ------------------------------------------------------------------ measurements
def test_linear_wall_measurements_follow_theory():
    """Unquantized, unsaturated wall (d = 0): exact stiffness; passive <=> Colgate-Schenkel margin."""
    setup = linear_setup()
    r = run_sweep(SPEC, setup, ["K=5:60:12", "B=0:0.003:3"], duration=2.0, n_workers=1)
    K, B = r.points["K"], r.points["B"]
    J, b, T = DEV.J, DEV.b, DEV.T
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    rho = np.array([np.max(np.abs(control.poles(control.feedback(
        G, control.tf([k + bb / T, -bb / T], [1.0, 0.0], T))))) for k, bb in zip(K, B)])
    # decay over the run resolvable: rho^(n/4) well below / above the settling threshold
    n = r.n_steps
    clear_stable = rho ** (n * 0.75) < 1e-3
    clear_unstable = rho > 1.0 + 1e-4
    assert clear_stable.sum() > 5 and clear_unstable.sum() > 5
    assert np.all(r.points["stable"][clear_stable])
    assert not np.any(r.points["stable"][clear_unstable])
    # Colgate-Schenkel storage function: b > K T/2 + |B| with margin -> energy never rises
    margin = b - (K * T / 2 + np.abs(B))
    sure = (margin > 0.05 * b) & clear_stable
    assert sure.sum() >= 3
    assert np.all(r.points["passive"][sure])
    assert not np.any(r.points["passive"][clear_unstable])
    # rendered stiffness: tau_k = -K x_k exactly when B = 0
    kd = r.points["displayed_K"]
    m0 = (B == 0) & clear_stable
    np.testing.assert_allclose(kd[m0], K[m0], rtol=1e-6)


def test_saturated_motor_displays_less_stiffness():
    """With tau_max = 0.302 N m the release at 0.05 rad saturates above K ~ 6 N m/rad."""
    from stabkit.sweep.scenario import SCENARIOS

    from stabkit.simulation import simulate

    r = run_sweep(SPEC, "virtual-wall", ["K=2:20:3"], duration=0.5, n_workers=1, registry=SCENARIOS)
    kd = r.points["displayed_K"]
    assert abs(kd[0] - 2.0) < 0.3  # 2 * 0.05 = 0.1 N m: unsaturated, ~K (quantization)
    assert kd[2] < 0.8 * 20.0  # saturated: less than the commanded stiffness
    # the same fit done here: least squares of -tau_m = K_d x + B_d omega at the recorded instants (every 1 ms)
    s = SCENARIOS["virtual-wall"](SPEC, "virtual-wall")
    for i, K in enumerate(r.axes["K"]):
        run = simulate(s.device, s.motor, None, s.encoder, s.operator, dataclasses.replace(s.environment, K=K),
                       s.controller, 0.5, keep_series=True, record_every=5, events=False)
        x = run.series["theta"].ravel() - s.environment.theta_w
        A = np.stack([x, run.series["omega"].ravel()], axis=1)
        ref = np.linalg.lstsq(A, -run.series["tau_m"].ravel(), rcond=None)[0][0]
        assert kd[i] == pytest.approx(ref, rel=1e-9), K


def test_spec_scenario_supplies_the_base_values():
    """The bench's own [scenarios.virtual-wall] (released 10 mrad in): K * 0.01 rad stays
    below the motor's 0.302 N m up to K = 30, so over the decay (first 0.2 s) the displayed
    stiffness is the commanded one; released at the built-in 0.05 rad, K = 24 would saturate."""
    sc = SPEC.scenario("virtual-wall")
    assert sc.operator.theta0 == 0.01
    assert run_sweep(SPEC, "virtual-wall", ["K=8:24:3"], n_workers=1).n_steps == round(sc.duration / DEV.T)
    r = run_sweep(SPEC, "virtual-wall", ["K=8:24:3"], n_workers=1, duration=0.2)
    np.testing.assert_allclose(r.points["displayed_K"], [8.0, 16.0, 24.0], rtol=0.03)


# ------------------------------------------------------------------ execution
def test_chunked_local_pool_and_in_process_identical():
    args = (SPEC, "virtual-wall", ["K=1:150:9", "B=0:0.01:4"])
    a = run_sweep(*args, duration=0.3, n_workers=1, chunk_size=5)
    b = run_sweep(*args, duration=0.3, n_workers=2, chunk_size=8)
    assert a.executor == "in-process" and b.executor == "local" and b.n_workers == 2
    assert a.columns == b.columns
    for c in a.columns:
        np.testing.assert_array_equal(a.points[c], b.points[c])
    assert a.n_points == 36 and a.shape == (9, 4)
    assert all(v.shape == (36,) for v in a.points.values())  # summaries only


def test_failing_prediction_stops_the_running_workers():
    """Predictions run while the pool simulates; if they fail, no worker process may outlive the sweep."""
    import multiprocessing as mp

    def broken(points):
        raise ZeroDivisionError("prediction failed")

    setup = dataclasses.replace(virtual_wall_scenario(SPEC), predict=broken)
    with pytest.raises(ZeroDivisionError):
        run_sweep(SPEC, setup, ["K=1:150:8"], duration=0.5, n_workers=2, chunk_size=2)
    assert mp.active_children() == []
    # chunks of several seconds each: the error is not held up until they finish (the pool is terminated)
    t0 = time.monotonic()
    with pytest.raises(ZeroDivisionError):
        run_sweep(SPEC, setup, ["K=1:150:2000"], duration=500.0, n_workers=2, chunk_size=1000)
    assert mp.active_children() == []
    assert time.monotonic() - t0 < 20  # finishing the two chunks (5e9 samples) would take ~40 s


def test_repeated_sweeps_in_an_unguarded_script():
    """No thread outlives a sweep (tqdm's monitor is off), so every sweep of a plain script (here from
    stdin, with no ``if __name__ == "__main__"`` guard) may fork; forkserver would re-run the script."""
    import subprocess
    import sys

    script = ("import threading\nfrom stabkit.spec import load_spec\nfrom stabkit.sweep import run_sweep\n"
              "for i in range(3):\n"
              "    r = run_sweep(load_spec(None), 'virtual-wall', ['K=1:100:600'], duration=0.02, n_workers=2, "
              "chunk_size=100, progress=True)\n"
              "    print(r.executor, r.n_points, threading.active_count())\n")
    out = subprocess.run([sys.executable, "-"], input=script, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["local", "600", "1"] * 3


def test_dead_worker_is_one_clear_error():
    """A worker that dies (out of memory, a segfault) is reported as such, not as a BrokenProcessPool trace."""
    from stabkit.errors import SimulationError

    base = virtual_wall_scenario(SPEC)

    def dying(res, points, setup):
        import os

        os._exit(3)

    with pytest.raises(SimulationError, match="worker process died"):
        run_sweep(SPEC, dataclasses.replace(base, measure=dying), ["K=1:150:8"], duration=0.05, n_workers=2,
                  chunk_size=2)


def test_sigterm_stops_the_cli_and_its_workers():
    import os
    import signal
    import subprocess
    import sys

    import psutil  # a core dependency
    p = subprocess.Popen([sys.executable, "-m", "stabkit", "sweep", "--scenario", "virtual-wall", "--param",
                          "K=1:150:2000", "--duration", "300", "--no-progress", "--workers", "2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        proc = psutil.Process(p.pid)
        t0 = time.monotonic()
        while len(proc.children(recursive=True)) < 2 and time.monotonic() - t0 < 60:
            time.sleep(0.1)
        kids = proc.children(recursive=True)
        assert len(kids) >= 2
        time.sleep(0.5)
        os.kill(p.pid, signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143 and out == "" and err.strip() == "error: terminated"
    _, alive = psutil.wait_procs(kids, timeout=10)
    assert alive == []


def test_dask_local_cluster_same_as_local():
    import distributed  # in the [test] extra that CI installs: a missing one must fail, not skip
    params = ["K=1:150:6", "B=0:0.01:3"]
    local = run_sweep(SPEC, "virtual-wall", params, duration=0.2, n_workers=1, chunk_size=4)
    # a general scenario over paths into the spec: a rebuilt axis (device.delay) and a batched one (k2)
    paths = ["device.delay=0:1:2", "environment.k2=10:300:3"]
    local_paths = run_sweep(load_spec(), "energy-bounding", paths, duration=0.8, n_workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=50) as cluster:
        dist = run_sweep(SPEC, "virtual-wall", params, duration=0.2, chunk_size=4,
                         scheduler=cluster.scheduler_address)
        dist_paths = run_sweep(load_spec(), "energy-bounding", paths, duration=0.8,
                               scheduler=cluster.scheduler_address)
    assert dist.executor.startswith("tcp://127.0.0.1") and dist.n_workers == 2 and dist.n_chunks == 5
    for c in local.columns:
        np.testing.assert_array_equal(local.points[c], dist.points[c])
    assert dist_paths.n_chunks == 2 and local_paths.columns == dist_paths.columns
    for c in local_paths.columns:
        assert local_paths.points[c].tolist() == dist_paths.points[c].tolist(), c


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_fails_fast(capsys):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    with pytest.raises(InputError) as ei:
        run_sweep(SPEC, "virtual-wall", ["K=1:2:2"], duration=0.01, scheduler=addr, connect_timeout=2)
    assert time.monotonic() - t0 < 8 and ei.value.field == "scheduler"
    t0 = time.monotonic()
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:2:2", "--duration", "0.01",
                          "--scheduler", addr, "--connect-timeout", "2", "--json"], capsys)
    assert time.monotonic() - t0 < 8
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and "scheduler" in err


def test_ipv6_scheduler_address_is_accepted_and_probed():
    with pytest.raises(InputError) as ei:
        run_sweep(SPEC, "virtual-wall", ["K=1:2:2"], duration=0.01, scheduler=f"tcp://[::1]:{_free_port()}",
                  connect_timeout=1.0)
    assert "expected an address" not in str(ei.value) and "[::1]" in str(ei.value)


def test_silent_peer_is_not_a_scheduler_and_fails_fast():
    """A server that accepts the connection but never speaks dask (e.g. the dashboard's port by mistake)."""
    with socket.socket() as srv:
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)  # connections complete in the backlog; nothing is ever sent back
        addr = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
        t0 = time.monotonic()
        with pytest.raises(InputError) as ei:
            run_sweep(SPEC, "virtual-wall", ["K=1:2:2"], duration=0.01, scheduler=addr, connect_timeout=1.5)
        assert time.monotonic() - t0 < 8 and ei.value.field == "scheduler"
        assert "8786" in str(ei.value)

        # the same from inside a running event loop (as in Jupyter)
        import asyncio

        async def inside_a_loop():
            with pytest.raises(InputError, match="8786"):
                run_sweep(SPEC, "virtual-wall", ["K=1:2:2"], duration=0.01, scheduler=addr, connect_timeout=1.0)

        import threading

        box = []
        th = threading.Thread(target=lambda: box.append(asyncio.run(inside_a_loop()) or "ok"))  # a thread of its own:
        th.start()  # the test process may already run a loop in the main thread
        th.join(60)
        assert box == ["ok"]


# ------------------------------------------------------------------ CLI
def test_cli_json(capsys):
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:100:3", "--param", "B=0:0.004:2",
                          "--duration", "0.5", "--workers", "1", "--json", "--no-progress"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["axes"] == {"K": [1.0, 50.5, 100.0], "B": [0.0, 0.004]}
    assert len(d["points"]) == 6 and d["scenario_steps_per_s"] > 0
    assert [(p["K"], p["B"]) for p in d["points"]] == [(k, bb) for k in (1.0, 50.5, 100.0) for bb in (0.0, 0.004)]
    for p in d["points"]:
        kinds = ("bounded", "at_rest", "stable", "passive")
        assert {*kinds, *(f"predicted_{k}" for k in kinds), "flags"} <= set(p)
        assert all(isinstance(p[k], bool) for k in (*kinds, *(f"predicted_{k}" for k in kinds)))
        assert p["stable"] == p["at_rest"] and p["predicted_stable"] == p["predicted_at_rest"]
    assert d["points"][0]["at_rest"] and d["points"][0]["predicted_passive"]  # K = 1, B = 0
    assert d["points"][0]["flags"] == "" and d["points"][-1]["flags"] == "motor-saturates"  # 100 x 0.01 > 0.302


def test_cli_csv(tmp_path, capsys):
    f = tmp_path / "s.csv"
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:4", "--duration", "0.1",
                          "--workers", "1", "--csv", str(f), "--no-progress"], capsys)
    assert code == 0, err
    lines = f.read_text().splitlines()
    # the columns of older files first, in their order, then the new pair
    assert lines[0].split(",")[:9] == ["K", "stable", "passive", "predicted_stable", "predicted_passive", "bounded",
                                       "at_rest", "predicted_bounded", "predicted_at_rest"]
    assert "flags" in lines[0].split(",")
    assert len(lines) == 5
    bad = tmp_path / "missing-dir" / "s.csv"
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:2", "--duration", "0.05",
                          "--workers", "1", "--csv", str(bad), "--no-progress"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and not bad.exists()


def test_cli_csv_path_checked_before_the_run(tmp_path, capsys, monkeypatch):
    import stabkit.sweep as SW

    def must_not_run(*a, **k):
        raise AssertionError("the sweep ran before the --csv path was checked")

    monkeypatch.setattr(SW, "run_sweep", must_not_run)
    for target, needle in ((tmp_path / "nodir" / "x.csv", "cannot write"), (tmp_path, "is a directory"), ("", "file name")):
        code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:2", "--csv", str(target)],
                             capsys)
        assert code == 2 and out == "" and needle in err and len(err.strip().splitlines()) == 1, (target, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no probe file left behind


def test_csv_through_a_symlink_and_interrupted_write(tmp_path, monkeypatch):
    r = run_sweep(SPEC, "virtual-wall", ["K=1:30:3"], duration=0.05, n_workers=1)
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    r.write_csv(str(link))
    assert link.is_symlink() and real.read_text().splitlines()[0].startswith("K,")
    # Ctrl-C in the middle of writing: the old file stays, no temp file remains
    import csv

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(csv, "writer", interrupted)
    before = real.read_text()
    with pytest.raises(KeyboardInterrupt):
        r.write_csv(str(real))
    assert real.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "real.csv"]


def test_workers_with_a_scheduler_is_refused(capsys):
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:2", "--workers", "2",
                          "--scheduler", "tcp://127.0.0.1:8786"], capsys)
    assert code == 2 and "--workers" in err and out == ""


@pytest.mark.parametrize("argv, needle", [
    (["--param", "Q=1:2:3"], "not a parameter"),
    (["--param", "K=1:2:0"], ">= 1"),
    (["--param", "K=5:1:3"], "START > STOP"),
    (["--param", "J=0:1e-4:3"], "> 0"),
    (["--param", "K=1:2:3", "--param", "K=1:2:3"], "twice"),
    (["--param", "K=1:2:3", "--duration", "-1"], "--duration"),
    (["--param", "K=1:2:3", "--scheduler", "not an address"], "tcp://HOST:PORT"),
    (["--param", "K=1:2:3", "--scheduler", "tcp://127.0.0.1:99999"], "1..65535"),
    (["--param", "K=1:200:100000", "--param", "B=0:0.01:100000"], "GiB"),
])
def test_cli_bad_input_one_line_exit_2(argv, needle, capsys):
    t0 = time.monotonic()
    code, out, err = cli(["sweep", "--scenario", "virtual-wall", *argv, "--no-progress"], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert time.monotonic() - t0 < 5  # refused before anything runs


def test_cli_unknown_scenario(capsys):
    code, out, err = cli(["sweep", "--scenario", "nope", "--param", "K=1:2:2"], capsys)
    assert code == 2 and "unknown scenario" in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ memory planning
def test_memory_plan_of_the_readme_grid_fits():
    setup = virtual_wall_scenario(SPEC)
    n_steps = int(round(2.0 / DEV.T))
    per = _per_member_bytes(setup, n_steps)
    chunk = plan_chunks(10_000, per)
    est = estimate_sweep_memory(10_000, per, chunk, 2)
    assert est < 2 * 2**30
    with pytest.raises(InputError, match="GiB"):
        run_sweep(SPEC, "virtual-wall", ["K=1:200:100", "B=0:0.01:100"], duration=2.0, max_memory=100 * 2**20)
    assert Axis("K", 1, 2, 2).values.tolist() == [1.0, 2.0]
    assert math.isclose(plan_chunks(10, per, chunk_size=3), 3)


def test_swept_values_that_rule_out_the_wall_kernel_fall_back_to_series():
    """J = 1e-7 kg m^2 needs sub-steps (|b/J| T > 1): the in-kernel measurements are not
    available there; the sweep must measure from series and agree with an all-series run."""
    params = ["J=1e-7:1e-4:3", "K=5:20:2"]
    fast = run_sweep(SPEC, "virtual-wall", params, n_workers=1, duration=0.2)
    slow = run_sweep(SPEC, "virtual-wall", params, n_workers=1, duration=0.2,
                     simulate_options={"wall_measures": False, "keep_series": True})
    for c in ("stable", "passive", "tail_ptp"):
        np.testing.assert_array_equal(fast.points[c], slow.points[c])
    np.testing.assert_allclose(fast.points["displayed_K"], slow.points["displayed_K"], rtol=1e-9)


def test_predictions_tabulate_the_describing_functions_once(monkeypatch):
    """The sweep predicts while its workers run: one saturation DF table and one quantizer DF for the whole
    sweep, not per point nor per (J, b) (the saturation table is in the DF's input over the limit, and the
    amplitude grid does not depend on J or b)."""
    from stabkit.analysis import describing
    from stabkit.sweep import rest

    rest._quantizer_gain.cache_clear()
    rest._saturation_table.cache_clear()

    calls = {"quantizer_df": 0, "saturation_df": 0}
    for name in calls:
        real = getattr(describing, name)

        def counted(*a, _real=real, _name=name, **kw):
            calls[_name] += 1
            return _real(*a, **kw)

        monkeypatch.setattr(describing, name, counted)
    s = virtual_wall_scenario(SPEC)
    p = s.predict({"K": np.linspace(1, 60, 40), "B": np.linspace(0, 0.004, 40), "J": np.repeat([1e-4, 2e-4], 20)})
    assert calls == {"quantizer_df": 1, "saturation_df": 1} and sum(x is True for x in p["predicted_at_rest"]) > 0


def test_compact_json_fast_path_matches_the_cleaning_path():
    from stabkit.cli.common import _clean, dump_json

    r = run_sweep(SPEC, linear_setup(), ["K=1:2000:5", "B=-0.01:0.01:3"], duration=0.2, n_workers=1)
    obj = r.to_json_dict()
    assert any(v is None for row in obj["points"] for v in row.values())  # displayed_K of diverged points
    fast = dump_json(obj, compact=True)
    # orjson's text of a float may differ from json's (1e-05 / 0.00001); both are the shortest that round-trips
    assert json.loads(fast) == json.loads(json.dumps(_clean(obj), separators=(",", ":")))
    assert "\n" not in fast and '", "' not in fast and '": ' not in fast  # compact separators
    assert dump_json({"x": np.float64(np.inf)}, compact=True) == '{"x":null}'
