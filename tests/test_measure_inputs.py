"""``simulation.measure.growth_rate`` on motions that reach an exact 0, its argument errors, and
``oscillation_ptp`` on plain lists.

The constructed signals have a known envelope: ``r^n sin(0.3 n)`` has log-envelope slope ln r per
sample; cut to exactly 0 after a sample it has decayed (ln 0 = -inf at the end), started from exactly
0 it has grown from rest (+inf).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from stabkit.errors import InputError
from stabkit.simulation.measure import growth_rate, oscillation_ptp, sustained_oscillation

N = 4096
n = np.arange(N)


def test_a_motion_decaying_to_exactly_zero_reads_as_decaying():
    x = 0.999 ** n * np.sin(0.3 * n)
    assert growth_rate(x) == pytest.approx(math.log(0.999), abs=1e-5)  # the envelope, before the cut
    x[3500:] = 0.0  # at rest: the last two windows' peak is 0
    assert growth_rate(x) == -math.inf
    # a decaying motion whose samples are 0 for one window in the middle (e.g. stuck) and then at rest
    y = 0.999 ** n * np.sin(0.3 * n)
    y[2560:3072] = 0.0  # two whole windows
    y[3500:] = 0.0
    assert growth_rate(y) == -math.inf
    assert growth_rate(np.zeros(N)) == -math.inf


def test_a_motion_leaving_exact_rest_reads_as_growing():
    x = 1.001 ** n * np.sin(0.3 * n)
    assert growth_rate(x) == pytest.approx(math.log(1.001), abs=1e-5)
    x[:2600] = 0.0  # from rest: the first windows after skip are 0, the last is not
    assert growth_rate(x) == math.inf
    x[-1] = math.inf
    assert growth_rate(x) == math.inf
    z = 0.999 ** n * np.sin(0.3 * n)
    z[-300] = math.nan  # diverged, whatever the rest
    assert growth_rate(z) == math.inf


@pytest.mark.parametrize("args, field", [((np.ones(1000),), "theta"), ((np.ones(N), 0), "window"),
                                          ((np.ones(N), 256, 1.0), "skip"), ((np.ones(N), 256, -0.1), "skip")])
def test_growth_rate_argument_errors_are_input_errors(args, field):
    with pytest.raises(InputError) as info:
        growth_rate(*args)
    assert info.value.field == field and isinstance(info.value, ValueError)


def test_sustained_oscillation_argument_errors_are_input_errors():
    with pytest.raises(InputError, match="theta"):
        sustained_oscillation(np.ones(5), 1e-3)
    with pytest.raises(InputError, match="tail"):
        sustained_oscillation(np.ones(100), 1e-3, tail=0.0)


def test_oscillation_ptp_takes_lists():
    t = np.linspace(0.0, 1.0, 20001)
    theta = 3.0 + 2.0 * t + 0.1 * np.cos(2 * np.pi * 5 * t)  # a ramp and five whole periods of +-0.1
    ptp = oscillation_ptp(list(t), list(theta), 0.0, 1.0)
    assert ptp == oscillation_ptp(t, theta, 0.0, 1.0)
    assert ptp == pytest.approx(0.2, rel=2e-3)  # the cosine's peak-to-peak: the trend fit removes the ramp
