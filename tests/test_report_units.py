"""Units of the axis: ``axis = "linear"`` in a spec, and every report label in m, N, N/m, N s/m, kg."""
from __future__ import annotations

import re

import pytest

from stabkit.errors import SpecError
from stabkit.models.units import Units
from stabkit.spec import load_default, parse_spec

SMALL = "[device]\nJ = 0.1\nb = 0.5\nT = 1e-3\n[motor]\ntau_max = 4.0\n"


def test_axis_defaults_to_rotary_and_accepts_linear():
    assert parse_spec(SMALL).axis == "rotary"
    assert load_default().axis == "rotary"
    assert parse_spec('axis = "linear"\n' + SMALL).axis == "linear"
    assert parse_spec('axis = "rotary"\n' + SMALL).axis == "rotary"


@pytest.mark.parametrize("value", ['"angular"', '"Linear"', "1", "true", '["linear"]'])
def test_axis_other_values_are_a_spec_error(value):
    with pytest.raises(SpecError) as e:
        parse_spec(f"axis = {value}\n" + SMALL, source="knob.toml")
    msg = str(e.value)
    assert "knob.toml" in msg and "'axis' must be one of 'rotary', 'linear'" in msg


def test_linear_units_replace_every_rotary_unit():
    u = Units("linear")
    assert (u.position, u.torque, u.stiffness, u.damping, u.inertia, u.velocity) == ("m", "N", "N/m", "N s/m", "kg", "m/s")
    text = u.text("K = 3 N m/rad, B = 2 N m s/rad, J = 1 kg m², tau 4 N m at 0.1 rad; torque against angle")
    assert text == "K = 3 N/m, B = 2 N s/m, J = 1 kg, tau 4 N at 0.1 m; force against position"
    assert u.text("lost at 40 rad/s") == "lost at 40 rad/s"  # an angular frequency stays
    r = Units()
    assert r.text("3 N m/rad at 0.1 rad") == "3 N m/rad at 0.1 rad"


def test_linear_report_shows_no_rotary_unit():
    """The desktop device's report (analyses/desktop1khz.toml, axis = "linear") outside formulas and SVG paths."""
    from pathlib import Path

    from stabkit.report import make_report_html
    from stabkit.spec import load_spec
    from stabkit.validation.study import run_study

    root = Path(__file__).resolve().parents[1]
    spec = load_spec(root / "analyses" / "desktop1khz.toml")
    assert spec.axis == "linear"
    html = make_report_html(run_study(spec), date="2026-01-01 00:00 UTC")
    # text a reader sees: drop SVG bodies (labels are paths, their <title> is the caption) and MathML
    visible = re.sub(r"<svg.*?</svg>|<math.*?</math>|<style>.*?</style>", " ", html, flags=re.S)
    for unit in (r"N m/rad", r"N m s/rad", r"kg m²", r"N m\b", r"\brad\b(?!/s)"):  # rad/s: angular frequency
        hit = re.search(unit, visible)
        assert hit is None, (unit, visible[max(0, hit.start() - 120):hit.end() + 40])
    for unit in (r"N/m\b", r"N s/m\b", r"\d kg\b", r"\d m\b"):  # a number, then the unit
        assert re.search(unit, visible), unit
    # the figure titles (accessible captions) too
    for title in re.findall(r"<title>(.*?)</title>", html, flags=re.S)[1:]:
        assert not re.search(r"N m\b|\brad\b(?!/s)", title), title


def _strings(obj):
    """Every string value of a JSON document (keys are the library's names and stay)."""
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _strings(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _strings(v)


_ROTARY_UNITS = (r"N m/rad", r"N m s/rad", r"kg m(²|\^2)", r"N m\b", r"\brad\b(?!/s)")


@pytest.mark.parametrize("argv", [["bounds"], ["bounds", "--K", "2000", "--B", "1"],
                                  ["simulate", "--scenario", "released-unfiltered", "--duration", "0.2"]])
def test_linear_json_shows_no_rotary_unit(argv, capsys):
    """``--json`` of a linear axis (analyses/linear_filtered.toml) names m, N, N/m, N s/m, as its text output.

    The rotary bench's JSON keeps N m/rad (the same code path must not convert a rotary axis).
    """
    import json
    from pathlib import Path

    from stabkit.cli.main import main as cli_main

    spec = str(Path(__file__).resolve().parents[1] / "analyses" / "linear_filtered.toml")
    assert cli_main([argv[0], spec, *argv[1:], "--json"]) == 0
    strings = list(_strings(json.loads(capsys.readouterr().out)))
    for unit in _ROTARY_UNITS:
        hits = [s for s in strings if re.search(unit, s)]
        assert not hits, (unit, hits[:3])
    if argv[0] == "bounds":
        assert any(re.search(r"N/m\b", s) for s in strings)
        assert cli_main(["bounds", "--json"]) == 0  # the bench: rotary
        assert re.search(r"N m/rad", capsys.readouterr().out)


def test_validate_json_of_a_linear_axis_converts_every_string(monkeypatch, capsys):
    """``validate --json`` writes the verdict rows through the same conversion (a stand-in result, no runs)."""
    import json

    from stabkit.validation.verdict import Verdict

    class Result:
        all_agree = True
        verdicts = [Verdict("K_max (B = 0.6 N m s/rad)", 1.0, 1.0, "0.5 %", True, unit="N m/rad",
                            detail="released from 0.05 rad at 3 N m")]

        def as_dict(self):
            return {"verdicts": [v.as_dict() for v in self.verdicts]}

    monkeypatch.setattr("stabkit.validation.run.validate", lambda spec, progress=False: Result())
    from pathlib import Path

    spec = str(Path(__file__).resolve().parents[1] / "analyses" / "linear_filtered.toml")
    from stabkit.cli.main import main as cli_main

    assert cli_main(["validate", spec, "--json"]) == 0
    row = json.loads(capsys.readouterr().out)["verdicts"][0]
    assert (row["name"], row["unit"], row["detail"]) == ("K_max (B = 0.6 N s/m)", "N/m", "released from 0.05 m at 3 N")


def test_linear_json_keeps_names_and_paths(tmp_path, capsys):
    """Only human text is converted: a spec under a folder ``rad`` and a scenario named ``angle-step`` keep
    their names in ``--json`` (they are what the user types back), while the units in the texts convert."""
    import json
    from pathlib import Path

    from stabkit.cli.main import main as cli_main

    text = (Path(__file__).resolve().parents[1] / "analyses" / "linear_filtered.toml").read_text()
    assert "[scenarios.released-unfiltered]" in text
    folder = tmp_path / "rad"
    folder.mkdir()
    spec = folder / "torque_axis.toml"
    spec.write_text(text.replace("[scenarios.released-unfiltered]", "[scenarios.angle-step]"))
    assert cli_main(["simulate", str(spec), "--scenario", "angle-step", "--duration", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "angle-step"
    from stabkit.cli.common import dump_json
    from stabkit.models.units import Units

    doc = json.loads(dump_json({"spec": str(spec), "verdicts": [{"name": "K = 3 N m/rad at 0.1 rad",
                                                                 "status": "agree"}]}, units=Units("linear")))
    assert doc["spec"] == str(spec) and doc["verdicts"][0]["name"] == "K = 3 N/m at 0.1 m"
