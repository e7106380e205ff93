"""``stabkit simulate`` without ``--csv`` keeps summaries only for long runs (bounded memory)."""
from __future__ import annotations

import json

import stabkit.cli.simulate_cmd as simulate_cmd
from stabkit.cli.main import main


def _run(capsys, *argv):
    code = main(["simulate", "--scenario", "stiffness-bounding", "--json", *argv])
    out = capsys.readouterr().out
    assert code == 0
    return json.loads(out)


def test_a_long_run_keeps_summaries_only_and_they_equal_the_full_run(capsys, monkeypatch, tmp_path):
    full = _run(capsys)
    assert full["series"] is None and full["total_stiffness"] is not None
    monkeypatch.setattr(simulate_cmd, "SUMMARY_ONLY_SAMPLES", 1000)  # the bench scenario: 6001 samples
    short = _run(capsys)
    assert "not kept" in short["series"] and "--csv" in short["series"]
    assert short["contact_oscillation_ptp"] is None and short["sustained_oscillation"] is None
    assert short["total_stiffness"] is None and short["motor_stiffness"] is None
    # the summaries the kernels compute on the fly do not depend on recording the series
    for key in ("diverged", "passive", "min_operator_work", "min_motor_energy", "max_penetration", "final_ledger"):
        assert short[key] == full[key], key
    # asking for the series records it whatever the length
    with_csv = _run(capsys, "--csv", str(tmp_path / "s.csv"))
    assert with_csv["series"] is None and with_csv["total_stiffness"] == full["total_stiffness"]
