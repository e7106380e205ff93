"""``stabkit.testing.spec_bounds`` and the ``stabkit_bounds`` fixture give what ``stabkit bounds`` prints.

On the paper's bench with the brake's viscous drag (1e-3 N m s/rad) and a 100 us current loop:

* equal, key by key, to ``stabkit bounds SPEC --json`` (the configurations included);
* the drag alone: passive K_max = 2(b + b_v)/T = 35 N m/rad (paper eq. 1 with the drag in b), not
  the mechanism's 25;
* the current loop: stable K_max equal to a bisection on python-control's closed loop of the ZOH
  plant 1/((tau s + 1)(J s^2 + (b + b_v) s)) with unit feedback of K.
"""
from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

import stabkit.testing
from stabkit.analysis.limits import as_json
from stabkit.cli.common import dump_json
from stabkit.cli.main import main
from stabkit.spec import default_spec_text, load_spec

VISCOUS, LAG = 1.0e-3, 1.0e-4


def _bench_text(viscous: float, lag: float) -> str:
    text = default_spec_text()
    out = text.replace("viscous = 0.0       # N m s/rad", f"viscous = {viscous!r}")
    out = out.replace("tau_max = 0.302     # N m (Maxon RE40, paper section 5)",
                      f"tau_max = 0.302\ncurrent_lag = {lag!r}")
    assert out.count(repr(viscous)) and "current_lag" in out and out != text
    return out


@pytest.fixture
def specs(tmp_path: Path) -> dict[str, Path]:
    out = {}
    for name, (v, lag) in {"both": (VISCOUS, LAG), "drag": (VISCOUS, 0.0), "lag": (0.0, LAG)}.items():
        out[name] = tmp_path / f"{name}.toml"
        out[name].write_text(_bench_text(v, lag))
    return out


def _cli_json(capsys, path: Path, *flags: str) -> dict:
    code = main(["bounds", str(path), *flags, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def _control_stable(J: float, b: float, T: float, lag: float, K: float) -> bool:
    plant = control.tf([1.0], [J, b, 0.0]) * control.tf([1.0], [lag, 1.0]) if lag else control.tf([1.0], [J, b, 0.0])
    G = control.c2d(plant, T, "zoh")
    return bool(np.max(np.abs(control.poles(control.feedback(G, K)))) < 1.0)


def _control_K_max(J: float, b: float, T: float, lag: float, hi: float) -> float:
    lo = 1e-6 * hi
    assert _control_stable(J, b, T, lag, lo) and not _control_stable(J, b, T, lag, hi)
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _control_stable(J, b, T, lag, mid) else (lo, mid)
    return 0.5 * (lo + hi)


def test_helper_equals_the_cli_json_with_drag_and_a_current_loop(specs, capsys):
    for flags, kw in (((), {}), (("--K", "85", "--B", "1e-4"), {"K": 85.0, "B": 1e-4})):
        cli = _cli_json(capsys, specs["both"], *flags)
        r = stabkit.testing.spec_bounds(specs["both"], **kw)
        mine = dict(r.as_dict(), configurations=[as_json(c) for c in r.configurations])
        mine = json.loads(dump_json(mine))  # the CLI's JSON writes inf and nan as null
        assert mine.keys() == cli.keys()
        for key in cli:
            assert mine[key] == cli[key], key
    assert cli["brake_viscous"] == VISCOUS and cli["current_lag"] == LAG


def test_the_drag_is_in_b(specs):
    bench = load_spec(specs["drag"])
    r = stabkit.testing.spec_bounds(specs["drag"])
    assert r.passive_K_max == pytest.approx(2 * (bench.device.b + VISCOUS) / bench.device.T, rel=1e-9)  # 35
    assert r.passive_K_max == pytest.approx(35.0, rel=1e-9)


def test_the_current_loop_is_in_stable_K_max(specs):
    dev = load_spec(specs["lag"]).device
    ref = _control_K_max(dev.J, dev.b, dev.T, LAG, hi=40.0)
    r = stabkit.testing.spec_bounds(specs["lag"])
    assert r.stable_K_max == pytest.approx(ref, rel=1e-6)  # 12.5; the lag-free loop is stable to 25
    assert r.stable_K_max < 0.6 * _control_K_max(dev.J, dev.b, dev.T, 0.0, hi=60.0)


def test_the_fixture_is_the_helper(stabkit_bounds, specs):
    dev = load_spec(specs["both"]).device
    r = stabkit_bounds(specs["both"])
    assert r.stable_K_max == pytest.approx(_control_K_max(dev.J, dev.b + VISCOUS, dev.T, LAG, hi=60.0), rel=1e-6)
    assert r.as_dict() == stabkit.testing.spec_bounds(specs["both"]).as_dict()
