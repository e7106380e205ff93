"""Exact quantization limit cycles of a sampled virtual wall (periodic-orbit search).

The quantizer describing function (:func:`~stabkit.analysis.describing.quantizer_df`,
Gelb & Vander Velde 1968, sec. 2.3) keeps the first harmonic only; for cycles
of a few counts it misses orbits (the wall loop of the analyses/ devices
sustains 3-4 count cycles it does not predict). This module finds the cycles
of the sampled loop itself, with no harmonic approximation, by the
consistency method for sampled relay and quantizer feedback (Tsypkin 1984,
*Relay Control Systems*, ch. 5-6, the periodic regimes of pulse relay
systems; Gonçalves, Megretski & Dahleh 2001, "Global stability of relay feedback systems", IEEE TAC, periodic
orbits of relay feedback): assume the encoder's periodic reading, solve the
linear periodic steady state exactly, keep the assumption when every sample's
true position rounds to the assumed count.

The loop is the one the simulator integrates
(:class:`~stabkit.models.plant.LinearPlant`, discretised once)::

    x[n+1] = Phi x[n] + G0 w[n] + G1 w[n-1],   w[n] = u[n - d],
    c[n]   = floor(theta[n]/q + 1/2)                (rounding encoder)
    u[n]   = clip(-(K q c[n] + B q (c[n] - c[n-1]) / T), -tau_max, tau_max)

(paper eq. 1 with the quantized position, the backward-difference velocity
of the simulator's ``sense``). The plant has no spring (``k = 0``), so theta
is an integrator of the other states: for a periodic reading c of period N
the states but theta have one periodic solution, theta's increments follow
from them, and theta is periodic only when they sum to zero; its offset
theta0 is then free, and the reading is consistent for theta0 in the
intersection of N intervals (one per sample). A consistent orbit with an
interval of non-zero width is Lyapunov stable (a perturbation keeping every
reading decays in velocity and shifts theta0 within the interval), so unlike
the describing function's alternation there are no unstable cycles to bound
the basins: which cycle a release ends on is found by iterating the same map
(:func:`release_orbit`) and verified by the periodic solve.

Bounds (stated in every result): :func:`symmetric_orbits` searches the
half-wave symmetric readings ``c[n + N/2] = -c[n]`` reached by re-quantizing
the exact periodic response from quantized sinusoids, for even periods N in
a band around the linear loop's phase crossover and amplitudes up to
``max_counts``; :func:`release_orbit` iterates at most ``n_samples`` samples
and recognises periods up to ``max_period``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

from .._checks import as_float, positive, positive_int
from ..errors import InputError
from ..models.plant import LinearPlant
from ._result import Result

__all__ = ["QuantizerOrbit", "SampledWall", "sampled_wall", "periodic_orbit", "release_orbit", "symmetric_orbits"]


@dataclasses.dataclass(frozen=True)
class SampledWall:
    """The sampled wall loop with the rounding encoder (module docstring).

    Attributes
    ----------
    Phi : ndarray, shape (n, n)
        State transition over one sample, state ``[theta, omega(, tau_m)]``.
    G0, G1 : ndarray, shape (n,)
        Input columns of the held command and of the previous one (fractional delay).
    T, K, B, q : float
        Sampling period [s], wall stiffness and damping, encoder quantum [rad].
    delay : int
        Whole samples of delay d.
    tau_max : float
        Motor saturation [N m] (inf: none).
    """

    Phi: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    T: float
    K: float
    B: float
    q: float
    delay: int
    tau_max: float

    def torque(self, c: np.ndarray, c_prev: np.ndarray) -> np.ndarray:
        """Held command ``u`` of readings ``c`` after ``c_prev`` (paper eq. 1, saturated).

        Parameters
        ----------
        c, c_prev : ndarray
            Encoder readings [counts] at this sample and the previous one.

        Returns
        -------
        ndarray
            ``clip(-(K q c + B q (c - c_prev)/T), -tau_max, tau_max)`` [N m].
        """
        u = -(self.K * self.q * c + self.B * self.q * (c - c_prev) / self.T)
        return np.clip(u, -self.tau_max, self.tau_max)


def sampled_wall(plant: LinearPlant, K: float, B: float, q: float, tau_max: float | None = None) -> SampledWall:
    """Discretise the wall loop once (:meth:`~stabkit.models.plant.LinearPlant.discrete`).

    Parameters
    ----------
    plant : LinearPlant
        The device (no spring on the shaft, ``k = 0``; no velocity filter).
    K, B : float
        Wall stiffness [N m/rad] and damping [N m s/rad].
    q : float
        Encoder quantum [rad].
    tau_max : float, optional
        Motor saturation [N m] (None: none).

    Returns
    -------
    SampledWall
    """
    if not isinstance(plant, LinearPlant):
        raise InputError("plant", f"expected a LinearPlant, got {type(plant).__name__}")
    if plant.k != 0.0 or plant.velocity_filter_hz is not None:
        raise InputError("plant", "the orbit search needs k = 0 and no velocity filter (theta an integrator)")
    if plant.b <= 0.0:
        raise InputError("b", "the orbit search needs b > 0 (a periodic velocity needs a damped mode)")
    Phi, G0, G1 = plant.discrete()
    tm = math.inf if tau_max is None else positive("tau_max", tau_max)
    return SampledWall(Phi, G0, G1, plant.T, as_float("K", K), as_float("B", B), positive("q", q), plant.delay, tm)


@dataclasses.dataclass(frozen=True)
class QuantizerOrbit(Result):
    """One exact periodic orbit of the sampled wall with a rounding encoder.

    Attributes
    ----------
    counts : tuple of int
        One period of the encoder reading [counts].
    period_samples : int
        N.
    n_oscillations : int
        Upward crossings of theta's mean per period (an orbit may hold several swings).
    frequency_hz, omega : float
        ``n_oscillations / (N T)`` [Hz], [rad/s] (0 at rest).
    amplitude : float
        First harmonic of theta at that frequency over one period [rad]
        (what :func:`~stabkit.validation.cycle_measure.measure_oscillation` measures).
    peak : float
        Half the peak-to-peak of theta [rad].
    offset_low, offset_high : float
        Offsets theta0 for which the reading is consistent [rad] (theta below is for their middle).
    margin : float
        Half the interval's width [rad]: how far theta stays from a count edge.
    theta : ndarray
        theta at the N samples of one period [rad].
    symmetric : bool
        ``c[n + N/2] = -c[n]``.
    """

    counts: tuple
    period_samples: int
    n_oscillations: int
    frequency_hz: float
    omega: float
    amplitude: float
    peak: float
    offset_low: float
    offset_high: float
    margin: float
    theta: np.ndarray
    symmetric: bool

    _units = {"frequency_hz": "Hz", "omega": "rad/s", "amplitude": "rad", "peak": "rad", "offset_low": "rad",
              "offset_high": "rad", "margin": "rad"}


def _increments(sw: SampledWall, c: np.ndarray) -> np.ndarray:
    """theta[n+1] - theta[n] over one period of the periodic reading c (the other states periodic)."""
    N = c.size
    w = np.roll(sw.torque(c.astype(float), np.roll(c, 1).astype(float)), sw.delay)  # w[n] = u[n - d]
    w1 = np.roll(w, 1)
    P, g0, g1 = sw.Phi[1:, 1:], sw.G0[1:], sw.G1[1:]
    drive = np.outer(w, g0) + np.outer(w1, g1)  # row n: input of step n -> n+1
    # periodic z: (I - P^N) z0 = sum_n P^{N-1-n} drive[n]
    acc = np.zeros(P.shape[0])
    for n in range(N):
        acc = P @ acc + drive[n]
    z = np.empty((N, P.shape[0]))
    z[0] = np.linalg.solve(np.eye(P.shape[0]) - np.linalg.matrix_power(P, N), acc)
    for n in range(N - 1):
        z[n + 1] = P @ z[n] + drive[n]
    return z @ sw.Phi[0, 1:] + w * sw.G0[0] + w1 * sw.G1[0]


def periodic_orbit(sw: SampledWall, counts: Sequence[int]) -> QuantizerOrbit | None:
    """The exact periodic orbit with this periodic reading, or None when it is not consistent.

    Parameters
    ----------
    sw : SampledWall
    counts : sequence of int
        One period of the reading (rotations of one orbit give the same orbit).

    Returns
    -------
    QuantizerOrbit or None
        None when theta drifts (its increments do not sum to zero) or no
        offset makes every sample round to its count.
    """
    c = np.asarray(counts, dtype=np.int64).ravel()
    if c.size < 1:
        raise InputError("counts", "expected at least one count")
    N, q = c.size, sw.q
    dth = _increments(sw, c)
    if abs(dth.sum()) > 1e-9 * max(np.abs(dth).sum(), 1e-300) + 1e-12 * q:
        return None
    p = np.concatenate([[0.0], np.cumsum(dth[:-1])])
    lo, hi = float(np.max(q * (c - 0.5) - p)), float(np.min(q * (c + 0.5) - p))
    if not lo < hi:
        return None
    theta = p + 0.5 * (lo + hi)
    return _orbit(sw, c, theta, lo, hi)


def _orbit(sw: SampledWall, c: np.ndarray, theta: np.ndarray, lo: float, hi: float) -> QuantizerOrbit:
    N = c.size
    x = theta - theta.mean()
    k = int(np.count_nonzero((x < 0) & (np.roll(x, -1) >= 0))) if np.ptp(theta) > 0 else 0
    w = 2 * math.pi * k / (N * sw.T)
    amp = 2.0 * abs(np.sum(x * np.exp(-1j * w * np.arange(N) * sw.T))) / N if k else 0.0
    sym = N % 2 == 0 and bool(np.all(np.roll(c, N // 2) == -c))
    return QuantizerOrbit(counts=tuple(int(v) for v in c), period_samples=N, n_oscillations=k,
                          frequency_hz=w / (2 * math.pi), omega=w, amplitude=float(amp),
                          peak=float(np.ptp(theta) / 2), offset_low=lo, offset_high=hi, margin=0.5 * (hi - lo),
                          theta=theta, symmetric=sym)


def _periodic_tail(c: np.ndarray, max_period: int, window: int) -> int:
    """Smallest N <= max_period with which the last ``window`` readings repeat (0: none)."""
    t = c[-window:]
    for N in range(1, min(max_period, window // 2) + 1):
        if np.array_equal(t[N:], t[:-N]):
            return N
    return 0


def release_orbit(sw: SampledWall, theta0: Any, n_samples: int, *, max_period: int = 10_000,
                  repeats: int = 4) -> list[QuantizerOrbit | None]:
    """The exact orbit each release at rest ends on, by iterating the sampled map.

    From rest at ``theta0`` (empty delay line, velocity estimate 0 at the
    first sample, as the simulator starts) the map of the module docstring
    is iterated ``n_samples`` samples; the last quarter of the readings must
    repeat with a period N <= ``max_period`` (at least ``repeats`` times), and that period must be a
    consistent orbit (:func:`periodic_orbit`); the rest orbit (N = 1, count
    0) has amplitude 0.

    Parameters
    ----------
    sw : SampledWall
    theta0 : array_like
        Release positions [rad].
    n_samples : int
        Samples iterated (the bound on the transient).
    max_period, repeats : int
        Longest period recognised; the last quarter of the readings must
        repeat with it and hold at least ``repeats`` periods.

    Returns
    -------
    list of QuantizerOrbit or None
        None: no periodic reading within the bounds, or not a consistent orbit.
    """
    th0 = np.atleast_1d(np.asarray(theta0, dtype=float))
    n_samples = positive_int("n_samples", n_samples)
    max_period, repeats = positive_int("max_period", max_period), positive_int("repeats", repeats)
    m = th0.size
    window = max(n_samples // 4, 1)
    if window < repeats * max_period:
        max_period = window // repeats
    counts = _iterate(sw, th0, n_samples)
    out: list[QuantizerOrbit | None] = []
    for i in range(m):
        N = _periodic_tail(counts[:, i], max_period, window)
        out.append(periodic_orbit(sw, counts[-N:, i]) if N else None)
    return out


def _iterate(sw: SampledWall, th0: np.ndarray, n_samples: int) -> np.ndarray:
    """Readings [counts] of the sampled map from rest at ``th0``, shape (n_samples, releases).

    Scalar arithmetic (a 2- or 3-state loop: numpy's per-call cost would dominate).
    """
    n = sw.Phi.shape[0]
    P = np.zeros((3, 3))
    P[:n, :n] = sw.Phi
    g0, g1 = np.zeros(3), np.zeros(3)
    g0[:n], g1[:n] = sw.G0, sw.G1
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = P.tolist()
    (a0, a1, a2), (b0, b1, b2) = g0.tolist(), g1.tolist()
    d, q, qinv, tm = sw.delay, sw.q, 1.0 / sw.q, sw.tau_max
    kq, bq = -sw.K * q, -sw.B * q / sw.T
    counts = np.empty((n_samples, th0.size), dtype=np.int64)
    floor = math.floor
    for i, t0 in enumerate(th0.tolist()):
        x0, x1, x2, w_prev = t0, 0.0, 0.0, 0.0
        c_prev = floor(t0 * qinv + 0.5)
        line = [0.0] * (d + 1)  # circular: u[n - j] at line[(n - j) % (d + 1)]
        col = [0] * n_samples
        for k in range(n_samples):
            c = floor(x0 * qinv + 0.5)
            col[k] = c
            u = kq * c + bq * (c - c_prev)
            line[k % (d + 1)] = tm if u > tm else (-tm if u < -tm else u)
            w = line[(k - d) % (d + 1)]
            x0, x1, x2 = (p00 * x0 + p01 * x1 + p02 * x2 + a0 * w + b0 * w_prev,
                          p10 * x0 + p11 * x1 + p12 * x2 + a1 * w + b1 * w_prev,
                          p20 * x0 + p21 * x1 + p22 * x2 + a2 * w + b2 * w_prev)
            c_prev, w_prev = c, w
        counts[:, i] = col
    return counts


def _root_response(sw: SampledWall, N: int) -> np.ndarray:
    """``theta/u`` at the N-th roots of unity, the delays included (0 at z = 1, the integrator)."""
    z = np.exp(2j * np.pi * np.arange(N) / N)
    n = sw.Phi.shape[0]
    G = np.zeros(N, dtype=complex)
    for k in range(1, N):
        col = np.linalg.solve(z[k] * np.eye(n) - sw.Phi, sw.G0 + sw.G1 / z[k])
        G[k] = col[0] * z[k] ** (-sw.delay)
    return G


def symmetric_orbits(sw: SampledWall, periods: Sequence[int], max_counts: float, *, n_amplitudes: int = 120,
                     n_phases: int = 4, max_iter: int = 40) -> tuple[QuantizerOrbit, ...]:
    """Half-wave symmetric orbits ``c[n + N/2] = -c[n]``, found by re-quantizing the periodic response.

    For each even period N of ``periods`` the candidate readings
    ``round(A sin(2 pi (n + phi)/N)/q)`` (``n_amplitudes`` amplitudes A up to
    ``max_counts`` q, ``n_phases`` phases phi in [0, 1) sample) are mapped
    ``c -> round(theta(c)/q)``, theta(c) the exact zero-mean periodic
    response (only odd harmonics: the integrator does not enter), until
    ``c`` repeats (at most ``max_iter`` times). Its fixed points are the
    symmetric orbits with theta0 = 0; each is confirmed by
    :func:`periodic_orbit` (a second, time-domain solve). The search is
    bounded: periods outside ``periods``, readings above ``max_counts``
    and orbits no candidate iterates to are not found.

    Parameters
    ----------
    sw : SampledWall
    periods : sequence of int
        Periods to search [samples]; odd ones are skipped (no half-wave symmetry).
    max_counts : float
        Largest candidate amplitude [counts].
    n_amplitudes, n_phases, max_iter : int
        Size of the candidate set and iteration bound.

    Returns
    -------
    tuple of QuantizerOrbit
        Distinct orbits (rotations merged), by amplitude.
    """
    mc = positive("max_counts", max_counts)
    n_amplitudes, n_phases = positive_int("n_amplitudes", n_amplitudes), positive_int("n_phases", n_phases)
    max_iter = positive_int("max_iter", max_iter)
    found: dict[tuple, QuantizerOrbit] = {}
    for N in sorted({positive_int("periods", p) for p in periods}):
        if N % 2:
            continue
        G = _root_response(sw, N)
        A = np.linspace(0.5, mc, n_amplitudes)[:, None, None]
        ph = (np.arange(n_phases) / n_phases)[None, :, None]
        c = np.floor(A * np.sin(2 * np.pi * (np.arange(N) + ph) / N) + 0.5).reshape(-1, N)
        c = np.unique(c, axis=0)
        for _ in range(max_iter):
            u = sw.torque(c, np.roll(c, 1, axis=1))
            th = np.fft.ifft(G * np.fft.fft(u, axis=1), axis=1).real
            new = np.floor(th / sw.q + 0.5)
            fixed = np.all(new == c, axis=1)
            for row in c[fixed]:
                _keep(found, sw, row)
            c = np.unique(new[~fixed], axis=0)
            if not c.size:
                break
    return tuple(sorted(found.values(), key=lambda o: (o.amplitude, o.period_samples)))


def _keep(found: dict, sw: SampledWall, row: np.ndarray) -> None:
    """Add the orbit of reading ``row`` under its smallest rotation, if it is consistent and not zero."""
    r = row.astype(np.int64)
    if not np.any(r):
        return
    key = min(tuple(np.roll(r, -s)) for s in range(r.size))
    if key in found:
        return
    orb = periodic_orbit(sw, key)
    if orb is not None:
        found[key] = orb
