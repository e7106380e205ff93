"""The sweep's fast predictions (stabkit/sweep/rest.py, stabkit/sweep/wall_loop.py) give the dense computation's values bit for bit.

References: python-control's ZOH of the device (``control.sample_system``)
and :func:`stabkit.analysis.limit_cycles.wall_loop` for the plant and the
loop; the dense (points x frequencies) phase-crossover search for the gain
margins; the dense equivalent gain N(A) and a per-point loop of the
amplitude walk for the final amplitudes (with and without Coulomb
friction); and a fresh process for the imports.
"""
from __future__ import annotations

import math
import subprocess
import sys

import control
import numpy as np
import pytest

from stabkit.analysis.limit_cycles import wall_loop
from stabkit.sweep import rest
from stabkit.sweep import wall_loop as sweep_loop

DEVICES = [(1e-4, 2.5e-3, 2e-4), (3e-5, 0.0, 1e-3), (2.3e-3, 0.13, 3.3e-4), (1e-6, 1e-5, 5e-5), (0.7, 2.0, 1e-3)]


@pytest.mark.parametrize("J,b,T", DEVICES)
def test_sampled_device_is_python_controls_zoh_bit_for_bit(J, b, T):
    Pd = control.sample_system(control.tf([1.0], [J, b, 0.0]), T, method="zoh")
    num, den = sweep_loop.sampled_device(J, b, T)
    assert np.array_equal(num, np.asarray(Pd.num[0][0], float))
    assert np.array_equal(den, np.asarray(Pd.den[0][0], float))
    w = sweep_loop._omega_grid(T)
    for d in (0, 1, 3):
        assert np.array_equal(sweep_loop.unit_wall_response(J, b, T, d, w), wall_loop(J, b, T, 1.0, 0.0, d)(w))


def _grid(n, K_max, B_lo, B_hi, seed):
    K, B = (a.ravel() for a in np.meshgrid(np.linspace(-5.0, K_max, n), np.linspace(B_lo, B_hi, n), indexing="ij"))
    rng = np.random.default_rng(seed)
    # exact zeros (Im L = 0 everywhere: the dense path) and random points off the grid
    return np.r_[K, 0.0, 3.0, 0.0, rng.uniform(-5, K_max, 400)], np.r_[B, 0.0, 0.0, 0.01, rng.uniform(B_lo, B_hi, 400)]


@pytest.mark.parametrize("path", ["compiled", "numpy", "overflow"])
@pytest.mark.parametrize("J,b,T,d", [(1e-4, 2.5e-3, 2e-4, 0), (1e-4, 2.5e-3, 2e-4, 2), (3e-5, 0.0, 1e-3, 1),
                                     (2.3e-3, 0.13, 3.3e-4, 0)])
def test_gain_margins_are_the_dense_search_bit_for_bit(J, b, T, d, path, monkeypatch):
    """Each path of the crossing scan: numba's loop, numpy's blocks (no numba), and numba's loop running out
    of room for the crossings (then the numpy blocks)."""
    if path == "numpy":
        monkeypatch.setattr(sweep_loop, "_scanner", lambda n: None)
    elif path == "compiled":
        monkeypatch.setattr(sweep_loop, "_scanner", lambda n: sweep_loop._compiled_scan())
    elif path == "overflow":
        scan = sweep_loop._compiled_scan()
        monkeypatch.setattr(sweep_loop, "_scanner", lambda n: (lambda K, B, Gi, c, tol, T, rows, cols, near:
                                                               scan(K, B, Gi, c, tol, T, rows[:3], cols[:3], near)))
    K, B = _grid(40, 400.0 * J / 1e-4, -0.01, 0.05, d)
    w = sweep_loop._omega_grid(T)
    ref = sweep_loop._dense_margins(w, wall_loop(J, b, T, 1.0, 0.0, d)(w), np.exp(-1j * w * T), T, K, B)
    got = sweep_loop.gain_margins(J, b, T, d, K, B)
    assert 0 < np.isfinite(ref[0]).sum() < K.size  # some crossovers, some stable-at-every-gain points
    for r, g in zip(ref, got):
        assert np.array_equal(r, g, equal_nan=True)


def test_the_scan_is_compiled_only_where_it_pays():
    """numpy below the size threshold in a process where numba has not started; compiled once it has, or for
    a large grid. (A fresh interpreter: this test process has long started numba.)"""
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from stabkit.sweep import wall_loop as wl\n"
            "from stabkit.simulation._jit import warmed\n"
            "print(warmed(), wl._scanner(10_000) is None, wl._scanner(wl._COMPILED_FROM) is None)\n"
            "wl.gain_margins(1e-4, 2.5e-3, 2e-4, 0, np.r_[wl._COMPILED_FROM * [1.0]], "
            "np.zeros(wl._COMPILED_FROM))\n"
            "print(warmed(), wl._scanner(10) is None)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True", "False", "True", "False"]


def _walk_loop(grow, A, A0):
    """The amplitude walk of final_amplitude, one point at a time."""
    out = np.zeros(len(grow))
    i0 = np.clip(np.searchsorted(A, A0), 0, A.size - 1)
    for p in range(len(grow)):
        g, i = grow[p], i0[p]
        if g[i]:
            stop = np.flatnonzero(~g[i:])
            out[p] = A[i + stop[0]] if stop.size else math.inf
        else:
            up = np.flatnonzero(g[:i + 1])
            out[p] = A[up[-1]] if up.size else 0.0
    return out


@pytest.mark.parametrize("friction", [0.0, 2e-3])
def test_predicted_amplitude_is_the_dense_equivalent_gain_walked_point_by_point(friction):
    J, b, T, q = 1e-4, 2.5e-3, 2e-4, 2 * math.pi / 2000
    K, B = _grid(24, 100.0, -0.01, 0.05, 7)
    n = K.size
    rng = np.random.default_rng(1)
    tau_max = rng.choice([0.05, 0.302, math.inf], n)
    release = rng.choice([0.003, 0.05], n)
    pts = {"K": K, "B": B, "J": np.full(n, J), "b": np.full(n, b), "tau_max": tau_max, "release": release}
    got = rest.predict_rest(pts, T=T, delay=0, q=q, counts_per_rev=2000, friction=np.full(n, friction))
    gc, Habs, om = sweep_loop.gain_margins(J, b, T, 0, K, B)
    A = rest._amplitude_grid(q, release, 1e3)
    N = rest._equivalent_gain(A, q, tau_max, Habs)
    gA = gc[:, None] if friction == 0 else rest.friction_margins(J, b, T, 0, K, B, om, friction, A)
    ref = _walk_loop(N > gA, A, release)
    assert np.array_equal(got["predicted_amplitude"], ref)
    assert np.array_equal(got["gain_margin"], gc)
    assert 0 < np.sum(ref == 0) < n and np.sum(ref > 0) > 0  # rest, cycles (and blow-ups) all occur


def test_sweep_predictions_import_neither_python_control_nor_scipy_signal():
    code = ("import sys\n"
            "from stabkit.spec import load_default\n"
            "from stabkit.spec.grid import make_grid\n"
            "from stabkit.sweep.scenario import get_scenario\n"
            "sc = get_scenario(load_default(), 'virtual-wall', None)\n"
            "sc.predict(make_grid(['K=0:100:5', 'B=-0.01:0.05:5'], sc.sweepable).points())\n"
            "print(sorted(m for m in ('control', 'scipy.signal', 'matplotlib') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
