"""Colgate-Schenkel passivity bounds, checked against independent computations.

References: a brute-force dense numpy sweep of the original Colgate-Schenkel
ratio written here (not the rewritten form used in the package), the
literature closed forms (d = 0: b > KT/2 + |B|, paper eq. 1; d = 1 pure
spring: 3KT/2), and an energy ledger of the sampled-data port computed here.
"""
from __future__ import annotations

import math
import subprocess
import sys

import control
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from stabkit.analysis.passivity import (
    colgate_schenkel,
    k_lim,
    passive_B_range,
    passive_K_max,
    passive_K_range,
    wall_b_min,
    wall_passivity_expression,
    wall_polynomials,
)
from stabkit.analysis.transfer import wall_tf
from stabkit.errors import InputError

from devices import BENCH

RNG_SEED = 20240611


# ---------------------------------------------------------------------------
# independent references
# ---------------------------------------------------------------------------
def brute_sup(num, den, T, d, n=2_000_000, theta_min=1e-4):
    """max over a uniform grid of (T/2) Re{(1-e^{-jt}) e^{-jdt} H(e^{jt})}/(1-cos t)."""
    t = np.linspace(theta_min, np.pi, n)
    z = np.exp(1j * t)
    H = np.polyval(num, z) / np.polyval(den, z)
    f = 0.5 * T * np.real((1.0 - np.exp(-1j * t)) * np.exp(-1j * d * t) * H) / (1.0 - np.cos(t))
    i = int(np.argmax(f))
    return float(f[i]), float(t[i]), float(np.max(np.abs(f)))


def random_cases():
    """A list of (label, num, den, T, d) of stable H with H(1) >= 0."""
    rng = np.random.default_rng(RNG_SEED)
    cases = []
    for i in range(8):  # spring-damper walls
        T = 10 ** rng.uniform(-4, -3)
        K, B, d = rng.uniform(0, 100), rng.uniform(-0.05, 0.05), int(rng.integers(0, 4))
        num, den = wall_tf(K, B, T, 0)
        cases.append((f"wall{i}", num, den, T, d))
    for i in range(4):  # first-order low-pass of the position (spring behind a filter)
        T = 1e-3
        a, k = rng.uniform(-0.8, 0.95), rng.uniform(1, 50)
        cases.append((f"lowpass{i}", np.array([k * (1 - a), 0.0]), np.array([1.0, -a]), T, int(rng.integers(0, 3))))
    for i in range(4):  # lead/lag k (z - z0)/(z - p0)
        T = 5e-4
        z0, p0, k = rng.uniform(-0.9, 0.95), rng.uniform(-0.9, 0.95), rng.uniform(1, 30)
        cases.append((f"leadlag{i}", np.array([k, -k * z0]), np.array([1.0, -p0]), T, int(rng.integers(0, 3))))
    for i in range(4):  # second order, complex poles
        T = 1e-3
        r, phi = rng.uniform(0.3, 0.97), rng.uniform(0.1, 3.0)
        num = rng.uniform(-1, 1, 3)
        den = np.array([1.0, -2 * r * np.cos(phi), r * r])
        if np.polyval(num, 1.0) / np.polyval(den, 1.0) < 0:
            num = -num
        cases.append((f"second{i}", num * 20, den, T, int(rng.integers(0, 4))))
    for i in range(2):  # spring with low-pass filtered position plus a damper
        T = 2e-4
        K, B, a = rng.uniform(5, 50), rng.uniform(0, 0.01), rng.uniform(0.2, 0.9)
        # K (1-a) z / (z - a) + B (z - 1) / (T z)  over the common denominator z (z - a)
        num = np.polyadd(np.array([K * (1 - a), 0.0, 0.0]), (B / T) * np.polymul([1.0, -1.0], [1.0, -a]))
        den = np.polymul([1.0, 0.0], [1.0, -a])
        cases.append((f"filtered_spring{i}", num, den, T, i))
    return cases


CASES = random_cases()


@pytest.mark.parametrize("label,num,den,T,d", CASES, ids=[c[0] for c in CASES])
def test_colgate_schenkel_matches_brute_force(label, num, den, T, d):
    res = colgate_schenkel((num, den), T, delay=d)
    ref, _, scale = brute_sup(num, den, T, d, n=400_000)
    tol = 1e-6 * max(scale, 1e-12)
    # the package value is a supremum: never below any sampled value ...
    assert res.b_min >= ref - tol, (res.b_min, ref)
    # ... and no larger than what the dense sweep (or its theta -> 0 end) sees
    assert res.b_min <= ref + 1e-5 * max(scale, 1e-12), (res.b_min, ref)
    assert 0.0 <= res.theta_worst <= math.pi
    assert res.omega_worst == pytest.approx(res.theta_worst / T)
    assert res.passive is None and res.margin is None


def test_near_unit_circle_pole_peak_found():
    """A lightly damped resonance: narrow peak that a coarse grid would miss."""
    T, r, phi = 1e-3, 0.9995, 0.7
    den = np.array([1.0, -2 * r * np.cos(phi), r * r])
    num = np.array([0.0, 0.0, 1.0]) * (1 - r)  # small gain, H(1) > 0
    res = colgate_schenkel((num, den), T, n_grid=256)  # coarse uniform grid on purpose
    ref, t_ref, scale = brute_sup(num, den, T, 0, n=2_000_000)
    assert res.b_min == pytest.approx(ref, rel=1e-5)
    assert res.theta_worst == pytest.approx(t_ref, abs=2e-4)
    assert abs(res.theta_worst - phi) < 5 * (1 - r)  # the peak sits at the pole angle


def test_transfer_function_input_and_b_given():
    T = 1e-3
    H = control.tf([30.0, 0.0], [1.0, -0.5], T)
    ref, _, _ = brute_sup([30.0, 0.0], [1.0, -0.5], T, 1)
    res = colgate_schenkel(H, T, delay=1, b=ref * 1.01)
    assert res.passive is True and res.margin > 0
    res2 = colgate_schenkel(H, T, delay=1, b=ref * 0.99)
    assert res2.passive is False and res2.margin < 0
    d = res.as_dict()
    assert "theta" not in d and "values" not in d
    assert d["b_min"] == res.b_min


def test_theta_to_zero_limit_is_analytic():
    """d = 1 pure spring: supremum only reached as theta -> 0 (3KT/2)."""
    K, T = 40.0, 1e-3
    res = colgate_schenkel(wall_tf(K, 0.0, T, 1), T)
    assert res.b_min == pytest.approx(1.5 * K * T, rel=1e-12)
    assert res.theta_worst == 0.0


@pytest.mark.parametrize(
    "H",
    [
        ([1.0, 0.0], [1.0, -1.0]),  # position integrator: pole at z = 1
        ([1.0, 0.0], [1.0, 1.0]),  # pole at z = -1
        ([1.0], [1.0, -2 * np.cos(0.3), 1.0]),  # pair on the unit circle
        ([1.0], [1.0, -1.2]),  # unstable
        ([-5.0], [1.0]),  # negative spring: active for slow motions
    ],
)
def test_not_passive_for_any_damping(H):
    res = colgate_schenkel(H, 1e-3, b=1e6)
    assert res.b_min == math.inf
    assert res.passive is False
    assert res.note


def test_cancelled_unit_circle_pole_is_ignored():
    # (z - 1)/(z - 1) * 10 is just a spring of 10 N m/rad
    res = colgate_schenkel(([10.0, -10.0], [1.0, -1.0]), 1e-3)
    assert res.b_min == pytest.approx(10.0 * 1e-3 / 2, rel=1e-9)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        (dict(H=([1.0], [1.0]), T=-1.0), "T"),
        (dict(H=([1.0], [1.0]), T=1e-3, delay=-1), "delay"),
        (dict(H=([1.0], [1.0]), T=1e-3, delay=1.5), "delay"),
        (dict(H=([1.0], [1.0]), T=1e-3, b=-0.1), "b"),
        (dict(H=([1.0, 2.0, 3.0], [1.0, 0.5]), T=1e-3), "H"),
        (dict(H="spring", T=1e-3), "H"),
    ],
)
def test_bad_input(kwargs, field):
    with pytest.raises(InputError) as e:
        colgate_schenkel(**kwargs)
    assert e.value.field == field


def test_plot_runs():
    res = colgate_schenkel(wall_tf(10.0, 0.001, 1e-3, 1), 1e-3, b=0.02)
    h = res.plot()
    assert h.get_xlabel()  # the handle reads as its axes
    assert len(h.axes.lines) >= 2 and h.lines == h.axes.lines[:1]  # the function, then b_min and b


# ---------------------------------------------------------------------------
# closed form of the wall
# ---------------------------------------------------------------------------
def test_wall_expression_literature_forms():
    K, B, T, c = sp.symbols("K B T c", real=True)
    assert sp.simplify(wall_passivity_expression(0) - (K * T / 2 - B * c)) == 0
    e1 = wall_passivity_expression(1)
    assert sp.simplify(e1.subs(B, 0) - K * T * (2 * c + 1) / 2) == 0


@pytest.mark.parametrize("d", [0, 1, 2, 3, 5])
def test_wall_expression_equals_trigonometric_ratio(d):
    """Polynomial in c vs the original ratio evaluated at random theta."""
    K, B, T, c = sp.symbols("K B T c", real=True)
    f = sp.lambdify((K, B, T, c), wall_passivity_expression(d), "numpy")
    rng = np.random.default_rng(d)
    th = rng.uniform(0.01, np.pi, 50)
    Kv, Bv, Tv = 17.0, -0.013, 3e-4
    G = np.exp(-1j * d * th) * (Kv + Bv * (1 - np.exp(-1j * th)) / Tv)
    ref = 0.5 * Tv * np.real((1 - np.exp(-1j * th)) * G) / (1 - np.cos(th))
    np.testing.assert_allclose(f(Kv, Bv, Tv, np.cos(th)), ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("d", [0, 1, 2, 4, 7, 12])
def test_numeric_wall_polynomials_equal_sympy_derivation(d):
    """The numpy Chebyshev division the numeric functions use, coefficient by coefficient, against sympy."""
    K, B, T, c = sp.symbols("K B T c", real=True)
    expr = wall_passivity_expression(d)
    p_ref = sp.Poly(sp.expand(sp.diff(expr, K) * 2 / T), c).all_coeffs()
    q_ref = sp.Poly(sp.expand(sp.diff(expr, B) * 2), c).all_coeffs()
    p, q = wall_polynomials(d)
    assert p.size == d + 1 and q.size == d + 2
    np.testing.assert_array_equal(p, np.array([float(x) for x in p_ref]))
    np.testing.assert_array_equal(q, np.array([float(x) for x in q_ref]))


def test_numeric_passivity_path_does_not_import_sympy():
    """wall_b_min / passive_K_range (what a sweep's predictions call) must not pay sympy's import."""
    b, T = BENCH.b, BENCH.T
    code = ("import sys; from stabkit.analysis.passivity import passive_K_range, wall_b_min; "
            f"passive_K_range({b!r}, 1e-4, {T!r}, 2); wall_b_min(10.0, 1e-4, {T!r}, 3); "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@settings(max_examples=60, deadline=None)
@given(
    K=st.floats(0.0, 200.0),
    B=st.floats(-0.05, 0.05),
    T=st.floats(5e-5, 2e-3),
    d=st.integers(0, 4),
)
def test_wall_b_min_matches_numeric(K, B, T, d):
    num, den = wall_tf(K, B, T, 0)
    ref, _, scale = brute_sup(num, den, T, d, n=200_000, theta_min=1e-5)
    got = wall_b_min(K, B, T, d)
    assert got == pytest.approx(ref, rel=1e-6, abs=1e-9 * max(scale, 1e-12) + 1e-15)
    assert got == pytest.approx(colgate_schenkel((num, den), T, delay=d).b_min, rel=1e-8, abs=1e-14)


@settings(max_examples=40, deadline=None)
@given(K=st.floats(0.0, 500.0), B=st.floats(-0.1, 0.1), T=st.floats(1e-5, 1e-2))
def test_wall_b_min_literature_d0(K, B, T):
    """Colgate & Schenkel 1997 / paper eq. 1: b > KT/2 + |B|."""
    assert wall_b_min(K, B, T, 0) == pytest.approx(K * T / 2 + abs(B), rel=1e-12, abs=1e-18)


def test_wall_b_min_d1_pure_spring():
    T = BENCH.T
    assert wall_b_min(25.0, 0.0, T, 1) == pytest.approx(1.5 * 25.0 * T, rel=1e-12)
    assert wall_b_min(-1.0, 0.0, 1e-3, 0) == math.inf


# ---------------------------------------------------------------------------
# passive_K_max / ranges
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("d", [0, 1, 2, 3])
@pytest.mark.parametrize("B", [-6e-4, 0.0, 6e-4, 1.5e-3])
def test_passive_K_max_is_tight(d, B):
    b, T = BENCH.b, BENCH.T
    Kmax = passive_K_max(b, B, T, d)
    assert math.isfinite(Kmax) and Kmax > 0
    below = colgate_schenkel(wall_tf(0.999 * Kmax, B, T, d), T, b=b)
    above = colgate_schenkel(wall_tf(1.001 * Kmax, B, T, d), T, b=b)
    assert below.passive is True, below.as_dict()
    assert above.passive is False, above.as_dict()
    # independent brute force of the same statement
    ref_below, _, _ = brute_sup(*wall_tf(0.999 * Kmax, B, T, 0), T, d, n=200_000, theta_min=1e-5)
    ref_above, _, _ = brute_sup(*wall_tf(1.001 * Kmax, B, T, 0), T, d, n=200_000, theta_min=1e-5)
    assert ref_below < b < ref_above


def test_passive_K_max_literature():
    b, T = BENCH.b, BENCH.T
    assert passive_K_max(b, 0.0, T, 0) == pytest.approx(2 * b / T, rel=1e-12)  # k_lim = 25
    assert k_lim(b, T) == pytest.approx(25.0)
    assert passive_K_max(b, 1e-3, T, 0) == pytest.approx(2 * (b - 1e-3) / T, rel=1e-12)
    assert passive_K_max(b, -1e-3, T, 0) == pytest.approx(2 * (b - 1e-3) / T, rel=1e-12)
    assert passive_K_max(b, 0.0, T, 1) == pytest.approx(2 * b / (3 * T), rel=1e-12)
    # no K >= 0 passive: |B| > b without delay
    assert math.isnan(passive_K_max(b, 3e-3, T, 0))
    lo, hi = passive_K_range(b, 3e-3, T, 0)
    assert math.isnan(lo) and math.isnan(hi)


@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_passive_B_range_is_tight(d):
    b, T, K = BENCH.b, BENCH.T, 4.0
    lo, hi = passive_B_range(b, K, T, d)
    assert lo < hi
    span = hi - lo
    for Bv, ok in [(lo + 1e-3 * span, True), (hi - 1e-3 * span, True), (lo - 1e-3 * span, False), (hi + 1e-3 * span, False)]:
        assert colgate_schenkel(wall_tf(K, Bv, T, d), T, b=b).passive is ok, (Bv, lo, hi)
    if d == 0:
        assert (lo, hi) == pytest.approx((-(b - K * T / 2), b - K * T / 2), rel=1e-12)


# ---------------------------------------------------------------------------
# energy ledger of the sampled-data port (independent of the frequency formula)
# ---------------------------------------------------------------------------
def port_energy(K, B, T, d, b, theta, N=4000, phase=0.3):
    """Operator energy into the port over N samples, position through samples of a sinusoid.

    The position passes through theta_k = cos(theta k + phase) with constant
    velocity in each sample interval (the velocity that minimises the damper's
    dissipation for given samples); the wall torque tau_k = -(K x_{k-d} +
    B (x_{k-d} - x_{k-d-1}) / T) is held (ZOH) over [kT, (k+1)T). Energy
    delivered by the operator: sum of b v_k^2 T - tau_k v_k T.
    """
    k = np.arange(-d - 1, N + 1)
    x = np.cos(theta * k + phase)  # includes the pre-history: periodic steady state
    off = d + 1
    xk = x[off : off + N]
    xd = x[off - d : off - d + N]
    xd1 = x[off - d - 1 : off - d - 1 + N]
    tau = -(K * xd + B * (xd - xd1) / T)
    v = (x[off + 1 : off + 1 + N] - xk) / T
    return float(np.sum(b * v * v * T - tau * v * T))


@pytest.mark.parametrize("d", [0, 1, 2])
@pytest.mark.parametrize("B", [-5e-4, 0.0, 5e-4])
def test_energy_sign_changes_at_K_max(d, B):
    b, T, N = BENCH.b, BENCH.T, 4000
    Kmax = passive_K_max(b, B, T, d)
    # worst frequency of the wall just above K_max, snapped to whole periods in N samples
    res = colgate_schenkel(wall_tf(1.05 * Kmax, B, T, d), T, b=b)
    th = res.theta_worst if res.theta_worst > 0.05 else 0.05
    m = max(1, round(th * N / (2 * np.pi)))
    th = 2 * np.pi * m / N
    if m == N // 2:
        th = np.pi
    E_above = port_energy(1.05 * Kmax, B, T, d, b, th, N)
    E_below = port_energy(0.95 * Kmax, B, T, d, b, th, N)
    assert E_above < 0 < E_below, (E_above, E_below, th)


@pytest.mark.parametrize("d", [36, 40, 60, 100])
def test_long_delays_keep_their_precision(d):
    """Power-basis coefficients of p_d, q_d grow like 2^d; the bounds must not. References written here:
    B = 0 gives b_min = (2d + 1) K T / 2, i.e. K_max = 2 b / ((2d + 1) T); for B != 0 a dense sweep of the
    Colgate-Schenkel ratio (T/2) Re{(1 - e^{-j t}) e^{-j d t} H} / (1 - cos t)."""
    b, T = BENCH.b, BENCH.T
    assert passive_K_max(b, 0.0, T, d) == pytest.approx(2 * b / ((2 * d + 1) * T), rel=1e-9)
    def ratio(th, K, B):
        # (1 - e^{-jt}) / (1 - cos t) = j e^{-jt/2} / sin(t/2): no cancellation as t -> 0, where the
        # supremum may sit (e.g. (2d + 1) K T/2 - B for B > 0)
        z1 = np.exp(-1j * th)
        H = K + B * (1 - z1) / T
        return 0.5 * T * np.real(1j * np.exp(-1j * th / 2) * z1**d * H) / np.sin(th / 2)

    th = np.concatenate([np.geomspace(1e-9, 1e-4, 2001), np.linspace(1e-4, np.pi, 400001)])
    step = np.pi / 400000
    for K, B in ((1.0, 1e-3), (3.0, -4e-4)):
        t0 = th[np.argmax(ratio(th, K, B))]  # coarse sweep, then a fine one around its best point
        fine = np.clip(np.linspace(t0 - 2 * step, t0 + 2 * step, 200001), 1e-9, np.pi)
        assert wall_b_min(K, B, T, d) == pytest.approx(np.max(ratio(fine, K, B)), rel=1e-9)
