"""Virtual environments: measured position (and own state) -> reference torque.

Sign convention (docs/conventions.md, "Signs"): the reference torque ``tau_h`` is the torque the
environment wants applied to the shaft; an LTI environment is an impedance
H(z), ``tau_h(k) = -(H (theta* - theta_w))(k)`` with ``theta*`` the quantized
sampled position (paper Fig. 2 and Fig. 4, ``tau_h = H(z) theta*`` with the
paper's restoring sign made explicit).

Environments are data: the simulator's kernel dispatches on their type.
Parameters listed as *batchable* may be overridden per member through
``simulate(..., batch={...})``.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

from .._checks import as_float, nonnegative
from .transfer import as_tf
from ..errors import InputError

__all__ = [
    "LTIEnvironment",
    "SpringDamperWall",
    "UnilateralWall",
    "ActiveSpring",
    "FunctionEnvironment",
    "high_stiffness_wall",
]


def _stiffness(value: Any) -> float:
    """A wall's spring constant: finite and >= 0."""
    K = as_float("K", value)
    if K < 0:
        # a negative spring is an energy source: the device runs away from theta_w
        raise InputError("K", f"a wall's stiffness must be >= 0, got {K:g} (a negative spring pushes the "
                         "device away; study an active element as an 'lti' environment)")
    return K


def _side(side: Any) -> int:
    if side not in (1, -1):
        raise InputError("side", f"expected +1 (wall above theta_w) or -1 (below), got {side!r}")
    return int(side)


class LTIEnvironment:
    """Linear environment H(z) acting on ``theta* - theta_w``.

    Parameters
    ----------
    H : control.TransferFunction or (num, den)
        Impedance in descending powers of z (see
        :func:`stabkit.models.transfer.as_tf`); e.g.
        :func:`~stabkit.models.transfer.wall_tf` for K + B (1 - z^-1)/T.
    theta_w : float
        Rest position of the environment [rad] (batchable).
    T : float, optional
        Sampling period, to check a TransferFunction's ``dt``.

    Notes
    -----
    The filter's history is initialised at rest at the initial position
    (input history ``theta*(0) - theta_w``, output history at the DC value
    H(1) x(0) when finite), so that a release from inside the environment
    does not start with a velocity kick. The computational delay belongs to
    the device (``Device.delay``), not to H.
    """

    def __init__(self, H: Any, theta_w: float = 0.0, T: float | None = None):
        self.num, self.den = as_tf(H, T)
        self.theta_w = as_float("theta_w", theta_w)

    def __repr__(self) -> str:
        return f"LTIEnvironment(num={self.num.tolist()}, den={self.den.tolist()}, theta_w={self.theta_w})"


@dataclasses.dataclass(frozen=True)
class SpringDamperWall:
    """Bilateral spring-damper K + B (1 - z^-1)/T about ``theta_w`` (paper eq. 1).

    The LTI wall of Colgate & Schenkel (1997) with backward-difference
    damping: ``tau_h = -K (theta* - theta_w) - B (theta*(k) - theta*(k-1))/T``.
    ``K``, ``B`` and ``theta_w`` are batchable. ``K >= 0``: a wall with a
    negative spring pushes the device away from ``theta_w`` and runs away
    (model such an active element as an :class:`LTIEnvironment`). ``B`` may
    be negative (virtual negative damping is a legitimate study).
    """

    K: float
    B: float = 0.0
    theta_w: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _stiffness(self.K))
        object.__setattr__(self, "B", as_float("B", self.B))
        object.__setattr__(self, "theta_w", as_float("theta_w", self.theta_w))


@dataclasses.dataclass(frozen=True)
class UnilateralWall:
    """One-sided wall at ``theta_w``: active only while penetrating.

    ``side = +1``: the wall occupies ``theta > theta_w``. While
    ``side (theta* - theta_w) > 0``::

        tau_h = -K (theta* - theta_w) - B omega_hat

    (``omega_hat`` the estimated velocity; the damping acts only while
    penetrating), else ``tau_h = 0``. The torque is not clipped to "pushing
    only", so a fast exit with large B may pull briefly (as a plain
    implementation of the wall does). ``K``, ``B``, ``theta_w`` batchable.
    """

    K: float
    B: float = 0.0
    theta_w: float = 0.0
    side: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _stiffness(self.K))
        object.__setattr__(self, "B", as_float("B", self.B))
        object.__setattr__(self, "theta_w", as_float("theta_w", self.theta_w))
        object.__setattr__(self, "side", _side(self.side))


def high_stiffness_wall(K: float = 85.0, theta_w: float = 0.26, B: float = 0.0) -> UnilateralWall:
    """The paper's high-stiffness wall (Fig. 6b, Fig. 9): K = 85 N m/rad at 0.26 rad.

    Parameters
    ----------
    K : float
        Wall stiffness [N m/rad], >= 0 (the paper's 85, above the motor's
        k_lim = 25 of sec. 5.2).
    theta_w : float
        Wall position [rad] (the paper's 0.26).
    B : float
        Wall damping [N m s/rad] (any sign; the paper's wall has none).

    Returns
    -------
    UnilateralWall
        ``side = +1``: the wall occupies ``theta > theta_w``.

    Raises
    ------
    InputError
        ``K < 0`` or a value that is not a finite number.
    """
    return UnilateralWall(K=K, B=B, theta_w=theta_w, side=1)


@dataclasses.dataclass(frozen=True)
class ActiveSpring:
    """The paper's active (non-passive) spring, Fig. 6a / Fig. 8.

    While penetrating (``side (theta* - theta_w) > 0``)::

        tau_h = -k (theta* - theta_w),
        k = k1 while moving into it (side * omega_hat > 0, compression, P > 0),
        k = k2 while moving out     (side * omega_hat < 0, decompression, P < 0),

    and ``k`` keeps its last value while ``omega_hat == 0`` (quantized
    encoder at rest). ``k2 = 10 k1`` by default (paper sec. 5.1): a
    compress-release cycle creates the energy ``(k2 - k1) x^2 / 2``
    (paper's E_ve < 0). ``k1``, ``k2``, ``theta_w`` batchable.
    """

    k1: float
    k2: float | None = None
    theta_w: float = 0.0
    side: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "k1", nonnegative("k1", self.k1))
        k2 = 10.0 * self.k1 if self.k2 is None else nonnegative("k2", self.k2)
        object.__setattr__(self, "k2", k2)
        object.__setattr__(self, "theta_w", as_float("theta_w", self.theta_w))
        object.__setattr__(self, "side", _side(self.side))


class FunctionEnvironment:
    """Any user function of the measured position and its own state.

    Parameters
    ----------
    fn : callable
        ``fn(theta_q, omega_hat, state, t) -> (tau_h, new_state)``, called
        once per sample with arrays of shape ``(n_members,)``; ``state`` is
        whatever ``fn`` returned last time (``state0`` at the first call).
        ``tau_h`` must broadcast to ``(n_members,)``.
    state0 : object
        Initial state (e.g. an array).
    contact : callable, optional
        ``contact(theta_q) -> bool array`` for the "contact" events.

    Notes
    -----
    A Python callable cannot be JIT-compiled; it runs in the numpy kernel.
    """

    def __init__(self, fn: Callable, state0: Any = None, contact: Callable | None = None):
        if not callable(fn):
            raise InputError("fn", "expected a callable fn(theta_q, omega_hat, state, t) -> (tau_h, state)")
        self.fn = fn
        self.state0 = state0
        self.contact = contact

    def __repr__(self) -> str:
        return f"FunctionEnvironment({getattr(self.fn, '__name__', 'fn')})"
