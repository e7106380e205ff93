"""Hostile input never gives a traceback: one line naming where the value came from, exit 2.

Each case is a command or spec that used to end in a traceback (RecursionError,
LinAlgError, SystemError, OverflowError, MemoryError) or in a message that did
not say which file, table and field (or which flag) to change.
"""
from __future__ import annotations

import itertools
import json
import os
import math
import re
from pathlib import Path

import pytest

from stabkit.cli.main import main
from stabkit.errors import InputError, SpecError
from stabkit.models import Brake, Device, Encoder, Motor
from stabkit.spec import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
BENCH = (ROOT / "analyses" / "rossa2013.toml").read_text()
DESKTOP = (ROOT / "analyses" / "desktop1khz.toml").read_text()


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err


def with_device(text: str, **values: float) -> str:
    """``text`` with some [device] lines replaced (J = ..., b = ..., T = ...)."""
    head, sep, rest = text.partition("\n[device]\n")
    block, nxt, tail = rest.partition("\n[")
    for key, value in values.items():
        block, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", block, count=1)
        assert n == 1, key
    return head + sep + block + nxt + tail


# ---------------------------------------------------------------- nesting, BOM, huge numbers
@pytest.mark.parametrize("nested", ["[" * 1000 + "]" * 1000, "{a = " * 1000 + "1" + "}" * 1000],
                         ids=["arrays", "inline-tables"])
def test_spec_nested_1000_levels_is_one_line_naming_the_file(capsys, tmp_path, nested):
    f = tmp_path / "deep.toml"
    f.write_text(BENCH + f"\n[operators.deep]\ntype = 'none'\ntheta0 = {nested}\n")
    code, out, err = run(capsys, "bounds", str(f))
    assert code == 2 and out == ""
    assert one_line(err).startswith(f"error: {f}: nested too deeply")


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + BENCH.encode("utf-8"))
    spec = load_spec(f)
    assert spec.device == Device(J=1e-4, b=2.5e-3, T=2e-4)  # the values written in the file
    assert set(spec.scenarios) == set(load_spec(ROOT / "analyses" / "rossa2013.toml").scenarios)


@pytest.mark.parametrize("digits, needle", [(400, "J: expected a finite number, got an integer of 400 digits"),
                                            (5000, "unreadable value: an integer with too many digits")])
def test_integer_beyond_float_range_names_the_field(tmp_path, digits, needle):
    with pytest.raises(SpecError) as info:
        parse_spec(BENCH.replace("J = 1.0e-4", "J = " + "9" * digits), source="big.toml")
    assert str(info.value).startswith("big.toml: ") and needle in str(info.value)
    assert len(str(info.value)) < 300  # the number itself is not echoed


def test_trajectory_that_is_not_a_string_names_the_field():
    with pytest.raises(SpecError) as info:
        parse_spec(BENCH.replace('trajectory = "push-release"', "trajectory = [1]", 1), source="t.toml")
    assert str(info.value).startswith("t.toml: [operators.hand-push-spring]: trajectory: unknown trajectory an array")


# ---------------------------------------------------------------- physical ranges
@pytest.mark.parametrize("flag, value", [("--J", "1e308"), ("--J", "1e-300"), ("--b", "1e308"), ("--T", "1e308"),
                                         ("--T", "1e-300"), ("--B", "1e308"), ("--K", "1e308"),
                                         ("--coulomb", "1e308"), ("--delay", "1000000000000")])
def test_bounds_flag_out_of_range_is_one_line_naming_the_flag(capsys, flag, value):
    code, out, err = run(capsys, "bounds", flag, value)
    assert code == 2 and out == ""
    assert one_line(err).startswith(f"error: {flag}: must be at ")
    assert "valid range" in err


@pytest.mark.parametrize("field, value", [("J", 1e308), ("J", 1e-300), ("b", 1e308), ("T", 1e308), ("T", 1e-300),
                                          ("delay", 1000000000000)])
def test_device_field_out_of_range_names_file_table_and_field(capsys, tmp_path, field, value):
    f = tmp_path / "dev.toml"
    f.write_text(with_device(BENCH, **{field: value}))
    for argv in (["bounds", str(f)], ["simulate", str(f), "--scenario", "virtual-wall"], ["validate", str(f), "--quiet"]):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == ""
        assert one_line(err).startswith(f"error: {f}: [device]: {field}: must be at "), err


def test_models_enforce_the_documented_ranges():
    from stabkit.models.actuators import MAX_DELAY_SAMPLES, RANGES

    # The Python API shares the table: each end is accepted, just beyond it refused.
    makers = {
        "device": lambda **kw: Device(**{"J": 1e-4, "b": 1e-3, "T": 1e-3, **kw}),
        "motor": lambda **kw: Motor(**{"tau_max": 1.0, **kw}),
        "brake": lambda **kw: Brake(**{"tau_max": 1.0, **kw}),
        "encoder": lambda **kw: Encoder(**kw),
    }
    arg = {"resolution": "quantum"}  # the spec's name -> the Encoder's argument
    for section, fields in RANGES.items():
        for field, (lo, hi, _) in fields.items():
            def make(x):
                return makers[section](**{arg.get(field, field): x})

            make(lo)
            make(hi)
            above = hi + 1 if isinstance(hi, int) else hi * 2
            below = -1.0 if lo == 0 else lo / 2
            for bad in (above, below):
                with pytest.raises(InputError) as info:
                    make(bad)
                assert info.value.field == field, (section, field, bad)
    assert Device(1e-4, 1e-3, 1e-3, delay=MAX_DELAY_SAMPLES).delay == 1000


def test_every_corner_of_the_device_ranges_gives_finite_bounds(capsys):
    from stabkit.models.actuators import RANGES

    # At d = 0, B = 0 the passive limit is the paper's eq. (1), K < 2b/T, whatever J.
    (jlo, jhi, _), (blo, bhi, _), (tlo, thi, _) = (RANGES["device"][k] for k in ("J", "b", "T"))
    for J, b, T in itertools.product((jlo, jhi), (blo, bhi), (tlo, thi)):
        code, out, err = run(capsys, "bounds", "--J", str(J), "--b", str(b), "--T", str(T), "--K", "1e9",
                             "--B=-1e6", "--json")
        assert code == 0, err
        d = json.loads(out)
        assert d["k_lim"] == pytest.approx(2 * b / T, rel=1e-12)
        assert d["b_min"] == pytest.approx(1e9 * T / 2 + 1e6, rel=1e-12)  # eq. (1): b > KT/2 + |B|
        for key in ("k_lim", "stable_K_max", "b_min", "brake_damping_min"):
            assert math.isfinite(d[key]), (J, b, T, key, d[key])
        code, out, _ = run(capsys, "bounds", "--J", str(J), "--b", str(b), "--T", str(T), "--json")
        assert json.loads(out)["passive_K_max"] == pytest.approx(2 * b / T, rel=1e-12)
    code, _, err = run(capsys, "bounds", "--J", str(jlo / 2))
    assert code == 2 and one_line(err).startswith("error: --J: must be at least 1e-12")


def test_heavy_corner_simulates_without_nan(capsys, tmp_path):
    # The heaviest, most damped, slowest device: a short run of the released wall is finite
    # and the ledger closes (the motor's spring K = 10 with b = 1e6 is deeply passive).
    f = tmp_path / "heavy.toml"
    f.write_text(with_device(BENCH, J=1e6, b=1e6, T=1.0))
    code, out, err = run(capsys, "simulate", str(f), "--scenario", "virtual-wall", "--duration", "10", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["passive"] is True and d["diverged"] is False
    assert abs(d["ledger_error"]) < 1e-9 and math.isfinite(d["max_penetration"])
    f.write_text(with_device(BENCH, J=2e6, b=1e6, T=1.0))  # just beyond the corner: refused by name
    code, out, err = run(capsys, "simulate", str(f), "--scenario", "virtual-wall", "--duration", "10")
    assert code == 2 and one_line(err).startswith(f"error: {f}: [device]: J: must be at most 1e+06")


def test_device_needing_too_many_substeps_names_the_device(capsys, tmp_path):
    f = tmp_path / "stiff.toml"
    f.write_text(with_device(BENCH, J=1e-12, b=1e6, T=1.0))
    for argv in (["simulate", str(f), "--scenario", "virtual-wall"], ["validate", str(f), "--quiet"]):
        code, out, err = run(capsys, *argv)
        assert code == 2 and out == ""
        assert one_line(err).startswith(f"error: {f}: [device]: J")
        assert "sub-steps" in err  # the reason, not a range refusal
    # set in the scenario, the same refusal names the scenario's field
    f.write_text(BENCH.replace("duration = 1.0", "duration = 1.0\nsubsteps = 10000", 1).replace("J = 1.0e-4", "J = 1e-12"))
    code, out, err = run(capsys, "simulate", str(f), "--scenario", "virtual-wall")
    assert code == 2 and one_line(err).startswith(f"error: {f}: [scenarios.virtual-wall]: substeps: ")


def test_hand_parameters_beyond_range_name_the_operator_table(tmp_path):
    # stiffness = 1e308 reached the simulator and failed in numpy's eigvals (LinAlgError)
    for old, new, where in [("stiffness = 50.0", "stiffness = 1e308", "[operators.hand-push-spring]: stiffness"),
                            ("damping = 0.2", "damping = 1e308", "[operators.hand-push-spring]: damping"),
                            ("theta_start = 0.2", "theta_start = 1e308", "[operators.hand-push-wall]: theta_start")]:
        with pytest.raises(SpecError) as info:
            parse_spec(BENCH.replace(old, new, 1), source="h.toml")
        assert str(info.value).startswith(f"h.toml: {where}: must be at most"), str(info.value)


# ---------------------------------------------------------------- durations and timeouts
def test_simulate_duration_1e308_is_one_line(capsys):
    code, out, err = run(capsys, "simulate", "--scenario", "virtual-wall", "--duration", "1e308")
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: --duration: must be at most 1e+08 samples")


def test_sweep_duration_1e9_is_refused_before_allocating(capsys):
    code, out, err = run(capsys, "sweep", "--scenario", "virtual-wall", "--param", "K=1:20:2", "--duration", "1e9",
                         "--no-progress")
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: --duration: must be at most 1e+08 samples")


def test_connect_timeout_1e308_is_one_line(capsys):
    code, out, err = run(capsys, "sweep", "--scenario", "virtual-wall", "--param", "K=1:20:2", "--scheduler",
                         "tcp://127.0.0.1:9", "--connect-timeout", "1e308", "--no-progress")
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: --connect-timeout: must be at most 3600 s")


def test_spec_duration_shorter_than_a_sample_names_the_scenario(capsys, tmp_path):
    f = tmp_path / "short.toml"
    f.write_text(BENCH.replace("duration = 1.0", "duration = 1e-09", 1))
    code, out, err = run(capsys, "simulate", str(f), "--scenario", "virtual-wall")
    assert code == 2 and out == ""
    assert one_line(err).startswith(f"error: {f}: [scenarios.virtual-wall]: duration: must be at least one sample")


def test_memory_refusal_names_the_flag_in_cli_terms(capsys):
    # 19000 s at 5 kHz with the series asked for: under the sample limit, over the simulator's 4 GiB
    code, out, err = run(capsys, "simulate", "--scenario", "virtual-wall", "--duration", "19000", "--csv", os.devnull)
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: --duration: ") and "GiB" in err
    assert "keep_series" not in err  # Python advice has no place on the command line


def test_memory_refusal_from_a_spec_names_the_scenario(capsys, tmp_path):
    f = tmp_path / "long.toml"
    f.write_text(BENCH.replace("duration = 1.0", "duration = 19000.0", 1))
    code, out, err = run(capsys, "simulate", str(f), "--scenario", "virtual-wall", "--csv", str(tmp_path / "s.csv"))
    assert code == 2 and out == ""
    assert one_line(err).startswith(f"error: {f}: [scenarios.virtual-wall]: duration: ") and "GiB" in err
    assert not (tmp_path / "s.csv").exists()


# ---------------------------------------------------------------- every message names its origin
HOSTILE = ["-1", "0", "1e308", "-1e308", "1e-300", '"x"', "1" + "0" * 30, "[1]", "{a = 1}", "true", "nan", "inf"]


@pytest.mark.parametrize("name", ["rossa2013", "desktop1khz"])
def test_every_mutated_field_is_refused_by_name_or_bounded(capsys, tmp_path, name):
    """Each numeric field of the real specs, set to each hostile value: loader and ``bounds``.

    Either the spec is refused with one line naming file, table and field, or
    ``bounds`` answers with exit 0 and no NaN; never a traceback.
    """
    f = tmp_path / f"{name}.toml"
    lines = {"rossa2013": BENCH, "desktop1khz": DESKTOP}[name].splitlines()
    table, checked = "", 0
    for i, line in enumerate(lines):
        if line.startswith("["):
            table = line.strip("[] ")
            continue
        m = re.match(r"^(\w+) *= *[-0-9]", line)
        if not m or not table:
            continue
        key = m.group(1)
        for value in HOSTILE:
            f.write_text("\n".join(lines[:i] + [f"{key} = {value}"] + lines[i + 1:]) + "\n")
            code, out, err = run(capsys, "bounds", str(f), "--json")
            checked += 1
            if code == 2:
                assert one_line(err).startswith(f"error: {f}: [{table}]: {key}: "), (key, value, err)
            else:
                assert code == 0 and "NaN" not in out and "Infinity" not in out, (key, value, err)
    assert checked > 100


def test_last_line_of_defence_is_one_line(capsys, monkeypatch):
    # A check missing somewhere must still not print a traceback: one line, exit 2.
    import stabkit.cli.bounds_cmd as bounds_cmd

    def boom(args):
        raise OverflowError("(34, 'Numerical result out of range')")

    monkeypatch.setattr(bounds_cmd, "run", boom)
    code, out, err = run(capsys, "bounds")
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: internal: a number out of range") and "report" in err


@pytest.mark.parametrize("param, needle", [("B=-1e308:1:2", "B must be within -1e+06 to 1e+06"),
                                           ("K=1:1e300:2", "K must be within -1e+09 to 1e+09"),
                                           ("J=1e-300:1e-4:2", "J must be within 1e-12 to 1e+06")])
def test_sweep_parameter_beyond_its_range_names_the_flag(capsys, param, needle):
    # B = -1e308 reached the passivity polynomial and failed with LinAlgError
    code, out, err = run(capsys, "sweep", "--scenario", "virtual-wall", "--param", param, "--no-progress", "--json")
    assert code == 2 and out == ""
    assert one_line(err).startswith("error: --param: ") and needle in err


@pytest.mark.parametrize("num, den, flag", [("1", "0", "--tf DEN"), ("nan", "1", "--tf NUM"), ("1", "1,nan", "--tf DEN")])
def test_tf_coefficients_are_named_by_their_flag(capsys, num, den, flag):
    code, out, err = run(capsys, "bounds", "--tf", num, den, "--json")
    assert code == 2 and out == ""
    assert one_line(err).startswith(f"error: {flag}: ")


def test_combined_cycle_search_survives_a_tiny_motor():
    # A 1e-9 N m motor on the desktop axis: the root search stepped to exp(x) = 0 and the
    # describing function refused the amplitude (InputError 'A' out of `stabkit validate`).
    from stabkit.validation.limit_cycle_checks import coulomb_saturation_cycles

    cycles = coulomb_saturation_cycles(0.1, 0.5, 1e-3, 500.69340337583185, 0.0, 1, 0.02, 1e-9)
    # a motor of 1e-9 N against 0.02 N of Coulomb friction cannot sustain any motion: no cycle
    assert cycles == ()
