"""Limit cycles by harmonic balance (describing functions).

A loop made of a linear part L and one nonlinearity N, with negative
feedback (the nonlinearity's output u, its input ``e = -L u``), sustains an
oscillation ``e = A sin(wt)`` when (Gelb & Vander Velde 1968, ch. 1-2)

    1 + N(A) L(jw) = 0,  i.e.  L(jw) = -1/N(A).

For a sampled loop L is evaluated on the unit circle, ``L(e^{jwT})`` for
``0 < w < pi/T`` (paper sec. 2: ``1 + H(e^{jwT}) G(jw) = 0``); the plant under
a zero-order hold is its ZOH discretisation ``G_d(z)`` (exact at the sampling
instants). Do not use ``control.describing_function_response`` on a
discrete-time system: in python-control 0.10.2 it takes the imaginary part
of the contour point ``e^{jwT}`` (``sin wT``) as the frequency and evaluates
the system at ``z = jw`` when refining (tested in ``tests/test_describing.py``).

Solutions
---------
* N real (memoryless, single-valued: quantizers, saturation, dead-zone
  relay): the phase crossovers ``Im L(w) = 0`` are bracketed on a grid and
  solved with ``brentq``; then every A with ``N(A) = -1/L(w*)`` is bracketed
  on an amplitude grid and solved with ``brentq`` (a non-monotone N, e.g. a
  quantizer, gives several A per crossover).
* N complex (hysteresis, Coulomb friction as a position element): the
  polylines ``L(w)`` and ``-1/N(A)`` are intersected segment by segment and
  each intersection refined by ``scipy.optimize.root`` on
  ``1 + N(A) L(w) = 0`` in ``(ln A, ln w)``.

Stability (Loeb criterion; Gelb & Vander Velde 1968, sec. 1.6): perturbing the
amplitude, the root ``s = sigma + jw`` of ``1 + N(A) L(s) = 0`` moves by
``ds/dA = j C_A / L_w`` with ``C_A = d(-1/N)/dA`` and ``L_w = dL/dw``
(``dL/ds = -j dL/dw`` on the axis; also on the unit circle since
``L(e^{sT})`` is analytic in s). The cycle is stable when a larger amplitude
decays (``d sigma/dA < 0``):

    stable  <=>  Im( C_A * conj(L_w) ) > 0,

i.e. walking along -1/N(A) with increasing A, the curve crosses the Nyquist
locus from its right to its left (from the encircled side to the outside).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Mapping

import numpy as np
from scipy import optimize

from .._checks import as_float, nonnegative, positive, positive_int
from ._delay import delay_samples
from ..errors import InputError
from ..models.plant import LinearPlant
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result
from .describing import describing_function
from .transfer import as_tf, unit_circle_response, wall_tf

__all__ = [
    "LoopModel",
    "LimitCycle",
    "LimitCycleResult",
    "predict_limit_cycles",
    "wall_loop",
    "wall_quantization_loop",
    "wall_saturation_loop",
    "wall_coulomb_loop",
    "actuator_response",
]


# --------------------------------------------------------------------------- loops
@dataclasses.dataclass(frozen=True)
class LoopModel:
    """Linear part ``L(w)`` of a loop closed through one nonlinearity.

    Calling the object returns ``L`` at the frequencies given [rad/s].

    Attributes
    ----------
    response : callable
        ``omega -> L`` (complex array).
    T : float or None
        Sampling period [s] (None: continuous); frequencies are limited to pi/T.
    nonlinearity : str or None
        Kind for :func:`~stabkit.analysis.describing.describing_function`.
    params : mapping
        Its parameters.
    input_name : str
        Signal at the nonlinearity's input (what the amplitude A measures).
    description : str
        One line for reports.
    system : control.TransferFunction or None
        The same L as a rational transfer function when it is one (dt = T).
    theta_per_output : callable or None
        ``omega -> theta/u``: position per unit of the nonlinearity's output,
        to express a cycle's amplitude as a position amplitude.
    """

    response: Callable[[np.ndarray], np.ndarray]
    T: float | None
    nonlinearity: str | None = None
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    input_name: str = "e"
    description: str = ""
    system: Any = None
    theta_per_output: Callable[[np.ndarray], np.ndarray] | None = None

    def __call__(self, omega: Any) -> np.ndarray:
        return np.asarray(self.response(np.asarray(omega, dtype=float)), dtype=complex)

    def frd(self, omega: Any) -> Any:
        """The response as a ``control.FrequencyResponseData`` at ``omega`` [rad/s].

        Parameters
        ----------
        omega : array_like
            Frequencies [rad/s], 1-D (python-control wants them ascending).

        Returns
        -------
        control.FrequencyResponseData
            ``L(omega)`` (complex) at ``omega``, with ``dt = T`` for a sampled
            loop (0, continuous time, when ``T`` is None), as ``system`` has.
        """
        import control

        w = np.asarray(omega, dtype=float)
        # without dt python-control would mark a sampled loop continuous (dt = 0)
        return control.frd(self(w), w, dt=0 if self.T is None else self.T)


def _plant(J: float, b: float, T: float, current_lag: float = 0.0, fractional_delay: float = 0.0):
    """``(P(s), num_d, den_d)``: the device and its sampled form, command to theta.

    With a current loop or a fractional delay the sampled form is that of
    :class:`~stabkit.models.plant.LinearPlant` (the model the simulator
    integrates); without, python-control's ZOH equivalent of ``1/(J s^2 + b s)``.
    """
    import control

    P = control.tf([1.0], [J, b, 0.0])
    if current_lag or fractional_delay:
        num, den = LinearPlant(J=J, b=b, T=T, current_lag=current_lag, fractional_delay=fractional_delay).transfer()
        return P, num, den
    Pd = control.sample_system(P, T, method="zoh")
    return P, np.asarray(Pd.num[0][0], float), np.asarray(Pd.den[0][0], float)


def actuator_response(omega: Any, current_lag: float = 0.0, fractional_delay: float = 0.0) -> np.ndarray:
    """Held command to shaft torque at the fundamental, beyond the hold: ``e^{-jw t_f}/(1 + jw lag)``.

    Parameters
    ----------
    omega : array_like
        Frequencies [rad/s].
    current_lag : float
        Time constant of the current loop [s].
    fractional_delay : float
        Computational delay below one sample [s].

    Returns
    -------
    ndarray of complex
    """
    s = 1j * np.asarray(omega, dtype=float)
    return np.exp(-s * fractional_delay) / (1.0 + s * current_lag)


def _actuator_text(current_lag: float, fractional_delay: float) -> str:
    return ((f", current loop {current_lag:g} s" if current_lag else "")
            + (f", fractional delay {fractional_delay:g} s" if fractional_delay else ""))


def _check_device(J: Any, b: Any, T: Any, K: Any, B: Any, delay: Any):
    return (
        positive("J", J),
        nonnegative("b", b),
        positive("T", T),
        as_float("K", K),
        as_float("B", B),
        delay_samples(delay),
    )


def wall_loop(J: float, b: float, T: float, K: float, B: float = 0.0, delay: int = 0, *,
              current_lag: float = 0.0, fractional_delay: float = 0.0) -> LoopModel:
    """Open loop ``L(z) = H(z) G_d(z)`` of a virtual wall on the device.

    ``H = z^{-d}(K + B(1 - z^{-1})/T)`` (:func:`~stabkit.analysis.transfer.wall_tf`,
    paper eq. 1) and ``G_d`` the ZOH discretisation of ``1/(J s^2 + b s)``
    (Gil et al. 2004; Diolaiti et al. 2006), with the motor's current loop
    and a fractional-sample delay where given (``current_lag``,
    ``fractional_delay`` [s]; :class:`~stabkit.models.plant.LinearPlant`).
    ``1 + L(e^{jwT}) = 0`` is the linear loop of the paper's sec. 2 with no
    operator (Z0 = 0).

    Parameters
    ----------
    J, b, T : float
        Device inertia [kg m^2] > 0, viscous damping [N m s/rad] >= 0 and
        sampling period [s] > 0.
    K, B : float
        Wall stiffness [N m/rad] and damping [N m s/rad] (any sign).
    delay : int
        Computational delay d [samples], >= 0.
    current_lag, fractional_delay : float
        The motor's current-loop time constant [s] (0: ideal torque source)
        and a computational delay below one sample [s], 0 <= value < T.

    Returns
    -------
    LoopModel
        With ``system`` the discrete transfer function (dt = T) and no
        nonlinearity attached; its input is the angle theta [rad].

    Raises
    ------
    InputError
        A device or wall parameter out of range.

    Examples
    --------
    Closing the bench's loop at K = 20 N m/rad gives the poles of
    :func:`~stabkit.analysis.stability.closed_loop_poles`:

    >>> import control
    >>> from stabkit.analysis.stability import closed_loop_poles
    >>> L = wall_loop(J=1e-4, b=2.5e-3, T=2e-4, K=20.0)
    >>> p_loop = np.sort_complex(control.poles(control.feedback(L.system, 1)))
    >>> p_chi = np.sort_complex(closed_loop_poles(1e-4, 2.5e-3, 2e-4, 20.0))
    >>> bool(np.allclose(p_loop, p_chi, atol=1e-9))
    True
    """
    import control

    J, b, T, K, B, d = _check_device(J, b, T, K, B, delay)
    _, pn, pd = _plant(J, b, T, current_lag, fractional_delay)
    hn, hd = wall_tf(K, B, T, d)
    num, den = np.polymul(hn, pn), np.polymul(hd, pd)
    num, den = as_tf((num, den), T, field="L")

    def resp(w: np.ndarray) -> np.ndarray:
        return unit_circle_response(num, den, np.asarray(w) * T)

    return LoopModel(
        response=resp,
        T=T,
        input_name="theta [rad]",
        description=f"wall K={K:g} N m/rad, B={B:g} N m s/rad, d={d} on J={J:g}, b={b:g}, T={T:g}"
                    + _actuator_text(current_lag, fractional_delay),
        system=control.tf(num, den, T),
        theta_per_output=resp,
    )


def wall_quantization_loop(
    J: float,
    b: float,
    T: float,
    K: float,
    B: float = 0.0,
    delay: int = 0,
    counts_per_rev: int = 2000,
    kind: str = "floor",
    offset: float | None = None,
    *,
    current_lag: float = 0.0,
    fractional_delay: float = 0.0,
) -> LoopModel:
    """Virtual wall with the encoder quantizer inside the loop.

    ``theta(kT) -> Q -> theta* -> H(z) -> ZOH -> 1/(J s^2 + b s) -> theta``, with
    ``tau = -H theta*``. The quantizer is memoryless, so it commutes with the
    sampler and the linear part from ``theta*`` back to ``theta`` is exactly
    ``L = H(z) G_d(z)`` (see :func:`wall_loop`); A is the position amplitude.
    Quantization limit cycles: Diolaiti et al. 2006; Abbott & Okamura 2005.

    Parameters
    ----------
    J, b, T, K, B, delay
        Device and wall (SI units, delay in samples).
    counts_per_rev : int
        Encoder counts per revolution, q = 2 pi / counts.
    kind : {"floor", "quantizer"}
        Encoder truncation (default) or rounding.
    offset : float, optional
        Centre of the oscillation relative to a count edge [rad]. Default
        q/2 for "floor" (mid-count: then equal to the rounding quantizer, the
        symmetric case) and 0 for "quantizer". ``offset = 0`` with "floor"
        is an oscillation centred on an edge (e.g. the operator pushing the
        wall to a count boundary): its DF is unbounded as A -> 0.
    current_lag, fractional_delay : float
        The motor's current loop and the delay below one sample [s], as in
        :func:`wall_loop`.

    Returns
    -------
    LoopModel
    """
    cpr = positive_int("counts_per_rev", counts_per_rev)
    q = 2.0 * math.pi / cpr
    if kind not in ("floor", "quantizer"):
        raise InputError("kind", f"expected 'floor' or 'quantizer', got {kind!r}")
    x0 = (0.5 * q if kind == "floor" else 0.0) if offset is None else as_float("offset", offset)
    base = wall_loop(J, b, T, K, B, delay, current_lag=current_lag, fractional_delay=fractional_delay)
    return dataclasses.replace(
        base,
        nonlinearity=kind,
        params={"q": q, "offset": x0},
        description=base.description + f", encoder {cpr} counts/rev ({kind}, offset {x0:g} rad)",
    )


def wall_saturation_loop(
    J: float, b: float, T: float, K: float, B: float = 0.0, delay: int = 0, tau_max: float = 0.302, *,
    current_lag: float = 0.0, fractional_delay: float = 0.0,
) -> LoopModel:
    """Virtual wall with motor saturation ``+-tau_max`` (docs/conventions.md, "The motor").

    The nonlinearity's input is the commanded torque ``tau_cmd = -H theta*``,
    its output the applied torque; back to ``tau_cmd`` the linear part is
    ``L = H(z) G_d(z)`` (same as :func:`wall_loop`). A is a torque amplitude
    [N m]; ``theta_per_output = G_d`` converts to position.

    Parameters
    ----------
    J, b, T, K, B, delay, current_lag, fractional_delay
        As in :func:`wall_loop` ([kg m^2], [N m s/rad], [s], [N m/rad],
        [N m s/rad], [samples], [s], [s]).
    tau_max : float
        The motor's torque limit [N m], > 0 (default: the paper's bench motor).

    Returns
    -------
    LoopModel
        ``nonlinearity = "saturation"`` with ``params = {"limit": tau_max,
        "slope": 1.0}``; its input is the commanded torque [N m].

    Raises
    ------
    InputError
        ``tau_max <= 0``, or a device or wall parameter out of range.
    """
    tm = positive("tau_max", tau_max)
    base = wall_loop(J, b, T, K, B, delay, current_lag=current_lag, fractional_delay=fractional_delay)
    J, b, T = float(J), float(b), float(T)
    _, pn, pd = _plant(J, b, T, current_lag, fractional_delay)

    def theta_per_tau(w: np.ndarray) -> np.ndarray:
        return unit_circle_response(pn, pd, np.asarray(w) * T)

    return dataclasses.replace(
        base,
        nonlinearity="saturation",
        params={"limit": tm, "slope": 1.0},
        input_name="tau_cmd [N m]",
        description=base.description + f", motor saturation {tm:g} N m",
        theta_per_output=theta_per_tau,
    )


def wall_coulomb_loop(
    J: float, b: float, T: float, K: float, B: float = 0.0, delay: int = 0, coulomb: float = 0.01, *,
    current_lag: float = 0.0, fractional_delay: float = 0.0,
) -> LoopModel:
    """Virtual wall with Coulomb friction ``tau_f = -f_c sgn(theta_dot)`` on the shaft.

    The friction acts continuously; the wall through the sampler and ZOH.
    At the fundamental (aliases neglected: first-harmonic assumption) the
    held torque is ``-Z_h(w) H(e^{jwT}) theta`` with the hold
    ``Z_h = (1 - e^{-jwT})/(jwT)``, so with the friction written
    ``tau_f = -N theta`` (:func:`~stabkit.analysis.describing.coulomb_df`,
    ``N = j 4 f_c/(pi A)``) the linear part is

        L(w) = P(jw) / (1 + P(jw) Z_h(w) H(e^{jwT})),  P = 1/(J s^2 + b s)

    (Diolaiti et al. 2006); a current loop and a fractional delay multiply
    ``Z_h`` by :func:`actuator_response`. A solution needs net negative damping,
    ``b + B < KT/2`` roughly (Colgate & Schenkel), and is then unstable: it
    is the amplitude above which the oscillation grows.

    Parameters
    ----------
    J, b, T, K, B, delay, current_lag, fractional_delay
        As in :func:`wall_loop` ([kg m^2], [N m s/rad], [s], [N m/rad],
        [N m s/rad], [samples], [s], [s]).
    coulomb : float
        Coulomb friction torque f_c of the shaft [N m], > 0.

    Returns
    -------
    LoopModel
        ``nonlinearity = "coulomb"`` with ``params = {"f_c": coulomb}``; its
        input is the angle theta [rad]; ``system`` is None (``L`` is not
        rational: it holds the continuous plant and the hold's ``Z_h``).

    Raises
    ------
    InputError
        ``coulomb <= 0``, or a device or wall parameter out of range.
    """
    J, b, T, K, B, d = _check_device(J, b, T, K, B, delay)
    fc = positive("coulomb", coulomb)
    hn, hd = wall_tf(K, B, T, d)

    def resp(w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, dtype=float)
        s = 1j * w
        P = 1.0 / (J * s**2 + b * s)
        Zh = (1.0 - np.exp(-s * T)) / (s * T) * actuator_response(w, current_lag, fractional_delay)
        Hw = unit_circle_response(hn, hd, w * T)
        return P / (1.0 + P * Zh * Hw)

    return LoopModel(
        response=resp,
        T=T,
        nonlinearity="coulomb",
        params={"f_c": fc},
        input_name="theta [rad]",
        description=f"wall K={K:g}, B={B:g}, d={d} on J={J:g}, b={b:g}, T={T:g}, Coulomb {fc:g} N m"
                    + _actuator_text(current_lag, fractional_delay),
        system=None,
        theta_per_output=resp,
    )


# --------------------------------------------------------------------------- results
@dataclasses.dataclass(frozen=True)
class LimitCycle(Result):
    """One harmonic-balance solution.

    Attributes
    ----------
    amplitude : float
        A at the nonlinearity's input (unit of ``input_name``).
    omega : float
        Frequency [rad/s].
    frequency_hz : float
        omega / (2 pi) [Hz].
    stable : bool
        Loeb criterion.
    residual : float
        ``|1 + N(A) L(jw)|`` at the solution.
    position_amplitude : float
        Position amplitude [rad] when the loop says how (else nan).
    """

    amplitude: float
    omega: float
    frequency_hz: float
    stable: bool
    residual: float
    position_amplitude: float
    point: complex

    _units = {"omega": "rad/s", "frequency_hz": "Hz", "position_amplitude": "rad"}


@dataclasses.dataclass(frozen=True)
class LimitCycleResult(Result):
    """Predicted limit cycles of a loop (harmonic balance).

    Attributes
    ----------
    cycles : tuple of LimitCycle
        Sorted by amplitude.
    n_cycles, n_stable : int
        Counts.
    nonlinearity : str
        Kind (or "callable").
    input_name : str
        What the amplitudes measure.
    T : float or None
        Sampling period (None: continuous loop).
    omega, L : ndarray
        Frequency grid [rad/s] and L on it.
    amplitudes, minus_inv_N : ndarray
        Amplitude grid and -1/N(A) on it.
    """

    cycles: tuple
    n_cycles: int
    n_stable: int
    nonlinearity: str
    input_name: str
    T: float | None
    omega: np.ndarray
    L: np.ndarray
    amplitudes: np.ndarray
    minus_inv_N: np.ndarray

    _units = {"T": "s"}

    def plot(self, ax: Any = None, **kwargs: Any) -> PlotHandle:
        """Nyquist locus of L, the curve -1/N(A) and the cycles (filled: stable).
        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw (a new figure when ``None``).
        **kwargs
            matplotlib line properties of the locus of L.

        Returns
        -------
        PlotHandle
            ``lines``: the locus of L.
        """
        ax = axes_or_new(ax)
        lines = ax.plot(self.L.real, self.L.imag, **merged(
            {"color": "b", "lw": 1.2, "label": r"$L(j\omega)$" if self.T is None else r"$L(e^{j\omega T})$"}, kwargs))
        m = np.isfinite(self.minus_inv_N)
        ax.plot(self.minus_inv_N[m].real, self.minus_inv_N[m].imag, "r--", lw=1.6, label=r"$-1/N(A)$")
        for c in self.cycles:
            ax.plot(
                [c.point.real],
                [c.point.imag],
                "o",
                mfc="k" if c.stable else "w",
                mec="k",
                label=f"A = {c.amplitude:.3g}, {c.frequency_hz:.4g} Hz, {'stable' if c.stable else 'unstable'}",
            )
        # Scale to where the loci meet: the cycles and the finite part of -1/N(A)
        # near them, so both loci and their crossing are visible.
        pts = np.array([c.point for c in self.cycles] or [-1.0 + 0j])
        r = max(float(np.max(np.abs(pts))), 1e-300)
        near = self.minus_inv_N[m]
        near = near[np.abs(near) <= 2.5 * r]
        allp = np.concatenate([pts, near]) if near.size else pts
        x0, x1 = float(np.min(allp.real)), float(np.max(allp.real))
        half = max(0.7 * (x1 - x0), 0.6 * r)
        xc = 0.5 * (x0 + x1)
        ax.set_xlim(xc - half, xc + half)
        inside = self.L[(self.L.real >= xc - half) & (self.L.real <= xc + half)]
        y = max(float(np.max(np.abs(inside.imag))) * 1.4 if inside.size else 0.0, 0.2 * half,
                float(np.max(np.abs(allp.imag))) * 1.4)
        ax.set_ylim(-y, y)
        ax.axhline(0, color="0.6", lw=0.5)
        ax.axvline(0, color="0.6", lw=0.5)
        ax.set_xlabel("Re")
        ax.set_ylabel("Im")
        ax.set_title(f"Harmonic balance ({self.nonlinearity}, input {self.input_name})")
        ax.legend(loc="best", fontsize="small")
        return PlotHandle(ax, lines)


# --------------------------------------------------------------------------- solver
def _linear_response(linear_part: Any, T: float | None) -> tuple[Callable, float | None, Any]:
    """Return (L(omega), T, default omega grid or None)."""
    import control

    if isinstance(linear_part, LoopModel):
        if T is not None and linear_part.T is not None and not np.isclose(T, linear_part.T, rtol=1e-9):
            raise InputError("T", f"loop has T={linear_part.T}, got T={T}")
        return linear_part, linear_part.T, None
    if isinstance(linear_part, control.FrequencyResponseData):
        if linear_part.ninputs != 1 or linear_part.noutputs != 1:
            raise InputError("linear_part", "expected a SISO FRD")
        frd = linear_part

        def resp(w):
            return np.asarray(frd.eval(np.asarray(w, float)), dtype=complex).reshape(np.shape(w))

        return resp, T, np.asarray(frd.omega, float)
    if isinstance(linear_part, (control.TransferFunction, control.StateSpace)):
        sys = linear_part
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise InputError("linear_part", "expected a SISO system")
        if sys.isdtime(strict=True):
            dt = T if sys.dt is True else float(sys.dt)
            if dt is None:
                raise InputError("T", "discrete system with dt=True needs T")
            if T is not None and not np.isclose(T, dt, rtol=1e-9):
                raise InputError("T", f"system has dt={dt}, got T={T}")
            if isinstance(sys, control.StateSpace):
                # C (zI - A)^{-1} B + D: better conditioned than the polynomials
                # when the poles crowd near z = 1 (wT << 1)
                Am, Bm, Cm, Dm = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
                eye = np.eye(Am.shape[0])

                def resp(w):
                    z = np.exp(1j * np.atleast_1d(np.asarray(w, float)) * dt)
                    X = np.linalg.solve(z[:, None, None] * eye - Am, np.broadcast_to(Bm, (z.size,) + Bm.shape))
                    out = (Cm @ X)[:, 0, 0] + Dm[0, 0]
                    return out.reshape(np.shape(w))

                return resp, dt, None
            tf = control.tf(sys)
            num, den = np.asarray(tf.num[0][0], float), np.asarray(tf.den[0][0], float)

            def resp(w):
                return unit_circle_response(num, den, np.asarray(w, float) * dt)

            return resp, dt, None
        tf = control.tf(sys)
        num, den = np.asarray(tf.num[0][0], float), np.asarray(tf.den[0][0], float)

        def resp(w):
            return np.polyval(num, 1j * np.asarray(w, float)) / np.polyval(den, 1j * np.asarray(w, float))

        return resp, None, None
    if callable(linear_part):
        return (lambda w: np.asarray(linear_part(np.asarray(w, float)), dtype=complex)), T, None
    raise InputError(
        "linear_part", "expected a LoopModel, control TransferFunction/StateSpace/FRD, or a callable omega -> L"
    )


def _default_omega(T: float | None, linear_part: Any, n: int) -> np.ndarray:
    import control

    if T is not None:
        wN = math.pi / T
        lo = 1e-4 * wN
        sys = linear_part.system if isinstance(linear_part, LoopModel) else linear_part
        if isinstance(sys, (control.TransferFunction, control.StateSpace)):
            with np.errstate(divide="ignore", invalid="ignore"):
                p = np.concatenate([control.poles(sys), control.zeros(sys)]).astype(complex)
                s = np.abs(np.log(p[p != 0]) / T)  # continuous-time equivalents
            s = s[np.isfinite(s) & (s > 1e-12 * wN)]
            if s.size:
                lo = min(lo, 1e-2 * s.min())
        return np.geomspace(lo, wN * (1 - 1e-6), n)

    try:
        p = np.abs(np.concatenate([control.poles(linear_part), control.zeros(linear_part)]))
        p = p[p > 0]
        lo, hi = (p.min() * 1e-2, p.max() * 1e2) if p.size else (1e-3, 1e3)
    except Exception:  # callable without T
        raise InputError("omega", "give the frequency grid for a continuous loop given as a callable") from None
    return np.geomspace(lo, hi, n)


def _default_amplitudes(kind: str | None, params: Mapping[str, Any], Lmag: np.ndarray, n: int) -> np.ndarray:
    Lmag = Lmag[np.isfinite(Lmag) & (Lmag > 0)]
    lo_L, hi_L = (Lmag.min(), Lmag.max()) if Lmag.size else (1e-6, 1e6)
    if kind in ("quantizer", "round", "floor"):
        q = float(params["q"])
        return np.geomspace(q * 1e-3, q * 300.0, n)
    if kind == "saturation":
        a = float(params["limit"])
        return np.geomspace(a * (1 + 1e-9), a * 1e4, n)
    if kind == "relay":
        M = float(params["M"])
        h = float(params.get("hysteresis", 0.0))
        dz = float(params.get("deadzone", 0.0))
        base = max(h, dz)
        lo, hi = 4 * M / math.pi * lo_L * 0.5, 4 * M / math.pi * hi_L * 2.0
        if base > 0:
            return np.geomspace(base * (1 + 1e-9), max(hi, base * 1e4), n)
        return np.geomspace(lo, hi, n)
    if kind == "coulomb":
        f = float(params["f_c"])
        return np.geomspace(4 * f / math.pi * lo_L * 0.5, 4 * f / math.pi * hi_L * 2.0, n)
    raise InputError("amplitudes", "give the amplitude grid for a callable nonlinearity")


def _seg_intersections(P: np.ndarray, Q: np.ndarray) -> list[tuple[int, float, int, float]]:
    """Intersections of polylines P (amplitude) and Q (frequency): (i, s, j, t)."""
    out = []
    fin_p = np.isfinite(P[:-1]) & np.isfinite(P[1:])
    fin_q = np.isfinite(Q[:-1]) & np.isfinite(Q[1:])
    q0, q1 = Q[:-1][None, :], Q[1:][None, :]
    dq = q1 - q0
    for start in range(0, P.size - 1, 64):
        sl = slice(start, min(start + 64, P.size - 1))
        p0, p1 = P[:-1][sl][:, None], P[1:][sl][:, None]
        dp = p1 - p0
        den = (dp.real * dq.imag - dp.imag * dq.real)
        r = q0 - p0
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (r.real * dq.imag - r.imag * dq.real) / den
            t = (r.real * dp.imag - r.imag * dp.real) / den
        ok = (den != 0) & (s >= 0) & (s < 1) & (t >= 0) & (t < 1)
        ok &= fin_p[sl][:, None] & fin_q[None, :]
        for i, j in zip(*np.nonzero(ok)):
            out.append((start + int(i), float(s[i, j]), int(j), float(t[i, j])))
    return out


def predict_limit_cycles(
    linear_part: Any,
    nonlinearity: str | Callable[[np.ndarray], np.ndarray] | None = None,
    T: float | None = None,
    *,
    params: Mapping[str, Any] | None = None,
    omega: Any = None,
    amplitudes: Any = None,
    n_omega: int = 3000,
    n_amplitudes: int = 800,
) -> LimitCycleResult:
    """Solve ``1 + N(A) L(jw) = 0`` for all (A, w) and classify them (Loeb).

    Parameters
    ----------
    linear_part : LoopModel, control.TransferFunction, StateSpace, FRD or callable
        L from the nonlinearity's output back to its input (negative
        feedback). Discrete systems (dt = T) are evaluated at ``z = e^{jwT}``
        (a StateSpace through ``C (zI - A)^{-1} B + D``, which stays accurate
        when ``wT << 1``; transfer-function polynomials lose digits there),
        continuous ones at ``s = jw``, an FRD by interpolation of its data.
        A :class:`LoopModel` (see :func:`wall_quantization_loop`,
        :func:`wall_saturation_loop`, :func:`wall_coulomb_loop`) also brings
        its nonlinearity.
    nonlinearity : str or callable, optional
        Kind for :func:`~stabkit.analysis.describing.describing_function`
        (with ``params``) or a vectorised ``A -> N(A)``. Defaults to the
        LoopModel's.
    T : float, optional
        Sampling period [s]; limits w to (0, pi/T).
    params : mapping, optional
        Parameters of a named nonlinearity (default: the LoopModel's).
    omega : array_like, optional
        Frequency grid [rad/s] for bracketing (default: 3000 log-spaced
        points up to pi/T, or around the poles of a continuous system).
    amplitudes : array_like, optional
        Amplitude grid for bracketing (default from the nonlinearity's scale).
    n_omega, n_amplitudes : int
        Sizes of the default grids.

    Returns
    -------
    LimitCycleResult

    Raises
    ------
    InputError
        Unsupported linear part, unknown nonlinearity, bad grids.
    """
    L, T, w_default = _linear_response(linear_part, None if T is None else positive("T", T))
    n_omega = positive_int("n_omega", n_omega)
    n_amplitudes = positive_int("n_amplitudes", n_amplitudes)
    kind, N, params = _nonlinearity(linear_part, nonlinearity, params)
    if omega is None:
        w = w_default if w_default is not None else _default_omega(T, linear_part, n_omega)
    else:
        w = _grid("omega", omega, "frequencies")
    if T is not None:
        w = w[w < math.pi / T]
        if w.size < 2:
            raise InputError("omega", f"need frequencies below pi/T = {math.pi / T:g} rad/s")
    with np.errstate(divide="ignore", invalid="ignore"):
        Lw = L(w)
    if amplitudes is None:
        A = _default_amplitudes(None if kind == "callable" else kind, params, np.abs(Lw), n_amplitudes)
    else:
        A = _grid("amplitudes", amplitudes, "amplitudes")
    NA = N(A)
    with np.errstate(divide="ignore", invalid="ignore"):
        minus_inv = np.where(NA != 0, -1.0 / np.where(NA != 0, NA, 1.0), np.nan + 0j)

    real_N = bool(np.all(np.abs(NA.imag) <= 1e-12 * np.maximum(np.abs(NA), 1e-300)))
    if real_N:
        sols = _solve_real(L, N, w, Lw, A, NA.real)
    else:
        sols = _solve_complex(L, N, w, Lw, A, minus_inv)
    cycles = _classify(linear_part, L, N, sols)
    name = linear_part.input_name if isinstance(linear_part, LoopModel) else "e"
    return LimitCycleResult(
        cycles=tuple(cycles),
        n_cycles=len(cycles),
        n_stable=sum(c.stable for c in cycles),
        nonlinearity=kind,
        input_name=name,
        T=T,
        omega=w,
        L=Lw,
        amplitudes=A,
        minus_inv_N=minus_inv,
    )


def _nonlinearity(linear_part: Any, nonlinearity: Any, params: Mapping[str, Any] | None
                  ) -> tuple[str, Callable[[np.ndarray], np.ndarray], dict]:
    """The nonlinearity as ``(kind, A -> N(A), params)``: given, or the LoopModel's."""
    if nonlinearity is None:
        if not isinstance(linear_part, LoopModel) or linear_part.nonlinearity is None:
            raise InputError("nonlinearity", "give the nonlinearity (kind or callable)")
        nonlinearity = linear_part.nonlinearity
        if params is None:
            params = linear_part.params
    params = dict(params or {})
    if isinstance(nonlinearity, str):
        kind = nonlinearity
        # validate the parameters early, at an amplitude the nonlinearity's own scale makes valid
        # (an encoder step of 1 um spans 1e6 steps at A = 1)
        scale = next((float(params[k]) for k in ("q", "limit", "f_c", "M") if k in params
                      and isinstance(params[k], (int, float)) and params[k] > 0), 1.0)
        describing_function(kind, 4.0 * scale, **params)

        def N(A):
            return describing_function(kind, A, **params)

        return kind, N, params
    if callable(nonlinearity):
        def Nc(A):
            return np.asarray(nonlinearity(np.asarray(A, float)), dtype=complex) * np.ones(np.shape(A))

        return "callable", Nc, params
    raise InputError("nonlinearity", f"expected a kind name or a callable, got {nonlinearity!r}")


def _grid(field: str, values: Any, what: str) -> np.ndarray:
    """A user's grid (frequencies or amplitudes), sorted; at least 2 finite values > 0."""
    try:
        g = np.sort(np.asarray(values, dtype=float).ravel())
    except (TypeError, ValueError):
        raise InputError(field, f"expected an array of {what}") from None
    if g.size < 2 or not np.all(np.isfinite(g)) or g[0] <= 0:
        raise InputError(field, f"expected at least 2 finite {what} > 0")
    return g


def _classify(linear_part: Any, L: Callable, N: Callable, sols: list[tuple[float, float]]) -> list[LimitCycle]:
    """The distinct solutions (A, w) with a small residual ``|1 + N L|``, each classified by Loeb's criterion."""
    cycles: list[LimitCycle] = []
    for a, om in sorted(sols):
        if any(abs(a - c.amplitude) <= 1e-7 * a and abs(om - c.omega) <= 1e-7 * om for c in cycles):
            continue
        Lo = complex(L(np.array([om]))[0])
        No = complex(N(np.array([a]))[0])
        res = abs(1 + No * Lo)
        if not res < 1e-6:
            continue
        pos = math.nan
        if isinstance(linear_part, LoopModel) and linear_part.theta_per_output is not None:
            pos = float(abs(linear_part.theta_per_output(np.array([om]))[0]) * abs(No) * a)
        cycles.append(LimitCycle(amplitude=float(a), omega=float(om), frequency_hz=float(om / (2 * math.pi)),
                                 stable=_loeb(L, N, a, om), residual=float(res), position_amplitude=pos, point=Lo))
    return cycles


def _solve_real(L, N, w, Lw, A, NA) -> list[tuple[float, float]]:
    """Phase crossovers (Im L = 0) then amplitudes with N(A) = -1/L."""

    def imL(x):
        return float(L(np.array([x]))[0].imag)

    out = []
    im = Lw.imag
    fin = np.isfinite(Lw)
    crossings = []
    for k in range(w.size - 1):
        if not (fin[k] and fin[k + 1]):
            continue
        if im[k] == 0.0:
            crossings.append(w[k])
        elif im[k] * im[k + 1] < 0:
            x = optimize.brentq(imL, w[k], w[k + 1], xtol=1e-14 * w[k], rtol=1e-15, maxiter=200)
            crossings.append(x)
    for wc in crossings:
        Lc = complex(L(np.array([wc]))[0])
        if not np.isfinite(Lc) or Lc.real == 0 or abs(Lc.imag) > 1e-8 * abs(Lc):
            continue  # a pole or a spurious sign change
        target = -1.0 / Lc.real
        if target <= 0 and not np.any(NA <= target):
            continue
        f = NA - target

        def g(a):
            return float(N(np.array([a]))[0].real) - target

        for k in range(A.size - 1):
            if f[k] == 0.0:
                out.append((float(A[k]), float(wc)))
            elif f[k] * f[k + 1] < 0:
                a = optimize.brentq(g, A[k], A[k + 1], xtol=1e-15 * A[k], rtol=1e-15, maxiter=200)
                out.append((a, float(wc)))
    return out


def _solve_complex(L, N, w, Lw, A, minus_inv) -> list[tuple[float, float]]:
    out = []
    for i, s, j, t in _seg_intersections(minus_inv, Lw):
        a0 = A[i] * (A[i + 1] / A[i]) ** s
        w0 = w[j] * (w[j + 1] / w[j]) ** t

        def F(x):
            v = 1.0 + N(np.array([math.exp(x[0])]))[0] * L(np.array([math.exp(x[1])]))[0]
            return [v.real, v.imag]

        sol = optimize.root(F, [math.log(a0), math.log(w0)], method="hybr", options={"xtol": 1e-14})
        if sol.success or np.hypot(*sol.fun) < 1e-9:
            out.append((math.exp(sol.x[0]), math.exp(sol.x[1])))
    return out


def _loeb(L, N, a: float, om: float) -> bool:
    """Loeb criterion: stable iff Im(C_A conj(L_w)) > 0 (module docstring)."""
    ha, hw = 1e-6 * a, 1e-7 * om
    Nm, Np = N(np.array([a - ha, a + ha]))
    CA = (-1.0 / Np + 1.0 / Nm) / (2 * ha)
    Lm, Lp = L(np.array([om - hw, om + hw]))
    Lw = (Lp - Lm) / (2 * hw)
    return bool((CA * np.conj(Lw)).imag > 0)
