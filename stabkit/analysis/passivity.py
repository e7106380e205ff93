"""Passivity of a sampled-data virtual environment (Colgate & Schenkel 1997).

The device is an inertia with physical damping ``b`` driven through a ZOH by
a discrete environment.  With the stabkit sign convention the torque applied
to the shaft is ``tau = -z^{-d} H(z) theta*`` (``theta*`` the sampled
position, ``d`` samples of computational delay).  Colgate & Schenkel (1997,
"Passivity of a class of sampled-data systems: application to haptic
interfaces", eq. 15) show that the port the operator sees is passive if and
only if

    b >= (T/2) Re{(1 - e^{-j theta}) e^{-j d theta} H(e^{j theta})} / (1 - cos theta)

for every ``0 < theta = omega T <= pi``.  The right-hand side, maximised over
``theta``, is :func:`colgate_schenkel`'s ``b_min``.  For the spring-damper
wall ``H = K + B (1 - z^{-1}) / T`` and ``d = 0`` it reduces to the paper's
eq. (1), ``b > K T / 2 + |B|``; :func:`wall_b_min` gives the closed form for
any delay (a polynomial in cos theta; its sympy derivation is
:func:`wall_passivity_expression`), and :func:`passive_K_max` inverts it.

With a current loop (``Motor.current_lag``) or a computational delay below
one sample (``Device.fractional_delay``) the shaft torque is no longer the
held command and this condition is not exact: the keywords
``current_lag`` and ``fractional_delay`` of every function here switch to
the exact density of :mod:`stabkit.analysis.passivity_lag` (and
``velocity_filter_hz`` to a low-passed velocity in the wall); at their
defaults the functions are the closed forms above, unchanged.

Equality ``b == b_min`` is counted as passive (the port is then lossless at
the worst frequency; paper sec. 4.2 calls ``k_lim = 2 b / T`` the *maximal*
passive stiffness), with a relative tolerance ``PASSIVE_RTOL = 1e-9`` for
rounding.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any, Optional

import numpy as np
from numpy.polynomial import chebyshev as _cheb
from numpy.polynomial import polynomial as _poly

from .._checks import as_float, nonnegative, positive
from ._delay import delay_samples
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result
from ._roots import cheb_real_roots
from .transfer import TFLike, as_tf, split_gain

__all__ = [
    "PassivityResult",
    "colgate_schenkel",
    "passivity_function",
    "wall_passivity_expression",
    "wall_polynomials",
    "wall_b_min",
    "passive_K_range",
    "passive_K_max",
    "passive_B_range",
    "k_lim",
]

# A pole this close to (or beyond) the unit circle makes the environment
# marginally stable or unstable: no physical damping makes it passive.
_UNIT_CIRCLE_TOL = 1e-10
# A zero this close to such a pole is taken as cancelling it.
_CANCEL_TOL = 1e-7
# ``passive`` is decided as b >= b_min (1 - PASSIVE_RTOL): b_min is computed
# to floating-point precision, so a damping exactly at the bound (e.g.
# b + B_brake = T K / 2 from brake_damping_min) must not flip on rounding.
PASSIVE_RTOL = 1e-9


# ---------------------------------------------------------------------------
# Result object
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PassivityResult(Result):
    """Colgate-Schenkel passivity bound of a sampled-data environment.

    Attributes
    ----------
    b_min : float
        Smallest physical damping making the port passive [N m s/rad]
        (``inf`` when no damping does, see ``note``).
    theta_worst : float
        Normalised frequency ``omega T`` where the bound is reached
        [rad/sample]; ``0.0`` when the supremum is the limit ``theta -> 0``.
    omega_worst : float
        ``theta_worst / T`` [rad/s].
    passive : bool or None
        ``b >= b_min (1 - 1e-9)`` when ``b`` was given, else ``None``.
    b : float or None
        The physical damping that was checked [N m s/rad].
    margin : float or None
        ``b - b_min`` [N m s/rad] when ``b`` was given.
    T : float
        Sampling period [s].
    delay : int
        Samples of computational delay ``d``.
    note : str
        Why ``b_min`` is infinite (unstable or marginally stable ``H``,
        negative static stiffness), else empty.
    current_lag : float
        Current-loop time constant of the torque path [s] (0: ideal).
    fractional_delay : float
        Delay below one sample [s].
    model : str
        ``"ideal torque source"`` (Colgate & Schenkel 1997) or the current
        loop and fractional delay of :mod:`stabkit.analysis.passivity_lag`.
    theta : ndarray
        Grid of ``omega T`` in (0, pi] used for the search (for plotting).
    values : ndarray
        The Colgate-Schenkel function on ``theta`` [N m s/rad].
    """

    b_min: float
    theta_worst: float
    omega_worst: float
    passive: Optional[bool]
    b: Optional[float]
    margin: Optional[float]
    T: float
    delay: int
    note: str = ""
    current_lag: float = 0.0
    fractional_delay: float = 0.0
    model: str = "ideal torque source"
    theta: np.ndarray = dataclasses.field(default=None, compare=False, repr=False)
    values: np.ndarray = dataclasses.field(default=None, compare=False, repr=False)

    _units = {
        "b_min": "N m s/rad",
        "theta_worst": "rad/sample",
        "omega_worst": "rad/s",
        "b": "N m s/rad",
        "margin": "N m s/rad",
        "T": "s",
        "delay": "samples",
        "current_lag": "s",
        "fractional_delay": "s",
    }

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Draw the Colgate-Schenkel function over omega and the line ``b``.
        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the Colgate-Schenkel function.

        Returns
        -------
        PlotHandle
            ``lines``: the Colgate-Schenkel function.
        """
        ax = axes_or_new(ax)
        omega = np.asarray(self.theta) / self.T
        lines = ax.semilogx(omega, self.values, **merged(
            {"label": r"$\frac{T}{2}\,\mathrm{Re}\{(1-e^{-j\omega T})G\}/(1-\cos\omega T)$"}, kwargs))
        if math.isfinite(self.b_min):
            ax.axhline(self.b_min, color="C1", ls="--", label=f"b_min = {self.b_min:.4g}")
            if self.omega_worst > 0:
                ax.plot([self.omega_worst], [self.b_min], "o", color="C1")
        if self.b is not None:
            ax.axhline(self.b, color="C2", label=f"b = {self.b:.4g}")
        ax.set_xlabel(r"$\omega$ [rad/s]")
        ax.set_ylabel("damping [N m s/rad]")
        title = "Colgate-Schenkel passivity bound" if self.model == "ideal torque source" else f"passivity bound, {self.model}"
        ax.set_title(title + (f" ({self.note})" if self.note else ""))
        ax.legend(loc="best", fontsize="small")
        return PlotHandle(ax, lines)


# ---------------------------------------------------------------------------
# General H(z): numerical search
# ---------------------------------------------------------------------------
def passivity_function(num: np.ndarray, den: np.ndarray, T: float, delay: int, theta: np.ndarray) -> np.ndarray:
    """The Colgate-Schenkel function at ``theta = omega T`` (0 < theta <= pi).

    With ``G = z^{-d} H`` and ``1 - e^{-j theta} = 2 j sin(theta/2) e^{-j theta/2}``
    the ratio of Colgate & Schenkel (1997) is rewritten without cancellation as

        (T/2) [Re G(e^{j theta}) - cot(theta/2) Im G(e^{j theta})],

    which is accurate down to small ``theta``.

    Parameters
    ----------
    num, den : ndarray
        ``H(z)`` in descending powers of ``z``.
    T : float
        Sampling period [s].
    delay : int
        Samples of delay ``d``.
    theta : ndarray
        Normalised frequencies [rad/sample], all in (0, pi].

    Returns
    -------
    ndarray
        Values [N m s/rad].
    """
    theta = np.asarray(theta, dtype=float)
    z = np.exp(1j * theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        G = np.polyval(num, z) / np.polyval(den, z) * np.exp(-1j * delay * theta)
        half = 0.5 * theta
        return 0.5 * T * (G.real - np.cos(half) / np.sin(half) * G.imag)


def _cancel_on_circle(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove pole-zero pairs that sit on/near/outside the unit circle."""
    poles = list(np.roots(den))
    zeros = list(np.roots(num)) if num.size > 1 else []
    changed = False
    for p in list(poles):
        if abs(p) < 1.0 - 1e-6:
            continue
        if not zeros:
            break
        dist = [abs(zz - p) for zz in zeros]
        i = int(np.argmin(dist))
        if dist[i] <= _CANCEL_TOL * max(1.0, abs(p)):
            poles.remove(p)
            zeros.pop(i)
            changed = True
    if not changed:
        return num, den
    new_num = num[0] * np.real(np.poly(zeros)) if zeros else np.array([num[0]])
    new_den = den[0] * np.real(np.poly(poles)) if poles else np.array([den[0]])
    return np.atleast_1d(new_num), np.atleast_1d(new_den)


def _grid(poles: np.ndarray, n: int) -> np.ndarray:
    """Dense grid in (0, pi]: uniform, log-spaced near 0, clustered near poles."""
    parts = [
        np.linspace(0.0, math.pi, n + 1)[1:],
        np.geomspace(1e-7, math.pi / n, 64),
    ]
    offsets = np.geomspace(1e-3, 1e3, 61)
    for p in poles:
        r = abs(p)
        if r < 0.5:
            continue
        w = max(abs(1.0 - r), 1e-9)
        phi = abs(float(np.angle(p)))
        parts.append(phi + w * np.concatenate([-offsets, [0.0], offsets]))
    th = np.concatenate(parts)
    th = th[(th > 0.0) & (th <= math.pi)]
    th = np.append(th, math.pi)
    return np.unique(th)


def colgate_schenkel(
    H: TFLike,
    T: float,
    delay: int = 0,
    b: Optional[float] = None,
    n_grid: Optional[int] = None,
    *,
    current_lag: float = 0.0,
    fractional_delay: float = 0.0,
) -> PassivityResult:
    """Smallest physical damping for which the sampled-data port is passive.

    Computes (Colgate & Schenkel 1997, eq. 15; the paper's eq. 1 is the
    spring-damper special case)

        b_min = sup_{0 < theta <= pi} (T/2) Re{(1 - e^{-j theta}) e^{-j d theta} H(e^{j theta})} / (1 - cos theta)

    on a dense grid (uniform, log-spaced near 0, clustered around the angles
    of poles near the unit circle, ``theta = pi`` included), refines the best
    grid maxima with a bounded scalar search, and adds the analytic limit
    ``theta -> 0``, ``T (G(1)/2 - G'(1))`` with ``G = z^{-d} H`` (Taylor
    expansion of the numerator to second order; ``G'(1)`` from polynomial
    derivatives of ``H``).

    ``b_min`` is ``inf`` (and ``passive`` False) when

    * ``H`` has a pole on or outside the unit circle that no zero cancels
      (unstable or marginally stable environment: its port impedance is not
      positive real; treated conservatively even where the ratio stays
      bounded, e.g. a simple pole at ``z = -1``);
    * the static stiffness ``H(1)`` is negative: a negative spring stores
      negative energy, which no damping compensates for slow motions (the
      frequency-domain ratio alone would miss this; positive-real impedances
      need non-negative residues at ``s = 0``).

    Parameters
    ----------
    H : control.TransferFunction or (num, den)
        Environment impedance ``H(z)``, descending powers of ``z``
        (``tau = -H theta*``).
    T : float
        Sampling period [s].
    delay : int, optional
        Samples of computational delay ``d`` (``z^{-d}`` in series with H).
    b : float, optional
        Physical damping of the device [N m s/rad] to check.
    n_grid : int, optional
        Number of uniform grid points (default ``max(8192, 256 (d + n))``).
    current_lag : float, optional
        Current-loop time constant ``1/a`` of the motor [s] (``Motor.current_lag``).
    fractional_delay : float, optional
        Computational delay below one sample [s] (``Device.fractional_delay``).
        With either non-zero the held command is not the shaft torque and the
        bound is the exact one of :mod:`stabkit.analysis.passivity_lag`
        (``b`` is then all viscous damping on the shaft); at 0, 0 this
        function is exactly Colgate & Schenkel's.

    Returns
    -------
    PassivityResult

    Raises
    ------
    InputError
        Bad ``T``, ``delay``, ``b``, ``H``, ``current_lag`` or ``fractional_delay``.
    """
    T = positive("T", T)
    d = delay_samples(delay)
    if b is not None:
        b = nonnegative("b", b)
    ideal = current_lag == 0 and fractional_delay == 0
    if not ideal:
        from .passivity_lag import check_path

        T, current_lag, fractional_delay = check_path(T, current_lag, fractional_delay)
    num, den = as_tf(H, T)
    # b_min is linear in H (with a lag positively homogeneous, and g >= 0): search with
    # unit-scale coefficients, scale the bound back by g
    num, den, g = split_gain(num, den)
    num, den = _cancel_on_circle(num, den)
    poles = np.roots(den) if den.size > 1 else np.zeros(0, dtype=complex)
    n = int(n_grid) if n_grid is not None else max(8192, 256 * (d + den.size))
    n = max(n, 16)
    theta = _grid(poles, n)
    values = passivity_function(num, den, T, d, theta)

    note = ""
    bad = [p for p in poles if abs(p) >= 1.0 - _UNIT_CIRCLE_TOL]
    if bad:
        p = bad[0]
        where = "on" if abs(abs(p) - 1.0) <= 1e-8 else "outside"
        note = f"H(z) has a pole {where} the unit circle (z = {complex(p):.6g})"
    else:
        n1, d1 = np.polyval(num, 1.0), np.polyval(den, 1.0)
        H1 = n1 / d1
        scale = np.sum(np.abs(num)) / abs(d1)
        if H1 < -1e-12 * scale:
            note = f"negative static stiffness H(1) = {g * H1:.6g} N m/rad"

    if note:
        b_min, theta_w = math.inf, 0.0
    else:
        if ideal:
            b_min, theta_w = _sup(num, den, T, d, theta, values)
        else:  # the exact density with a current loop / fractional delay (its own grid)
            from .passivity_lag import lag_b_min

            b_min, theta_w, theta, values = lag_b_min(num, den, T, d, current_lag, fractional_delay, n_grid)
        with np.errstate(over="ignore"):
            b_min = g * b_min  # beyond 1.8e308 it is inf: no finite damping suffices, which is true
    with np.errstate(over="ignore"):
        values = g * values

    passive = None if b is None else bool(b >= b_min - PASSIVE_RTOL * abs(b_min))
    margin = None if b is None else float(b - b_min)
    theta.setflags(write=False)
    values.setflags(write=False)
    return PassivityResult(
        b_min=float(b_min),
        theta_worst=float(theta_w),
        omega_worst=float(theta_w / T),
        passive=passive,
        b=b,
        margin=margin,
        T=T,
        delay=d,
        note=note,
        current_lag=float(current_lag),
        fractional_delay=float(fractional_delay),
        model=_model(current_lag, fractional_delay),
        theta=theta,
        values=values,
    )


def _model(current_lag: float, fractional_delay: float) -> str:
    if current_lag == 0 and fractional_delay == 0:
        return "ideal torque source"
    from .passivity_lag import torque_model

    return torque_model(current_lag, fractional_delay)


def cs_limit0(num: np.ndarray, den: np.ndarray, T: float, d: int) -> float:
    """Limit ``theta -> 0`` of :func:`passivity_function`: ``T (G(1)/2 - G'(1))``, ``G = z^{-d} H``.

    Parameters
    ----------
    num, den : ndarray
        ``H(z)``, descending powers of ``z`` (``den(1) != 0``).
    T : float
        Sampling period [s].
    d : int
        Samples of delay.

    Returns
    -------
    float
        [N m s/rad].
    """
    num, den = np.asarray(num, float), np.asarray(den, float)
    n1, d1 = np.polyval(num, 1.0), np.polyval(den, 1.0)
    dn1 = np.polyval(np.polyder(num), 1.0) if num.size > 1 else 0.0
    dd1 = np.polyval(np.polyder(den), 1.0) if den.size > 1 else 0.0
    H1 = n1 / d1
    dH1 = (dn1 * d1 - n1 * dd1) / d1**2
    g1 = dH1 - d * H1
    return T * (0.5 * H1 - g1)


def _sup(num, den, T, d, theta, values) -> tuple[float, float]:
    """Supremum of the Colgate-Schenkel function (grid + refinement + theta->0)."""
    limit0 = cs_limit0(num, den, T, d)

    v = np.where(np.isfinite(values), values, -np.inf)
    best_i = int(np.argmax(v))
    best, best_t = float(v[best_i]), float(theta[best_i])

    # local maxima of the grid, best few refined by a bounded scalar search
    m = v.size
    left = np.concatenate([[-np.inf], v[:-1]])
    right = np.concatenate([v[1:], [-np.inf]])
    idx = np.nonzero((v >= left) & (v >= right))[0]
    idx = idx[np.argsort(v[idx])[::-1][:8]]

    def neg(t: float) -> float:
        val = passivity_function(num, den, T, d, np.array([t]))[0]
        return -val if np.isfinite(val) else math.inf

    for i in idx:
        lo = theta[i - 1] if i > 0 else 0.5 * theta[0]
        hi = theta[i + 1] if i < m - 1 else math.pi
        if hi <= lo:
            continue
        from scipy.optimize import minimize_scalar  # deferred: scipy.optimize costs ~0.25 s to import

        res = minimize_scalar(neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
        if res.success and -res.fun > best:
            best, best_t = float(-res.fun), float(res.x)
    if limit0 > best:
        best, best_t = float(limit0), 0.0
    return best, best_t


# ---------------------------------------------------------------------------
# Spring-damper wall: closed forms from a sympy derivation
# ---------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def wall_passivity_expression(d: int):
    """Colgate-Schenkel ratio of the delayed wall as a polynomial in c = cos(theta).

    For ``G = z^{-d} (K + B (1 - z^{-1}) / T)`` the numerator
    ``Re{(1 - e^{-j theta}) G}`` is
    ``K [cos(d theta) - cos((d+1) theta)] + (B/T) [cos(d theta) - 2 cos((d+1) theta) + cos((d+2) theta)]``;
    writing ``cos(n theta) = T_n(c)`` (Chebyshev) it is a polynomial in ``c``
    divisible by ``1 - c``, so the ratio of Colgate & Schenkel (1997)

        (T/2) [K p_d(c) + (B/T) q_d(c)],  deg p_d = d, deg q_d = d + 1,

    is a polynomial.  ``d = 0`` gives ``K T/2 - B c`` (max ``K T/2 + |B|``,
    paper eq. 1); ``d = 1`` gives ``(T/2)[K (2c + 1) + (B/T)(2 - 4 c^2)]``.

    The numeric functions of this module use the same polynomials from
    :func:`wall_polynomials` (exact integer arithmetic in numpy, no sympy);
    the tests check that both derivations agree.

    Parameters
    ----------
    d : int
        Samples of delay.

    Returns
    -------
    sympy.Expr
        Expanded polynomial in the symbols ``K, B, T, c`` (all real).
    """
    import sympy as sp  # deferred: only the report and the docs need the symbolic form

    d = delay_samples(d)
    K, B, T, c = sp.symbols("K B T c", real=True)
    Tn = lambda k: sp.chebyshevt(k, c)  # noqa: E731
    numer = K * (Tn(d) - Tn(d + 1)) + B / T * (Tn(d) - 2 * Tn(d + 1) + Tn(d + 2))
    quo, rem = sp.div(sp.expand(numer), 1 - c, c)
    if sp.simplify(rem) != 0:  # pragma: no cover - guaranteed by theta -> 0 behaviour
        raise AssertionError("numerator not divisible by 1 - c")
    return sp.expand(T / 2 * quo)


@functools.lru_cache(maxsize=None)
def wall_polynomials(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of p_d and q_d of :func:`wall_passivity_expression`, descending in c.

    Computed numerically: Chebyshev polynomials ``T_n`` in the power basis
    and division by ``1 - c``, all in integers that floats hold exactly for
    the delays of practice (coefficients of ``T_n`` stay below 2^53 up to
    n ~ 40).

    Parameters
    ----------
    d : int
        Samples of delay.

    Returns
    -------
    p, q : ndarray
        ``p`` of degree d, ``q`` of degree d + 1 (read-only).
    """
    d = delay_samples(d)
    Tn = [_cheb.cheb2poly([0.0] * n + [1.0]) for n in range(d + 3)]  # ascending powers of c

    def over_one_minus_c(numer: np.ndarray) -> np.ndarray:
        quo, rem = _poly.polydiv(numer, np.array([1.0, -1.0]))
        if np.any(np.abs(rem) > 1e-9 * max(1.0, float(np.max(np.abs(numer))))):  # pragma: no cover
            raise AssertionError("numerator not divisible by 1 - c")
        return np.round(quo)[::-1]  # integers; descending

    p = over_one_minus_c(_poly.polysub(Tn[d], Tn[d + 1]))
    q = over_one_minus_c(_poly.polyadd(_poly.polysub(Tn[d], 2.0 * Tn[d + 1]), Tn[d + 2]))
    p, q = _pad(p, d + 1), _pad(q, d + 2)
    p.setflags(write=False)
    q.setflags(write=False)
    return p, q


@functools.lru_cache(maxsize=None)
def _wall_cheb(d: int) -> tuple[np.ndarray, np.ndarray]:
    """p_d and q_d in the Chebyshev basis (ascending): ``p_d = T_0 + 2 sum_{k=1..d} T_k``, ``q_d = -2 T_{d+1}``.

    The same polynomials as :func:`wall_polynomials`, whose power-basis
    coefficients grow like 2^d: evaluated and solved in that basis they lose
    all precision from d ~ 35. In the Chebyshev basis the coefficients are
    O(1) and root finding on [-1, 1] stays well conditioned for any delay.
    (From ``cos(d t) - cos((d+1) t) = (1 - cos t)(1 + 2 sum_{k<=d} cos k t)``
    less a telescoping remainder; checked against :func:`wall_polynomials`
    in the tests.)
    """
    p = np.zeros(d + 2)
    p[0] = 1.0
    p[1:d + 1] = 2.0
    q = np.zeros(d + 2)
    q[d + 1] = -2.0
    return p, q


def _real_roots_in(P: _cheb.Chebyshev, lo: float = -1.0, hi: float = 1.0) -> np.ndarray:
    """Real parts of (nearly) real roots of a Chebyshev series, inside [lo, hi]."""
    c = np.asarray(P.coef, float)
    big = np.max(np.abs(c)) if c.size else 0.0
    if not big > 0:
        return np.zeros(0)
    nz = np.nonzero(np.abs(c) > 1e-13 * big)[0]  # negligible top terms only carry spurious roots
    c = c[:nz[-1] + 1]
    if c.size <= 1:
        return np.zeros(0)
    if c.size > 61:  # long delays: companion eigenvalues would cost O(deg^3), seconds to minutes
        r = cheb_real_roots(c)
        return np.clip(r[(r >= lo - 1e-12) & (r <= hi + 1e-12)], lo, hi)
    r = _cheb.chebroots(c)
    r = r[np.isfinite(r)]
    r = r[np.abs(r.imag) <= 1e-6 * np.maximum(1.0, np.abs(r))].real
    return np.clip(r[(r >= lo - 1e-12) & (r <= hi + 1e-12)], lo, hi)


def _poly_max(P: _cheb.Chebyshev) -> tuple[float, float]:
    """Maximum of a polynomial on [-1, 1] and where: endpoints and stationary points.

    Extra candidate points can only be harmless (they lie in [-1, 1]), so
    nearly-real roots of the derivative are kept generously.
    """
    cand = np.concatenate([[-1.0, 1.0], _real_roots_in(P.deriv())])
    vals = P(cand)
    i = int(np.argmax(vals))
    return float(vals[i]), float(cand[i])


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    return np.concatenate([np.zeros(n - a.size), a])


def _velocity(T: float, velocity_filter_hz: Optional[float]):
    from .passivity_lag import velocity_tf

    return velocity_tf(T, velocity_filter_hz)


def _wall_H(K: float, B: float, T: float, velocity_filter_hz: Optional[float]):
    """``H = K + B V(z)`` as (num, den)."""
    nv, dv = _velocity(T, velocity_filter_hz)
    return _poly_add(K * dv, B * nv), dv


def _wall_interval(b, H0, H1, H0_zero: bool, T, d, current_lag, fractional_delay):
    """Passive ``p`` of ``H0 + p H1`` on the exact density (None if empty).

    ``b = 0`` with a lag or a fractional delay: only ``H = 0`` is passive
    (the intersample term ``S/(4b)`` is infinite otherwise).
    """
    from .passivity_lag import check_path, lag_param_interval

    T, lag, tf = check_path(T, current_lag, fractional_delay)
    if b == 0 and (lag > 0 or tf > 0):
        return (0.0, 0.0) if H0_zero else None
    lo, hi = lag_param_interval(H0, H1, b, T, d, lag, tf)
    return None if math.isnan(lo) else (lo, hi)


def _poly_add(a: np.ndarray, c: np.ndarray) -> np.ndarray:
    n = max(a.size, c.size)
    return _pad(np.asarray(a, float), n) + _pad(np.asarray(c, float), n)


def _is_ideal(current_lag, fractional_delay, velocity_filter_hz) -> bool:
    return current_lag == 0 and fractional_delay == 0 and velocity_filter_hz is None


def wall_b_min(K: float, B: float, T: float, delay: int = 0, *, current_lag: float = 0.0,
               fractional_delay: float = 0.0, velocity_filter_hz: Optional[float] = None) -> float:
    """Colgate-Schenkel damping bound of the spring-damper wall, closed form.

    ``b_min = max_{c in [-1, 1]} (T/2) [K p_d(c) + (B/T) q_d(c)]`` with the
    polynomials of :func:`wall_passivity_expression` (Colgate & Schenkel
    1997), maximised exactly over the endpoints and the real roots of the
    derivative.  ``d = 0``: ``K T/2 + |B|`` (paper eq. 1); ``d = 1`` and
    ``B = 0``: ``3 K T / 2``.  A negative ``K`` gives ``inf`` (active spring,
    see :func:`colgate_schenkel`).

    Parameters
    ----------
    K : float
        Virtual stiffness [N m/rad].
    B : float
        Virtual damping [N m s/rad] (backward difference; may be negative).
    T : float
        Sampling period [s].
    delay : int, optional
        Samples of delay ``d``.
    current_lag : float, optional
        Current-loop time constant of the motor [s] (0: ideal torque source).
    fractional_delay : float, optional
        Computational delay below one sample [s], ``0 <= t_f < T``.
    velocity_filter_hz : float, optional
        First-order low-pass on the wall's velocity estimate [Hz] (as
        :func:`stabkit.simulation.simulate`): ``B V(z)`` with
        :func:`stabkit.analysis.passivity_lag.velocity_tf` instead of the
        backward difference.  With any of these three set the exact density
        of :mod:`stabkit.analysis.passivity_lag` is used (``b`` is then all
        viscous damping on the shaft); at their defaults the closed form.

    Returns
    -------
    float
        ``b_min`` [N m s/rad].
    """
    K = as_float("K", K)
    B = as_float("B", B)
    T = positive("T", T)
    d = delay_samples(delay)
    if K < 0:
        return math.inf
    if not _is_ideal(current_lag, fractional_delay, velocity_filter_hz):
        from .passivity_lag import check_path, lag_b_min

        T, lag, tf = check_path(T, current_lag, fractional_delay)
        return float(lag_b_min(*_wall_H(K, B, T, velocity_filter_hz), T, d, lag, tf)[0])
    p, q = _wall_cheb(d)
    return _poly_max(_cheb.Chebyshev(0.5 * T * K * p + 0.5 * B * q))[0]  # (T/2) [K p + (B/T) q]


def _linear_interval(A: _cheb.Chebyshev, R: _cheb.Chebyshev) -> Optional[tuple[float, float]]:
    """Interval {x : x A(c) <= R(c) for all c in [-1, 1]} (None if empty).

    Upper end: inf of R/A where A > 0; lower end: sup of R/A where A < 0.
    Both are reached at c = +-1, at stationary points of R/A (roots of
    R'A - R A') or as limits at roots of A (where R must be >= 0).
    """
    tolA = 1e-12 * max(float(np.max(np.abs(A.coef))), 1e-300)
    tolR = 1e-12 * max(float(np.max(np.abs(R.coef))), 1e-300)
    dA, dR = A.deriv(), R.deriv()
    cand = np.concatenate([[-1.0, 1.0], _real_roots_in(dR * A - R * dA)])
    lo, hi = -math.inf, math.inf
    for c in cand:
        a, r = A(c), R(c)
        if a > tolA:
            hi = min(hi, r / a)
        elif a < -tolA:
            lo = max(lo, r / a)
        elif r < -tolR:
            return None
    for c0 in _real_roots_in(A):
        r = R(c0)
        if r < -tolR:
            return None  # 0 * x <= r < 0 at c0: impossible
        if abs(r) <= tolR:  # removable: limit of R/A is R'/A'
            a1 = dA(c0)
            if abs(a1) > tolA:
                L = dR(c0) / a1
                sides = []
                if c0 < 1.0:
                    sides.append(np.sign(a1))  # sign of A just right of c0
                if c0 > -1.0:
                    sides.append(-np.sign(a1))  # just left
                if any(s > 0 for s in sides):
                    hi = min(hi, L)
                if any(s < 0 for s in sides):
                    lo = max(lo, L)
    if lo > hi:
        return None
    return float(lo), float(hi)


def passive_K_range(b: float, B: float, T: float, delay: int = 0, *, current_lag: float = 0.0,
                    fractional_delay: float = 0.0,
                    velocity_filter_hz: Optional[float] = None) -> tuple[float, float]:
    """Interval of stiffnesses ``K >= 0`` for which the wall (K, B, d) is passive.

    The condition ``(T/2)(K p_d(c) + (B/T) q_d(c)) <= b`` for all ``c`` in
    [-1, 1] (Colgate & Schenkel 1997, see :func:`wall_passivity_expression`)
    is linear in ``K`` for each ``c``, so the passive stiffnesses form an
    interval, solved exactly on the polynomial structure.

    Parameters
    ----------
    b : float
        Physical damping [N m s/rad].
    B : float
        Virtual damping [N m s/rad].
    T : float
        Sampling period [s].
    delay : int, optional
        Samples of delay ``d``.
    current_lag : float, optional
        Current-loop time constant of the motor [s] (0: ideal torque source).
    fractional_delay : float, optional
        Computational delay below one sample [s], ``0 <= t_f < T``.
    velocity_filter_hz : float, optional
        First-order low-pass on the wall's velocity estimate [Hz] (as
        :func:`stabkit.simulation.simulate`): ``B V(z)`` with
        :func:`stabkit.analysis.passivity_lag.velocity_tf` instead of the
        backward difference.  With any of these three set the exact density
        of :mod:`stabkit.analysis.passivity_lag` is used (``b`` is then all
        viscous damping on the shaft); at their defaults the closed form.
        With them the set is still an interval (the exact density is
        concave in ``K`` at each frequency).

    Returns
    -------
    (K_lo, K_hi) : tuple of float
        [N m/rad]; ``(nan, nan)`` when no ``K >= 0`` is passive (e.g.
        ``|B| > b`` for ``d = 0``). ``K_lo`` is 0 except in unusual cases
        where some stiffness is needed to offset an active damping term.
    """
    b = nonnegative("b", b)
    B = as_float("B", B)
    T = positive("T", T)
    d = delay_samples(delay)
    if not _is_ideal(current_lag, fractional_delay, velocity_filter_hz):
        nv, dv = _velocity(T, velocity_filter_hz)
        iv = _wall_interval(b, (B * nv, dv), (np.array([1.0]), np.array([1.0])), B == 0, T, d, current_lag,
                            fractional_delay)
    else:
        p, q = _wall_cheb(d)
        one = np.zeros_like(p)
        one[0] = 1.0
        iv = _linear_interval(_cheb.Chebyshev(0.5 * T * p), _cheb.Chebyshev(b * one - 0.5 * B * q))
    if iv is None:
        return math.nan, math.nan
    lo, hi = max(iv[0], 0.0), iv[1]
    # a limit that is 0 exactly (B = b: the damper uses all of b) comes out of the root search at rounding
    # level (1.5e-30 N m/rad for b = B = 0.03, d = 1): report it as 0, not as a stiffness
    scale = 1e-12 * 2.0 * (b + abs(B)) / T
    lo, hi = (0.0 if abs(lo) < scale else lo), (0.0 if abs(hi) < scale else hi)
    if lo > hi:
        return math.nan, math.nan
    return lo, hi


def passive_K_max(b: float, B: float, T: float, delay: int = 0, *, current_lag: float = 0.0,
                  fractional_delay: float = 0.0, velocity_filter_hz: Optional[float] = None) -> float:
    """Largest passive stiffness of the wall (K, B, d) for physical damping ``b``.

    Upper end of :func:`passive_K_range`. ``d = 0``: ``2 (b - |B|) / T``
    (paper eq. 1); ``d = 1``, ``B = 0``: ``2 b / (3 T)``.  With delay a
    positive ``B`` is *not* simply subtracted (its high-frequency phase lag
    can make it worse than ``B = 0``).

    Parameters
    ----------
    b : float
        Physical viscous damping of the device [N m s/rad], >= 0.
    B : float
        Virtual damping of the wall [N m s/rad] (may be negative).
    T : float
        Sampling period [s], > 0.
    delay : int
        Computational delay d [samples].
    current_lag : float, optional
        Current-loop time constant of the motor [s] (0: ideal torque source).
    fractional_delay : float, optional
        Computational delay below one sample [s], ``0 <= t_f < T``.
    velocity_filter_hz : float, optional
        First-order low-pass on the wall's velocity estimate [Hz] (as
        :func:`stabkit.simulation.simulate`): ``B V(z)`` with
        :func:`stabkit.analysis.passivity_lag.velocity_tf` instead of the
        backward difference.  With any of these three set the exact density
        of :mod:`stabkit.analysis.passivity_lag` is used (``b`` is then all
        viscous damping on the shaft); at their defaults the closed form.

    Returns
    -------
    float
        ``K_max`` [N m/rad], or ``nan`` when no ``K >= 0`` is passive.

    Examples
    --------
    The paper's bench (b = 2.5e-3 N m s/rad, T = 0.2 ms): ``2 b / T`` without
    delay, ``2 b / (3 T)`` with one sample.

    >>> round(passive_K_max(2.5e-3, 0.0, 2e-4), 6)
    25.0
    >>> round(passive_K_max(2.5e-3, 0.0, 2e-4, delay=1), 6)
    8.333333
    """
    return passive_K_range(b, B, T, delay, current_lag=current_lag, fractional_delay=fractional_delay,
                           velocity_filter_hz=velocity_filter_hz)[1]


def passive_B_range(b: float, K: float, T: float, delay: int = 0, *, current_lag: float = 0.0,
                    fractional_delay: float = 0.0,
                    velocity_filter_hz: Optional[float] = None) -> tuple[float, float]:
    """Interval of virtual dampings ``B`` for which the wall (K, B, d) is passive.

    Same linear structure as :func:`passive_K_range`, in ``B``; ``d = 0``
    gives ``|B| <= b - K T / 2`` (paper eq. 1).

    Parameters
    ----------
    b : float
        Physical viscous damping of the device [N m s/rad], >= 0.
    K : float
        Stiffness of the wall [N m/rad].
    T : float
        Sampling period [s], > 0.
    delay : int
        Computational delay d [samples].
    current_lag : float, optional
        Current-loop time constant of the motor [s] (0: ideal torque source).
    fractional_delay : float, optional
        Computational delay below one sample [s], ``0 <= t_f < T``.
    velocity_filter_hz : float, optional
        First-order low-pass on the wall's velocity estimate [Hz] (as
        :func:`stabkit.simulation.simulate`): ``B V(z)`` with
        :func:`stabkit.analysis.passivity_lag.velocity_tf` instead of the
        backward difference.  With any of these three set the exact density
        of :mod:`stabkit.analysis.passivity_lag` is used (``b`` is then all
        viscous damping on the shaft); at their defaults the closed form.

    Returns
    -------
    (B_lo, B_hi) : tuple of float
        [N m s/rad]; ``(nan, nan)`` if no ``B`` works (``K`` too large or
        negative).
    """
    b = nonnegative("b", b)
    K = as_float("K", K)
    T = positive("T", T)
    d = delay_samples(delay)
    if K < 0:
        return math.nan, math.nan
    if not _is_ideal(current_lag, fractional_delay, velocity_filter_hz):
        iv = _wall_interval(b, (np.array([K]), np.array([1.0])), _velocity(T, velocity_filter_hz), K == 0, T, d,
                            current_lag, fractional_delay)
        return (math.nan, math.nan) if iv is None else (iv[0] + 0.0, iv[1] + 0.0)
    p, q = _wall_cheb(d)
    one = np.zeros_like(p)
    one[0] = 1.0
    iv = _linear_interval(_cheb.Chebyshev(0.5 * q), _cheb.Chebyshev(b * one - 0.5 * K * T * p))
    if iv is None:
        return math.nan, math.nan
    return iv[0] + 0.0, iv[1] + 0.0


def k_lim(b: float, T: float) -> float:
    """Maximal passive stiffness of an undelayed pure spring, ``2 b / T`` [N m/rad].

    Paper sec. 4.2 (from eq. 1 with ``B = 0``; Colgate & Schenkel 1997).

    Parameters
    ----------
    b : float
        Physical viscous damping [N m s/rad], >= 0.
    T : float
        Sampling period [s], > 0.

    Returns
    -------
    float
        ``2 b / T`` [N m/rad].

    Examples
    --------
    >>> k_lim(2.5e-3, 2e-4)
    25.0
    """
    return 2.0 * nonnegative("b", b) / positive("T", T)
