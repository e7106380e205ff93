"""Batched closed-loop simulation of the hybrid haptic device.

The physical device is continuous, the controller sampled (DESIGN.md, "The
simulator"; paper Fig. 4 and Fig. 7b):

* at every sample kT the encoder quantizes theta (mid-tread
  ``theta* = q floor(theta/q + 1/2)``, q = 2 pi / counts, or ``"floor"``:
  ``q floor(theta/q)`` as an incremental counter reads), the velocity is the
  backward difference of theta* (optionally low-pass filtered), the
  environment gives tau_h(k), the controller the motor torque request and
  the brake magnitude, which are applied d samples later (Device.delay) and
  held (ZOH) for one period;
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
"""
from __future__ import annotations

import contextvars
import dataclasses
import math
from typing import Any, Mapping

import numpy as np

from .._checks import positive, positive_int
from ..errors import InputError, SimulationError
from ..models.actuators import Brake, Device, Encoder, Motor
from ..models.controllers import CONTROLLER_CODES
from ..models.controllers import MotorOnly
from ..models.environment import (ActiveSpring, FunctionEnvironment, LTIEnvironment,
                                  SpringDamperWall, UnilateralWall)
from ..models.operator import ImpedanceOperator, NoOperator, TorqueOperator, check_resolvable
from . import linear as L
from .control_laws import control_step
from .result import LEDGER, SERIES, WHY_ENV, WHY_LIMIT, WHY_NONFINITE, SimResult, verdicts

__all__ = ["simulate", "estimate_memory", "BATCH_PARAMS"]

# name -> (constraint, description)
#: most sub-steps per sample (stiff or nearly massless devices beyond it are refused, not run for hours)
MAX_SUBSTEPS = 10_000

BATCH_PARAMS = {
    "J": ("positive", "device inertia [kg m^2]"),
    "b": ("nonnegative", "device viscous damping [N m s/rad]"),
    "coulomb": ("nonnegative", "device Coulomb friction [N m]"),
    "tau_max": ("nonnegative", "motor saturation [N m]"),
    "current_lag": ("nonnegative", "motor current-loop time constant [s]"),
    "brake_tau_max": ("nonnegative", "brake maximum torque [N m]"),
    "residual": ("nonnegative", "brake off-state torque [N m]"),
    "viscous": ("nonnegative", "brake viscous part [N m s/rad]"),
    "m_h": ("nonnegative", "operator hand mass [kg m^2]"),
    "b_h": ("nonnegative", "operator damping [N m s/rad]"),
    "k_h": ("nonnegative", "operator stiffness [N m/rad]"),
    "theta0": ("finite", "initial position [rad]"),
    "omega0": ("finite", "initial velocity [rad/s]"),
    "K": ("nonnegative", "wall stiffness [N m/rad]"),
    "B": ("finite", "environment damping [N m s/rad]"),
    "theta_w": ("finite", "environment position [rad]"),
    "k1": ("nonnegative", "active spring compression stiffness [N m/rad]"),
    "k2": ("nonnegative", "active spring decompression stiffness [N m/rad]"),
    "B_brake": ("nonnegative", "brake damping of BrakeDamping [N m s/rad]"),
    "tau_sat": ("nonnegative", "controller's motor saturation [N m]"),
    "k_lim": ("nonnegative", "stiffness bound [N m/rad]"),
    "b_eff": ("nonnegative", "Kim-Ryu damping [N m s/rad]"),
}

_ENV_LTI, _ENV_UNI, _ENV_ACTIVE, _ENV_FN, _ENV_NONE = range(5)
_BYTES_PER_SAMPLE = 8 * (len(SERIES) + len(LEDGER))


#: Work a caller still allows, as a one-element list [sub-steps x samples x members] (None: no limit).
#: The validation sets it so that its many runs together stay practical; each run is charged before it starts.
WORK_BUDGET: contextvars.ContextVar = contextvars.ContextVar("stabkit_work_budget", default=None)

#: bytes of one recorded event in the result's Python lists ((time, name) tuple and its float), and in the kernel
_EVENT_BYTES = 120 + 9
#: per-member arrays whatever the length of the run: parameters, propagators, state, summaries
_MEMBER_BYTES = 8 * (64 + 6 * L.NZ * L.NZ)
#: rows of the operator's sub-step grid evaluated at once (bounds the trajectory's temporaries)
_OP_ROWS = 1 << 15


def estimate_memory(n_members: int, n_samples: int, keep_series: bool = True, *, n_steps: int = 0,
                    substeps: int = 1, operator_grid: bool = False, max_events: int = 0) -> int:
    """Peak bytes of a run's arrays, before any is allocated.

    Parameters
    ----------
    n_members : int
        Batch size.
    n_samples : int
        Recorded samples per member (``n_steps // record_every + 1``).
    keep_series : bool
        The series (``SERIES`` and ``LEDGER``, float64) are kept.
    n_steps, substeps : int
        Samples of the run and sub-steps per sample.
    operator_grid : bool
        The operator's input is tabulated on the whole sub-step grid (the
        numba engine with an impedance or torque operator): two float64
        tables of ``(n_steps + 1) x (substeps + 1)`` plus one block of
        trajectory temporaries.
    max_events : int
        Events kept per member (0: none).

    Returns
    -------
    int
        Bytes; summaries alone are O(n_members).
    """
    series = _BYTES_PER_SAMPLE * n_samples if keep_series else 0
    op = 0
    if operator_grid:
        rows = n_steps + 1
        op = 8 * (2 * rows * (substeps + 1) + 12 * min(rows, _OP_ROWS) * (substeps + 1))
    return int(n_members * (series + _MEMBER_BYTES + _EVENT_BYTES * max_events) + op)


def _memory_refusal(need: int, max_memory: float, *, nb: int, n_steps: int, n_rec: int, N: int, T: float,
                    duration: float, keep_series: bool, op_bytes: int, substeps_given: bool) -> SimulationError:
    """The one-line refusal naming the field that drives the estimate (duration, or substeps).

    The field is also in ``.field``, for callers that know where it came from
    (a spec's scenario, the validation's own runs) to name it in their terms.
    """
    gib = 2**30
    parts = [f"series {nb * _BYTES_PER_SAMPLE * n_rec / gib:.3g} GiB" if keep_series else "",
             f"operator input on the sub-step grid {op_bytes / gib:.3g} GiB" if op_bytes else ""]
    detail = ", ".join(x for x in parts if x)
    field = "substeps" if substeps_given and op_bytes > need / 2 else "duration"
    cure = ("fewer substeps" if field == "substeps" else "a shorter duration")
    if keep_series:
        cure += ", summaries only (no series) or a coarser recording"
    err = SimulationError(f"{field}: {duration:g} s at T = {T:g} s is {n_steps} samples x {N} sub-steps x {nb} "
                          f"member(s): the run would need about {need / gib:.2f} GiB ({detail}), more than the "
                          f"{max_memory / gib:.2f} GiB allowed; use {cure}")
    err.field = field
    return err


def _check_batch(name, v):
    if name not in BATCH_PARAMS:
        raise InputError(f"batch[{name!r}]", f"unknown parameter; expected one of {sorted(BATCH_PARAMS)}")
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"batch[{name!r}]", "expected numbers") from None
    if not np.all(np.isfinite(a)):
        raise InputError(f"batch[{name!r}]", "values must be finite")
    kind = BATCH_PARAMS[name][0]
    if kind == "positive" and np.any(a <= 0):
        raise InputError(f"batch[{name!r}]", "values must be > 0")
    if kind == "nonnegative" and np.any(a < 0):
        raise InputError(f"batch[{name!r}]", "values must be >= 0")
    return a


def _check_initial_state(p, Jt, from_hand):
    """An initial kinetic energy that overflows leaves nothing to account: refuse it.

    (A start merely beyond the divergence limits is a member diverged at t = 0, see ``verdicts``.)
    """
    with np.errstate(over="ignore"):
        ke = 0.5 * Jt * p["omega0"] ** 2
    if not np.all(np.isfinite(ke)):
        src = " (the hand's omega_d(0) unless omega0 is given)" if from_hand else ""
        raise InputError("omega0", f"the initial kinetic energy (J + m_h) omega0^2 / 2 overflows{src}")


class _Events:
    """Per-member event lists, recorded on changes of boolean flags."""

    def __init__(self, n, max_events):
        self.lists = [[] for _ in range(n)]
        self.prev = {}
        self.max = max_events

    def flag(self, t, key, on_name, off_name, cur, alive):
        prev = self.prev.get(key)
        self.prev[key] = cur
        if prev is None:
            idx = np.nonzero(cur & alive)[0]
            for i in idx:
                self._add(i, t, on_name)
            return
        ch = (cur != prev) & alive
        if ch.any():
            for i in np.nonzero(ch)[0]:
                self._add(i, t, on_name if cur[i] else off_name)

    def add(self, t, name, mask):
        for i in np.nonzero(mask)[0]:
            self._add(i, t, name)

    def _add(self, i, t, name):
        lst = self.lists[i]
        if len(lst) < self.max:
            lst.append((float(t), name))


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
    if not isinstance(device, Device):
        raise InputError("device", f"expected a Device, got {type(device).__name__}")
    for name, obj, cls in (("motor", motor, Motor), ("brake", brake, Brake), ("encoder", encoder, Encoder)):
        if obj is not None and not isinstance(obj, cls):
            raise InputError(name, f"expected a {cls.__name__} or None, got {type(obj).__name__}")
    operator = NoOperator() if operator is None else operator
    if not isinstance(operator, (NoOperator, ImpedanceOperator, TorqueOperator)):
        raise InputError("operator", f"expected NoOperator, ImpedanceOperator or TorqueOperator, got {type(operator).__name__}")
    controller = MotorOnly() if controller is None else controller
    cname = getattr(controller, "name", None)
    if cname not in CONTROLLER_CODES:
        raise InputError("controller", f"expected one of the controllers of stabkit.models.controllers, got {controller!r}")
    code = CONTROLLER_CODES[cname]
    if quantizer not in ("round", "floor"):
        raise InputError("quantizer", f"expected 'round' or 'floor', got {quantizer!r}")
    if engine not in ("auto", "numba", "numpy"):
        raise InputError("engine", f"expected 'auto', 'numba' or 'numpy', got {engine!r}")
    duration = positive("duration", duration)
    record_every = positive_int("record_every", record_every)
    for name, lim in (("theta_limit", theta_limit), ("omega_limit", omega_limit)):
        try:
            ok = float(lim) > 0  # NaN compares false; inf allowed (no limit)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(name, f"expected a number > 0 (inf: no limit), got {lim!r}")
    theta_limit, omega_limit = float(theta_limit), float(omega_limit)
    if not isinstance(wall_measures, (bool, np.bool_)):
        raise InputError("wall_measures", f"expected True or False, got {wall_measures!r}")
    wall_measures = bool(wall_measures)
    T = device.T
    n_steps = int(round(duration / T))
    if n_steps < 1:
        raise InputError("duration", f"must be at least one sample (T = {T:g} s), got {duration:g}")

    # ---- parameters (scalars from the models, then batch overrides) ----
    theta0, omega0 = 0.0, 0.0
    m_h = b_h = k_h = 0.0
    if isinstance(operator, ImpedanceOperator):
        theta0, omega0 = operator.initial_state()
        m_h, b_h, k_h = operator.m_h, operator.b_h, operator.k_h
    else:
        theta0, omega0 = operator.theta0, operator.omega0
    prm = dict(J=device.J, b=device.b, coulomb=device.coulomb,
               tau_max=motor.tau_max if motor else 0.0,
               current_lag=motor.current_lag if motor else 0.0,
               brake_tau_max=brake.tau_max if brake else 0.0,
               residual=brake.residual if brake else 0.0,
               viscous=brake.viscous if brake else 0.0,
               m_h=m_h, b_h=b_h, k_h=k_h, theta0=theta0, omega0=omega0,
               K=0.0, B=0.0, theta_w=0.0, k1=0.0, k2=0.0,
               B_brake=getattr(controller, "B_brake", 0.0),
               tau_sat=getattr(controller, "tau_sat", None),
               k_lim=getattr(controller, "k_lim", None),
               b_eff=getattr(controller, "b_eff", None))
    env = environment
    if env is None:
        ekind, side = _ENV_NONE, 1
    elif isinstance(env, (SpringDamperWall, LTIEnvironment)):
        ekind, side = _ENV_LTI, 1
        prm["theta_w"] = env.theta_w
        if isinstance(env, SpringDamperWall):
            prm["K"], prm["B"] = env.K, env.B
    elif isinstance(env, UnilateralWall):
        ekind, side = _ENV_UNI, env.side
        prm.update(K=env.K, B=env.B, theta_w=env.theta_w)
    elif isinstance(env, ActiveSpring):
        ekind, side = _ENV_ACTIVE, env.side
        prm.update(k1=env.k1, k2=env.k2, theta_w=env.theta_w)
    elif isinstance(env, FunctionEnvironment):
        ekind, side = _ENV_FN, 1
    else:
        raise InputError("environment", f"unsupported environment {type(env).__name__}")
    if batch:
        if isinstance(env, LTIEnvironment) and ({"K", "B"} & set(batch)):
            raise InputError("batch", "K and B apply to SpringDamperWall/UnilateralWall, not to a general LTIEnvironment")
        if not isinstance(operator, ImpedanceOperator) and ({"m_h", "b_h", "k_h"} & set(batch)):
            raise InputError("batch", "m_h, b_h, k_h need an ImpedanceOperator")
        over = {k: _check_batch(k, v) for k, v in batch.items()}
    else:
        over = {}
    prm.update(over)
    if prm["tau_sat"] is None:
        prm["tau_sat"] = prm["tau_max"]
    if prm["b_eff"] is None:
        prm["b_eff"] = prm["b"]
    if prm["k_lim"] is None:
        # The stiffest passive spring with d samples of delay, 2b/((2d+1)T)
        # (Colgate & Schenkel 1997; k_lim = 2b/T of paper sec. 4.2 for d = 0).
        prm["k_lim"] = 2.0 * np.asarray(prm["b"], float) / ((2 * device.delay + 1) * T)
    try:
        arrs = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in prm.values()])
    except ValueError:
        raise InputError("batch", "parameter arrays do not broadcast to one batch shape: "
                         + ", ".join(f"{k}{np.shape(v)}" for k, v in over.items())) from None
    batch_shape = arrs[0].shape
    nb = int(np.prod(batch_shape)) if batch_shape else 1
    p = {k: np.ascontiguousarray(a).reshape(nb).astype(float) for k, a in zip(prm, arrs)}

    n_rec = n_steps // record_every + 1

    # ---- linear propagators ----
    Jt = p["J"] + p["m_h"]
    bt = p["b"] + p["b_h"] + p["viscous"]
    lag = p["current_lag"]
    a_m = np.where(lag > 0, 1.0 / np.where(lag > 0, lag, 1.0), 0.0)
    M, Ms = L.system_matrices(Jt, bt, p["k_h"], a_m)
    friction = brake is not None or np.any(p["coulomb"] > 0)
    if substeps is None:
        N = 8 if friction else 1
    else:
        N = positive_int("substeps", substeps)
    # The Taylor series of the friction sub-steps needs |eig(M)| h <= 0.5, and
    # Van Loan's ledger integrals lose all precision (exp(+|eig| h) blocks) when
    # |eig(M)| h is large, e.g. for a stiff hand: bound it in every case.
    rho = L.spectral_step(M, T)
    N = max(N, int(math.ceil(rho / (0.5 if friction else 1.0))))
    if N > MAX_SUBSTEPS:
        raise InputError("substeps", f"the device needs {N} sub-steps per sample (|eig| T = {rho:.3g}: inertia "
                         f"J + m_h tiny against b, b_h, k_h or T), more than {MAX_SUBSTEPS}; use a larger J, "
                         "a shorter T or a softer hand")
    # every array of the run, counted before the first large one is allocated
    op_grid = _use_numba(engine, ekind) and isinstance(operator, (ImpedanceOperator, TorqueOperator))
    n_ev = max_events if events else 0
    need = estimate_memory(nb, n_rec, keep_series, n_steps=n_steps, substeps=N, operator_grid=op_grid,
                           max_events=n_ev)
    if need > max_memory:
        op_bytes = need - estimate_memory(nb, n_rec, keep_series, max_events=n_ev)
        raise _memory_refusal(need, max_memory, nb=nb, n_steps=n_steps, n_rec=n_rec, N=N, T=T, duration=duration,
                              keep_series=keep_series, op_bytes=op_bytes, substeps_given=substeps is not None)
    budget = WORK_BUDGET.get()
    if budget is not None:
        work = nb * n_steps * N
        if work > budget[0]:
            err = SimulationError(f"{'substeps' if N > 64 else 'duration'}: {duration:g} s at T = {T:g} s is "
                                  f"{n_steps} samples x {N} sub-steps x {nb} member(s) = {work:.3g} sub-steps, "
                                  f"more than the {max(budget[0], 0):.3g} left of this job's budget")
            err.field = "substeps" if N > 64 else "duration"
            raise err
        budget[0] -= work
    h = T / N
    check_resolvable(operator, T, N, theta_limit, omega_limit)
    _check_initial_state(p, Jt, isinstance(operator, ImpedanceOperator))
    # unique parameter sets share propagators
    key = np.stack([Jt, bt, p["k_h"], a_m], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    Mu, Msu = L.system_matrices(uniq[:, 0], uniq[:, 1], uniq[:, 2], uniq[:, 3])
    Phi_u, W_u = L.propagators(Mu, h)
    Phis_u = scipy_expm(Msu * h)
    Phi, W, Phis = Phi_u[inv], W_u[inv], Phis_u[inv]

    # ---- state ----
    z = np.zeros((nb, L.NZ))
    z[:, L.I_TH] = p["theta0"]
    z[:, L.I_OM] = p["omega0"]
    q = encoder.resolution if encoder is not None else 0.0

    def quant(th):
        if q == 0.0:
            return th.copy()
        if quantizer == "round":
            return q * np.floor(th / q + 0.5)
        return q * np.floor(th / q)

    thq_prev = quant(z[:, L.I_TH])
    om_hat = np.zeros(nb)
    a_f = math.exp(-2 * math.pi * velocity_filter_hz * T) if velocity_filter_hz else 0.0
    if velocity_filter_hz is not None:
        positive("velocity_filter_hz", velocity_filter_hz)

    # environment state
    if ekind == _ENV_LTI:
        if isinstance(env, SpringDamperWall):
            num = np.stack([p["K"] + p["B"] / T, -p["B"] / T], axis=1)
            den = np.tile([1.0, 0.0], (nb, 1))
        else:
            den = np.tile(env.den, (nb, 1))
            num = np.zeros_like(den)
            num[:, den.shape[1] - env.num.size:] = env.num
        x0 = thq_prev - p["theta_w"]
        xh = np.repeat(x0[:, None], den.shape[1], axis=1)  # x(k), x(k-1), ...
        dc_den = den.sum(axis=1)
        dc = np.where(np.abs(dc_den) > 1e-300, num.sum(axis=1) / np.where(np.abs(dc_den) > 1e-300, dc_den, 1.0), 0.0)
        yh = np.repeat((dc * x0)[:, None], max(den.shape[1] - 1, 1), axis=1)
    kchoice = p["k1"].copy()
    env_state = env.state0 if ekind == _ENV_FN else None

    if wall_measures and not (_use_numba(engine, ekind) and isinstance(env, SpringDamperWall)):
        raise InputError("wall_measures", "in-kernel measurements need the dedicated wall kernel (numba engine, "
                         "SpringDamperWall environment); pass wall_measures=False and keep_series=True and measure "
                         "the series instead")
    if _use_numba(engine, ekind):
        lti = (num, den) if ekind == _ENV_LTI else None
        return _run_numba(p, batch_shape, nb, n_steps, N, h, T, device.delay, code, cname, ekind, side,
                          q, quantizer, a_f, operator, brake is not None, friction, keep_series,
                          record_every, n_rec, events, max_events, theta_limit, omega_limit,
                          inv, Mu, Phi_u, W_u, Phis_u, Msu, lti, Jt, a_m, wall_measures)

    cst = {"E": np.zeros(nb), "tau_sb": np.zeros(nb), "tau_prev": np.zeros(nb)}
    d = device.delay
    buf_um = np.zeros((d + 1, nb))
    buf_ub = np.zeros((d + 1, nb))

    led = {k: np.zeros(nb) for k in LEDGER}
    KE0 = 0.5 * Jt * z[:, L.I_OM] ** 2
    led["KE"] = KE0.copy()

    rec = {k: np.empty((n_rec, nb)) for k in SERIES + LEDGER} if keep_series else None
    t_rec = np.empty(n_rec) if keep_series else None

    alive = np.ones(nb, dtype=bool)
    diverged_at = np.full(nb, np.inf)
    why = np.zeros(nb)
    xpre = np.zeros(nb)  # max |theta - theta_w| up to the tail's first sample (runaway test of _result)
    wm_t = np.zeros(nb)  # W_motor, W_operator at the tail's first sample
    wo_t = np.zeros(nb)
    min_W = np.zeros(nb)
    min_Em = np.zeros(nb)
    min_E = np.zeros(nb)
    max_pen = np.zeros(nb)
    tail_lo = np.full(nb, np.inf)
    tail_hi = np.full(nb, -np.inf)
    led_err = np.zeros(nb)
    ev = _Events(nb, max_events) if events else None
    last_sign = np.zeros(nb)
    tail_start = int(0.75 * n_steps)

    kh, bh = p["k_h"], p["b_h"]
    Fc = p["coulomb"]
    tmax = p["tau_max"]
    grid = np.arange(N + 1) * h

    for k in range(n_steps + 1):
        tk = k * T
        th = z[:, L.I_TH]
        thq = quant(th)
        dth = thq - thq_prev
        om_raw = dth / T
        om_hat = a_f * om_hat + (1.0 - a_f) * om_raw if k > 0 else np.zeros(nb)
        if k == 0:
            dth = np.zeros(nb)
        thq_prev = thq
        # ---- environment ----
        if ekind == _ENV_NONE:
            tau_h = np.zeros(nb)
            contact = np.zeros(nb, dtype=bool)
        elif ekind == _ENV_LTI:
            x = thq - p["theta_w"]
            xh = np.roll(xh, 1, axis=1)
            xh[:, 0] = x
            y = np.sum(num * xh, axis=1)
            if den.shape[1] > 1:
                y = y - np.sum(den[:, 1:] * yh[:, :den.shape[1] - 1], axis=1)
            y = y / den[:, 0]
            if den.shape[1] > 1:
                yh = np.roll(yh, 1, axis=1)
                yh[:, 0] = y
            tau_h = -y
            contact = x > 0
        else:
            x = thq - p["theta_w"]
            pen = side * x > 0
            contact = pen
            if ekind == _ENV_UNI:
                tau_h = np.where(pen, -p["K"] * x - p["B"] * om_hat, 0.0)
            elif ekind == _ENV_ACTIVE:
                sv = side * om_hat
                kchoice = np.where(sv > 0, p["k1"], np.where(sv < 0, p["k2"], kchoice))
                kchoice = np.where(pen, kchoice, p["k1"])
                tau_h = np.where(pen, -kchoice * x, 0.0)
            else:
                out = env.fn(thq, om_hat, env_state, tk)
                try:
                    tau_h, env_state = out
                except (TypeError, ValueError):
                    raise InputError("environment", "fn must return (tau_h, new_state)") from None
                tau_h = np.broadcast_to(np.asarray(tau_h, dtype=float), (nb,)).copy()
                if not np.all(np.isfinite(tau_h)):
                    raise SimulationError("FunctionEnvironment returned a non-finite torque")
                contact = (np.asarray(env.contact(thq), bool) if env.contact else tau_h != 0)
        # ---- controller ----
        um, ub, S, alpha = control_step(code, tau_h, om_hat, dth, T, cst, p)
        P = -tau_h * om_hat
        slot = k % (d + 1)
        buf_um[slot] = um
        buf_ub[slot] = ub
        app = (k - d) % (d + 1)
        um_a, ub_a = buf_um[app], buf_ub[app]
        tcmd = np.clip(um_a, -tmax, tmax)
        z[:, L.I_TC] = tcmd
        z[:, L.I_TM] = np.where(a_m > 0, z[:, L.I_TM], tcmd)
        Fb = np.maximum(np.minimum(ub_a, p["brake_tau_max"]), p["residual"]) if brake is not None else np.zeros(nb)
        Ff = Fb + Fc
        # ---- operator feed-forward on the sub-step grid ----
        tg = tk + grid
        if isinstance(operator, ImpedanceOperator):
            # theta_d is followed as the piecewise-linear interpolant of its values on the
            # sub-step grid (first-order hold), omega_d = its slope: exact for such inputs.
            thd, _ = operator.trajectory(tg)
            sl = np.diff(thd) / h
            f0 = kh[:, None] * thd[None, :-1] + bh[:, None] * sl[None, :]
            f1 = kh[:, None] * sl[None, :]
            U = 0.5 * kh * (thd[0] - th) ** 2
            tau_z = f0[:, 0] - kh * th - bh * z[:, L.I_OM]
        elif isinstance(operator, TorqueOperator):
            if operator.hold == "zoh":
                f0 = np.broadcast_to(operator(np.array([tk]))[0], (nb, N))
                f1 = np.zeros((nb, N))
            else:
                tq = operator(tg)
                f0 = np.broadcast_to(tq[None, :-1], (nb, N))
                f1 = np.broadcast_to((np.diff(tq) / h)[None, :], (nb, N))
            U = np.zeros(nb)
            tau_z = f0[:, 0].copy()
        else:
            f0 = np.zeros((nb, N))
            f1 = f0
            U = np.zeros(nb)
            tau_z = np.zeros(nb)
        led["U_operator"] = U
        # ---- bookkeeping at kT ----
        resid = led["KE"] - KE0 - (led["W_operator"] + led["W_motor"] - led["D_brake"]
                                  - led["D_viscous"] - led["D_coulomb"])
        led_err = np.maximum(led_err, np.abs(resid))
        min_W = np.minimum(min_W, led["W_operator"])
        min_Em = np.minimum(min_Em, -led["W_motor"])
        min_E = np.minimum(min_E, cst["E"])
        pen_now = side * (th - p["theta_w"]) if ekind != _ENV_NONE else np.zeros(nb)
        max_pen = np.maximum(max_pen, pen_now)
        if k >= tail_start:
            tail_lo = np.minimum(tail_lo, th)
            tail_hi = np.maximum(tail_hi, th)
        if k <= tail_start:
            xpre = np.maximum(xpre, np.abs(th - p["theta_w"]))
            if k == tail_start:
                wm_t = led["W_motor"].copy()
                wo_t = led["W_operator"].copy()
        if ev is not None:
            ev.flag(tk, "contact", "contact", "release", contact, alive)
            ev.flag(tk, "msat", "motor_saturated", "motor_unsaturated",
                    (np.abs(um) >= tmax * (1 - 1e-12)) & (tmax > 0) & (um != 0), alive)
            ev.flag(tk, "brake", "brake_on", "brake_off", ub > 1e-12, alive)
            ev.flag(tk, "E", "observer_negative", "observer_nonnegative", cst["E"] < 0, alive)
            ev.flag(tk, "P", "power_negative", "power_nonnegative", P < 0, alive)
            sg = np.sign(om_hat)
            rev = (sg != 0) & (last_sign != 0) & (sg != last_sign) & alive
            if rev.any():
                ev.add(tk, "reversal", rev)
            last_sign = np.where(sg != 0, sg, last_sign)
        if keep_series and k % record_every == 0:
            r = k // record_every
            t_rec[r] = tk
            vals = dict(theta=th, omega=z[:, L.I_OM], theta_q=thq, omega_hat=om_hat, tau_h=tau_h,
                        tau_m=z[:, L.I_TM], tau_b=Fb, tau_z=tau_z, S=S, alpha=alpha, E=cst["E"], P=P)
            for name in SERIES:
                rec[name][r] = vals[name]
            for name in LEDGER:
                rec[name][r] = led[name]
        if k == n_steps:
            break
        # ---- integrate one sample ----
        z_old = z.copy()
        led_old = {kk: v.copy() for kk, v in led.items()}
        for i in range(N):
            z[:, L.I_F] = f0[:, i]
            z[:, L.I_F1] = f1[:, i]
            zn, qi, absd = _substep(z, Phi, W, Phis, M, Ms, kh, Ff, h)
            th0 = z[:, L.I_TH]
            th1 = zn[:, L.I_TH]
            led["W_motor"] += qi[:, 1]
            led["D_viscous"] += p["b"] * qi[:, 0]
            led["D_brake"] += p["viscous"] * qi[:, 0] + Fb * absd
            led["D_coulomb"] += Fc * absd
            led["W_operator"] += qi[:, 2] - 0.5 * kh * (th1 * th1 - th0 * th0) - bh * qi[:, 0]
            z = zn
        led["KE"] = 0.5 * Jt * z[:, L.I_OM] ** 2
        env_bad = ~(np.abs(tau_h) < np.inf)  # the environment's own state overflowed (e.g. an unstable H)
        nonfinite = ~np.all(np.isfinite(z), axis=1) | ~np.isfinite(led["KE"])
        nonfinite |= ~np.isfinite(led["W_operator"] + led["W_motor"] + led["D_brake"] + led["D_viscous"]
                                  + led["D_coulomb"])
        limit = (np.abs(z[:, L.I_TH]) > theta_limit) | (np.abs(z[:, L.I_OM]) > omega_limit)
        code_now = np.where(env_bad, WHY_ENV, np.where(nonfinite, WHY_NONFINITE, np.where(limit, WHY_LIMIT, 0)))
        newly = (code_now > 0) & alive
        if newly.any():
            why[newly] = code_now[newly]
            diverged_at[newly] = (k + 1) * T
            alive &= ~newly
            if ev is not None:
                ev.add((k + 1) * T, "diverged", newly)
        if not alive.all():
            dead = ~alive
            z[dead] = z_old[dead]
            for kk in led:
                led[kk][dead] = led_old[kk][dead]

    series = ledger = None
    if keep_series:
        series = {k: rec[k].T for k in SERIES}
        ledger = {k: rec[k].T for k in LEDGER}
    return _result(batch_shape, T, n_steps, N, cname, t_rec, series, ledger, alive, diverged_at, min_W,
                   min_Em, min_E, max_pen, tail_lo, tail_hi, led_err, led, KE0,
                   ev.lists if ev is not None else None, p, why, xpre, wm_t, wo_t, q, theta_limit, omega_limit)


def _use_numba(engine, ekind):
    if engine == "numpy":
        return False
    from .kernel_numba import HAVE_NUMBA

    if engine == "numba":
        if not HAVE_NUMBA:
            raise InputError("engine", "engine='numba' needs the numba package (pip install numba)")
        if ekind == _ENV_FN:
            raise InputError("engine", "a FunctionEnvironment (Python callable) runs only in engine='numpy'")
        return True
    return HAVE_NUMBA and ekind != _ENV_FN


def _result(shape, T, n_steps, N, cname, t_rec, series, ledger, alive, diverged_at, min_W, min_Em, min_E,
            max_pen, tail_lo, tail_hi, led_err, led, KE0, events, p, why, xpre, wm_t, wo_t, q, theta_limit,
            omega_limit):
    """SimResult from flat (n_members,) summaries and (n_members, n_rec) series (both engines)."""

    def rs(a):
        return a.reshape(shape) if shape else a.reshape(())[()]

    vd = verdicts(alive, diverged_at, why, min_W, led, KE0, tail_lo, tail_hi, xpre, wm_t, wo_t, p["theta_w"], q,
                  n_steps * T, theta_limit, omega_limit, p["theta0"], p["omega0"])
    if series is not None:
        n_rec = t_rec.size
        series = {k: v.reshape(shape + (n_rec,)) for k, v in series.items()}
        ledger = {k: v.reshape(shape + (n_rec,)) for k, v in ledger.items()}
    return SimResult(
        batch_shape=tuple(shape), T=T, duration=n_steps * T, substeps=N, controller=cname,
        t=t_rec, series=series, ledger=ledger,
        stable=rs(vd["stable"]), diverged_at=rs(vd["diverged_at"]), passive=rs(vd["passive"]),
        min_operator_work=rs(min_W), min_motor_energy=rs(min_Em), min_observer=rs(min_E),
        max_penetration=rs(max_pen), tail_ptp=rs(tail_hi - tail_lo), ledger_error=rs(led_err),
        final_ledger={k: rs(v.copy()) for k, v in led.items()},
        events=events,
        params={k: rs(v) for k, v in p.items()},
        passive_known=rs(vd["passive_known"]), reason=rs(vd["reason"]),
    )


_MAX_EVENT_BYTES = 256 * 2**20


def _run_numba(p, batch_shape, nb, n_steps, N, h, T, d, code, cname, ekind, side, q, quantizer, a_f,
               operator, has_brake, friction, keep_series, record_every, n_rec, events, max_events,
               theta_limit, omega_limit, inv, Mu, Phi_u, W_u, Phis_u, Msu, lti, Jt, a_m, wall_measures=False):
    """Run the JIT kernel (:mod:`stabkit.simulation.kernel_numba`) on the prepared arrays."""
    from . import kernel_numba as KN

    f64 = np.float64
    # the state components that are not identically zero in this run (exact restriction)
    lagged = bool(np.any(a_m > 0))
    has_op = not isinstance(operator, NoOperator)
    act = [L.I_TH, L.I_OM, L.I_TM]
    if lagged:
        act.append(L.I_TC)
    if has_op:
        act += [L.I_F, L.I_F1]
    if friction:
        act.append(L.I_FR)
    act = np.array(act, dtype=np.int64)
    na = act.size

    def pos(idx):
        w = np.nonzero(act == idx)[0]
        return int(w[0]) if w.size else -1

    def red(A):  # (..., NZ, NZ) -> (..., na, na)
        return np.ascontiguousarray(A[..., act[:, None], act[None, :]], dtype=f64)

    M_r, Ms_r = red(Mu), red(Msu)
    # th, om, tau_m rows of Phi and the tau_m row of the stuck propagator (full layout)
    PH = np.ascontiguousarray(np.concatenate([Phi_u[:, :3, :], Phis_u[:, 2:3, :]], axis=1), dtype=f64)
    QW = KN.pack_quadratic(W_u)
    # whole-sample propagation (sub-steps only where friction needs them): only while Van Loan's
    # weights over a full T stay accurate, the same bound as for the sub-steps (|eig| T <= 1)
    fast = (not has_op) and N > 1 and L.spectral_step(Mu, T) <= 1.0
    nu = Phi_u.shape[0]
    if fast:
        PhiT_u, WT_u = L.propagators(Mu, T)
        PHT = np.ascontiguousarray(PhiT_u[:, :3, :], dtype=f64)
        QWT = KN.pack_quadratic(WT_u)
        Rth = np.empty((nu, N, L.NZ))
        Rom = np.empty((nu, N, L.NZ))
        Pk = np.broadcast_to(np.eye(L.NZ), Phi_u.shape).copy()
        for j in range(N):
            Pk = Phi_u @ Pk
            Rth[:, j] = Pk[:, L.I_TH, :]
            Rom[:, j] = Pk[:, L.I_OM, :]
    else:
        PHT = np.zeros((0, 3, L.NZ))
        QWT = np.zeros((0, 3, len(KN._PAIRS)))
        Rth = Rom = np.zeros((0, N, L.NZ))

    if lti is not None:
        num_a = np.ascontiguousarray(lti[0], dtype=f64)
        den_a = np.ascontiguousarray(lti[1], dtype=f64)
        m = den_a.shape[1]
    else:
        num_a = den_a = np.zeros((nb, 1))
        m = 0

    # operator feed-forward on the whole sub-step grid (evaluated once, vectorised)
    tk = np.arange(n_steps + 1) * T
    if isinstance(operator, ImpedanceOperator):
        opkind = KN.OP_IMP
        opA, opS = _operator_grid(lambda t: operator.trajectory(t)[0], n_steps, N, T, h)
    elif isinstance(operator, TorqueOperator):
        opkind = KN.OP_TORQUE
        if operator.hold == "zoh":
            v0 = np.asarray(operator(tk), dtype=f64)
            opA = np.ascontiguousarray(np.repeat(v0[:, None], N + 1, axis=1))
            opS = np.zeros((n_steps + 1, N))
        else:
            opA, opS = _operator_grid(operator, n_steps, N, T, h)
    else:
        opkind = KN.OP_NONE
        opA = np.zeros((1, 1))
        opS = np.zeros((1, 1))

    p2 = dict(p, Jt=Jt, a_m=a_m)
    prm = np.ascontiguousarray(np.stack([np.asarray(p2[k], dtype=f64) for k in KN.PARAM_ORDER]))
    qmode = 0 if q == 0.0 else (1 if quantizer == "round" else 2)
    cfg = np.zeros(KN.N_CFG, dtype=np.int64)
    cfg[KN.C_CODE] = code
    cfg[KN.C_EKIND] = ekind
    cfg[KN.C_SIDE] = side
    cfg[KN.C_NSTEPS] = n_steps
    cfg[KN.C_N] = N
    cfg[KN.C_DELAY] = d
    cfg[KN.C_QMODE] = qmode
    cfg[KN.C_OPKIND] = opkind
    cfg[KN.C_KEEP] = int(bool(keep_series))
    cfg[KN.C_RECEVERY] = record_every
    cfg[KN.C_EVENTS] = int(bool(events)) if max_events > 0 else 0
    cfg[KN.C_MAXEV] = max_events
    cfg[KN.C_TAIL] = int(0.75 * n_steps)
    cfg[KN.C_FAST] = int(fast)
    cfg[KN.C_NA] = na
    cfg[KN.C_ITC], cfg[KN.C_IF], cfg[KN.C_IF1], cfg[KN.C_IFR] = pos(L.I_TC), pos(L.I_F), pos(L.I_F1), pos(L.I_FR)
    cfg[KN.C_BRAKE] = int(has_brake)
    cfg[KN.C_NLTI] = m
    fcfg = np.array([T, h, q, a_f, theta_limit, omega_limit], dtype=f64)
    gls = np.ascontiguousarray(0.5 * (L._GL_X + 1.0))
    glw2 = np.ascontiguousarray(0.5 * L._GL_W)
    inv64 = np.ascontiguousarray(inv, dtype=np.int64)

    # members in chunks so that the event buffers stay bounded
    per = 9 * max_events if cfg[KN.C_EVENTS] else 0
    chunk = nb if per == 0 else max(1, min(nb, _MAX_EVENT_BYTES // per))
    wallC = _wall_coefficients(p, code, ekind, operator, has_brake, friction, lagged, N, lti, m, inv,
                               Phi_u, QW, Jt, theta_limit, omega_limit)
    uni = ekind == _ENV_UNI
    MC = None
    if wall_measures:
        if wallC is None:
            raise InputError("wall_measures", "in-kernel measurements need the dedicated wall kernel: MotorOnly, "
                             "no operator, no brake, no Coulomb friction, no current lag, one sub-step "
                             "(this run is not of that shape); pass wall_measures=False and keep_series=True and "
                             "measure the series")
        MC = _measure_coefficients(p, Jt, T)
    outs = []
    for s0 in range(0, nb, chunk):
        sl = slice(s0, min(nb, s0 + chunk))
        whole = sl.start == 0 and sl.stop == nb
        if wallC is not None:  # dedicated kernel of the linear-wall shape (same results)
            from . import kernel_wall as KW

            outs.append(KW.run_wall(wallC if whole else wallC[sl], n_steps, d, qmode, record_every,
                                    max_events if cfg[KN.C_EVENTS] else 0, keep_series, T, q, a_f,
                                    theta_limit, omega_limit, m, n_rec, uni, side,
                                    None if MC is None else (MC if whole else MC[sl])))
            continue
        outs.append(KN.run_kernel(
            cfg, fcfg, prm if whole else np.ascontiguousarray(prm[:, sl]),
            inv64 if whole else np.ascontiguousarray(inv64[sl]), PH, QW, PHT, QWT, Rth, Rom, M_r, Ms_r,
            act, num_a if (whole or lti is None) else np.ascontiguousarray(num_a[sl]),
            den_a if (whole or lti is None) else np.ascontiguousarray(den_a[sl]),
            opA, opS, gls, glw2, n_rec))
    wm = None
    if MC is not None:
        wm = outs[0][6] if len(outs) == 1 else np.concatenate([o[6] for o in outs], axis=1)
    if len(outs) == 1:
        summ, fled, rec, ev_t, ev_c, ev_n = outs[0][:6]
    else:
        summ = np.concatenate([o[0] for o in outs], axis=1)
        fled = np.concatenate([o[1] for o in outs], axis=1)
        rec = np.concatenate([o[2] for o in outs], axis=1)
        ev_t = np.concatenate([o[3] for o in outs], axis=0)
        ev_c = np.concatenate([o[4] for o in outs], axis=0)
        ev_n = np.concatenate([o[5] for o in outs], axis=0)
    ev_lists = None
    if events:
        names = KN.EVENT_NAMES
        if cfg[KN.C_EVENTS]:
            ev_lists = [[(float(t), names[c]) for t, c in zip(ev_t[i, :n].tolist(), ev_c[i, :n].tolist())]
                        for i, n in enumerate(ev_n.tolist())]
        else:
            ev_lists = [[] for _ in range(nb)]
    led = {k: fled[j] for j, k in enumerate(LEDGER)}
    t_rec = series = ledger = None
    if keep_series:
        t_rec = np.arange(n_rec) * record_every * T
        series = {k: rec[j] for j, k in enumerate(SERIES)}
        ledger = {k: rec[len(SERIES) + j] for j, k in enumerate(LEDGER)}
    S = KN
    res = _result(batch_shape, T, n_steps, N, cname, t_rec, series, ledger, summ[S.S_ALIVE] > 0.5,
                  summ[S.S_DIVAT].copy(), summ[S.S_MINW], summ[S.S_MINEM], summ[S.S_MINE], summ[S.S_MAXPEN],
                  summ[S.S_TLO], summ[S.S_THI], summ[S.S_LEDERR], led, summ[S.S_KE0], ev_lists, p,
                  summ[S.S_WHY], summ[S.S_XPRE], summ[S.S_WMT], summ[S.S_WOT], q, theta_limit, omega_limit)
    if wm is not None:
        from . import kernel_wall as KW

        shape = tuple(batch_shape)
        rows = {"H0": KW.M_H0, "energy_rise": KW.M_RISE, "sum_xx": KW.M_XX, "sum_xw": KW.M_XW,
                "sum_ww": KW.M_WW, "sum_xt": KW.M_XT, "sum_wt": KW.M_WT}
        out = {}
        for name, r in rows.items():
            v = wm[r].copy()
            if name == "energy_rise":
                v = np.where(wm[KW.M_FIN] > 0.5, v, np.inf)
            out[name] = v.reshape(shape) if shape else v.reshape(())[()]
        out["record_every"] = int(record_every)
        out["n_instants"] = int(n_rec)
        res = dataclasses.replace(res, wall_measures=out)
    return res


def _operator_grid(fn, n_steps, N, T, h):
    """The operator's input on the sub-step grid ``kT + i h`` and its slopes, in blocks of rows.

    Evaluating the whole grid at once made the trajectory's temporaries
    (about ten arrays of the grid's size) the largest allocation of a run.
    """
    opA = np.empty((n_steps + 1, N + 1))
    sub = np.arange(N + 1) * h
    for r0 in range(0, n_steps + 1, _OP_ROWS):
        rows = np.arange(r0, min(n_steps + 1, r0 + _OP_ROWS)) * T
        tg = rows[:, None] + sub[None, :]
        opA[r0:r0 + rows.size] = np.asarray(fn(tg.ravel()), dtype=np.float64).reshape(tg.shape)
    opS = np.diff(opA, axis=1)
    opS /= h
    return opA, opS


def _measure_coefficients(p, Jt, T):
    """Per-member coefficients (columns ``MC_*`` of :mod:`stabkit.simulation.kernel_wall`) of ``wall_measures``.

    The saturated spring potential ``U(x) = int_0^x sat(K s) ds`` (K x^2/2 up
    to ``x_s = tau_max / K``, ``tau_max |x| - tau_max x_s / 2`` beyond) and the
    storage-function weights, computed exactly as
    :func:`stabkit.sweep.scenario.measure_released` computes them.
    """
    from . import kernel_wall as KW

    nb = Jt.shape[0]
    MC = np.empty((nb, KW.N_MC))
    K = np.maximum(p["K"], 0.0)
    tmax = np.where(p["tau_max"] > 0, p["tau_max"], np.inf)
    sat = np.isfinite(tmax) & (K > 0)
    tau = np.where(sat, tmax, 0.0)
    xs = np.where(sat, tau / np.where(K > 0, K, 1.0), np.inf)
    MC[:, KW.MC_THW] = p["theta_w"]
    MC[:, KW.MC_HJT] = 0.5 * Jt
    MC[:, KW.MC_HK] = 0.5 * K
    MC[:, KW.MC_TAU] = tau
    MC[:, KW.MC_XS] = xs
    MC[:, KW.MC_LOFF] = 0.5 * tau * np.where(sat, xs, 0.0)
    MC[:, KW.MC_CB] = 0.5 * np.abs(p["B"]) * T
    return MC


#: dispatch switch of the dedicated linear-wall kernel (tests turn it off to compare with the general kernel)
_WALL_FASTPATH = True


def _wall_coefficients(p, code, ekind, operator, has_brake, friction, lagged, N, lti, m, inv, Phi_u, QW, Jt,
                       theta_limit, omega_limit):
    """Per-member coefficients of :mod:`stabkit.simulation.kernel_wall` if the run has its shape, else None.

    The shape: MotorOnly, LTI environment of order <= 2 (e.g. the spring-damper
    wall) or unilateral wall, no operator, no brake, no Coulomb friction, no current lag, one
    sub-step per sample (and divergence limits <= 1e100, so that the ledger
    terms that are zero in this shape stay exactly zero and the kinetic energy
    of a non-diverged state is finite).
    """
    from .kernel_numba import HAVE_NUMBA

    if not (_WALL_FASTPATH and HAVE_NUMBA):
        return None
    if code != CONTROLLER_CODES["motor_only"]:
        return None
    if ekind == _ENV_LTI:
        if lti is None or not 1 <= m <= 2 or lti[0].shape != lti[1].shape:
            return None
    elif ekind != _ENV_UNI:
        return None
    if not isinstance(operator, NoOperator) or has_brake or friction or lagged or N != 1:
        return None
    if not (theta_limit <= 1e100 and omega_limit <= 1e100 and 0.5 * np.max(Jt) * omega_limit ** 2 < 1e300):
        return None
    if np.any(p["k_h"] != 0) or np.any(p["b_h"] != 0) or np.any(p["m_h"] != 0):
        return None
    from . import kernel_wall as KW

    nb = inv.shape[0]
    C = np.empty((nb, KW.N_COEF))
    Ph = Phi_u[inv]
    Qa = QW[inv, 0, :6]
    Qb = QW[inv, 1, :6]
    C[:, KW.W_P00:KW.W_P02 + 1] = Ph[:, 0, :3]
    C[:, KW.W_P10:KW.W_P12 + 1] = Ph[:, 1, :3]
    C[:, KW.W_A0:KW.W_A5 + 1] = Qa
    C[:, KW.W_B0:KW.W_B5 + 1] = Qb
    if ekind == _ENV_UNI:
        C[:, KW.W_N0] = p["K"]
        C[:, KW.W_N1] = p["B"]
        C[:, KW.W_D0] = 1.0
        C[:, KW.W_D1] = 0.0
    else:
        num, den = lti
        C[:, KW.W_N0] = num[:, 0]
        C[:, KW.W_D0] = den[:, 0]
        C[:, KW.W_N1] = num[:, 1] if m == 2 else 0.0
        C[:, KW.W_D1] = den[:, 1] if m == 2 else 0.0
    C[:, KW.W_THW] = p["theta_w"]
    C[:, KW.W_TMAX] = p["tau_max"]
    C[:, KW.W_BV] = p["b"]
    C[:, KW.W_VISC] = p["viscous"]
    C[:, KW.W_HJT] = 0.5 * Jt
    C[:, KW.W_TH0] = p["theta0"]
    C[:, KW.W_OM0] = p["omega0"]
    return C


def scipy_expm(A):
    import scipy.linalg

    return scipy.linalg.expm(A)


def _substep(z, Phi, W, Phis, M, Ms, kh, Ff, h):
    """One sub-step for all members: sliding (exact), sticking, or crossing.

    Returns the new state, the ledger quadratic integrals (n, 3) and the
    total |dtheta| travelled while sliding (for the friction work).
    """
    om = z[:, L.I_OM]
    fr = Ff > 0
    at_rest = fr & (om == 0)
    tnet = z[:, L.I_TM] + z[:, L.I_F] - kh * z[:, L.I_TH]
    stuck = at_rest & (np.abs(tnet) <= Ff)
    s = np.where(at_rest, np.sign(tnet), np.sign(om))
    s = np.where(stuck | ~fr, 0.0, s)
    z = z.copy()
    z[:, L.I_FR] = -s * Ff
    zn = np.einsum("nij,nj->ni", Phi, z)
    qi = np.einsum("nkij,ni,nj->nk", W, z, z)
    if stuck.any():
        zn[stuck] = np.einsum("nij,nj->ni", Phis[stuck], z[stuck])
        zn[stuck, L.I_TH] = z[stuck, L.I_TH]
        zn[stuck, L.I_OM] = 0.0
        qi[stuck] = 0.0
    absd = np.abs(zn[:, L.I_TH] - z[:, L.I_TH])
    cross = fr & ~stuck & (s * zn[:, L.I_OM] < 0)
    if cross.any():
        idx = np.nonzero(cross)[0]
        zc, qc, ac = _resolve_crossings(z[idx], M[idx], Ms[idx], kh[idx], Ff[idx], s[idx], h)
        zn[idx] = zc
        qi[idx] = qc
        absd[idx] = ac
    return zn, qi, absd


def _resolve_crossings(z, M, Ms, kh, Ff, s, h):
    """Members whose velocity crosses zero inside the sub-step (Karnopp stick-slip)."""
    n = z.shape[0]
    q = np.zeros((n, 3))
    absd = np.zeros(n)
    rem = np.full(n, h)
    zc = z.copy()
    sign = s.copy()
    active = np.ones(n, dtype=bool)  # still sliding with a pending crossing
    for _ in range(4):
        ia = np.nonzero(active)[0]
        if ia.size == 0:
            break
        v = L.taylor_coeffs(M[ia], zc[ia])
        # does it cross within rem?
        zend = L.taylor_eval(v, rem[ia])
        crosses = sign[ia] * zend[:, L.I_OM] <= 0
        # members that do not cross (after a restart) finish sliding
        nc = ia[~crosses]
        if nc.size:
            vv = v[~crosses]
            q[nc] += L.taylor_integrals(vv, rem[nc])
            absd[nc] += np.abs(zend[~crosses, L.I_TH] - zc[nc, L.I_TH])
            zc[nc] = zend[~crosses]
            active[nc] = False
            rem[nc] = 0.0
        ic = ia[crosses]
        if ic.size == 0:
            break
        vc = v[crosses]
        tstar = L.taylor_omega_root(vc, rem[ic], sign[ic])
        zt = L.taylor_eval(vc, tstar)
        q[ic] += L.taylor_integrals(vc, tstar)
        absd[ic] += np.abs(zt[:, L.I_TH] - zc[ic, L.I_TH])
        zt[:, L.I_OM] = 0.0
        rem[ic] = rem[ic] - tstar
        zc[ic] = zt
        # at rest: stick or slide the other way (Karnopp)
        tnet = zt[:, L.I_TM] + zt[:, L.I_F] - kh[ic] * zt[:, L.I_TH]
        st = np.abs(tnet) <= Ff[ic]
        isk = ic[st]
        if isk.size:
            _stick(zc, isk, Ms, rem)
            active[isk] = False
        isl = ic[~st]
        sign[isl] = np.sign(tnet[~st])
        zc[isl, L.I_FR] = -sign[isl] * Ff[isl]
    left = np.nonzero(active & (rem > 0))[0]
    if left.size:  # more than 4 reversals in one sub-step: hold (documented limit)
        zc[left, L.I_OM] = 0.0
        _stick(zc, left, Ms, rem)
    return zc, q, absd


def _stick(zc, idx, Ms, rem):
    """Shaft held for the remaining time: only current loop and feed-forward evolve."""
    v = L.taylor_coeffs(Ms[idx], zc[idx])
    ze = L.taylor_eval(v, rem[idx])
    ze[:, L.I_TH] = zc[idx, L.I_TH]
    ze[:, L.I_OM] = 0.0
    zc[idx] = ze
    rem[idx] = 0.0
