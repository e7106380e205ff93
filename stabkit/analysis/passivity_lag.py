"""Exact passivity of a sampled environment when the held command is not the shaft torque.

Colgate & Schenkel (1997, "Passivity of a class of sampled-data systems:
application to haptic interfaces"; the paper's eq. 1 is its spring-damper
case) assume the torque on the shaft is the held command itself, piecewise
constant over each sample.  A real motor has a current loop (first-order lag,
``d tau_m/dt = a (c(t) - tau_m)``, ``1/a = Motor.current_lag``) and a
computational delay below one sample (``t_f = Device.fractional_delay``: the
command ``u[n]`` computed at sample n reaches the motor at
``nT + dT + t_f``), so on ``[nT, (n+1)T)`` the motor command ``c`` is
``u[n-d-1]`` before ``nT + t_f`` and ``u[n-d]`` after, and the shaft torque
``tau(t)`` is not piecewise constant.  This module gives the exact condition.

Derivation
----------
The operator imposes ``theta(t)`` (velocity ``v``); the port absorbs
``E = int (b v^2 - tau v) dt`` (the inertia's kinetic energy starts at 0 and
is never negative, so it drops out of a lower bound).  ``tau(t)`` depends on
the samples ``theta[n]`` only (environment ``u = -H(z) theta``, delay, hold,
lag), so on each interval the motion is free subject to
``int v dt = dtheta_n = theta[n+1] - theta[n]``.  Lagrange's condition gives
``v = dtheta_n/T + (tau - taubar_n)/(2b)`` (``taubar_n`` the interval mean of
``tau``) and the exact per-interval infimum

    b dtheta_n^2 / T - taubar_n dtheta_n - (1/(4b)) int_n (tau - taubar_n)^2 dt.

With an ideal motor and ``t_f = 0`` the last term vanishes and the sum is
Colgate & Schenkel's quadratic form.  On interval n, ``tau`` is
``c(s)^T xi_n`` with ``xi_n = [tau_m(nT), u[n-d-1], u[n-d]]``; with
``r`` the time since the start of each piece (``[0, t_f)`` and
``[t_f, T)``),

    tau = tau_start,p + (tau_start,p - u_p) (e^{-a r} - 1),

``tau_m`` at the next sample a linear recursion in ``xi_n``.  For
``theta[n] = Re(X e^{j w n})`` every term is a sinusoid in n and the sum per
sample is ``|X|^2 Phi(w; b) / 2`` with

    Phi(w; b) = b P - R - S / (4 b),  P = |e^{jw} - 1|^2 / T,
    R = Re{taubar(w) conj(dtheta(w))},  S = xi^H G xi,

``G`` the Gram matrix of ``c(s) - cbar`` over the interval (closed-form
exponential integrals; every difference that vanishes as ``w -> 0`` is
written as a multiple of ``e^{jw} - 1``, so nothing cancels).  Per unit
``P`` (``dtheta = e^{jw} - 1``, ``U = u[n-d] = -H e^{-jwd}``):

    R / P = f_CS[G] - T Re{G mu(w)},   S / P = T |H|^2 sigma(w),

with ``G = z^{-d} H``, ``f_CS`` Colgate & Schenkel's function
(:func:`stabkit.analysis.passivity.passivity_function`) and ``mu``,
``sigma >= 0`` properties of the torque path only (:func:`torque_path_terms`).
The port is passive iff ``Phi(w; b) >= 0`` for all ``w`` in ``[0, pi]``:

* ``b_min(w)`` is the positive root of ``b^2 - b R/P - S/(4P) = 0``,
  ``(rho + sqrt(rho^2 + s))/2``; the bound is its supremum, including the
  limit ``w -> 0`` (``Phi`` is even and smooth in ``w``; ``f_CS``'s limit
  is ``T (G(1)/2 - G'(1))``, ``mu`` and ``sigma`` are evaluated at 0);
* for an ``H`` affine in a parameter (the wall ``K + B V(z)``) ``Phi`` is a
  concave quadratic in that parameter at each ``w``: the passive set is an
  interval per ``w`` and their intersection is an interval;
* ``b = 0``: nothing with ``S > 0`` is passive (any lag or fractional delay
  with ``H != 0``); with the ideal path the rule of Colgate & Schenkel holds;
* ``a -> inf`` tends continuously to the ideal result: the exponentials
  become steps, ``mu -> -e^{-jw} t_f/T`` (the mean of the two held
  commands) and ``sigma -> t_f (T - t_f)/T`` (the jump of the command at
  ``t_f``), both 0 for ``t_f = 0``: Colgate & Schenkel's function.

Compare Diolaiti et al. (2006, "Stability of haptic rendering:
discretization, quantization, time delay, and Coulomb effects"),
``K < 2 b / (T + 2 t_d)``: at ``w -> 0`` the ``R`` term alone is the group
delay ``T/2 + d T + t_f + 1/a`` times ``K``, which is their bound (the bound
of motions linear between samples); the intersample term ``S`` lowers it,
little for a lag (``b = 0.01``, ``T = 1 ms``, ``1/a = T``: 6.607 against
6.667 N m/rad) and more for a fractional delay (``t_f = T/4``: 12.38 against
13.33).

Numerics: a dense grid (uniform, log-spaced near 0, clustered around poles
of ``H`` and the lag's sampled pole ``e^{-T/lag}``; ``max(8192, 256 (d + n))``
points, so the cost grows linearly with the delay: about 0.1 s for
``d = 1000``), the best eight grid extrema refined by a bounded scalar search,
and the exact value at ``w = 0``. Measured on a loaded two-core machine:
about 0.3 s for ``d = 0`` (most of it the refinement's scalar searches) and
2 s for ``d = 1000`` (256 000 grid points); the closed form of the ideal
path takes 8 s there.
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import numpy as np

from .._checks import nonnegative, positive
from ..errors import InputError

__all__ = [
    "torque_path_terms",
    "passivity_density",
    "lag_b_function",
    "lag_b_min",
    "lag_param_interval",
    "velocity_tf",
    "torque_model",
]

_SERIES_X = 0.5     # below this, h and q from their Taylor series (closed forms cancel)
_N_SERIES = 24      # terms: 0.5^25/26! and (1)^25/26! are far below eps
_N_REFINE = 8       # grid extrema refined by a bounded scalar search


def torque_model(current_lag: float, fractional_delay: float) -> str:
    """Name of the torque-path model, for results and verdicts.

    Parameters
    ----------
    current_lag : float
        Current-loop time constant ``1/a`` [s] (0: ideal torque source).
    fractional_delay : float
        Computational delay below one sample [s].

    Returns
    -------
    str
        ``"ideal torque source"`` or ``"current loop 1/a = ... s, fractional delay ... s"``.
    """
    if current_lag == 0 and fractional_delay == 0:
        return "ideal torque source"
    lag = f"current loop 1/a = {current_lag:.6g} s" if current_lag > 0 else "ideal torque source"
    return f"{lag}, fractional delay {fractional_delay:.6g} s"


def check_path(T: float, current_lag: float, fractional_delay: float) -> tuple[float, float, float]:
    """Validate ``T``, the lag and the fractional delay (``0 <= t_f < T``).

    Parameters
    ----------
    T, current_lag, fractional_delay : float
        Sampling period, current-loop time constant, delay below one sample [s].

    Returns
    -------
    (T, current_lag, fractional_delay) : tuple of float

    Raises
    ------
    InputError
        Naming the field.
    """
    T = positive("T", T)
    lag = nonnegative("current_lag", current_lag)
    tf = nonnegative("fractional_delay", fractional_delay)
    if tf >= T:
        raise InputError("fractional_delay", f"must be below one sample T = {T:g} s, got {tf:g} s; "
                         "whole samples of delay go in 'delay'")
    return T, lag, tf


def _h(x: float) -> float:
    """``1 - (1 - e^{-x})/x`` (``-int_0^L (e^{-ar} - 1) dr / L``, ``x = aL``), 0 at 0, 1 at inf."""
    if math.isinf(x):
        return 1.0
    if x < _SERIES_X:
        return sum((-1) ** (n + 1) * x**n / math.factorial(n + 1) for n in range(1, _N_SERIES))
    return 1.0 + math.expm1(-x) / x


def _q(x: float) -> float:
    """``int_0^L (e^{-ar} - 1)^2 dr / L = 2 h(x) - h(2x)``, 0 at 0, 1 at inf."""
    if math.isinf(x):
        return 1.0
    if x < _SERIES_X:
        return sum((-1) ** (n + 1) * (2.0 - 2.0**n) * x**n / math.factorial(n + 1) for n in range(2, _N_SERIES))
    return 2.0 * _h(x) - _h(2.0 * x)


def _exponents(T: float, lag: float, tf: float) -> tuple[float, float]:
    """``x1 = t_f / lag``, ``x2 = (T - t_f) / lag`` (inf for a piece of positive length and no lag)."""
    def x(L: float) -> float:
        if L == 0:
            return 0.0
        return math.inf if lag == 0 else L / lag
    return x(tf), x(T - tf)


def _path_gram(T: float, lag: float, tf: float):
    """Centered Gram matrix and means of the basis ``[chi_1, chi_1 g_1, chi_2 g_2]``, ``g = e^{-ar} - 1``.

    ``chi_p`` is the indicator of piece p (``[0, t_f)``, ``[t_f, T)``).
    Returns ``(Gc, m, e1, e2)``: ``Gc = int phi phi^T - T m m^T`` (3 x 3),
    ``m`` the means over ``[0, T)``, ``e_p = e^{-x_p}``.
    """
    x1, x2 = _exponents(T, lag, tf)
    L1, L2 = tf, T - tf
    h1, h2, q1, q2 = _h(x1), _h(x2), _q(x1), _q(x2)
    raw = np.array([[L1, -L1 * h1, 0.0],
                    [-L1 * h1, L1 * q1, 0.0],
                    [0.0, 0.0, L2 * q2]])
    m = np.array([L1, -L1 * h1, -L2 * h2]) / T
    Gc = raw - T * np.outer(m, m)
    Gc[0, 0] = L1 * L2 / T  # exact: avoids L1 - L1^2/T
    return Gc, m, math.exp(-x1), math.exp(-x2)


def torque_path_terms(theta: np.ndarray, T: float, current_lag: float = 0.0,
                      fractional_delay: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The environment-independent terms ``mu(w)`` and ``sigma(w)`` of the torque path.

    For the command ``u[n-d] = U e^{jwn}`` (module docstring), the interval
    mean of the shaft torque is ``U (1 + (e^{jw} - 1) mu)`` and
    ``int (tau - taubar)^2 = |U|^2 |e^{jw} - 1|^2 sigma`` per interval.
    Ideal motor and ``t_f = 0``: ``mu = sigma = 0``.

    Parameters
    ----------
    theta : ndarray
        Normalised frequencies ``w T`` in [0, pi] [rad/sample].
    T : float
        Sampling period [s].
    current_lag : float
        Current-loop time constant [s] (0: ideal torque source).
    fractional_delay : float
        Delay below one sample [s], ``0 <= t_f < T``.

    Returns
    -------
    mu : ndarray of complex
        Dimensionless.
    sigma : ndarray of float
        [s], >= 0.
    """
    T, lag, tf = check_path(T, current_lag, fractional_delay)
    z = np.exp(1j * np.asarray(theta, float))
    Gc, m, e1, e2 = _path_gram(T, lag, tf)
    rho1 = -math.expm1(-_exponents(T, lag, tf)[0]) * e2   # weight of u[n-d-1] in tau_m((n+1)T)
    one_m_alpha = -math.expm1(-T / lag) if lag > 0 else 1.0   # 1 - e^{-aT}, no cancellation
    # deviations from U, per (e^{jw} - 1) U: tau_m(nT) - U and u[n-d-1] - U
    eta0 = -(1.0 + rho1 / z) / (np.expm1(1j * np.asarray(theta, float)) + one_m_alpha)
    eta1 = -1.0 / z
    yJ = -math.expm1(-_exponents(T, lag, tf)[0]) * (eta0 - eta1)   # jump tau_m(nT) - tau(t_f)
    y1 = eta0 - eta1                                                # tau_m(nT) - u[n-d-1]
    y2 = eta1 + (eta0 - eta1) * e1                                  # tau(t_f) - u[n-d]
    Y = np.stack([yJ, y1, y2])                                      # (3, n)
    sigma = np.einsum("in,ij,jn->n", Y.conj(), Gc, Y).real
    mu = y2 + m @ Y
    return mu, np.maximum(sigma, 0.0)


def lag_pole(T: float, current_lag: float) -> Optional[float]:
    """The sampled current loop's pole ``e^{-T/lag}``.

    Parameters
    ----------
    T, current_lag : float
        Sampling period and current-loop time constant [s].

    Returns
    -------
    float or None
        None for an ideal motor.
    """
    return math.exp(-T / current_lag) if current_lag > 0 else None


def _rho_s(num, den, T, d, theta, mu, sigma):
    """``R/P`` and ``S/P`` on ``theta`` (0 allowed: the w -> 0 limit)."""
    from .passivity import cs_limit0, passivity_function

    theta = np.asarray(theta, float)
    z = np.exp(1j * theta)
    Hz = np.polyval(num, z) / np.polyval(den, z)
    G = Hz * np.exp(-1j * d * theta)
    pos = theta > 0
    f = np.empty(theta.shape)
    f[pos] = passivity_function(num, den, T, d, theta[pos])
    if not pos.all():
        f[~pos] = cs_limit0(num, den, T, d)
    rho = f - T * (G * mu).real
    s = T * np.abs(Hz) ** 2 * sigma
    return rho, s


def _positive_root(rho: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``(rho + sqrt(rho^2 + s))/2`` without cancellation; ``rho`` itself where ``s == 0``."""
    r = np.sqrt(rho * rho + s)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(rho >= 0, 0.5 * (rho + r), 0.5 * s / (r - rho))
    return np.where(s > 0, out, rho)


def lag_b_function(num: np.ndarray, den: np.ndarray, T: float, delay: int, theta: np.ndarray,
                   current_lag: float = 0.0, fractional_delay: float = 0.0) -> np.ndarray:
    """Least damping ``b_min(w)`` making ``Phi(w; b) >= 0`` at each ``theta = w T``.

    The positive root of ``b^2 P - b R - S/4 = 0`` (module docstring); with
    ``S = 0`` it is Colgate & Schenkel's (1997) function (may be negative).

    Parameters
    ----------
    num, den : ndarray
        ``H(z)`` in descending powers of ``z``.
    T : float
        Sampling period [s].
    delay : int
        Whole samples of delay ``d``.
    theta : ndarray
        Normalised frequencies in [0, pi] (0: the limit).
    current_lag, fractional_delay : float
        Torque path [s].

    Returns
    -------
    ndarray
        [N m s/rad].
    """
    mu, sigma = torque_path_terms(theta, T, current_lag, fractional_delay)
    rho, s = _rho_s(num, den, T, delay, theta, mu, sigma)
    return _positive_root(rho, s)


def passivity_density(num: np.ndarray, den: np.ndarray, T: float, delay: int, theta: np.ndarray, b: float,
                      current_lag: float = 0.0, fractional_delay: float = 0.0) -> np.ndarray:
    """The exact energy density ``Phi(w; b) = b P - R - S/(4b)`` per unit ``|X|^2 / 2``.

    The port absorbs ``sum_w |X(w)|^2 Phi(w; b) / 2`` for ``theta[n] = Re(X e^{jwn})``
    (module docstring); passive iff ``Phi >= 0`` on ``[0, pi]``. ``b = 0``
    gives ``-inf`` where ``S > 0``.

    Parameters
    ----------
    num, den, T, delay, theta, current_lag, fractional_delay
        As :func:`lag_b_function`.
    b : float
        Viscous damping on the shaft [N m s/rad].

    Returns
    -------
    ndarray
        [J per (rad^2 sample)], i.e. [N m / rad]: 0 at ``w = 0``.
    """
    b = nonnegative("b", b)
    mu, sigma = torque_path_terms(theta, T, current_lag, fractional_delay)
    rho, s = _rho_s(num, den, T, delay, theta, mu, sigma)
    P = np.abs(np.expm1(1j * np.asarray(theta, float))) ** 2 / T
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = np.where(s > 0, s / (4.0 * b) if b > 0 else np.inf, 0.0)
    with np.errstate(invalid="ignore"):
        return np.where(P > 0, P * (b - rho - quad), 0.0)


def _grid(poles, T: float, lag: float, n: int) -> np.ndarray:
    """Colgate-Schenkel's grid plus 0 (the limit) and clustering at the lag's pole."""
    from .passivity import _grid as cs_grid

    extra = [] if lag == 0 else [lag_pole(T, lag)]
    th = cs_grid(np.concatenate([np.asarray(poles, complex), np.asarray(extra, complex)]), n)
    return np.concatenate([[0.0], th])


def _refine(fun: Callable[[float], float], theta: np.ndarray, v: np.ndarray, sign: float) -> tuple[float, float]:
    """Largest of ``sign * v`` on the grid, its best local maxima refined; returns (value, theta)."""
    from scipy.optimize import minimize_scalar  # deferred: scipy.optimize costs ~0.25 s to import

    u = np.where(np.isfinite(v), sign * v, -np.inf)
    i0 = int(np.argmax(u))
    best, best_t = float(u[i0]), float(theta[i0])
    left = np.concatenate([[-np.inf], u[:-1]])
    right = np.concatenate([u[1:], [-np.inf]])
    idx = np.nonzero((u >= left) & (u >= right) & np.isfinite(u))[0]
    idx = idx[np.argsort(u[idx])[::-1][:_N_REFINE]]
    for i in idx:
        lo = theta[i - 1] if i > 0 else theta[0]
        hi = theta[i + 1] if i < theta.size - 1 else math.pi
        if hi <= lo:
            continue

        def neg(t: float) -> float:
            val = sign * fun(t)
            return -val if np.isfinite(val) else math.inf

        res = minimize_scalar(neg, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
        if res.success and -res.fun > best:
            best, best_t = float(-res.fun), float(res.x)
    return sign * best, best_t


def _n_grid(d: int, n_coef: int, n_grid: Optional[int]) -> int:
    n = int(n_grid) if n_grid is not None else max(8192, 256 * (d + n_coef))
    return max(n, 16)


def lag_b_min(num: np.ndarray, den: np.ndarray, T: float, delay: int, current_lag: float = 0.0,
              fractional_delay: float = 0.0, n_grid: Optional[int] = None):
    """Supremum over ``[0, pi]`` of :func:`lag_b_function` (the exact passivity bound).

    ``H`` must have its poles inside the unit circle (the caller,
    :func:`stabkit.analysis.passivity.colgate_schenkel`, checks it).

    Parameters
    ----------
    num, den : ndarray
        ``H(z)``, descending powers.
    T : float
        Sampling period [s].
    delay : int
        Whole samples of delay.
    current_lag, fractional_delay : float
        Torque path [s].
    n_grid : int, optional
        Uniform grid points (default ``max(8192, 256 (d + n))``).

    Returns
    -------
    b_min, theta_worst : float
    theta, values : ndarray
        The grid (0 included) and ``b_min(w)`` on it.
    """
    T, lag, tf = check_path(T, current_lag, fractional_delay)
    poles = np.roots(den) if den.size > 1 else np.zeros(0, complex)
    theta = _grid(poles, T, lag, _n_grid(delay, den.size, n_grid))
    values = lag_b_function(num, den, T, delay, theta, lag, tf)

    def fun(t: float) -> float:
        return float(lag_b_function(num, den, T, delay, np.array([t]), lag, tf)[0])

    b_min, th = _refine(fun, theta, values, 1.0)
    return b_min, th, theta, values


def velocity_tf(T: float, velocity_filter_hz: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """The controller's velocity estimate ``V(z)`` as (num, den), descending powers.

    Backward difference ``(1 - z^{-1})/T`` or, with a first-order low-pass
    (as :func:`stabkit.simulation.simulate`'s ``velocity_filter_hz``),
    ``(1 - a_f)(1 - z^{-1}) / (T (1 - a_f z^{-1}))``, ``a_f = exp(-2 pi f_c T)``.

    Parameters
    ----------
    T : float
        Sampling period [s].
    velocity_filter_hz : float, optional
        Cut-off ``f_c`` [Hz], > 0.

    Returns
    -------
    num, den : ndarray
    """
    if velocity_filter_hz is None:
        return np.array([1.0, -1.0]) / T, np.array([1.0, 0.0])
    fc = positive("velocity_filter_hz", velocity_filter_hz)
    af = math.exp(-2.0 * math.pi * fc * T)
    return (1.0 - af) * np.array([1.0, -1.0]) / T, np.array([1.0, -af])


def _affine_interval(H0, H1, b, T, d, theta, mu, sigma):
    """Per-``theta`` interval of ``p`` with ``Phi >= 0`` for ``H = H0 + p H1`` (both (num, den)).

    ``Phi/P = b - rho0 - p rho1 - (T sigma/(4b)) |H0 + p H1|^2`` is concave
    in ``p``; returns (lo, hi) arrays, NaN where the interval is empty.
    """
    rho0, _ = _rho_s(*H0, T, d, theta, mu, sigma)
    rho1, _ = _rho_s(*H1, T, d, theta, mu, sigma)
    z = np.exp(1j * np.asarray(theta, float))
    h0 = np.polyval(H0[0], z) / np.polyval(H0[1], z)
    h1 = np.polyval(H1[0], z) / np.polyval(H1[1], z)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(sigma > 0, T * sigma / (4.0 * b), 0.0)  # the ideal path (sigma = 0) allows b = 0
    A = c * np.abs(h1) ** 2
    Bq = rho1 + 2.0 * c * (h0 * h1.conj()).real
    C = rho0 + c * np.abs(h0) ** 2 - b
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        D = Bq * Bq - 4.0 * A * C
        q = -0.5 * (Bq + np.copysign(np.sqrt(np.maximum(D, 0.0)), Bq))
        r1, r2 = q / A, C / q
        lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
        flat = q == 0  # Bq = 0 and A C = 0: all p if C <= 0 (A = 0), else the double root 0
        lo = np.where(flat, np.where(A > 0, 0.0, -np.inf), lo)
        hi = np.where(flat, np.where(A > 0, 0.0, np.inf), hi)
        empty = (D < 0) | (flat & (C > 0))
    return np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)


def lag_param_interval(H0, H1, b: float, T: float, delay: int, current_lag: float = 0.0,
                       fractional_delay: float = 0.0, n_grid: Optional[int] = None) -> tuple[float, float]:
    """Interval of ``p`` for which ``H = H0 + p H1`` is passive with damping ``b`` (exact density).

    At each ``w`` the passive ``p`` form an interval (``Phi`` concave in
    ``p``); the result is their intersection over ``[0, pi]``: grid,
    refinement of the best local extrema of both ends, ``w = 0`` exactly.

    Parameters
    ----------
    H0, H1 : (num, den)
        Stable transfer functions, descending powers of ``z``.
    b : float
        Viscous damping on the shaft [N m s/rad], > 0.
    T, delay, current_lag, fractional_delay, n_grid
        As :func:`lag_b_min`.

    Returns
    -------
    (lo, hi) : tuple of float
        ``(nan, nan)`` when empty.
    """
    T, lag, tf = check_path(T, current_lag, fractional_delay)
    poles = np.concatenate([np.roots(H[1]) if len(H[1]) > 1 else np.zeros(0) for H in (H0, H1)])
    theta = _grid(poles, T, lag, _n_grid(delay, len(H0[1]) + len(H1[1]), n_grid))
    mu, sigma = torque_path_terms(theta, T, lag, tf)
    lo, hi = _affine_interval(H0, H1, b, T, delay, theta, mu, sigma)
    if np.any(np.isnan(lo)):
        return math.nan, math.nan

    def end(t: float, k: int) -> float:
        m, s = torque_path_terms(np.array([t]), T, lag, tf)
        r = _affine_interval(H0, H1, b, T, delay, np.array([t]), m, s)[k][0]
        return r if np.isfinite(r) else (math.inf if k else -math.inf)

    hi_v = _refine(lambda t: end(t, 1), theta, hi, -1.0)[0]
    lo_v = _refine(lambda t: end(t, 0), theta, lo, 1.0)[0]
    if math.isnan(hi_v) or math.isnan(lo_v) or lo_v > hi_v:
        return math.nan, math.nan
    return float(lo_v), float(hi_v)
