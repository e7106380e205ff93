"""Describing-function loops with the current loop the simulator integrates.

An untuned 2 kHz joint (d = 2, a 0.2 ms current loop, Coulomb friction): the
Coulomb threshold and the Coulomb + saturation cycle predicted with the
current loop agree with the simulation; predicted without it (the bare
mechanism), the same checks disagree, so the comparison can fail.
"""
import numpy as np

import stabkit.validation.limit_cycle_checks as lcc
from stabkit.analysis.limit_cycles import actuator_response, wall_coulomb_loop, wall_loop
from stabkit.models import Device, Motor
from stabkit.models.plant import LinearPlant

DEV = Device(J=4e-3, b=0.02, T=5e-4, delay=2, coulomb=0.01)
MOT = Motor(tau_max=2.0, current_lag=2e-4)


def test_actuator_response_is_the_lag_and_delay():
    w = np.array([10.0, 1e3, 5e3])
    got = actuator_response(w, 2e-4, 1e-4)
    assert np.allclose(got, np.exp(-1j * w * 1e-4) / (1 + 1j * w * 2e-4), rtol=1e-15)


def test_wall_loop_uses_the_plant_with_the_current_loop():
    loop = wall_loop(DEV.J, DEV.b, DEV.T, 30.0, 0.0, 2, current_lag=2e-4)
    w = np.array([50.0, 500.0, 3000.0])
    G = LinearPlant(J=DEV.J, b=DEV.b, T=DEV.T, current_lag=2e-4, delay=2).frequency_response(w * DEV.T)
    assert np.allclose(loop(w), 30.0 * G, rtol=1e-9)


def test_coulomb_loop_with_lag_differs_from_bare():
    w = np.array([60.0, 80.0])
    a = wall_coulomb_loop(DEV.J, DEV.b, DEV.T, 24.0, 0.0, 2, 0.01)(w)
    b = wall_coulomb_loop(DEV.J, DEV.b, DEV.T, 24.0, 0.0, 2, 0.01, current_lag=2e-4)(w)
    assert np.all(np.abs(a - b) > 1e-3 * np.abs(a))


def test_coulomb_verdicts_agree_with_the_lag_and_fail_without(monkeypatch):
    with_lag = lcc.coulomb_limit_cycle_verdicts(DEV, motor=MOT)
    assert with_lag and all(v.agree for v in with_lag), [str(v) for v in with_lag if not v.agree]
    monkeypatch.setattr(lcc, "actuator_terms", lambda device, motor: {"current_lag": 0.0, "fractional_delay": 0.0})
    bare = lcc.coulomb_limit_cycle_verdicts(DEV, motor=MOT)
    assert any(not v.agree for v in bare)


def test_quantization_bound_takes_the_delay():
    from stabkit.analysis.quantization import quantization_bound

    b, T = 0.02, 5e-4
    for d in (0, 1, 2, 5):
        r = quantization_bound(b, T, 0.01, 4096, delay=d)
        # Colgate & Schenkel with d samples of delay, pure spring: 2b/((2d + 1) T)
        assert abs(r.k_lim / (2 * b / ((2 * d + 1) * T)) - 1) < 1e-9
        assert r.delay == d and r.K_max == min(r.k_lim, r.quantization_K_max)


def test_fine_linear_scale_does_not_break_the_prediction():
    # a 1 um scale spans 1e6 steps at A = 1: the early parameter check must use the step's own scale
    from stabkit.analysis.limit_cycles import predict_limit_cycles, wall_quantization_loop

    loop = wall_quantization_loop(0.05, 2.0, 1e-4, 6000.0, 0.0, 2, kind="quantizer")
    res = predict_limit_cycles(loop, params={"q": 1e-6, "offset": 0.0},
                               amplitudes=np.geomspace(0.5e-6 * (1 + 1e-9), 30e-6, 300))
    assert res is not None
