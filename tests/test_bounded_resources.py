"""Bounded memory and time for every accepted input.

Each test runs what used to exhaust the machine (long delays, long runs,
nearly massless devices, a dask cluster that dies) and checks that it now
either finishes quickly with the right answer, checked against an
independent computation (python-control's closed-loop poles, closed forms),
or is refused up front with one line naming the field.
"""
from __future__ import annotations

import math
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
