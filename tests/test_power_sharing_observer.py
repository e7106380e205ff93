"""'Power-flow sharing alone: the observer falls by the energy the spring creates'.

Over one compression and release of the active spring the motor absorbs at least
W_in = int min(k1 x, tau_sat) dx and returns at most W_ret = int min(k2 x, tau_max) dx
(paper eq. 8-10), so without eq. 11 the observer ends the push at W_in - W_ret or above.
Checked against simulations of devices unlike each other:
(a) the bench, a 0.1 N m knob (coarse encoder) and a 1 kHz pedal with a 40 N m motor that never
    nears tau_max (the old row, "below 10 samples' cost at tau_max", disagreed there:
    -0.30 J measured against -1.26 J asked): the observer's minimum is 0.85..1 of -(W_ret - W_in);
(b) a wrong prediction fails: the same runs judged with k2 and tau_max half or 1.5 times theirs;
(c) a hand bouncing on the spring (several compressions) gets the qualitative form;
(d) the turn counter against constructed motions.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from stabkit.spec import load_default, load_spec
from stabkit.validation.paper_checks import PUSH_SHARE, _one_push, _power_sharing_observer_verdict, _turns
from stabkit.validation.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
SPECS = {"bench": None, "knob4k": "knob4k.toml", "pedal": "pedal1k_untuned.toml"}


def _run(name):
    spec = load_default() if SPECS[name] is None else load_spec(ROOT / "analyses" / SPECS[name])
    return spec, run_scenario(spec, spec.scenarios["power-sharing"])


RUNS = {name: _run(name) for name in SPECS}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_observer_reaches_the_one_push_creation(name):
    spec, ps = RUNS[name]
    x, w_in, w_ret, one_push = _one_push(ps)
    assert one_push and w_ret > w_in
    v = _power_sharing_observer_verdict(ps, spec.device.T)
    assert v.status == "agree", v
    assert v.predicted == pytest.approx(-(w_ret - w_in))
    # independent of the verdict's arithmetic: the observer's minimum from the recorded series
    e_min = float(np.min(ps.series["E"]))
    assert -(w_ret - w_in) * 1.01 <= e_min <= -PUSH_SHARE * (w_ret - w_in)


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("scale", [0.5, 1.5])
def test_a_wrong_spring_fails_the_row(name, scale):
    spec, ps = RUNS[name]
    p = dict(ps.params)
    for k in ("k2", "tau_max"):  # the motor's return scaled, saturated or not
        p[k] = np.asarray(p[k], float) * scale
    wrong = dataclasses.replace(ps, params=p)
    assert _power_sharing_observer_verdict(wrong, spec.device.T).status == "disagree"


def test_a_bouncing_hand_gets_the_qualitative_row():
    spec = load_spec(ROOT / "analyses" / "wheel2k_untuned.toml")
    ps = run_scenario(spec, spec.scenarios["power-sharing"])
    assert not _one_push(ps)[3]
    v = _power_sharing_observer_verdict(ps, spec.device.T)
    assert "10 samples' cost" in str(v.predicted) and v.status == "agree"


def test_turns_with_hysteresis():
    t = np.linspace(0.0, 1.0, 1001)
    hump = np.sin(np.pi * t)
    assert _turns(hump, 0.1) == 1
    assert _turns(np.abs(np.sin(3 * np.pi * t)), 0.1) == 5  # three humps: up, down, up, down, up, down
    noisy = hump + 0.02 * np.sign(np.sin(200 * np.pi * t))
    assert _turns(noisy, 0.1) == 1  # steps below the hysteresis do not count
    assert _turns(noisy, 0.01) > 1
