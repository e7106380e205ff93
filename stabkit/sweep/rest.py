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

Coulomb friction f_c (the device's plus the brake's always-on residual) is
its describing function's equivalent damping ``4 f_c / (pi A w*)``
(:func:`~stabkit.analysis.describing.coulomb_damping`) added to b, so the
critical gain depends on A (:func:`friction_margins`): large at small
amplitudes, where friction stops the cycles.

``predicted_bounded``: that final amplitude is finite (and within the
simulator's ``theta_limit``). Without saturation and quantization it is the
linear boundary itself; with a saturating motor a linearly unstable wall
settles on the saturation limit cycle instead (``N_s -> 0`` as A grows), so it
is *bounded* but not at rest. ``predicted_at_rest``: the flow ends in the
dead band (no cycle between it and the release: the simulated cycles of the
quantizer's first steps are larger than their describing-function amplitude,
about 2 counts peak-to-peak where the DF gives 1.4 to 2.3, so any cycle the
release reaches counts as not at rest), **or** Coulomb friction (the device's
plus the brake's always-on residual) holds the quantized spring of a linearly
stable loop, ``K <= 2 f_c / q``
(:func:`~stabkit.analysis.quantization.quantization_K_max`, Abbott & Okamura
2005).

Everything here calls public functions of :mod:`stabkit.analysis`; the flow
along A is written in this module (no analysis function follows a release).
"""
from __future__ import annotations

import functools

import math
from typing import Mapping, Optional

import numpy as np

__all__ = ["chatter_threshold", "gain_margins", "friction_margins", "final_amplitude", "point_flags",
           "predict_rest"]

#: frequency grid [fraction of pi/T] for the phase crossovers
_N_OMEGA = 1500
#: amplitude grid: points per decade over 8 (per count near the quantizer's steps)
_A_PER_COUNT = 40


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


def gain_margins(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray) -> tuple:
    """Smallest critical gain ``g_c = -1/L(w*)`` over the phase crossovers of ``L = H G_d``, and ``|H(w*)|``.

    ``G_d`` (with the delay) is :func:`~stabkit.analysis.limit_cycles.wall_loop`
    at K = 1, B = 0; ``H = K + B (1 - z^-1)/T`` (paper eq. 1) per point.

    Parameters
    ----------
    J, b, T : float
        Device inertia, damping, sampling period.
    delay : int
        Samples of delay.
    K, B : ndarray
        Wall stiffness and damping, one per point.

    Returns
    -------
    (g_c, H_abs, omega) : tuple of ndarray
        ``inf`` / nan where L has no crossover on the negative real axis (the
        loop is stable at every gain).
    """
    from ..analysis.limit_cycles import wall_loop

    w = math.pi / T * np.linspace(1e-4, 1.0 - 1e-9, _N_OMEGA) ** 2  # dense where the wall's cycles sit
    G = wall_loop(J, b, T, 1.0, 0.0, delay)(w)
    z1 = np.exp(-1j * w * T)
    K = np.asarray(K, float)[:, None]
    B = np.asarray(B, float)[:, None]
    H = K + B * (1.0 - z1) / T
    L = H * G
    im, re = L.imag, L.real
    cross = (np.sign(im[:, :-1]) != np.sign(im[:, 1:])) & (im[:, :-1] != 0)
    t = np.where(cross, im[:, :-1] / np.where(cross, im[:, :-1] - im[:, 1:], 1.0), 0.0)
    re_x = re[:, :-1] + t * (re[:, 1:] - re[:, :-1])
    neg = cross & (re_x < 0)
    gc_all = np.where(neg, -1.0 / np.where(neg, re_x, -1.0), np.inf)
    j = np.argmin(gc_all, axis=1)
    rows = np.arange(len(j))
    gc = gc_all[rows, j]
    Habs = np.abs(H[rows, j] + t[rows, j] * (H[rows, j + 1] - H[rows, j]))
    om = w[j] + t[rows, j] * (w[j + 1] - w[j])
    ok = np.isfinite(gc)
    return gc, np.where(ok, Habs, np.nan), np.where(ok, om, np.nan)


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
    from ..analysis.describing import saturation_df

    Nq = _quantizer_gain(np.ascontiguousarray(A, float).tobytes(), float(q))
    tau = np.abs(np.nan_to_num(Habs, nan=0.0))[:, None] * (Nq * A)[None, :]
    tm = np.asarray(tau_max, float)
    tm = np.where(np.isfinite(tm) & (tm > 0), tm, np.inf)[:, None]
    u = np.geomspace(1.0, 1e9, 3000)  # N_s(1e9) ~ 1e-9: nothing beyond matters
    Ns_tab = saturation_df(u, 1.0).real
    ratio = np.clip(tau / tm, 1.0, u[-1])
    Ns = np.interp(np.log(ratio), np.log(u), Ns_tab)
    return Nq[None, :] * Ns


def friction_margins(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray, omega: np.ndarray,
                     f_c: float, A: np.ndarray) -> np.ndarray:
    """Critical gain at each amplitude with Coulomb friction's equivalent damping added to b.

    ``b + 4 f_c / (pi A w*)`` (:func:`~stabkit.analysis.describing.coulomb_damping`
    at the frictionless crossover w*): the margins of :func:`gain_margins` on a
    table of 16 dampings (log-spaced from b to 1e4 b), interpolated in log b.

    Parameters
    ----------
    J, b, T, delay
        Device (b with the brake's viscous) and delay.
    K, B, omega : ndarray
        Wall per point and its frictionless crossover frequency [rad/s].
    f_c : float
        Coulomb friction [N m] (the device's plus the brake's residual).
    A : ndarray
        Amplitude grid [rad].

    Returns
    -------
    ndarray (points, amplitudes)
    """
    from ..analysis.describing import coulomb_damping

    lo = b if b > 0 else 1e-9 * J / T
    table = lo * np.geomspace(1.0, 1e4, 16)
    g = np.stack([gain_margins(J, float(bt), T, delay, K, B)[0] for bt in table], axis=1)
    ok = np.isfinite(omega)
    beq = np.zeros((len(K), A.size))
    beq[ok] = coulomb_damping(np.broadcast_to(A, (int(ok.sum()), A.size)), omega[ok][:, None], f_c)
    x = np.clip(np.log((b + beq) / lo) / np.log(1e4) * 15.0, 0.0, 15.0)
    i = np.minimum(x.astype(int), 14)
    w = x - i
    rows = np.arange(len(K))[:, None]
    with np.errstate(invalid="ignore"):  # inf margins (no crossover) stay inf
        out = np.where(w > 0, (1 - w) * g[rows, i] + w * g[rows, i + 1], g[rows, i])
    return np.where(np.isnan(out), np.inf, out)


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
    grow = N > (gc[:, None] if gc.ndim == 1 else gc)
    out = np.zeros(len(gc))
    i0 = np.clip(np.searchsorted(A, A0), 0, A.size - 1)
    for p in range(len(gc)):
        g, i = grow[p], i0[p]
        if g[i]:
            stop = np.flatnonzero(~g[i:])
            out[p] = A[i + stop[0]] if stop.size else math.inf
        else:
            up = np.flatnonzero(g[:i + 1])
            out[p] = A[up[-1]] if up.size else 0.0
    return out


def _amplitude_grid(q: float, release: np.ndarray, theta_limit: float) -> np.ndarray:
    """Amplitudes [rad] the flow walks: log-spaced from 1/40 count to past theta_limit, plus every threshold."""
    scale = q if q > 0 else max(float(np.max(release)), 1e-12) / 50.0
    top = max(min(theta_limit, 1e9 * scale), 100.0 * float(np.max(release)), 10.0 * scale)
    A = np.geomspace(scale / _A_PER_COUNT, top, int(_A_PER_COUNT * 8 * np.log10(top * _A_PER_COUNT / scale)) + 2)
    if q > 0:  # the quantizer's thresholds (i - 1/2) q and their neighbours: the lobes' edges are on the grid
        edges = (np.arange(1, 200) - 0.5) * q
        A = np.concatenate([A, edges * (1 - 1e-9), edges * (1 + 1e-9)])
    return np.unique(A)


def point_flags(K: np.ndarray, release: np.ndarray, tau_max: np.ndarray, q: float) -> np.ndarray:
    """Per point, why the sweep cannot measure what its predictions are about ("" when nothing).

    ``short-release``: the release distance is under 2 encoder counts (the
    motion starts inside the quantizer's first steps: rest and chatter are
    indistinguishable). ``motor-saturates``: ``tau_max < K release`` or
    ``tau_max < K 2 q``: the motor is saturated from the release, or within
    two counts of the wall, so the loop the linear boundary describes is
    never rendered. Several flags are joined with ``+``.

    Parameters
    ----------
    K, release, tau_max : ndarray
        Stiffness [N m/rad], ``|theta0 - theta_w|`` [rad], motor limit [N m].
    q : float
        Encoder step [rad] (0: no encoder).

    Returns
    -------
    ndarray of str
    """
    K, release, tau_max = np.broadcast_arrays(*(np.asarray(v, float) for v in (K, release, tau_max)))
    short = (release < 2.0 * q) if q > 0 else np.zeros(K.shape, bool)
    sat = (tau_max < K * release) | (tau_max < K * 2.0 * q)
    out = np.full(K.shape, "", dtype="<U32")
    out = np.where(short, "short-release", out)
    out = np.where(sat, np.char.add(np.char.add(out, np.where(short, "+", "")), "motor-saturates"), out)
    return out


def predict_rest(points: Mapping[str, np.ndarray], *, T: float, delay: int, q: float,
                 counts_per_rev: Optional[int], friction: np.ndarray, theta_limit: float = 1e3) -> dict:
    """``predicted_bounded``, ``predicted_at_rest`` and the predicted final amplitude of released runs.

    Parameters
    ----------
    points : dict of 1-D arrays
        ``K``, ``B``, ``J``, ``b`` (the device's b plus the brake's viscous),
        ``tau_max``, ``release`` (``|theta0 - theta_w|``), all of one length.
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

    Returns
    -------
    dict of 1-D arrays
        ``predicted_bounded``, ``predicted_at_rest`` (bool), ``predicted_amplitude``
        [rad] (0: rest, inf: unbounded), ``gain_margin`` (g_c; > 1: linearly stable).
    """
    from ..analysis.quantization import quantization_K_max

    K, B, J, b = (np.asarray(points[k], float) for k in ("K", "B", "J", "b"))
    tmax, A0 = np.asarray(points["tau_max"], float), np.asarray(points["release"], float)
    n = K.size
    f = np.broadcast_to(np.asarray(friction, float), (n,))
    gc, Aend = np.full(n, np.inf), np.zeros(n)
    A = _amplitude_grid(q, A0, theta_limit)
    uniq, inv = np.unique(np.stack([J, b], axis=1), axis=0, return_inverse=True)
    for g, (Jg, bg) in enumerate(uniq):
        m = np.flatnonzero(inv.reshape(-1) == g)
        gc[m], Habs, om = gain_margins(float(Jg), float(bg), T, delay, K[m], B[m])
        N = _equivalent_gain(A, q, tmax[m], Habs)
        for fc in np.unique(f[m]):  # friction's equivalent damping raises the margin at small amplitudes
            mf = f[m] == fc
            gA = gc[m][mf] if fc == 0 else friction_margins(float(Jg), float(bg), T, delay, K[m][mf], B[m][mf],
                                                               om[mf], float(fc), A)
            Aend[m[mf]] = final_amplitude(N[mf], A, gA, A0[m][mf])
    if q > 0 and np.any(f > 0):  # Abbott & Okamura 2005: K <= 2 f_c / q holds the quantized spring
        kq = np.array([quantization_K_max(float(x), counts_per_rev) if counts_per_rev else 2.0 * x / q for x in f])
        hold = (f > 0) & (K <= kq)
    else:
        hold = np.zeros(n, bool)
    bounded = Aend < theta_limit
    # any cycle the release reaches is "not at rest": the simulated cycles of the quantizer's first steps
    # are larger than their describing-function amplitude (2 counts where the DF gives 1 to 1.5)
    at_rest = bounded & ((Aend == 0) | (hold & (gc > 1)))  # friction holds a linearly stable spring
    return {"predicted_bounded": bounded, "predicted_at_rest": at_rest, "predicted_amplitude": Aend,
            "gain_margin": gc}
