"""Describing functions of the nonlinearities of a haptic loop.

A describing function (DF) N(A) is the complex gain of the first harmonic of
the output of a nonlinearity driven by ``x(t) = x0 + A sin(wt)``
(Gelb & Vander Velde 1968, "Multiple-input describing functions and nonlinear
system design", ch. 2): with ``y(t)`` the output,

    N(A) = (b1 + j a1) / A,   b1 = (1/pi) int_0^{2pi} y sin(t) dt,
                              a1 = (1/pi) int_0^{2pi} y cos(t) dt.

The phasor convention is ``A sin(t) <-> A`` and ``A cos(t) <-> jA``, so a pure
delay of the output gives ``Im N < 0``. For a memoryless single-valued
characteristic ``a1 = int y d(sin t) = 0`` over a closed period: N is real
(Gelb & Vander Velde, sec. 2.3), whatever the bias x0. Only elements with
memory (hysteresis) or frequency dependence (friction as a function of
position) give complex N.

Every closed form below comes from a sympy integration kept in this module
(``_closed_forms``), lambdified once (``functools.lru_cache``):

* a single step of height h at level l driven by ``x0 + A sin t``: the
  output is h while ``sin t > u = (l - x0)/A``, i.e. on ``(asin u, pi - asin u)``,
  so ``b1 = 2 h sqrt(1 - u^2) / pi`` and its mean is ``h (1/2 - asin(u)/pi)``.
  Staircases (quantizers) are sums of steps (switching-instant form of
  Gelb & Vander Velde, sec. 2.3, "quantizer");
* saturation, relay with hysteresis, and the brake-rendering gain used by
  :mod:`stabkit.analysis.regions` (paper sec. 2, Fig. 2b).

Sign convention of the haptic loop (docs/conventions.md, "Signs"): a torque element is written
``tau = -N theta`` like an environment ``tau = -H theta*``, so that the loop
characteristic equation reads ``1 + N(A) L(jw) = 0`` (paper sec. 2).
"""
from __future__ import annotations

import functools
import math
from typing import Any, Callable

import numpy as np

from .._checks import as_float, nonnegative, positive
from ..errors import InputError

__all__ = [
    "describing_function",
    "quantizer_df",
    "floor_quantizer_df",
    "quantizer_bias",
    "saturation_df",
    "relay_df",
    "coulomb_df",
    "coulomb_damping",
    "brake_rendering_gain",
    "KINDS",
]


# --------------------------------------------------------------------------- sympy
@functools.lru_cache(maxsize=None)
def _closed_forms() -> dict[str, Callable[..., Any]]:
    """Derive the describing functions with sympy and lambdify them.

    Returns a dict of numpy functions:

    ``step_b1(u, h)``      first-harmonic sine coefficient of one step
    ``step_mean(u, h)``    mean (DC) output of one step
    ``sat(x)``             N/k of a saturation, x = limit/A <= 1
    ``hyst_b1, hyst_a1``   (M, x) relay with hysteresis, x = h/A <= 1
    ``brake_a, brake_c``   (phi) brake-rendering coefficients, |phi| <= pi/2
    """
    import sympy as sp

    t = sp.symbols("t", real=True)
    u, h = sp.symbols("u h", real=True)
    x, M = sp.symbols("x M", positive=True)
    phi = sp.symbols("phi", nonnegative=True)
    pi = sp.pi

    # One step of height h at level l: y = h on (asin u, pi - asin u).
    lo, hi = sp.asin(u), pi - sp.asin(u)
    step_b1 = sp.simplify(sp.integrate(h * sp.sin(t), (t, lo, hi)) / pi)
    step_mean = sp.simplify(sp.integrate(h, (t, lo, hi)) / (2 * pi))

    # Saturation, slope 1, breakpoint a, x = a/A: quarter-wave symmetry.
    t1 = sp.asin(x)
    sat = sp.simplify(
        4 / pi * (sp.integrate(sp.sin(t) ** 2, (t, 0, t1)) + x * sp.integrate(sp.sin(t), (t, t1, pi / 2)))
    )

    # Relay +-M with hysteresis h (switches up when x rises through +h at
    # t1 = asin(h/A), down at pi + t1), x = h/A.
    up = (t, t1, pi + t1)
    dn = (t, pi + t1, 2 * pi + t1)
    hyst_b1 = sp.simplify((sp.integrate(M * sp.sin(t), up) - sp.integrate(M * sp.sin(t), dn)) / pi)
    hyst_a1 = sp.simplify((sp.integrate(M * sp.cos(t), up) - sp.integrate(M * sp.cos(t), dn)) / pi)

    # Brake rendering (regions.py): output |sin(t + phi)| sgn(cos t); half
    # period (-pi/2, pi/2), sin(t+phi) changes sign at t = -phi (0<=phi<=pi/2).
    def half(expr):
        return sp.integrate(expr, (t, -phi, pi / 2)) - sp.integrate(expr, (t, -pi / 2, -phi))

    brake_c = sp.simplify(2 / pi * half(sp.sin(t + phi) * sp.cos(t)))
    brake_a = sp.simplify(2 / pi * half(sp.sin(t + phi) * sp.sin(t)))

    f = functools.partial(sp.lambdify, modules="numpy")
    return {
        "step_b1": f((u, h), step_b1),
        "step_mean": f((u, h), step_mean),
        "sat": f((x,), sat),
        "hyst_b1": f((M, x), hyst_b1),
        "hyst_a1": f((M, x), hyst_a1),
        "brake_a": f((phi,), brake_a),
        "brake_c": f((phi,), brake_c),
        "exprs": {  # kept for documentation / inspection
            "step_b1": step_b1,
            "step_mean": step_mean,
            "sat": sat,
            "hyst_b1": hyst_b1,
            "hyst_a1": hyst_a1,
            "brake_a": brake_a,
            "brake_c": brake_c,
        },
    }


# --------------------------------------------------------------------------- helpers
def _amplitudes(A: Any, field: str = "A") -> np.ndarray:
    try:
        arr = np.asarray(A, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"expected a number or an array of numbers > 0, got {A!r}") from None
    if arr.size == 0:
        raise InputError(field, "expected at least one amplitude")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(field, "amplitudes must be finite numbers > 0")
    return arr


_MAX_STEPS = 200_000


def _staircase(A: np.ndarray, q: float, first_level: float, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """First harmonic gain and mean output of a uniform staircase.

    Steps of height ``q`` at levels ``first_level + k q`` (all integers k),
    input ``offset + A sin t``. Returns ``(N, mean)`` (N real). ``mean`` is that
    of the staircase ``f(x) = q k`` for ``first_level + (k-1) q <= x < first_level + k q``
    (the floor quantizer for ``first_level = 0``; the rounding one needs ``+ q``,
    see :func:`quantizer_bias`).
    """
    cf = _closed_forms()
    flat = A.ravel()
    N = np.zeros(flat.shape)
    mean = np.zeros(flat.shape)
    for i, a in enumerate(flat):
        kmin = math.ceil((offset - a - first_level) / q)
        kmax = math.floor((offset + a - first_level) / q)
        if kmax - kmin + 1 > _MAX_STEPS:
            raise InputError("A", f"amplitude {a:g} spans more than {_MAX_STEPS} quantization steps")
        k = np.arange(kmin, kmax + 1)
        levels = first_level + k * q
        uu = np.clip((levels - offset) / a, -1.0, 1.0)
        N[i] = np.sum(cf["step_b1"](uu, q)) / a
        # output just below x = offset - a: number of steps below it, times q
        mean[i] = (kmin - 1) * q + np.sum(cf["step_mean"](uu, q))
    return N.reshape(A.shape), mean.reshape(A.shape)


# --------------------------------------------------------------------------- public
def quantizer_df(A: Any, q: float, offset: float = 0.0) -> np.ndarray:
    """Describing function of the mid-tread (rounding) quantizer ``q round(x/q)``.

    Gelb & Vander Velde (1968), sec. 2.3 (quantizer), switching-instant form:

        N(A) = (4 q / (pi A)) sum_{i=1}^{n} sqrt(1 - ((2i - 1) q / (2A))^2),

    n the number of thresholds ``(2i-1) q/2`` below A; ``N = 0`` for
    ``A < q/2``. With ``offset = x0 != 0`` the input is ``x0 + A sin t``
    (dual-input DF) and the sum runs over every threshold crossed.

    Parameters
    ----------
    A : float or array_like
        Amplitude(s) of the sinusoidal input, > 0.
    q : float
        Quantization step (> 0), e.g. the encoder resolution 2 pi / counts.
    offset : float
        Bias x0 of the input.

    Returns
    -------
    ndarray of complex
        N(A) (imaginary part zero), same shape as A.
    """
    A = _amplitudes(A)
    q = positive("q", q)
    x0 = as_float("offset", offset)
    N, _ = _staircase(A, q, 0.5 * q, x0)
    return N.astype(complex)


def floor_quantizer_df(A: Any, q: float, offset: float = 0.0) -> np.ndarray:
    """Describing function of the truncating quantizer ``q floor(x/q)`` (encoder).

    An incremental encoder reports ``q floor(theta/q)``. For ``x0 + A sin t``
    its output is a staircase with steps of height q at every level ``k q``.
    From the switching instants (Gelb & Vander Velde 1968, sec. 2.3) each step
    crossed contributes ``(2 q / (pi A)) sqrt(1 - ((k q - x0)/A)^2)``:

        N(A) = (2 q / (pi A)) sum_{|k q - x0| < A} sqrt(1 - ((k q - x0)/A)^2).

    The quadrature part vanishes (single-valued, memoryless: N is real; the
    "phase shift" of truncation is only the constant bias, see
    :func:`quantizer_bias`). For ``x0 = 0`` the oscillation is centred on a
    count edge: ``q floor(x/q) = Q_riser(x) - q/2`` with the odd mid-riser
    quantizer, so ``N = 2q/(pi A) + (4q/(pi A)) sum_{i=1}^{n} sqrt(1 - (i q/A)^2)``
    (n = floor(A/q)), which grows without bound as A -> 0 (a relay of
    amplitude q/2: an encoder toggling on one edge), and the mean output is
    ``-q/2``.

    Parameters
    ----------
    A : float or array_like
        Amplitude(s) > 0.
    q : float
        Count size (> 0).
    offset : float
        Bias x0 of the input (0 = centred on a count edge; q/2 = centred
        mid-count, where it equals the mid-tread quantizer shifted by q/2).

    Returns
    -------
    ndarray of complex
    """
    A = _amplitudes(A)
    q = positive("q", q)
    x0 = as_float("offset", offset)
    N, _ = _staircase(A, q, 0.0, x0)
    return N.astype(complex)


def quantizer_bias(A: Any, q: float, kind: str = "floor", offset: float = 0.0) -> np.ndarray:
    """Mean (DC) output of a quantizer driven by ``offset + A sin t``.

    From the same switching instants: each step of height q crossed at
    ``u = (l - x0)/A`` contributes ``q (1/2 - asin(u)/pi)``. For the floor
    quantizer with ``x0 = 0`` this is ``-q/2`` (Gelb & Vander Velde 1968,
    dual-input DF, ch. 6).

    Parameters
    ----------
    A : float or array_like
        Amplitude(s) > 0.
    q : float
        Step (> 0).
    kind : {"floor", "quantizer"}
        Truncating (encoder) or rounding (mid-tread) quantizer.
    offset : float
        Input bias x0.

    Returns
    -------
    ndarray of float
    """
    A = _amplitudes(A)
    q = positive("q", q)
    x0 = as_float("offset", offset)
    if kind == "floor":
        first, const = 0.0, 0.0
    elif kind in ("quantizer", "round"):
        first, const = 0.5 * q, q  # round(x/q) = k + 1 just above level (k + 1/2) q
    else:
        raise InputError("kind", f"expected 'floor' or 'quantizer', got {kind!r}")
    _, mean = _staircase(A, q, first, x0)
    return mean + const


def saturation_df(A: Any, limit: float, slope: float = 1.0) -> np.ndarray:
    """Describing function of a saturation (Gelb & Vander Velde 1968, sec. 2.3).

        N(A) = k                                         for A <= a,
        N(A) = (2k/pi) [asin(a/A) + (a/A) sqrt(1 - (a/A)^2)]   for A > a,

    slope k, input breakpoint a (output limit k a). For a motor of torque
    limit tau_max driven by the commanded torque: k = 1, a = tau_max.

    Parameters
    ----------
    A : float or array_like
        Amplitude(s) > 0.
    limit : float
        Input breakpoint a (> 0).
    slope : float
        Slope k (> 0) of the linear range.

    Returns
    -------
    ndarray of complex
    """
    A = _amplitudes(A)
    a = positive("limit", limit)
    k = positive("slope", slope)
    x = np.minimum(a / A, 1.0)
    return (k * _closed_forms()["sat"](x)).astype(complex)


def relay_df(A: Any, M: float, hysteresis: float = 0.0, deadzone: float = 0.0) -> np.ndarray:
    """Describing function of a relay of output +-M (Gelb & Vander Velde 1968, sec. 2.3).

    * ideal: ``N = 4M/(pi A)``;
    * dead zone delta: ``N = (4M/(pi A)) sqrt(1 - (delta/A)^2)`` for A > delta,
      0 otherwise (one step of a staircase, see module docstring);
    * hysteresis h (switches up at +h, down at -h):
      ``N = (4M/(pi A)) (sqrt(1 - (h/A)^2) - j h/A)`` for A >= h; for A < h the
      relay never switches and ``N = 0``.

    Parameters
    ----------
    A : float or array_like
        Amplitude(s) > 0.
    M : float
        Output level (> 0).
    hysteresis : float
        Half-width h >= 0 of the hysteresis loop.
    deadzone : float
        Dead zone delta >= 0 (not combined with hysteresis).

    Returns
    -------
    ndarray of complex
    """
    A = _amplitudes(A)
    M = positive("M", M)
    h = nonnegative("hysteresis", hysteresis)
    dz = nonnegative("deadzone", deadzone)
    if h > 0 and dz > 0:
        raise InputError("deadzone", "a relay with both hysteresis and dead zone is not supported")
    cf = _closed_forms()
    if h > 0:
        x = np.minimum(h / A, 1.0)
        N = (cf["hyst_b1"](M, x) + 1j * cf["hyst_a1"](M, x)) / A
        return np.where(A >= h, N, 0.0 + 0.0j)
    # two steps of height M at +-delta (output -M -> 0 -> +M)
    u = np.minimum(dz / A, 1.0)
    N = (cf["step_b1"](u, M) + cf["step_b1"](-u, M)) / A
    return np.where(A > dz, N, 0.0).astype(complex)


def coulomb_damping(A: Any, omega: Any, f_c: float) -> np.ndarray:
    """Equivalent viscous damping of Coulomb friction ``tau = -f_c sgn(theta_dot)``.

    For ``theta = A sin(w t)`` the velocity amplitude is ``A w`` and the ideal
    relay DF gives (Gelb & Vander Velde 1968, sec. 2.3; Diolaiti et al. 2006):

        B_eq(A, w) = 4 f_c / (pi A w)   [N m s/rad].

    Parameters
    ----------
    A : float or array_like
        Position amplitude(s) [rad] > 0.
    omega : float or array_like
        Frequency [rad/s] > 0 (broadcast against A).
    f_c : float
        Coulomb torque [N m] >= 0.

    Returns
    -------
    ndarray of float
    """
    A = _amplitudes(A)
    w = _amplitudes(omega, "omega")
    f = nonnegative("f_c", f_c)
    return 4.0 * f / (math.pi * A * w)


def coulomb_df(A: Any, f_c: float) -> np.ndarray:
    """Coulomb friction as a position-input element, ``tau = -N theta``.

    ``tau = -B_eq theta_dot`` with :func:`coulomb_damping`; at the phasor level
    ``theta_dot = j w theta``, hence ``N(A) = j w B_eq = j 4 f_c / (pi A)``:
    amplitude-dependent, frequency-independent, purely dissipative
    (Gelb & Vander Velde 1968; Diolaiti et al. 2006, sec. on Coulomb friction).

    Parameters
    ----------
    A : float or array_like
        Position amplitude(s) [rad] > 0.
    f_c : float
        Coulomb torque [N m] > 0.

    Returns
    -------
    ndarray of complex
    """
    A = _amplitudes(A)
    f = positive("f_c", f_c)
    return 1j * 4.0 * f / (math.pi * A)


def brake_rendering_gain(H: Any) -> np.ndarray:
    """Equivalent gain of a brake that renders an environment of gain H.

    A brake applies the magnitude of the reference torque but its direction
    is set by the physics: ``tau_b = -|tau_h| sgn(theta_dot)`` (docs/conventions.md,
    "The brake"; paper sec. 2, Fig. 2b). With ``theta = A sin t`` and the reference
    ``|tau_h| = |H| A |sin(t + phi)|``, ``phi = arg H``, the first harmonic
    is ``tau_b = -H_b theta`` with (sympy integration in ``_closed_forms``)

        H_b = |H| (2/pi) [phi' cos phi' + j (cos phi' + phi' sin phi')],

    ``phi'`` = phi reduced modulo pi to [-pi/2, pi/2]. Its impedance
    ``H_b/(jw)`` has real part ``(2|H|/(pi w)) (cos phi' + phi' sin phi') >=
    2|H|/(pi w) > 0``: whatever H, the brake is dissipative in the
    describing-function sense (Gelb & Vander Velde 1968 first-harmonic
    method applied to the Karnopp-direction rule).

    Parameters
    ----------
    H : complex or array_like
        Gain of the environment at the frequency of interest (position ->
        reference torque, ``tau_h = -H theta``), e.g. H(e^{jwT}) times the
        hold's (1 - e^{-jwT})/(jwT).

    Returns
    -------
    ndarray of complex
    """
    Hc = np.asarray(H, dtype=complex)
    if not np.all(np.isfinite(Hc)):
        raise InputError("H", "gain must be finite")
    phi = np.angle(Hc)
    phi = (phi + 0.5 * np.pi) % np.pi - 0.5 * np.pi
    cf = _closed_forms()
    s = np.sign(phi)
    p = np.abs(phi)
    a = s * cf["brake_a"](p)  # odd in phi
    c = cf["brake_c"](p) * np.ones_like(p)  # even in phi
    return np.abs(Hc) * (a + 1j * c)


KINDS = ("quantizer", "floor", "saturation", "relay", "coulomb")


def describing_function(kind: str, A: Any, **params: Any) -> np.ndarray:
    """Describing function N(A) of a named nonlinearity, vectorised in A.

    Parameters
    ----------
    kind : str
        ``"quantizer"`` (mid-tread, params q, offset), ``"floor"`` (encoder
        truncation, params q, offset), ``"saturation"`` (limit, slope),
        ``"relay"`` (M, hysteresis, deadzone), ``"coulomb"`` (f_c; position
        input, ``tau = -N theta``).
    A : float or array_like
        Input amplitude(s) > 0.
    **params
        Parameters of the nonlinearity (see the functions named above).

    Returns
    -------
    ndarray of complex
        N(A), same shape as ``np.asarray(A)``.

    Raises
    ------
    InputError
        Unknown kind, missing/unknown parameters, bad values.
    """
    funcs = {
        "quantizer": quantizer_df,
        "round": quantizer_df,
        "floor": floor_quantizer_df,
        "saturation": saturation_df,
        "relay": relay_df,
        "coulomb": coulomb_df,
    }
    if kind not in funcs:
        raise InputError("kind", f"expected one of {', '.join(KINDS)}, got {kind!r}")
    try:
        return funcs[kind](A, **params)
    except TypeError as exc:  # missing / unexpected keyword
        raise InputError("params", f"bad parameters for {kind!r}: {exc}") from None
