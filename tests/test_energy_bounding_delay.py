"""The energy-bounding observer's floor with delay (paper eq. 11).

The untuned 3 kHz gimbal (d = 1 plus a 0.1 ms fractional delay,
tests/data/gimbal3k_untuned.toml): the command that stops the motor when the
observer turns negative arrives d samples and a fraction late, so the observer
falls below one sample's cost (the old verdict disagreed) but not below
1 + d + 1 samples' cost.
"""
from pathlib import Path

from stabkit.spec import load_spec
from stabkit.validation.paper_checks import energy_bounding_verdicts, one_sample_bound
from stabkit.validation.run import run_scenario

SPEC = Path(__file__).parent / "data" / "gimbal3k_untuned.toml"


def test_observer_floor_counts_the_delay():
    spec = load_spec(SPEC)
    eb = run_scenario(spec, spec.scenarios["energy-bounding"])
    one = one_sample_bound(spec.motor.tau_max, eb.series["omega_hat"], spec.device.T)
    assert eb.min_observer < -one  # below one sample's cost: the delay matters here
    rows = energy_bounding_verdicts(eb, None, spec.motor.tau_max, spec.device.T, spec.device.delay,
                                    spec.device.fractional_delay)
    floor = next(v for v in rows if v.name.startswith("energy-bounding observer never below"))
    assert "3 samples' cost" in floor.name and floor.agree
    assert abs(floor.predicted + 3 * one) <= 1e-12 * one
    # the same run judged as if there were no delay disagrees
    bare = energy_bounding_verdicts(eb, None, spec.motor.tau_max, spec.device.T)
    assert not next(v for v in bare if v.name.startswith("energy-bounding observer never below")).agree


def test_fig8_order_needs_the_motor_to_saturate_while_compressing():
    from stabkit.spec import load_default

    name = "Fig. 8 events in the paper's order (energy bounding, active spring)"
    gimbal = load_spec(SPEC)  # k1 x_max = 0.31 N m < tau_max = 0.6 N m: saturates only at the reversal
    eb = run_scenario(gimbal, gimbal.scenarios["energy-bounding"])
    row = next(v for v in energy_bounding_verdicts(eb, None, gimbal.motor.tau_max, gimbal.device.T, 1, 1e-4)
               if v.name == name)
    assert row.status == "not_applicable" and "k1 x_max" in row.reason and "tau_max = 0.6" in row.reason
    bench = load_default()  # k1 x_max = 0.49 N m > 0.302 N m: the paper's sequence applies and is checked
    eb = run_scenario(bench, bench.scenarios["energy-bounding"])
    row = next(v for v in energy_bounding_verdicts(eb, None, bench.motor.tau_max, bench.device.T) if v.name == name)
    assert row.status == "agree"
