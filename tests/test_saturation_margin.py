"""'The motor saturates below the friction threshold, no cycle' is judged only where harmonic balance decides it.

analyses/throttle5k_untuned.toml: the friction-only threshold needs 21.7 N of command against a 20 N
motor, within the describing function's 15 % accuracy, and the simulator finds a sustained 0.36 mm
cycle at the saturation knee: the row is not applicable, with the numbers. With an 18 N motor (the
threshold 21 % above it) the prediction is decisive, judged, and the release sticks as predicted.
"""
from pathlib import Path

from stabkit.spec import parse_spec
from stabkit.validation.cycle_measure import saturation_margin_reason
from stabkit.validation.run import validate

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "analyses" / "throttle5k_untuned.toml").read_text()
ROW = "the motor alone is unstable on"


def _row(text):
    run = validate(parse_spec(text))
    return next(v for v in run.verdicts if v.name.startswith(ROW) and "no cycle" in v.name)


def test_undecided_margin_is_not_applicable_with_numbers():
    v = _row(TEXT)
    assert v.status == "not_applicable" and "21.7" in v.reason and "tau_max = 20" in v.reason


def test_decisive_margin_is_judged_and_agrees():
    assert "tau_max = 20.0" in TEXT
    v = _row(TEXT.replace("tau_max = 20.0", "tau_max = 18.0"))
    assert v.status == "agree", v


def test_margin_rule():
    assert saturation_margin_reason(21.7, 20.0) is not None
    assert saturation_margin_reason(21.7, 18.0) is None
