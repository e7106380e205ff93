"""Integer codes shared by the models, the simulator's engines and kernels, and its result.

The JIT kernels dispatch on small integers; these ``IntEnum`` classes name
them. numba reads an ``IntEnum`` member inside compiled code as its integer
value (a compile-time constant), so the kernels compare ``code ==
ControllerCode.ENERGY_BOUNDING`` at no cost, and the same names serve the
numpy engine and :class:`~stabkit.simulation.result.SimResult`.
"""
from __future__ import annotations

from enum import IntEnum

__all__ = ["ControllerCode", "ObserverKind", "QuantizerMode", "EnvKind", "OperatorKind", "EventKind", "EVENT_NAMES", "Why"]


class ControllerCode(IntEnum):
    """The controllers of :mod:`stabkit.models.controllers` (their ``name`` is the lower-case member name)."""

    MOTOR_ONLY = 0
    BRAKE_ONLY = 1
    BRAKE_DAMPING = 2
    POWER_SHARING = 3
    ENERGY_BOUNDING = 4
    STIFFNESS_BOUNDING = 5
    ENERGY_STIFFNESS_BOUNDING = 6
    PASSIVITY_CONTROLLER = 7
    KIM_RYU = 8


class ObserverKind(IntEnum):
    """The sec. 4.1 observer's form (the ``observer`` of EnergyBounding and EnergyStiffnessBounding)."""

    PAPER = 0  #: the paper's: the torques held from kT times omega_hat(k) T
    DISPLACEMENT = 1  #: the torques held over the last sample times the encoder's displacement over it


class QuantizerMode(IntEnum):
    """The encoder's reading in the kernels (``simulate(..., quantizer=)`` and the encoder's resolution)."""

    NONE = 0  #: no encoder (or resolution 0): the exact angle
    ROUND = 1  #: the nearest count, q round(theta / q)
    FLOOR = 2  #: the count below, q floor(theta / q)

    @classmethod
    def of(cls, q: float, quantizer: str) -> "QuantizerMode":
        """The mode of a run with resolution ``q`` [rad] and ``quantizer`` ("round" or "floor")."""
        if q == 0.0:
            return cls.NONE
        return cls.ROUND if quantizer == "round" else cls.FLOOR


class EnvKind(IntEnum):
    """The environment's form in the kernels."""

    LTI = 0  #: LTIEnvironment or SpringDamperWall: a discrete transfer function of theta*
    UNILATERAL = 1  #: UnilateralWall: spring-damper on one side of theta_w
    ACTIVE = 2  #: ActiveSpring: k1 compressing, k2 decompressing
    FUNCTION = 3  #: FunctionEnvironment: a Python callable (numpy engine only)
    NONE = 4  #: no environment (tau_h = 0)


class OperatorKind(IntEnum):
    """The operator's form in the kernels."""

    NONE = 0
    IMPEDANCE = 1
    TORQUE = 2


class EventKind(IntEnum):
    """Events of a run; :data:`EVENT_NAMES` spells them as :attr:`SimResult.events` lists them."""

    CONTACT = 0
    RELEASE = 1
    MOTOR_SATURATED = 2
    MOTOR_UNSATURATED = 3
    BRAKE_ON = 4
    BRAKE_OFF = 5
    OBSERVER_NEGATIVE = 6
    OBSERVER_NONNEGATIVE = 7
    POWER_NEGATIVE = 8
    POWER_NONNEGATIVE = 9
    REVERSAL = 10
    DIVERGED = 11


#: event names indexed by their code
EVENT_NAMES = tuple(e.name.lower() for e in EventKind)


class Why(IntEnum):
    """Why a member is not stable: the kernels' codes, then what the verdicts find after the run."""

    NONE = 0
    LIMIT = 1  #: |theta| or |omega| beyond theta_limit / omega_limit
    NONFINITE = 2  #: the state or the ledger not finite
    ENV = 3  #: the environment's reference torque not finite
    RUNAWAY = 4  #: growth driven by the motor over the last quarter
    START = 5  #: started beyond the limits
