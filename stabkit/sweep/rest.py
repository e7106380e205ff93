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
dead band (no cycle between it and the release), **or** Coulomb friction (the device's
plus the brake's always-on residual) holds the quantized spring of a linearly
stable loop, ``K <= 2 f_c / q``
(:func:`~stabkit.analysis.quantization.quantization_K_max`, Abbott & Okamura
2005).

Any cycle the flow reaches counts as not at rest, the quantizer's first step
included. A cycle of the first step alone (reading within +-1 count) stays
within +-1.5 counts, under :func:`chatter_threshold`, so that choice is not
the cycle's own size: it stands for the cycles the first harmonic misses. The
exact periodic orbits of the sampled loop
(:func:`~stabkit.analysis.quantizer_orbits.symmetric_orbits`, no harmonic
approximation) include multi-count orbits above the chatter threshold beside
the first step's, and also where the critical gain exceeds the quantizer DF's
largest value 4/pi (where the flow predicts rest). Each consistent orbit is
Lyapunov stable and so is rest, so a release that decays slowly through their
amplitudes may be caught on one or pass them all: the transient decides, and
this flow does not (README, "Sweeps", gives the bench's counts).

Everything here calls public functions of :mod:`stabkit.analysis`; the flow
along A is written in this module (no analysis function follows a release),
and so is the device's ZOH (:func:`sampled_device`, python-control's values
bit for bit without its import). A sweep predicts 10^4 points and more at a
time: the phase crossovers are found on a real form of ``Im L`` and ``L`` is
evaluated only beside them, and ``N(A)`` is computed only for the points
that can grow; the values are those of the dense computation bit for bit
(tests/test_sweep_predict_fast.py).
"""
from __future__ import annotations

import functools

import math
from typing import Mapping, Optional

import numpy as np

__all__ = ["chatter_threshold", "gain_margins", "friction_margins", "final_amplitude", "point_flags",
           "predict_rest", "sampled_device", "unit_wall_response"]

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
    at K = 1, B = 0 (evaluated by :func:`unit_wall_response`); ``H = K + B (1 - z^-1)/T``
    (paper eq. 1) per point.

    The crossovers (sign changes of ``Im L`` on the frequency grid) are found
    on the real form ``Im L = K Im G + B Im(G (1 - z^-1)/T)``; ``L`` itself is
    then evaluated only beside them. A point whose ``Im L`` comes within
    rounding of 0 somewhere on the grid (where the real form's sign could
    differ from the complex product's) is computed on the whole grid
    (:func:`_dense_margins`), so the result is that of the dense computation
    bit for bit.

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
    K = np.asarray(K, float).reshape(-1)
    B = np.asarray(B, float).reshape(-1)
    w = _omega_grid(T)
    G = unit_wall_response(J, b, T, delay, w)
    z1 = np.exp(-1j * w * T)
    gc, Habs, om = np.full(K.size, np.inf), np.full(K.size, np.nan), np.full(K.size, np.nan)
    Gi = np.ascontiguousarray(G.imag)
    c = ((1.0 - z1) * G).imag / T  # Im L = K Im G + B c
    tol = 1e-10 * np.abs(G)  # far above the rounding of either form of Im L (relative to |H| |G|)
    dense = []
    for lo in range(0, K.size, _ROWS):
        Kc, Bc = K[lo:lo + _ROWS, None], B[lo:lo + _ROWS, None]
        im = Kc * Gi
        im += Bc * c
        near = np.any(np.abs(im) <= (np.abs(Kc) + 2.0 * np.abs(Bc) / T) * tol, axis=1)
        dense.extend(lo + np.flatnonzero(near))
        pos = im > 0  # no zero in a row that is not near: a sign change is a change of pos
        cross = pos[:, :-1] != pos[:, 1:]
        cross &= ~near[:, None]
        rows, cols = np.nonzero(cross)
        _crossings(lo + rows, cols, K, B, w, G, z1, T, (gc, Habs, om))
    if dense:
        d = np.asarray(dense)
        gc[d], Habs[d], om[d] = _dense_margins(w, G, z1, T, K[d], B[d])
    return gc, Habs, om


#: rows (points) per block of the frequency grid in gain_margins (a block stays in cache)
_ROWS = 256


def _omega_grid(T: float) -> np.ndarray:
    """Frequencies [rad/s] of the phase-crossover search, dense where the wall's cycles sit."""
    return math.pi / T * np.linspace(1e-4, 1.0 - 1e-9, _N_OMEGA) ** 2


def _crossings(rows: np.ndarray, cols: np.ndarray, K, B, w, G, z1, T: float, out: tuple) -> None:
    """The margins of ``rows`` from their crossings ``(rows, cols)`` (row-major), written into ``out``.

    The same arithmetic as :func:`_dense_margins` on the two grid points of
    each crossing: the same values bit for bit.
    """
    if rows.size == 0:
        return
    Hj = K[rows] + B[rows] * (1.0 - z1[cols]) / T
    Hk = K[rows] + B[rows] * (1.0 - z1[cols + 1]) / T
    Lj, Lk = Hj * G[cols], Hk * G[cols + 1]
    t = Lj.imag / (Lj.imag - Lk.imag)
    re_x = Lj.real + t * (Lk.real - Lj.real)
    neg = re_x < 0
    if not neg.any():
        return
    rows, cols, t, Hj, Hk, re_x = rows[neg], cols[neg], t[neg], Hj[neg], Hk[neg], re_x[neg]
    g = -1.0 / re_x
    order = np.lexsort((cols, g, rows))  # per row: the smallest g_c, the first crossover among equals
    first = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]
    r, j, tj = rows[first], cols[first], t[first]
    gc, Habs, om = out
    ok = np.isfinite(g[first])  # (-1/re_x overflows only for a subnormal re_x: nan then, as the dense search)
    gc[r] = g[first]
    Habs[r] = np.where(ok, np.abs(Hj[first] + tj * (Hk[first] - Hj[first])), np.nan)
    om[r] = np.where(ok, w[j] + tj * (w[j + 1] - w[j]), np.nan)


def _dense_margins(w: np.ndarray, G: np.ndarray, z1: np.ndarray, T: float, K: np.ndarray, B: np.ndarray) -> tuple:
    """:func:`gain_margins` on the whole (points x frequencies) grid of ``L`` (the reference computation)."""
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


def sampled_device(J: float, b: float, T: float) -> tuple:
    """ZOH discretisation ``(num, den)`` of ``1/(J s^2 + b s)``, as python-control's ``sample_system`` gives it.

    The steps of ``scipy.signal.cont2discrete`` for a transfer function
    (``normalize``, the controller canonical form of ``tf2ss``, the
    matrix exponential of ``[[A, B], [0, 0]] T``, ``ss2tf``), written out
    so that a sweep's predictions do not import python-control and
    scipy.signal (2-3 s): the coefficients are those of
    :func:`stabkit.analysis.limit_cycles.wall_loop`'s plant bit for bit
    (tested against python-control).

    Parameters
    ----------
    J, b, T : float
        Inertia [kg m^2], damping [N m s/rad], sampling period [s].

    Returns
    -------
    num, den : ndarray
        Descending powers of z, leading zeros stripped.
    """
    import scipy.linalg

    den = np.array([J, b, 0.0])
    num = np.array([1.0]) / den[0]
    den = den / den[0]
    A = np.r_[-np.array([den[1:]]), np.eye(1, 2)]
    padded = np.hstack((np.zeros((1, 2)), np.atleast_2d(num)))
    C = padded[:, 1:] - np.outer(padded[:, 0], den[1:])
    em = np.vstack((np.hstack((A, np.eye(2, 1))), np.zeros((1, 3))))
    ms = scipy.linalg.expm(em * T)[:2, :]
    ad, bd = ms[:, :2], ms[:, 2:]
    dn = np.poly(ad)
    nm = np.poly(ad - np.dot(bd, np.atleast_2d(C[0, :]))) + (padded[0, 0] - 1) * dn
    return np.trim_zeros(nm, "f"), np.trim_zeros(dn, "f")


def unit_wall_response(J: float, b: float, T: float, delay: int, w: np.ndarray) -> np.ndarray:
    """``G_d(e^{jwT})``: :func:`~stabkit.analysis.limit_cycles.wall_loop` ``(J, b, T, 1, 0, delay)`` at ``w``.

    The same polynomials and the same evaluation (:func:`sampled_device`,
    :func:`~stabkit.models.transfer.wall_tf`,
    :func:`~stabkit.models.transfer.unit_circle_response`), without building
    python-control's transfer function.

    Parameters
    ----------
    J, b, T : float
        Device.
    delay : int
        Samples of delay.
    w : ndarray
        Frequencies [rad/s].

    Returns
    -------
    ndarray of complex
    """
    from ..models.transfer import unit_circle_response, wall_tf

    pn, pd = sampled_device(J, b, T)
    hn, hd = wall_tf(1.0, 0.0, T, delay)
    num, den = np.trim_zeros(np.polymul(hn, pn), "f"), np.trim_zeros(np.polymul(hd, pd), "f")
    return unit_circle_response(num, den, np.asarray(w) * T)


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
    return _friction_interp(*_friction_table(J, b, T, delay, K, B), b, omega, f_c, A)


def _friction_table(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray) -> tuple:
    """``(lo, g)``: the margins ``g`` of :func:`gain_margins` at 16 dampings log-spaced from ``lo`` (b) to 1e4 lo."""
    lo = b if b > 0 else 1e-9 * J / T
    table = lo * np.geomspace(1.0, 1e4, 16)
    return lo, np.stack([gain_margins(J, float(bt), T, delay, K, B)[0] for bt in table], axis=1)


def _friction_interp(lo: float, g: np.ndarray, b: float, omega: np.ndarray, f_c: float, A: np.ndarray) -> np.ndarray:
    """:func:`friction_margins` from its table (:func:`_friction_table`), rows of ``g`` and ``omega`` alike."""
    from ..analysis.describing import coulomb_damping

    n = len(g)
    ok = np.isfinite(omega)
    beq = np.zeros((n, A.size))
    beq[ok] = coulomb_damping(np.broadcast_to(A, (int(ok.sum()), A.size)), omega[ok][:, None], f_c)
    x = np.clip(np.log((b + beq) / lo) / np.log(1e4) * 15.0, 0.0, 15.0)
    i = np.minimum(x.astype(int), 14)
    w = x - i
    rows = np.arange(n)[:, None]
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
        for fc in np.unique(f[m]):  # friction's equivalent damping raises the margin at small amplitudes
            mf = np.flatnonzero(f[m] == fc)
            if fc != 0:
                lo, table = _friction_table(float(Jg), float(bg), T, delay, K[m][mf], B[m][mf])
            for s in range(0, mf.size, _ROWS):  # blocks of rows: the (points x amplitudes) arrays stay in cache
                r = mf[s:s + _ROWS]
                gA = gc[m][r] if fc == 0 else _friction_interp(lo, table[s:s + _ROWS], float(bg), om[r], float(fc), A)
                Aend[m[r]] = _walk(_growing(A, q, tmax[m][r], Habs[r], gA), A, A0[m][r])
    if q > 0 and np.any(f > 0):  # Abbott & Okamura 2005: K <= 2 f_c / q holds the quantized spring
        kq = np.array([quantization_K_max(float(x), counts_per_rev) if counts_per_rev else 2.0 * x / q for x in f])
        hold = (f > 0) & (K <= kq)
    else:
        hold = np.zeros(n, bool)
    bounded = Aend < theta_limit
    # any cycle the release reaches is "not at rest", the first step's included: the release passes the exact
    # multi-count orbits beside it on its way down (module docstring)
    at_rest = bounded & ((Aend == 0) | (hold & (gc > 1)))  # friction holds a linearly stable spring
    return {"predicted_bounded": bounded, "predicted_at_rest": at_rest, "predicted_amplitude": Aend,
            "gain_margin": gc}
