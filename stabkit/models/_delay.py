"""The computational delay argument of the analyses, bounded like a spec's."""
from __future__ import annotations

from .._checks import nonnegative_int
from ..errors import InputError
from .actuators import MAX_DELAY_SAMPLES


def delay_samples(value: object, field: str = "delay") -> int:
    """An integer delay 0 <= d <= MAX_DELAY_SAMPLES [samples], else ``InputError``.

    Above the cap the exact analyses (polynomials of degree ~d) stop being
    cheap; the same cap applies to ``[device] delay`` in a spec.
    """
    d = nonnegative_int(field, value)
    if d > MAX_DELAY_SAMPLES:
        raise InputError(field, f"must be at most {MAX_DELAY_SAMPLES} samples, got {d}")
    return d
