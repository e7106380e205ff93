"""quantization_bound's sampling term with a current loop and a fractional delay: the loop as simulated.

Checked against the sweep's imposed-motion probe (stabkit.sweep.probe.imposed_motion_work: the
operator work of periodic sampled motions, linear in between, on the wall's held command through
the first-order current loop in its periodic steady state), a computation independent of the
passivity densities: no motion extracts energy at 0.99 of the sampling term, some does at 1.05 (the
probe's motions are linear between samples and on a frequency grid, the bound takes the worst
intersample motion: the probe's edge lies up to 2 % above it).
Without them the term is still Colgate-Schenkel's 2b/((2d+1)T).
"""
import math

import numpy as np
import pytest

from stabkit.analysis.quantization import quantization_bound
from stabkit.sweep.probe import imposed_motion_work


def _worst_margin(K: float, b: float, T: float, d: int, lag: float) -> float:
    """min over periodic motions of W_op / D (< 0: energy extracted)."""
    worst = math.inf
    for P in list(range(2, 40)) + [48, 64, 96, 128]:
        n = 4 * P
        k = np.arange(-d - 1, n + 1)
        for phase in np.linspace(0.0, math.pi, 5, endpoint=False):
            x = 1e-3 * np.cos(2 * math.pi * k / P + phase)
            W, D = imposed_motion_work(x[None, :], K, 0.0, b, math.inf, 0.0, T, d, current_lag=lag)
            if D[0] > 0:
                worst = min(worst, float(W[0] / D[0]))
    return worst


@pytest.mark.parametrize("d,lag", [(1, 1e-3), (0, 5e-4), (2, 2e-4)])
def test_sampling_term_with_a_current_loop_against_the_probe(d, lag):
    b, T = 2e-3, 1e-3
    r = quantization_bound(b, T, coulomb=0.01, counts_per_rev=4096, delay=d, current_lag=lag)
    assert r.k_lim < 2 * b / ((2 * d + 1) * T)  # the loop's lag costs stiffness
    assert _worst_margin(0.99 * r.k_lim, b, T, d, lag) >= -1e-9
    assert _worst_margin(1.05 * r.k_lim, b, T, d, lag) < 0


def test_without_lag_the_term_is_colgate_schenkel():
    b, T = 2e-3, 1e-3
    for d in (0, 1, 3):
        assert quantization_bound(b, T, delay=d).k_lim == pytest.approx(2 * b / ((2 * d + 1) * T), rel=1e-9)
