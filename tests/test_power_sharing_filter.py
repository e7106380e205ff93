"""The power-sharing observer row with a velocity filter: the filter's slop, derived, held to data.

analyses/throttle5k_untuned.toml (a 5 kHz linear throttle, 200 Hz velocity filter) ended its push
0.0002 J below -(W_ret - W_in) minus one sample's cost: with omega_hat(k) = a omega_hat(k-1) +
(1 - a) u(k) the observer's sum moves by up to a/(1-a) (2 + TV(c)/max|c|) samples' cost
(paper_checks._filter_slop). Checked here on the recorded run itself: the sums of the command
against omega_hat and against the backward difference of the encoder's reading differ by no more
than that bound; and a wrong spring still fails the row.
"""
import dataclasses
from pathlib import Path

import numpy as np

from stabkit.spec import load_spec
from stabkit.validation.paper_checks import _filter_slop, _power_sharing_observer_verdict, one_sample_bound
from stabkit.validation.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
SPEC = load_spec(ROOT / "analyses" / "throttle5k_untuned.toml")
SC = SPEC.scenarios["power-sharing"]
PS = run_scenario(SPEC, SC)
F = SC.options["velocity_filter_hz"]


def test_the_filter_bound_holds_on_the_run():
    T = SPEC.device.T
    th_q = PS.series["theta_q"].reshape(-1)
    om_hat = PS.series["omega_hat"].reshape(-1)
    u = np.concatenate([[0.0], np.diff(th_q) / T])
    c = np.clip(PS.series["S"].reshape(-1) * PS.series["tau_h"].reshape(-1), -SPEC.motor.tau_max, SPEC.motor.tau_max)
    moved = abs(float(np.sum(c * (om_hat - u) * T)))
    tau_cmd = float(np.max(np.abs(c)))
    bound = one_sample_bound(tau_cmd, om_hat, T) * _filter_slop(PS, T, F, tau_cmd)
    assert 0.05 * bound < moved <= bound, (moved, bound)  # the filter matters here, and the bound holds


def test_row_agrees_with_the_filter_and_a_wrong_spring_fails():
    v = _power_sharing_observer_verdict(PS, SPEC.device.T, 1, F)
    assert v.status == "agree", v
    for scale in (0.5, 1.5):
        p = {**PS.params, "k2": np.asarray(PS.params["k2"], float) * scale,
             "tau_max": np.asarray(PS.params["tau_max"], float) * scale}
        assert _power_sharing_observer_verdict(dataclasses.replace(PS, params=p), SPEC.device.T, 1, F).status == "disagree"
