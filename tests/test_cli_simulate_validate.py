"""`stabkit simulate` and `stabkit validate`: the CLI contract (README, "Simulation" and "Validation")."""
from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

from stabkit.cli.main import main

from devices import ANALYSES, BENCH, BENCH_SPEC


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_simulate_stiffness_bounding_json(capsys):
    code, out, err = run(capsys, "simulate", "--scenario", "stiffness-bounding", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("stable", "passive", "min_observer", "min_motor_energy", "max_penetration", "events",
                "motor_stiffness", "brake_stiffness", "total_stiffness"):
        assert key in d
    # the JSON names are SimResult's: the same scenario simulated through the library
    from stabkit.validation.run import run_scenario

    res = run_scenario(BENCH_SPEC, BENCH_SPEC.scenarios["stiffness-bounding"])
    assert d["min_observer"] == pytest.approx(float(res.min_observer), abs=1e-12)
    assert d["min_motor_energy"] == pytest.approx(float(res.min_motor_energy), abs=1e-12)
    env = BENCH_SPEC.environments["wall-85"]
    # The spec's wall stiffness and the bench's k_lim = 2b/T (paper sec. 5.2): 85 = 25 + 60.
    assert d["total_stiffness"] == pytest.approx(env.K, rel=0.02)
    assert d["motor_stiffness"] <= BENCH_SPEC.device.k_lim * (1 + 1e-9)
    assert d["brake_stiffness"] == pytest.approx(env.K - BENCH_SPEC.device.k_lim, rel=0.05)
    assert d["stable"] and d["passive"]
    names = [e["name"] for e in d["events"]]
    assert names.index("contact") < names.index("motor_saturated")
    # the penetration is where hand and wall torques balance: k_h (theta_d - theta) = K (theta - theta_w)
    op = BENCH_SPEC.operators["hand-push-wall"]
    k_h, th_d = op.k_h, op.trajectory.theta_end
    x = (k_h * (th_d - env.theta_w)) / (k_h + env.K)
    assert d["max_penetration"] == pytest.approx(x, abs=2 * BENCH_SPEC.encoder.resolution)


def test_simulate_motor_only_wall_is_not_stable(capsys):
    code, out, _ = run(capsys, "simulate", "--scenario", "motor-only-wall", "--json")
    d = json.loads(out)
    assert code == 0 and d["stable"] is False and d["sustained_oscillation"] is True
    assert d["contact_oscillation_ptp"] > 2 * BENCH_SPEC.encoder.resolution


def test_simulate_csv_and_text(capsys, tmp_path):
    f = tmp_path / "series.csv"
    code, out, err = run(capsys, "simulate", "--scenario", "virtual-wall", "--duration", "0.05", "--csv", str(f))
    assert code == 0, err
    assert "stable: True" in out and "passive" in out
    rows = list(csv.reader(f.open()))
    assert rows[0][:3] == ["t", "theta", "omega"]
    assert len(rows) == 1 + round(0.05 / BENCH_SPEC.device.T) + 1
    t = np.array([float(r[0]) for r in rows[1:]])
    assert np.allclose(np.diff(t), BENCH_SPEC.device.T)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--scenario", "nope"], "unknown scenario 'nope' (expected one of: energy-bounding, motor-only-wall"),
        (["simulate", "--scenario", "virtual-wall", "--duration", "-1"], "--duration: must be > 0"),
        (["simulate", "--scenario", "virtual-wall", "--duration", "19000", "--csv", os.devnull],
         "--duration: 19000 s at T = 0.0002 s"),
        (["simulate"], "the following arguments are required: --scenario"),
        (["simulate", str(ANALYSES / "desktop1khz.toml"), "--scenario", "energy-bounding"],
         "expected one of: virtual-wall"),
    ],
)
def test_simulate_bad_input(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert needle in err and err.count("\n") == 1


def test_simulate_csv_unwritable_leaves_nothing(capsys, tmp_path):
    # A parent that is a file cannot be written even as root (chmod would not stop root).
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    code, out, err = run(capsys, "simulate", "--scenario", "virtual-wall", "--duration", "0.01",
                         "--csv", str(blocker / "x.csv"))
    assert code == 2 and err.count("\n") == 1 and "is not a folder" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not-a-folder"]
    assert blocker.read_text() == "x"


def test_bad_scenario_tables_name_table_and_field(tmp_path):
    base = (ANALYSES / "desktop1khz.toml").read_text()
    cases = [
        ("[environments.spring-damper]", "[environments.spring-damper]\nfoo = 1", "[environments.spring-damper]: unknown field 'foo'"),
        ('type = "motor-only"', 'type = "magic"', "[controllers.motor-only]: type: unknown type 'magic' (expected one of: motor-only"),
        ('controller = "motor-only"', 'controller = "pid"', "[scenarios.virtual-wall]: controller: unknown controller 'pid' (expected one of: motor-only)"),
        ('type = "none"', 'type = "impedance"\nstiffness = -3', "[operators.released]: stiffness: must be >= 0"),
        ("duration = 2.0", "duration = 0", "duration: must be > 0"),
    ]
    from stabkit.errors import SpecError
    from stabkit.spec import parse_spec

    for old, new, needle in cases:
        assert old in base
        with pytest.raises(SpecError) as info:
            parse_spec(base.replace(old, new, 1), source="d.toml")
        assert needle in str(info.value), str(info.value)


@pytest.mark.parametrize("spec", [pytest.param(None, marks=pytest.mark.slow), ANALYSES / "desktop1khz.toml"])
def test_validate_all_verdicts_agree(capsys, spec):
    argv = ["validate", "--json", "--quiet"] + ([str(spec)] if spec else [])
    code, out, err = run(capsys, *argv)
    d = json.loads(out)
    bad = [v for v in d["verdicts"] if not v["agree"]]
    assert code == 0 and d["all_agree"] and not bad, bad
    for v in d["verdicts"]:
        assert {"name", "predicted", "measured", "tolerance", "agree"} <= v.keys()
    names = " ".join(v["name"] for v in d["verdicts"])
    assert "stability limit" in names and "passive below" in names
    if spec is None:
        assert "Fig. 8" in names and "Fig. 9" in names


@pytest.mark.slow
def test_validate_device_only_spec_and_a_failing_prediction(capsys, small_device_file, monkeypatch):
    f = small_device_file
    import stabkit.validation.linear_checks as lc

    real = lc.plant_stability_boundary

    class Wrong:  # a prediction 2 % off must be caught by the 0.5 % verdict
        def __init__(self, r):
            self.K_max = 1.02 * r.K_max
            self.stabilizable = r.stabilizable

    monkeypatch.setattr(lc, "plant_stability_boundary", lambda *a, **k: Wrong(real(*a, **k)))
    code, out, err = run(capsys, "validate", str(f), "--json", "--quiet")
    d = json.loads(out)
    assert code == 1 and not d["all_agree"]
    names = {v["name"]: v["agree"] for v in d["verdicts"]}
    assert any(n.startswith("stability limit") and not ok for n, ok in names.items())
    assert any(n.startswith("passive below") and ok for n, ok in names.items())


def test_validate_undamped_device(capsys, tmp_path):
    """b = 0: with B <= 0 no K is stable (python-control poles say so too); the verdict must
    then see every scanned run grow, and B > 0 still has a finite, simulated limit."""
    import control

    J, T = BENCH.J, BENCH.T
    G = control.c2d(control.tf([1.0], [J, 0.0, 0.0]), T, "zoh")
    for K in (0.5, 5.0, 50.0):
        assert np.max(np.abs(control.poles(control.feedback(G, K)))) > 1.0
    f = tmp_path / "b0.toml"
    f.write_text(f"[device]\nJ = {J}\nb = 0\nT = {T}\n")
    code, out, err = run(capsys, "validate", str(f), "--json", "--quiet")
    d = json.loads(out)
    stab = [v for v in d["verdicts"] if v["name"].startswith("stability limit")]
    assert len({v["name"] for v in stab}) == 4  # four distinct B / delay cases
    assert code == 0 and all(v["agree"] for v in d["verdicts"]), [v for v in d["verdicts"] if not v["agree"]]
    assert any(v["predicted"] == "no K > 0 is stable" for v in stab)
