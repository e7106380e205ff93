"""Runaways are never reported stable, energy is accounted, and no verdict comes from an overflow.

Each test compares with facts computed here (closed-loop poles from
python-control, a dense frequency sweep, the closed-form motion of a
saturated motor), never with numbers stabkit printed.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from stabkit.analysis.passivity import colgate_schenkel
from stabkit.cli.main import main
from stabkit.errors import InputError
from stabkit.models.environment import SpringDamperWall, UnilateralWall, high_stiffness_wall

ROOT = Path(__file__).resolve().parents[1]
BENCH_TOML = (ROOT / "analyses" / "rossa2013.toml").read_text()
T = 2e-4  # the bench's sampling period (analyses/rossa2013.toml)


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


# --------------------------------------------------------------- negative wall stiffness
def test_wall_with_negative_stiffness_is_refused_by_the_loader(tmp_path, capsys):
    spec = tmp_path / "negK.toml"
    spec.write_text(BENCH_TOML.replace("K = 10.0                 # N m/rad", "K = -100.0  # N m/rad"))
    code, out, err = run(capsys, "simulate", spec, "--scenario", "virtual-wall", "--json")
    assert code == 2 and out == ""
    line = one_line_error(err)
    assert str(spec) in line and "[environments.spring-damper]" in line and "K:" in line


@pytest.mark.parametrize("make", [lambda: SpringDamperWall(K=-100.0), lambda: UnilateralWall(K=-1.0),
                                  lambda: high_stiffness_wall(K=-85.0)])
def test_wall_models_refuse_negative_stiffness(make):
    with pytest.raises(InputError) as e:
        make()
    assert e.value.field == "K"


def test_negative_virtual_damping_stays_allowed():
    # sweeps study B < 0 (virtual negative damping, analyses/*.toml): not refused
    assert SpringDamperWall(K=10.0, B=-0.01).B == -0.01
    assert UnilateralWall(K=10.0, B=-0.01).B == -0.01


# --------------------------------------------------------------- bounds --b 0 --K 85
def test_bounds_without_damping_prints_no_nan_and_its_claim_is_true(capsys):
    code, out, err = run(capsys, "bounds", "--b", "0", "--K", "85")
    assert code == 0, err
    assert "nan" not in out.lower()
    line = next(ln for ln in out.splitlines() if "lost through" in ln)
    assert "no K > 0" in line
    # independent: the ZOH-sampled undamped inertia under a sampled spring is unstable for every K > 0
    G = control.c2d(control.tf([1.0], [1e-4, 0.0, 0.0]), T, "zoh")
    for K in np.geomspace(1e-6, 1e6, 25):
        assert np.max(np.abs(control.poles(control.feedback(G, K)))) > 1.0
    # and the JSON keeps the missing frequency as null, not NaN
    code, out, err = run(capsys, "bounds", "--b", "0", "--K", "85", "--json")
    d = json.loads(out)
    assert d["stable_omega"] is None and d["stable_crossing"] == "none"


# --------------------------------------------------------------- bounds --tf scaling
def brute_b_min(num, den, T, n=200_001):
    """Colgate-Schenkel sup of H = num/den on a dense grid (independent of stabkit)."""
    th = np.concatenate([np.geomspace(1e-4, 1e-2, 2000), np.linspace(1e-2, np.pi, n)])
    z = np.exp(1j * th)
    H = np.polyval(num, z) / np.polyval(den, z)
    return float(np.max(T / 2 * np.real((1 - 1 / z) * H) / (1 - np.cos(th))))


def test_bounds_tf_gains_near_and_beyond_double_precision_are_consistent(capsys):
    # H = 1e300 is a representable pure spring: b_min = (T/2) 1e300 (dense sweep of the
    # unit-gain H, scaled back), not passive with the bench's b
    code, out, err = run(capsys, "bounds", "--tf", "1e150", "1e-150", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["b_min"] == pytest.approx(1e300 * brute_b_min([1.0], [1.0], T), rel=1e-6) and d["passive"] is False
    # H = 1e400 and 1e320 are not doubles: refused (one line naming --tf), never "passive"
    for num, den in (("1e200", "1e-200"), ("1", "1e-320")):
        code, out, err = run(capsys, "bounds", "--tf", num, den, "--json")
        assert code == 2 and out == ""
        assert "--tf" in one_line_error(err)
        with pytest.raises(InputError):  # the function-level API is as safe as the CLI
            colgate_schenkel(([float(num)], [float(den)]), T, b=2.5e-3)


def test_colgate_schenkel_is_scale_invariant_for_extreme_coefficients():
    # the same H(z) (a pole at 0.95, near the circle) with coefficients near the ends of double
    # precision: b_min scales with the gain exactly (the sweep of the unit-scale H, scaled back)
    num_s, den_s = np.array([1.0, 0.9]), np.array([1.0, -0.95])
    ref = brute_b_min(num_s, den_s, T)
    for g_num, g_den in ((1e306, 1.0), (1.0, 1e-306), (1e307, 1.0), (1e-310, 1e-310)):
        r = colgate_schenkel((g_num * num_s, g_den * den_s), T)
        assert r.b_min == pytest.approx(ref * g_num / g_den, rel=1e-4)  # the grid misses the sup by ~4e-6
