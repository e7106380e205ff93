"""Which limit binds (analysis.limits): the choice on hand-made cases, the labels of delayed
devices in `stabkit bounds` and the report's headline, the JSON keys, linear units."""
from __future__ import annotations

import dataclasses
import json
import math
import re
import types

import numpy as np
import pytest

from stabkit.analysis.bounds import DeviceBounds
from stabkit.analysis.limits import Binding, Candidate, ConfigurationLimits, binding_limit, configuration_limits
from stabkit.analysis.zwidth import zwidth
from stabkit.cli.main import main
from stabkit.report.build import headline_box
from stabkit.spec import parse_spec
from stabkit.validation.headline import headline

HYBRID = """
[device]
J = 1e-4
b = 2.5e-3
T = 2e-4
delay = {d}
fractional_delay = {tf}
[motor]
tau_max = 0.3
[brake]
tau_max = 2.0
[environments.wall]
type = "spring-damper"
K = 20.0
"""


def C(name, value, why="", kind="passive"):
    return Candidate(name, value, why, kind)


def test_the_smallest_candidate_binds_and_the_runner_up_is_the_next():
    b = binding_limit([C("stability", 25.02, "exact"), C("sampling", 25.0, "2b/T"), C("saturation", 7.6, "τ")])
    assert (b.binds, b.value, b.why, b.runner_up, b.runner_up_value) == ("saturation", 7.6, "τ", "sampling", 25.0)
    assert b.margin == pytest.approx(25.0 / 7.6 - 1)


def test_ties_are_named_together_and_the_runner_up_is_strictly_above():
    b = binding_limit([C("a", 10.0), C("b", 10.0 * (1 + 1e-12)), C("c", 12.0), C("d", 10.0)])
    assert b.tied == ("a", "b", "d") and b.binds == "a = b = d" and b.value == 10.0
    assert b.runner_up == "c" and b.margin == pytest.approx(0.2)
    all_tied = binding_limit([C("x", 3.0), C("y", 3.0)])
    assert all_tied.binds == "x = y" and all_tied.runner_up is None and math.isnan(all_tied.margin)


def test_missing_and_infinite_candidates():
    b = binding_limit([C("current loop", math.nan), C("brake torque", math.inf), C("sampling", 5.0)])
    assert b.binds == "sampling" and b.runner_up == "brake torque" and math.isinf(b.margin)
    none = binding_limit([C("current loop", math.nan)])
    assert none.tied == () and math.isnan(none.value) and none.summary() == "no limit computed"
    zero = binding_limit([C("a", 0.0), C("b", 1.0)])
    assert zero.binds == "a" and math.isinf(zero.margin)


def _bounds(capsys, text, tmp_path, *argv):
    path = tmp_path / "dev.toml"
    path.write_text(text)
    assert main(["bounds", str(path), *argv]) == 0
    return capsys.readouterr().out


def test_two_samples_of_delay_never_print_2b_over_T(capsys, tmp_path):
    spec_text = HYBRID.format(d=2, tf=0.0)
    out = _bounds(capsys, spec_text, tmp_path)
    assert "2b/T" not in out
    b, T = 2.5e-3, 2e-4
    m = re.search(r"k_lim = 2b/\(5T\)\s+([0-9.e+-]+) N m/rad", out)
    assert m and float(m.group(1)) == pytest.approx(2 * b / (5 * T), rel=1e-5)  # Colgate & Schenkel, d = 2
    assert "sampling and delay: 2b/(5T)" in out
    spec = parse_spec(spec_text)
    h = headline(spec, None, None, None, zwidth(spec.device, spec.motor, spec.brake), [])
    box = headline_box(types.SimpleNamespace(headline=h, spec=spec))
    words = " ".join(f"{x.value} {x.binds} {x.why}" for x in box.lines)
    assert "2b/T" not in words and "2b/(5T)" in words


def test_a_fractional_delay_gets_diolaitis_label(capsys, tmp_path):
    b, T, tf = 2.5e-3, 2e-4, 0.5e-4
    out = _bounds(capsys, HYBRID.format(d=0, tf=tf), tmp_path)
    assert "2b/T" not in out
    m = re.search(r"k_lim = spring with t_d = dT \+ t_f.*?2b/\(T \+ 2 t_d\) = ([0-9.e+-]+)\)\s+([0-9.e+-]+) N m/rad", out)
    assert m, out
    assert float(m.group(1)) == pytest.approx(2 * b / (T + 2 * tf), rel=1e-3)  # Diolaiti et al. 2006, printed beside
    # the exact bound with t_f lies below the ideal 2b/T and below Diolaiti's approximation (for sampled-linear
    # motions only): the intersample term lowers it
    assert float(m.group(2)) < 2 * b / (T + 2 * tf) < 2 * b / T
    assert "whole samples of delay only" not in out  # every number now sees t_f


def test_json_keys_are_the_library_attribute_names(capsys, tmp_path):
    spec_text = HYBRID.format(d=1, tf=0.0)
    out = json.loads(_bounds(capsys, spec_text, tmp_path, "--json"))
    fields = {f.name for f in dataclasses.fields(DeviceBounds)}
    assert set(out) == fields  # `configurations` included, nothing else
    spec = parse_spec(spec_text)
    lib = configuration_limits(spec)
    conf_fields = {f.name for f in dataclasses.fields(ConfigurationLimits)}
    cand_fields = {f.name for f in dataclasses.fields(Candidate)}
    assert [c["name"] for c in out["configurations"]] == [c.name for c in lib]
    for got, want in zip(out["configurations"], lib):
        assert set(got) <= conf_fields and {"passive_K_max", "stable_K_max", "binds", "margin"} <= set(got)
        for key, value in got.items():
            if key == "candidates":
                assert [set(x) for x in value] == [cand_fields] * len(want.candidates)
            elif isinstance(value, float):
                assert value == pytest.approx(getattr(want, key))
            else:
                assert value == getattr(want, key) or value is None
    assert {f.name for f in dataclasses.fields(Binding)} >= {"value", "binds", "runner_up", "margin", "tied"}


def test_a_linear_axis_prints_linear_units(capsys, tmp_path):
    out = _bounds(capsys, 'axis = "linear"\n' + HYBRID.format(d=0, tf=0.0), tmp_path)
    assert "N/m" in out and "N s/m" in out and " kg," in out
    assert not re.search(r"N m\b|kg m|\brad(?!/s)", out), out


@pytest.mark.parametrize("K, theta0, tau", [(25.0, 0.05, 0.302), (25.0, 0.001, 0.302), (1e3, 0.05, 4.0), (7.0, 0.1, 0.7)])
def test_the_saturation_candidate_is_the_describing_function(K, theta0, tau):
    """The written-out first harmonic equals describing.saturation_df (sympy's closed form)."""
    from stabkit.analysis.describing import saturation_df
    from stabkit.analysis.limits import _saturated

    assert _saturated(K, theta0, tau) == pytest.approx(K * float(np.real(saturation_df(K * theta0, tau))), rel=1e-12)


def test_the_device_table_counts_the_brakes_always_on_drag(capsys, tmp_path):
    # b = 0 with a brake whose drag is 0.004 N m s/rad: the device is damped, 2(b + drag)/(3T) at d = 1
    spec = ("[device]\nJ = 1e-4\nb = 0.0\nT = 2e-4\ndelay = 1\n[motor]\ntau_max = 0.3\n"
            "[brake]\ntau_max = 2.0\nviscous = 0.004\n")
    out = json.loads(_bounds(capsys, spec, tmp_path, "--json"))
    assert out["brake_viscous"] == 0.004 and out["b"] == pytest.approx(0.004)
    assert out["passive_K_max"] == pytest.approx(2 * 0.004 / (3 * 2e-4), rel=1e-9)  # Colgate & Schenkel, d = 1
    text = _bounds(capsys, spec, tmp_path)
    assert "brake's always-on drag 0.004" in text and "no K > 0 is passive" not in text


def test_a_motor_that_does_not_saturate_within_theta0_binds_nothing():
    """Saturation is a limit only where tau_max < K theta0; below, its first-harmonic gain is K itself
    and it used to tie with the small-signal limit ("current loop = motor saturation")."""
    from pathlib import Path

    from stabkit.spec import load_spec

    knee = load_spec(Path(__file__).resolve().parents[1] / "analyses" / "exoknee500_untuned.toml")
    alone = configuration_limits(knee)[0]
    sat = next(c for c in alone.candidates if c.name == "motor saturation")
    assert knee.motor.tau_max >= alone.passive_K_max * alone.theta0  # 40 N m against ~10 N m
    assert math.isinf(sat.value) and "motor saturation" not in alone.binds, alone.binds
    assert alone.K_max == alone.passive_K_max
    weak = dataclasses.replace(knee, motor=dataclasses.replace(knee.motor, tau_max=5.0))  # 5 < K theta0: it binds
    low = configuration_limits(weak)[0]
    assert low.binds == "motor saturation" and low.K_max < low.passive_K_max
