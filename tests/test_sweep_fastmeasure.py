"""In-kernel measurements of a released device (``simulate(..., wall_measures=True)``).

Reference: :func:`stabkit.sweep.scenario.measure_released` on the recorded
series (``keep_series=True``, same ``record_every``), i.e. the numpy
evaluation of the Colgate-Schenkel storage function (paper eq. 1) and of the
least-squares normal equations on the stored theta, omega, tau_m. Flags must
agree exactly; the energy rise and the displayed stiffness to rounding
(the kernel sums sequentially, numpy pairwise). The grid covers stable,
limit-cycling, diverged and non-passive members with the encoder on and the
motor saturating.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stabkit.errors import InputError
from stabkit.models.actuators import Device, Encoder, Motor
from stabkit.models.controllers import MotorOnly
from stabkit.models.environment import LTIEnvironment, SpringDamperWall
from stabkit.models.operator import NoOperator
from stabkit.simulation import simulate
from stabkit.sweep import run_sweep, virtual_wall_scenario
from stabkit.sweep.scenario import measure_released

from devices import BENCH, BENCH_SPEC, BRAKE, ENCODER, MOTOR

SPEC = BENCH_SPEC
DEV = BENCH  # the paper's bench: 2b/T = 25 N m/rad


def _grid():
    K = np.array([0.0, 2.0, 8.0, 20.0, 30.0, 60.0, 150.0, 400.0])
    B = np.array([-0.02, -0.004, 0.0, 0.001, 0.02])
    Kg, Bg = np.meshgrid(K, B, indexing="ij")
    return {"K": Kg.ravel(), "B": Bg.ravel()}


def _both(setup, pts, duration, record_every, **kw):
    args = (setup.device, setup.motor, setup.brake, setup.encoder, setup.operator, setup.environment,
            setup.controller, duration)
    fast = simulate(*args, batch=pts, keep_series=False, events=False, record_every=record_every,
                    wall_measures=True, **kw)
    ref = simulate(*args, batch=pts, keep_series=True, events=False, record_every=record_every, **kw)
    assert fast.series is None and fast.wall_measures is not None and ref.wall_measures is None
    return fast, ref, measure_released(fast, pts, setup), measure_released(ref, pts, setup)


def _same(a, b):
    assert set(a) == set(b)
    for k in ("stable", "passive", "diverged"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["tail_ptp"], b["tail_ptp"])
    np.testing.assert_allclose(a["energy_rise"], b["energy_rise"], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(a["displayed_K"], b["displayed_K"], rtol=1e-9, atol=1e-12, equal_nan=True)


@pytest.mark.parametrize("record_every", [5, 7, 1])
def test_kernel_measures_equal_series_measures(record_every):
    setup = virtual_wall_scenario(SPEC)
    assert setup.sim_options.get("wall_measures") is True and setup.encoder is not None
    pts = _grid()
    # theta_limit small enough that the clearly unstable members diverge (tau_max is saturating)
    _, ref_run, a, b = _both(setup, pts, 0.4, record_every, theta_limit=0.08)
    _same(a, b)
    # the grid shows every kind of member
    assert a["stable"].sum() >= 3 and (~a["stable"]).sum() >= 3
    assert a["passive"].sum() >= 3 and (a["stable"] & ~a["passive"]).sum() >= 1
    assert a["diverged"].sum() >= 1 and (~a["diverged"] & ~a["stable"]).sum() >= 1
    # the motor saturated (|tau_m| reached tau_max) on some members, on some not
    sat = np.max(np.abs(ref_run.series["tau_m"]), axis=1) >= SPEC.motor.tau_max * (1 - 1e-12)
    assert sat.sum() >= 3 and (~sat).sum() >= 3


def test_kernel_measures_delay_filter_floor_and_tau_max():
    """Delay buffer, velocity filter, floor quantizer, and tau_max swept (0 = unsaturated potential)."""
    dev = Device(J=DEV.J, b=DEV.b, T=DEV.T, delay=2)
    setup = dataclasses.replace(virtual_wall_scenario(SPEC), device=dev, encoder=Encoder(counts_per_rev=500))
    K = np.repeat([1.0, 10.0, 40.0, 120.0], 3)
    pts = {"K": K, "B": np.tile([0.0, 0.002, -0.003], 4), "tau_max": np.tile([0.0, 0.1, MOTOR.tau_max], 4),
           "theta0": np.linspace(0.01, 0.2, 12)}
    _, _, a, b = _both(setup, pts, 0.3, 5, velocity_filter_hz=300.0, quantizer="floor")
    _same(a, b)
    assert a["stable"].any() and not a["stable"].all()


def test_measures_do_not_depend_on_recording_or_events():
    """In-kernel measurements with series and events on and off (the sweep's run), bit for bit."""
    setup = virtual_wall_scenario(SPEC)
    pts = _grid()
    args = (setup.device, setup.motor, None, setup.encoder, setup.operator, setup.environment, setup.controller, 0.2)
    r1 = simulate(*args, batch=pts, keep_series=False, events=False, record_every=5, wall_measures=True)
    r2 = simulate(*args, batch=pts, keep_series=True, events=True, record_every=5, wall_measures=True)
    for k, v in r1.wall_measures.items():
        np.testing.assert_array_equal(v, r2.wall_measures[k], err_msg=k)
    # and the series of the full run give the same measurements as its own in-kernel ones
    a = measure_released(r2, pts, setup)
    b = measure_released(dataclasses.replace(r2, wall_measures=None), pts, setup)
    _same(a, b)


def test_sweep_fast_options_same_as_series_options():
    setup = virtual_wall_scenario(SPEC)
    slow = dataclasses.replace(setup, sim_options={"keep_series": True, "record_every": 5})
    params = ["K=1:150:6", "B=-0.01:0.02:4"]
    a = run_sweep(SPEC, setup, params, duration=0.3, n_workers=1)
    b = run_sweep(SPEC, slow, params, duration=0.3, n_workers=1)
    assert a.columns == b.columns
    for c in ("stable", "passive", "diverged", "predicted_stable", "predicted_passive", "tail_ptp"):
        np.testing.assert_array_equal(a.points[c], b.points[c], err_msg=c)
    np.testing.assert_allclose(a.points["energy_rise"], b.points["energy_rise"], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(a.points["displayed_K"], b.points["displayed_K"], rtol=1e-9, equal_nan=True)


def test_scenario_falls_back_to_series_when_kernel_cannot():
    spec = SPEC.replace_hardware("brake", residual=0.01)
    setup = virtual_wall_scenario(spec)
    assert setup.brake is not None
    assert setup.sim_options.get("keep_series") is True and "wall_measures" not in setup.sim_options
    r = run_sweep(spec, setup, ["K=5:20:2"], duration=0.1, n_workers=1)
    assert r.points["stable"].shape == (2,)


@pytest.mark.parametrize("kw", [
    dict(engine="numpy"),
    dict(brake=BRAKE),
    dict(environment=LTIEnvironment(([1.0, 0.0], [1.0, 0.0]))),
    dict(substeps=2),
    dict(motor=Motor(MOTOR.tau_max, current_lag=1e-4)),
    dict(wall_measures="yes"),
])
def test_wall_measures_rejected_off_the_fast_path(kw):
    base = dict(motor=MOTOR, brake=None, encoder=ENCODER, operator=NoOperator(theta0=0.05),
                environment=SpringDamperWall(K=10.0), controller=MotorOnly(), duration=0.01,
                keep_series=False, wall_measures=True)
    base.update(kw)
    with pytest.raises(InputError) as e:
        simulate(DEV, **base)
    assert e.value.field == "wall_measures"
