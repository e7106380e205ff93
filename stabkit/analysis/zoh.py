"""Exact zero-order-hold discretisation of the device (and operator) plant.

The continuous plant from shaft torque to angle is

    P(s) = 1 / (M s^2 + c s + k),

with M = J + m_h, c = b + b_h, k = k_h (paper Fig. 2: device J, b in contact
with a passive operator Z_0(s) = m_h s + b_h + k_h/s). The torque is held
between samples (ZOH(s) = (1 - e^{-sT})/s, paper sec. 2), so the sampled
plant is

    G(z) = (1 - z^{-1}) Z{ P(s)/s } = (n1 z + n0) / (z^2 + a1 z + a0).

Closed form (derived with sympy in :func:`derive_zoh`, residues of P(s)/s;
the same result as Colgate & Schenkel 1997 and Gil et al. 2004 for k = 0).
With lambda_{1,2} = s_{1,2} T the scaled poles (real or complex conjugate),
phi1(x) = (e^x - 1)/x and f[x, y] = (f(x) - f(y))/(x - y) the divided
difference::

    a1 = -(e^{l1} + e^{l2}),      a0 = e^{l1 + l2} = e^{-cT/M}
    n1 = (T^2/M) phi1[l1, l2],    n0 = (T^2/M) e^{l1 + l2} phi1[-l1, -l2]

Special cases (limits taken by sympy):

* k = 0 (isolated device, integrator), delta = cT/M, p = e^{-delta}::

      n1 = (T^2/M) (delta - 1 + p) / delta^2
      n0 = (T^2/M) (1 - p - delta p) / delta^2,   den = (z - 1)(z - p)

* k = 0 and c = 0 (pure inertia): G = T^2/(2M) (z + 1)/(z - 1)^2.

Numerics: the textbook form divides tiny differences by tiny numbers when
delta = cT/M or kT^2/M is small (a sampled haptic device lives there:
delta ~ 1e-3). :func:`zoh_plant` therefore evaluates the same closed form in
three regimes, all in real arithmetic:

1. all |lambda| <= 1: the Taylor series of the divided differences,
   phi1[l1, l2] = sum_j h_j / (j + 2)!, with h_j the complete homogeneous
   symmetric polynomials of (l1, l2): h_0 = 1, h_1 = s, h_j = s h_{j-1} - p h_{j-2}
   (s = l1 + l2 = -cT/M, p = l1 l2 = kT^2/M), and a1 = -2 e^{s/2} cosh(sqrt(u)),
   u = s^2/4 - p, with cosh/cos chosen by the sign of u;
2. real, well separated poles with one small pole (large delta, small k):
   divided differences of phi1 evaluated with ``expm1``;
3. otherwise the sympy closed form in the variables (e^{s/2}, cosh sqrt(u),
   sinh(sqrt(u))/sqrt(u)), which has no cancellation there.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .._checks import nonnegative, positive

__all__ = ["zoh_plant", "derive_zoh"]

_SERIES_TERMS = 40


@functools.lru_cache(maxsize=None)
def derive_zoh() -> dict:
    """Derive the ZOH-equivalent of 1/(M s^2 + c s + k) with sympy.

    The sampled step response y(nT) = r0 + r1 e^{l1 n} + r2 e^{l2 n} (residues
    of P(s)/s at 0, s1, s2) is z-transformed and multiplied by (1 - z^{-1})
    (ZOH, paper sec. 2; Franklin, Powell & Workman, "Digital Control of
    Dynamic Systems", sec. 6.2).

    Returns
    -------
    dict
        ``"symbols"``: (z, M, T, l1, l2); ``"num"``/``"den"``: coefficient
        lists in descending powers of z for distinct poles l1 != l2 (den
        monic); ``"integrator"``: (num, den) for k = 0 (limit l2 -> 0, l1 =
        -delta); ``"double_integrator"``: (num, den) for k = c = 0;
        ``"mu_form"``: (n1, n0) divided by T^2/M in the variables
        (m, p, C, S, e_m) with m = s/2, p = l1 l2, C = cosh(sqrt u),
        S = sinh(sqrt u)/sqrt u, e_m = e^m, u = m^2 - p.
    """
    import sympy as sp

    z, M, T = sp.symbols("z M T", positive=True)
    l1, l2 = sp.symbols("lambda1 lambda2")
    s1, s2 = l1 / T, l2 / T
    r0 = 1 / (M * s1 * s2)
    r1 = 1 / (M * s1 * (s1 - s2))
    r2 = 1 / (M * s2 * (s2 - s1))
    Y = r0 * z / (z - 1) + r1 * z / (z - sp.exp(l1)) + r2 * z / (z - sp.exp(l2))
    G = sp.cancel(sp.together((1 - 1 / z) * Y))
    num, den = sp.fraction(G)
    num = sp.Poly(sp.expand(num), z)
    den = sp.Poly(sp.expand(den), z)
    lc = den.LC()
    num_c = [sp.simplify(c / lc) for c in num.all_coeffs()]
    den_c = [sp.simplify(c / lc) for c in den.all_coeffs()]

    delta = sp.symbols("delta", positive=True)
    integ_num = [sp.simplify(sp.limit(c, l2, 0).subs(l1, -delta)) for c in num_c]
    integ_den = [sp.simplify(sp.limit(c, l2, 0).subs(l1, -delta)) for c in den_c]
    dbl_num = [sp.simplify(sp.limit(c, delta, 0)) for c in integ_num]
    dbl_den = [sp.simplify(sp.limit(c, delta, 0)) for c in integ_den]

    # rewrite with l_{1,2} = m +- x, e^{+-x} = C +- x S, x^2 = u, C^2 = 1 + u S^2
    m, x, C, S, u, em, p = sp.symbols("m x C S u e_m p")
    E1, E2 = sp.symbols("E1 E2")

    def mu_form(e):
        e = sp.together(e / (T**2 / M))
        e = e.subs({sp.exp(l1 + l2): E1 * E2}).subs({sp.exp(l1): E1, sp.exp(l2): E2})
        e = e.subs({E1: em * (C + x * S), E2: em * (C - x * S), l1: m + x, l2: m - x})
        nn, dd = sp.fraction(sp.cancel(sp.together(e)))

        def red(q):
            q = sp.rem(sp.expand(q), x**2 - u, x)
            return sp.expand(sp.rem(sp.expand(q), C**2 - 1 - u * S**2, C))

        e = sp.cancel(red(nn) / red(dd))
        return sp.simplify(sp.factor(e).subs(u, m**2 - p))

    mu = tuple(mu_form(c) for c in num_c)
    return {
        "symbols": (z, M, T, l1, l2),
        "num": num_c,
        "den": den_c,
        "integrator": (integ_num, integ_den, delta),
        "double_integrator": (dbl_num, dbl_den),
        "mu_form": (mu, (m, p, C, S, em)),
    }


@functools.lru_cache(maxsize=None)
def _mu_numeric():
    import sympy as sp

    mu, syms = derive_zoh()["mu_form"]
    return sp.lambdify(syms, list(mu), modules="math")


def _cs(u: float) -> tuple[float, float]:
    """C(u) = cosh(sqrt u), S(u) = sinh(sqrt u)/sqrt u, entire in u (cos/sin for u < 0)."""
    if abs(u) < 1e-3:
        # S: 1 + u/6 + u^2/120 + u^3/5040 + u^4/362880 (error < 1e-19)
        S = 1.0 + u / 6.0 * (1.0 + u / 20.0 * (1.0 + u / 42.0 * (1.0 + u / 72.0)))
        Cc = 1.0 + u / 2.0 * (1.0 + u / 12.0 * (1.0 + u / 30.0 * (1.0 + u / 56.0)))
        return Cc, S
    if u > 0:
        r = math.sqrt(u)
        return math.cosh(r), math.sinh(r) / r
    r = math.sqrt(-u)
    return math.cos(r), math.sin(r) / r


def _phi1(x: float) -> float:
    return 1.0 if x == 0.0 else math.expm1(x) / x


def _scaled_coeffs(s: float, p: float) -> tuple[float, float, float, float]:
    """(n1, n0) / (T^2/M) and (a1, a0) for scaled poles with sum s and product p."""
    m = 0.5 * s
    u = m * m - p
    em = math.exp(m)
    if u > 1e4:  # well-separated real poles: e^m cosh(sqrt u) = (e^{l1} + e^{l2})/2, no overflow of cosh
        r = math.sqrt(u)
        a1 = -(math.exp(m + r) + math.exp(m - r))
        Cu = Su = math.nan  # only regime 3 needs them (computed there)
    else:
        Cu, Su = _cs(u)
        a1 = -2.0 * em * Cu
    a0 = math.exp(s)
    if u >= 0:
        r_big = abs(m) + math.sqrt(u)
    else:
        r_big = math.sqrt(p)
    if r_big <= 1.0:
        # regime 1: Taylor series of the divided differences
        h_prev, h = 0.0, 1.0
        fact = 2.0
        n1 = n0 = 0.0
        sign = 1.0
        for j in range(_SERIES_TERMS):
            n1 += h / fact
            n0 += sign * h / fact
            h_prev, h = h, s * h - p * h_prev
            fact *= j + 3
            sign = -sign
        return n1, a0 * n0, a1, a0
    if u >= 0:
        # real poles; the most negative one computed without cancellation
        l_big = m - math.sqrt(u) if m <= 0 else m + math.sqrt(u)
        l_small = p / l_big
        if abs(l_small) < 0.5:
            # regime 2: separated real poles (|l_big| > 1 > 2 |l_small|)
            dl = l_big - l_small
            n1 = (_phi1(l_big) - _phi1(l_small)) / dl
            # e^{l1+l2} phi1[-l1,-l2] = (e^{l2} phi1(l1) - e^{l1} phi1(l2)) / (l2 - l1)
            n0 = (math.exp(l_small) * _phi1(l_big) - math.exp(l_big) * _phi1(l_small)) / (-dl)
            return n1, n0, a1, a0
    # regime 3: sympy closed form in (e^m, cosh sqrt u, sinh(sqrt u)/sqrt u)
    if math.isnan(Cu):
        Cu, Su = _cs(u)
    n1, n0 = _mu_numeric()(m, p, Cu, Su, em)
    return float(n1), float(n0), a1, a0


def zoh_plant(M: float, c: float, k: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH equivalent G(z) of P(s) = 1/(M s^2 + c s + k), closed form.

    Parameters
    ----------
    M : float
        Total inertia [kg m^2] (device J plus operator m_h), > 0.
    c : float
        Total viscous damping [N m s/rad] (b + b_h), >= 0.
    k : float
        Stiffness acting on the shaft [N m/rad] (operator k_h), >= 0;
        k = 0 is the isolated device (a pole at z = 1).
    T : float
        Sampling period [s], > 0.

    Returns
    -------
    num, den : ndarray
        ``num = [n1, n0]`` [rad/(N m)], ``den = [1, a1, a0]``, descending
        powers of z, as ``control.c2d(control.tf([1], [M, c, k]), T, 'zoh')``
        writes them.

    Notes
    -----
    Formulas and numerical regimes in the module docstring; the symbolic
    derivation is :func:`derive_zoh`. The result is accurate to a few ulps
    for delta = cT/M from 0 (pure inertia) to beyond 10 and for any k >= 0.
    """
    M = positive("M", M)
    c = nonnegative("c", c)
    k = nonnegative("k", k)
    T = positive("T", T)
    s = -c * T / M
    p = k * T * T / M
    n1, n0, a1, a0 = _scaled_coeffs(s, p)
    g = T * T / M
    return np.array([g * n1, g * n0]), np.array([1.0, a1, a0])
