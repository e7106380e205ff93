"""The energy-bounding observer's floor at the torques commanded, and what a coarse encoder does to it.

The floor is n_late samples' cost, one sample costing at most the motor's command times
|omega_hat| T; the command is S tau_h (eq. 10-11) clipped at tau_max, so min(tau_max, max|tau_h|)
bounds it. On analyses/pedal1k_untuned.toml (a 40 N m motor whose reference never passes 8.4 N m)
the tau_max floor (-0.377 J) let an observer at -0.251 J pass; at the reference torque (-0.079 J)
it fails, and the cause is the 2000-count encoder at 1 kHz: omega_hat = 0 in most samples of the
release, P = 0 there, and eq. 11 leaves the motor on. Checked against simulations of the same pedal
with 20000 counts and with a 50 Hz velocity filter, where the floor holds.
"""
from pathlib import Path

import numpy as np
import pytest

from stabkit.spec import load_spec
from stabkit.validation.paper_checks import energy_bounding_verdicts
from stabkit.validation.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "analyses" / "pedal1k_untuned.toml").read_text()


def _floor_row(text: str, tmp_path: Path):
    path = tmp_path / "pedal.toml"
    path.write_text(text)
    spec = load_spec(path)
    eb = run_scenario(spec, spec.scenarios["energy-bounding"])
    d = spec.device
    rows = energy_bounding_verdicts(eb, None, spec.motor.tau_max, d.T, d.delay, d.fractional_delay)
    return eb, next(r for r in rows if r.name.startswith("energy-bounding observer never below"))


def test_coarse_encoder_breaks_the_floor_and_the_row_says_why(tmp_path):
    eb, row = _floor_row(TEXT, tmp_path)
    tau_h = float(np.max(np.abs(eb.series["tau_h"])))
    assert tau_h < 0.25 * 40.0  # the reference stays far below tau_max
    floor = 3 * tau_h * float(np.max(np.abs(eb.series["omega_hat"]))) * 1e-3
    assert float(np.min(eb.series["E"])) < -2 * floor  # from the recorded series, not the row
    assert row.status == "disagree" and row.predicted == pytest.approx(-floor)
    assert "velocity_filter_hz" in row.detail


@pytest.mark.parametrize("edit", [("counts_per_rev = 2000", "counts_per_rev = 20000"),
                                  ('controller = "energy-bounding"\nduration = 1.4',
                                   'controller = "energy-bounding"\nduration = 1.4\nvelocity_filter_hz = 50.0')])
def test_a_finer_encoder_or_a_filter_keeps_the_floor(tmp_path, edit):
    assert edit[0] in TEXT
    eb, row = _floor_row(TEXT.replace(*edit), tmp_path)
    assert row.status == "agree", row
    assert float(np.min(eb.series["E"])) >= row.predicted
