"""The Coulomb growth threshold is measured below the stable cycle just above it.

analyses/gripper2k5_untuned.toml (a 2e-6 kg m^2 master gripper at 2.5 kHz, d = 1): the Coulomb
threshold cycle (1.19 rad) and the Coulomb + saturation stable cycle (1.52 rad) are only 1.28 apart,
so releases at 0.5..2 x the threshold above 1.52 rad shrank to the stable cycle and read as "did
not grow": no single threshold, a nan measurement and a disagreement. Checked here against the
simulator directly: releases just below and just above the predicted threshold decay and grow.
"""
from pathlib import Path

import numpy as np

from stabkit.analysis.coulomb_saturation import coulomb_saturation_cycles
from stabkit.analysis.stability import stability_boundary
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.models.controllers import MotorOnly
from stabkit.simulation import simulate
from stabkit.spec import load_spec
from stabkit.validation.limit_cycle_checks import coulomb_limit_cycle_verdicts

ROOT = Path(__file__).resolve().parents[1]
SPEC = load_spec(ROOT / "analyses" / "gripper2k5_untuned.toml")


def test_threshold_next_to_a_stable_cycle():
    d = SPEC.device
    K = 1.5 * stability_boundary(d.J, d.b, d.T, delay=d.delay, current_lag=SPEC.motor.current_lag).K_max
    cycles = coulomb_saturation_cycles(d.J, d.b, d.T, K, 0.0, d.delay, d.coulomb, SPEC.motor.tau_max,
                                       current_lag=SPEC.motor.current_lag)
    A_u = min(c.amplitude for c in cycles if not c.stable)
    A_s = min(c.amplitude for c in cycles if c.stable and c.amplitude > A_u)
    assert A_s / A_u < 2.0  # the old span's top lies above the stable cycle
    rows = coulomb_limit_cycle_verdicts(d, K=K, motor=SPEC.motor)
    row = next(r for r in rows if r.name.endswith("amplitude (growth threshold)"))
    assert row.status == "agree", row
    # the simulator itself, released at rest at 0.9 and 1.1 x the threshold (ideal sensor)
    period = 2 * np.pi / next(c.omega for c in cycles if not c.stable)
    r = simulate(d, SPEC.motor, None, None, NoOperator(theta0=0.0), SpringDamperWall(K=K), MotorOnly(),
                 40 * period, batch={"theta0": np.array([0.9, 1.1]) * A_u}, keep_series=True, events=False)
    last = r.t >= r.t[-1] - period
    final = [np.max(np.abs(r.member(i)["theta"][last])) for i in range(2)]
    assert final[0] < 0.9 * A_u and final[1] > 1.1 * A_u
