"""Batched closed-loop simulation of the hybrid haptic device.

The physical device is continuous, the controller sampled (paper Fig. 4 and Fig. 7b):

* at every sample kT the encoder quantizes theta (mid-tread
  ``theta* = q floor(theta/q + 1/2)``, q = 2 pi / counts, or ``"floor"``:
  ``q floor(theta/q)`` as an incremental counter reads), the velocity is the
  backward difference of theta* (optionally low-pass filtered), the
  environment gives tau_h(k), the controller the motor torque request and
  the brake magnitude, which are applied d samples later (Device.delay), plus
  ``Device.fractional_delay`` t_f inside the sample (the previous commands
  hold until kT + t_f, on the sub-step grid), and held (ZOH) for one period;
* between samples the linear part (inertia, viscous damping, passive
  operator, current loop, held inputs) is integrated exactly with the matrix
  exponential (:mod:`stabkit.simulation.linear`); the brake's and the
  mechanism's Coulomb friction are resolved on ``substeps`` sub-steps per
  sample: while sliding the friction is a constant torque -sign(omega) F,
  a velocity zero crossing inside a sub-step is located on the exact solution
  (Taylor series, bisection) and the shaft sticks there if the remaining
  torque is within the static limit F (Karnopp 1985, "Computer simulation of
  stick-slip friction in mechanical dynamic systems"), otherwise it slides
  the other way; break-away from rest is checked at sub-step starts.
  F = max(min(brake command, brake tau_max), residual) + coulomb.
* an exact energy ledger is integrated alongside (quadratic integrals by
  Van Loan's method; friction work F |dtheta| per sliding segment).

With every nonlinearity off (no encoder, no brake, no Coulomb, no motor
saturation reached) the sampled positions are those of the ZOH discrete-time
model (tests/test_sim_linear.py checks this against python-control).

The run is assembled once (:func:`stabkit.simulation.setup.build_setup`:
validated models and options, per-member parameters, the discretised linear
model) into a frozen :class:`~stabkit.simulation.setup.SimSetup`, which one
engine integrates: :mod:`stabkit.simulation.engine_numpy` (the reference) or
:mod:`stabkit.simulation.engine_numba` (the JIT kernels).
"""
from __future__ import annotations

from typing import Any, Mapping

from ..models.actuators import Brake, Device, Encoder, Motor
from .result import SimResult
from .setup import BATCH_PARAMS, MAX_SUBSTEPS, WORK_BUDGET, build_setup, estimate_memory

__all__ = ["simulate", "estimate_memory", "BATCH_PARAMS", "MAX_SUBSTEPS", "WORK_BUDGET"]

#: dispatch switch of the dedicated linear-wall kernel (tests turn it off to compare with the general kernel)
_WALL_FASTPATH = True
#: bound of the numba engine's event buffers per chunk of members [bytes]
_MAX_EVENT_BYTES = 256 * 2**20


def simulate(device: Device, motor: Motor | None = None, brake: Brake | None = None,
             encoder: Encoder | None = None, operator=None, environment=None, controller=None,
             duration: float = 1.0, *, batch: Mapping[str, Any] | None = None,
             substeps: int | None = None, velocity_filter_hz: float | None = None,
             quantizer: str = "round", keep_series: bool = True, record_every: int = 1,
             events: bool = True, max_events: int = 500, max_memory: float = 4 * 2**30,
             theta_limit: float = 1e3, omega_limit: float = 1e5, engine: str = "auto",
             wall_measures: bool = False) -> SimResult:
    """Simulate the sampled-data hybrid device for many parameter sets at once.

    Parameters
    ----------
    device, motor, brake, encoder : models
        :class:`~stabkit.models.actuators.Device` etc.; ``motor=None`` is a
        passive-only device, ``brake=None`` an active-only one,
        ``encoder=None`` an ideal (unquantized) position sensor.
    operator : NoOperator | ImpedanceOperator | TorqueOperator, optional
        Default ``NoOperator()`` (released at rest at 0).
    environment : LTIEnvironment | SpringDamperWall | UnilateralWall | ActiveSpring | FunctionEnvironment
        Default: none (tau_h = 0).
    controller : controller dataclass
        Default :class:`~stabkit.models.controllers.MotorOnly`.
    duration : float
        Simulated time [s]; ``round(duration / T)`` samples.
    batch : dict, optional
        Per-member overrides (arrays broadcast together to the batch shape);
        keys in :data:`BATCH_PARAMS` (e.g. ``{"K": K_grid, "B": B_grid}``).
    substeps : int, optional
        Sub-steps per sample; default 1 without friction, else 8 (raised
        automatically so that |eig(M)| T / substeps <= 0.5 with friction, <= 1 without).
    velocity_filter_hz : float, optional
        First-order low-pass on the backward-difference velocity,
        omega_hat(k) = a omega_hat(k-1) + (1 - a) dtheta*/T, a = exp(-2 pi f T).
    quantizer : {"round", "floor"}
        Encoder rounding: mid-tread (analysis convention, Abbott & Okamura
        2005) or truncation.
    keep_series : bool
        False keeps summaries only (for large sweeps).
    record_every : int
        Keep every n-th sample of the series.
    events : bool
        Record the event lists (costs a little per change).
    max_memory : float
        Refuse (SimulationError naming ``duration`` or ``substeps``) if the run's
        arrays (series, the operator's input on the sub-step grid, events,
        per-member state: :func:`estimate_memory`) would exceed this [bytes].
    theta_limit, omega_limit : float
        A member whose |theta| or |omega| exceeds these (or whose state, ledger
        or environment torque is not finite) is declared diverged, frozen at
        its last finite state and flagged; a runaway inside the limits is
        flagged too (:class:`SimResult` ``stable``, ``reason``). A member that
        starts beyond them is diverged at t = 0; an operator whose intended
        motion leaves them is refused (InputError).
    engine : {"auto", "numba", "numpy"}
        ``"numba"``: the JIT kernel of :mod:`stabkit.simulation.kernel_numba`
        (members in parallel threads, compiled once per machine and cached on
        disk); ``"numpy"``: the vectorised reference implementation (needed for
        a :class:`~stabkit.models.environment.FunctionEnvironment`);
        ``"auto"``: numba when it is installed and the environment is not a
        Python function. Both give the same results (to rounding).
    wall_measures : bool
        Also compute, inside the dedicated wall kernel and at the samples
        ``0, record_every, 2 record_every, ...`` (the instants ``keep_series``
        would record), the measurements of a released device that
        :func:`stabkit.sweep.scenario.measure_released` otherwise takes from
        the series: the Colgate-Schenkel storage function
        ``H = J_t omega^2/2 + U_sat(theta - theta_w) + |B| T omega^2/2``
        (Colgate & Schenkel 1997), its first value and largest
        rise above its running minimum, and the sums of the least-squares fit
        ``-tau_m = K_d x + B_d omega``; they land in
        :attr:`SimResult.wall_measures`. Needs the run to take the dedicated
        kernel (numba; MotorOnly, spring-damper wall, no operator, brake,
        Coulomb friction or current lag, one sub-step): InputError otherwise.

    Returns
    -------
    SimResult
    """
    setup = build_setup(device, motor, brake, encoder, operator, environment, controller, duration, batch=batch,
                        substeps=substeps, velocity_filter_hz=velocity_filter_hz, quantizer=quantizer,
                        keep_series=keep_series, record_every=record_every, events=events,
                        max_events=max_events, max_memory=max_memory, theta_limit=theta_limit,
                        omega_limit=omega_limit, engine=engine, wall_measures=wall_measures,
                        wall_fastpath=_WALL_FASTPATH, max_event_bytes=_MAX_EVENT_BYTES)
    if setup.engine == "numba":  # imported on first use: numba's import is slow and optional
        from . import engine_numba as engine_module
    else:
        from . import engine_numpy as engine_module
    return engine_module.run(setup)
