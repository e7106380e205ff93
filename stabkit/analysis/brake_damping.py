"""The brake used as a controllable physical damper (paper sec. 2).

"A brake can then provide a controllable physical damping B ... The
passivity condition becomes b + B > T k / 2 [14]" (paper sec. 2, after
eq. 1; Colgate & Schenkel 1997 with the brake's damping added to the
device's).  The brake's viscous torque acts continuously on the shaft, it is
not sampled nor delayed, so it simply adds to the physical damping ``b``;
the motor renders the spring ``K`` through the ZOH with ``d`` samples of
delay.  With delay the bound uses :func:`~stabkit.analysis.passivity.wall_b_min`:

    b + B_brake >= wall_b_min(K, 0, T, d)     (= T K / 2 for d = 0).

A brake can only supply the damping torque ``B_brake |omega|`` up to its
torque capacity, i.e. for ``|omega| <= tau_max / B_brake``.

That is the brake as an *ideal* damper. The brake-damping controller commands
a held, delayed friction limit from the backward-difference velocity, which
dissipates less near Nyquist: :mod:`.brake_commanded` computes the bound for
the brake *as commanded*, reported here beside the ideal one
(``K_max_commanded``, ``model``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Optional

from .._checks import nonnegative, positive
from ._delay import delay_samples
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result
from .brake_commanded import commanded_brake_bound
from .passivity import PASSIVE_RTOL, passive_K_max, wall_b_min

__all__ = ["BrakeDampingResult", "brake_damping", "brake_damping_min", "motor_K_max_with_brake"]


def brake_damping_min(K: float, b: float, T: float, delay: int = 0) -> float:
    """Smallest brake damping that makes the motor's spring ``K`` passive.

    ``max(0, T K / 2 - b)`` for ``d = 0`` (paper sec. 2, ``b + B > T K / 2``
    [14]); ``max(0, wall_b_min(K, 0, T, d) - b)`` with delay (e.g.
    ``3 T K / 2 - b`` for ``d = 1``).

    Parameters
    ----------
    K : float
        Stiffness rendered by the motor [N m/rad], >= 0.
    b : float
        Physical damping of the device [N m s/rad].
    T : float
        Sampling period [s].
    delay : int, optional
        Samples of computational delay.

    Returns
    -------
    float
        ``B_brake`` [N m s/rad].
    """
    K = nonnegative("K", K)
    b = nonnegative("b", b)
    T = positive("T", T)
    d = delay_samples(delay)
    if d == 0:
        return max(0.0, T * K / 2.0 - b)
    return max(0.0, wall_b_min(K, 0.0, T, d) - b)


def motor_K_max_with_brake(b: float, B_brake: float, T: float, delay: int = 0) -> float:
    """Largest passive motor stiffness when the brake adds damping ``B_brake``.

    ``2 (b + B_brake) / T`` for ``d = 0`` (paper sec. 2); with delay the
    exact bound :func:`~stabkit.analysis.passivity.passive_K_max` of a pure
    spring with physical damping ``b + B_brake`` (``2 (b + B_brake) / (3 T)``
    for ``d = 1``).

    Parameters
    ----------
    b : float
        Physical viscous damping [N m s/rad], >= 0.
    B_brake : float
        Damping the brake adds [N m s/rad], >= 0.
    T : float
        Sampling period [s], > 0.
    delay : int
        Computational delay d [samples].

    Returns
    -------
    float
        ``K_max`` [N m/rad].

    Examples
    --------
    >>> round(motor_K_max_with_brake(2.5e-3, 6e-3, 2e-4), 9)
    85.0
    """
    b = nonnegative("b", b)
    B_brake = nonnegative("B_brake", B_brake)
    T = positive("T", T)
    d = delay_samples(delay)
    if d == 0:
        return 2.0 * (b + B_brake) / T
    return passive_K_max(b + B_brake, 0.0, T, d)


#: What ``K_max_with_brake`` assumes (paper sec. 2).
IDEAL_MODEL = "ideal damper: K_max_with_brake treats B_brake as continuous physical damping added to b (paper sec. 2)"


@dataclasses.dataclass(frozen=True)
class BrakeDampingResult(Result):
    """Brake-as-damper passivity bound (paper sec. 2).

    Attributes
    ----------
    K : float
        Motor stiffness [N m/rad].
    b : float
        Physical damping [N m s/rad].
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.
    B_brake_min : float
        Smallest brake damping for passivity [N m s/rad].
    B_brake : float or None
        The brake damping that was checked (``None`` if not given).
    passive : bool or None
        ``b + B_brake >= wall_b_min(K, 0, T, d)`` (relative tolerance 1e-9)
        when ``B_brake`` given.
    K_max_motor_alone : float
        Passive stiffness without the brake [N m/rad] (``2 b / T`` for d = 0).
    K_max_with_brake : float or None
        Passive stiffness with ``B_brake`` (``2 (b + B_brake) / T`` for d = 0).
    brake_tau_max : float or None
        Brake torque capacity [N m].
    omega_max : float or None
        Velocity up to which the brake can supply the damping,
        ``brake_tau_max / B`` with ``B = B_brake`` if given else
        ``B_brake_min`` [rad/s] (``inf`` when that damping is 0).
    K_max_commanded : float or None
        Brake as commanded, sinusoidal motions: the largest K no sinusoid
        (any frequency, any phase against the sampler) extracts energy from
        (:func:`.brake_commanded.commanded_brake_bound`) [N m/rad]; None
        without ``B_brake``.
    omega_worst_commanded : float or None
        Frequency of the sinusoid that attains it [rad/s].
    K_max_commanded_sampled_linear : float or None
        Brake as commanded, sinusoids sampled and joined linearly (the
        worst case of Colgate & Schenkel's proof) [N m/rad].
    K_max_commanded_lower : float or None
        Rigorous lower bound for any motion: the motor alone's (the brake
        never does positive work) [N m/rad].
    model : str
        What ``K_max_with_brake`` and the ``*_commanded`` numbers assume.
    """

    K: float
    b: float
    T: float
    delay: int
    B_brake_min: float
    B_brake: Optional[float]
    passive: Optional[bool]
    K_max_motor_alone: float
    K_max_with_brake: Optional[float]
    brake_tau_max: Optional[float]
    omega_max: Optional[float]
    K_max_commanded: Optional[float] = None
    omega_worst_commanded: Optional[float] = None
    K_max_commanded_sampled_linear: Optional[float] = None
    K_max_commanded_lower: Optional[float] = None
    model: str = IDEAL_MODEL

    _units = {
        "K": "N m/rad",
        "b": "N m s/rad",
        "T": "s",
        "delay": "samples",
        "B_brake_min": "N m s/rad",
        "B_brake": "N m s/rad",
        "K_max_motor_alone": "N m/rad",
        "K_max_with_brake": "N m/rad",
        "brake_tau_max": "N m",
        "omega_max": "rad/s",
        "K_max_commanded": "N m/rad",
        "omega_worst_commanded": "rad/s",
        "K_max_commanded_sampled_linear": "N m/rad",
        "K_max_commanded_lower": "N m/rad",
    }

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Draw the required brake damping against the motor stiffness.
        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the curve B_brake,min(K).

        Returns
        -------
        PlotHandle
            ``lines``: the curve B_brake,min(K).
        """
        import numpy as np

        ax = axes_or_new(ax)
        K_top = max(2.0 * self.K, 2.0 * self.K_max_motor_alone, 1e-12)
        Ks = np.linspace(0.0, K_top, 200)
        Bs = [brake_damping_min(k, self.b, self.T, self.delay) for k in Ks]
        lines = ax.plot(Ks, Bs, **merged({"label": "B_brake,min(K)"}, kwargs))
        ax.plot([self.K], [self.B_brake_min], "o", color="C1", label=f"K = {self.K:.4g}")
        if self.B_brake is not None:
            ax.axhline(self.B_brake, color="C2", ls="--", label=f"B_brake = {self.B_brake:.4g}")
        ax.set_xlabel("K [N m/rad]")
        ax.set_ylabel("brake damping [N m s/rad]")
        ax.set_title("Brake as physical damping: b + B > T K / 2")
        ax.legend(loc="best", fontsize="small")
        return PlotHandle(ax, lines)


def brake_damping(
    K: float,
    b: float,
    T: float,
    B_brake: Optional[float] = None,
    brake_tau_max: Optional[float] = None,
    delay: int = 0,
) -> BrakeDampingResult:
    """Brake-as-physical-damper analysis of a motor spring ``K`` (paper sec. 2).

    Parameters
    ----------
    K : float
        Stiffness rendered by the motor [N m/rad], >= 0.
    b : float
        Physical damping of the device [N m s/rad].
    T : float
        Sampling period [s].
    B_brake : float, optional
        Damping commanded to the brake [N m s/rad] to check.
    brake_tau_max : float, optional
        Brake torque capacity [N m]; gives ``omega_max``.
    delay : int, optional
        Samples of computational delay of the motor loop (the ideal damper
        is physical and not delayed; the commanded brake has the same delay).

    Returns
    -------
    BrakeDampingResult
        With ``B_brake`` given, both bounds, each labelled: the ideal damper's
        ``K_max_with_brake`` and the commanded brake's ``K_max_commanded``.

    Examples
    --------
    >>> r = brake_damping(85.0, 2.5e-3, 2e-4, B_brake=6e-3)
    >>> round(r.K_max_with_brake, 6), round(r.K_max_commanded, 1)
    (85.0, 55.7)
    """
    K = nonnegative("K", K)
    b = nonnegative("b", b)
    T = positive("T", T)
    d = delay_samples(delay)
    if B_brake is not None:
        B_brake = nonnegative("B_brake", B_brake)
    if brake_tau_max is not None:
        brake_tau_max = positive("brake_tau_max", brake_tau_max)
    B_min = brake_damping_min(K, b, T, d)
    passive = None
    K_with = None
    if B_brake is not None:
        need = T * K / 2.0 if d == 0 else wall_b_min(K, 0.0, T, d)
        passive = bool(b + B_brake >= need - PASSIVE_RTOL * abs(need))
        K_with = motor_K_max_with_brake(b, B_brake, T, d)
    commanded = {}
    if B_brake is not None:
        c = commanded_brake_bound(b, B_brake, T, d)
        commanded = dict(K_max_commanded=c.K_max, omega_worst_commanded=c.omega_worst,
                         K_max_commanded_sampled_linear=c.K_max_sampled_linear, K_max_commanded_lower=c.K_max_lower,
                         model=IDEAL_MODEL + "; " + c.model)
    omega_max = None
    if brake_tau_max is not None:
        B_used = B_brake if B_brake is not None else B_min
        omega_max = math.inf if B_used == 0 else brake_tau_max / B_used
    return BrakeDampingResult(
        K=K,
        b=b,
        T=T,
        delay=d,
        B_brake_min=B_min,
        B_brake=B_brake,
        passive=passive,
        K_max_motor_alone=motor_K_max_with_brake(b, 0.0, T, d),
        K_max_with_brake=K_with,
        brake_tau_max=brake_tau_max,
        omega_max=omega_max,
        **commanded,
    )
