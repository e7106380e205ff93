"""Spec loading: the bench, the second device, and every kind of bad input."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stabkit.errors import SpecError, StabkitError
from stabkit.spec import default_spec_text, load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
GOOD = "[device]\nJ = 1e-4\nb = 2.5e-3\nT = 2e-4\n"


def test_embedded_default_is_the_analyses_file():
    assert (ROOT / "analyses" / "rossa2013.toml").read_text() == default_spec_text()


def test_bench_values_are_the_papers():
    s = load_spec()
    assert s.motor.tau_max == 0.302 and s.brake.tau_max == 2.0
    assert s.device.T == 2e-4 and s.encoder.counts_per_rev == 2000
    # k_lim = 2b/T = 25 N m/rad as quoted in the paper, section 5.2
    assert math.isclose(s.device.k_lim, 25.0, rel_tol=1e-12)
    assert "ASSUM" in default_spec_text().upper()  # the inertia is flagged as an assumption


def test_second_device_is_active_only_and_linear():
    s = load_spec(ROOT / "analyses" / "desktop1khz.toml")
    assert s.brake is None and s.motor is not None
    assert s.device.delay == 1 and s.encoder.resolution == 1e-5
    # the values other tests take from this spec, pinned to the file's text
    assert (s.device.J, s.device.b, s.device.T, s.device.coulomb, s.motor.tau_max) == (0.1, 0.5, 1e-3, 0.02, 4.0)


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[device]\nJ = 0\nb = 1\nT = 1\n", "[device]: J: must be > 0"),
        ("[device]\nJ = -1\nb = 1\nT = 1\n", "J: must be > 0"),
        ("[device]\nJ = 1\nb = 1\nT = nan\n", "T: expected a finite number"),
        ("[device]\nJ = 1\nb = 1\nT = inf\n", "T: expected a finite number"),
        ("[device]\nJ = 1\nb = 1\nT = 0\n", "T: must be > 0"),
        ("[device]\nJ = 1\nb = 1\n", "missing field 'T'"),
        ("[device]\nJ = 1\nb = 1\nT = 1\nmass = 2\n", "unknown field 'mass'"),
        ("[device]\nJ = 'heavy'\nb = 1\nT = 1\n", "J: expected a number, got the string 'heavy'"),
        ("[device]\nJ = true\nb = 1\nT = 1\n", "J: expected a number, got the boolean true"),
        (GOOD + "[devise]\nx = 1\n", "unknown key or section 'devise'"),
        (GOOD + "[encoder]\ncounts_per_rev = 0\n", "[encoder]: counts_per_rev: must be an integer >= 1"),
        (GOOD + "[encoder]\ncounts_per_rev = 2.5\n", "counts_per_rev: must be an integer"),
        (GOOD + "[encoder]\n", "exactly one of counts_per_rev or resolution"),
        (GOOD + "[motor]\ntau_max = -0.3\n", "[motor]: tau_max: must be > 0"),
        (GOOD + "[brake]\ntau_max = 2\nresidual = -1\n", "[brake]: residual: must be >= 0"),
        ("[device\nJ = 1\n", "TOML syntax error"),
        ("title = 3\n" + GOOD, "'title' must be a string"),
        ("device = 3\n", "'device' must be a table"),
        ("title = 'x'\n", "missing section"),
        ("scenarios = 1\n" + GOOD, "'scenarios' must be a table"),
        (GOOD + "[scenarios]\nwall = 3\n", "'wall' must be a table"),
    ],
)
def test_bad_specs_name_file_section_and_field(text, needle):
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="bench.toml")
    msg = str(info.value)
    assert msg.startswith("bench.toml"), msg
    assert needle in msg, msg
    assert "\n" not in msg


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(SpecError, match="file not found"):
        load_spec(tmp_path / "nope.toml")
    with pytest.raises(SpecError, match="is a directory"):
        load_spec(tmp_path)
    bad = tmp_path / "bin.toml"
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(SpecError, match="not UTF-8"):
        load_spec(bad)


_keys = st.sampled_from(["J", "b", "T", "delay", "coulomb", "tau_max", "residual", "viscous", "counts_per_rev", "x", "resolution"])
_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**20, max_value=10**20),
    st.text(max_size=5),
    st.booleans(),
)
_sections = st.sampled_from(["device", "motor", "brake", "encoder", "scenarios", "bogus"])


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_sections, st.dictionaries(_keys, _values, max_size=5)), max_size=4))
def test_random_structured_specs_raise_only_our_errors(tables):
    lines = []
    seen = set()
    for sec, body in tables:
        if sec in seen:
            continue
        seen.add(sec)
        lines.append(f"[{sec}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in body.items()]
    try:
        spec = parse_spec("\n".join(lines), source="h.toml")
    except StabkitError as exc:
        assert str(exc).startswith("h.toml")
    else:
        assert spec.device.J > 0 and spec.device.T > 0


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_random_text_raises_only_our_errors(text):
    try:
        parse_spec(text, source="t.toml")
    except StabkitError:
        pass
