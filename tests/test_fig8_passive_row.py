"""The Fig. 8 passivity rows say what they test: ``SimResult.passive``, min_t W_operator >= -KE(0) - tol.

Checked on the bench's energy-bounding run (passive) and on ``analyses/softhand_bench.toml``'s (the
operator gets energy back, a known real finding) against the recorded ledger series: the row agrees
exactly when the smallest recorded W_operator is at least minus the kinetic energy at t = 0 (within
1e-9 of the ledger's size), and its measured text gives that smallest work.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from stabkit.spec import load_spec
from stabkit.validation.paper_checks import energy_bounding_verdicts
from stabkit.validation.run import run_scenario

from devices import ANALYSES, BENCH_SPEC

ROW = "energy bounding keeps the operator passive on the active spring"


@pytest.mark.parametrize("spec, passive", [(BENCH_SPEC, True), (load_spec(ANALYSES / "softhand_bench.toml"), False)])
def test_the_row_tests_min_operator_work_against_the_initial_kinetic_energy(spec, passive):
    eb = run_scenario(spec, spec.scenarios["energy-bounding"])
    rows = {v.name: v for v in energy_bounding_verdicts(eb, None, spec.motor.tau_max, spec.device.T,
                                                        spec.device.delay, spec.device.fractional_delay)}
    row = rows[ROW]
    W, KE = np.ravel(eb.ledger["W_operator"]), np.ravel(eb.ledger["KE"])
    scale = sum(abs(float(np.ravel(eb.ledger[k])[-1])) for k in ("W_operator", "W_motor", "D_brake", "D_viscous",
                                                                  "D_coulomb")) + KE[0]
    by_series = bool(W.min() >= -KE[0] - 1e-9 * scale)
    assert row.agree is by_series is passive
    assert "-KE(0)" in row.tolerance and "SimResult.passive" in row.tolerance
    shown = float(re.match(r"min operator work (\S+) J", row.measured).group(1))
    assert shown == pytest.approx(W.min(), rel=1e-3, abs=1e-9)


def test_the_power_sharing_row_tests_the_same_rule_the_other_way():
    spec = BENCH_SPEC
    eb = run_scenario(spec, spec.scenarios["energy-bounding"])
    ps = run_scenario(spec, spec.scenarios["power-sharing"])
    rows = {v.name: v for v in energy_bounding_verdicts(eb, ps, spec.motor.tau_max, spec.device.T)}
    row = rows["power-flow sharing alone: the operator gains net energy"]
    W, KE = np.ravel(ps.ledger["W_operator"]), np.ravel(ps.ledger["KE"])
    assert row.agree is bool(W.min() < -KE[0]) is True  # bench: min W_operator = -21 mJ, KE(0) = 0
    assert "-KE(0)" in row.tolerance and "SimResult.passive is False" in row.tolerance
