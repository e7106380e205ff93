"""Bounded memory and time for every accepted input.

Each test runs what used to exhaust the machine (long delays, long runs,
nearly massless devices, a dask cluster that dies) and checks that it now
either finishes quickly with the right answer, checked against an
independent computation (python-control's closed-loop poles, closed forms),
or is refused up front with one line naming the field.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

import control
import numpy as np
import pytest

from stabkit.analysis import stability as st
from stabkit.analysis.passivity import passive_K_max
from stabkit.errors import InputError
from stabkit.models.actuators import MAX_DELAY_SAMPLES

J0, b0, T0 = 1e-4, 2.5e-3, 2e-4  # the paper's bench (analyses/rossa2013.toml)


def _cli(args, timeout=60, env=None):
    """Run ``python -m stabkit ARGS`` in a subprocess; (returncode, stdout, stderr, seconds)."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "stabkit", *args], capture_output=True, text=True,
                       timeout=timeout, env=env)
    return p.returncode, p.stdout, p.stderr, time.perf_counter() - t0


def control_rho(M, c, T, K, B, d):
    """Spectral radius of feedback(G, z^-d H) built with python-control (independent of stabkit).

    The roots of the closed loop's denominator polynomial: ``control.poles``
    goes through a state-space realisation that, at degree ~50, moves the
    poles near the unit circle by ~1e-6 (more than the 1e-3 margin below).
    """
    G = control.c2d(control.tf([1.0], [M, c, 0.0]), T, "zoh")
    H = control.tf([K + B / T, -B / T], [1.0, 0.0] + [0.0] * d, dt=T)
    den = np.asarray(control.feedback(G, H).den[0][0], dtype=float)
    return float(np.max(np.abs(np.roots(den))))


# --------------------------------------------------------------------- delay

@pytest.mark.parametrize("d,B", [(45, 0.0), (120, 1e-3), (400, 0.0)])
def test_long_delay_boundary_matches_python_control(d, B):
    """K_max at long delays: stable just below, unstable just above by python-control's poles."""
    t0 = time.perf_counter()
    r = st.stability_boundary(J0, b0, T0, B=B, delay=d)
    assert time.perf_counter() - t0 < 10.0
    assert r.verified and r.stabilizable and r.K_max > 0
    assert control_rho(J0, b0, T0, r.K_max * (1 - 1e-3), B, d) < 1.0
    assert control_rho(J0, b0, T0, r.K_max * (1 + 1e-3), B, d) > 1.0


def test_long_delay_counting_agrees_with_eigenvalues(monkeypatch):
    """The pole-counting path (long delays) classifies like the eigenvalue path, interval by interval."""
    monkeypatch.setattr(st, "_EIG_DEGREE", 10**6)
    eig = [st.stability_boundary(J0, b0, T0, B=B, delay=d, closed_form=False)
           for d in (12, 30) for B in (0.0, 2e-3, -1e-3)]
    monkeypatch.setattr(st, "_EIG_DEGREE", 5)
    counted = [st.stability_boundary(J0, b0, T0, B=B, delay=d, closed_form=False)
               for d in (12, 30) for B in (0.0, 2e-3, -1e-3)]
    for a, e in zip(counted, eig):
        assert np.ravel(a.stable_intervals) == pytest.approx(np.ravel(e.stable_intervals), rel=1e-9)
        assert a.verified == e.verified


def test_long_delay_passivity_closed_form():
    """Colgate-Schenkel at d = 1000: K_max = 2b/((2d+1)T) for a pure spring (B = 0), in seconds."""
    d = MAX_DELAY_SAMPLES
    t0 = time.perf_counter()
    K = passive_K_max(b0, 0.0, T0, d)
    assert time.perf_counter() - t0 < 10.0
    assert K == pytest.approx(2 * b0 / ((2 * d + 1) * T0), rel=1e-9)


def test_bounds_cli_delay_1000_finishes_in_seconds():
    rc, out, err, dt = _cli(["bounds", "--delay", str(MAX_DELAY_SAMPLES), "--K", "1", "--json"], timeout=60)
    assert rc == 0, err
    assert dt < 20.0


def test_delay_above_the_cap_refused_by_the_analyses():
    d = MAX_DELAY_SAMPLES + 1
    for call in (lambda: st.characteristic_polynomial(J0, b0, T0, 1.0, delay=d),
                 lambda: st.stability_boundary(J0, b0, T0, delay=d),
                 lambda: passive_K_max(b0, 0.0, T0, d)):
        with pytest.raises(InputError, match=f"at most {MAX_DELAY_SAMPLES}"):
            call()


# --------------------------------------------------------------------- memory

def _peak_rss_run(argv, timeout=60):
    """Run the CLI in a fresh interpreter; (exit code, stderr, peak RSS [bytes], seconds)."""
    # address space capped at 3 GiB: the run that used to grow to 12 GB fails here instead of swamping the machine
    code = ("import resource, sys\nresource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))\n"
            "from stabkit.cli.main import main\nrc = main(sys.argv[1:])\n"
            "sys.stderr.write('\\nPEAK %d\\n' % resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\nsys.exit(rc)\n")
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=timeout)
    lines = p.stderr.strip().splitlines()
    peak = int(lines[-1].split()[1]) * 1024  # ru_maxrss is in kB on Linux
    return p.returncode, "\n".join(lines[:-1]).strip(), peak, time.perf_counter() - t0


def test_hour_long_run_refused_before_allocating():
    """duration = 3600 s on the stiffness-bounding scenario (18e6 samples x 8 sub-steps), series asked
    for: the operator's sub-step grid alone is 2.4 GiB, the series 2.6 GiB; refused in one line naming
    duration, in bounded memory. (Without --csv the run keeps summaries only: tests/test_simulate_summaries.py.)"""
    rc, err, peak, dt = _peak_rss_run(["simulate", "--scenario", "stiffness-bounding", "--duration", "3600",
                                       "--csv", os.devnull])
    assert rc == 2
    assert len(err.splitlines()) == 1 and err.startswith("error: --duration:")
    assert "GiB" in err and "operator input" in err
    assert peak < 1.0 * 2**30
    assert dt < 30


def test_substeps_refusal_names_substeps():
    from stabkit.models import Device
    from stabkit.models.operator import ImpedanceOperator, PushRelease
    from stabkit.simulation import simulate
    from stabkit.errors import SimulationError

    op = ImpedanceOperator(PushRelease(), m_h=1e-4, b_h=0.2, k_h=50.0)
    with pytest.raises(SimulationError, match=r"^substeps: .*operator input") as ei:
        simulate(Device(J0, b0, T0), operator=op, duration=1.2, substeps=10_000, max_memory=2**30)
    assert ei.value.field == "substeps"


def test_operator_grid_counted_in_the_estimate():
    """The grid of an impedance operator: 2 x (n + 1)(N + 1) float64 at least (the old estimate ignored it)."""
    from stabkit.simulation import estimate_memory

    n, N = 1_000_000, 8
    with_op = estimate_memory(1, n + 1, False, n_steps=n, substeps=N, operator_grid=True)
    assert with_op >= 2 * 8 * (n + 1) * (N + 1)


# ------------------------------------------------------------------- validate

def test_validate_refuses_nearly_massless_device(tmp_path):
    """J = 1e-9 on the bench: b T / J = 500, 1000 sub-steps per sample: refused at once, naming [device] J."""
    src = open(os.path.join(os.path.dirname(__file__), "..", "analyses", "rossa2013.toml")).read()
    spec = tmp_path / "light.toml"
    spec.write_text(src.replace("J = 1.0e-4 ", "J = 1.0e-9 "))
    rc, out, err, dt = _cli(["validate", str(spec), "--quiet"], timeout=60)
    assert rc == 2 and out == ""
    line = err.strip()
    assert len(line.splitlines()) == 1
    assert "[device]" in line and "J = 1e-09" in line and "1000 sub-steps" in line
    assert dt < 20


# ----------------------------------------------------------------------- dask

def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster():
    """A dask scheduler and one nanny-less worker on 127.0.0.1, as subprocesses (killed afterwards)."""
    pytest.importorskip("distributed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = {}
    procs["scheduler"] = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
         "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs["worker"] = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--no-nanny", "--nthreads", "1",
         "--host", "127.0.0.1", "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        from distributed import Client

        with Client(addr, timeout="30s") as c:  # the worker is registered before the sweep starts
            c.wait_for_workers(1, timeout=30)
        yield addr, procs
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10)


def _wait_for_submitted_tasks(addr, sweep, limit=120.0):
    """Until the sweep has submitted chunks to the scheduler (it must still be running then)."""
    from distributed import Client

    deadline = time.monotonic() + limit
    with Client(addr, timeout="30s") as c:
        while time.monotonic() < deadline:
            assert sweep.poll() is None, sweep.stderr.read()
            if c.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)) > 0:
                return
            time.sleep(0.2)
    raise AssertionError(f"the sweep submitted nothing within {limit} s")


@pytest.mark.parametrize("victim,expect", [("worker", "error: --worker-timeout: no dask worker"),
                                           ("scheduler", "error: --scheduler: lost the dask scheduler")])
def test_dask_sweep_losing_its_cluster_ends_in_one_line(dask_cluster, victim, expect):
    addr, procs = dask_cluster
    sweep = subprocess.Popen(
        # 1e4 points x 1e5 samples: far longer than the 5 s before the kill, even on an idle machine
        [sys.executable, "-m", "stabkit", "sweep", "--scenario", "virtual-wall", "--param", "K=1:30:200",
         "--param", "B=0:0.004:50", "--duration", "20", "--chunk-size", "4", "--scheduler", addr, "--connect-timeout", "10",
         "--worker-timeout", "4", "--no-progress", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_submitted_tasks(addr, sweep)  # connected and submitted, whatever the machine's load
        procs[victim].kill()
        t0 = time.perf_counter()
        out, err = sweep.communicate(timeout=30)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 2, err
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith(expect), err
    assert time.perf_counter() - t0 < 20


@pytest.mark.parametrize("bad", ["0", "-1", "1e308"])
def test_worker_timeout_flag_is_checked(bad):
    rc, out, err, _ = _cli(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:4", "--worker-timeout", bad],
                           timeout=60)
    assert rc == 2 and err.startswith("error: --worker-timeout: must be > 0") and len(err.strip().splitlines()) == 1
