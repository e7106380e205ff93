"""The brake-damped wall's stability with the motor's current loop (validation's scenario verdict).

On the 10 kHz voice coil (analyses/voicecoil10k.toml: d = 2, a 100 us current loop) the brake
damping sized by the paper's b + B_brake > (2d+1) T K / 2 for a 50 kN/m wall, B_brake = 12 N s/m,
does not hold it: the simulator settles into a sustained cycle. The linear loop with the brake as
an ideal damper added to b, the current loop and the delay (LinearPlant) is stable only up to
43.5 kN/m. Checked against simulations on both sides:
(a) B_brake = 12: predicted unstable (K_max < 50 kN/m) and the simulated cycle's frequency within
    10 % of the predicted crossing;
(b) B_brake = 20: predicted stable (K_max > 50 kN/m) and no sustained oscillation simulated, so the
    verdict demands none and agrees;
(c) the prediction is the lagged loop's: without the current loop it calls B_brake = 12 stable.
"""
import dataclasses
import math
from pathlib import Path

import pytest

from stabkit.analysis.stability import plant_stability_boundary
from stabkit.models.plant import LinearPlant
from stabkit.simulation.measure import sustained_oscillation
from stabkit.spec import load_spec
from stabkit.validation.run import _bounded_verdict, _linear_limit, run_scenario

SRC = Path(__file__).resolve().parents[1] / "analyses" / "voicecoil10k.toml"


def _spec(tmp_path, B_brake):
    text = SRC.read_text()
    assert "B_brake = 12.0" in text
    path = tmp_path / f"vc_{B_brake:g}.toml"
    path.write_text(text.replace("B_brake = 12.0", f"B_brake = {B_brake!r}"))
    return load_spec(path)


@pytest.mark.parametrize("B_brake,unstable", [(12.0, True), (20.0, False)])
def test_brake_damped_wall_prediction_against_simulation(tmp_path, B_brake, unstable):
    spec = _spec(tmp_path, B_brake)
    sc = spec.scenarios["brake-damping-wall"]
    K_max, f_cross, _ = _linear_limit(spec, sc)
    assert (sc.environment.K > K_max) is unstable, K_max
    res = run_scenario(spec, sc)
    T = float(res.t[1] - res.t[0])
    osc = sustained_oscillation(res.member(0)["theta"], T, spec.encoder.resolution)
    assert osc.sustained is unstable
    if unstable:
        assert osc.frequency_hz == pytest.approx(f_cross, rel=0.10)
    assert _bounded_verdict(sc, res, spec.encoder.resolution, (K_max, f_cross, "x")).agree


def test_the_prediction_needs_the_current_loop(tmp_path):
    spec = _spec(tmp_path, 12.0)
    sc = spec.scenarios["brake-damping-wall"]
    plant = LinearPlant.of(spec.device, spec.motor, spec.brake, velocity_filter_hz=500.0)
    ideal = dataclasses.replace(plant, b=plant.b + 12.0, current_lag=0.0)
    assert plant_stability_boundary(ideal, 0.0, closed_form=False).K_max > sc.environment.K
    assert math.isfinite(_linear_limit(spec, sc)[0])
