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

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            resp = control.describing_function_response(system, nonlinearity, np.asarray(amplitudes, float),
                                                        np.asarray(omega, float), refine=refine)
        return [(float(a), float(w)) for a, w in resp.intersections]
    except Exception:  # noqa: BLE001 - python-control failing is an answer too
        return []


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
