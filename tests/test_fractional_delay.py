"""A computational delay below one sample (``Device.fractional_delay`` = t_f) in the simulator.

The command computed at sample n reaches the actuators at nT + dT + t_f: within
a sample the previous command holds for t_f, the new one for the rest. With
every nonlinearity off the sampled positions must be those of the exact
discrete model of a ZOH with a fractional input delay (Franklin, Powell &
Workman, *Digital Control of Dynamic Systems*, sec. 4.3.4 and 6.3),

    x[n+1] = Phi x[n] + G1 u[n-d-1] + G0 u[n-d],
    Phi = e^{AT},  G0 = int_0^{T-t_f} e^{As} ds B,  G1 = e^{A(T-t_f)} int_0^{t_f} e^{As} ds B,

built here from scipy's matrix exponential and python-control, independently
of :mod:`stabkit.simulation.linear`, and closed with the spring-damper wall
u = -(K theta[n] + B (theta[n] - theta[n-1]) / T).
"""
import importlib

import control
import numpy as np
import pytest
import scipy.linalg

from stabkit.models.actuators import Device, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.simulation._jit import HAVE_NUMBA
from stabkit.simulation.measure import growth_rate
from stabkit.simulation.setup import FRACTION_SUBSTEPS

SIM = importlib.import_module("stabkit.simulation.simulate")
kernel_wall = importlib.import_module("stabkit.simulation.kernel_wall")

J, b, T = 1e-4, 2.5e-3, 2e-4
THETA0 = 0.01
IDEAL = dict(tau_max=1e12)
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")


def _plant(lag):
    """Continuous plant u -> [theta, omega(, tau_m)]: J theta'' = -b theta' + tau_m, tau_m = u or a lag."""
    if lag:
        A = np.array([[0.0, 1.0, 0.0], [0.0, -b / J, 1.0 / J], [0.0, 0.0, -1.0 / lag]])
        B = np.array([0.0, 0.0, 1.0 / lag])
    else:
        A = np.array([[0.0, 1.0], [0.0, -b / J]])
        B = np.array([0.0, 1.0 / J])
    return A, B


def _int_expm(A, B, t):
    """(e^{At}, int_0^t e^{As} ds B) from one block exponential."""
    n = A.shape[0]
    blk = np.zeros((n + 1, n + 1))
    blk[:n, :n] = A
    blk[:n, n] = B
    E = scipy.linalg.expm(blk * t)
    return E[:n, :n], E[:n, n]


def fractional_zoh(lag, tf):
    """Phi, G0, G1 of the ZOH with input delay t_f (Franklin, Powell & Workman sec. 4.3.4)."""
    A, B = _plant(lag)
    Phi, _ = _int_expm(A, B, T)
    E0, G0 = _int_expm(A, B, T - tf)
    _, Gf = _int_expm(A, B, tf)
    return Phi, G0, E0 @ Gf


def plant_ss(lag, tf):
    """The sampled plant u_a -> theta as a python-control system (dt = T), the held previous input a state."""
    Phi, G0, G1 = fractional_zoh(lag, tf)
    n = Phi.shape[0]
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Phi
    A[:n, n] = G1
    Bm = np.zeros((n + 1, 1))
    Bm[:n, 0] = G0
    Bm[n, 0] = 1.0
    C = np.zeros((1, n + 1))
    C[0, 0] = 1.0
    return control.ss(A, Bm, C, [[0.0]], dt=T)


def closed_loop_radius(K, B, d, tf, lag=0.0):
    """Spectral radius of the loop closed by the delayed wall, from python-control's feedback."""
    H = control.tf([K + B / T, -B / T], [1.0, 0.0], T) * control.tf([1.0], [1.0] + [0.0] * d, T)
    cl = control.feedback(plant_ss(lag, tf), H)
    return float(np.max(np.abs(control.poles(cl))))


def reference_positions(K, B, d, tf, n, lag=0.0):
    """theta[0..n] of the released wall (filter at rest at theta0, no command before sample 0), plain loop."""
    Phi, G0, G1 = fractional_zoh(lag, tf)
    x = np.zeros(Phi.shape[0])
    x[0] = THETA0
    u = [0.0] * (d + 2)  # u[n], u[n-1], ..., u[n-d-1]
    th_prev = THETA0
    out = np.empty(n + 1)
    for k in range(n + 1):
        th = x[0]
        out[k] = th
        u = [-(K * th + B * (th - th_prev) / T)] + u[:-1]
        th_prev = th
        x = Phi @ x + G0 * u[d] + G1 * u[d + 1]
    return out


def run(K, B, d, tf, n, engine, lag=0.0, batch=None):
    dev = Device(J=J, b=b, T=T, delay=d, fractional_delay=tf)
    return simulate(dev, Motor(current_lag=lag, **IDEAL), None, None, NoOperator(theta0=THETA0),
                    SpringDamperWall(K=K, B=B), MotorOnly(), duration=n * T, engine=engine, batch=batch)


def _rel(a, ref):
    return float(np.max(np.abs(a - ref)) / np.max(np.abs(ref)))


ENGINES = ["numpy", pytest.param("numba", marks=needs_numba)]
FRACTIONS = [0.25, 0.5, 0.37]  # on the grid (4, 2 sub-steps), and rounded to the 64-step grid


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("lag", [0.0, 1e-4])
@pytest.mark.parametrize("d", [0, 2])
@pytest.mark.parametrize("frac", FRACTIONS)
def test_sampled_positions_are_the_fractional_zoh_model(frac, d, lag, engine, monkeypatch):
    """General kernel (wall kernel off) and numpy engine against the independent discrete model."""
    monkeypatch.setattr(SIM, "_WALL_FASTPATH", False)
    n, K, B = 300, 25.0, 0.004
    res = run(K, B, d, frac * T, n, engine, lag)
    tf = res.fractional_delay  # the delay the run integrated (rounded off the grid)
    if frac == 0.37:
        assert res.substeps == FRACTION_SUBSTEPS
        assert tf == pytest.approx(24 / 64 * T, rel=1e-12)  # the nearest of 64 sub-steps, 0.375 T
    else:
        assert tf == pytest.approx(frac * T, rel=1e-12)
    ref = reference_positions(K, B, d, tf, n, lag)
    assert np.max(np.abs(ref)) > 1e-3
    assert _rel(res.series["theta"], ref) < 1e-9
    # the ledger still closes with the switch inside the sample
    assert np.max(res.ledger_error) < 1e-12 * max(1.0, abs(res.final_ledger["W_motor"]))
    # and the model ignoring t_f is far from it
    assert _rel(reference_positions(K, B, d, 0.0, n, lag), ref) > 1e-3


@needs_numba
@pytest.mark.parametrize("d", [0, 2])
@pytest.mark.parametrize("frac", FRACTIONS)
def test_wall_kernel_batched_sweep_is_the_fractional_zoh_model(frac, d, monkeypatch):
    """A batched K sweep of the released spring-damper wall takes the dedicated wall kernel."""
    calls = []
    orig = kernel_wall.run_wall
    monkeypatch.setattr(kernel_wall, "run_wall", lambda *a, **k: calls.append(1) or orig(*a, **k))
    n, B = 300, 0.004
    Ks = np.array([5.0, 25.0, 60.0])
    res = run(1.0, B, d, frac * T, n, "numba", batch={"K": Ks})
    assert calls, "the run did not take the wall kernel"
    tf = res.fractional_delay
    for i, K in enumerate(Ks):
        ref = reference_positions(K, B, d, tf, n)
        assert _rel(res.series["theta"][i], ref) < 1e-9
    assert np.max(res.ledger_error) < 1e-12 * max(1.0, float(np.max(np.abs(res.final_ledger["W_motor"]))))


def test_zero_fraction_keeps_the_grid():
    res = run(25.0, 0.004, 1, 0.0, 10, "numpy")
    assert res.substeps == 1 and res.fractional_delay == 0.0


def _boundary(B, d, tf):
    """K at which the loop's spectral radius crosses 1 (bisection on the independent model)."""
    lo, hi = 0.1, 1.0
    while closed_loop_radius(hi, B, d, tf) < 1.0:
        hi *= 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if closed_loop_radius(mid, B, d, tf) < 1.0 else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("engine", ENGINES)
def test_stability_limit_moves_with_the_fractional_delay(engine):
    d, B, tf = 1, 0.0, 0.5 * T
    K_tf, K_0 = _boundary(B, d, tf), _boundary(B, d, 0.0)
    assert K_tf < 0.9 * K_0  # half a sample more delay lowers the limit noticeably
    n = 6000
    rates = [growth_rate(run(f * K_tf, B, d, tf, n, engine).series["theta"]) for f in (0.97, 1.03)]
    assert rates[0] < 0.0 < rates[1]
    # the growth rates are those of the model's eigenvalues
    for f, g in zip((0.97, 1.03), rates):
        assert g == pytest.approx(np.log(closed_loop_radius(f * K_tf, B, d, tf)), rel=0.2, abs=2e-5)


@needs_numba
def test_hybrid_device_engines_agree_and_the_ledger_closes():
    """Brake stick-slip, Coulomb friction, encoder and energy bounding with d = 1 and t_f:
    the switch inside the sample is seen by the friction sub-steps of both engines alike."""
    from stabkit.models.actuators import Brake, Encoder
    from stabkit.models.controllers import EnergyBounding
    from stabkit.models.environment import UnilateralWall

    dev = Device(J=J, b=b, T=T, delay=1, fractional_delay=0.3 * T, coulomb=0.002)
    args = (dev, Motor(0.302), Brake(2.0, residual=0.005), Encoder(2000), NoOperator(theta0=0.01),
            UnilateralWall(K=40.0, theta_w=0.001), EnergyBounding(), 0.05)
    rn = simulate(*args, engine="numpy", batch={"K": np.array([10.0, 80.0])})
    rj = simulate(*args, engine="numba", batch={"K": np.array([10.0, 80.0])})
    assert rn.substeps == rj.substeps == 10 and rn.fractional_delay == pytest.approx(0.3 * T)
    for k in ("theta", "tau_m", "tau_b", "E"):
        assert np.allclose(rj.series[k], rn.series[k], rtol=1e-9, atol=1e-12), k
    assert np.max(np.abs(rn.series["theta"] - rn.series["theta"][:, :1])) > 1e-3  # it moved
    scale = max(1e-9, float(np.max(np.abs(rn.final_ledger["D_brake"]))))
    assert np.max(rn.ledger_error) < 1e-10 * scale and np.max(rj.ledger_error) < 1e-10 * scale
