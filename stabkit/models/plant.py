"""The device's linear part, one model for the analyses and the simulator.

Continuous time, state ``x = [theta, omega, tau_m]`` (``tau_m`` only with a
current loop)::

    d theta = omega
    d omega = (-k theta - c omega + tau_m) / M
    d tau_m = a (u - tau_m)            (current loop, a = 1 / current_lag)

with ``M = J + m_h`` (device plus a linear passive operator's mass),
``c = b + b_h + viscous`` (the mechanism's damping, the operator's and the
brake's always-on viscous drag) and ``k = k_h`` (the operator's grip). Without
a current loop ``tau_m = u`` (an ideal torque source) and the state is
``[theta, omega]``. The simulator integrates exactly these rows
(:func:`mechanical_matrices` is what :mod:`stabkit.simulation.linear` embeds in
its augmented matrix), so analysis and simulation cannot drift apart.

Sampling (period T, zero-order hold). The command ``u[n]`` computed at sample n
reaches the motor ``d T + t_f`` later (``delay`` whole samples plus a
``fractional_delay`` t_f in [0, T)); over one sample the motor holds the older
command for t_f and the newer for T - t_f, so (Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, sec. 4.3.4)::

    x[n+1] = Phi x[n] + G0 w[n] + G1 w[n-1],     w[n] = u[n - d]
    Phi = e^{A T},  G0 = int_0^{T - t_f} e^{A s} ds Bu,
    G1 = e^{A (T - t_f)} int_0^{t_f} e^{A s} ds Bu.

The controller sees ``theta[n]`` (before quantization) and estimates velocity
by a backward difference, low-passed where the scenario sets
``velocity_filter_hz`` (the simulator's ``a_f = exp(-2 pi f T)``)::

    v[n] = a_f v[n-1] + (1 - a_f) (theta[n] - theta[n-1]) / T,
    V(z) = (1 - a_f) (z - 1) / (T (z - a_f)).

The virtual wall of the paper's eq. (1), ``u = -(K theta + B v)``, closes the
loop; its characteristic polynomial is affine in K (:meth:`LinearPlant.wall_polys`).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import scipy.linalg

from .._checks import nonnegative, nonnegative_int, positive
from ..errors import InputError

__all__ = ["LinearPlant", "mechanical_matrices"]


def mechanical_matrices(M, c, k, a) -> tuple[np.ndarray, np.ndarray]:
    """Batched rows of the linear device, state ``[theta, omega, tau_m]``.

    Parameters
    ----------
    M, c, k, a : array_like, shape (n,)
        Total inertia [kg m^2], total viscous damping [N m s/rad], stiffness on
        the shaft [N m/rad], current-loop rate 1/lag [1/s] (0: ideal torque
        source; the ``tau_m`` row is then zero and ``tau_m`` is set to the
        command by whoever holds it).

    Returns
    -------
    A : ndarray, shape (n, 3, 3)
        ``dx/dt = A x + Bu u``.
    Bu : ndarray, shape (n, 3)
        Input column of the motor command ``u``: ``[0, 0, a]``.
    """
    M, c, k, a = (np.asarray(v, dtype=float) for v in (M, c, k, a))
    n = M.shape[0]
    A = np.zeros((n, 3, 3))
    A[:, 0, 1] = 1.0
    A[:, 1, 0] = -k / M
    A[:, 1, 1] = -c / M
    A[:, 1, 2] = 1.0 / M
    A[:, 2, 2] = -a
    Bu = np.zeros((n, 3))
    Bu[:, 2] = a
    return A, Bu


def _held_input_integrals(A: np.ndarray, Bu: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A t}, int_0^t e^{A s} ds Bu)`` by one block exponential (Van Loan 1978)."""
    n = A.shape[0]
    blk = np.zeros((n + 1, n + 1))
    blk[:n, :n] = A
    blk[:n, n] = Bu
    E = scipy.linalg.expm(blk * t)
    return E[:n, :n], E[:n, n]


@dataclasses.dataclass(frozen=True)
class LinearPlant:
    """The sampled linear device as the simulator integrates it.

    Parameters
    ----------
    J : float
        Total inertia [kg m^2] (device plus operator mass).
    b : float
        Total viscous damping [N m s/rad] (device ``b``, the brake's always-on
        ``viscous`` drag, the operator's ``b_h``).
    T : float
        Sampling period [s].
    k : float
        Stiffness on the shaft [N m/rad] (the operator's ``k_h``).
    current_lag : float
        Time constant of the current loop [s] (0: ideal torque source).
    delay : int
        Whole samples of computational delay d.
    fractional_delay : float
        Computational delay below one sample [s], 0 <= t_f < T.
    velocity_filter_hz : float or None
        Cut-off of the first-order low-pass on the velocity estimate.
    """

    J: float
    b: float
    T: float
    k: float = 0.0
    current_lag: float = 0.0
    delay: int = 0
    fractional_delay: float = 0.0
    velocity_filter_hz: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "J", positive("J", self.J))
        object.__setattr__(self, "b", nonnegative("b", self.b))
        object.__setattr__(self, "T", positive("T", self.T))
        object.__setattr__(self, "k", nonnegative("k", self.k))
        object.__setattr__(self, "current_lag", nonnegative("current_lag", self.current_lag))
        object.__setattr__(self, "delay", nonnegative_int("delay", self.delay))
        fd = nonnegative("fractional_delay", self.fractional_delay)
        if fd >= self.T:
            raise InputError("fractional_delay", f"must be below one sample T = {self.T:g} s, got {fd:g} s")
        object.__setattr__(self, "fractional_delay", fd)
        if self.velocity_filter_hz is not None:
            object.__setattr__(self, "velocity_filter_hz", positive("velocity_filter_hz", self.velocity_filter_hz))

    # ------------------------------------------------------------------ building

    @classmethod
    def of(cls, device: Any, motor: Any = None, brake: Any = None, operator: Any = None,
           velocity_filter_hz: float | None = None, **overrides: Any) -> "LinearPlant":
        """The plant of a device with its actuators and a linear operator.

        Parameters
        ----------
        device : Device
            J, b, T, delay, fractional_delay.
        motor : Motor or None
            Its ``current_lag``.
        brake : Brake or None
            Its always-on ``viscous`` drag adds to the damping (its ``residual``
            is Coulomb-like and stays out of the linear model).
        operator : object or None
            ``m_h``, ``b_h``, ``k_h`` attributes where present (an
            :class:`~stabkit.models.operator.ImpedanceOperator`), else none.
        velocity_filter_hz : float or None
            The scenario's velocity filter.
        **overrides
            Fields to replace (e.g. ``delay=2`` to analyse another delay).

        Returns
        -------
        LinearPlant
        """
        m_h, b_h, k_h = (float(getattr(operator, n, 0.0) or 0.0) for n in ("m_h", "b_h", "k_h"))
        fields = dict(
            J=device.J + m_h, b=device.b + b_h + (brake.viscous if brake is not None else 0.0), T=device.T,
            k=k_h, current_lag=motor.current_lag if motor is not None else 0.0, delay=device.delay,
            fractional_delay=getattr(device, "fractional_delay", 0.0), velocity_filter_hz=velocity_filter_hz)
        fields.update(overrides)
        return cls(**fields)

    @property
    def is_ideal(self) -> bool:
        """No current loop, no fractional delay, no velocity filter: the paper's loop."""
        return self.current_lag == 0.0 and self.fractional_delay == 0.0 and self.velocity_filter_hz is None

    @property
    def total_delay(self) -> float:
        """``delay * T + fractional_delay`` [s]."""
        return self.delay * self.T + self.fractional_delay

    @property
    def filter_pole(self) -> float:
        """``a_f = exp(-2 pi f T)`` of the velocity filter (0: none), as the simulator computes it."""
        f = self.velocity_filter_hz
        return math.exp(-2 * math.pi * f * self.T) if f else 0.0

    def describe(self) -> str:
        """One line naming what the model includes beyond the paper's ideal loop.

        Returns
        -------
        str
            E.g. ``"d = 2, current loop 0.0001 s"``.
        """
        parts = [f"d = {self.delay}"]
        if self.fractional_delay:
            parts.append(f"fractional delay {self.fractional_delay:.4g} s")
        if self.current_lag:
            parts.append(f"current loop {self.current_lag:.4g} s")
        if self.velocity_filter_hz:
            parts.append(f"velocity filter {self.velocity_filter_hz:.4g} Hz")
        return ", ".join(parts)

    # ------------------------------------------------------------------ models

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, Bu, C)``: ``dx/dt = A x + Bu u``, ``theta = C x``.

        State ``[theta, omega, tau_m]`` with a current loop, ``[theta, omega]``
        without (then ``Bu = [0, 1/J]``).

        Returns
        -------
        A : ndarray, shape (n, n)
        Bu, C : ndarray, shape (n,)
        """
        a = 1.0 / self.current_lag if self.current_lag else 0.0
        A3, B3 = mechanical_matrices([self.J], [self.b], [self.k], [a])
        A, Bu = A3[0], B3[0]
        if not self.current_lag:
            A, Bu = A[:2, :2], A[:2, 2].copy()
        C = np.zeros(A.shape[0])
        C[0] = 1.0
        return A, Bu, C

    def discrete(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Phi, G0, G1)`` of ``x[n+1] = Phi x[n] + G0 w[n] + G1 w[n-1]`` (module docstring).

        Returns
        -------
        Phi : ndarray, shape (n, n)
        G0, G1 : ndarray, shape (n,)
            ``G1 = 0`` without a fractional delay.
        """
        A, Bu, _ = self.continuous()
        t0 = self.T - self.fractional_delay
        E0, I0 = _held_input_integrals(A, Bu, t0)
        if not self.fractional_delay:
            return E0, I0, np.zeros_like(I0)
        E1, I1 = _held_input_integrals(A, Bu, self.fractional_delay)
        return E0 @ E1, I0, E0 @ I1

    def transfer(self) -> tuple[np.ndarray, np.ndarray]:
        """``G(z) = num/den`` from the command ``u[n]`` to ``theta[n]``, delays included.

        Descending powers of z, ``den`` monic. The poles are ``e^{lambda T}`` of
        the continuous eigenvalues (exact), times ``z^d`` (and ``z`` more with a
        fractional delay); the numerator follows from the Markov parameters
        ``h_j = C Phi^{j-1} (G0 + G1 z^{-1})``, so no subtraction of nearly equal
        polynomials is involved.

        Returns
        -------
        num, den : ndarray
            Coefficients [rad/(N m)] and the monic denominator.
        """
        A, _, C = self.continuous()
        Phi, G0, G1 = self.discrete()
        n = A.shape[0]
        lam = np.linalg.eigvals(A)
        den = np.real_if_close(np.poly(np.exp(lam * self.T)), tol=1e6).real
        # impulse response of C (zI - Phi)^{-1} (G0 + G1/z): h[j], j = 1 .. n + 1
        h = np.zeros(n + 2)
        x0, x1 = G0.copy(), G1.copy()
        for j in range(1, n + 2):
            h[j] = C @ x0 + (C @ np.linalg.matrix_power(Phi, j - 2) @ x1 if j >= 2 else 0.0)
            x0 = Phi @ x0
        # with the extra z of the fractional delay: G = N(z) / (z den(z)), N of degree <= n
        full = np.concatenate([den, [0.0]]) if self.fractional_delay else den
        m = full.size - 1
        num = np.array([sum(full[i] * h[j - i] for i in range(j)) for j in range(1, m + 1)])
        den_total = np.concatenate([full, np.zeros(self.delay)])
        return num, den_total

    def velocity_estimator(self) -> tuple[np.ndarray, np.ndarray]:
        """``V(z) = num/den`` of the controller's velocity estimate (module docstring).

        Returns
        -------
        num, den : ndarray
            Descending powers of z; ``num`` in 1/s.
        """
        af = self.filter_pole
        if self.velocity_filter_hz:
            return np.array([1.0 - af, -(1.0 - af)]) / self.T, np.array([1.0, -af])
        return np.array([1.0, -1.0]) / self.T, np.array([1.0, 0.0])

    def wall_polys(self, B: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A, C)`` with the closed-loop characteristic polynomial ``A + K C``.

        The wall ``u = -(K theta + B v)`` (paper eq. 1 with the estimate V(z)):
        ``chi = den_G den_V + num_G (B num_V + K den_V)``, normalised monic.

        Parameters
        ----------
        B : float
            Virtual damping [N m s/rad].

        Returns
        -------
        A, C : ndarray
            Same length, descending powers of z.
        """
        num_g, den_g = self.transfer()
        num_v, den_v = self.velocity_estimator()
        A = np.polyadd(np.polymul(den_g, den_v), B * np.polymul(num_g, num_v))
        C = np.polymul(num_g, den_v)
        C = np.concatenate([np.zeros(A.size - C.size), C])
        lead = A[0]
        return A / lead, C / lead

    def frequency_response(self, theta: Any) -> np.ndarray:
        """``G(e^{j theta})`` of :meth:`transfer`.

        Parameters
        ----------
        theta : array_like
            Angles [rad/sample].

        Returns
        -------
        ndarray of complex
            [rad/(N m)].
        """
        num, den = self.transfer()
        z = np.exp(1j * np.asarray(theta, dtype=float))
        return np.polyval(num, z) / np.polyval(den, z)
