"""Exact discrete-time stability of the virtual wall (stabkit.analysis.zoh / .stability).

Every number is checked against an independent computation written here:
python-control's c2d and closed-loop poles, an mpmath matrix exponential at
50 digits, or a literature closed form (Gil et al. 2004; Colgate & Schenkel 1997).
"""
from __future__ import annotations

import math

import control
import mpmath as mp
import numpy as np
import pytest
import sympy as sp

from stabkit.analysis import stability as st
from stabkit.analysis.zoh import derive_zoh, zoh_plant
from stabkit.errors import InputError

from devices import BENCH

J0, b0, T0 = BENCH.J, BENCH.b, BENCH.T  # default bench


# ----------------------------------------------------------------- references

def mp_zoh(M, c, k, T, dps=50):
    """ZOH equivalent from the augmented matrix exponential at high precision."""
    with mp.workdps(dps):
        M, c, k, T = (mp.mpf(repr(float(v))) for v in (M, c, k, T))
        A = mp.matrix([[0, 1, 0], [-k / M, -c / M, 1 / M], [0, 0, 0]]) * T
        E = mp.expm(A)
        P11, P12, P21, P22 = E[0, 0], E[0, 1], E[1, 0], E[1, 1]
        G1, G2 = E[0, 2], E[1, 2]
        num = [G1, P12 * G2 - P22 * G1]
        den = [mp.mpf(1), -(P11 + P22), P11 * P22 - P12 * P21]
        return [float(x) for x in num], [float(x) for x in den]


def control_rho(M, c, k, T, K, B, d):
    """Spectral radius of feedback(G, H) built with python-control."""
    G = control.c2d(control.tf([1.0], [M, c, k]), T, "zoh")
    H = control.tf([K + B / T, -B / T], [1.0, 0.0] + [0.0] * d, dt=T)
    return float(np.max(np.abs(control.poles(control.feedback(G, H)))))


def control_K_max(M, c, k, T, B, d):
    """First K at which control's closed-loop poles leave the unit circle.

    Geometric scan from K = 6e-8 M/T^2 upward (factor 2) to bracket the first
    stable-to-unstable transition, then 42 geometric bisection steps. Returns 0.0 when
    no scanned K is stable.
    """
    Ks = (M / T**2) * 2.0 ** np.arange(-24, 10)
    stable = [control_rho(M, c, k, T, K, B, d) < 1.0 for K in Ks]
    if not any(stable):
        return 0.0
    i = stable.index(True)
    j = i + stable[i:].index(False)
    lo, hi = Ks[j - 1], Ks[j]
    for _ in range(42):
        mid = math.sqrt(lo * hi)
        if control_rho(M, c, k, T, mid, B, d) < 1.0:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


# ----------------------------------------------------------------- ZOH plant

DELTAS = [0.0, 1e-6, 1e-4, 1e-2, 0.3, 1.0, 2.5, 10.0]
KAPPAS = [0.0, 1e-9, 1e-4, 0.1, 0.25, 1.0, 9.0, 30.0]  # k T^2 / M


@pytest.mark.parametrize("delta", DELTAS)
def test_zoh_matches_high_precision_expm(delta):
    M, T = 3e-4, 2e-4
    for kap in KAPPAS:
        c, k = delta * M / T, kap * M / T**2
        num, den = zoh_plant(M, c, k, T)
        rn, rd = mp_zoh(M, c, k, T)
        np.testing.assert_allclose(num, rn, rtol=1e-13, atol=0)
        np.testing.assert_allclose(den, rd, rtol=1e-13, atol=1e-300)


@pytest.mark.parametrize("delta", np.logspace(-6, 1, 8))
def test_zoh_matches_control_c2d(delta):
    M, T = 1e-4, 2e-4
    for kap in [0.0, 1e-3, 0.2, 1.0]:
        c, k = delta * M / T, kap * M / T**2
        G = control.c2d(control.tf([1.0], [M, c, k]), T, "zoh")
        num, den = zoh_plant(M, c, k, T)
        gn, gd = np.asarray(G.num[0][0]), np.asarray(G.den[0][0])
        gn = gn[-2:]  # c2d may keep a leading zero
        np.testing.assert_allclose(num, gn, rtol=1e-9, atol=0)
        np.testing.assert_allclose(den, gd, rtol=1e-9, atol=0)


def test_zoh_pure_inertia_limit():
    M, T = 2e-4, 1e-3
    num, den = zoh_plant(M, 0.0, 0.0, T)
    np.testing.assert_allclose(num, [T**2 / (2 * M)] * 2, rtol=1e-15)
    np.testing.assert_allclose(den, [1.0, -2.0, 1.0], rtol=0, atol=0)


def test_zoh_integrator_matches_textbook_formula():
    # Franklin-Powell-Workman: 1/(s(s+a)) -> ((aT-1+p) z + (1-p-aTp)) / (a^2 (z-1)(z-p)), p = e^{-aT}
    M, c, T = 1e-4, 2.5e-2, 2e-4
    a = c / M
    p = math.exp(-a * T)
    num, den = zoh_plant(M, c, 0.0, T)
    ref = np.array([a * T - 1 + p, 1 - p - a * T * p]) / (M * a**2)
    np.testing.assert_allclose(num, ref, rtol=1e-12)
    np.testing.assert_allclose(den, [1, -(1 + p), p], rtol=1e-15)


def test_derive_zoh_is_divided_difference_form():
    d = derive_zoh()
    z, M, T, l1, l2 = d["symbols"]
    phi1 = lambda x: (sp.exp(x) - 1) / x  # noqa: E731
    dd = lambda f, x, y: (f(x) - f(y)) / (x - y)  # noqa: E731
    n1, n0 = d["num"]
    assert sp.simplify(n1 - T**2 / M * dd(phi1, l1, l2)) == 0
    assert sp.simplify(n0 - T**2 / M * sp.exp(l1 + l2) * dd(phi1, -l1, -l2)) == 0
    dn, dden = d["double_integrator"]
    assert [sp.simplify(x - T**2 / (2 * M)) for x in dn] == [0, 0]
    assert [sp.simplify(x) for x in dden] == [1, -2, 1]


def test_zoh_input_errors():
    with pytest.raises(InputError) as e:
        zoh_plant(0.0, 1.0, 0.0, 1e-3)
    assert e.value.field == "M"
    with pytest.raises(InputError) as e:
        zoh_plant(1.0, -1.0, 0.0, 1e-3)
    assert e.value.field == "c"
    with pytest.raises(InputError) as e:
        zoh_plant(1.0, 1.0, -2.0, 1e-3)
    assert e.value.field == "k"


# ----------------------------------------------------------------- poles

def test_closed_loop_poles_match_control():
    for d, B, op in [(0, 0.0, None), (2, -3e-4, None), (1, 1e-3, (5e-5, 1e-3, 50.0))]:
        m_h, b_h, k_h = op or (0, 0, 0)
        K = 12.0
        ours = np.sort_complex(st.closed_loop_poles(J0, b0, T0, K, B, d, op))
        G = control.c2d(control.tf([1.0], [J0 + m_h, b0 + b_h, k_h]), T0, "zoh")
        H = control.tf([K + B / T0, -B / T0], [1.0, 0.0] + [0.0] * d, dt=T0)
        ref = np.sort_complex(control.poles(control.feedback(G, H)))
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-9)
        chi = st.characteristic_polynomial(J0, b0, T0, K, B, d, op)
        assert chi.size == d + 4 and chi[0] == 1.0


# ----------------------------------------------------------------- K_max vs control

def _param_sets():
    J, T = J0, T0
    out = []
    deltas = np.logspace(-4, 0, 5)
    for i, delta in enumerate(deltas):
        b = delta * J / T
        for d in range(4):
            B = [0.0, 0.3 * b, -0.3 * b, 0.8 * b][(i + d) % 4]
            out.append((J, b, T, B, d, None))
    # damping comparable to b and larger, with and without operator
    out += [
        (J, b0, T, b0, 0, None),
        (J, b0, T, 0.1, 1, None),
        (J, b0, T, -2e-3, 2, None),
        (J, b0, T, 0.0, 6, None),
        (J, 0.0, T, 1e-3, 0, None),
        (J, b0, T, 0.0, 0, (1e-4, 5e-3, 0.0)),
        (J, b0, T, 0.0, 1, (0.0, 0.0, 10.0)),
        (J, b0, T, -3e-3, 1, (0.0, 0.0, 1000.0)),
        (J, b0, T, 7.5e-4, 2, (2e-4, 1e-2, 100.0)),
        (J, b0, T, -7.5e-4, 3, (5e-5, 2e-3, 30.0)),
        (J, b0, T, 0.3, 0, (1e-4, 1e-2, 100.0)),
        (J, 2.5e-2, 1e-3, 5e-3, 1, (1e-4, 0.0, 5.0)),
        (3e-3, 1e-2, 1e-3, -2e-3, 0, (1e-3, 5e-3, 20.0)),
        (3e-3, 1e-2, 1e-3, 0.0, 3, (1e-3, 5e-3, 20.0)),
    ]
    return out


PARAMS = _param_sets()


@pytest.mark.parametrize("J,b,T,B,d,op", PARAMS)
def test_K_max_matches_control_bisection(J, b, T, B, d, op):
    m_h, b_h, k_h = op or (0.0, 0.0, 0.0)
    ref = control_K_max(J + m_h, b + b_h, k_h, T, B, d)
    r = st.stability_boundary(J, b, T, B, d, op)
    assert ref > 0, "parameter set chosen to be stabilisable"
    assert r.stabilizable and r.verified
    assert r.K_max == pytest.approx(ref, rel=1e-6)
    assert r.K_min == 0.0 and r.stable_near_zero
    # just below: stable; just above: unstable (python-control)
    assert control_rho(J + m_h, b + b_h, k_h, T, r.K_max * (1 - 1e-5), B, d) < 1.0
    assert control_rho(J + m_h, b + b_h, k_h, T, r.K_max * (1 + 1e-5), B, d) > 1.0
    # crossing frequency: a pole of control's loop at e^{j theta_cross}
    G = control.c2d(control.tf([1.0], [J + m_h, b + b_h, k_h]), T, "zoh")
    H = control.tf([r.K_max + B / T, -B / T], [1.0, 0.0] + [0.0] * d, dt=T)
    p = control.poles(control.feedback(G, H))
    assert np.min(np.abs(p - np.exp(1j * r.theta_cross))) < 1e-5
    assert r.omega_cross == pytest.approx(r.theta_cross / T)
    if d <= 1:
        assert r.K_max_closed_form == pytest.approx(r.K_max, rel=1e-9)


@pytest.mark.parametrize("J,b,T,B,d,op", [
    (J0, 0.0, T0, 0.0, 0, None),       # no damping at all
    (J0, 0.0, T0, 0.0, 2, None),
    (J0, b0, T0, -2 * b0, 0, None),    # net negative damping b + B < 0
    (J0, b0, T0, -1.5 * b0, 1, None),
    (J0, b0, T0, 0.6, 1, None),        # B far beyond the damping-only limit
])
def test_unstabilisable_loops(J, b, T, B, d, op):
    r = st.stability_boundary(J, b, T, B, d, op)
    assert not r.stabilizable and r.K_max == 0.0 and r.crossing == "none"
    assert math.isnan(r.K_min)
    for K in (J / T**2) * np.logspace(-7, 1, 25):
        assert control_rho(J, b, 0.0, T, K, B, d) >= 1.0 - 1e-12


def test_small_K_behaviour_with_integrator():
    # k_h = 0: the pole at z = 1 moves to ~ 1 - K T/(b + B) (inside for b + B > 0)
    for B in (0.0, -0.5 * b0, 2 * b0):
        K = 1e-5
        p = st.closed_loop_poles(J0, b0, T0, K, B)
        near1 = p[np.argmin(np.abs(p - 1))]
        assert abs(near1.imag) < 1e-12
        assert 1 - near1.real == pytest.approx(K * T0 / (b0 + B), rel=1e-3)
        assert st.is_stable(J0, b0, T0, K, B)
    assert not st.is_stable(J0, b0, T0, 1e-3, -1.5 * b0)


# ----------------------------------------------------------------- closed forms

def test_d0_closed_form_matches_gil_2004_and_numeric():
    J, b, T = sp.symbols("J b T", positive=True)
    Bs = sp.Symbol("B", real=True)
    expr = st.stability_expression(0)
    for delta in [1e-4, 1e-2, 0.3, 1.0, 3.0]:
        bb = delta * J0 / T0
        # Gil et al. 2004 (B = 0, d = 0), computed here with mpmath
        with mp.workdps(40):
            dl = mp.mpf(delta)
            p = mp.exp(-dl)
            kc = (bb / T0) * dl * (1 - p) / (1 - p - dl * p)
            n1 = (T0**2 / J0) * (dl - 1 + p) / dl**2
            n0 = (T0**2 / J0) * (1 - p - dl * p) / dl**2
            kz = 2 * (1 + p) / (n1 - n0)
            gil = float(min(kc, kz))
        r = st.stability_boundary(J0, bb, T0, 0.0, 0)
        assert r.K_max == pytest.approx(gil, rel=1e-10)
        assert r.crossing == ("complex" if kc < kz else "z=-1")
        for B in (0.0, 0.3 * bb, -0.3 * bb, bb):
            sub = {J: sp.Float(J0, 40), b: sp.Float(bb, 40), T: sp.Float(T0, 40), Bs: sp.Float(B, 40)}
            exact = float(sp.N(expr.subs(sub), 30))
            r = st.stability_boundary(J0, bb, T0, B, 0)
            assert r.K_max == pytest.approx(exact, rel=1e-9)


def test_small_delta_limit_is_colgate_schenkel():
    # K_max -> 2b/T (1 + delta/6) for d = 0, B = 0, delta -> 0
    for delta in [1e-5, 1e-4, 1e-3]:
        bb = delta * J0 / T0
        r = st.stability_boundary(J0, bb, T0)
        assert r.K_max * T0 / (2 * bb) == pytest.approx(1 + delta / 6, abs=delta**2)


def test_default_bench_numbers():
    r = st.stability_boundary(J0, b0, T0)
    assert r.K_max == pytest.approx(25.0208507, rel=1e-7)  # Gil et al. 2004 formula
    assert r.crossing == "complex"
    assert 2 * b0 / T0 < r.K_max < 2 * b0 / T0 * 1.01


def test_d1_closed_form_matches_numeric():
    for B, op in [(0.0, None), (1e-3, None), (-1e-3, None), (0.0, (1e-4, 1e-3, 200.0))]:
        iv = st.closed_form_interval(J0, b0, T0, B, 1, op)
        r = st.stability_boundary(J0, b0, T0, B, 1, op)
        assert iv[0][1] == pytest.approx(r.K_max, rel=1e-9)
    e = st.stability_expression(1)
    assert isinstance(e, sp.Tuple) and len(e) >= 3


# ----------------------------------------------------------------- region, plots, errors

def test_stability_region_and_plots():
    Bs = np.linspace(-1.5 * b0, 3 * b0, 7)
    reg = st.stability_region(J0, b0, T0, Bs, delay=1)
    for B_, K in zip(Bs, reg.K_max):
        assert K == st.stability_boundary(J0, b0, T0, float(B_), 1).K_max
    assert reg.K_max[0] == 0.0 and np.all(np.diff(reg.K_max[1:]) > 0)
    ax = reg.plot()
    assert ax is not None
    ax2 = st.stability_boundary(J0, b0, T0, 0.0, 2).plot()
    assert ax2 is not None
    assert "K_max" in st.stability_boundary(J0, b0, T0)._repr_html_()


def test_input_errors():
    cases = [
        (dict(J=-1.0, b=b0, T=T0), "J"),
        (dict(J=J0, b=-1.0, T=T0), "b"),
        (dict(J=J0, b=b0, T=0.0), "T"),
        (dict(J=J0, b=b0, T=T0, delay=-1), "delay"),
        (dict(J=J0, b=b0, T=T0, delay=1.5), "delay"),
        (dict(J=J0, b=b0, T=T0, B=float("nan")), "B"),
        (dict(J=J0, b=b0, T=T0, operator=(1.0, 2.0)), "operator"),
        (dict(J=J0, b=b0, T=T0, operator={"m_h": -1.0}), "operator.m_h"),
        (dict(J=J0, b=b0, T=T0, operator={"mass": 1.0}), "operator"),
    ]
    for kw, field in cases:
        with pytest.raises(InputError) as e:
            st.stability_boundary(**kw)
        assert e.value.field == field
    with pytest.raises(InputError):
        st.stability_region(J0, b0, T0, [])
    with pytest.raises(InputError) as e:
        st.closed_form_interval(J0, b0, T0, delay=2)
    assert e.value.field == "delay"


@pytest.mark.parametrize("J,b,T", [(1e-6, 10.0, 1e-3), (1e-7, 5.0, 1e-3)])
def test_heavily_damped_plant_does_not_overflow(J, b, T):
    """delta = b T / J of 1e4 and 5e4: cosh(sqrt u) alone overflows; the ZOH and K_max must not."""
    num, den = zoh_plant(J, b, 0.0, T)
    ref_num, ref_den = mp_zoh(J, b, 0.0, T)  # 50-digit matrix exponential (control.c2d loses ~1e-8 here)
    np.testing.assert_allclose(num, ref_num, rtol=1e-12)
    np.testing.assert_allclose(den, ref_den, rtol=1e-12, atol=1e-300)
    lo, hi = 1.0, 1e7  # python-control closed-loop poles, geometric bisection (K_max ~ 2 b / T here)
    assert control_rho(J, b, 0.0, T, lo, 0.0, 0) < 1.0 < control_rho(J, b, 0.0, T, hi, 0.0, 0)
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if control_rho(J, b, 0.0, T, mid, 0.0, 0) < 1.0 else (lo, mid)
    assert st.stability_boundary(J, b, T).K_max == pytest.approx(lo, rel=1e-6)
