"""The sweep predictions on a device with a current loop and a fractional delay (released wall; stiffness bounding).

On the untuned 2 kHz wheel (analyses/wheel2k_untuned.toml: d = 1 + 100 us, 250 us current loop)
the sweep used to predict passivity and stability of the bare mechanism (passive up to 40 N m/rad
at B = 0), and called two walls passive on which the imposed-motion probes extract energy.
(a) every point predicted passive is measured passive (the measurement can only refute it);
(b) linear_stable at each point equals the exact bound of the lagged loop and predicted_passive holds
    wherever that loop is passive (beyond, the Coulomb friction may hold the probed amplitudes),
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
        # Colgate & Schenkel's passive walls are predicted passive; beyond, the wheel's Coulomb friction may
        # keep the probed amplitudes passive (stabkit/analysis/passivity_friction.py; checked above)
        if K <= passive_K_max(b, B, dev.T, dev.delay, **loop) * (1 + 1e-9):
            assert ps, (K, B)
        assert st == (K < stability_boundary(dev.J, b, dev.T, B, dev.delay, closed_form=False, **loop).K_max), (K, B)


def test_stiffness_bounding_default_bound_with_a_fractional_delay(tmp_path):
    """The general sweep's stiffness-bounding prediction reads the simulator's default k_lim: with a fractional
    delay the exact passive limit of the delayed spring (23.21 N m/rad on the wheel without its current loop
    and brake drag), which is passive; 2b/((2d+1)T) = 26.67 is above that limit and predicted nothing."""
    text = (Path(__file__).resolve().parents[1] / "analyses" / "wheel2k_untuned.toml").read_text()
    for old, new in (("current_lag = 2.5e-4", "current_lag = 0.0"), ("viscous = 0.01", "viscous = 0.0"),
                     ('type = "energy-stiffness-bounding"', 'type = "stiffness-bounding"')):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "wheel_tf_only.toml"
    path.write_text(text)
    from stabkit.spec import load_spec as _load

    res = run_sweep(_load(path), "stiffness-bounding", ["environment.K=150:250:2"], duration=0.3, n_workers=1)
    assert [x is True for x in np.asarray(res.points["predicted_passive"]).tolist()] == [True, True]
