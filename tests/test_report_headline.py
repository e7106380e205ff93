"""The report's headline (what the device renders) and its verdict table at a glance."""
from __future__ import annotations

import math
import re

import pytest

from stabkit.analysis.zwidth import zwidth
from stabkit.report.render import render_verdicts_html
from stabkit.spec import load_default, parse_spec
from stabkit.validation.applicability import not_applicable_verdicts
from stabkit.validation.headline import headline
from stabkit.validation.verdict import Verdict, not_applicable

DESK = "[device]\nJ = 0.1\nb = 0.5\nT = 1e-3\ndelay = 1\n[motor]\ntau_max = 4.0\n"


def _cfg(h, name):
    return next(c for c in h.configurations if c.name == name)


def test_verdict_status_defaults_from_agree_and_derives_agree():
    assert Verdict("x", 1.0, 1.0, "exact", True).status == "agree"
    assert Verdict("x", 1.0, 2.0, "exact", False).status == "disagree"
    v = not_applicable("Coulomb threshold", "no Coulomb friction")
    assert v.status == "not_applicable" and v.agree and not v.applicable and v.reason == "no Coulomb friction"
    assert Verdict("x", 1, 1, "t", status="disagree").agree is False
    assert v.as_dict()["status"] == "not_applicable"
    with pytest.raises(ValueError):
        Verdict("x", 1, 1, "t", status="maybe")


def test_checks_a_device_lacks_are_listed_not_applicable():
    bench = [v.name for v in not_applicable_verdicts(load_default())]
    assert bench == ["Coulomb-friction growth threshold"]  # the bench has everything but friction
    desk = {v.name: v.reason for v in not_applicable_verdicts(parse_spec(DESK.replace("delay = 1", "coulomb = 0.02")))}
    assert "energy bounding on an active spring" in desk and "stiffness bounding on a unilateral wall" in desk
    assert all(r for r in desk.values())
    assert "quantization limit cycles" in desk  # no [encoder]


def test_verdict_table_distinguishes_status_folds_details_and_filters_without_js():
    html = render_verdicts_html([Verdict("good", 1.0, 1.0, "1 %", True, detail="method A"),
                                 Verdict("bad", 1.0, 3.0, "1 %", False, detail="method B"),
                                 not_applicable("absent", "no brake")])
    assert "<script" not in html
    rows = re.findall(r'<tr class="status-(\w+)', html)
    assert rows == ["agree", "disagree", "not_applicable"]
    assert html.count("<details>") == 3 and "method B" in html and "no brake" in html
    # radio buttons with :checked ~ selectors hide the other rows, in pure CSS
    assert 'type="radio"' in html and "#vf-disagree:checked ~ table.verdicts tbody tr:not(.status-disagree)" in html
    assert "1 of 2 predictions confirmed, 1 not applicable" in html


def test_bench_headline_names_the_binding_limits():
    spec = load_default()
    dev, motor, brake = spec.device, spec.motor, spec.brake
    zw = zwidth(dev, motor, brake)
    K_wall = 85.0
    B_brake = dev.T * K_wall / 2 - dev.b  # paper sec. 2: b + B > TK/2 (d = 0)
    h = headline(spec, None, B_brake, K_wall, zw, [Verdict("x", 1, 1, "t", True), not_applicable("y", "z")])
    alone = _cfg(h, "motor alone")
    assert alone.passive_K_max == pytest.approx(2 * dev.b / dev.T)  # 2b/T
    assert alone.small_binds == "sampling" and alone.small_binding.why.startswith("2b/T")
    assert alone.small_binding.runner_up == "stability"
    # tau_max / K is where the motor saturates; over the Z-width's amplitude saturation binds
    assert alone.facts["theta_linear"] == pytest.approx(motor.tau_max / (2 * dev.b / dev.T))
    assert alone.binds == "motor saturation" and alone.K_max < alone.passive_K_max
    damper = _cfg(h, "with the brake's damping")
    assert damper.applies and damper.facts["B_brake"] == pytest.approx(B_brake)
    ideal = next(c for c in damper.candidates if c.name == "brake as ideal damper")
    assert ideal.value == pytest.approx(K_wall)  # the paper's promise
    # the brake as commanded binds, below the ideal damper (tests/test_brake_commanded.py simulates it)
    assert damper.small_binds == "brake as commanded (sinusoidal motions)" and damper.passive_K_max < 0.7 * K_wall
    assert damper.facts["omega_max"] == pytest.approx(brake.tau_max / B_brake)
    sb = _cfg(h, "with stiffness bounding")
    assert sb.applies and sb.binds == "brake torque" and math.isinf(sb.passive_K_max)
    assert sb.facts["k_lim"] == pytest.approx(2 * dev.b / dev.T)
    # independent: bisect K θ - min(k_lim θ, tau_max) = τ_b (the brake's share of the wall reaches its torque)
    k_lim, lo, hi = 2 * dev.b / dev.T, 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if K_wall * mid - min(k_lim * mid, motor.tau_max) < brake.tau_max else (lo, mid)
    assert sb.facts["theta_brake"] == pytest.approx(lo, rel=1e-9)
    assert set(h.dynamic_range_db) == {"motor", "brake", "hybrid"}
    assert (h.n_verdicts, h.n_agree, h.n_not_applicable) == (2, 1, 1)


def test_delay_gives_the_delay_corrected_label_and_absent_actuators_say_so():
    spec = parse_spec(DESK)
    h = headline(spec, None, None, None, zwidth(spec.device, spec.motor, None), [])
    alone = _cfg(h, "motor alone")
    assert alone.small_binds == "sampling and delay" and alone.small_binding.why.startswith("2b/(3T)")
    assert alone.passive_K_max == pytest.approx(2 * 0.5 / (3 * 1e-3))  # 333 N/m
    for name in ("with the brake's damping", "with stiffness bounding"):
        c = _cfg(h, name)
        assert not c.applies and "no [brake]" in c.reason
    assert set(h.dynamic_range_db) == {"motor"}
