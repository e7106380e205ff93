"""`stabkit bounds`: the CLI contract (README, "Command line: `stabkit bounds`"), checked against independent numbers."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import control
import numpy as np
import pytest

from stabkit.cli.main import main

from devices import ANALYSES, BENCH, DESKTOP, DESKTOP_SPEC, SMALL_DEVICE_TOML

J, b, T = BENCH.J, BENCH.b, BENCH.T  # what `stabkit bounds` runs on without a spec
KEYS = {"k_lim", "passive_K_max", "stable_K_max", "b_min", "brake_damping_min", "quantization_K_max"}


def run_json(capsys, *argv):
    code = main(["bounds", *argv, "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def brute_b_min(K, B, T, d, n=400_001):
    """Colgate-Schenkel sup by brute force on a dense grid (independent of stabkit)."""
    th = np.concatenate([np.geomspace(1e-4, 1e-2, 2000), np.linspace(1e-2, np.pi, n)])  # below 1e-4 rounding in 1 - cos bites
    z = np.exp(1j * th)
    H = z ** (-d) * (K + B * (1 - 1 / z) / T)
    return float(np.max(T / 2 * np.real((1 - 1 / z) * H) / (1 - np.cos(th))))


def control_stable(J, b, T, K, B, d):
    G = control.c2d(control.tf([1.0], [J, b, 0.0]), T, "zoh")
    z = control.tf([1.0, 0.0], [1.0], T)
    H = (K + B * (1 - 1 / z) / T) * (1 / z) ** d if d else K + B * (1 - 1 / z) / T
    return np.max(np.abs(control.poles(control.feedback(G, H)))) < 1.0


def control_K_max(J, b, T, B, d, hi):
    lo = 1e-9 * hi
    assert control_stable(J, b, T, lo, B, d) and not control_stable(J, b, T, hi, B, d)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if control_stable(J, b, T, mid, B, d) else (lo, mid)
    return 0.5 * (lo + hi)


def test_default_bench_keys_and_values(capsys):
    out = run_json(capsys)
    assert KEYS <= out.keys()
    assert out["k_lim"] == pytest.approx(25.0, rel=1e-12)  # 2b/T, paper sec. 5.2
    assert out["passive_K_max"] == pytest.approx(25.0, rel=1e-9)  # eq. (1) with B = 0
    assert out["b_min"] is None and out["brake_damping_min"] is None  # need --K
    assert out["quantization_K_max"] is None  # the bench has no Coulomb friction
    ref = control_K_max(J, b, T, 0.0, 0, hi=60.0)
    assert out["stable_K_max"] == pytest.approx(ref, rel=1e-6)


def test_paper_wall_K85_needs_brake_damping(capsys):
    out = run_json(capsys, "--K", "85")
    # b + B_brake > TK/2 (paper sec. 2): TK/2 = 8.5e-3, b = 2.5e-3 -> 6e-3
    assert out["brake_damping_min"] == pytest.approx(T * 85 / 2 - b, rel=1e-12)
    assert out["b_min"] == pytest.approx(brute_b_min(85, 0, T, 0), rel=1e-6)


@pytest.mark.parametrize("B, d", [(b, 0), (-1e-3, 0), (1e-3, 1), (0.0, 2), (-5e-4, 3)])
def test_flags_override_and_match_independent_numbers(capsys, B, d):
    out = run_json(capsys, "--B", str(B), "--delay", str(d), "--K", "10")
    ref = control_K_max(J, b, T, B, d, hi=200.0)
    assert out["stable_K_max"] == pytest.approx(ref, rel=1e-6)
    assert out["b_min"] == pytest.approx(brute_b_min(10, B, T, d), rel=1e-6)
    K_p = out["passive_K_max"]
    if K_p is None:  # no passive K: even K = 0 violates the bound
        assert brute_b_min(0.0, B, T, d) > b
    else:
        above = max(1.001 * K_p, K_p + 1e-3)  # K_p may be exactly 0 (|B| = b)
        assert brute_b_min(0.999 * K_p, B, T, d) <= b * (1 + 1e-9) and brute_b_min(above, B, T, d) > b


def test_second_spec_and_quantization(capsys):
    out = run_json(capsys, str(ANALYSES / "desktop1khz.toml"))
    assert out["k_lim"] == pytest.approx(1000.0)
    Delta = DESKTOP_SPEC.encoder.resolution
    assert out["quantization_K_max"] == pytest.approx(2 * DESKTOP.coulomb / Delta)  # Abbott-Okamura 2 f_c / Delta
    assert DESKTOP.delay == 1
    assert out["passive_K_max"] == pytest.approx(2 * DESKTOP.b / (3 * DESKTOP.T), rel=1e-9)  # d = 1: 2b/(3T)
    out = run_json(capsys, "--coulomb", "0.01", "--counts-per-rev", "1000")
    assert out["quantization_K_max"] == pytest.approx(2 * 0.01 / (2 * math.pi / 1000))


def test_arbitrary_tf(capsys):
    # A spring K = 20 behind a first-order low-pass (pole 0.5): H = 20 * 0.5 z / (z - 0.5)
    out = run_json(capsys, "--tf", "10,0", "1,-0.5", "--T", str(T), "--b", str(b))
    assert out["b_min"] == pytest.approx(_brute_tf([10, 0], [1, -0.5], T), rel=1e-6)
    assert out["passive"] is (out["b_min"] <= b)
    out = run_json(capsys, "--tf", "40", "1", "--T", str(T), "--b", str(b))
    assert out["passive"] is False and out["b_min"] == pytest.approx(40 * T / 2)


def _brute_tf(num, den, T):
    th = np.concatenate([np.geomspace(1e-4, 1e-2, 2000), np.linspace(1e-2, np.pi, 400_001)])
    z = np.exp(1j * th)
    H = np.polyval(num, z) / np.polyval(den, z)
    return float(np.max(T / 2 * np.real((1 - 1 / z) * H) / (1 - np.cos(th))))


def test_readable_table_has_units(capsys):
    assert main(["bounds", "--K", "85"]) == 0
    text = capsys.readouterr().out
    assert "25 N m/rad" in text and "N m s/rad" in text and "0.006" in text


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--J", "0"], "--J: must be > 0"),
        (["--T", "-1"], "--T: must be > 0"),
        (["--T", "nan"], "expected a finite number"),
        (["--b", "inf"], "expected a finite number"),
        (["--J", "heavy"], "expected a number"),
        (["--counts-per-rev", "0"], "--counts-per-rev: must be an integer >= 1"),
        (["--delay", "-1"], "--delay: must be an integer >= 0"),
        (["--tf", "1,2,3", "1,0"], "not proper"),
        (["--tf", "1,a", "1,0"], "--tf NUM: expected comma-separated numbers"),
        (["--tf", "1", "0"], "--tf DEN: must not be all zeros"),
        (["--tf", "1", "1", "--K", "3"], "conflicts with --K"),
        (["--K", "-3"], "K: must be >= 0"),
        (["/nonexistent/spec.toml"], "file not found"),
        (["--bogus"], "unrecognized arguments"),
    ],
)
def test_bad_input_one_line_exit_2(capsys, argv, needle):
    code = main(["bounds", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_spec_file_through_the_real_command(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL_DEVICE_TOML + "foo = 1\n")
    p = subprocess.run([sys.executable, "-m", "stabkit", "bounds", str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip() == f"error: {bad}: [device]: unknown field 'foo' (expected one of: J, b, T, delay, coulomb, fractional_delay)"


@pytest.mark.parametrize("K, B, d", [(85.0, 0.0, 0), (10.0, 1e-3, 1), (30.0, -5e-4, 2), (5.0, 0.0, 0)])
def test_brake_damping_makes_the_wall_passive(capsys, K, B, d):
    """b + B_brake must reach the brute-force b_min of (K, B, d); 0 when b already suffices."""
    out = run_json(capsys, "--K", str(K), "--B", str(B), "--delay", str(d))
    need = brute_b_min(K, B, T, d)
    assert out["brake_damping_min"] == pytest.approx(max(0.0, need - b), rel=1e-6, abs=1e-12)
