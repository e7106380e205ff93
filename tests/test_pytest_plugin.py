"""The pytest plugin ``stabkit.testing``, run the way a device team would run it.

Each check runs pytest in a subprocess (pytester) on a small project: a
``device_tests/`` folder with its test file and a ``specs/`` folder next to it,
so that relative spec paths are resolved from the test file, not the rootdir.

* real validations: the desktop device of ``analyses/`` agrees; the 1 kHz pedal
  of ``tests/data/pedal1k_coarse_disagrees.toml`` honestly disagrees (its
  energy observer falls below eq. 11's floor with a coarse encoder, see the
  file), and the failure text shows that verdict's name and numbers;
* with ``stabkit.validation.run.validate`` stubbed by a conftest (hand-made
  verdicts, no simulation): the plugin found through its ``pytest11`` entry
  point alone, the failure text, the cache, ``assert_validates``, bad specs as
  one-line failures and ``stabkit_bounds``.
"""
from __future__ import annotations

import importlib.metadata
import json
import os
import re
import shutil
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"


def _declared_entry_points() -> dict[str, str]:
    with open(REPO / "pyproject.toml", "rb") as f:
        return tomllib.load(f)["project"].get("entry-points", {}).get("pytest11", {})


def _with_entry_point(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    """Make pytest see the pyproject's pytest11 entry point without reinstalling stabkit.

    importlib.metadata finds any ``*.dist-info`` folder on sys.path, so a probe
    distribution declaring the same entry points stands in for the installed
    metadata (the shared editable install is not touched).
    """
    site = pytester.path / "site"
    info = site / "stabkit_plugin_probe-0.dist-info"
    info.mkdir(parents=True)
    info.joinpath("METADATA").write_text("Metadata-Version: 2.1\nName: stabkit-plugin-probe\nVersion: 0\n")
    lines = [f"{name} = {value}" for name, value in _declared_entry_points().items()]
    info.joinpath("entry_points.txt").write_text("[pytest11]\n" + "\n".join(lines) + "\n")
    path = [str(site), str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(path))
    monkeypatch.delenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD", raising=False)


def _section(output: str, test_name: str) -> str:
    """The failure report of one test (from its ``____ name ____`` line to the next section)."""
    m = re.search(rf"^_+ {test_name} _+$\n(.*?)(?=^_{{3,}} |^=+ )", output, re.S | re.M)
    assert m, f"no failure section for {test_name} in:\n{output}"
    return m.group(1)


def _number_after(label: str, text: str) -> float:
    m = re.search(rf"{label}:\s*([-+0-9.eE]+|nan)", text)
    assert m, f"no '{label}:' in:\n{text}"
    return float(m.group(1))


# ----------------------------------------------------------------------------- real validations
REAL_TESTS = """
import json, pathlib

FIRST = []

def test_desktop_agrees(stabkit_validate):
    run = stabkit_validate("specs/desktop1khz.toml")
    FIRST.append(run)
    assert run.all_agree, run.summary()

def test_desktop_is_cached(stabkit_validate):
    assert stabkit_validate("specs/desktop1khz.toml") is FIRST[0]

def test_pedal_is_stable(stabkit_validate):
    run = stabkit_validate("specs/pedal.toml")
    # what the validation itself found, for the outer test to compare with the failure text
    pathlib.Path("disagreements.json").write_text(
        json.dumps({"n": sum(v.status != "not_applicable" for v in run.verdicts), "bad": [v.as_dict() for v in run.disagreements]}))
    assert run.all_agree, run.summary()
"""


def test_real_specs_pass_and_fail_with_the_disagreeing_verdict_shown(pytester, monkeypatch):
    specs = pytester.path / "device_tests" / "specs"
    specs.mkdir(parents=True)
    shutil.copy(REPO / "analyses" / "desktop1khz.toml", specs / "desktop1khz.toml")
    shutil.copy(DATA / "pedal1k_coarse_disagrees.toml", specs / "pedal.toml")
    (pytester.path / "device_tests" / "test_device.py").write_text(REAL_TESTS)
    # -p next to the (probe) entry point: the plugin must be registered once, not twice
    _with_entry_point(pytester, monkeypatch)
    result = pytester.runpytest_subprocess("-p", "stabkit.testing", "-p", "no:cacheprovider", "device_tests")
    out = result.stdout.str()
    result.assert_outcomes(passed=2, failed=1)
    assert "test_pedal_is_stable FAILED" in out or "FAILED device_tests/test_device.py::test_pedal_is_stable" in out

    found = json.loads((pytester.path / "disagreements.json").read_text())
    assert found["bad"], "the pedal spec no longer disagrees: pick another failing device for this test"
    text = _section(out, "test_pedal_is_stable")
    assert f"{len(found['bad'])} of {found['n']} verdicts disagree" in text
    for v in found["bad"]:
        # the name and tolerance verbatim (pytest prefixes each line with "E   ")
        assert v["name"] in text
        block = text[text.index(v["name"]):]
        assert f"tolerance: {v['tolerance']}" in block
        if isinstance(v["predicted"], float):
            assert _number_after("predicted", block) == pytest.approx(v["predicted"], rel=1e-5)
        if v["measured"] is None:  # nan or inf in the JSON form
            assert re.search(r"measured:\s*(nan|inf|-inf)", block)
        elif isinstance(v["measured"], float):
            assert _number_after("measured", block) == pytest.approx(v["measured"], rel=1e-5)
    assert "validating" not in out  # no progress bar in the captured stderr


# ----------------------------------------------------------------------------- stubbed validation
STUB_CONFTEST = """
import stabkit.validation.run as validation_run
from stabkit.validation.verdict import Verdict

CALLS = []

def fake_validate(spec, progress=False, runs=None):
    CALLS.append((spec.name, progress))
    verdicts = (
        Verdict("stability limit K_max of the knob", 333.8, 250.0, "0.5 % relative", False, "N m/rad",
                "bisection on simulated releases"),
        Verdict("passive below passive_K_max", "passive", "passive", "min work >= 0", True),
        Verdict("scenario 'knob' runs to the end", "bounded", "diverged at t = 0.25 s", "no divergence", False),
    )
    if spec.name == "good":
        verdicts = verdicts[1:2]
    return validation_run.ValidationRun(spec, verdicts, {})

validation_run.validate = fake_validate
"""

STUB_TESTS = """
import pathlib
import pytest
import stabkit.testing
from conftest import CALLS

def test_disagreeing(stabkit_validate):
    run = stabkit_validate("specs/knob.toml")
    assert run.all_agree, run.summary()

def test_cache_progress_and_rerun(stabkit_validate):
    good = stabkit_validate("specs/good.toml")
    assert good.all_agree and good.disagreements == ()
    assert stabkit_validate(pathlib.Path(__file__).parent / "specs" / "good.toml") is good
    assert CALLS.count(("good", False)) == 1 and all(p is False for _, p in CALLS)
    assert stabkit_validate("specs/good.toml", cache=False) is not good
    assert CALLS.count(("good", False)) == 2

def test_assert_validates():
    assert stabkit.testing.assert_validates("specs/good.toml").all_agree
    with pytest.raises(AssertionError) as info:
        stabkit.testing.assert_validates("specs/knob.toml")
    assert "stability limit K_max of the knob" in str(info.value)
    assert "passive below" not in str(info.value)

def test_missing_spec(stabkit_validate):
    stabkit_validate("specs/missing.toml")

def test_broken_spec(stabkit_validate):
    stabkit_validate("specs/broken.toml")

def test_bounds(stabkit_bounds):
    bounds = stabkit_bounds("specs/good.toml")
    pathlib.Path(__file__).with_name("bounds.txt").write_text(f"{bounds.k_lim!r} {bounds.passive_K_max!r}")
"""


def test_entry_point_fixtures_messages_cache_and_one_line_errors(pytester, monkeypatch):
    tests = pytester.path / "device_tests"
    (tests / "specs").mkdir(parents=True)
    knob = "[device]\nJ = 2.0e-5\nb = 1.0e-3\nT = 2.5e-4\n"
    (tests / "specs" / "knob.toml").write_text(knob)
    # d = 1: passive for K < 2b/(3T) (Colgate & Schenkel 1997: b > KT/2 + dKT), k_lim = 2b/T
    (tests / "specs" / "good.toml").write_text("[device]\nJ = 0.1\nb = 0.5\nT = 1.0e-3\ndelay = 1\n")
    (tests / "specs" / "broken.toml").write_text("[device]\nJ = = 1\n")
    (tests / "conftest.py").write_text(STUB_CONFTEST)
    (tests / "test_device.py").write_text(STUB_TESTS)
    _with_entry_point(pytester, monkeypatch)
    # no -p stabkit.testing and no pytest_plugins: only the entry point can load the plugin
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "device_tests")
    out = result.stdout.str()
    assert "fixture 'stabkit_validate' not found" not in out, out
    result.assert_outcomes(passed=3, failed=3)
    assert "plugin stabkit.testing" in out  # the report header

    text = _section(out, "test_disagreeing")
    assert "2 of 3 verdicts disagree" in text
    assert "stability limit K_max of the knob" in text and "scenario 'knob' runs to the end" in text
    assert "passive below passive_K_max" not in text  # agreeing verdicts are not listed
    block = text[text.index("stability limit K_max of the knob"):]
    assert _number_after("predicted", block) == 333.8 and _number_after("measured", block) == 250.0
    assert "N m/rad" in block and "tolerance: 0.5 % relative" in block
    assert re.search(r"\(-25\.1 % off\)", block)  # (250 - 333.8) / 333.8
    assert "diverged at t = 0.25 s" in text

    missing = str(tests / "specs" / "missing.toml")
    for name, message in (("test_missing_spec", f"{missing}: file not found"),
                          ("test_broken_spec", "broken.toml: TOML syntax error")):
        lines = [ln for ln in _section(out, name).splitlines() if ln.strip()]
        assert len(lines) == 1 and message in lines[0], lines

    k_lim, passive = map(float, (tests / "bounds.txt").read_text().split())
    assert k_lim == pytest.approx(2 * 0.5 / 1e-3) and passive == pytest.approx(2 * 0.5 / (3 * 1e-3), rel=1e-6)


def test_installed_metadata_declares_the_plugin():
    declared = _declared_entry_points()
    assert declared == {"stabkit.testing": "stabkit.testing"}
    try:
        dist = importlib.metadata.distribution("stabkit")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("stabkit is not installed (only on PYTHONPATH): no installed metadata to check")
    installed = {ep.name: ep.value for ep in dist.entry_points if ep.group == "pytest11"}
    if not installed:
        pytest.skip("the installed stabkit metadata predates the pytest11 entry point; "
                    "reinstall (pip install -e . --no-deps) to check it")
    assert installed == declared
    assert any(ep.value == "stabkit.testing" for ep in importlib.metadata.entry_points(group="pytest11"))
