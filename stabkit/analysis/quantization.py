"""Virtual-wall passivity with position quantization (Abbott & Okamura 2005).

Abbott & Okamura (2005, "Effects of position quantization and sampling rate
on virtual-wall passivity", IEEE Trans. Robotics 21(5)) model a haptic
display as a mass with viscous friction ``b`` and Coulomb friction ``f_c``,
sampled every ``T`` and measured by an encoder of resolution
``Delta = 2 pi / counts_per_rev``; the necessary and sufficient condition for
passivity of the virtual spring ``K`` is

    K <= min(2 b / T, 2 f_c / Delta).

The first term is the sampling bound ``k_lim`` (Colgate & Schenkel 1997;
paper eq. 1 and sec. 4.2); the second is set by quantization: between two
encoder counts the spring torque jumps by ``K Delta`` and only Coulomb
friction can dissipate the energy ``K Delta^2 / 2`` this creates.  With a
virtual damper ``B`` the sampling bound becomes ``2 (b - |B|) / T`` (paper
eq. 1; Diolaiti et al. 2006 also keep ``2 f_c / Delta``).

Semantics of the edge cases:

* no encoder (``counts_per_rev=None``): no quantization, the bound is
  ``quantization_K_max = inf``;
* ``coulomb == 0`` with an encoder: ``quantization_K_max = 0.0``, i.e. by
  Abbott & Okamura's condition no ``K > 0`` is passive (the wall then shows
  the low-amplitude "active" mode at the quantization level);
* ``|B| >= b``: no stiffness satisfies the sampling bound; ``k_lim`` is
  reported as ``0.0`` together with ``passive_possible = False``.

Below the stability limit but without friction, the wall's quantization
limit cycles (the "active" mode) are predicted to first approximation by the
quantizer describing function
(:func:`~stabkit.analysis.limit_cycles.wall_quantization_loop`) and exactly
by the periodic-orbit search of the sampled loop in
:mod:`stabkit.analysis.quantizer_orbits`.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional

from .._checks import as_float, nonnegative, positive, positive_int
from ..errors import InputError
from ._delay import delay_samples
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result

__all__ = ["QuantizationResult", "quantization_bound", "quantization_K_max"]


def quantization_K_max(coulomb: float, counts_per_rev: int) -> float:
    """Quantization stiffness bound ``2 f_c / Delta`` (Abbott & Okamura 2005).

    Parameters
    ----------
    coulomb : float
        Coulomb friction of the mechanism ``f_c`` [N m].
    counts_per_rev : int
        Encoder counts per revolution (``Delta = 2 pi / counts_per_rev``).

    Returns
    -------
    float
        [N m/rad]; 0.0 when ``coulomb == 0``.
    """
    f_c = nonnegative("coulomb", coulomb)
    n = positive_int("counts_per_rev", counts_per_rev)
    return 2.0 * f_c / (2.0 * math.pi / n)


@dataclasses.dataclass(frozen=True)
class QuantizationResult(Result):
    """Abbott-Okamura stiffness bound of a quantized, sampled virtual wall.

    Attributes
    ----------
    b : float
        Physical viscous damping [N m s/rad].
    T : float
        Sampling period [s].
    coulomb : float
        Coulomb friction ``f_c`` [N m].
    counts_per_rev : int or None
        Encoder counts per revolution (``None``: no quantization).
    B : float
        Virtual damping [N m s/rad].
    Delta : float or None
        Encoder resolution ``2 pi / counts_per_rev`` [rad].
    k_lim : float
        Sampling bound ``2 (b - |B|) / T`` [N m/rad] (``2 b / T`` for B = 0);
        with delay the Colgate-Schenkel bound with delay (``2b/((2d+1)T)``
        for B = 0).
    quantization_K_max : float
        ``2 f_c / Delta`` [N m/rad] (``inf`` without encoder).
    K_max : float
        ``min(k_lim, quantization_K_max)`` [N m/rad].
    limiting : str
        ``"sampling"`` or ``"quantization"`` (ties count as sampling).
    coulomb_needed : float or None
        Coulomb friction for which quantization stops limiting,
        ``k_lim Delta / 2`` [N m].
    passive_possible : bool
        False when no ``K > 0`` is passive (``f_c = 0`` with an encoder, or
        ``|B| >= b``).
    delay : int
        Computational delay d [samples] of the sampling term.
    """

    b: float
    T: float
    coulomb: float
    counts_per_rev: Optional[int]
    B: float
    Delta: Optional[float]
    k_lim: float
    quantization_K_max: float
    K_max: float
    limiting: str
    coulomb_needed: Optional[float]
    passive_possible: bool
    delay: int = 0

    _units = {
        "b": "N m s/rad",
        "T": "s",
        "coulomb": "N m",
        "B": "N m s/rad",
        "Delta": "rad",
        "k_lim": "N m/rad",
        "quantization_K_max": "N m/rad",
        "K_max": "N m/rad",
        "coulomb_needed": "N m",
    }

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Draw ``K_max`` against Coulomb friction, with this device marked.
        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the bound K_max(f_c).

        Returns
        -------
        PlotHandle
            ``lines``: the bound K_max(f_c).
        """
        import numpy as np

        ax = axes_or_new(ax)
        top = max(2.0 * (self.coulomb_needed or 0.0), 2.0 * self.coulomb, 1e-6)
        fc = np.linspace(0.0, top, 200)
        q = 2.0 * fc / self.Delta if self.Delta else np.full_like(fc, np.inf)
        lines = ax.plot(fc, np.minimum(q, self.k_lim), **merged({"label": "K_max = min(2b/T, 2 f_c/Delta)"}, kwargs))
        ax.axhline(self.k_lim, color="C2", ls="--", label=f"2b/T = {self.k_lim:.4g}")
        ax.plot([self.coulomb], [self.K_max], "o", color="C1", label=f"device: {self.K_max:.4g}")
        ax.set_xlabel("Coulomb friction f_c [N m]")
        ax.set_ylabel("K_max [N m/rad]")
        ax.set_title(f"Abbott-Okamura bound (limited by {self.limiting})")
        ax.legend(loc="best", fontsize="small")
        return PlotHandle(ax, lines)


def quantization_bound(
    b: float,
    T: float,
    coulomb: float = 0.0,
    counts_per_rev: Optional[int] = None,
    B: float = 0.0,
    resolution: Optional[float] = None,
    delay: int = 0,
    *,
    current_lag: float = 0.0,
    fractional_delay: float = 0.0,
) -> QuantizationResult:
    """Largest passive virtual-wall stiffness with sampling and quantization.

    ``K_max = min(2 (b - |B|) / T, 2 f_c / Delta)``, ``Delta = 2 pi / counts_per_rev``
    (Abbott & Okamura 2005; sampling term: Colgate & Schenkel 1997, paper
    eq. 1, ``k_lim`` of paper sec. 4.2).

    Parameters
    ----------
    b : float
        Physical viscous damping [N m s/rad].
    T : float
        Sampling period [s].
    coulomb : float, optional
        Coulomb friction of the mechanism ``f_c`` [N m].
    counts_per_rev : int, optional
        Encoder counts per revolution; ``None`` = ideal position sensor.
    B : float, optional
        Virtual damping of the wall [N m s/rad].
    resolution : float, optional
        The quantum ``Delta`` itself [rad] (or [m] for a linear scale),
        instead of ``counts_per_rev``; give at most one of the two.
    delay : int, optional
        Computational delay d [samples]: the sampling term is then the exact
        Colgate-Schenkel bound with delay,
        :func:`~stabkit.analysis.passivity.passive_K_max` (``2b/((2d+1)T)``
        for B = 0), instead of ``2 (b - |B|)/T``.
    current_lag, fractional_delay : float, optional
        The motor's current-loop time constant and a delay below one sample
        [s]: with either, the sampling term is the exact passive limit of
        that loop (:func:`~stabkit.analysis.passivity.passive_K_max`, as
        ``stabkit bounds`` prints it). The quantization term does not change.

    Returns
    -------
    QuantizationResult
    """
    b = nonnegative("b", b)
    T = positive("T", T)
    f_c = nonnegative("coulomb", coulomb)
    B = as_float("B", B)
    d = delay_samples(delay)
    lag, t_f = nonnegative("current_lag", current_lag), nonnegative("fractional_delay", fractional_delay)
    if d == 0 and lag == 0 and t_f == 0:
        k_s = 2.0 * (b - abs(B)) / T
    else:
        from .passivity import passive_K_max

        k_s = passive_K_max(b, B, T, d, current_lag=lag, fractional_delay=t_f) if b > 0 else 0.0
    passive_possible = k_s > 0
    k_s = max(k_s, 0.0)
    if counts_per_rev is not None and resolution is not None:
        raise InputError("resolution", "give counts_per_rev or resolution, not both")
    if resolution is not None:
        n = None
        delta = positive("resolution", resolution)
        k_q = 2.0 * f_c / delta
        needed = k_s * delta / 2.0
        passive_possible = passive_possible and k_q > 0
    elif counts_per_rev is None:
        n = None
        delta = None
        k_q = math.inf
        needed = None
    else:
        n = positive_int("counts_per_rev", counts_per_rev)
        delta = 2.0 * math.pi / n
        k_q = quantization_K_max(f_c, n)
        needed = k_s * delta / 2.0
        passive_possible = passive_possible and k_q > 0
    K_max = min(k_s, k_q)
    return QuantizationResult(
        b=b,
        T=T,
        coulomb=f_c,
        counts_per_rev=n,
        B=B,
        Delta=delta,
        k_lim=k_s,
        quantization_K_max=k_q,
        K_max=K_max,
        limiting="sampling" if k_s <= k_q else "quantization",
        coulomb_needed=needed,
        passive_possible=bool(passive_possible),
        delay=d,
    )
