"""A stiff hand (resonance above the sampling rate) must not break the exact ledger.

Van Loan's integrals of the energy ledger cancel catastrophically when
|eig(M)| h is large; the simulator bounds it by choosing sub-steps. The
reference here is the same run with many more sub-steps (converged), and the
ledger's own balance.
"""
import numpy as np
import pytest

from stabkit.models import Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import ImpedanceOperator, SampledTrajectory
from stabkit.simulation import simulate

from devices import BENCH

DEV = BENCH


def _run(substeps=None, engine="auto"):
    k = np.arange(801)
    theta_d = 1e-3 * np.sin(np.pi * k / 800) ** 2 * np.sin(0.98 * np.pi * k)
    w_h = 4 * 2 * np.pi / DEV.T  # critically damped grip, 4x faster than sampling
    op = ImpedanceOperator(SampledTrajectory(k * DEV.T, theta_d), k_h=DEV.J * w_h**2, b_h=2 * DEV.J * w_h,
                           theta0=0.0, omega0=0.0)
    return simulate(DEV, Motor(1e12), None, None, op, SpringDamperWall(K=19.25, B=7.5e-4), MotorOnly(),
                    duration=800 * DEV.T, substeps=substeps, engine=engine, events=False)


@pytest.mark.slow
def test_stiff_hand_ledger_converges_with_default_substeps():
    ref = _run(substeps=256, engine="numpy")
    for engine in ("numpy", "numba"):
        res = _run(engine=engine)
        assert res.substeps > 1
        W, W_ref = res.ledger["W_operator"], ref.ledger["W_operator"]
        assert np.max(np.abs(W - W_ref)) <= 1e-6 * np.max(np.abs(W_ref))
        assert float(res.ledger_error) <= 1e-9 * float(np.max(np.abs(W_ref)))
