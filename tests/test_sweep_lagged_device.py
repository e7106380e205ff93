"""The released-wall sweep's predictions on a device with a current loop and a fractional delay.

On the untuned 2 kHz wheel (analyses/wheel2k_untuned.toml: d = 1 + 100 us, 250 us current loop)
the sweep used to predict passivity and stability of the bare mechanism (passive up to 40 N m/rad
at B = 0), and called two walls passive on which the imposed-motion probes extract energy.
(a) every point predicted passive is measured passive (the measurement can only refute it);
(b) predicted_passive and linear_stable at each point equal the exact bounds of the lagged loop,
    computed point by point (stabkit bounds' numbers; the stability boundary is checked against a
    simulation in tests/test_bounds_full_loop.py).
"""
from pathlib import Path

import numpy as np

from stabkit.analysis.passivity import passive_K_max
from stabkit.analysis.stability import stability_boundary
from stabkit.spec import load_spec
from stabkit.sweep import run_sweep

WHEEL = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "wheel2k_untuned.toml")


def test_wheel_sweep_predicts_the_lagged_loop():
    res = run_sweep(WHEEL, "virtual-wall", ["K=20:45:6", "B=0:0.02:2"], duration=0.5, n_workers=1)
    p = {k: np.asarray(v) for k, v in res.points.items()}
    pred = p["predicted_passive"].astype(bool)
    assert pred.any() and not pred.all()
    assert np.all(p["passive"].astype(bool)[pred]), "a wall predicted passive extracts energy"
    dev = WHEEL.device
    b = dev.b + WHEEL.brake.viscous
    loop = {"current_lag": WHEEL.motor.current_lag, "fractional_delay": dev.fractional_delay}
    for K, B, ps, st in zip(p["K"], p["B"], pred, p["linear_stable"].astype(bool)):
        assert ps == (K <= passive_K_max(b, B, dev.T, dev.delay, **loop) * (1 + 1e-9)), (K, B)
        assert st == (K < stability_boundary(dev.J, b, dev.T, B, dev.delay, closed_form=False, **loop).K_max), (K, B)
