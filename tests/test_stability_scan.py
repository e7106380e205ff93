"""``simulated_stability_limit`` tells "nothing in the scan grows" (nan) from "the finer scan does
not reproduce the coarser bracket" (``ScanBracketError``, with the reason).

With wall damping B = -1.05 b the loop grows for every K >= 0: the geometric scan's first point
already grows, so its bracket is [0, Ks[0]], and the finer scan's first point, K = 0, grows too.
python-control's closed loop of the ZOH plant 1/(J s^2 + b s) with H = B (1 - z^-1)/T (K = 0) has
a pole outside the unit circle, which is what the error must say.
"""
from __future__ import annotations

import control
import numpy as np
import pytest

from stabkit.errors import SimulationError
from stabkit.validation.linear_checks import ScanBracketError, simulated_stability_limit

from devices import BENCH


def _k0_spectral_radius(J: float, b: float, T: float, B: float) -> float:
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    z = control.tf([1.0, 0.0], [1.0], T)
    return float(np.max(np.abs(control.poles(control.feedback(G, B * (1 - 1 / z) / T)))))


def test_a_bracket_the_finer_scan_contradicts_raises_with_the_reason():
    B = -1.05 * BENCH.b
    assert _k0_spectral_radius(BENCH.J, BENCH.b, BENCH.T, B) > 1.0  # K = 0 grows: no stable lower end
    with pytest.raises(ScanBracketError) as info:
        simulated_stability_limit(BENCH, B, 0)
    exc = info.value
    assert isinstance(exc, SimulationError)
    assert exc.lo == 0.0 and exc.K[0] == 0.0 and exc.rates[0] > 0
    assert "first point K = 0 already grows" in str(exc) and "does not reproduce the coarser bracket" in str(exc)


def _control_K_max(J: float, b: float, T: float, hi: float) -> float:
    def stable(K: float) -> bool:
        G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
        return bool(np.max(np.abs(control.poles(control.feedback(G, K)))) < 1.0)

    lo = 1e-6 * hi
    assert stable(lo) and not stable(hi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def test_a_measured_limit_is_still_a_number():
    K = simulated_stability_limit(BENCH, 0.0, 0, samples=12000)
    assert K == pytest.approx(_control_K_max(BENCH.J, BENCH.b, BENCH.T, 60.0), rel=5e-3)  # 25.02 N m/rad
