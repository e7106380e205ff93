"""Small validators shared by models, analyses and the CLI.

Every validator raises :class:`stabkit.errors.InputError` naming the field.
"""
from __future__ import annotations

import math
from numbers import Real

from .errors import InputError


def as_float(field: str, value: object) -> float:
    """Return ``value`` as a finite float or raise ``InputError``."""
    if isinstance(value, bool) or not isinstance(value, (Real, str)):
        raise InputError(field, f"expected a number, got {value!r}")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the range of a float
        raise InputError(field, f"expected a finite number, got an integer of {len(str(abs(value)))} digits") from None
    except (TypeError, ValueError):
        raise InputError(field, f"expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InputError(field, f"expected a finite number, got {value!r}")
    return x


def positive(field: str, value: object) -> float:
    """A finite float strictly greater than zero."""
    x = as_float(field, value)
    if x <= 0:
        raise InputError(field, f"must be > 0, got {x:g}")
    return x


def nonnegative(field: str, value: object) -> float:
    """A finite float greater than or equal to zero."""
    x = as_float(field, value)
    if x < 0:
        raise InputError(field, f"must be >= 0, got {x:g}")
    return x


def nonnegative_int(field: str, value: object) -> int:
    """An integer >= 0 (floats with an integral value are accepted)."""
    if isinstance(value, int) and not isinstance(value, bool):
        # exact: a large int must not be rounded through float
        if value < 0:
            raise InputError(field, f"must be an integer >= 0, got {value!r}")
        return value
    x = as_float(field, value)
    if x < 0 or x != int(x):
        raise InputError(field, f"must be an integer >= 0, got {value!r}")
    return int(x)


def within(field: str, x: float, lo: float, hi: float, unit: str = "") -> float:
    """``x`` (already checked as a number) inside ``[lo, hi]``; InputError giving the range otherwise.

    The sign checks above keep their own messages; this one says which end of
    the documented range was crossed, so a typo such as ``1e308`` reads as such.
    """
    u = f" {unit}" if unit else ""
    if x < lo:
        raise InputError(field, f"must be at least {lo:g}{u} (valid range {lo:g} to {hi:g}{u}), got {x:g}")
    if x > hi:
        raise InputError(field, f"must be at most {hi:g}{u} (valid range {lo:g} to {hi:g}{u}), got {x:g}")
    return x


def positive_int(field: str, value: object) -> int:
    """An integer >= 1."""
    n = nonnegative_int(field, value)
    if n < 1:
        raise InputError(field, f"must be an integer >= 1, got {value!r}")
    return n
