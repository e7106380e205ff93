"""The sampled linear loop of a released device against a wall, for many walls at once.

The linear part of :mod:`stabkit.sweep.rest`'s amplitude flow: the device's
exact ZOH (:func:`sampled_device`, with the motor's current loop
:func:`sampled_lagged_device`; python-control's values without its import),
the unit wall loop ``G_d`` on a frequency grid (:func:`unit_wall_response`),
the phase crossovers and critical gains ``g_c = -1/L(w*)`` of ``L = H G_d``
(:func:`gain_margins`, paper eq. 1's ``H = K + B (1 - z^-1)/T``) and the
dominant closed-loop pole's growth rate and frequency
(:func:`closed_loop_poles`, companion matrices through one
``np.linalg.eigvals``). Every function takes arrays of walls ``K``, ``B`` and
answers all of them in a few numpy calls: a sweep predicts 10^4 points and
more at a time. The phase crossovers are found on a real form of ``Im L``
and ``L`` is evaluated only beside them; the values are those of the dense
computation bit for bit (tests/test_sweep_predict_fast.py).
"""
from __future__ import annotations

import functools
import math
import sys

import numpy as np

__all__ = ["gain_margins", "sampled_device", "sampled_lagged_device", "unit_wall_response", "closed_loop_poles"]

#: frequency grid [fraction of pi/T] for the phase crossovers
_N_OMEGA = 1500


def gain_margins(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray, lag: float = 0.0) -> tuple:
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
    lag : float
        The motor's current loop [s] (:func:`unit_wall_response`).

    Returns
    -------
    (g_c, H_abs, omega) : tuple of ndarray
        ``inf`` / nan where L has no crossover on the negative real axis (the
        loop is stable at every gain).
    """
    K = np.asarray(K, float).reshape(-1)
    B = np.asarray(B, float).reshape(-1)
    w = _omega_grid(T)
    G = unit_wall_response(J, b, T, delay, w, lag)
    z1 = np.exp(-1j * w * T)
    gc, Habs, om = np.full(K.size, np.inf), np.full(K.size, np.nan), np.full(K.size, np.nan)
    Gi = np.ascontiguousarray(G.imag)
    c = ((1.0 - z1) * G).imag / T  # Im L = K Im G + B c
    tol = 1e-10 * np.abs(G)  # far above the rounding of either form of Im L (relative to |H| |G|)
    scan = _scanner(K.size)
    if scan is not None:  # the same comparisons, compiled: one pass per point, no (points x grid) arrays
        cap = 16 * K.size + 16
        rows, cols, near = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(K.size, np.bool_)
        count = scan(K, B, Gi, c, tol, float(T), rows, cols, near)
        if count >= 0:
            _crossings(rows[:count], cols[:count], K, B, w, G, z1, T, (gc, Habs, om))
            d = np.flatnonzero(near)
            if d.size:
                gc[d], Habs[d], om[d] = _dense_margins(w, G, z1, T, K[d], B[d])
            return gc, Habs, om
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


def _scan_rows(K, B, Gi, c, tol, T, rows, cols, near):  # pragma: no cover - compiled by numba
    """Per point: ``near`` (``Im L`` within rounding of 0 somewhere) or the sign changes of ``Im L > 0``.

    :func:`gain_margins`' numpy comparisons written as loops, the same operations in the same order
    (``K Gi + B c`` and ``(|K| + 2 |B| / T) tol``): the crossings ``(rows, cols)`` in row-major order.
    Returns their count, or -1 when more than ``rows`` holds (the caller then takes the numpy path).
    """
    n, m, cnt, cap = K.size, Gi.size, 0, rows.size
    for i in range(n):
        k, b = K[i], B[i]
        thr = abs(k) + 2.0 * abs(b) / T
        hit = False
        for j in range(m):
            if abs(k * Gi[j] + b * c[j]) <= thr * tol[j]:
                hit = True
                break
        near[i] = hit
        if hit:
            continue
        prev = k * Gi[0] + b * c[0] > 0
        for j in range(1, m):
            cur = k * Gi[j] + b * c[j] > 0
            if cur != prev:
                if cnt >= cap:
                    return -1
                rows[cnt] = i
                cols[cnt] = j - 1
                cnt += 1
            prev = cur
    return cnt


#: points from which the compiled scan pays for numba's start-up in a process where numba has not
#: started (0.3-0.5 s of CPU, against about 28 us per point for the numpy path and 3 us compiled)
_COMPILED_FROM = 20_000


def _scanner(n_points: int):
    """:func:`_scan_rows` compiled (cached on disk) when it pays, else None (the numpy path).

    It pays once numba runs in this process (:func:`~stabkit.simulation._jit.warmed`), or for
    ``n_points >= _COMPILED_FROM``: the sweep command predicts a 10^4-point grid in a parent that
    runs no kernel, beside its workers, where numba's start-up would double the predictions' time.
    Both paths give the same values bit for bit (tests/test_sweep_predict_fast.py).
    """
    if n_points < _COMPILED_FROM:
        jit = sys.modules.get("stabkit.simulation._jit")  # not imported: numba has not started here
        if jit is None or not jit.warmed():
            return None
    from ..simulation._jit import HAVE_NUMBA

    return _compiled_scan() if HAVE_NUMBA else None


@functools.lru_cache(maxsize=1)
def _compiled_scan():
    """:func:`_scan_rows` compiled by numba (cached on disk)."""
    from ..simulation._jit import JIT, njit

    return njit(**JIT)(_scan_rows)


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


def unit_wall_response(J: float, b: float, T: float, delay: int, w: np.ndarray, lag: float = 0.0) -> np.ndarray:
    """``G_d(e^{jwT})``: :func:`~stabkit.analysis.limit_cycles.wall_loop` ``(J, b, T, 1, 0, delay)`` at ``w``.

    The same polynomials and the same evaluation (:func:`sampled_device`,
    :func:`~stabkit.models.transfer.wall_tf`,
    :func:`~stabkit.models.transfer.unit_circle_response`), without building
    python-control's transfer function. With ``lag`` the plant is
    :func:`sampled_lagged_device` (the motor's current loop).

    Parameters
    ----------
    J, b, T : float
        Device.
    delay : int
        Samples of delay.
    w : ndarray
        Frequencies [rad/s].
    lag : float
        Time constant of the motor's current loop [s] (0: none).

    Returns
    -------
    ndarray of complex
    """
    from ..models.transfer import unit_circle_response, wall_tf

    pn, pd = _plant(J, b, T, lag)
    hn, hd = wall_tf(1.0, 0.0, T, delay)
    num, den = np.trim_zeros(np.polymul(hn, pn), "f"), np.trim_zeros(np.polymul(hd, pd), "f")
    return unit_circle_response(num, den, np.asarray(w) * T)


def sampled_lagged_device(J: float, b: float, T: float, lag: float) -> tuple:
    """ZOH discretisation ``(num, den)`` of ``1/((lag s + 1)(J s^2 + b s))``: the device behind a current loop.

    States (theta, omega, torque), ``torque' = (u - torque)/lag``; ``Phi, Gamma``
    from the matrix exponential of ``[[A, B], [0, 0]] T`` and, for one input
    and one output, ``num = det(z - Phi + Gamma C) - det(z - Phi)``.

    Parameters
    ----------
    J, b, T : float
        Inertia [kg m^2], damping [N m s/rad], sampling period [s].
    lag : float
        Time constant of the current loop [s], > 0.

    Returns
    -------
    num, den : ndarray
        Descending powers of z, leading zeros stripped.
    """
    import scipy.linalg

    A = np.array([[0.0, 1.0, 0.0], [0.0, -b / J, 1.0 / J], [0.0, 0.0, -1.0 / lag]])
    em = np.zeros((4, 4))
    em[:3, :3], em[2, 3] = A, 1.0 / lag
    ms = scipy.linalg.expm(em * T)
    phi, gam = ms[:3, :3], ms[:3, 3:]
    C = np.array([[1.0, 0.0, 0.0]])
    den = np.poly(phi)
    num = np.poly(phi - gam @ C) - den
    return np.trim_zeros(num[1:] if abs(num[0]) <= 1e-12 * np.max(np.abs(num)) else num, "f"), den


def _plant(J: float, b: float, T: float, lag: float = 0.0) -> tuple:
    """The sampled plant: :func:`sampled_device`, or :func:`sampled_lagged_device` behind a current loop."""
    return sampled_lagged_device(J, b, T, lag) if lag > 0 else sampled_device(J, b, T)


def closed_loop_poles(J: float, b: float, T: float, delay: int, K: np.ndarray, B: np.ndarray,
                      gain: np.ndarray | float = 1.0, lag: float = 0.0) -> tuple:
    """Growth rate and frequency of the dominant closed-loop pole of ``1 + g H G_d``, all points at once.

    The characteristic polynomial ``z^{1+d} P_d(z) + g ((K + B/T) z - B/T) P_n(z)``
    (:func:`sampled_device` or :func:`sampled_lagged_device`,
    :func:`~stabkit.models.transfer.wall_tf`) of each
    point is put in a companion matrix and the stack goes through one
    ``np.linalg.eigvals`` call.

    Parameters
    ----------
    J, b, T : float
        Device.
    delay : int
        Samples of delay.
    K, B : ndarray
        Wall per point.
    gain : float or ndarray
        Loop gain g per point.
    lag : float
        The motor's current loop [s].

    Returns
    -------
    (sigma, w_d) : tuple of ndarray
        ``ln|z| / T`` [1/s] and ``|arg z| / T`` [rad/s] of the root of largest modulus.
    """
    K, B = np.asarray(K, float).reshape(-1), np.asarray(B, float).reshape(-1)
    g = np.broadcast_to(np.asarray(gain, float), K.shape)
    pn, pd = _plant(J, b, T, lag)
    hd = np.r_[1.0, np.zeros(delay + 1)]
    base = np.polymul(hd, pd)
    m = base.size - 1
    zpn = np.polymul([1.0, 0.0], pn)  # z P_n and P_n, right-aligned in the degree m polynomial
    c1 = np.zeros(m + 1)
    c1[m + 1 - zpn.size:] = zpn
    c0 = np.zeros(m + 1)
    c0[m + 1 - pn.size:] = pn
    P = base[None, :] + (g * (K + B / T))[:, None] * c1[None, :] - (g * B / T)[:, None] * c0[None, :]
    comp = np.zeros((K.size, m, m))
    comp[:, 0, :] = -P[:, 1:] / P[:, :1]
    comp[:, np.arange(1, m), np.arange(m - 1)] = 1.0
    z = np.linalg.eigvals(comp) if K.size else np.zeros((0, m), complex)
    top = z[np.arange(K.size), np.argmax(np.abs(z), axis=1)] if K.size else np.zeros(0, complex)
    with np.errstate(divide="ignore"):
        return np.log(np.abs(top)) / T, np.abs(np.angle(top)) / T
