"""Scenario protocol of the sweep engine and the built-in ``virtual-wall`` scenario.

A sweep needs, for a scenario name, everything :func:`stabkit.simulation.simulate`
takes plus three things only the scenario knows: which parameters may be
swept, what the analysis predicts for a set of points, and how a simulated
run is judged stable / passive. That is :class:`ScenarioSetup`; a *scenario
builder* is any callable ``build(spec, name) -> ScenarioSetup`` and
:data:`SCENARIOS` maps names to builders (``stabkit.validation.scenarios``
may register more).

Measured "bounded", "at_rest" and "passive" of the released device (``virtual-wall``)
--------------------------------------------------------------------------------------
The isolated device is released from ``theta0`` into the wall; no operator
touches it, so the operator-work criterion of :class:`~stabkit.simulation.SimResult`
(``passive``) is vacuous. What a free response can show:

*bounded* -- no growth: the run did not blow up (``theta_limit``, non-finite
state) and did not run away (its envelope over the last quarter did not
grow beyond 1.2 times the first three quarters' under the motor's push:
:class:`~stabkit.simulation.SimResult` ``stable``). A saturated motor turns
a linear instability into a limit cycle, which is bounded.

*at_rest* -- bounded **and** the device came to rest up to quantization
chatter: the peak-to-peak of theta over the last quarter of the run is at
most ``3 q + 0.02 |theta0 - theta_w|`` (q the encoder step,
:func:`stabkit.sweep.rest.chatter_threshold`; a one-count bounce across the
quantizer's dead band is at rest, a sustained quantization or saturation
cycle is not, Abbott & Okamura 2005). Points closer to the stability
boundary than the run can resolve (decay time >~ duration/4) read as not at
rest. *stable* is kept for older callers (the report's (K, B) plane,
:mod:`stabkit.validation.study`): it is ``at_rest``, and ``predicted_stable``
beside it is ``predicted_at_rest``, the prediction of what ``stable``
measures; the exact linear boundary is its own column, ``linear_stable``.

The predictions (``predicted_bounded``, ``predicted_at_rest``) are in
:mod:`stabkit.sweep.rest`: what a run of the sweep's duration measures (the
transient time of the amplitude flow against the tail's start), beside the
end state (``predicted_final_bounded``, ``predicted_final_at_rest``) and
``predicted_settle_time``; a point whose run ends before its transient is
flagged ``slow-transient``.

*passive* -- a storage function of the sampled loop never increases. For the
wall ``tau_k = -K x_k - B (x_k - x_{k-1})/T`` (x = theta - theta_w, d = 0,
no quantization) held over one sample, the work of the held torque is
``-K x_k dx = -(K/2)(x_{k+1}^2 - x_k^2) + (K/2) dx^2`` and by Cauchy-Schwarz
``dx^2 <= T int omega^2 dt``, so

    H = J omega^2 / 2 + U(x) + (|B| T / 2) omega^2

(U the potential of the spring, ``K x^2/2``, or of the saturated spring
``int_0^x sat(K s) ds`` -- convex with a K-Lipschitz slope, so the same bound
holds) satisfies ``H(k+1) - H(k) <= (K T/2 + |B| - b) int omega^2 dt``: under
the Colgate-Schenkel condition ``b >= K T/2 + |B|`` (paper eq. 1; Colgate &
Schenkel 1997) it is non-increasing. (The ``|B| T omega^2 / 2`` term is the
continuous-time form of the ``|B| dx_k^2 / (2T)`` term that absorbs the
sign-indefinite cross product ``-(B/T) dx_k dx_{k+1}``.) The measurement:
H, evaluated exactly (true theta and omega) at the recorded instants (every
~1 ms), never rises above its running minimum by more than the energy of one
encoder count, ``U(q)`` (positions within a count are indistinguishable to
the wall), **and** the run is stable in the sense above (a strictly passive
released loop must come to rest).

This alone is a *necessary* condition of passivity checked on one motion: a
free response only contains the loop's own frequencies, so it cannot reveal
energy generation at frequencies it does not excite. With ``B > 0`` the
Colgate-Schenkel worst case is at the Nyquist frequency (``b >= K T/2 + B``)
while a slow free oscillation sees ``b + B >= K T/2``. So the measurement
adds imposed motions (:mod:`stabkit.sweep.probe`): periodic motions from 2
to 32 samples per period, at amplitudes from the release distance, the
motor's saturation knee and the encoder's counts (never below 2 counts),
linear between samples (the worst case of Colgate & Schenkel's proof), and
the work the operator does on the port over whole periods, with the
device's own quantizer, delay and saturation. *passive* = the free response
criterion above **and** no probe motion extracts energy. Still necessary
only (finitely many motions), but it reaches Nyquist: on the unquantized,
unsaturated wall it reproduces paper eq. (1) up to the probe's lowest
frequency (tested); with the encoder it also sees the energy of
quantization (Abbott & Okamura 2005) near the boundary, and with a
saturated motor large motions see a bounded torque.

*displayed_K* -- the stiffness the motion displayed: least-squares fit of the
motor torque at the sample instants to ``-K_d x - B_d omega`` (only K_d is
reported; with a saturated motor it is the equivalent linear stiffness of
that motion, well below the commanded K).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Mapping, Optional

import numpy as np

from ..errors import InputError
from ..models.actuators import Brake, Device, Encoder, Motor
from ..models.controllers import MotorOnly
from ..models.environment import SpringDamperWall
from ..models.operator import NoOperator
from ..simulation.simulate import BATCH_PARAMS
from .probe import friction_probe_passive, probe_wall_work
from .rest import chatter_threshold, predict_rest

__all__ = ["ScenarioSetup", "ScenarioBuilder", "SCENARIOS", "get_scenario", "virtual_wall_scenario",
           "measure_released", "is_released_wall", "fit_sums", "fit_stiffness"]


@dataclasses.dataclass(frozen=True)
class ScenarioSetup:
    """Everything a sweep needs to run and judge one scenario.

    Attributes
    ----------
    name : str
        Scenario name (for messages and output).
    device, motor, brake, encoder, operator, environment, controller
        Passed to :func:`stabkit.simulation.simulate` unchanged.
    duration : float
        Default simulated time [s] (``run_sweep(duration=...)`` overrides it).
    sweepable : dict
        Parameter name -> description. Names must be keys of
        :data:`stabkit.simulation.BATCH_PARAMS` (they are passed as ``batch``).
    predict : callable
        ``predict(points) -> {"predicted_stable": bool array, "predicted_passive": bool array}``,
        ``points`` a dict name -> 1-D array (one entry per grid point). Must
        be picklable only if run on a worker (the engine calls it locally).
    measure : callable, optional
        ``measure(result, points, setup) -> dict`` of 1-D arrays with at least
        ``stable`` and ``passive``, computed on the worker from the chunk's
        :class:`~stabkit.simulation.SimResult` (series, when requested, are
        dropped right after). Default: ``stable = SimResult.stable``,
        ``passive = SimResult.passive`` (meaningful with an operator).
    sim_options : dict
        Extra keyword arguments of ``simulate`` (e.g. ``keep_series``,
        ``record_every``; ``events=False`` is the sweep default).
        ``record_every`` may be given as a callable of ``n_steps``.
    """

    name: str
    device: Device
    motor: Optional[Motor]
    brake: Optional[Brake]
    encoder: Optional[Encoder]
    operator: Any
    environment: Any
    controller: Any
    duration: float
    sweepable: Mapping[str, str]
    predict: Callable[[Mapping[str, np.ndarray]], Mapping[str, np.ndarray]]
    measure: Optional[Callable[..., Mapping[str, np.ndarray]]] = None
    sim_options: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        bad = [n for n in self.sweepable if n not in BATCH_PARAMS]
        if bad:
            raise InputError("sweepable", f"{bad} are not batchable simulate parameters ({sorted(BATCH_PARAMS)})")


ScenarioBuilder = Callable[[Any, str], ScenarioSetup]


# ---------------------------------------------------------------------------
# measurement of a released device
# ---------------------------------------------------------------------------
def _spring_potential(x: np.ndarray, K: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """``int_0^x sat(K s) ds``: K x^2/2 up to the saturation, linear beyond."""
    K = np.maximum(K, 0.0)
    ax = np.abs(x)
    sat = np.isfinite(tau_max) & (K > 0)
    tau = np.where(sat, tau_max, 0.0)
    xs = np.where(sat, tau / np.where(K > 0, K, 1.0), np.inf)
    lin = tau * ax - 0.5 * tau * np.where(sat, xs, 0.0)
    return np.where(ax <= xs, 0.5 * K * x * x, lin)


def fit_sums(x: np.ndarray, om: np.ndarray, tau: np.ndarray) -> tuple:
    """Sums of the 2x2 normal equations of the least squares ``tau = -K_d x - B_d omega`` (rows: points).

    Non-finite samples (and samples set to nan to leave them out) do not count.

    Returns
    -------
    tuple
        ``(sum x^2, sum x omega, sum omega^2, sum -x tau, sum -omega tau)``, one per row.
    """
    ok = np.isfinite(x) & np.isfinite(om) & np.isfinite(tau)
    xx = np.where(ok, x, 0.0)
    ww = np.where(ok, om, 0.0)
    tt = np.where(ok, -tau, 0.0)
    return (np.sum(xx * xx, axis=1), np.sum(xx * ww, axis=1), np.sum(ww * ww, axis=1), np.sum(xx * tt, axis=1),
            np.sum(ww * tt, axis=1))


def fit_stiffness(a11: np.ndarray, a12: np.ndarray, a22: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """The displayed stiffness K_d from the normal equations' sums (:func:`fit_sums`); nan without a motion.

    A motion with no independent velocity (det ~ 0) is fit by stiffness alone.
    """
    det = a11 * a22 - a12 * a12
    good = det > 1e-12 * np.maximum(a11 * a22, 1e-300)
    return np.where(good, (r1 * a22 - r2 * a12) / np.where(good, det, 1.0),
                    np.where(a11 > 0, r1 / np.where(a11 > 0, a11, 1.0), np.nan))


def measure_released(result, points: Mapping[str, np.ndarray], setup: ScenarioSetup) -> dict:
    """Stable / passive / displayed stiffness of released-device runs (module docstring).

    The storage function and the least-squares sums come from
    ``result.wall_measures`` when the run computed them in the kernel
    (``simulate(..., wall_measures=True)``, same instants and same
    arithmetic), else from the recorded series.

    Parameters
    ----------
    result : SimResult
        A batched run with ``keep_series=True`` (any ``record_every``) or
        with ``wall_measures``.
    points : dict of 1-D arrays
        The swept values of this chunk (same order as the batch).
    setup : ScenarioSetup

    Returns
    -------
    dict of 1-D arrays
        ``bounded``, ``at_rest``, ``stable`` (= ``at_rest``), ``passive`` (bool),
        ``displayed_K`` [N m/rad],
        ``tail_ptp`` [rad], ``energy_rise`` [J] (max rise of H above its
        running minimum), ``passive_free`` (the free-response criterion
        alone), ``probe_margin`` (worst operator work / dissipation over the
        imposed motions, < 0: energy extracted), ``probe_period`` (its
        samples per period) and ``probe_amplitude`` [rad] from
        :func:`stabkit.sweep.probe.probe_wall_work`,
        ``diverged`` (bool).
    """
    p = result.params
    n = np.size(result.stable)
    flat = {k: np.broadcast_to(np.asarray(v, float), result.batch_shape).reshape(n) for k, v in p.items()}
    q = setup.encoder.resolution if setup.encoder is not None else 0.0
    x0 = np.abs(flat["theta0"] - flat["theta_w"])
    alive = np.asarray(result.stable).reshape(n)
    tail = np.asarray(result.tail_ptp).reshape(n)
    settled = alive & (tail <= chatter_threshold(q, x0))

    tmax = np.where(flat["tau_max"] > 0, flat["tau_max"], np.inf)[:, None]
    wm = getattr(result, "wall_measures", None)
    if wm is not None:  # computed in the kernel at the instants the series would have recorded
        g = {k: np.asarray(wm[k], float).reshape(n) for k in ("H0", "energy_rise", "sum_xx", "sum_xw", "sum_ww",
                                                              "sum_xt", "sum_wt")}
        H0, rise = g["H0"], g["energy_rise"]
        a11, a12, a22, r1, r2 = g["sum_xx"], g["sum_xw"], g["sum_ww"], g["sum_xt"], g["sum_wt"]
    else:
        ser = result.series
        if ser is None:
            raise InputError("result", "measure_released needs a run with keep_series=True or wall_measures=True")
        th = ser["theta"].reshape(n, -1)
        om = ser["omega"].reshape(n, -1)
        tm = ser["tau_m"].reshape(n, -1)
        x = th - flat["theta_w"][:, None]
        K, B = flat["K"][:, None], flat["B"][:, None]
        Jt = (flat["J"] + flat["m_h"])[:, None]
        T = result.T
        H = 0.5 * Jt * om * om + _spring_potential(x, K, tmax) + 0.5 * np.abs(B) * T * om * om
        finite = np.all(np.isfinite(H), axis=1)
        H = np.where(np.isfinite(H), H, np.inf)
        rise = np.max(H - np.minimum.accumulate(H, axis=1), axis=1)
        rise = np.where(finite, rise, np.inf)
        H0 = H[:, 0]

        a11, a12, a22, r1, r2 = fit_sums(x, om, tm)
    Uq = _spring_potential(np.full(n, q), flat["K"], tmax[:, 0])
    tol = Uq + 1e-9 * np.abs(H0) + 1e-15
    passive_free = settled & (rise <= tol)
    # the free response cannot reach Nyquist: imposed motions (probe.py) add the worst cases it misses
    zero = np.zeros(n)
    brake_on = setup.brake is not None
    pr = probe_wall_work({"K": flat["K"], "B": flat["B"], "tau_max": flat["tau_max"], "theta_w": flat["theta_w"],
                          "b": flat["b"] + (flat.get("viscous", zero) if brake_on else zero),
                          "coulomb": flat.get("coulomb", zero) + (flat.get("residual", zero) if brake_on else zero),
                          "current_lag": flat.get("current_lag", zero)},
                         result.T, setup.device.delay, q, str(setup.sim_options.get("quantizer", "round")),
                         amplitude_ref=x0)
    passive = passive_free & pr["probe_passive"]

    Kd = np.where(alive, fit_stiffness(a11, a12, a22, r1, r2), np.nan)
    return {"bounded": alive, "at_rest": settled, "stable": settled, "passive": passive, "displayed_K": Kd, "tail_ptp": tail,
            "energy_rise": rise, "passive_free": passive_free, "probe_margin": pr["probe_margin"],
            "probe_period": pr["probe_period"], "probe_amplitude": pr["probe_amplitude"], "diverged": ~alive}


# ---------------------------------------------------------------------------
# analytic predictions for the wall
# ---------------------------------------------------------------------------
def _wall_predictor(device: Device, b_extra: float, motor: Optional[Motor] = None, encoder: Optional[Encoder] = None,
                    friction: float = 0.0, theta0: float = 0.05, theta_w: float = 0.0,
                    theta_limit: float = 1e3):
    """predict(points) for the released device against the spring-damper wall.

    ``predicted_passive``: Colgate & Schenkel (1997) for the wall with delay,
    ``K in passive_K_range(b + b_extra, B, T, d)`` (paper eq. 1 for d = 0:
    ``b > K T/2 + |B|``), exact with the motor's current loop and the device's
    fractional delay (:mod:`stabkit.analysis.passivity_lag`); with Coulomb
    friction (the device's plus the brake's residual), also where the motion is
    predicted to come to rest and the friction keeps every imposed motion of the
    probe from taking energy out
    (:func:`stabkit.sweep.probe.friction_probe_passive`). ``linear_stable``:
    K inside an exact stable interval of
    :func:`stabkit.analysis.stability.stability_boundary` (ZOH plant, d samples
    of delay, the same current loop and fractional delay: the loop the
    simulator integrates). ``predicted_bounded`` / ``predicted_at_rest``: the
    harmonic balance of the quantizer and the motor's saturation followed from
    the release, and the friction that holds a quantized spring
    (:func:`stabkit.sweep.rest.predict_rest`), for a run of ``duration`` when
    given (the sweep passes its own: the transient time against the tail's
    start) with the end state in ``predicted_final_*``; ``predicted_stable`` is
    ``predicted_at_rest``, the prediction of the measured ``stable`` (=
    ``at_rest``; the pair is kept for older callers). ``flags``:
    :func:`stabkit.sweep.rest.point_flags`.
    """
    T, d, t_f = device.T, device.delay, device.fractional_delay
    lag0 = motor.current_lag if motor is not None else 0.0
    q = encoder.resolution if encoder is not None else 0.0
    cpr = encoder.counts_per_rev if encoder is not None else None
    tau_max = motor.tau_max if motor is not None else math.inf

    def predict(points: Mapping[str, np.ndarray], duration: Optional[float] = None) -> dict:
        # imported here: the sweep starts its workers first and predicts while they run
        from ..analysis.passivity import passive_K_range
        from ..analysis.stability import stability_boundary
        from .rest import point_flags

        n = len(next(iter(points.values())))
        get = lambda k, default: np.broadcast_to(np.asarray(points.get(k, default), float), (n,))  # noqa: E731
        K = get("K", math.nan)
        B = get("B", 0.0)
        J = get("J", device.J)
        b = get("b", device.b) + b_extra
        lag = get("current_lag", lag0)
        ps = np.zeros(n, bool)
        st = np.zeros(n, bool)
        key = np.stack([J, b, B, lag], axis=1)
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        for g, (Jg, bg, Bg, lg) in enumerate(uniq):
            m = inv == g
            Kg = K[m]
            loop = {"current_lag": float(lg), "fractional_delay": t_f} if lg or t_f else {}
            lo, hi = passive_K_range(float(bg), float(Bg), T, d, **loop)
            ps[m] = (Kg >= lo) & (Kg <= hi * (1 + 1e-9)) if math.isfinite(hi) else False
            ivals = stability_boundary(float(Jg), float(bg), T, float(Bg), d, closed_form=False,
                                       **loop).stable_intervals
            inside = np.zeros(Kg.shape, bool)
            for a, c in ivals:
                inside |= (Kg > a) & (Kg < c)
            st[m] = inside
        release = np.abs(get("theta0", theta0) - get("theta_w", theta_w))
        tm = get("tau_max", tau_max)
        rest = predict_rest({"K": K, "B": B, "J": J, "b": b, "tau_max": tm, "release": release, "current_lag": lag},
                            T=T, delay=d, q=q, counts_per_rev=cpr, friction=np.full(n, friction),
                            theta_limit=theta_limit, duration=duration)
        final_bounded = st | rest["predicted_final_bounded"]
        bounded = final_bounded & (rest["predicted_bounded"] | ~rest["predicted_final_bounded"])  # still climbing
        at_rest = rest["predicted_at_rest"] & bounded
        if friction > 0:  # friction holds the probe's motions beyond Colgate & Schenkel where the motion settles
            ps |= at_rest & friction_probe_passive(
                {"K": K, "B": B, "b": b, "tau_max": tm, "coulomb": np.full(n, friction), "current_lag": lag},
                T, d, q, amplitude_ref=release, fractional_delay=t_f)
        final_rest = rest["predicted_final_at_rest"] & final_bounded
        slow = (bounded != final_bounded) | (at_rest != final_rest)
        # where neither capture nor passage is twice as likely (stabkit/sweep/capture.py) rest is not predicted:
        # a null prediction, not counted in the agreement
        undecided = rest["capture_undecided"] & bounded & (at_rest == final_rest)
        rest_or_none = at_rest.astype(object)
        rest_or_none[undecided] = None
        A_c = rest["capture_amplitude"]
        with np.errstate(invalid="ignore"):
            capture_saturated = np.isfinite(A_c) & (K * A_c > tm)  # the criterion's linear loop is not what runs
        # predicted_stable predicts what `stable` measures (at_rest); the linear boundary is linear_stable
        return {"predicted_bounded": bounded, "predicted_at_rest": rest_or_none, "predicted_stable": rest_or_none,
                "predicted_passive": ps, "linear_stable": st, "gain_margin": rest["gain_margin"],
                "predicted_final_bounded": final_bounded, "predicted_final_at_rest": final_rest,
                "predicted_settle_time": rest["predicted_settle_time"],
                "capture_probability": rest["capture_probability"], "capture_amplitude": A_c,
                "flags": point_flags(K, release, tm, q, slow, undecided, capture_saturated)}

    return predict


def _record_every_1ms(T: float) -> int:
    return max(1, int(round(1e-3 / T)))


def virtual_wall_scenario(spec: Any, name: str = "virtual-wall", *, theta0: float = 0.05,
                          duration: float = 2.0) -> ScenarioSetup:
    """The isolated device released into a spring-damper wall rendered by the motor.

    The device of ``spec`` (its encoder quantizes, its motor saturates;
    :class:`~stabkit.models.controllers.MotorOnly`) is released at rest from
    ``theta0`` into the bilateral wall ``K + B (1 - z^-1)/T`` at
    ``theta_w = 0`` (paper eq. 1). The brake is left out unless it has an
    off-state effect (``residual`` or ``viscous`` > 0; its viscous part then
    adds to b in the predictions). Sweepable: K, B, J, b, theta0, tau_max.

    Parameters
    ----------
    spec : Spec
        Hardware (device, motor, brake, encoder); a motor is required.
    name : str
        Scenario name.
    theta0 : float
        Release angle [rad].
    duration : float
        Default simulated time [s].

    Returns
    -------
    ScenarioSetup
    """
    if spec.motor is None:
        raise InputError("scenario", f"{name!r} renders the wall with the motor, but the spec has no [motor]")
    brake = spec.brake
    if brake is not None and not (brake.residual > 0 or brake.viscous > 0):
        brake = None
    sweepable = {k: BATCH_PARAMS[k][1] for k in ("K", "B", "J", "b", "theta0", "tau_max")}
    return ScenarioSetup(
        name=name, device=spec.device, motor=spec.motor, brake=brake, encoder=spec.encoder,
        operator=NoOperator(theta0=theta0), environment=SpringDamperWall(K=0.0, B=0.0, theta_w=0.0),
        controller=MotorOnly(), duration=duration, sweepable=sweepable,
        predict=_predictor(spec.device, spec.motor, brake, spec.encoder, theta0), measure=measure_released,
        sim_options=_released_options(spec.device, spec.motor, brake, {}),
    )


def _predictor(device: Device, motor: Motor, brake: Optional[Brake], encoder: Optional[Encoder], theta0: float,
               theta_w: float = 0.0, theta_limit: float = 1e3):
    """The predictor of a released device: the brake's off-state viscous adds to b, its residual to the friction."""
    b_extra = brake.viscous if brake is not None else 0.0
    friction = device.coulomb + (brake.residual if brake is not None else 0.0)
    return _wall_predictor(device, b_extra, motor, encoder, friction, theta0, theta_w, theta_limit)


def _released_options(device: Device, motor: Motor, brake: Optional[Brake], extra: Mapping[str, Any]) -> dict:
    """simulate options of a released-device scenario: measurements in the kernel when the run can take it.

    The dedicated wall kernel (:mod:`stabkit.simulation.kernel_wall`) computes the
    measurements of :func:`measure_released` itself (``wall_measures=True``, no
    series kept) when the run has its shape: numba installed, no brake, no
    Coulomb friction, no current-loop lag, one sub-step (``|b/J| T <= 1``),
    no ``engine``/``substeps`` override. Otherwise the series are recorded
    every ~1 ms and measured afterwards (same results).
    """
    from ..simulation.parallel_form import numba_threads  # (numba itself: the worker's import)

    opts = {"record_every": _record_every_1ms(device.T)}
    opts.update(extra)
    fast = (numba_threads() > 0 and brake is None and device.coulomb == 0 and motor.current_lag == 0
            and abs(device.b / device.J) * device.T <= 0.5
            and opts.get("engine", "auto") != "numpy" and opts.get("substeps", 1) == 1
            and not opts.get("keep_series", False))
    if opts.get("wall_measures") is False:
        fast = False
    if fast:
        opts.update(keep_series=False, wall_measures=True)
    else:
        opts.setdefault("keep_series", True)
        opts.pop("wall_measures", None)
    return opts


#: scenario name -> builder(spec, name) -> ScenarioSetup; extend it to add scenarios
SCENARIOS: dict[str, ScenarioBuilder] = {"virtual-wall": virtual_wall_scenario}


def is_released_wall(sc: Any) -> bool:
    """Is the spec's scenario ``sc`` a released device against a spring-damper wall rendered by the motor alone?"""
    return (isinstance(sc.operator, NoOperator) and isinstance(sc.environment, SpringDamperWall)
            and isinstance(sc.controller, MotorOnly))


def _from_spec(spec: Any, name: str) -> Optional[ScenarioSetup]:
    """The setup of a ``[scenarios.NAME]`` of the spec.

    A released device against a motor-rendered spring-damper wall
    (:func:`is_released_wall`) is the ``virtual-wall`` sweep: the spec's
    release angle, duration and wall (K, B, theta_w) become the base values;
    swept parameters override them point by point. Any other scenario is
    swept as it is simulated (:func:`stabkit.sweep.general.spec_scenario`).
    """
    scenarios = getattr(spec, "scenarios", {}) or {}
    sc = scenarios.get(name)
    if sc is None:
        return None
    if not is_released_wall(sc):
        from .general import spec_scenario

        return spec_scenario(spec, name)
    setup = virtual_wall_scenario(spec, name, theta0=sc.operator.theta0, duration=sc.duration)
    options = {k: v for k, v in setup.sim_options.items() if k not in ("keep_series", "wall_measures")}
    options.update(sc.options)
    options = _released_options(setup.device, setup.motor, setup.brake, options)
    predict = _predictor(setup.device, setup.motor, setup.brake, setup.encoder, sc.operator.theta0,
                         sc.environment.theta_w, float(options.get("theta_limit", 1e3)))
    return dataclasses.replace(setup, environment=sc.environment, sim_options=options, predict=predict)


def get_scenario(spec: Any, name: str, registry: Optional[Mapping[str, ScenarioBuilder]] = None) -> ScenarioSetup:
    """The scenario ``name``: the spec's own ``[scenarios.NAME]`` first, else ``registry`` (default :data:`SCENARIOS`)."""
    reg = SCENARIOS if registry is None else registry
    setup = _from_spec(spec, name) if registry is None else None
    if setup is None:
        if name not in reg:
            own = sorted(getattr(spec, "scenarios", {}) or {})
            raise InputError("scenario", f"unknown scenario {name!r}; expected one of {sorted(set(reg) | set(own))}")
        setup = reg[name](spec, name)
    if not isinstance(setup, ScenarioSetup):
        raise InputError("scenario", f"builder of {name!r} returned {type(setup).__name__}, not a ScenarioSetup")
    return setup
