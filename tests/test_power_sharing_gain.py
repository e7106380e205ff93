"""'Power-flow sharing alone: the operator gains net energy' applies where the motor can return more than is lost.

One push of the active spring: the motor absorbs at least int min(k1 x, tau_sat) dx while
compressing and returns at most int min(k2 x, tau_max) dx; the operator can gain only if the
difference exceeds the device's dissipation (the run's ledger). Checked against the simulations:
(a) on the bench the bound W_ret - W_in - losses (21.3 mJ) is the operator's measured gain to 2 %,
    so the row applies and agrees;
(b) on analyses/knob4k.toml (a 0.1 N m motor) the difference is below the losses and the operator
    gains nothing: the row is not applicable with its numbers (it used to disagree);
(c) _spring_work against a quadrature of min(k s, limit).
"""
from pathlib import Path

import numpy as np
import pytest

from stabkit.spec import load_default, load_spec
from stabkit.validation.paper_checks import _power_sharing_gain_verdict, _spring_work
from stabkit.validation.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]


def _bound(ps):
    p = ps.params
    k1, k2 = (float(np.ravel(p[k])[0]) for k in ("k1", "k2"))
    x = float(np.max(ps.max_penetration))
    led = ps.final_ledger
    lost = float(led["D_brake"] + led["D_viscous"] + led["D_coulomb"])
    return (_spring_work(k2, float(np.ravel(p["tau_max"])[0]), x) - _spring_work(k1, float(np.ravel(p["tau_sat"])[0]), x)
            - lost)


def test_bench_gain_is_the_bound():
    spec = load_default()
    ps = run_scenario(spec, spec.scenarios["power-sharing"])
    assert -float(ps.min_operator_work) == pytest.approx(_bound(ps), rel=0.02)
    v = _power_sharing_gain_verdict(ps)
    assert v.status == "agree"


def test_knob_cannot_gain_and_the_row_says_why():
    spec = load_spec(ROOT / "analyses" / "knob4k.toml")
    ps = run_scenario(spec, spec.scenarios["power-sharing"])
    assert _bound(ps) < 0 and float(ps.min_operator_work) >= 0
    v = _power_sharing_gain_verdict(ps)
    assert v.status == "not_applicable" and "no net gain is possible" in v.reason


@pytest.mark.parametrize("k,limit,x", [(2.0, 0.5, 0.1), (2.0, 0.5, 1.0), (10.0, 0.302, 0.49)])
def test_spring_work_against_quadrature(k, limit, x):
    s = np.linspace(0.0, x, 200001)
    y = np.minimum(k * s, limit)
    assert _spring_work(k, limit, x) == pytest.approx(float(np.sum((y[1:] + y[:-1]) * np.diff(s)) / 2), rel=1e-8)


def test_a_spring_with_k1_zero_gets_a_row(tmp_path):
    """k1 = 0 is a valid active spring (nothing absorbed while compressing): the row must not divide by it."""
    text = (ROOT / "stabkit" / "data" / "rossa2013.toml").read_text()
    assert "k1 = 1.0 " in text
    path = tmp_path / "k1zero.toml"
    path.write_text(text.replace("k1 = 1.0 ", "k1 = 0.0 "))
    spec = load_spec(path)
    ps = run_scenario(spec, spec.scenarios["power-sharing"])
    assert _power_sharing_gain_verdict(ps).name.startswith("power-flow sharing alone")
