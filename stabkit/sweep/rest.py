"""Predicted ``bounded`` / ``at_rest`` of a released device against a wall: harmonic balance along the release.

The measured properties (:func:`stabkit.sweep.scenario.measure_released`) are

* ``bounded`` -- the run did not blow up and its envelope did not grow over the
  tail (the simulator's divergence and runaway checks,
  :class:`~stabkit.simulation.SimResult` ``stable``);
* ``at_rest`` -- bounded **and** the peak-to-peak of theta over the last quarter
  is at most the chatter threshold :func:`chatter_threshold`
  (``3 q + 0.02 |theta0 - theta_w|``: the device sits within +-1.5 encoder
  counts, e.g. a one-count bounce across the quantizer's dead band).

The prediction follows the oscillation's amplitude A (position, at the
quantizer's input) with the describing functions of the loop's two
nonlinearities in series, the encoder's rounding quantizer N_q
(:func:`~stabkit.analysis.describing.quantizer_df`) and the motor's
saturation N_s (:func:`~stabkit.analysis.describing.saturation_df`, input the
commanded torque amplitude ``|H(w)| N_q(A) A``):

    N(A) = N_q(A) N_s(|H(e^{jwT})| N_q(A) A).

Both are real, so the harmonic balance ``1 + N(A) L(e^{jwT}) = 0`` (``L = H G_d``,
:func:`~stabkit.analysis.limit_cycles.wall_loop`; Gelb & Vander Velde 1968)
keeps the linear loop's phase crossovers w*, where the loop scaled by a real
gain g is critical at ``g_c = -1/L(w*)``; the smallest ``g_c`` is the gain
margin (``g_c > 1`` <=> the exact linear boundary says stable, tested). At a
given A the loop is an equivalent linear loop of gain N(A): the oscillation
grows where ``N(A) > g_c`` and decays where ``N(A) < g_c`` (the Loeb criterion
of a real N: a cycle where N decreases through g_c is stable). Released from
rest at ``A0 = |theta0 - theta_w|`` the amplitude therefore moves

* up, when ``N(A0) > g_c``, to the first A above A0 where N falls to g_c (a
  stable cycle), or without bound if there is none;
* down, when ``N(A0) <= g_c``, to the largest A below A0 where N rises above g_c
  (a stable cycle), or to rest: the quantizer's dead band ``A < q/2`` has
  ``N_q = 0`` (Abbott & Okamura 2005: with no Coulomb friction a quantized
  spring never settles exactly, but it can settle inside the dead band).

Coulomb friction f_c (the device's plus the brake's always-on residual)
decrements the amplitude by ``2 f_c / K`` per half period (Den Hartog 1931),
its relay describing function's equivalent damping ``4 f_c / (pi A w)``
(:func:`~stabkit.analysis.describing.coulomb_damping`) over ``2 J``: a rate of
decay ``c / A``, ``c = 2 f_c / (pi J w_d)`` at the dominant closed-loop
pole's frequency w_d. The critical gain then depends on A,
``g_c exp(c / (s A))`` (:func:`friction_margins`, s below): large at small
amplitudes, where friction stops the cycles. With N = 1 the threshold is
``A* = c / sigma_lin``, the describing function's ``4 f_c / (pi w_d Delta_b)``
with the damping deficit ``Delta_b = 2 J sigma_lin``; it is the unstable
cycle of :func:`~stabkit.analysis.coulomb_saturation.coulomb_saturation_cycles`
within 1 % on the desktop device (tests/test_sweep_settle.py).

``predicted_bounded``: that final amplitude is finite (and within the
simulator's ``theta_limit``). Without saturation and quantization it is the
linear boundary itself; with a saturating motor a linearly unstable wall
settles on the saturation limit cycle instead (``N_s -> 0`` as A grows), so it
is *bounded* but not at rest.

``predicted_at_rest`` of a linearly unstable loop, or one without encoder:
the flow ends in the dead band (no cycle between it and the release), **or**
Coulomb friction (the device's plus the brake's always-on residual) holds
the quantized spring of a linearly stable loop, ``K <= 2 f_c / q``
(:func:`~stabkit.analysis.quantization.quantization_K_max`, Abbott & Okamura
2005).

Capture
-------
A linearly stable quantized loop (``g_c > 1``, not held by friction, released
above the chatter threshold) is decided differently. Its exact periodic
orbits (:func:`~stabkit.analysis.quantizer_orbits.symmetric_orbits`, no
harmonic approximation) include multi-count orbits above the chatter
threshold, also where ``g_c > 4/pi`` (where the flow above predicts rest),
and the first harmonic's lobes predict cycles where the release passes them
to rest. Each consistent orbit is Lyapunov stable and so is rest: a release
that decays through their amplitudes is caught on one or passes them all.
:mod:`stabkit.sweep.capture` compares, in closed form, the amplitude the
release loses per period (the linear loop's dominant pole with friction's
``c / A``) with the width of the orbits' consistency interval (the position
steps of the samples around the quantizer's edges, their sub-sample phases
uniform) and gives the probability that the interval is the wider one at
the likeliest amplitude. ``predicted_at_rest`` is that probability below
1/2; between 1/3 and 2/3 the point is undecided (the sweep's prediction is
null there and not counted in the agreement). The flow's own end amplitude
stays in ``predicted_amplitude``. On the bench's 50 x 50 grid (5 s, release
10 mrad) this decides 96.5 % of the points and agrees on 98.0 % of those,
against 96.2 % of all for the flow. The outcome itself is fragile there:
moving the release by 5 % changes it at 55 % of the undecided points and at
4 % of the decided ones, 38 of the 48 decided misses among them (README,
"Sweeps").

Transient
---------
The flow says where the motion ends, not when (where the capture criterion
decides a linearly stable loop, a passing release settles as the linear loop
``dA/dt = sigma_lin A - c`` does, a caught one never); a run of finite length
measures its last quarter (:func:`~stabkit.sweep.scenario.measure_released`).
The slowly varying amplitude of the equivalent linear loop (Krylov-Bogoliubov
averaging; Gelb & Vander Velde 1968, ch. 2) obeys

    dA/dt = sigma(A) A,   sigma(A) = s ln(N(A) / g_c) - c / A,

sigma the growth rate of the dominant closed-loop pole of the loop at the
equivalent gain (:func:`decay_rates`): ``sigma = ln|z| / T`` of the linear
loop's dominant pole at N = 1 (:func:`closed_loop_poles`, companion matrices
through one ``np.linalg.eigvals``), ``s = -sigma_lin / ln g_c`` the secant of
``sigma(ln g)`` through it (the tangent at g_c within ``|ln g_c| < 0.02``),
so that sigma changes sign exactly where the walk above turns. Without the
quantizer and the saturation, ``t = (1/sigma) ln((A* - A1) / (A* - A0))``;
in general ``t(A0 -> A1) = int dA / (sigma A)`` on the amplitude grid. It
holds where the motion is one lightly damped oscillation whose amplitude
changes little per period (the Coulomb decrement small against A, ``|sigma|``
small against w_d); far from the boundary it only says "fast". The motor's
current loop is in the plant (:func:`~stabkit.sweep.wall_loop.sampled_lagged_device`, for the margins
too); the fractional delay is left out.

With ``duration`` (:func:`predict_rest`): ``predicted_at_rest`` needs the
flow to reach the chatter threshold's amplitude (half its peak-to-peak)
before the tail starts, ``predicted_settle_time <= 0.75 duration``;
``predicted_bounded`` needs no growth in the tail as the simulator's runaway
test reads it (the amplitude at the end beyond 1.2 times the farthest of the
first three quarters, the release included, plus two counts), so a run
still climbing to its saturation cycle reads as not bounded. The end state
stays in ``predicted_final_bounded`` / ``predicted_final_at_rest``, and where
the two differ the point is flagged ``slow-transient`` (:func:`point_flags`).

Everything here calls public functions of :mod:`stabkit.analysis`; the flow
along A is written in this module (no analysis function follows a release),
and the sampled linear loop of many walls at once (the device's ZOH, the
phase crossovers, the closed-loop poles) in :mod:`stabkit.sweep.wall_loop`.
``N(A)`` is computed only for the points that can grow.
"""
from __future__ import annotations

import functools

import math
from typing import Mapping, Optional

import numpy as np

from .wall_loop import closed_loop_poles, gain_margins

__all__ = ["chatter_threshold", "friction_margins", "final_amplitude", "point_flags", "predict_rest", "decay_rates"]
#: amplitude grid: points per decade over 8 (per count near the quantizer's steps)
_A_PER_COUNT = 40
#: rows (points) per block of the (points x amplitudes) arrays (a block stays in cache)
_ROWS = 256


def chatter_threshold(q: float, release: np.ndarray) -> np.ndarray:
    """Largest tail peak-to-peak of theta [rad] that still reads as "at rest".

    ``3 q + 0.02 release``: a device bouncing across the quantizer's dead band
    (one count, peak-to-peak ~ q to 1.5 q) or sitting on a cycle of the
    quantizer's first step (amplitude q/sqrt(2) to 1.5 q) is within +-1.5
    counts; without encoder (``q = 0``) 2 % of the release distance.

    Parameters
    ----------
    q : float
        Encoder step [rad] (0 without encoder).
    release : ndarray
        ``|theta0 - theta_w|`` [rad].

    Returns
    -------
    ndarray
        [rad]
    """
    return 3.0 * q + 0.02 * np.abs(np.asarray(release, float))


@functools.lru_cache(maxsize=8)
def _quantizer_gain(A_bytes: bytes, q: float) -> np.ndarray:
    """N_q on an amplitude grid (read-only; cached: a sweep asks again for every (J, b) of its grid)."""
    from ..analysis.describing import quantizer_df

    A = np.frombuffer(A_bytes, float)
    Nq = np.ones_like(A)
    if q > 0:  # beyond 1000 steps the staircase's ripple (~ (q/A)^2) is below 1e-6: N_q = 1
        small = A <= 1000.0 * q
        Nq[small] = quantizer_df(A[small], q).real
    Nq.setflags(write=False)
    return Nq


def _equivalent_gain(A: np.ndarray, q: float, tau_max: np.ndarray, Habs: np.ndarray) -> np.ndarray:
    """N(A) = N_q(A) N_s(|H| N_q(A) A) on an amplitude grid (rows: points).

    The saturation DF depends on its input over the limit only: it is
    tabulated once on that ratio and interpolated (in log) per point.
    """
    Nq = _quantizer_gain(np.ascontiguousarray(A, float).tobytes(), float(q))
    tau = np.abs(np.nan_to_num(Habs, nan=0.0))[:, None] * (Nq * A)[None, :]
    tm = np.asarray(tau_max, float)
    tm = np.where(np.isfinite(tm) & (tm > 0), tm, np.inf)[:, None]
    u, Ns_tab = _saturation_table()
    ratio = np.clip(tau / tm, 1.0, u[-1])
    Ns = np.interp(np.log(ratio), np.log(u), Ns_tab)
    return Nq[None, :] * Ns


def friction_margins(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray, omega: np.ndarray,
                     f_c: float, A: np.ndarray, lag: float = 0.0) -> np.ndarray:
    """Critical gain at each amplitude with Coulomb friction's decrement: ``g_c exp(c / (s A))``.

    The equivalent loop's amplitude obeys ``dA/dt = sigma(A) A`` with
    ``sigma(A) = s ln(N(A) / g_c) - c / A`` (:func:`decay_rates`): the
    oscillation grows where ``N(A) > g_c exp(c / (s A))``. ``c / A`` is
    Coulomb friction's rate of decay, ``c = 2 f_c / (pi J w_d)`` (the
    decrement ``2 f_c / K`` per half period, Den Hartog 1931; the relay DF's
    equivalent damping ``4 f_c / (pi A w)`` over ``2 J``, Gelb & Vander Velde
    1968 ch. 2), at the dominant closed-loop pole's frequency w_d. With N = 1
    the threshold is ``A* = c / sigma_lin = 2 f_c / (pi J w_d sigma_lin)``, the
    unstable cycle of :func:`~stabkit.analysis.coulomb_saturation.coulomb_saturation_cycles`
    (tests/test_sweep_settle.py: within 2 % on the desktop device).

    Parameters
    ----------
    J, b, T, delay
        Device (b with the brake's viscous) and delay.
    K, B, omega : ndarray
        Wall per point and its frictionless crossover frequency [rad/s]
        (nan: no crossover, the loop is stable at every gain: inf margins).
    f_c : float
        Coulomb friction [N m] (the device's plus the brake's residual).
    A : ndarray
        Amplitude grid [rad].
    lag : float
        The motor's current loop [s].

    Returns
    -------
    ndarray (points, amplitudes)
    """
    K, B = np.asarray(K, float).reshape(-1), np.asarray(B, float).reshape(-1)
    gc = gain_margins(J, b, T, delay, K, B, lag)[0]
    gc = np.where(np.isfinite(np.asarray(omega, float).reshape(-1)), gc, np.inf)
    _, s, c = decay_rates(J, b, T, delay, K, B, gc, f_c, lag)
    return _coulomb_margin(gc, s, c, np.asarray(A, float))


def _coulomb_margin(gc: np.ndarray, s: np.ndarray, c: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``g_c exp(c / (s A))`` (points, amplitudes): :func:`friction_margins` from :func:`decay_rates`."""
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        x = c[:, None] / (s[:, None] * A[None, :])
        out = gc[:, None] * np.exp(np.minimum(x, 700.0))
    return np.where(np.isfinite(gc)[:, None] & (s[:, None] > 0), out, np.inf)


#: |ln g_c| under which the secant slope of sigma(ln g) is replaced by its tangent (rounding of g_c)
_TANGENT = 0.02


def decay_rates(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray, gc: np.ndarray,
                f_c: float, lag: float = 0.0) -> tuple:
    """The slowly varying amplitude's rates: ``sigma_lin``, the gain slope ``s`` and friction's ``c``.

    The equivalent linear loop at gain N has its dominant pole's growth rate
    ``sigma ~ s ln(N / g_c)`` (zero at the critical gain); ``s`` is the secant
    ``-sigma_lin / ln g_c`` through the linear loop's pole (exact at N = 1),
    or, within ``|ln g_c| < 0.02`` of the boundary, the tangent
    ``d sigma / d ln g`` at g_c (two more pole computations). Points without a
    crossover (g_c = inf) have ``s = 0``. ``c = 2 f_c / (pi J w_d)``
    (:func:`friction_margins`).

    Parameters
    ----------
    J, b, T, delay, K, B
        Device, delay and wall per point.
    gc : ndarray
        Critical gains (:func:`gain_margins`).
    f_c : float
        Coulomb friction [N m].
    lag : float
        The motor's current loop [s].

    Returns
    -------
    (sigma_lin, s, c) : tuple of ndarray
        [1/s], [1/s], [rad/s].
    """
    return _rates(J, b, T, delay, K, B, gc, f_c, lag)[:3]


def _rates(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray, gc: np.ndarray, f_c: float,
           lag: float) -> tuple:
    """:func:`decay_rates` and the dominant pole's frequency w_d [rad/s]: ``(sigma_lin, s, c, w_d)``."""
    K, B = np.asarray(K, float).reshape(-1), np.asarray(B, float).reshape(-1)
    sig, wd = closed_loop_poles(J, b, T, delay, K, B, lag=lag)
    lg = np.log(np.asarray(gc, float))
    fin = np.isfinite(lg)
    s = np.zeros(K.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        s[fin] = -sig[fin] / lg[fin]
    near = np.flatnonzero(fin & (np.abs(lg) < _TANGENT))
    if near.size:
        h = 0.5 * _TANGENT
        up = closed_loop_poles(J, b, T, delay, K[near], B[near], gc[near] * math.exp(h), lag)[0]
        dn = closed_loop_poles(J, b, T, delay, K[near], B[near], gc[near] * math.exp(-h), lag)[0]
        s[near] = (up - dn) / (2.0 * h)
    s = np.where(np.isfinite(s) & (s > 0), s, 0.0)
    with np.errstate(divide="ignore"):
        c = np.where(wd > 0, 2.0 * f_c / (math.pi * J * np.where(wd > 0, wd, 1.0)), np.inf) if f_c else np.zeros(K.size)
    return sig, s, c, wd


def final_amplitude(N: np.ndarray, A: np.ndarray, gc: np.ndarray, A0: np.ndarray) -> np.ndarray:
    """Where the amplitude flow ``dA ~ sign(N(A) - g_c)`` started at A0 ends (0: rest, inf: unbounded).

    Parameters
    ----------
    N : ndarray (points, amplitudes)
        Equivalent gain on the grid ``A`` (increasing).
    A : ndarray
    gc : ndarray
        Critical gain per point (inf: never unstable), or per point and
        amplitude (points, amplitudes) when it depends on A (friction).
    A0 : ndarray
        Release amplitude per point.

    Returns
    -------
    ndarray
    """
    gc = np.asarray(gc, float)
    return _walk(N > (gc[:, None] if gc.ndim == 1 else gc), A, A0)


def _walk(grow: np.ndarray, A: np.ndarray, A0: np.ndarray) -> np.ndarray:
    """:func:`final_amplitude` from ``grow = N(A) > g_c`` (points, amplitudes), all rows at once."""
    n, m = grow.shape
    out = np.zeros(n)
    if n == 0:
        return out
    i0 = np.clip(np.searchsorted(A, A0), 0, m - 1)
    rows = np.arange(n)
    col = np.arange(m)[None, :]
    up = grow[rows, i0]
    stop = ~grow & (col >= i0[:, None])  # growing: the first amplitude above A0 where N falls to g_c
    has_stop = stop.any(axis=1)
    first = np.argmax(stop, axis=1)
    out[up] = np.where(has_stop[up], A[first[up]], math.inf)
    rise = grow & (col <= i0[:, None])  # decaying: the last amplitude below A0 where N is above g_c
    has_rise = rise.any(axis=1)
    last = m - 1 - np.argmax(rise[:, ::-1], axis=1)
    down = ~up & has_rise
    out[down] = A[last[down]]
    return out


def _growing(A: np.ndarray, q: float, tau_max: np.ndarray, Habs: np.ndarray, gc: np.ndarray) -> np.ndarray:
    """``N(A) > g_c`` with N of :func:`_equivalent_gain` (rows: points), the same comparisons bit for bit.

    ``N = N_q N_s`` with ``N_s <= max N_s``: a point whose ``N_q max N_s`` is
    below g_c at every amplitude (with a margin far above rounding) never
    grows, and N is computed only for the other points (the linearly
    unstable ones, mostly).
    """
    gc = np.asarray(gc, float)
    gc = gc[:, None] if gc.ndim == 1 else gc
    Nq = _quantizer_gain(np.ascontiguousarray(A, float).tobytes(), float(q))
    Ns_tab = _saturation_table()[1]
    need = np.any((Nq[None, :] * (float(np.max(Ns_tab)) * (1.0 + 1e-9))) >= gc, axis=1)
    grow = np.zeros((len(need), A.size), bool)
    if need.any():
        grow[need] = _equivalent_gain(A, q, np.asarray(tau_max, float)[need], np.asarray(Habs)[need]) > (
            np.broadcast_to(gc, grow.shape)[need])
    return grow


@functools.lru_cache(maxsize=1)
def _saturation_table() -> tuple:
    """``(u, N_s(u))``: the saturation DF tabulated on its input over the limit (read-only)."""
    from ..analysis.describing import saturation_df

    u = np.geomspace(1.0, 1e9, 3000)  # N_s(1e9) ~ 1e-9: nothing beyond matters
    Ns_tab = saturation_df(u, 1.0).real
    u.setflags(write=False)
    Ns_tab.setflags(write=False)
    return u, Ns_tab


def _amplitude_grid(q: float, release: np.ndarray, theta_limit: float) -> np.ndarray:
    """Amplitudes [rad] the flow walks: log-spaced from 1/40 count to past theta_limit, plus every threshold."""
    scale = q if q > 0 else max(float(np.max(release)), 1e-12) / 50.0
    top = max(min(theta_limit, 1e9 * scale), 100.0 * float(np.max(release)), 10.0 * scale)
    A = np.geomspace(scale / _A_PER_COUNT, top, int(_A_PER_COUNT * 8 * np.log10(top * _A_PER_COUNT / scale)) + 2)
    if q > 0:  # the quantizer's thresholds (i - 1/2) q and their neighbours: the lobes' edges are on the grid
        edges = (np.arange(1, 200) - 0.5) * q
        A = np.concatenate([A, edges * (1 - 1e-9), edges * (1 + 1e-9)])
    return np.unique(A)


def point_flags(K: np.ndarray, release: np.ndarray, tau_max: np.ndarray, q: float,
                slow: Optional[np.ndarray] = None, undecided: Optional[np.ndarray] = None,
                capture_saturated: Optional[np.ndarray] = None) -> np.ndarray:
    """Per point, why the sweep cannot measure what its predictions are about ("" when nothing).

    ``short-release``: the release distance is under 2 encoder counts (the
    motion starts inside the quantizer's first steps: rest and chatter are
    indistinguishable). ``motor-saturates``: ``tau_max < K release`` or
    ``tau_max < K 2 q``: the motor is saturated from the release, or within
    two counts of the wall, so the loop the linear boundary describes is
    never rendered. ``slow-transient`` (where ``slow``): the predicted end
    state is reached only after the measured tail starts (``predict_rest``'s
    ``slow_transient``), so the run measures the transient. ``undecided``
    (where ``undecided``): capture on a quantizer orbit and rest are about
    equally likely (:mod:`stabkit.sweep.capture`), ``predicted_at_rest`` is
    null. ``capture-saturates`` (where ``capture_saturated``): the likeliest
    quantizer orbit of the capture criterion saturates the motor (``K
    capture_amplitude > tau_max``); the criterion assumes a linear loop on
    that orbit, and there its probability is not calibrated (README, "Sweeps").
    Several flags are joined with ``+``.

    Parameters
    ----------
    K, release, tau_max : ndarray
        Stiffness [N m/rad], ``|theta0 - theta_w|`` [rad], motor limit [N m].
    q : float
        Encoder step [rad] (0: no encoder).
    slow : ndarray of bool, optional
        The points whose run ends before its transient does.
    undecided : ndarray of bool, optional
        The points whose rest is not predicted.
    capture_saturated : ndarray of bool, optional
        The points whose likeliest capture orbit saturates the motor.

    Returns
    -------
    ndarray of str
    """
    K, release, tau_max = np.broadcast_arrays(*(np.asarray(v, float) for v in (K, release, tau_max)))
    short = (release < 2.0 * q) if q > 0 else np.zeros(K.shape, bool)
    sat = (tau_max < K * release) | (tau_max < K * 2.0 * q)
    none = np.zeros(K.shape, bool)
    kinds = (("short-release", short), ("motor-saturates", sat),
             ("slow-transient", none if slow is None else np.asarray(slow, bool)),
             ("undecided", none if undecided is None else np.asarray(undecided, bool)),
             ("capture-saturates", none if capture_saturated is None else np.asarray(capture_saturated, bool)))
    # one bit per flag, then one string per combination present: the text is as wide as the longest
    # one used (a 10^6-point grid's flags built as joined <U64 strings took over a GiB at their peak)
    code = np.zeros(K.shape, np.uint8)
    for bit, (_, on) in enumerate(kinds):
        code |= np.asarray(on, bool).astype(np.uint8) << bit
    used, inverse = np.unique(code, return_inverse=True)
    text = ["+".join(name for bit, (name, _) in enumerate(kinds) if c >> bit & 1) for c in used.tolist()]
    return np.asarray(text, dtype=str)[inverse.reshape(K.shape)] if text else np.zeros(K.shape, "<U1")


def predict_rest(points: Mapping[str, np.ndarray], *, T: float, delay: int, q: float,
                 counts_per_rev: Optional[int], friction: np.ndarray, theta_limit: float = 1e3,
                 duration: Optional[float] = None) -> dict:
    """``predicted_bounded``, ``predicted_at_rest`` of released runs, their end state and the transient time.

    Parameters
    ----------
    points : dict of 1-D arrays
        ``K``, ``B``, ``J``, ``b`` (the device's b plus the brake's viscous),
        ``tau_max``, ``release`` (``|theta0 - theta_w|``), all of one length;
        optionally ``current_lag`` (the motor's current loop [s], default 0).
    T : float
        Sampling period [s].
    delay : int
        Samples of delay.
    q : float
        Encoder step [rad] (0: no encoder).
    counts_per_rev : int or None
        Encoder counts per revolution (None: the encoder gives its step).
    friction : ndarray
        Coulomb friction per point [N m] (device coulomb + brake residual).
    theta_limit : float
        Amplitude the simulator calls a blow-up [rad].
    duration : float, optional
        Length of the run [s]: ``predicted_bounded`` / ``predicted_at_rest``
        are then what a run of that length measures (module docstring,
        "Transient"); None: the end state.

    Returns
    -------
    dict of 1-D arrays
        ``predicted_bounded``, ``predicted_at_rest`` (bool, of the run),
        ``predicted_final_bounded``, ``predicted_final_at_rest`` (bool, the end
        state), ``predicted_settle_time`` [s] (the flow's time to the chatter
        threshold; inf: it never gets there; nan without a duration),
        ``predicted_amplitude`` [rad] (the flow's end: 0 rest, inf unbounded),
        ``gain_margin`` (g_c; > 1: linearly stable), ``slow_transient`` (bool:
        the end state and the run differ), ``capture_probability`` and
        ``capture_amplitude`` [rad] (module docstring, "Capture"; nan where it
        does not apply), ``capture_undecided`` (bool: the probability is
        between 1/3 and 2/3).
    """
    K, B, J, b = (np.asarray(points[k], float) for k in ("K", "B", "J", "b"))
    tmax, A0 = np.asarray(points["tau_max"], float), np.asarray(points["release"], float)
    n = K.size
    f = np.broadcast_to(np.asarray(friction, float), (n,))
    hold = _friction_holds(K, f, q, counts_per_rev)
    gc, Aend, settle, climbs = np.full(n, np.inf), np.zeros(n), np.full(n, np.nan), np.zeros(n, bool)
    sig_all, wd_all, c_all = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n)
    A = _amplitude_grid(q, A0, theta_limit)
    A_thr = 0.5 * chatter_threshold(q, A0)  # the tail's peak-to-peak is twice its amplitude
    lag = np.broadcast_to(np.asarray(points.get("current_lag", 0.0), float), (n,))
    uniq, inv = np.unique(np.stack([J, b, lag], axis=1), axis=0, return_inverse=True)
    for g, (Jg, bg, lg) in enumerate(uniq):
        m = np.flatnonzero(inv.reshape(-1) == g)
        gc[m], Habs, om = gain_margins(float(Jg), float(bg), T, delay, K[m], B[m], float(lg))
        for fc in np.unique(f[m]):  # friction's decrement raises the margin at small amplitudes
            mf = np.flatnonzero(f[m] == fc)
            mm = m[mf]
            *rates, wd = _rates(float(Jg), float(bg), T, delay, K[mm], B[mm], gc[mm], float(fc), float(lg))
            sig_all[mm], c_all[mm], wd_all[mm] = rates[0], rates[2], wd
            for s in range(0, mf.size, _ROWS):  # blocks of rows: the (points x amplitudes) arrays stay in cache
                r, rr = mf[s:s + _ROWS], mm[s:s + _ROWS]
                gA = gc[rr] if fc == 0 else _coulomb_margin(gc[rr], rates[1][s:s + _ROWS], rates[2][s:s + _ROWS], A)
                Aend[rr] = _walk(_growing(A, q, tmax[rr], Habs[r], gA), A, A0[rr])
            if duration is None:
                continue
            # the transient runs between these amplitudes only: a decaying flow below its release, a rising one
            # from it to its end (most points decay over a few counts; the few that climb need the long window)
            for rising in (False, True):
                sel = np.flatnonzero((Aend[mm] > A0[mm]) == rising)
                if not sel.size:
                    continue
                # a rising flow never comes down to the threshold: its window starts at the release
                low = A0[mm[sel]] if rising else A_thr[mm[sel]]
                As = _window(A, low, A0[mm[sel]], Aend[mm[sel]])
                for s in range(0, sel.size, _ROWS):
                    k = sel[s:s + _ROWS]
                    r, rr = mf[k], mm[k]
                    sig, sl, c = (x[k] for x in rates)
                    rate = _rate(As, q, tmax[rr], Habs[r], gc[rr], sig, sl, c, hold[rr])
                    settle[rr], climbs[rr] = _transient(As, rate, A0[rr], A_thr[rr], Aend[rr], duration, q)
                    if rising:
                        settle[rr] = np.where(A0[rr] <= A_thr[rr], 0.0, np.inf)
    bounded = Aend < theta_limit
    at_rest = bounded & ((Aend == 0) | (hold & (gc > 1)))  # friction holds a linearly stable spring
    # a linearly stable quantized loop: caught on an exact orbit or passing them (stabkit/sweep/capture.py)
    loop = (sig_all, wd_all, c_all)
    P, A_caught, undecided = _capture(q, T, A0, A_thr, gc, hold, bounded, loop, at_rest, settle, climbs, duration)
    if duration is None:
        run_bounded, run_rest = bounded, at_rest
    else:
        run_bounded = bounded & ~climbs
        run_rest = at_rest & (settle <= _TAIL * duration)
    return {"predicted_bounded": run_bounded, "predicted_at_rest": run_rest, "predicted_final_bounded": bounded,
            "predicted_final_at_rest": at_rest, "predicted_settle_time": settle, "predicted_amplitude": Aend,
            "gain_margin": gc, "slow_transient": (bounded != run_bounded) | (at_rest != run_rest),
            "capture_probability": P, "capture_amplitude": A_caught, "capture_undecided": undecided}


def _capture(q: float, T: float, A0: np.ndarray, A_thr: np.ndarray, gc: np.ndarray, hold: np.ndarray,
             bounded: np.ndarray, loop: tuple, at_rest: np.ndarray, settle: np.ndarray, climbs: np.ndarray,
             duration: Optional[float]) -> tuple:
    """Decide rest by the capture criterion where it applies; ``at_rest``, ``settle``, ``climbs`` in place.

    It applies to a bounded, linearly stable loop (g_c > 1) with an encoder,
    not held by friction, released above the chatter threshold
    (:func:`~stabkit.sweep.capture.capture_probability`): at rest where the
    release is less likely caught than not, its settle time then the
    linear loop's ``dA/dt = sigma_lin A - c`` from A0 to the threshold.

    Returns
    -------
    (P, A_caught, undecided) : tuple of ndarray
        The capture probability and the amplitude where it is largest (nan
        where the criterion does not apply), and the points where P is
        within :data:`~stabkit.sweep.capture.UNDECIDED`.
    """
    from .capture import UNDECIDED, capture_probability

    n = A0.size
    P, A_caught, undecided = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, bool)
    app = np.flatnonzero((gc > 1) & ~hold & bounded & (A0 > A_thr)) if q > 0 else np.zeros(0, int)
    if not app.size:
        return P, A_caught, undecided
    sig, wd, c = (x[app] for x in loop)
    P[app], A_caught[app] = capture_probability(A0[app], A_thr[app], q, T, sig, wd, c)
    caught = P[app] >= 0.5
    at_rest[app] = ~caught
    undecided[app] = (P[app] > UNDECIDED[0]) & (P[app] < UNDECIDED[1])
    if duration is not None:
        climbs[app] = False
        with np.errstate(divide="ignore", invalid="ignore"):
            star = c / sig  # A(t) = (A0 - A*) e^{sigma t} + A*, A* = c / sigma < 0 for a decaying loop
            t = np.log((A_thr[app] - star) / (A0[app] - star)) / sig
        settle[app] = np.where(caught | ~(sig < 0) | ~np.isfinite(t), np.inf, t)
    return P, A_caught, undecided


#: the measured tail starts at this fraction of the run (stabkit/sweep/scenario.py, ``measure_released``)
_TAIL = 0.75


def _friction_holds(K: np.ndarray, f: np.ndarray, q: float, counts_per_rev: Optional[int]) -> np.ndarray:
    """Abbott & Okamura 2005: ``K <= 2 f_c / q`` holds the quantized spring (per point)."""
    from ..analysis.quantization import quantization_K_max

    if not (q > 0 and np.any(f > 0)):
        return np.zeros(K.size, bool)
    kq = np.array([quantization_K_max(float(x), counts_per_rev) if counts_per_rev else 2.0 * x / q for x in f])
    return (f > 0) & (K <= kq)


def _rate(A: np.ndarray, q: float, tau_max: np.ndarray, Habs: np.ndarray, gc: np.ndarray, sig: np.ndarray,
          s: np.ndarray, c: np.ndarray, hold: np.ndarray) -> np.ndarray:
    """``sigma(A) = s ln(N(A) / g_c) - c / A`` [1/s] (rows: points; :func:`decay_rates`).

    Without a crossover (s = 0) the linear loop's own rate ``sigma_lin - c / A``.
    Where friction holds the quantized spring (:func:`_friction_holds`) the
    quantizer's gain above 1 does not drive a cycle: ``ln N`` is capped at 0.
    """
    N = _equivalent_gain(A, q, tau_max, Habs)
    with np.errstate(divide="ignore", invalid="ignore"):
        lnN = np.log(N)
        lnN = np.where(hold[:, None], np.minimum(lnN, 0.0), lnN)
        lin = np.where(s > 0, -s * np.log(np.where(np.isfinite(gc), gc, 1.0)), sig)
        gain = np.where(s[:, None] > 0, s[:, None] * lnN, 0.0)
        return lin[:, None] + gain - c[:, None] / A[None, :]


def _transient(A: np.ndarray, rate: np.ndarray, A0: np.ndarray, A_thr: np.ndarray, Aend: np.ndarray,
               duration: float, q: float) -> tuple:
    """Time to the chatter threshold and growth in the tail, from ``dA/dt = sigma(A) A`` on the grid.

    ``t(A0 -> A) = int dA / (sigma A)``, the trapezoid rule in ln A. The
    settle time is infinite where sigma >= 0 somewhere between the
    threshold and the release (the flow stops on a cycle above it or grows).
    A growing flow's amplitude at 0.75 and 1 times the duration gives the
    simulator's runaway test (:class:`~stabkit.simulation.SimResult`
    ``stable``): the tail reaches beyond 1.2 times the first three quarters'
    farthest (the release included) plus two counts.

    Returns
    -------
    (settle, climbs) : tuple of ndarray
        [s] and bool per row.
    """
    n, m = rate.shape
    lnA = np.log(A)
    with np.errstate(divide="ignore", over="ignore"):
        inv = np.minimum(1.0 / np.abs(rate), 1e30)
    F = np.zeros((n, m))
    np.cumsum(0.5 * (inv[:, 1:] + inv[:, :-1]) * np.diff(lnA)[None, :], axis=1, out=F[:, 1:])
    F0, Fthr = _at(F, lnA, A0), _at(F, lnA, A_thr)
    col = A[None, :]
    between = (col > A_thr[:, None]) & (col < A0[:, None])
    blocked = np.any(between & (rate >= 0), axis=1) | (_at(rate, lnA, A0) >= 0)
    settle = np.where(A0 <= A_thr, 0.0, np.where(blocked, np.inf, F0 - Fthr))
    rising = (col >= A0[:, None]) & (col < Aend[:, None]) & (rate > 0)
    tau = np.where(rising, F - F0[:, None], np.inf)
    up = np.isfinite(Aend) & (Aend > A0)
    a75 = np.maximum(np.max(np.where(tau <= _TAIL * duration, col, 0.0), axis=1), A0)
    a1 = np.maximum(np.max(np.where(tau <= duration, col, 0.0), axis=1), A0)
    climbs = up & (a1 > 1.2 * a75 + max(2.0 * q, 1e-6))
    return settle, climbs


def _window(A: np.ndarray, A_thr: np.ndarray, A0: np.ndarray, Aend: np.ndarray) -> np.ndarray:
    """The grid's amplitudes from below the lowest threshold to past the highest release or finite end."""
    top = max(float(np.max(A0, initial=0.0)), float(np.max(Aend[np.isfinite(Aend)], initial=0.0)))
    low = float(np.min(A_thr)) if A_thr.size else float(A[0])  # (np.min's initial= would join the reduction)
    lo = max(int(np.searchsorted(A, low)) - 1, 0)
    hi = min(int(np.searchsorted(A, top)) + 2, A.size)
    return A[lo:max(hi, lo + 2)]


def _at(F: np.ndarray, lnA: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Row-wise linear interpolation of ``F`` (rows: points, columns: the grid ``lnA``) at ``ln a``."""
    la = np.log(np.maximum(a, 1e-300))
    j = np.clip(np.searchsorted(lnA, la), 1, lnA.size - 1)
    w = np.clip((la - lnA[j - 1]) / (lnA[j] - lnA[j - 1]), 0.0, 1.0)
    rows = np.arange(F.shape[0])
    lo, hi = F[rows, j - 1], F[rows, j]
    with np.errstate(invalid="ignore"):
        return np.where(w > 0, lo + w * (hi - lo), lo)
