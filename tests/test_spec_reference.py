"""docs/spec.md: every field of every table, and it cannot drift from the loader."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from stabkit.errors import SpecError
from stabkit.spec import parse_spec
from stabkit.cli.spec_reference import reference_text

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "spec.md"
DEVICE = "[device]\nJ = 1e-4\nb = 2e-3\nT = 1e-3\n"


def _sections(text: str) -> dict[str, list[list[str]]]:
    """Heading -> table rows (cells) of docs/spec.md."""
    out: dict[str, list[list[str]]] = {}
    head = None
    for line in text.splitlines():
        if line.startswith("#"):
            head = line.lstrip("#").strip()
            out[head] = []
        elif line.startswith("| `") and head is not None:
            out[head].append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
    return out


def _documented(title_part: str) -> dict[str, list[str]]:
    secs = _sections(DOC.read_text("utf-8"))
    hits = [rows for head, rows in secs.items() if title_part in head]
    assert len(hits) == 1, (title_part, [h for h in secs if title_part in h])
    return {r[0].strip("`"): r for r in hits[0]}


def _expected_fields(toml: str) -> set[str]:
    """The fields the loader lists when it refuses an unknown one (what a user is told)."""
    with pytest.raises(SpecError) as exc:
        parse_spec(toml, source="x.toml")
    m = re.search(r"expected one of: (.*?)\)", str(exc.value))
    assert m, str(exc.value)
    return {f.strip() for f in m.group(1).split(",")} - {"type", "(none)"}


def test_committed_reference_is_the_generated_one():
    assert DOC.read_text("utf-8") == reference_text(), "run: python -m stabkit.cli.spec_reference > docs/spec.md"


def test_generator_runs_as_a_module():
    out = subprocess.run([sys.executable, "-m", "stabkit.cli.spec_reference"], capture_output=True, text=True, check=True)
    assert out.stdout == DOC.read_text("utf-8")


@pytest.mark.parametrize("section, heading", [("device", "`[device]`"), ("motor", "`[motor]`"),
                                              ("brake", "`[brake]`"), ("encoder", "`[encoder]`")])
def test_hardware_fields_are_the_ones_the_loader_accepts(section, heading):
    body = "" if section == "device" else DEVICE
    toml = body + f"[{section}]\nzz_unknown = 1\n" + ("J = 1\nb = 0\nT = 1e-3\n" if section == "device" else "")
    assert set(_documented(heading)) == _expected_fields(toml)


ENV_TYPES = ["spring-damper", "unilateral-wall", "high-stiffness-wall", "active-spring", "lti"]
CTL_TYPES = ["motor-only", "brake-only", "brake-damping", "power-sharing", "energy-bounding", "stiffness-bounding",
             "energy-stiffness-bounding", "passivity-controller", "kim-ryu"]


@pytest.mark.parametrize("kind", ENV_TYPES)
def test_environment_fields(kind):
    toml = DEVICE + f'[environments.e]\ntype = "{kind}"\nzz_unknown = 1\n'
    assert set(_documented(f'`[environments.NAME]` with `type = "{kind}"`')) == _expected_fields(toml)


@pytest.mark.parametrize("kind", CTL_TYPES)
def test_controller_fields(kind):
    toml = DEVICE + f'[controllers.c]\ntype = "{kind}"\nzz_unknown = 1\n'
    heading = f'`[controllers.NAME]` with `type = "{kind}"`'
    expected = _expected_fields(toml)
    if expected:
        assert set(_documented(heading)) == expected
    else:  # a controller without parameters still has its section, saying so
        text = DOC.read_text("utf-8")
        assert re.search(re.escape(heading) + r"\n\nNo parameters\.", text), kind


@pytest.mark.parametrize("kind", ["none", "torque", "impedance"])
def test_operator_fields(kind):
    toml = DEVICE + f'[operators.o]\ntype = "{kind}"\nzz_unknown = 1\n'
    doc = set(_documented(f'`[operators.NAME]` with `type = "{kind}"`'))
    if kind == "impedance":  # the loader lists the default trajectory's fields with the hand's
        doc |= set(_documented('Trajectory `"push-release"`'))
    assert doc == _expected_fields(toml)


@pytest.mark.parametrize("traj", ["sinusoid", "samples"])
def test_trajectory_fields(traj):
    toml = DEVICE + f'[operators.o]\ntype = "impedance"\ntrajectory = "{traj}"\nzz_unknown = 1\n'
    doc = set(_documented(f'Trajectory `"{traj}"`')) | set(_documented('`[operators.NAME]` with `type = "impedance"`'))
    assert doc == _expected_fields(toml) | {"trajectory"}


def test_scenario_and_report_fields():
    toml = DEVICE + "[scenarios.s]\nzz_unknown = 1\n"
    assert set(_documented("`[scenarios.NAME]`")) == _expected_fields(toml)
    toml = DEVICE + '[report]\nsweep = { zz_unknown = 1 }\n'
    assert set(_documented("`[report] sweep")) == _expected_fields(toml)


def test_documented_defaults_are_what_the_models_do():
    """A spec with only the required fields behaves as the documented defaults say."""
    spec = parse_spec(DEVICE + "[motor]\ntau_max = 1.0\n[brake]\ntau_max = 2.0\n"
                      '[operators.o]\ntype = "impedance"\n[environments.w]\ntype = "spring-damper"\nK = 1.0\n'
                      '[environments.a]\ntype = "active-spring"\nk1 = 2.0\n', source="x.toml")
    dev = _documented("`[device]`")
    assert float(dev["delay"][2]) == spec.device.delay and float(dev["coulomb"][2]) == spec.device.coulomb
    assert float(_documented("`[motor]`")["current_lag"][2]) == spec.motor.current_lag
    brake = _documented("`[brake]`")
    assert float(brake["residual"][2]) == spec.brake.residual and float(brake["viscous"][2]) == spec.brake.viscous
    traj = _documented('Trajectory `"push-release"`')
    tr = spec.operators["o"].trajectory
    for f in ("theta_start", "theta_end", "t_start", "t_in", "t_hold", "t_out"):
        assert float(traj[f][2].split()[0]) == getattr(tr, f), f
    assert type(tr).__name__ == "PushRelease"  # the documented default trajectory
    assert float(_documented('type = "spring-damper"')["B"][2]) == spec.environments["w"].B
    assert "10 k1" in _documented('type = "active-spring"')["k2"][2] and spec.environments["a"].k2 == 20.0


def test_every_field_has_a_unit_column_and_a_meaning():
    for head, rows in _sections(DOC.read_text("utf-8")).items():
        for r in rows:
            assert len(r) == 5, (head, r)  # field | unit | default | valid | meaning
            assert r[4], (head, r)


def test_readme_links_the_reference():
    assert "(docs/spec.md)" in (ROOT / "README.md").read_text("utf-8")
