"""All analytic limits of one device at once: what ``stabkit bounds`` prints.

Gathers, for the device's own b, T and delay d:

* ``k_lim = 2b/T`` (paper sec. 4.2), and the passive limit of a spring with
  the device's delay, ``k_lim_delay`` = ``2b/((2d+1)T)`` printed with ``d``
  filled in (``2b/(5T)`` for ``d = 2``), or ``2b/(T + 2 t_d)`` with a fractional
  delay (Diolaiti et al. 2006; :func:`.limits.spring_limit`): the text never
  labels a delayed device's limit ``2b/T``;
* ``passive_K_max``: Colgate-Schenkel passivity of the wall K + B(1 - z^-1)/T
  with delay (paper eq. 1 for d = 0), :func:`.passivity.passive_K_max`, exact
  with the motor's current loop and a fractional delay (:mod:`.passivity_lag`);
* ``stable_K_max``: the exact discrete-time stability boundary of the isolated
  device (no operator), :func:`.stability.stability_boundary`, with the same
  current loop and delays (the loop the simulator integrates);
* for a given K: ``b_min`` (least physical damping making K passive) and
  ``brake_damping_min`` (brake damping with b + B_brake = TK/2, paper sec. 2);
* ``quantization_K_max = 2 f_c / Delta`` (Abbott & Okamura 2005), when the
  mechanism has Coulomb friction and an encoder.

With a spec (:func:`spec_bounds`) it also gives the headline of each
configuration of the hardware (:func:`.limits.configuration_limits`): the
largest stiffness rendered passively and stably, and which limit binds.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from .._checks import as_float, nonnegative, within
from ..models import Device, Encoder
from ..models.units import Units
from ._result import Result
from .limits import ConfigurationLimits, configuration_limits, isolated_stability, spring_K_max, spring_limit
from .passivity import colgate_schenkel, passive_K_max, wall_b_min
from .quantization import quantization_bound
from .stability import stability_boundary
from .transfer import TFLike, as_tf


def _or_none(x: float | None) -> float | None:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return None
    return x


@dataclasses.dataclass(frozen=True)
class DeviceBounds(Result):
    """Analytic limits of a device rendering the wall K + B(1 - z^-1)/T.

    Attributes
    ----------
    k_lim : float
        2b/T [N m/rad], the limit without delay (paper sec. 4.2).
    k_lim_delay : float
        Passive limit of a pure spring with the device's delay [N m/rad]:
        ``k_lim`` for d = 0, ``2b/((2d+1)T)`` with d samples, ``2b/(T + 2 t_d)``
        (approximate) with a fractional delay.
    k_lim_formula : str
        Its formula, d filled in ("2b/T", "2b/(5T)", ...).
    configurations : tuple of ConfigurationLimits
        With a spec (:func:`spec_bounds`): what each configuration renders
        and which limit binds (left out of ``as_dict``; the CLI's JSON adds it).
    brake_viscous : float
        The brake's always-on viscous drag [N m s/rad] that :func:`spec_bounds`
        adds to ``b`` (0 without a brake or from :func:`device_bounds`).
    brake_residual : float
        The brake's always-on residual torque [N m] that ``quantization_K_max``
        adds to ``coulomb`` (0 without a brake).
    current_lag : float
        The motor's current-loop time constant [s] that ``passive_K_max``,
        ``stable_K_max`` and ``b_min`` include (0: the held command is the
        shaft torque, Colgate & Schenkel's assumption).
    passive_K_max : float or None
        Largest passive K for the given B and delay [N m/rad]; None if no
        K >= 0 is passive (e.g. |B| > b at d = 0).
    stable_K_max : float
        Exact stability boundary of the isolated device [N m/rad].
    stable_crossing : str
        How stability is lost ("complex", "z=-1", ...).
    stable_omega : float
        Frequency of the oscillation at the boundary [rad/s].
    b_min : float or None
        Least b making (K, B, d) passive [N m s/rad] (needs K).
    brake_damping_min : float or None
        Brake damping B_brake with b + B_brake = b_min(K, B, d) [N m s/rad],
        0 if b already suffices (needs K). B = 0, d = 0: TK/2 - b (paper sec. 2).
    quantization_K_max : float or None
        2 f_c / Delta [N m/rad], f_c = ``coulomb + brake_residual`` (needs
        that friction > 0 and an encoder).
    """

    J: float
    b: float
    T: float
    delay: int
    K: float | None
    B: float
    coulomb: float
    resolution: float | None
    k_lim: float
    passive_K_max: float | None
    stable_K_max: float
    stable_K_min: float
    stable_crossing: str
    stable_omega: float
    b_min: float | None
    brake_damping_min: float | None
    quantization_K_max: float | None
    fractional_delay: float = 0.0
    k_lim_delay: float = math.nan
    k_lim_formula: str = "2b/T"
    configurations: tuple[ConfigurationLimits, ...] = ()
    brake_viscous: float = 0.0
    current_lag: float = 0.0
    brake_residual: float = 0.0

    _units = {
        "J": "kg m^2", "b": "N m s/rad", "T": "s", "delay": "samples", "K": "N m/rad",
        "B": "N m s/rad", "coulomb": "N m", "resolution": "rad", "k_lim": "N m/rad",
        "passive_K_max": "N m/rad", "stable_K_max": "N m/rad", "stable_K_min": "N m/rad",
        "stable_omega": "rad/s", "b_min": "N m s/rad", "brake_damping_min": "N m s/rad",
        "quantization_K_max": "N m/rad", "fractional_delay": "s", "k_lim_delay": "N m/rad", "current_lag": "s",
        "brake_residual": "N m",
    }
    _labels = {
        "k_lim_delay": "k_lim",
        "passive_K_max": "passive K_max (Colgate-Schenkel)",
        "stable_K_max": "stable K_max (exact, no operator)",
        "stable_crossing": "  lost through",
        "stable_omega": "  at frequency",
        "b_min": "b_min for K",
        "brake_damping_min": "brake damping for K (b + B_brake >= b_min)",
        "quantization_K_max": "quantization K_max = 2 f_c/Delta",
    }

    def as_text(self, units: Units | None = None) -> str:
        """A readable table with units (the CLI's default output).

        Parameters
        ----------
        units : Units, optional
            The axis' units (``stabkit.models.units.units_of(spec)``); rotary by default.

        Returns
        -------
        str
        """
        u = units or Units()
        frac = f" + {self.fractional_delay:g} s" if self.fractional_delay else ""
        lines = [
            f"device: J = {self.J:g} kg m^2, b = {self.b:g} N m s/rad"
            + (f" (the mechanism's {self.b - self.brake_viscous:g} + the brake's always-on drag "
               f"{self.brake_viscous:g})" if self.brake_viscous else "") + f", T = {self.T:g} s, "
            f"delay = {self.delay} samples{frac}, coulomb = {self.coulomb:g} N m"
            + (f" (+ the brake's always-on residual {self.brake_residual:g} N m in f_c)" if self.brake_residual else "")
            + (f", current loop {self.current_lag:g} s (in the passive and stable K_max and b_min)"
               if self.current_lag else ""),
            (f"wall:   K = {_num(self.K)} N m/rad, B = {self.B:g} N m s/rad" if self.K is not None else
             "wall:   none given (--K sets one, for b_min and the brake damping)"
             + (f"; B = {self.B:g} N m s/rad" if self.B else "")),
            "",
        ]
        for key, label0 in self._labels.items():
            label = label0
            value = getattr(self, key)
            unit = self._units.get(key, "")
            if key == "b_min" and self.K is None or key == "brake_damping_min" and self.K is None:
                text = "n/a (no K given)"
            elif key == "quantization_K_max" and value is None:
                text = (
                    "n/a: no Coulomb friction (Abbott-Okamura then admit no K > 0; give the device a coulomb friction)"
                    if self.resolution is not None
                    else "n/a (no encoder)"
                )
            elif key == "k_lim_delay":
                label = f"k_lim = {self.k_lim_formula}"
                text = f"{_num(value)} {unit}" + (" (pure spring, the device's delay)" if self.delay or frac else "")
                if self.brake_viscous:  # the controllers' default k_lim reads [device] b alone
                    text += (f"; with the brake's drag in b: the stiffness-bounding controllers' default k_lim "
                             f"takes the mechanism's b alone ({_num(_mechanism_k_lim(self))} {unit})")
            elif key == "passive_K_max" and value is None:
                text = "none (no K >= 0 is passive with this B)"
            elif key == "passive_K_max" and value == 0:
                text = "0 N m/rad (no K > 0 is passive)"
            elif key == "stable_crossing" and value == "none":
                # no stable K interval: there is no boundary, hence no crossing frequency
                text = "none: no K > 0 renders stably (no stable interval to lose)"
            elif key == "stable_omega" and self.stable_crossing == "none":
                text = "n/a (no crossing)"
            elif isinstance(value, str):
                text = value
            else:
                text = f"{_num(value)} {unit}"
            lines.append(f"{label:<44} {text}")
            if key == "stable_K_max" and self.stable_K_min > 0:
                lines.append(f"{'  stable only above':<44} {_num(self.stable_K_min)} N m/rad")
        return u.text("\n".join(lines + _configuration_lines(self.configurations, u)))


def _configuration_lines(configs: tuple[ConfigurationLimits, ...], u: Units) -> list[str]:
    """The headline: per configuration, passive and stable K and the limit that binds (the report's words)."""
    if not configs:
        return []

    def row(label: str, text: str) -> str:
        return f"    {u.text(label):<40} {text}"

    def k(x: float) -> str:
        return "no limit" if math.isinf(x) else f"{_num(x)} N m/rad"

    out = ["", "what the device renders (the smallest limit binds):"]
    for c in configs:
        if not c.applies:
            out.append(f"  {c.name}: does not apply ({c.reason})")
            continue
        out.append(f"  {c.name}" + (f" ({c.reason})" if c.reason else "") + ":")
        out.append(row("passive K_max (small displacements)", k(c.passive_K_max)))
        stable = [x for x in c.candidates if x.kind == "stable" and x.value == c.stable_K_max]
        out.append(row("stable K_max", k(c.stable_K_max) + (f" ({stable[0].why})" if stable else "")))
        if c.small_binding is not None and c.small_binding.tied:
            out.append(row("binds at small displacements", c.small_summary))
        if c.binds != c.small_binds:
            out.append(row(f"binds over ±{c.theta0:g} rad", c.summary))
    return out


def _num(x: Any) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.6g}"


#: Valid range (lo, hi, unit) of the virtual wall K + B(1 - z^-1)/T: far beyond
#: any renderable wall, small enough that the stability polynomial stays finite.
WALL_RANGES = {"K": (0.0, 1e9, "N m/rad"), "B": (-1e6, 1e6, "N m s/rad")}


def device_bounds(device: Device, encoder: Encoder | None = None, K: float | None = None, B: float = 0.0,
                  current_lag: float = 0.0, brake_residual: float = 0.0) -> DeviceBounds:
    """Every analytic limit of ``device`` for the wall (K, B) (see module docstring).

    Parameters
    ----------
    device : Device
    encoder : Encoder, optional
    K : float, optional
        Stiffness [N m/rad] for ``b_min`` and ``brake_damping_min``.
    B : float
        Virtual damping [N m s/rad], any sign.
    current_lag : float
        The motor's current-loop time constant [s] (``Motor.current_lag``; 0: none).
    brake_residual : float
        The brake's residual torque [N m] (``Brake.residual``): it rubs always, so the
        quantization bound's friction is ``device.coulomb + brake_residual``.

    Returns
    -------
    DeviceBounds
        What ``stabkit bounds`` prints (``as_dict()``, ``as_text()``).

    Examples
    --------
    The paper's bench and its 85 N m/rad wall: passive up to 2b/T = 25 N m/rad,
    so the brake must add T K / 2 - b = 6e-3 N m s/rad (paper sec. 2).

    >>> from stabkit.spec import load_default
    >>> bench = load_default()
    >>> r = device_bounds(bench.device, bench.encoder, K=85.0)
    >>> round(r.passive_K_max, 9), round(r.brake_damping_min, 9)
    (25.0, 0.006)
    """
    B = within("B", as_float("B", B), *WALL_RANGES["B"])
    if K is not None:
        K = within("K", nonnegative("K", K), *WALL_RANGES["K"])
    d = device.delay
    current_lag = nonnegative("current_lag", as_float("current_lag", current_lag))
    tf_ = {"fractional_delay": device.fractional_delay} if device.fractional_delay else {}
    if current_lag:
        tf_["current_lag"] = current_lag
    if B == 0 and not tf_:  # the numbers the headline's candidates ask for too (cached)
        k_passive, stab = spring_K_max(device.b, device.T, d), isolated_stability(device.J, device.b, device.T, d)
    else:
        k_passive = passive_K_max(device.b, B, device.T, d, **tf_)
        stab = stability_boundary(device.J, device.b, device.T, B=B, delay=d, **tf_)
    b_min = brake_min = None
    if K is not None:
        b_min = wall_b_min(K, B, device.T, d, **tf_)
        # The brake's damping is physical: it adds to b (paper sec. 2). With
        # B = 0 and d = 0 this is the paper's b + B_brake = TK/2.
        brake_min = max(0.0, b_min - device.b) if math.isfinite(b_min) else math.inf
    q_max = None
    k_spring, _, k_formula = spring_limit(device.b, device.T, d, device.fractional_delay)
    resolution = encoder.resolution if encoder is not None else None
    f_c = device.coulomb + nonnegative("brake_residual", as_float("brake_residual", brake_residual))
    if encoder is not None and f_c > 0:  # the friction that always rubs (limits._quantization's f_c)
        q_max = quantization_bound(device.b, device.T, f_c, resolution=resolution, B=B).quantization_K_max
    return DeviceBounds(
        J=device.J, b=device.b, T=device.T, delay=d, K=K, B=B, coulomb=device.coulomb,
        resolution=resolution, k_lim=device.k_lim, passive_K_max=_or_none(k_passive),
        stable_K_max=stab.K_max, stable_K_min=stab.K_min, stable_crossing=stab.crossing,
        stable_omega=stab.omega_cross, b_min=b_min, brake_damping_min=brake_min,
        quantization_K_max=q_max, fractional_delay=device.fractional_delay, k_lim_delay=k_spring,
        k_lim_formula=k_formula, current_lag=current_lag, brake_residual=f_c - device.coulomb,
    )


def spec_bounds(spec: Any, K: float | None = None, B: float = 0.0) -> DeviceBounds:
    """:func:`device_bounds` of the spec's device, with the headline of each configuration.

    Parameters
    ----------
    spec : Spec
        Device, motor, brake, encoder and controllers.
    K : float, optional
        Stiffness [N m/rad] for ``b_min`` and the brake damping (and the wall
        the brake's damping is sized for; default the spec's stiffest wall).
    B : float
        Virtual damping [N m s/rad].

    Returns
    -------
    DeviceBounds
        With ``configurations`` (:func:`.limits.configuration_limits`).
    """
    # the brake's viscous drag acts always, like b (paper sec. 2): the device's numbers include it
    visc = spec.brake.viscous if spec.brake is not None else 0.0
    dev = dataclasses.replace(spec.device, b=spec.device.b + visc) if visc else spec.device
    r = device_bounds(dev, spec.encoder, K=K, B=B, current_lag=spec.motor.current_lag if spec.motor else 0.0,
                      brake_residual=spec.brake.residual if spec.brake is not None else 0.0)
    return dataclasses.replace(r, configurations=configuration_limits(spec, wall_K=K), brake_viscous=visc)


@dataclasses.dataclass(frozen=True)
class TFBounds(Result):
    """Colgate-Schenkel passivity of an arbitrary H(z) on a device.

    Attributes
    ----------
    b, T, delay
        The device's damping [N m s/rad], period [s] and whole samples of delay.
    k_lim : float
        2b/T [N m/rad], the limit without delay (as :attr:`DeviceBounds.k_lim`).
    b_min : float
        Least physical damping making H passive [N m s/rad], with the device's
        delays and the current loop (:func:`.passivity.colgate_schenkel`).
    passive : bool
        ``b >= b_min``.
    omega_worst : float
        Frequency of ``b_min`` [rad/s].
    fractional_delay : float
        The device's delay below one sample [s], in ``b_min``.
    current_lag : float
        The motor's current-loop time constant [s], in ``b_min``.
    k_lim_delay : float
        Passive limit of a pure spring with the device's delays [N m/rad]
        (:func:`.limits.spring_limit`, as :attr:`DeviceBounds.k_lim_delay`).
    k_lim_formula : str
        Its formula, d filled in ("2b/T", "2b/(3T)", ...).
    """

    b: float
    T: float
    delay: int
    k_lim: float
    b_min: float
    passive: bool
    omega_worst: float
    fractional_delay: float = 0.0
    current_lag: float = 0.0
    k_lim_delay: float = math.nan
    k_lim_formula: str = "2b/T"

    _units = {"b": "N m s/rad", "T": "s", "delay": "samples", "k_lim": "N m/rad", "b_min": "N m s/rad",
              "omega_worst": "rad/s", "fractional_delay": "s", "current_lag": "s", "k_lim_delay": "N m/rad"}

    def as_text(self, units: Units | None = None) -> str:
        """The CLI's table, in the axis' units (rotary by default).

        Parameters
        ----------
        units : Units, optional
            As in :meth:`DeviceBounds.as_text`.

        Returns
        -------
        str
            Five lines: the device (b, T, delays, current loop), the pure
            spring's ``k_lim`` with the device's delays, ``b_min`` of Colgate &
            Schenkel (1997, eq. 15) [N m s/rad], its worst frequency [rad/s] and
            the verdict ``b >= b_min``.
        """
        verdict = "PASSIVE" if self.passive else "NOT passive"
        frac = f" + {self.fractional_delay:g} s" if self.fractional_delay else ""
        lag = f", current loop {self.current_lag:g} s" if self.current_lag else ""
        return (units or Units()).text("\n".join(
            [
                f"device: b = {self.b:g} N m s/rad, T = {self.T:g} s, delay = {self.delay} samples{frac}{lag}",
                f"{'k_lim = ' + self.k_lim_formula:<44} {_num(self.k_lim_delay)} N m/rad (pure spring)",
                f"{'b_min (Colgate-Schenkel)':<44} {_num(self.b_min)} N m s/rad",
                f"{'  worst frequency':<44} {_num(self.omega_worst)} rad/s",
                f"{'verdict':<44} {verdict} (b {'>=' if self.passive else '<'} b_min)",
            ]
        ))


def tf_bounds(H: TFLike, device: Device, *, current_lag: float = 0.0) -> TFBounds:
    """Colgate-Schenkel b_min and the passive verdict of H(z) on ``device``.

    Parameters
    ----------
    H : control.TransferFunction or (num, den)
        The environment's impedance H(z) (see :func:`~stabkit.models.transfer.as_tf`).
    device : Device
        Its ``b``, ``T``, ``delay`` and ``fractional_delay`` are used.
    current_lag : float
        The motor's current-loop time constant [s] (``Motor.current_lag``; 0: none).

    Returns
    -------
    TFBounds
    """
    num, den = as_tf(H, device.T)
    current_lag = nonnegative("current_lag", as_float("current_lag", current_lag))
    # the same torque path as device_bounds: the fractional delay and the lag change b_min
    r = colgate_schenkel((num, den), device.T, delay=device.delay, b=device.b, current_lag=current_lag,
                         fractional_delay=device.fractional_delay)
    k_spring, _, k_formula = spring_limit(device.b, device.T, device.delay, device.fractional_delay)
    return TFBounds(device.b, device.T, device.delay, device.k_lim, r.b_min, bool(r.passive), r.omega_worst,
                    fractional_delay=device.fractional_delay, current_lag=current_lag, k_lim_delay=k_spring,
                    k_lim_formula=k_formula)


def _mechanism_k_lim(r: Any) -> float:
    """The controllers' default k_lim for the device of ``r`` (its b without the brake's drag)."""
    from .limits import default_k_lim

    return float(default_k_lim(r.b - r.brake_viscous, r.T, r.delay, r.fractional_delay))
