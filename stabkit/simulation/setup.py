"""The frozen description of one simulator run: validated inputs, parameters, linear model.

:func:`build_setup` checks the models and options of
:func:`stabkit.simulation.simulate`, turns them into per-member parameter
arrays (scalars of the models, then the batch overrides), chooses the
sub-steps, refuses runs beyond the memory and work budgets, and discretises
the linear part of the device (exact ZOH propagators and Van Loan ledger
weights of :mod:`stabkit.simulation.linear`, one per distinct parameter set).
The engines (:mod:`stabkit.simulation.engine_numpy`, the reference, and
:mod:`stabkit.simulation.engine_numba`) each take the resulting
:class:`SimSetup` and nothing else.
"""
from __future__ import annotations

import contextvars
import dataclasses
import math
from typing import Any, Mapping

import numpy as np
import scipy.linalg

from .._checks import positive, positive_int
from ..errors import InputError, SimulationError
from ..models.actuators import Brake, Device, Encoder, Motor
from ..models.codes import ControllerCode, EnvKind, ObserverKind
from ..models.controllers import CONTROLLER_CODES, OBSERVERS, MotorOnly
from ..models.environment import (ActiveSpring, FunctionEnvironment, LTIEnvironment,
                                  SpringDamperWall, UnilateralWall)
from ..models.operator import ImpedanceOperator, NoOperator, TorqueOperator, check_resolvable
from . import linear as L
from .result import LEDGER, SERIES

__all__ = ["SimSetup", "build_setup", "estimate_memory", "scenario_parameters", "BATCH_PARAMS", "MAX_SUBSTEPS", "WORK_BUDGET"]

#: most sub-steps per sample (stiff or nearly massless devices beyond it are refused, not run for hours)
MAX_SUBSTEPS = 10_000

#: finest sub-step grid chosen for a fractional delay alone: t_f / T = p / q is integrated exactly when some
#: N in [substeps, max(substeps, FRACTION_SUBSTEPS)] is a multiple of q, else rounded to that grid's nearest step
FRACTION_SUBSTEPS = 64

#: batchable parameters: name -> (constraint, description)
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



@dataclasses.dataclass(frozen=True)
class SimSetup:
    """Everything an engine needs for one run, validated; per-member arrays are flat ``(nb,)``.

    Attributes
    ----------
    batch_shape, nb : tuple, int
        Shape of the batch and its number of members.
    p : dict of ndarray
        Per-member parameters (keys of :data:`BATCH_PARAMS`, defaults filled in).
    T, h, n_steps, substeps, delay : float, float, int, int, int
        Sampling period, sub-step, samples, sub-steps per sample, samples of delay.
    frac_step, fractional_delay, substeps_base : int, float, int
        The fractional delay on the sub-step grid (:func:`_fractional_grid`):
        the command of a sample reaches the actuators after ``frac_step``
        sub-steps, i.e. ``fractional_delay = frac_step * h`` [s] (0: at kT);
        ``substeps_base`` is the number of sub-steps the run needs without it.
    controller, code : str, ControllerCode
        Controller name and code.
    observer : ObserverKind
        The form of the sec. 4.1 observer (the controller's ``observer``;
        ``PAPER`` for controllers without one).
    ekind, side, environment : EnvKind, int, object
        Environment form, side of a one-sided environment, the model itself.
    lti : (num, den) or None
        Per-member ``(nb, m)`` coefficients of an LTI environment (z^-1 powers).
    operator : NoOperator | ImpedanceOperator | TorqueOperator
    has_brake, friction : bool
        A brake model is present; any friction (brake or Coulomb) needs sub-steps.
    q, quantizer, a_f : float, str, float
        Encoder step (0: ideal), rounding, velocity-filter pole exp(-2 pi f T) (0: none).
    keep_series, record_every, n_rec, events, max_events : recording options
    theta_limit, omega_limit : float
        Divergence limits.
    wall_measures : bool
        In-kernel measurements of the dedicated wall kernel.
    Jt, a_m : ndarray
        Total inertia J + m_h and current-loop rate 1/lag (0: ideal) per member.
    M, Ms : ndarray (nb, NZ, NZ)
        System matrices, sliding and stuck (:func:`stabkit.simulation.linear.system_matrices`).
    inv, Mu, Msu, Phi_u, W_u, Phis_u : ndarray
        Member -> distinct parameter set, and per distinct set: M, M_stuck,
        expm(M h), Van Loan weights over h, expm(M_stuck h).
    engine : {"numpy", "numba"}
    memory : int
        Estimated peak bytes (:func:`estimate_memory`).
    wall_fastpath : bool
        The dedicated wall kernel may be used (a switch for tests and benchmarks).
    max_event_bytes : int
        Bound of the numba engine's event buffers per chunk of members.
    """

    batch_shape: tuple
    nb: int
    p: dict
    T: float
    h: float
    n_steps: int
    substeps: int
    delay: int
    controller: str
    code: ControllerCode
    ekind: EnvKind
    side: int
    environment: Any
    lti: Any
    operator: Any
    has_brake: bool
    friction: bool
    q: float
    quantizer: str
    a_f: float
    keep_series: bool
    record_every: int
    n_rec: int
    events: bool
    max_events: int
    theta_limit: float
    omega_limit: float
    wall_measures: bool
    Jt: np.ndarray
    a_m: np.ndarray
    M: np.ndarray
    Ms: np.ndarray
    inv: np.ndarray
    Mu: np.ndarray
    Msu: np.ndarray
    Phi_u: np.ndarray
    W_u: np.ndarray
    Phis_u: np.ndarray
    engine: str
    memory: int
    wall_fastpath: bool = True
    max_event_bytes: int = 256 * 2**20
    frac_step: int = 0
    fractional_delay: float = 0.0
    substeps_base: int = 1
    observer: ObserverKind = ObserverKind.PAPER


def _check_models(device, motor, brake, encoder, operator, controller):
    """Types of the models; defaults for operator and controller. Returns (operator, controller, code)."""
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
    return operator, controller, CONTROLLER_CODES[cname]


def _check_options(quantizer, engine, duration, record_every, theta_limit, omega_limit, wall_measures):
    """Options of a run. Returns (duration, record_every, theta_limit, omega_limit, wall_measures)."""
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
    if not isinstance(wall_measures, (bool, np.bool_)):
        raise InputError("wall_measures", f"expected True or False, got {wall_measures!r}")
    return duration, record_every, float(theta_limit), float(omega_limit), bool(wall_measures)


def _model_parameters(device, motor, brake, operator, controller):
    """The scalar parameters of the models (keys of BATCH_PARAMS; None: default from the hardware)."""
    m_h = b_h = k_h = 0.0
    if isinstance(operator, ImpedanceOperator):
        theta0, omega0 = operator.initial_state()
        m_h, b_h, k_h = operator.m_h, operator.b_h, operator.k_h
    else:
        theta0, omega0 = operator.theta0, operator.omega0
    return dict(J=device.J, b=device.b, coulomb=device.coulomb,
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


def _environment_kind(env, prm):
    """(EnvKind, side) of the environment; its parameters go into ``prm``."""
    if env is None:
        return EnvKind.NONE, 1
    if isinstance(env, (SpringDamperWall, LTIEnvironment)):
        prm["theta_w"] = env.theta_w
        if isinstance(env, SpringDamperWall):
            prm["K"], prm["B"] = env.K, env.B
        return EnvKind.LTI, 1
    if isinstance(env, UnilateralWall):
        prm.update(K=env.K, B=env.B, theta_w=env.theta_w)
        return EnvKind.UNILATERAL, env.side
    if isinstance(env, ActiveSpring):
        prm.update(k1=env.k1, k2=env.k2, theta_w=env.theta_w)
        return EnvKind.ACTIVE, env.side
    if isinstance(env, FunctionEnvironment):
        return EnvKind.FUNCTION, 1
    raise InputError("environment", f"unsupported environment {type(env).__name__}")


def scenario_parameters(device, motor, brake, operator, environment, controller) -> dict:
    """The batchable parameters (keys of :data:`BATCH_PARAMS`) a run of these models starts from.

    What ``batch`` overrides member by member; a sweep compares two
    scenarios' parameters to decide whether a changed spec field is one
    batch parameter (:mod:`stabkit.sweep.plan`). ``None`` values take their
    default from the hardware when the run is set up.

    Parameters
    ----------
    device, motor, brake, operator, environment, controller
        As :func:`stabkit.simulation.simulate` takes them (``operator`` not None).

    Returns
    -------
    dict
        name -> float or None.
    """
    prm = _model_parameters(device, motor, brake, operator, controller)
    _environment_kind(environment, prm)
    return prm


def _batch_parameters(prm, batch, env, operator, device):
    """Batch overrides and defaults, broadcast to one shape. Returns (flat parameters, batch shape, nb)."""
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
        # The stiffest passive spring with the device's delay (Colgate & Schenkel 1997; k_lim = 2b/T of
        # paper sec. 4.2 for d = 0); imported here: the analysis is needed only for this default
        from ..analysis.limits import default_k_lim

        prm["k_lim"] = default_k_lim(np.asarray(prm["b"], float), device.T, device.delay, device.fractional_delay)
    try:
        arrs = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in prm.values()])
    except ValueError:
        raise InputError("batch", "parameter arrays do not broadcast to one batch shape: "
                         + ", ".join(f"{k}{np.shape(v)}" for k, v in over.items())) from None
    batch_shape = arrs[0].shape
    nb = int(np.prod(batch_shape)) if batch_shape else 1
    p = {k: np.ascontiguousarray(a).reshape(nb).astype(float) for k, a in zip(prm, arrs)}
    return p, batch_shape, nb


def _substeps(M, T, friction, substeps):
    """Sub-steps per sample: default 1 without friction, else 8; raised so that |eig(M)| h stays small."""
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
    return N


def _fractional_grid(tf, T, N0):
    """Sub-steps and switch index of a fractional delay t_f: ``(N, m, extra whole samples)``.

    The command of sample n reaches the actuators at nT + dT + t_f, so within
    a sample the previous command holds for t_f and the new one for the rest.
    The linear part is integrated exactly on the sub-step grid h = T / N, so
    the switch is put on it: the smallest N >= N0 (up to
    ``max(N0, FRACTION_SUBSTEPS)``) with t_f / T N an integer to 1e-6 (t_f / T = p / q,
    N a multiple of q) makes it exact; otherwise N = max(N0, FRACTION_SUBSTEPS)
    and t_f is rounded to the nearest sub-step, m = round(t_f / h) (the
    engines then integrate ``m h``, which ``SimResult.fractional_delay``
    reports). A t_f rounded up to a whole sample is one more sample of delay.
    """
    if tf == 0.0:
        return N0, 0, 0
    r = tf / T
    top = max(N0, FRACTION_SUBSTEPS)
    N = top
    for n in range(N0, top + 1):
        x = r * n
        # within 1e-6 of a sub-step: a spec's 1e-4 s at T = 3.333333e-4 s is 0.3 T for the grid
        if abs(x - round(x)) <= 1e-6 * max(1.0, x):
            N = n
            break
    m = int(round(r * N))
    if m >= N:
        return N, 0, 1
    return N, m, 0


def _charge(nb, n_steps, n_rec, N, T, duration, keep_series, n_ev, op_grid, max_memory, substeps_given):
    """Refuse a run beyond the memory allowed or the caller's work budget; charge the budget. Returns bytes."""
    need = estimate_memory(nb, n_rec, keep_series, n_steps=n_steps, substeps=N, operator_grid=op_grid,
                           max_events=n_ev)
    if need > max_memory:
        op_bytes = need - estimate_memory(nb, n_rec, keep_series, max_events=n_ev)
        raise _memory_refusal(need, max_memory, nb=nb, n_steps=n_steps, n_rec=n_rec, N=N, T=T, duration=duration,
                              keep_series=keep_series, op_bytes=op_bytes, substeps_given=substeps_given)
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
    return need


def _use_numba(engine, ekind):
    if engine == "numpy":
        return False
    from ._jit import HAVE_NUMBA

    if engine == "numba":
        if not HAVE_NUMBA:
            raise InputError("engine", "engine='numba' needs the numba package (pip install numba)")
        if ekind == EnvKind.FUNCTION:
            raise InputError("engine", "a FunctionEnvironment (Python callable) runs only in engine='numpy'")
        return True
    return HAVE_NUMBA and ekind != EnvKind.FUNCTION


def _lti_coefficients(env, p, T, nb):
    """Per-member (num, den) of an LTI environment, z^-1 powers, both (nb, m)."""
    if isinstance(env, SpringDamperWall):
        num = np.stack([p["K"] + p["B"] / T, -p["B"] / T], axis=1)
        den = np.tile([1.0, 0.0], (nb, 1))
    else:
        den = np.tile(env.den, (nb, 1))
        num = np.zeros_like(den)
        num[:, den.shape[1] - env.num.size:] = env.num
    return num, den


def build_setup(device, motor, brake, encoder, operator, environment, controller, duration, *,
                batch: Mapping[str, Any] | None, substeps, velocity_filter_hz, quantizer, keep_series,
                record_every, events, max_events, max_memory, theta_limit, omega_limit, engine,
                wall_measures, wall_fastpath=True, max_event_bytes=256 * 2**20) -> SimSetup:
    """Validate the arguments of :func:`stabkit.simulation.simulate` and assemble its :class:`SimSetup`.

    Parameters
    ----------
    device, motor, brake, encoder, operator, environment, controller, duration, batch, substeps,
    velocity_filter_hz, quantizer, keep_series, record_every, events, max_events, max_memory,
    theta_limit, omega_limit, engine, wall_measures
        As :func:`stabkit.simulation.simulate`.
    wall_fastpath, max_event_bytes
        See :class:`SimSetup`.

    Returns
    -------
    SimSetup

    Raises
    ------
    InputError, SimulationError
        Invalid models or options; a run beyond ``max_memory`` or the work budget.
    """
    operator, controller, code = _check_models(device, motor, brake, encoder, operator, controller)
    duration, record_every, theta_limit, omega_limit, wall_measures = _check_options(
        quantizer, engine, duration, record_every, theta_limit, omega_limit, wall_measures)
    T = device.T
    n_steps = int(round(duration / T))
    if n_steps < 1:
        raise InputError("duration", f"must be at least one sample (T = {T:g} s), got {duration:g}")
    prm = _model_parameters(device, motor, brake, operator, controller)
    ekind, side = _environment_kind(environment, prm)
    p, batch_shape, nb = _batch_parameters(prm, batch, environment, operator, device)
    n_rec = n_steps // record_every + 1
    Jt = p["J"] + p["m_h"]
    bt = p["b"] + p["b_h"] + p["viscous"]
    lag = p["current_lag"]
    a_m = np.where(lag > 0, 1.0 / np.where(lag > 0, lag, 1.0), 0.0)
    M, Ms = L.system_matrices(Jt, bt, p["k_h"], a_m)
    friction = brake is not None or bool(np.any(p["coulomb"] > 0))
    N0 = _substeps(M, T, friction, substeps)
    N, frac_step, extra = _fractional_grid(device.fractional_delay, T, N0)
    use_numba = _use_numba(engine, ekind)  # every array of the run counted before the first large one
    need = _charge(nb, n_steps, n_rec, N, T, duration, keep_series, max_events if events else 0,
                   use_numba and isinstance(operator, (ImpedanceOperator, TorqueOperator)), max_memory,
                   substeps is not None)
    h = T / N
    check_resolvable(operator, T, N, theta_limit, omega_limit)
    _check_initial_state(p, Jt, isinstance(operator, ImpedanceOperator))
    # unique parameter sets share propagators
    uniq, inv = np.unique(np.stack([Jt, bt, p["k_h"], a_m], axis=1), axis=0, return_inverse=True)
    Mu, Msu = L.system_matrices(uniq[:, 0], uniq[:, 1], uniq[:, 2], uniq[:, 3])
    Phi_u, W_u = L.propagators(Mu, h)
    a_f = math.exp(-2 * math.pi * velocity_filter_hz * T) if velocity_filter_hz else 0.0
    if velocity_filter_hz is not None:
        positive("velocity_filter_hz", velocity_filter_hz)
    if wall_measures and not (use_numba and isinstance(environment, SpringDamperWall)):
        raise InputError("wall_measures", "in-kernel measurements need the dedicated wall kernel (numba engine, "
                         "SpringDamperWall environment); pass wall_measures=False and keep_series=True and measure "
                         "the series instead")
    return SimSetup(
        batch_shape=batch_shape, nb=nb, p=p, T=T, h=h, n_steps=n_steps, substeps=N, delay=device.delay + extra,
        controller=controller.name, code=code, ekind=ekind, side=side, environment=environment,
        lti=_lti_coefficients(environment, p, T, nb) if ekind == EnvKind.LTI else None, operator=operator,
        has_brake=brake is not None, friction=friction, q=encoder.resolution if encoder is not None else 0.0,
        quantizer=quantizer, a_f=a_f, keep_series=keep_series, record_every=record_every, n_rec=n_rec,
        events=events, max_events=max_events, theta_limit=theta_limit, omega_limit=omega_limit,
        wall_measures=wall_measures, Jt=Jt, a_m=a_m, M=M, Ms=Ms, inv=inv.reshape(-1), Mu=Mu, Msu=Msu,
        Phi_u=Phi_u, W_u=W_u, Phis_u=scipy.linalg.expm(Msu * h), engine="numba" if use_numba else "numpy",
        memory=need, wall_fastpath=wall_fastpath, max_event_bytes=max_event_bytes, frac_step=frac_step,
        fractional_delay=frac_step * h, substeps_base=N0,
        observer=OBSERVERS[getattr(controller, "observer", "paper")])
