"""Discrete transfer functions H(z) as stabkit uses them.

H(z) is given as coefficients in *descending* powers of z, as python-control
writes them, or as a ``control.TransferFunction`` with ``dt == T``.
The helpers sit with the models because ``LTIEnvironment`` normalises its
H(z) here and the analyses use them too; ``stabkit.analysis.transfer``
re-exports them.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .._checks import as_float, positive
from ._delay import delay_samples
from ..errors import InputError

TFLike = Any  # control.TransferFunction | tuple[Sequence[float], Sequence[float]]


def as_tf(H: TFLike, T: float | None = None, field: str = "H") -> tuple[np.ndarray, np.ndarray]:
    """Normalise ``H`` to ``(num, den)`` float arrays, descending powers of z.

    Parameters
    ----------
    H : control.TransferFunction or (num, den)
        A SISO discrete transfer function. A ``TransferFunction`` must have
        ``dt`` equal to ``T`` (when ``T`` is given); ``dt=True`` is accepted.
    T : float, optional
        Sampling period [s], used to check the TransferFunction's ``dt``.
    field : str
        Name used in error messages.

    Returns
    -------
    num, den : ndarray
        Leading zeros stripped, ``den[0] != 0``, ``len(num) <= len(den)``.

    Raises
    ------
    InputError
        Non-finite coefficients, zero denominator, improper H (more zeros
        than poles: it would need future samples), wrong ``dt``, MIMO.
    """
    try:
        import control  # local: keep import of stabkit light

        is_tf = isinstance(H, control.TransferFunction)
    except ImportError:  # pragma: no cover - control is a core dependency
        is_tf = False
    if is_tf:
        if H.ninputs != 1 or H.noutputs != 1:
            raise InputError(field, "expected a SISO transfer function")
        if H.dt is None or H.dt == 0:
            raise InputError(field, "expected a discrete-time TransferFunction (dt = T), got a continuous one")
        if T is not None and H.dt is not True and not np.isclose(float(H.dt), T, rtol=1e-9, atol=0):
            raise InputError(field, f"TransferFunction has dt={H.dt}, expected dt=T={T}")
        num, den = H.num[0][0], H.den[0][0]
    else:
        try:
            num, den = H
        except (TypeError, ValueError):
            raise InputError(field, "expected a control.TransferFunction or a (num, den) pair") from None
    num = _coeffs(f"{field} numerator", num)
    den = _coeffs(f"{field} denominator", den)
    if not np.any(den):
        raise InputError(f"{field} denominator", "must not be all zeros")
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise InputError(
            field,
            f"H(z) is not proper (numerator degree {num.size - 1} > denominator degree "
            f"{den.size - 1}): it would need future samples",
        )
    return num, den


def _coeffs(field: str, c: Any) -> np.ndarray:
    if isinstance(c, str):
        raise InputError(field, f"expected numbers, got {c!r}")
    try:
        arr = np.atleast_1d(np.asarray(c, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise InputError(field, f"expected a list of numbers, got {c!r}") from None
    if arr.size == 0:
        raise InputError(field, "expected at least one coefficient")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, "coefficients must be finite")
    return arr


def split_gain(num: np.ndarray, den: np.ndarray, field: str = "H") -> tuple[np.ndarray, np.ndarray, float]:
    """``H = g num_s / den_s`` with the largest coefficient of ``num_s`` and ``den_s`` of magnitude 1.

    Coefficients that are fine one by one can still give an ``H`` whose
    values leave double precision (``1e200 / 1e-200``): evaluating ``H``
    as given would then overflow and any verdict drawn from it would be
    noise. The unit-scale factors keep every evaluation near 1; the gain
    ``g`` carries the magnitude.

    Parameters
    ----------
    num, den : ndarray
        From :func:`as_tf` (finite, ``den`` not all zeros).
    field : str
        Name used in error messages.

    Returns
    -------
    num_s, den_s : ndarray
    g : float
        ``max|num| / max|den|`` (0 when ``num`` is all zeros).

    Raises
    ------
    InputError
        ``g`` overflows. (A gain below the smallest normal double, ``|H| < 1e-308``,
        is kept as it is, subnormal or 0: every result scales with it, and such an
        ``H`` is zero for any device.)
    """
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    n_max = float(np.max(np.abs(num)))
    d_max = float(np.max(np.abs(den)))
    if n_max == 0.0:
        return num.copy(), den / d_max, 0.0
    with np.errstate(over="ignore", under="ignore"):
        g = n_max / d_max
    if not np.isfinite(g):
        raise InputError(
            field,
            f"the gain of H(z), largest |numerator| / largest |denominator| coefficient = {n_max:.3g} / "
            f"{d_max:.3g}, overflows double precision (above 1e308): rescale the coefficients",
        )
    return num / n_max, den / d_max, g


def eval_tf(num: np.ndarray, den: np.ndarray, z: np.ndarray | complex) -> np.ndarray:
    """H(z) at the points ``z``.

    Parameters
    ----------
    num, den : array_like
        Coefficients of H(z) in descending powers of z.
    z : complex or array of complex
        Where to evaluate.

    Returns
    -------
    ndarray of complex
        ``num(z) / den(z)``, shaped like ``z``.
    """
    return np.polyval(num, z) / np.polyval(den, z)


def unit_circle_response(num: np.ndarray, den: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Frequency response H(e^{j theta}) on the unit circle.

    Parameters
    ----------
    num, den : array_like
        Coefficients of H(z) in descending powers of z.
    theta : array_like
        Normalised frequency ``omega T`` [rad/sample].

    Returns
    -------
    ndarray of complex
        ``H(e^{j theta})``, shaped like ``theta``.
    """
    return eval_tf(num, den, np.exp(1j * np.asarray(theta, dtype=float)))


def delayed(num: np.ndarray, den: np.ndarray, delay: int) -> tuple[np.ndarray, np.ndarray]:
    """z^{-d} H(z): ``d`` samples of computational delay.

    Parameters
    ----------
    num, den : array_like
        Coefficients of H(z) in descending powers of z.
    delay : int
        d >= 0 [samples].

    Returns
    -------
    num, den : ndarray
        ``den`` padded with ``d`` trailing zeros.
    """
    d = delay_samples(delay)
    return np.asarray(num, float), np.concatenate([np.asarray(den, float), np.zeros(d)])


def wall_tf(K: float, B: float, T: float, delay: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Spring-damper virtual wall with backward-difference damping and delay.

    H(z) = z^{-d} (K + B (1 - z^{-1}) / T) = z^{-d} ((K + B/T) z - B/T) / z
    (Colgate & Schenkel 1997; paper eq. 1). ``B`` may be negative.

    Parameters
    ----------
    K : float
        Stiffness [N m/rad].
    B : float
        Virtual damping [N m s/rad].
    T : float
        Sampling period [s], > 0.
    delay : int
        Computational delay d [samples].

    Returns
    -------
    num, den : ndarray
        Descending powers of z.

    Examples
    --------
    >>> num, den = wall_tf(10.0, 0.01, 1e-3)
    >>> num.tolist(), den.tolist()
    ([20.0, -10.0], [1.0, 0.0])
    >>> wall_tf(10.0, 0.0, 1e-3, delay=1)[1].tolist()
    [1.0, 0.0, 0.0]
    """
    K = as_float("K", K)
    B = as_float("B", B)
    T = positive("T", T)
    return delayed(np.array([K + B / T, -B / T]), np.array([1.0, 0.0]), delay)


__all__ = ["as_tf", "split_gain", "eval_tf", "unit_circle_response", "delayed", "wall_tf", "TFLike"]
