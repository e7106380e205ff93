"""python-control's discrete describing-function answer, shown beside ours.

python-control 0.10.2's ``describing_function_response`` applied to a
discrete system returns the wrong frequency (it takes ``Im e^{jwT} =
sin(wT)`` for w); the saturation and quantization verdicts of
:mod:`stabkit.validation.limit_cycle_checks` carry its answer in their
detail.
"""
from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from ..analysis.describing import quantizer_df

__all__ = ["python_control_discrete_cycles"]


# --------------------------------------------------------------------------- python-control
def python_control_discrete_cycles(system: Any, nonlinearity: Any, amplitudes: Any, omega: Any,
                                   refine: bool = True) -> list[tuple[float, float]]:
    """What ``control.describing_function_response`` returns for a discrete loop.

    Shown beside our predictions: python-control 0.10.2 walks the contour
    ``e^{jwT}`` but reports ``Im e^{jwT} = sin(wT)`` as the frequency (and,
    when refining, evaluates the system at ``z = jw``), so its cycles of a
    sampled loop sit at the wrong frequency. Returns its ``(A, omega)`` list
    (empty if it raised).

    Parameters
    ----------
    system : control.TransferFunction
        Discrete loop (dt = T).
    nonlinearity : control.DescribingFunctionNonlinearity or callable
        As python-control accepts it.
    amplitudes, omega : array_like
        Its amplitude and frequency grids.
    refine : bool
        Its ``refine`` option.
    """
    import control

    A, w = np.asarray(amplitudes, float), np.asarray(omega, float)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            box = _crossing_box(system, nonlinearity, A, w)
            if box is None:  # no segment pair crosses: python-control's loop would find none either
                return []
            resp = control.describing_function_response(system, nonlinearity, A[box[0]], w[box[1]], refine=refine)
        return [(float(a), float(x)) for a, x in resp.intersections]
    except Exception:  # noqa: BLE001 - python-control failing is an answer too
        return []


def _crossing_box(system: Any, nonlinearity: Any, A: np.ndarray, w: np.ndarray) -> tuple[slice, slice] | None:
    """The amplitude and frequency index ranges holding every crossing python-control's loop would find.

    ``describing_function_response`` tests every segment of ``-1/N(A)``
    against every segment of its Nyquist curve in a Python double loop
    (``control.descfcn._find_intersection``, 1500 x 200 pairs here: most of a
    report's python-control time). Its contour points and ``N(A)`` are
    computed point by point, so on the sub-grids returned here (the box of
    the crossing pairs, one segment wider on each side) it tests the same
    pairs in the same order and returns the same list. The test below is
    that function's, vectorised over all pairs.
    """
    import control

    contour = control.nyquist_response(system, w, warn_encirclements=False, warn_nyquist=False).contour
    H = np.asarray(system(contour), complex).ravel()
    N = -1 / np.asarray(control.describing_function(nonlinearity, A), complex)
    L1a, L1t = N[:-1, None], np.diff(N)[:, None]
    L2a, L2t = H[None, :-1], np.diff(H)[None, :]
    b = L1a - L2a
    det = L1t.imag * L2t.real - L1t.real * L2t.imag
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = (L2t.imag * b.real - L2t.real * b.imag) / det
        s2 = (L1t.imag * b.real - L1t.real * b.imag) / det
    # written as python-control's rejections, so that a nan passes as it does there
    hit = ~(np.abs(det) < 1e-8) & ~(s1 < 0) & ~(s1 > 1) & ~(s2 < 0) & ~(s2 > 1)
    if not hit.any():
        return None
    i, j = np.nonzero(hit)
    return (slice(max(i.min() - 1, 0), min(i.max() + 3, A.size)),
            slice(max(j.min() - 1, 0), min(j.max() + 3, w.size)))


def _pc_quantizer(q: float):
    import control

    class _RoundingQuantizer(control.DescribingFunctionNonlinearity):
        def __call__(self, x):
            return q * math.floor(x / q + 0.5)

        def _isstatic(self):
            return True

        def describing_function(self, A):
            return complex(np.ravel(quantizer_df(A, q))[0]) if A > 0.5 * q else 1e-300

    return _RoundingQuantizer()


def _pc_summary(raw: list[tuple[float, float]], refined: list[tuple[float, float]], omega_ours: float,
                T: float) -> str:
    """One sentence comparing python-control's answers with ours (for the verdict detail)."""

    def fmt(c):
        return "; ".join(f"A={a:.4g}, omega={w:.4g} rad/s" for a, w in c[:4]) if c else "no cycle"

    return (f"python-control 0.10.2 describing_function_response on the same discrete system: "
            f"refine=False -> {fmt(raw)}; refine=True (its default) -> {fmt(refined)}; "
            f"ours omega = {omega_ours:.6g} rad/s, and sin(omega T) = {math.sin(omega_ours * T):.6g} "
            f"is what python-control reports as the frequency")


def _pc_both(system: Any, F: Any, amplitudes: Any, T: float) -> tuple[list, list]:
    w = np.geomspace(1e-2, math.pi / T * 0.999, 1500)
    return (python_control_discrete_cycles(system, F, amplitudes, w, refine=False),
            python_control_discrete_cycles(system, F, amplitudes, w, refine=True))
