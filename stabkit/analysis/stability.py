"""Exact discrete-time stability of the sampled virtual-wall loop.

Loop (paper Fig. 2a, sec. 2; Colgate & Schenkel 1997; Gil, Avello, Rubio &
Florez 2004): the plant P(s) = 1/(M s^2 + c s + k) (device J, b alone:
M = J, c = b, k = 0; with a linear passive operator m_h, b_h, k_h:
M = J + m_h, c = b + b_h, k = k_h) is driven through a ZOH, its angle is
sampled with period T, and the wall

    tau(n) = -z^{-d} H(z) theta(n),   H(z) = K + B (1 - z^{-1}) / T

(paper eq. 1; B may be negative, d samples of computational delay) pushes
back. With G(z) = num_G/den_G the exact ZOH equivalent
(:func:`stabkit.analysis.zoh.zoh_plant`) the closed-loop poles are the roots
of the characteristic polynomial (paper: 1 + H(e^{sT}) G(s) = 0)

    chi(z) = den_G(z) z^{d+1} + num_G(z) ((K + B/T) z - B/T)      (deg d + 3)
           = A(z) + K C(z),      C(z) = z num_G(z).

The polynomial is affine in K, so a pole lies on the unit circle at
z = e^{j theta} exactly when K = -A/C is real there. :func:`stability_boundary`
finds every such theta in [0, pi] (Im(A conj C) = 0: dense grid, sign
changes refined by regula falsi, plus theta = pi exactly), keeps the real positive
K, and classifies the K intervals between them with the closed-loop poles
(for a long delay, deg chi > 40, by counting them instead: the argument
principle at the first interval, then the direction in which each crossing
pole moves, so that d = 1000 costs seconds, not hours).

For d = 0 and d = 1 the boundary also follows in closed form from the Jury
conditions, derived symbolically with sympy (:func:`jury_conditions`,
:func:`stability_expression`); the two computations are cross-checked.

Behaviour worth knowing (all verified by the tests):

* Isolated device (k = 0): the integrator pole z = 1 is a closed-loop pole at
  K = 0. For small K > 0 it moves to z ~ 1 - K T / (c + B): inside the
  circle when c + B > 0 (the loop is stable for every 0 < K < K_max, with a
  margin that vanishes as K -> 0), outside when c + B < 0 (negative net
  damping, e.g. B < -b: unstable for small K).
* d = 0, B = 0, k = 0 (Gil et al. 2004):
  K_max = min( (b/T) delta (1 - e^{-delta}) / (1 - e^{-delta} - delta e^{-delta}),
               2 (1 + e^{-delta}) / (n1 - n0) ),
  delta = bT/J; the first term (a complex pair crossing) binds for small
  delta and gives K_max = (2b/T)(1 + delta/6 + O(delta^2)), i.e. the
  Colgate-Schenkel passivity bound b > KT/2 (paper eq. 1) is tight to first
  order; the second one (a real pole at z = -1) binds for large delta.
* b = 0 and B = 0 (no damping at all): chi has a pole of modulus > 1 for
  every K > 0: nothing stabilises (``stabilizable`` is False, K_max = 0).
* With an operator stiffness k_h > 0 there is no integrator; K = 0 is then
  an ordinary (stable, for benign B) point and the boundary crossing at
  theta = 0 sits at K = -k_h (ZOH keeps the DC gain), so it never limits
  K > 0.
* For large K the loop is always unstable (d + 1 poles go to infinity), so
  K_max is finite. The code allows a stable K set that starts above 0
  (``K_min`` > 0) and several stable intervals (all are reported), but a
  random scan of 3000 parameter sets (b/J, B, d = 0..2, operators) found
  none: in practice the loop is stable on (0, K_max) or for no K at all.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any, Sequence

import numpy as np

from .._checks import as_float, nonnegative, nonnegative_int, positive
from ._delay import delay_samples
from ..errors import InputError
from ._result import Result
from ._roots import bracketed_roots
from ..models.plant import LinearPlant
from ..plotting import PlotHandle, axes_or_new, merged
from .zoh import derive_zoh, zoh_plant

__all__ = [
    "StabilityResult",
    "StabilityRegion",
    "characteristic_polynomial",
    "closed_loop_poles",
    "spectral_radius",
    "is_stable",
    "stability_boundary",
    "plant_stability_boundary",
    "stability_region",
    "jury_conditions",
    "stability_expression",
    "closed_form_interval",
]

#: a loop is called stable when its spectral radius is below 1 - STABLE_TOL
STABLE_TOL = 1e-12


# --------------------------------------------------------------------------- inputs

def _operator_params(operator: Any) -> tuple[float, float, float]:
    """(m_h, b_h, k_h) of a linear passive operator, zeros for ``None``.

    Accepts an object with attributes ``m_h``, ``b_h``, ``k_h`` (e.g.
    :class:`stabkit.models.operator.ImpedanceOperator`; missing attributes
    count as 0, so ``NoOperator`` works), a mapping with those keys, or a
    3-sequence ``(m_h, b_h, k_h)``.
    """
    if operator is None:
        return 0.0, 0.0, 0.0
    names = ("m_h", "b_h", "k_h")
    if isinstance(operator, Mapping):
        unknown = set(operator) - set(names)
        if unknown:
            raise InputError("operator", f"unknown keys {sorted(unknown)}, expected m_h, b_h, k_h")
        vals = [operator.get(n, 0.0) for n in names]
    elif isinstance(operator, (tuple, list, np.ndarray)):
        if len(operator) != 3:
            raise InputError("operator", f"expected (m_h, b_h, k_h), got {len(operator)} values")
        vals = list(operator)
    else:
        vals = [getattr(operator, n, 0.0) for n in names]
    return tuple(nonnegative(f"operator.{n}", v) for n, v in zip(names, vals))  # type: ignore[return-value]


def _inputs(J, b, T, B, delay, operator):
    J = positive("J", J)
    b = nonnegative("b", b)
    T = positive("T", T)
    B = as_float("B", B)
    d = delay_samples(delay)
    op = _operator_params(operator)
    return J, b, T, B, d, op


#: the loop terms beyond the paper's (keyword arguments of every public function here)
_EXTRAS = ("current_lag", "fractional_delay", "velocity_filter_hz")


def _plant(J, b, T, d, op, extras: Mapping[str, Any]) -> LinearPlant:
    m_h, b_h, k_h = op
    return LinearPlant(J=J + m_h, b=b + b_h, T=T, k=k_h, delay=d, **extras)


def _polys(J, b, T, B, d, op, extras: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(A, C) of chi = A + K C: the closed form of :func:`_loop_polys` for the paper's
    loop, :meth:`~stabkit.models.plant.LinearPlant.wall_polys` with a current loop,
    a fractional delay or a velocity filter."""
    plant = _plant(J, b, T, d, op, extras)
    if plant.is_ideal:
        A, C, _, _ = _loop_polys(J, b, T, B, d, op)
        return A, C
    return plant.wall_polys(B)


def _loop_polys(J, b, T, B, d, op) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A(z), C(z) (same length, descending) with chi = A + K C; and num_G, den_G."""
    m_h, b_h, k_h = op
    num_g, den_g = zoh_plant(J + m_h, b + b_h, k_h, T)
    beta = B / T
    n = d + 3
    A = np.zeros(n + 1)
    A[: 3] += den_g  # den_G z^{d+1}
    A[n - 2:] += beta * np.array([num_g[0], num_g[1] - num_g[0], -num_g[1]])  # num_G beta (z - 1)
    C = np.zeros(n + 1)
    C[n - 2: n] = num_g  # z num_G
    return A, C, num_g, den_g


# ------------------------------------------------------------------ public basics

def characteristic_polynomial(J: float, b: float, T: float, K: float, B: float = 0.0,
                              delay: int = 0, operator: Any = None, *, current_lag: float = 0.0,
                              fractional_delay: float = 0.0, velocity_filter_hz: float | None = None) -> np.ndarray:
    """Closed-loop characteristic polynomial of the sampled virtual wall.

    chi(z) = den_G(z) z^d den_H(z) + num_G(z) num_H(z) with G the exact ZOH
    plant and H(z) = ((K + B/T) z - B/T)/z the wall of paper eq. (1)
    (Colgate & Schenkel 1997).

    Parameters
    ----------
    J : float
        Device inertia [kg m^2], > 0.
    b : float
        Device viscous damping [N m s/rad], >= 0.
    T : float
        Sampling period [s], > 0.
    K : float
        Virtual stiffness [N m/rad].
    B : float
        Virtual damping [N m s/rad] (any sign).
    delay : int
        Computational delay d [samples], >= 0.
    operator : object, mapping, (m_h, b_h, k_h) or None
        Linear passive operator added to the plant (see module docstring).
    current_lag : float
        Time constant of the motor's current loop [s] (0: ideal torque source).
    fractional_delay : float
        Computational delay below one sample [s], 0 <= value < T.
    velocity_filter_hz : float or None
        First-order low-pass on the velocity estimate that B multiplies.

    Returns
    -------
    ndarray
        Coefficients, descending powers of z, leading 1; degree d + 3 for the
        paper's loop, one more for each of a current loop, a fractional delay
        and a velocity filter (:class:`~stabkit.models.plant.LinearPlant`).
    """
    J, b, T, B, d, op = _inputs(J, b, T, B, delay, operator)
    K = as_float("K", K)
    A, C = _polys(J, b, T, B, d, op, _extras(current_lag, fractional_delay, velocity_filter_hz))
    return A + K * C


def _extras(current_lag: float, fractional_delay: float, velocity_filter_hz: float | None) -> dict[str, Any]:
    return {"current_lag": current_lag, "fractional_delay": fractional_delay, "velocity_filter_hz": velocity_filter_hz}


def closed_loop_poles(J: float, b: float, T: float, K: float, B: float = 0.0,
                      delay: int = 0, operator: Any = None, **extras: Any) -> np.ndarray:
    """Roots of :func:`characteristic_polynomial` (same parameters).

    Parameters
    ----------
    J, b, T, K, B, delay, operator
        As in :func:`characteristic_polynomial` ([kg m^2], [N m s/rad], [s],
        [N m/rad], [N m s/rad], [samples]).
    **extras
        ``current_lag`` [s], ``fractional_delay`` [s], ``velocity_filter_hz``
        [Hz], passed on to :func:`characteristic_polynomial`.

    Returns
    -------
    ndarray of complex
        The closed-loop poles in the z-plane (``numpy.roots``), d + 3 of
        them for the paper's loop.

    Raises
    ------
    InputError
        A parameter out of range.

    Examples
    --------
    Without damping nothing is stable: the bench (J = 1e-4 kg m^2,
    T = 200 us) with b = 0 and K = 1 N m/rad has a pair just outside the
    unit circle.

    >>> z = closed_loop_poles(J=1e-4, b=0.0, T=2e-4, K=1.0)
    >>> z.shape, bool(abs(z).max() > 1)
    ((3,), True)
    """
    return np.roots(characteristic_polynomial(J, b, T, K, B, delay, operator, **extras))


def spectral_radius(J: float, b: float, T: float, K: float, B: float = 0.0,
                    delay: int = 0, operator: Any = None, **extras: Any) -> float:
    """Largest closed-loop pole modulus (same parameters).

    Parameters
    ----------
    J, b, T, K, B, delay, operator, **extras
        As in :func:`closed_loop_poles`.

    Returns
    -------
    float
        ``max |z|`` over the roots of :func:`characteristic_polynomial`; the
        loop is asymptotically stable when it is below 1.
    """
    return float(np.max(np.abs(closed_loop_poles(J, b, T, K, B, delay, operator, **extras))))


def is_stable(J: float, b: float, T: float, K: float, B: float = 0.0, delay: int = 0,
              operator: Any = None, tol: float = STABLE_TOL, **extras: Any) -> bool:
    """True when every closed-loop pole satisfies |z| < 1 - tol.

    With k_h = 0 the loop's slowest pole is ~ 1 - K T/(b + B) for small K,
    so K below ~ tol (b + B)/T is reported unstable (marginal).

    Parameters
    ----------
    J, b, T, K, B, delay, operator, **extras
        As in :func:`closed_loop_poles`.
    tol : float
        Margin below the unit circle, >= 0 (default :data:`STABLE_TOL`).

    Returns
    -------
    bool
        ``spectral_radius(...) < 1 - tol``.

    Raises
    ------
    InputError
        ``tol < 0`` or a loop parameter out of range.

    Examples
    --------
    The bench (J = 1e-4 kg m^2, b = 2.5e-3 N m s/rad, T = 200 us), whose
    stability limit is 25.02 N m/rad, just above 2b/T = 25 (paper eq. 1):

    >>> is_stable(1e-4, 2.5e-3, 2e-4, K=20.0), is_stable(1e-4, 2.5e-3, 2e-4, K=30.0)
    (True, False)
    """
    tol = nonnegative("tol", tol)
    return spectral_radius(J, b, T, K, B, delay, operator, **extras) < 1.0 - tol


def _rho(A: np.ndarray, C: np.ndarray, K: float) -> float:
    return float(np.max(np.abs(np.roots(A + K * C))))


# ------------------------------------------------------------------ crossings

def _theta_grid(n_lin: int = 8193) -> np.ndarray:
    lin = np.linspace(0.0, math.pi, n_lin)[1:-1]
    near = np.geomspace(1e-9, 2e-2, 400)
    return np.unique(np.concatenate([lin, near, math.pi - near]))


_GRID = _theta_grid()


def _grid_for(degree: int) -> np.ndarray:
    """The theta grid: F has at most ``degree`` sign changes on (0, pi), keep >= 16 points between two."""
    n_lin = 16 * degree + 1
    return _GRID if n_lin <= 8193 else _theta_grid(n_lin)


def _crossings(A: np.ndarray, C: np.ndarray) -> list[tuple[float, float]]:
    """All (K, theta) with K > 0 real such that A + K C has the root e^{j theta}.

    theta in (0, pi]: roots of F(theta) = Im(A(e^{jt}) conj C(e^{jt})) on a
    dense grid refined by regula falsi, plus theta = pi exactly. theta = 0 gives
    K = -k_h <= 0 (ZOH keeps the DC gain) and is never a positive candidate.
    """
    def AC(theta):
        zz = np.exp(1j * np.asarray(theta, dtype=float))
        return np.polyval(A, zz), np.polyval(C, zz)

    def F(theta):
        a, c = AC(theta)
        return np.imag(a * np.conj(c))

    grid = _grid_for(A.size - 1)
    f = F(grid)
    idx = np.nonzero(f[:-1] * f[1:] < 0)[0]
    thetas = np.concatenate([grid[f == 0.0], bracketed_roots(F, grid[idx], grid[idx + 1]), [math.pi]])
    a, c = AC(thetas)
    c2 = np.abs(c) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        Ks = -(a * np.conj(c)).real / c2
    # C(e^{j theta}) = 0: K would be infinite
    ok = (c2 > 0.0) & np.isfinite(c2) & (np.abs(c) >= 1e-14 * np.abs(a)) & (Ks > 0) & np.isfinite(Ks)
    out = [(float(K), float(th)) for K, th in zip(Ks[ok], thetas[ok])]
    out.sort()
    return out


#: above this degree of chi(z) the closed-loop poles are counted (argument
#: principle, crossing directions: O(n log n) per K) instead of computed as
#: eigenvalues of the companion matrix (O(n^3) per K, ~2 s at d = 1000).
_EIG_DEGREE = 40


def _n_unstable_winding(chi: np.ndarray, known: Sequence[complex] = ()) -> int | None:
    """Roots of ``chi`` (descending, nonzero leading) with |z| >= 1, or None if unresolved.

    Argument principle: the roots inside the unit circle are the winding
    number of chi(e^{j theta}) around 0, evaluated on M uniform angles by one
    FFT. Roots in ``known`` (complex ones stand for their conjugate pair too:
    poles just off the circle, which no grid resolves) are divided out
    pointwise and counted by their modulus. Resolved when every phase step is
    below pi/2 (M is raised up to 2^22 otherwise) and the quotient stays away
    from 0 on the circle.
    """
    n = chi.size - 1
    roots = []
    for r in known:
        roots += [r, r.conjugate()] if abs(r.imag) > 0 else [complex(r.real)]
    asc = chi[::-1]
    M = 1 << max(12, int(math.ceil(math.log2(32 * (n + 1)))))
    while M <= 1 << 22:
        v = np.fft.ifft(asc, M) * M  # chi(e^{2 pi j k / M})
        if roots:
            w = np.exp(2j * math.pi * np.arange(M) / M)
            for r in roots:
                v = v / (w - r)
        mag = np.abs(v)
        if np.all(np.isfinite(v)) and mag.min() > 1e-12 * mag.max():
            ph = np.angle(v)
            step = np.diff(np.concatenate([ph, ph[:1]]))
            step = (step + math.pi) % (2 * math.pi) - math.pi
            if np.max(np.abs(step)) < 0.5 * math.pi:
                inside = int(round(float(np.sum(step)) / (2 * math.pi)))
                m = n - len(roots)
                if 0 <= inside <= m:
                    return m - inside + sum(abs(r) >= 1.0 - STABLE_TOL for r in roots)
                return None
        M <<= 3
    return None


def _n_unstable(A: np.ndarray, C: np.ndarray, K: float, known: Sequence[complex] = ()) -> int:
    """Closed-loop poles at K with |z| >= 1 - STABLE_TOL (``known``: see :func:`_n_unstable_winding`)."""
    chi = A + K * C
    if chi.size - 1 > _EIG_DEGREE:
        n = _n_unstable_winding(chi, known)
        if n is not None:
            return n
    return int(np.sum(np.abs(np.roots(chi)) >= 1.0 - STABLE_TOL))


def _stable_at(A: np.ndarray, C: np.ndarray, K: float) -> bool:
    if A.size - 1 > _EIG_DEGREE:
        return _n_unstable(A, C, K) == 0
    return _rho(A, C, K) < 1.0 - STABLE_TOL


def _pole_velocity(A: np.ndarray, C: np.ndarray, K: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """dz/dK = -C(z)/chi'(z) of the poles z at K, and |C(z)| for a scale."""
    c = np.polyval(C, z)
    dchi = np.polyval(np.polyder(A), z) + K * np.polyval(np.polyder(C), z)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -c / dchi, np.abs(c)


def _tracked_pole(A: np.ndarray, C: np.ndarray, K0: float, theta: float, K: float) -> complex:
    """The pole that is at e^{j theta} for K0, at a nearby K (first order, then Newton)."""
    z0 = np.exp(1j * theta)
    v, _ = _pole_velocity(A, C, np.asarray(K0), np.asarray(z0))
    z = complex(z0 + v * (K - K0))
    chi, dchi = A + K * C, np.polyder(A + K * C)
    for _ in range(8):
        step = complex(np.polyval(chi, z) / np.polyval(dchi, z))
        z -= step
        if abs(step) <= 1e-15 * abs(z):
            break
    return z


def _crossing_changes(A: np.ndarray, C: np.ndarray, cands: list[tuple[float, float]]) -> np.ndarray | None:
    """Change of the number of unstable poles as K rises through each crossing (K, theta).

    The pole at z = e^{j theta} moves with dz/dK = -C(z)/chi'(z); outwards
    when Re(conj(z) dz/dK) > 0. A complex pair (0 < theta < pi) counts twice.
    None when a direction is not resolved (a multiple root on the circle).
    """
    K = np.array([k for k, _ in cands])
    th = np.array([t for _, t in cands])
    z = np.where(th == math.pi, -1.0 + 0j, np.exp(1j * th))
    v, c = _pole_velocity(A, C, K, z)
    radial = (np.conj(z) * v).real
    if not (np.all(np.isfinite(v)) and np.all(np.abs(radial) > 1e-9 * np.abs(v))):
        return None
    return np.where(radial > 0, 1, -1) * np.where((th == 0.0) | (th == math.pi), 1, 2)


def _stable_flags(A: np.ndarray, C: np.ndarray, groups: list[list[tuple[float, float]]],
                  tests: list[float]) -> list[bool]:
    """Stability of each interval between the crossing groups, at its test point.

    Small degree: the poles at every test point. Large degree: the unstable
    count at the first test point, then the signed crossings of each group,
    checked against the count at the last test point (poles only if that fails).
    """
    if A.size - 1 <= _EIG_DEGREE:
        return [_rho(A, C, K) < 1.0 - STABLE_TOL for K in tests]
    flat = [kc for grp in groups for kc in grp]
    ch = _crossing_changes(A, C, flat) if flat else np.zeros(0, int)
    if ch is not None:
        n, counts, i = _n_unstable(A, C, tests[0]), [], 0
        counts.append(n)
        for grp in groups:
            n += int(np.sum(ch[i:i + len(grp)]))
            i += len(grp)
            counts.append(n)
        if min(counts) >= 0 and counts[-1] == _n_unstable(A, C, tests[-1]):
            return [c == 0 for c in counts]
    return [_stable_at(A, C, K) for K in tests]


def _intervals(A, C, cands: list[tuple[float, float]]) -> list[tuple[float, float, float]]:
    """Stable K intervals (lo, hi, theta at hi) from the sorted candidates."""
    Ks: list[tuple[float, float]] = []
    groups: list[list[tuple[float, float]]] = []  # crossings at the same K (within rounding)
    for K, th in cands:
        if Ks and abs(K - Ks[-1][0]) <= 1e-12 * K:
            groups[-1].append((K, th))
            continue
        Ks.append((K, th))
        groups.append([(K, th)])
    edges = [0.0] + [k for k, _ in Ks]
    tests = [0.5 * (edges[i] + edges[i + 1]) for i in range(len(edges) - 1)]
    tests.append(2.0 * edges[-1] if len(edges) > 1 else 1.0)
    stable = _stable_flags(A, C, groups, tests)
    his = [(k, th) for k, th in Ks] + [(math.inf, math.nan)]
    out: list[tuple[float, float, float]] = []
    for i, st in enumerate(stable):
        if not st:
            continue
        lo, (hi, th) = edges[i], his[i]
        if out and out[-1][1] == lo:  # touching point, stable on both sides
            out[-1] = (out[-1][0], hi, th)
        else:
            out.append((lo, hi, th))
    return out


# ------------------------------------------------------------------ Jury (sympy)

@functools.lru_cache(maxsize=None)
def jury_conditions(delay: int = 0):
    """Jury stability conditions of chi(z) for d = 0 or 1, derived with sympy.

    The plant is left generic: den_G = z^2 + g1 z + g0, num_G = n1 z + n0,
    beta = B/T. For the monic chi(z) = sum a_i z^i of degree n = d + 3 the
    Jury test (E. I. Jury, "Theory and Application of the z-Transform
    Method", 1964; Astrom & Wittenmark, "Computer-Controlled Systems"; the
    route of Gil et al. 2004, who use the bilinear map and Routh-Hurwitz)
    requires chi(1) > 0,
    (-1)^n chi(-1) > 0, |a_0| < 1, and |b_0| > |b_{n-1}|, |c_0| > |c_{n-2}|,
    ... for the rows b_k = a_0 a_k - a_n a_{n-k}, c_k = b_0 b_k - b_{n-1} b_{n-1-k}.

    Returns
    -------
    symbols : tuple
        (K, g1, g0, n1, n0, beta).
    conditions : list of (X, Y) sympy expressions
        Each means X > 0 when Y is None, else |X| > |Y|.
    chi : list
        The coefficients of chi, descending.
    """
    import sympy as sp

    d = nonnegative_int("delay", delay)
    if d > 1:
        raise InputError("delay", f"closed-form Jury conditions are derived for delay 0 and 1, got {d}")
    K, g1, g0, n1, n0, beta, z = sp.symbols("K g1 g0 n1 n0 beta z")
    chi = sp.Poly(sp.expand((z**2 + g1 * z + g0) * z ** (d + 1)
                            + (n1 * z + n0) * ((K + beta) * z - beta)), z)
    n = chi.degree()
    a = list(reversed(chi.all_coeffs()))  # ascending, a[n] = 1
    conds: list[tuple[Any, Any]] = [
        (sp.expand(chi.eval(1)), None),
        (sp.expand((-1) ** n * chi.eval(-1)), None),
        (a[n], a[0]),
    ]
    row = a
    while len(row) > 3:
        L = len(row)
        row = [sp.expand(row[0] * row[k] - row[L - 1] * row[L - 1 - k]) for k in range(L - 1)]
        conds.append((row[0], row[-1]))
    return (K, g1, g0, n1, n0, beta), conds, chi.all_coeffs()


_EPS = float(np.finfo(float).eps)

#: a polynomial as its terms: ``[[exponents of (K, g1, g0, n1, n0, beta)], integer coefficient]``
Terms = list


def _jury_terms(d: int) -> dict[str, Any]:
    """The Jury conditions of :func:`jury_conditions` as integer polynomial terms (JSON-safe).

    ``factors``: the boundary polynomials in K, each a list of coefficients
    (descending powers of K), each coefficient a polynomial in (g1, g0, n1,
    n0, beta); ``pairs``: each condition's ``(X, Y)`` as polynomials in
    (K, g1, g0, n1, n0, beta), ``Y`` None for ``X > 0``. ``chi`` has integer
    coefficients, and so has every Jury row built from it.
    """
    import sympy as sp

    syms, conds, _ = jury_conditions(d)
    K, params = syms[0], syms[1:]

    def terms(e: Any, gens: Sequence[Any]) -> Terms:
        return [[list(ex), int(c)] for ex, c in sp.Poly(e, *gens).terms()]

    factors = []
    for X, Y in conds:
        for e in ([X] if Y is None else [X - Y, X + Y]):
            if e.has(K):
                factors.append([terms(c, params) for c in sp.Poly(e, K).all_coeffs()])
    pairs = [[terms(X, syms), None if Y is None else terms(Y, syms)] for X, Y in conds]
    return {"factors": factors, "pairs": pairs}


def _valid_terms(doc: Any, d: int) -> bool:
    """Whether ``doc`` has the shape :func:`_jury_terms` writes for delay ``d`` (a cache file read back).

    chi has degree n = d + 3: the conditions are chi(1), (-1)^n chi(-1), |a_0| < 1 and the
    first-last pair of each of the d + 1 reduced rows, d + 4 in all.
    """
    def poly(p: Any, n: int) -> bool:
        return isinstance(p, list) and all(
            isinstance(t, list) and len(t) == 2 and isinstance(t[1], int) and isinstance(t[0], list)
            and len(t[0]) == n and all(isinstance(e, int) and e >= 0 for e in t[0]) for t in p)
    try:
        return (len(doc["pairs"]) == d + 4 and len(doc["factors"]) > 0
                and all(isinstance(f, list) and all(poly(c, 5) for c in f) for f in doc["factors"])
                and all(len(xy) == 2 and poly(xy[0], 6) and (xy[1] is None or poly(xy[1], 6))
                        for xy in doc["pairs"]))
    except (TypeError, KeyError):
        return False


def _evaluate(terms: Terms, values: Sequence[float]) -> float:
    """The polynomial ``terms`` at ``values``; 0 where its monomials cancel below their rounding.

    A coefficient that is zero for the exact parameters (chi(1) = 1 + g1 + g0
    of a plant with an integrator) evaluates to a few ulp of either sign from
    rounded ones; a Jury factor with that coefficient would get a spurious
    root near K = 0. A sum under 8 ulp of its monomials' magnitudes is zero.
    """
    parts = [c * math.prod(v**e for v, e in zip(values, ex)) for ex, c in terms]
    total = math.fsum(parts)
    return 0.0 if abs(total) <= 8 * _EPS * math.fsum(map(abs, parts)) else total


@functools.lru_cache(maxsize=None)
def _jury_numeric(d: int) -> tuple[list, list]:
    """The Jury factors (boundary polynomials in K) and conditions, as numeric functions.

    The terms come from :func:`_jury_terms` through the user's cache
    (:mod:`stabkit.disk_cache`, keyed by this file's source): a warm process
    evaluates them without importing sympy.
    """
    from ..disk_cache import cached_json

    doc = cached_json("jury", [d], [__file__], lambda: _jury_terms(d), validate=lambda v: _valid_terms(v, d))

    def factor(coeffs: list[Terms]) -> Any:
        return lambda *p: [_evaluate(c, p) for c in coeffs]

    def cond(X: Terms | None) -> Any:
        return None if X is None else (lambda *v: _evaluate(X, v))

    return [factor(f) for f in doc["factors"]], [(cond(X), cond(Y)) for X, Y in doc["pairs"]]


def closed_form_interval(J: float, b: float, T: float, B: float = 0.0, delay: int = 0,
                         operator: Any = None) -> list[tuple[float, float]]:
    """Stable K intervals (K > 0) from the sympy Jury conditions (d = 0, 1).

    The boundaries are the positive real roots of the Jury polynomials in K
    (affine for d = 0, at most quadratic for d = 1: closed form); the
    conditions themselves decide which intervals between them are stable.
    Independent of the frequency-sweep method of :func:`stability_boundary`.
    For d = 0, B = 0 and no operator it is Gil et al. (2004)'s closed form
    (module docstring).

    Parameters
    ----------
    J, b, T, B, operator
        As in :func:`characteristic_polynomial` ([kg m^2], [N m s/rad], [s],
        [N m s/rad]); no current loop, fractional delay or velocity filter.
    delay : int
        Computational delay d [samples]: 0 or 1.

    Returns
    -------
    list of (K_lo, K_hi)
        Stable stiffness intervals [N m/rad], ascending and merged where
        they touch (the first starts at 0 when small K are stable; the last
        ends at ``inf`` if the largest K tested is stable). Empty when no
        K > 0 stabilises the loop.

    Raises
    ------
    InputError
        ``delay > 1`` (no closed form), or a parameter out of range.

    Examples
    --------
    The bench, d = 0: the same limit as :func:`stability_boundary`'s sweep.

    >>> [(lo, round(hi, 4)) for lo, hi in closed_form_interval(1e-4, 2.5e-3, 2e-4)]
    [(0.0, 25.0209)]
    >>> round(stability_boundary(1e-4, 2.5e-3, 2e-4).K_max, 4)
    25.0209
    """
    J, b, T, B, d, op = _inputs(J, b, T, B, delay, operator)
    if d > 1:
        raise InputError("delay", f"closed-form boundary available for delay 0 and 1, got {d}")
    m_h, b_h, k_h = op
    num_g, den_g = zoh_plant(J + m_h, b + b_h, k_h, T)
    params = (float(den_g[1]), float(den_g[2]), float(num_g[0]), float(num_g[1]), B / T)
    factors, pairs = _jury_numeric(d)
    roots = []
    for fac in factors:
        co = np.array(fac(*params), dtype=float)
        co = np.trim_zeros(co, "f")
        if co.size < 2:
            continue
        for r in np.roots(co):
            if abs(r.imag) <= 1e-9 * abs(r) and r.real > 0:
                roots.append(float(r.real))
    edges = [0.0] + sorted(set(roots))

    def ok(K):
        for X, Y in pairs:
            x = X(K, *params)
            if Y is None:
                if not x > 0:
                    return False
            elif not abs(x) > abs(Y(K, *params)):
                return False
        return True

    out: list[tuple[float, float]] = []
    tests = [0.5 * (edges[i] + edges[i + 1]) for i in range(len(edges) - 1)]
    tests.append(2 * edges[-1] if len(edges) > 1 else 1.0)
    his = edges[1:] + [math.inf]
    for lo, hi, K in zip(edges, his, tests):
        if ok(K):
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi)
            else:
                out.append((lo, hi))
    return out


@functools.lru_cache(maxsize=None)
def stability_expression(delay: int = 0):
    """Closed-form stability boundary of the isolated device (k = 0), sympy.

    Symbols J, b, T (positive) and B (real); delta = bT/J appears through
    exp(T b/J).

    * d = 0: the Jury conditions are affine in K and K_max is the ``Min`` of
      the two upper bounds (z = -1: K < 2(1 + p)/(n1 - n0) - 2B/T; complex
      pair: 1 - a_0^2 + a_0 a_2 - a_1 > 0), p = e^{-delta}, n1, n0 the ZOH
      numerator. At B = 0 this is Gil et al. (2004)'s
      K < (b/T) delta (1 - p)/(1 - p - delta p) (binding for small delta)
      and the z = -1 bound. Which bounds are upper ones is fixed at B = 0;
      the expression holds while 1 + n1 B/T > 0 (B > ~ -2J/T). Evaluate it
      with high precision (``sympy.N(expr.subs(...), 30)``): in floating
      point the differences of exponentials cancel for small delta.
    * d = 1: the boundary polynomials of the Jury conditions are quadratic
      in K; a sympy ``Tuple`` of them (collected in K) is returned. K_max is
      the first of their positive roots where the conditions fail, which
      :func:`closed_form_interval` evaluates.

    Parameters
    ----------
    delay : int
        0 or 1.

    Returns
    -------
    sympy.Expr
        ``Min(...)`` for d = 0, ``Tuple`` of polynomials in K for d = 1.
    """
    import sympy as sp

    d = nonnegative_int("delay", delay)
    syms, conds, _ = jury_conditions(d)
    K, g1, g0, n1, n0, beta = syms
    J, b, T = sp.symbols("J b T", positive=True)
    B = sp.Symbol("B", real=True)
    z, Msym, Tsym, l1, l2 = derive_zoh()["symbols"]
    inum, iden, delta = derive_zoh()["integrator"]
    sub = {delta: b * T / J, Msym: J, Tsym: T}
    plant = {g1: iden[1].subs(sub), g0: iden[2].subs(sub), n1: inum[0].subs(sub),
             n0: inum[1].subs(sub), beta: B / T}
    if d == 0:
        # reference point to fix signs (B = 0, delta = 1e-2); exact arithmetic
        ref = {B: 0, J: 1, b: sp.Rational(1, 100), T: 1}
        bounds = []
        for X, Y in conds:
            if Y is None:
                es = [X]
            else:
                # |X| > |Y|  <=>  sgn(X) (X - Y) > 0 and sgn(X) (X + Y) > 0
                sgn = sp.sign(sp.N(X.subs(plant).subs(ref), 30))
                es = [sgn * (X - Y), sgn * (X + Y)]
            for e in es:
                if not e.has(K):
                    continue
                gam = sp.diff(e, K)
                alpha = e.subs(K, 0)
                # an upper bound when the coefficient of K is negative
                if sp.N(gam.subs(plant).subs(ref), 30) < 0:
                    bounds.append(sp.simplify((-alpha / gam).subs(plant)))
        return sp.Min(*bounds)
    factors = []
    for X, Y in conds:
        for e in ([X] if Y is None else [X - Y, X + Y]):
            if e.has(K):
                factors.append(sp.collect(sp.expand(e.subs(plant)), K))
    return sp.Tuple(*factors)


# ------------------------------------------------------------------ results

@dataclasses.dataclass(frozen=True)
class StabilityResult(Result):
    """Exact stability boundary of the sampled virtual wall in K.

    Attributes
    ----------
    K_max : float
        Upper end [N m/rad] of the first stable K interval (stable for
        K_min < K < K_max); 0 when no K > 0 stabilises the loop.
    K_min : float
        Lower end [N m/rad]: 0 when every small K > 0 is stable, > 0 when
        the loop needs some stiffness first, nan when never stable.
    crossing : str
        How stability is lost at K_max: ``"z=-1"`` (real pole through -1),
        ``"complex"`` (a complex pair), ``"z=1"``, or ``"none"``.
    theta_cross : float
        Angle of the crossing pole [rad/sample].
    omega_cross : float
        theta_cross / T [rad/s], the frequency of the growing oscillation.
    stabilizable : bool
        Some K > 0 makes the loop asymptotically stable.
    stable_near_zero : bool
        Every sufficiently small K > 0 is stable.
    verified : bool
        Poles checked: stable at K_max (1 - 1e-4), unstable at K_max (1 + 1e-4).
    K_max_closed_form : float
        The same bound from the sympy Jury conditions (d <= 1), else nan.
    stable_intervals : tuple of (float, float)
        Every stable K interval.
    J, b, T, B, delay, m_h, b_h, k_h
        The inputs.
    current_lag, fractional_delay, velocity_filter_hz
        The loop terms beyond the paper's (0, 0, None: the paper's loop).
    model : str
        What the loop includes, e.g. ``"d = 2, current loop 0.0001 s"``.
    """

    K_max: float
    K_min: float
    crossing: str
    theta_cross: float
    omega_cross: float
    stabilizable: bool
    stable_near_zero: bool
    verified: bool
    K_max_closed_form: float
    stable_intervals: tuple
    J: float
    b: float
    T: float
    B: float
    delay: int
    m_h: float
    b_h: float
    k_h: float
    current_lag: float = 0.0
    fractional_delay: float = 0.0
    velocity_filter_hz: float | None = None
    model: str = ""

    _units = {"K_max": "N m/rad", "K_min": "N m/rad", "theta_cross": "rad/sample",
              "omega_cross": "rad/s", "K_max_closed_form": "N m/rad", "J": "kg m^2",
              "b": "N m s/rad", "T": "s", "B": "N m s/rad", "delay": "samples",
              "m_h": "kg m^2", "b_h": "N m s/rad", "k_h": "N m/rad", "current_lag": "s",
              "fractional_delay": "s", "velocity_filter_hz": "Hz"}

    @property
    def operator(self) -> tuple[float, float, float]:
        """(m_h, b_h, k_h)."""
        return (self.m_h, self.b_h, self.k_h)

    def poles(self, K: float | None = None) -> np.ndarray:
        """Closed-loop poles at K (default K_max), with this result's loop.

        Parameters
        ----------
        K : float, optional
            Virtual stiffness [N m/rad]; ``None``: ``K_max`` (a pole on the
            unit circle when the boundary is finite).

        Returns
        -------
        ndarray of complex
            Roots of :func:`characteristic_polynomial` for the result's J, b,
            T, B, delay, operator, current lag, fractional delay and velocity
            filter.
        """
        K = self.K_max if K is None else K
        return closed_loop_poles(self.J, self.b, self.T, K, self.B, self.delay, self.operator,
                                 **_extras(self.current_lag, self.fractional_delay, self.velocity_filter_hz))

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Root locus for 0 < K < 1.2 K_max, the poles at K_max and the unit circle.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the locus (default: dots, blue while stable, red beyond K_max).

        Returns
        -------
        PlotHandle
            ``lines``: the locus.
        """
        ax = axes_or_new(ax, figsize=(5, 5))
        t = np.linspace(0, 2 * np.pi, 400)
        ax.plot(np.cos(t), np.sin(t), color="0.6", lw=0.8)
        Kref = self.K_max if self.K_max > 0 else 2 * max(self.b + self.B, self.b, 1e-12) / self.T
        lines = []
        for K in np.linspace(0, 1.2 * Kref, 120)[1:]:
            p = self.poles(K)
            style = merged({"marker": ".", "ls": "none", "ms": 1.5, "color": "C0" if K <= self.K_max else "C3"},
                           kwargs)
            lines += ax.plot(p.real, p.imag, **style)
        if self.K_max > 0:
            p = self.poles()
            ax.plot(p.real, p.imag, "x", color="k", ms=7, label=f"K_max = {self.K_max:.4g} N m/rad")
            ax.legend(loc="lower left", fontsize="small")
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.set_title(f"closed-loop poles, d = {self.delay}, B = {self.B:g} N m s/rad")
        return PlotHandle(ax, lines)


def stability_boundary(J: float, b: float, T: float, B: float = 0.0, delay: int = 0,
                       operator: Any = None, *, closed_form: bool = True, current_lag: float = 0.0,
                       fractional_delay: float = 0.0, velocity_filter_hz: float | None = None) -> StabilityResult:
    """Largest virtual stiffness K the sampled loop renders stably.

    Parameters
    ----------
    J : float
        Device inertia [kg m^2], > 0.
    b : float
        Device viscous damping [N m s/rad], >= 0.
    T : float
        Sampling period [s], > 0.
    B : float
        Virtual damping of the wall [N m s/rad] (paper eq. 1), any sign.
    delay : int
        Computational delay d [samples], >= 0.
    operator : object, mapping, (m_h, b_h, k_h) or None
        Linear passive operator in contact (hand mass, damping, stiffness).
    closed_form : bool
        Also evaluate the sympy Jury closed form (d <= 1) into
        ``K_max_closed_form`` (a cross-check; its first use costs about a
        second of sympy). False: ``K_max_closed_form = nan`` (e.g. for the
        hundreds of calls of a sweep's predictions).
    current_lag : float
        Time constant of the motor's current loop [s] (0: ideal torque source).
    fractional_delay : float
        Computational delay below one sample [s], 0 <= value < T.
    velocity_filter_hz : float or None
        First-order low-pass on the velocity estimate that B multiplies.

    Returns
    -------
    StabilityResult

    Notes
    -----
    chi(z) = A(z) + K C(z) (module docstring). Every K at which a pole is on
    the unit circle solves K = -A(e^{j theta})/C(e^{j theta}) real for some
    theta in (0, pi]; those K split (0, inf) into intervals of constant
    stability, which are classified with the closed-loop poles at their
    midpoints. Exact to the root-finding tolerance (~1e-14 relative in
    theta); cross-checked against the Jury closed form for d <= 1.
    References: Colgate & Schenkel 1997; Gil et al. 2004; Diolaiti et al.
    2006 (delay).

    Examples
    --------
    The paper's bench: stable a little above the passivity limit 2b/T = 25 N m/rad.

    >>> r = stability_boundary(1e-4, 2.5e-3, 2e-4)
    >>> round(r.K_max, 2)
    25.02
    """
    J, b, T, B, d, op = _inputs(J, b, T, B, delay, operator)
    extras = _extras(current_lag, fractional_delay, velocity_filter_hz)
    plant = _plant(J, b, T, d, op, extras)
    A, C = _polys(J, b, T, B, d, op, extras)
    cands = _crossings(A, C)
    ivals = _intervals(A, C, cands)
    if ivals:
        lo, hi, th = ivals[0]
        if not math.isfinite(hi):  # cannot happen: large K is always unstable
            raise AssertionError("stability_boundary: unbounded stable interval")
        K_max, K_min = hi, lo
        if th == math.pi:
            crossing = "z=-1"
        elif th == 0.0:
            crossing = "z=1"
        else:
            crossing = "complex"
        if A.size - 1 > _EIG_DEGREE:  # the crossing poles sit ~1e-8 off the circle: divide them out
            lo_, hi_ = K_max * (1 - 1e-4), K_max * (1 + 1e-4)
            verified = (_n_unstable(A, C, lo_, [_tracked_pole(A, C, K_max, th, lo_)]) == 0
                        and _n_unstable(A, C, hi_, [_tracked_pole(A, C, K_max, th, hi_)]) > 0)
        else:
            verified = (_rho(A, C, K_max * (1 - 1e-4)) < 1.0) and (_rho(A, C, K_max * (1 + 1e-4)) > 1.0)
        stabilizable, near0 = True, lo == 0.0
    else:
        K_max, K_min, crossing, th = 0.0, math.nan, "none", math.nan
        ks = [k for k, _ in cands]
        if A.size - 1 > _EIG_DEGREE:  # between the crossings: no pole on the circle to resolve
            ks = [0.5 * (x + y) for x, y in zip([0.0] + ks, ks)] + ([2.0 * ks[-1]] if ks else [])
        verified = not any(_stable_at(A, C, K) for K in ks + [1.0])
        stabilizable, near0 = False, False
    if d <= 1 and closed_form and plant.is_ideal:  # the Jury closed form is of the paper's loop
        cf = closed_form_interval(J, b, T, B, d, op)
        K_cf = cf[0][1] if cf else 0.0
    else:
        K_cf = math.nan
    return StabilityResult(
        K_max=float(K_max), K_min=float(K_min), crossing=crossing, theta_cross=float(th),
        omega_cross=float(th) / T, stabilizable=stabilizable, stable_near_zero=near0,
        verified=bool(verified), K_max_closed_form=float(K_cf),
        stable_intervals=tuple((float(a), float(c)) for a, c, _ in ivals),
        J=J, b=b, T=T, B=B, delay=d, m_h=op[0], b_h=op[1], k_h=op[2], current_lag=plant.current_lag,
        fractional_delay=plant.fractional_delay, velocity_filter_hz=plant.velocity_filter_hz, model=plant.describe(),
    )


def plant_stability_boundary(plant: LinearPlant, B: float = 0.0, *, closed_form: bool = True) -> StabilityResult:
    """:func:`stability_boundary` of a :class:`~stabkit.models.plant.LinearPlant`.

    Parameters
    ----------
    plant : LinearPlant
        The device's linear loop (e.g. ``LinearPlant.of(device, motor, brake)``);
        its operator stiffness ``k`` is passed as ``k_h``.
    B : float
        Virtual damping of the wall [N m s/rad].
    closed_form : bool
        As in :func:`stability_boundary`.

    Returns
    -------
    StabilityResult
    """
    return stability_boundary(plant.J, plant.b, plant.T, B, plant.delay, (0.0, 0.0, plant.k), closed_form=closed_form,
                              **_extras(plant.current_lag, plant.fractional_delay, plant.velocity_filter_hz))


@dataclasses.dataclass(frozen=True)
class StabilityRegion(Result):
    """Stable (K, B) region: K_min(B) < K < K_max(B) for each B.

    Attributes
    ----------
    B : ndarray
        Virtual damping values [N m s/rad].
    K_max, K_min : ndarray
        Bounds of the first stable K interval [N m/rad] (0 and nan where
        no K stabilises).
    crossing : tuple of str
        Crossing type at each K_max.
    J, b, T, delay, m_h, b_h, k_h
        The inputs.
    """

    B: np.ndarray
    K_max: np.ndarray
    K_min: np.ndarray
    crossing: tuple
    J: float
    b: float
    T: float
    delay: int
    m_h: float
    b_h: float
    k_h: float

    _units = {"J": "kg m^2", "b": "N m s/rad", "T": "s", "delay": "samples",
              "m_h": "kg m^2", "b_h": "N m s/rad", "k_h": "N m/rad"}

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Stable region in the (B, K) plane with 2(b+B)/T and the passivity line.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the exact boundary K_max(B).

        Returns
        -------
        PlotHandle
            ``lines``: the exact boundary.
        """
        ax = axes_or_new(ax, figsize=(6, 4))
        lo = np.where(np.isfinite(self.K_min), self.K_min, 0.0)
        ok = self.K_max > 0
        ax.fill_between(self.B, np.where(ok, lo, np.nan), np.where(ok, self.K_max, np.nan),
                        color="C0", alpha=0.3, label="stable (exact)")
        lines = ax.plot(self.B, np.where(ok, self.K_max, np.nan), **merged({"color": "C0"}, kwargs))
        ax.plot(self.B, 2 * (self.b + self.B) / self.T, "--", color="C1", lw=1,
                label="2(b+B)/T")
        pas = 2 * (self.b - np.abs(self.B)) / self.T
        ax.plot(self.B, np.where(pas > 0, pas, np.nan), ":", color="C2", lw=1.2,
                label="passivity 2(b-|B|)/T")
        ax.set_xlabel("B [N m s/rad]")
        ax.set_ylabel("K [N m/rad]")
        ax.set_ylim(bottom=0)
        ax.set_title(f"stable (K, B) region, d = {self.delay}")
        ax.legend(fontsize="small")
        return PlotHandle(ax, lines)


def stability_region(J: float, b: float, T: float, B_values: Sequence[float], delay: int = 0,
                     operator: Any = None, **extras: Any) -> StabilityRegion:
    """K_max(B) and K_min(B) over ``B_values`` (see :func:`stability_boundary`).

    Parameters
    ----------
    J, b, T, delay, operator
        As in :func:`stability_boundary`.
    B_values : sequence of float
        Virtual dampings [N m s/rad].
    **extras
        ``current_lag``, ``fractional_delay``, ``velocity_filter_hz`` as in
        :func:`stability_boundary`.

    Returns
    -------
    StabilityRegion
    """
    Bs = np.atleast_1d(np.asarray(B_values, dtype=float)).ravel()
    if Bs.size == 0:
        raise InputError("B_values", "expected at least one value")
    if not np.all(np.isfinite(Bs)):
        raise InputError("B_values", "values must be finite")
    res = [stability_boundary(J, b, T, float(B_), delay, operator, **extras) for B_ in Bs]
    r0 = res[0]
    return StabilityRegion(
        B=Bs, K_max=np.array([r.K_max for r in res]), K_min=np.array([r.K_min for r in res]),
        crossing=tuple(r.crossing for r in res), J=r0.J, b=r0.b, T=r0.T, delay=r0.delay,
        m_h=r0.m_h, b_h=r0.b_h, k_h=r0.k_h,
    )
