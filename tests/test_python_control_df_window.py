"""python_control_discrete_cycles asks python-control on the box of its crossings only.

Each answer is compared with ``control.describing_function_response`` on the
whole amplitude and frequency grids (its own double loop over every segment
pair): the lists must be equal, element for element, with and without its
``refine`` step, with cycles, with several, and with none.
"""
import math
import warnings

import control
import numpy as np
import pytest

from stabkit.analysis.limit_cycles import wall_quantization_loop, wall_saturation_loop
from stabkit.validation.python_control_df import _pc_quantizer, python_control_discrete_cycles

from devices import BENCH, ENCODER, MOTOR

J, b, T = BENCH.J, BENCH.b, BENCH.T
Q = 2 * np.pi / ENCODER.counts_per_rev
W = np.geomspace(1e-2, math.pi / T * 0.999, 1500)


def full_grid(system, F, A, w, refine):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        resp = control.describing_function_response(system, F, np.asarray(A, float), w, refine=refine)
    return [(float(a), float(x)) for a, x in resp.intersections]


CASES = [
    # saturation on walls below, near and above the linear stability limit (about 33 N m/rad)
    ("saturation", 20.0, 0), ("saturation", 40.0, 0), ("saturation", 80.0, 0), ("saturation", 30.0, 1),
    # rounding quantizer: several crossings
    ("quantizer", 40.0, 0), ("quantizer", 24.0, 0), ("quantizer", 40.0, 1),
]


@pytest.mark.parametrize("kind, K, d", CASES)
@pytest.mark.parametrize("refine", [False, True])
def test_windowed_answer_is_the_full_grid_answer(kind, K, d, refine):
    if kind == "saturation":
        loop = wall_saturation_loop(J, b, T, K, 0.0, d, MOTOR.tau_max)
        F = control.saturation_nonlinearity(MOTOR.tau_max)
        A = np.geomspace(MOTOR.tau_max * 1.01, MOTOR.tau_max * 100, 150)
    else:
        loop = wall_quantization_loop(J, b, T, K, 0.0, d, kind="quantizer")
        F = _pc_quantizer(Q)
        A = np.geomspace(0.51 * Q, 5 * Q, 200)
    assert python_control_discrete_cycles(loop.system, F, A, W, refine=refine) == full_grid(loop.system, F, A, W, refine)


def test_cases_cover_none_one_and_several_crossings():
    counts = set()
    for kind, K, d in CASES:
        if kind == "saturation":
            loop = wall_saturation_loop(J, b, T, K, 0.0, d, MOTOR.tau_max)
            F, A = control.saturation_nonlinearity(MOTOR.tau_max), np.geomspace(MOTOR.tau_max * 1.01, MOTOR.tau_max * 100, 150)
        else:
            loop = wall_quantization_loop(J, b, T, K, 0.0, d, kind="quantizer")
            F, A = _pc_quantizer(Q), np.geomspace(0.51 * Q, 5 * Q, 200)
        counts.add(min(len(full_grid(loop.system, F, A, W, False)), 2))
    assert counts == {0, 1, 2}
