"""Brake-as-damper bound (paper sec. 2) and Abbott-Okamura quantization bound.

Independent references: the numeric Colgate-Schenkel search and a brute
force sweep of the ratio written here, hand-computed literature numbers, and
an energy ledger of the quantized, sampled spring written here.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from stabkit.analysis.brake_damping import brake_damping, brake_damping_min, motor_K_max_with_brake
from stabkit.analysis.passivity import colgate_schenkel
from stabkit.analysis.quantization import quantization_bound, quantization_K_max
from stabkit.analysis.transfer import wall_tf
from stabkit.errors import InputError

from devices import BENCH, BRAKE, ENCODER

b, T = BENCH.b, BENCH.T
COUNTS = ENCODER.counts_per_rev  # 500 ppr x4


def brute_sup_spring(K, T, d, n=200_000):
    t = np.linspace(1e-5, np.pi, n)
    f = 0.5 * T * np.real((1 - np.exp(-1j * t)) * np.exp(-1j * d * t) * K) / (1 - np.cos(t))
    return float(np.max(f))


# ---------------------------------------------------------------------------
# brake as physical damping
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("K", [0.0, 10.0, 25.0, 40.0, 85.0, 300.0])
def test_brake_damping_min_makes_spring_passive(K):
    Bmin = brake_damping_min(K, b, T)
    assert Bmin == pytest.approx(max(0.0, T * K / 2 - b), abs=1e-18)
    assert colgate_schenkel(wall_tf(K, 0.0, T, 0), T, b=b + Bmin).passive is True
    if Bmin > 0:
        assert colgate_schenkel(wall_tf(K, 0.0, T, 0), T, b=b + 0.99 * Bmin).passive is False


@pytest.mark.parametrize("d", [1, 2, 3])
def test_brake_damping_min_with_delay(d):
    K = 85.0
    Bmin = brake_damping_min(K, b, T, delay=d)
    ref = brute_sup_spring(K, T, d)
    assert b + Bmin == pytest.approx(ref, rel=1e-6)
    assert colgate_schenkel(wall_tf(K, 0.0, T, d), T, b=b + Bmin).passive is True
    assert colgate_schenkel(wall_tf(K, 0.0, T, d), T, b=b + 0.99 * Bmin).passive is False


@pytest.mark.parametrize("d", [0, 1, 3])
def test_motor_K_max_with_brake_is_tight(d):
    Bb = 6e-3
    Kmax = motor_K_max_with_brake(b, Bb, T, d)
    if d == 0:
        assert Kmax == pytest.approx(2 * (b + Bb) / T)  # = 85 N m/rad, the paper's obstacle
    assert brute_sup_spring(0.999 * Kmax, T, d) < b + Bb < brute_sup_spring(1.001 * Kmax, T, d)


def test_brake_damping_result_paper_numbers():
    # paper sec. 5: K = 85 N m/rad obstacle, k_lim = 25 N m/rad; brake 2 N m (Lord RD-2078)
    r = brake_damping(85.0, b, T, brake_tau_max=BRAKE.tau_max)
    assert r.K_max_motor_alone == pytest.approx(25.0)
    assert r.B_brake_min == pytest.approx(85.0 * T / 2 - b)  # 6e-3 N m s/rad
    assert r.omega_max == pytest.approx(BRAKE.tau_max / 6e-3)
    assert r.passive is None and r.B_brake is None
    r2 = brake_damping(85.0, b, T, B_brake=6e-3, brake_tau_max=BRAKE.tau_max)
    assert r2.passive is True
    assert r2.K_max_with_brake == pytest.approx(85.0)
    assert r2.omega_max == pytest.approx(BRAKE.tau_max / 6e-3)
    r3 = brake_damping(85.0, b, T, B_brake=5e-3)
    assert r3.passive is False and r3.omega_max is None
    assert brake_damping(10.0, b, T, brake_tau_max=BRAKE.tau_max).omega_max == math.inf
    d = r2.as_dict()
    assert d["B_brake_min"] == r2.B_brake_min and d["delay"] == 0


def test_brake_bad_input():
    with pytest.raises(InputError) as e:
        brake_damping(-1.0, b, T)
    assert e.value.field == "K"
    with pytest.raises(InputError) as e:
        brake_damping(1.0, b, T, B_brake=-1.0)
    assert e.value.field == "B_brake"
    with pytest.raises(InputError) as e:
        brake_damping(1.0, b, T, brake_tau_max=0.0)
    assert e.value.field == "brake_tau_max"
    with pytest.raises(InputError):
        brake_damping_min(1.0, b, 0.0)


# ---------------------------------------------------------------------------
# quantization (Abbott & Okamura 2005)
# ---------------------------------------------------------------------------
def test_quantization_hand_numbers():
    delta = 2 * math.pi / COUNTS
    r = quantization_bound(b, T, coulomb=0.02, counts_per_rev=COUNTS)
    assert r.Delta == pytest.approx(3.14159265e-3, rel=1e-8)
    assert r.k_lim == pytest.approx(25.0)
    assert r.quantization_K_max == pytest.approx(40.0 / math.pi)  # 2 * 0.02 / (pi/1000) = 12.73
    assert r.K_max == pytest.approx(40.0 / math.pi) and r.limiting == "quantization"
    assert r.coulomb_needed == pytest.approx(25.0 * delta / 2)  # 0.0393 N m
    r = quantization_bound(b, T, coulomb=0.05, counts_per_rev=COUNTS)
    assert r.quantization_K_max == pytest.approx(100.0 / math.pi)  # 31.8 > 25
    assert r.K_max == pytest.approx(25.0) and r.limiting == "sampling"
    assert quantization_K_max(0.05, COUNTS) == pytest.approx(100.0 / math.pi)


def test_quantization_edge_cases():
    r = quantization_bound(b, T, coulomb=0.0, counts_per_rev=COUNTS)
    assert r.quantization_K_max == 0.0 and r.K_max == 0.0 and not r.passive_possible
    r = quantization_bound(b, T, coulomb=0.0, counts_per_rev=None)
    assert r.quantization_K_max == math.inf and r.K_max == pytest.approx(25.0)
    assert r.Delta is None and r.limiting == "sampling" and r.passive_possible
    r = quantization_bound(b, T, coulomb=1.0, counts_per_rev=COUNTS, B=1e-3)
    assert r.k_lim == pytest.approx(2 * (b - 1e-3) / T)
    r = quantization_bound(b, T, coulomb=1.0, counts_per_rev=COUNTS, B=-3e-3)
    assert r.k_lim == 0.0 and not r.passive_possible
    with pytest.raises(InputError) as e:
        quantization_bound(b, T, coulomb=-1.0, counts_per_rev=COUNTS)
    assert e.value.field == "coulomb"
    with pytest.raises(InputError) as e:
        quantization_bound(b, T, coulomb=0.1, counts_per_rev=0)
    assert e.value.field == "counts_per_rev"


def quantized_cycle_energy(K, f_c, delta, b, T, amp_frac=0.2, cycles=200):
    """Operator energy for the Abbott-Okamura worst case, computed from scratch.

    The position dithers across an encoder edge once per sample (x_k = delta
    +- a), moving at constant velocity within each sample; the spring torque
    tau_k = -K * delta * floor(x_k / delta) is sampled and held. The operator
    pays Coulomb friction f_c |dx| and viscous b v^2 T and receives the
    spring's work.
    """
    a = amp_frac * delta
    x = np.where(np.arange(2 * cycles + 1) % 2 == 0, delta + a, delta - a)
    q = delta * np.floor(x[:-1] / delta)
    tau = -K * q
    dx = np.diff(x)
    return float(np.sum(-tau * dx + f_c * np.abs(dx) + b * dx * dx / T))


@pytest.mark.parametrize("f_c", [0.005, 0.02, 0.1])
def test_quantization_bound_by_energy(f_c):
    r = quantization_bound(0.0, T, coulomb=f_c, counts_per_rev=COUNTS)
    # b = 0 isolates the quantization mode (viscous term would only add dissipation)
    Kq = r.quantization_K_max
    delta = r.Delta
    assert quantized_cycle_energy(0.98 * Kq, f_c, delta, 0.0, T) > 0
    assert quantized_cycle_energy(1.02 * Kq, f_c, delta, 0.0, T) < 0


def test_quantization_plot_and_brake_plot_run():
    ax = quantization_bound(b, T, coulomb=0.02, counts_per_rev=COUNTS).plot()
    assert ax.get_xlabel()
    ax = brake_damping(85.0, b, T, B_brake=6e-3).plot()
    assert ax.get_xlabel()


def test_bounds_table_and_headline_take_the_same_friction(tmp_path):
    """The brake's residual rubs always: ``stabkit bounds``' 2 f_c/Delta row and the headline's quantization
    candidate both use f_c = coulomb + residual (hand numbers: 2 (0.05 + 0.1) / 1e-5 = 30000 N/m)."""
    from stabkit.analysis.bounds import spec_bounds
    from stabkit.spec import load_spec

    path = tmp_path / "pinch.toml"
    path.write_text('axis = "linear"\n[device]\nJ = 0.05\nb = 0.8\nT = 6.6667e-4\ndelay = 1\ncoulomb = 0.05\n'
                    "[motor]\ntau_max = 4.0\n[brake]\ntau_max = 15.0\nresidual = 0.1\n"
                    "[encoder]\nresolution = 1.0e-5\n")
    r = spec_bounds(load_spec(path))
    assert r.quantization_K_max == pytest.approx(2 * (0.05 + 0.1) / 1e-5, rel=1e-12)
    cands = [c for cfg in r.configurations for c in cfg.candidates if c.name == "quantization with friction"]
    assert cands and all(c.value == pytest.approx(r.quantization_K_max, rel=1e-12) for c in cands)
    assert "residual 0.1" in r.as_text()
