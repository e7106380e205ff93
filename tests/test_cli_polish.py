"""The CLI's smaller points: option hints, progress only on a terminal, n/a verdicts, no "nan",
one scenario rule for simulate and sweep, announced defaults."""
from __future__ import annotations

import re
import types

import pytest

from stabkit.cli.main import main
from stabkit.validation.verdict import Verdict, not_applicable

from devices import SMALL_DEVICE_TOML

MOTOR_SPEC = SMALL_DEVICE_TOML + "[motor]\ntau_max = 0.5\n[encoder]\ncounts_per_rev = 4000\n"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# ----------------------------------------------------------------------------- option hints, help
def test_mistyped_option_gets_the_flag_in_the_other_case(capsys):
    code, out, err = run(capsys, "bounds", "--k", "85")
    assert code == 2 and out == ""
    assert "unrecognized arguments: --k" in err
    assert "did you mean --K?" in err
    assert len(err.strip().splitlines()) == 1


def test_mistyped_option_gets_a_close_match(capsys):
    code, _, err = run(capsys, "sweep", "--scenario", "virtual-wall", "--param", "K=1:2:2", "--htlm", "x.html")
    assert code == 2
    assert "did you mean --html?" in err


def test_b_and_B_help_say_physical_and_virtual(capsys):
    with pytest.raises(SystemExit):
        main(["bounds", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    b_help = re.search(r"--b b (.*?) --T", text).group(1)
    B_help = re.search(r"--B B (.*?) --tf", text).group(1)
    assert "physical" in b_help.lower() and "virtual" not in b_help.lower().replace("not the wall", "")
    assert "virtual" in B_help.lower()
    # argparse's default metavar of --b is "B", the name of the other flag
    assert "--b B" not in text


# ----------------------------------------------------------------------------- progress only on a terminal
@pytest.fixture
def fake_validate(monkeypatch):
    """stabkit.validation.run.validate replaced: records its progress argument, returns two verdicts."""
    import stabkit.validation.run as vr
    from stabkit.spec import load_default

    calls = []

    def validate(spec, progress=False, runs=None):
        calls.append(progress)
        verdicts = (Verdict("stability limit K_max", 25.0, 25.1, "1 % relative", True, "N m/rad"),
                    not_applicable("quantization limit cycle", "no Coulomb friction in the spec"))
        return vr.ValidationRun(load_default(), verdicts, {})

    monkeypatch.setattr(vr, "validate", validate)
    return calls


def test_validate_draws_no_progress_bar_into_a_redirected_stderr(capsys, fake_validate):
    code, _, _ = run(capsys, "validate")
    assert code == 0
    assert fake_validate == [False]  # capsys's stderr is not a terminal


def test_validate_progress_flag_forces_the_bar(capsys, fake_validate, monkeypatch):
    run(capsys, "validate", "--progress")
    assert fake_validate == [True]
    monkeypatch.setattr("sys.stderr.isatty", lambda: True, raising=False)
    run(capsys, "validate")
    run(capsys, "validate", "--quiet")
    assert fake_validate == [True, True, False]


def test_progress_and_quiet_exclude_each_other(capsys):
    code, _, err = run(capsys, "validate", "--progress", "--quiet")
    assert code == 2 and "not allowed with" in err


def test_report_draws_no_progress_bar_into_a_redirected_stderr(capsys, monkeypatch, tmp_path):
    import stabkit.report as rep
    import stabkit.validation.study as st

    def run_study(spec, progress=None, validation_progress=False):
        for msg in ("analytic bounds", "Nyquist regions", "validation"):
            progress(msg)
        return types.SimpleNamespace(verdicts=[])

    def write_report(study, target, command=""):
        from stabkit.output import write_output

        write_output(target, "<html></html>")
        return tmp_path / "r.html"

    monkeypatch.setattr(st, "run_study", run_study)
    monkeypatch.setattr(rep, "write_report", write_report)
    out = str(tmp_path / "r.html")
    _, _, err = run(capsys, "report", "-o", out)
    assert "Nyquist regions" not in err and "\r" not in err  # no tqdm bar
    assert "wrote" in err
    _, _, err = run(capsys, "report", "-o", out, "--progress")
    assert "Nyquist regions" in err or "report" in err.split("wrote")[0]


# ----------------------------------------------------------------------------- n/a verdicts
def test_validate_prints_not_applicable_as_na_with_the_reason(capsys, fake_validate):
    code, out, _ = run(capsys, "validate")
    assert code == 0
    lines = out.splitlines()
    na = [ln for ln in lines if "quantization limit cycle" in ln]
    assert na and na[0].startswith("n/a ")
    assert not any(ln.startswith("ok ") and "quantization" in ln for ln in lines)
    assert "no Coulomb friction in the spec" in out
    assert lines[-1] == "1 of 1 predictions confirmed, 1 not applicable"


# ----------------------------------------------------------------------------- nothing printed as nan / n/a
def test_bounds_without_a_wall_does_not_print_K_na(capsys):
    code, out, _ = run(capsys, "bounds")
    assert code == 0
    assert "K = n/a" not in out and "nan" not in out
    assert "--K" in out.splitlines()[1]  # the wall line says how to give one


def test_simulate_motor_alone_omits_the_brake_share_and_never_prints_nan(capsys):
    # the bench's motor-only scenario: the brake does not take part
    code, out, err = run(capsys, "simulate", "--scenario", "motor-only-wall", "--duration", "0.1")
    assert code == 0, err
    assert "nan" not in out
    line = next(ln for ln in out.splitlines() if ln.startswith("stiffness"))
    assert "brake" not in line or "does not use the brake" in line


# ----------------------------------------------------------------------------- one scenario rule
@pytest.fixture
def motor_spec(tmp_path):
    f = tmp_path / "knob.toml"
    f.write_text(MOTOR_SPEC)
    return f


def test_simulate_accepts_the_builtin_virtual_wall_and_says_so(capsys, motor_spec):
    code, out, err = run(capsys, "simulate", str(motor_spec), "--scenario", "virtual-wall", "--duration", "0.05")
    assert code == 0, err
    assert "note: the spec has no [scenarios.virtual-wall]" in err and "built-in" in err
    # the wall is half the passive limit 2b/T of this device (b = 4e-3, T = 5e-4, d = 0): 8 N m/rad
    assert "K = 8 N m/rad" in err
    assert out.startswith("scenario virtual-wall")


def test_sweep_says_the_same_about_the_builtin(capsys, motor_spec):
    code, out, err = run(capsys, "sweep", str(motor_spec), "--scenario", "virtual-wall", "--param", "K=1:5:2",
                         "--duration", "0.02", "--workers", "1")
    assert code == 0, err
    assert "note: the spec has no [scenarios.virtual-wall]" in err


def test_unknown_scenario_lists_the_builtin(capsys, motor_spec):
    code, _, err = run(capsys, "simulate", str(motor_spec), "--scenario", "nope")
    assert code == 2
    assert "unknown scenario 'nope'" in err and "virtual-wall (built-in)" in err


def test_both_help_texts_state_the_rule(capsys):
    for cmd in ("simulate", "sweep"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "built-in" in text and "virtual-wall" in text


# ----------------------------------------------------------------------------- announced defaults
HAND = MOTOR_SPEC + """
[operators.hand]
type = "impedance"
stiffness = 20.0
damping = 0.1
mass = 1e-5
[environments.wall]
type = "unilateral-wall"
K = 5.0
theta_w = 0.2
[controllers.m]
type = "motor-only"
[scenarios.push]
operator = "hand"
environment = "wall"
controller = "m"
duration = 0.05
"""


def test_simulate_announces_the_default_push_trajectory(capsys, tmp_path):
    from stabkit.models.operator import PushRelease

    f = tmp_path / "hand.toml"
    f.write_text(HAND)
    code, _, err = run(capsys, "simulate", str(f), "--scenario", "push")
    assert code == 0, err
    notes = [ln for ln in err.splitlines() if ln.startswith("note:")]
    traj = [ln for ln in notes if "[operators.hand] trajectory not given: using push-release" in ln]
    assert len(traj) == 1
    # the values the note names are the model's defaults, the ones the run used
    d = PushRelease()
    assert f"theta_end = {d.theta_end}" in traj[0] and f"t_in = {d.t_in}" in traj[0]
    # the hand's own fields were all given: no note about them
    assert not any("stiffness not given" in ln or "mass not given" in ln for ln in notes)


def test_simulate_announces_a_missing_hand_stiffness(capsys, tmp_path):
    f = tmp_path / "hand.toml"
    f.write_text(HAND.replace("stiffness = 20.0\n", ""))
    code, _, err = run(capsys, "simulate", str(f), "--scenario", "push")
    assert code == 0, err
    assert "note: [operators.hand] stiffness not given: using 0 N m/rad" in err
