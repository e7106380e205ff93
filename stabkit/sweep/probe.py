"""Imposed-motion passivity probe of the sampled wall: the energy a motion can extract.

A released device's free response only contains the loop's own frequencies,
so it cannot show the energy a sampled wall generates near the Nyquist
frequency (:mod:`stabkit.sweep.scenario`). This probe drives the interface's
port with *imposed* periodic motions instead, as a position-controlled
operator (a robot arm, a stiff grip) would, and adds up the work the
operator does on the device over whole periods:

    W_op = sum_k [ b dx_k^2 / T + f_c |dx_k| - (dx_k / T) int_{kT}^{(k+1)T} tau_m dt ],   dx_k = x_{k+1} - x_k

with the motion linear between samples (constant velocity ``dx_k/T`` on
``[kT, (k+1)T)``): for given sample values that is the motion dissipating the
least in ``b`` (Cauchy-Schwarz) and in the Coulomb friction ``f_c``, the
worst case of Colgate & Schenkel's (1997) proof; over whole periods the
kinetic energy returns to its start, so the inertia drops out. ``tau_m`` is
the motor torque: the wall ``-K (x*_j - theta_w) - B (x*_j - x*_{j-1})/T``
(paper eq. 1) on the quantized position ``x*`` (the encoder's ``round`` or
``floor``), ``j = k - d`` (d samples of delay), clipped to ``+-tau_max``
(``tau_max = 0``: no motor torque, as in the simulator; ``inf``: no
saturation), held over the sample -- or, with a current loop of time
constant ``tau_c``, the first-order lag response to that held command, in
its periodic steady state. A negative ``W_op`` means the motion took energy
out of the interface: not passive.

Motions: ``x_k = theta_w + A cos(2 pi k / P)`` for P in :data:`PERIODS`
(2 = Nyquist, where the worst case of ``B > 0`` sits, down to 32 samples per
period, near the ``omega -> 0`` worst case of ``B < 0``), at the amplitudes
of :func:`probe_amplitudes`: fractions of the scenario's release distance,
of the saturation knee (a saturated motor's work grows like A while the
dissipation grows like A^2, so the worst case of a saturated wall is a small
motion) and a few encoder counts -- never below :data:`MIN_COUNTS` counts:
below that, quantization alone decides (no K > 0 is passive without
Coulomb friction, Abbott & Okamura 2005; :mod:`stabkit.analysis.quantization`),
which is a separate limit from Colgate-Schenkel's. The motion, its
quantized samples and the torques repeat with period P, so the work over one
period (the samples before it taken from the periodic motion: the delay
line and the backward difference are in steady state) is the work per
period of any longer run.

For the linear wall (no quantization, no saturation) the probe at
``theta = 2 pi / P`` gives ``W_op / D = 1 - r(theta) / b`` with
``D = sum b dx_k^2/T`` and ``r`` the Colgate-Schenkel ratio of
:func:`stabkit.analysis.passivity.wall_passivity_expression`, so it finds the
analytic boundary up to the frequency grid (e.g. ``B < 0``:
``b >= K T/2 + |B| cos(2 pi/32)`` instead of ``+ |B|``).

This is a *necessary* condition (finitely many motions) like the free
response, but one that reaches the Nyquist frequency. Periodic motions do
not see an active spring (``K < 0`` stores energy it returns over a period);
the free response's settling does.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

__all__ = ["PERIODS", "MIN_COUNTS", "imposed_motion_work", "probe_amplitudes", "probe_wall_work",
           "friction_probe_passive"]

#: samples per period of the imposed motions (2 = Nyquist)
PERIODS = (2, 3, 4, 6, 8, 12, 16, 32)
#: probe amplitudes: fractions of the release distance, of the saturation knee, and encoder counts
RELEASE_FRACTIONS = (0.25, 0.5, 1.0)
KNEE_FRACTIONS = (0.5, 1.0)
COUNTS = (2.0, 8.0)
#: no probe amplitude below this many encoder counts (quantization's own limit below)
MIN_COUNTS = 2.0
#: amplitude when nothing sets a scale (ideal encoder, no saturation, no release distance): the
#: linear wall's margin does not depend on it [rad]
DEFAULT_AMPLITUDE = 0.01
#: relative tolerance on W_op / D (rounding of the sums)
RTOL = 1e-9
QUANTIZERS = ("round", "floor")


def _quantize(x: np.ndarray, q: float, mode: str) -> np.ndarray:
    if q <= 0:
        return x
    return q * (np.floor(x / q + 0.5) if mode == "round" else np.floor(x / q))


def _col(v, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, float), (n,))[:, None]


def imposed_motion_work(x: np.ndarray, K, B, b, tau_max, theta_w, T: float, delay: int, q: float = 0.0,
                        quantizer: str = "round", coulomb=0.0, current_lag=0.0) -> tuple[np.ndarray, np.ndarray]:
    """Operator work on the wall's port for imposed sample positions, linear motion in between.

    Parameters
    ----------
    x : ndarray (n, N + d + 2)
        True positions at the sample instants ``k = -d-1 .. N`` [rad], one row
        per point (the ``d + 1`` leading samples fill the backward difference
        and the delay line). With ``current_lag > 0`` the samples ``0 .. N``
        must be whole periods of a periodic motion (the lag is taken in its
        periodic steady state).
    K, B, b, tau_max, theta_w, coulomb, current_lag : float or 1-D arrays (n,)
        Wall [N m/rad, N m s/rad], device damping [N m s/rad], motor
        saturation [N m] (0: no torque; inf: none), wall position [rad],
        Coulomb friction [N m], current-loop time constant [s].
    T : float
        Sampling period [s].
    delay : int
        Samples of delay d.
    q : float
        Encoder resolution [rad] (0: ideal).
    quantizer : {"round", "floor"}

    Returns
    -------
    W, D : ndarray (n,)
        Operator work over samples ``0 .. N`` [J] (module docstring; add the
        kinetic-energy change for a motion that is not periodic) and its
        viscous part ``D = sum b dx^2/T`` [J].
    """
    if quantizer not in QUANTIZERS:
        raise ValueError(f"quantizer must be one of {QUANTIZERS}, got {quantizer!r}")
    x = np.atleast_2d(np.asarray(x, float))
    n, width = x.shape
    N = width - delay - 2
    if N < 1:
        raise ValueError(f"x needs more than d + 2 = {delay + 2} samples per row, got {width}")
    tmax = np.maximum(_col(tau_max, n), 0.0)
    thw = _col(theta_w, n)
    xq = _quantize(x, q, quantizer)
    # u[:, j]: the wall at sample j - d (paper eq. 1 on the quantized position)
    u = -_col(K, n) * (xq[:, 1:] - thw) - _col(B, n) * (xq[:, 1:] - xq[:, :-1]) / T
    c = np.clip(u[:, :N], -tmax, tmax)  # command held over [kT, (k+1)T): the wall of sample k - d
    lag = _col(current_lag, n)
    if np.any(lag > 0):
        c = _lagged_mean(c, lag, T)
    dx = np.diff(x[:, delay + 1:], axis=1)  # dx_k = x_{k+1} - x_k, k = 0 .. N-1
    D = np.sum(_col(b, n) * dx * dx / T, axis=1)
    W = D + np.sum(_col(coulomb, n) * np.abs(dx) - c * dx, axis=1)
    return W, D


def _lagged_mean(c: np.ndarray, lag: np.ndarray, T: float) -> np.ndarray:
    """Mean over each sample of ``tau' = (c_k - tau)/tau_c``, periodic steady state over the window.

    Within sample k, ``tau(t) = c_k + (tau_k - c_k) e^{-t/tau_c}``, so its mean is
    ``c_k + (tau_k - c_k) g`` with ``g = tau_c (1 - a) / T``, ``a = e^{-T/tau_c}``,
    and ``tau_{k+1} = c_k + (tau_k - c_k) a``. Periodicity over the N samples:
    ``tau_0 = sum_k a^{N-1-k} (1 - a) c_k / (1 - a^N)``.
    """
    N = c.shape[1]
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        a = np.where(lag > 0, np.exp(-T / np.where(lag > 0, lag, 1.0)), 0.0)
        g = np.where(lag > 0, lag * (1.0 - a) / T, 0.0)
    w = a ** np.arange(N - 1, -1, -1)[None, :]  # a^{N-1-k}
    tau = np.sum(w * (1.0 - a) * c, axis=1, keepdims=True) / (1.0 - a**N)
    out = np.empty_like(c)
    for k in range(N):
        out[:, k:k + 1] = c[:, k:k + 1] + (tau - c[:, k:k + 1]) * g
        tau = c[:, k:k + 1] + (tau - c[:, k:k + 1]) * a
    return out


def probe_amplitudes(K, B, tau_max, T: float, q: float, release) -> np.ndarray:
    """Probe amplitudes per point [rad], shape (n, M); NaN where a column does not apply.

    Columns: :data:`RELEASE_FRACTIONS` of the release distance, :data:`KNEE_FRACTIONS`
    of the saturation knee ``tau_max / max(|K|, |K + 2B/T|)`` (the amplitude at
    which the wall's torque reaches ``tau_max`` at some frequency), :data:`COUNTS`
    encoder counts; each raised to :data:`MIN_COUNTS` counts; a point with none
    of these scales gets :data:`DEFAULT_AMPLITUDE`.
    """
    K = np.asarray(K, float)
    n = K.size
    B, tmax, ref = (np.broadcast_to(np.asarray(v, float), (n,)) for v in (B, tau_max, release))
    gain = np.maximum(np.abs(K), np.abs(K + 2.0 * B / T))
    with np.errstate(divide="ignore", invalid="ignore"):
        knee = np.where((gain > 0) & (tmax > 0) & np.isfinite(tmax), tmax / gain, np.nan)
    cols = [f * np.abs(ref) for f in RELEASE_FRACTIONS] + [f * knee for f in KNEE_FRACTIONS]
    cols += [np.full(n, c * q if q > 0 else np.nan) for c in COUNTS]
    A = np.stack(cols, axis=1)
    A = np.where(np.isfinite(A) & (A > 0), A, np.nan)
    if q > 0:
        A = np.where(np.isnan(A), np.nan, np.maximum(A, MIN_COUNTS * q))
    none = np.all(np.isnan(A), axis=1)
    A[none, 0] = DEFAULT_AMPLITUDE
    return A


def probe_wall_work(params: Mapping[str, np.ndarray], T: float, delay: int, q: float = 0.0,
                    quantizer: str = "round", amplitude_ref: np.ndarray | float = 0.0) -> dict:
    """Worst normalised operator work over the probe motions, per point.

    Parameters
    ----------
    params : dict of 1-D arrays
        Per point: ``K`` [N m/rad], ``B`` [N m s/rad], ``b`` [N m s/rad]
        (all viscous damping on the shaft), ``tau_max`` [N m] (0: no motor
        torque, inf: unsaturated), ``theta_w`` [rad]; optional ``coulomb``
        [N m] (all Coulomb-like torque on the shaft) and ``current_lag`` [s]
        (default 0).
    T : float
        Sampling period [s].
    delay : int
        Samples of delay d.
    q : float
        Encoder resolution [rad] (0: ideal sensor).
    quantizer : {"round", "floor"}
    amplitude_ref : array or float
        Release distance per point [rad] (one of the amplitude scales of
        :func:`probe_amplitudes`).

    Returns
    -------
    dict of 1-D arrays
        ``probe_margin``: min over motions of ``W_op / D`` (``D = sum b dx^2/T``,
        the dissipation of the motion; 1 = the wall adds nothing, < 0 = the
        motion extracted energy); ``probe_passive``: ``probe_margin >= -RTOL``;
        ``probe_period``, ``probe_amplitude``: the worst motion (samples per
        period, rad).
    """
    if quantizer not in QUANTIZERS:
        raise ValueError(f"quantizer must be one of {QUANTIZERS}, got {quantizer!r}")
    K = np.asarray(params["K"], float)
    n = K.size
    thw = np.broadcast_to(np.asarray(params["theta_w"], float), (n,))
    amps = probe_amplitudes(K, params["B"], params["tau_max"], T, q, amplitude_ref)
    best = np.full(n, np.inf)
    best_P = np.zeros(n, np.int64)
    best_A = np.full(n, math.nan)
    for P in PERIODS:
        k = np.arange(-delay - 1, P + 1)
        shape = np.cos(2 * np.pi * (k % P) / P)  # exactly periodic (cos(-x) and cos(2 pi - x) differ in the last bit)
        for j in range(amps.shape[1]):
            A = amps[:, j]
            use = ~np.isnan(A)
            if not use.any():
                continue
            x = thw[:, None] + np.where(use, A, 0.0)[:, None] * shape[None, :]
            W, D = imposed_motion_work(x, K, params["B"], params["b"], params["tau_max"], thw, T, delay, q,
                                       quantizer, params.get("coulomb", 0.0), params.get("current_lag", 0.0))
            m = np.where(D > 0, W / np.where(D > 0, D, 1.0), np.where(W < 0, -np.inf, 1.0))
            worse = use & (m < best)
            best = np.where(worse, m, best)
            best_P = np.where(worse, P, best_P)
            best_A = np.where(worse, A, best_A)
    return {"probe_margin": best, "probe_passive": best >= -RTOL, "probe_period": best_P,
            "probe_amplitude": best_A}


def friction_probe_passive(params: Mapping[str, np.ndarray], T: float, delay: int, q: float = 0.0,
                           amplitude_ref: np.ndarray | float = 0.0, fractional_delay: float = 0.0) -> np.ndarray:
    """Predicted passivity of the linear wall with Coulomb friction at the probe's amplitudes, per point.

    True where no sinusoidal motion up to the largest of :func:`probe_amplitudes`
    takes energy out of the port:
    :func:`stabkit.analysis.passivity_friction.friction_passive_amplitude`
    (every frequency, phase-averaged, and the exact limit of the probe's own
    cosines at :data:`PERIODS`; motions linear between samples; the quantizer
    and the saturation left out).

    Parameters
    ----------
    params : dict of 1-D arrays
        As :func:`probe_wall_work` (``K``, ``B``, ``b``, ``tau_max``; optional
        ``coulomb``, ``current_lag``; ``tau_max`` only sets the amplitudes).
    T, delay, q, amplitude_ref
        As :func:`probe_wall_work`.
    fractional_delay : float
        The device's delay below a sample [s] (in the torque path).

    Returns
    -------
    ndarray of bool
    """
    from ..analysis.passivity_friction import friction_passive_amplitude

    K = np.asarray(params["K"], float)
    n = K.size
    get = lambda k: np.broadcast_to(np.asarray(params.get(k, 0.0), float), (n,))  # noqa: E731
    B, b, fc, lag = get("B"), get("b"), get("coulomb"), get("current_lag")
    reach = np.nanmax(probe_amplitudes(K, B, params["tau_max"], T, q, amplitude_ref), axis=1)
    ok = np.zeros(n, bool)
    for lg in np.unique(lag):  # the torque path is per current loop
        m = lag == lg
        ok[m] = reach[m] <= friction_passive_amplitude(K[m], B[m], b[m], fc[m], T, delay, float(lg), fractional_delay,
                                                       periods=PERIODS)
    return ok
