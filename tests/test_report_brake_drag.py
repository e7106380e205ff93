"""The report analyses the damping the device has: b plus the brake's always-on drag.

``analyses/undamped_brake_drag.toml`` has b = 0 and a 4 N s/m brake drag: the
report used to refuse it ("b: must be > 0", from the Nyquist regions of the
bare mechanism). Its passive limit must be Colgate & Schenkel's with the drag,
2(b + drag)/((2d+1)T) at d = 2 without the fractional part (checked against
that closed form on a copy without t_f).
"""
import dataclasses
from pathlib import Path

import pytest

from stabkit.analysis.passivity import passive_K_max
from stabkit.spec import load_spec
from stabkit.validation.study import damped_device, run_study

SPEC = Path(__file__).resolve().parents[1] / "analyses" / "undamped_brake_drag.toml"

pytestmark = pytest.mark.slow


def test_damped_device_is_the_closed_form_device():
    spec = load_spec(SPEC)
    dev = dataclasses.replace(damped_device(spec), fractional_delay=0.0)
    assert dev.b == spec.device.b + spec.brake.viscous == 4.0
    assert passive_K_max(dev.b, 0.0, dev.T, dev.delay) == pytest.approx(2 * 4.0 / (5 * dev.T), rel=1e-9)


def test_report_study_of_an_undamped_mechanism_with_brake_drag():
    spec = load_spec(SPEC)
    study = run_study(spec)
    assert study.bounds.b == 4.0 and study.bounds.passive_K_max > 0
