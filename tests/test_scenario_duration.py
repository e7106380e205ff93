"""A scenario's ``duration`` is checked once (``check_duration``, or its sign alone without a period),
with the message the spec format documents: ``file: [scenarios.NAME]: duration: must be > 0, got X``.
"""
from __future__ import annotations

import pytest

from stabkit.errors import SpecError
from stabkit.spec import default_spec_text, parse_spec
from stabkit.spec.study import MAX_DURATION_SAMPLES, build_scenarios

from devices import BENCH_SPEC


@pytest.mark.parametrize("value, shown", [("0", "0"), ("-1.5", "-1.5"), ("0.0", "0")])
def test_a_non_positive_duration_names_the_scenario_and_the_value(value, shown):
    text = default_spec_text().replace("duration = 3.0", f"duration = {value}", 1)
    with pytest.raises(SpecError) as info:
        parse_spec(text, "bench.toml")
    assert str(info.value) == f"bench.toml: [scenarios.energy-bounding]: duration: must be > 0, got {shown}"


def test_without_a_period_only_the_sign_is_checked():
    s = BENCH_SPEC.scenarios["energy-bounding"]
    tables = {"x": {"environment": s.environment_name, "controller": s.controller_name, "duration": 0}}
    envs = {s.environment_name: s.environment}
    ctrls = {s.controller_name: s.controller}
    with pytest.raises(SpecError) as info:
        build_scenarios("b.toml", tables, {}, envs, ctrls)
    assert str(info.value) == "b.toml: [scenarios.x]: duration: must be > 0, got 0"
    long = dict(tables["x"], duration=10.0 * MAX_DURATION_SAMPLES)  # far too long at any T, allowed without T
    assert build_scenarios("b.toml", {"x": long}, {}, envs, ctrls)["x"].duration == long["duration"]
    with pytest.raises(SpecError, match="duration: must be at most"):
        build_scenarios("b.toml", {"x": long}, {}, envs, ctrls, T=BENCH_SPEC.device.T)
