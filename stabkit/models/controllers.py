"""Controllers of the hybrid device: data (a name + parameters).

A controller turns the reference torque ``tau_h(k)`` of the environment and
the estimated velocity ``omega_hat(k)`` into a motor torque command and a
brake torque *magnitude* (the brake model decides the direction,
docs/conventions.md, "The brake"). The simulator's kernel dispatches on ``code``; the algorithms
live in :mod:`stabkit.simulation.control_laws`. Parameters set to ``None``
take their default from the hardware (``tau_sat`` = motor ``tau_max``,
``k_lim`` = 2 b / ((2 d + 1) T), the passive limit of a spring with d samples
of delay, i.e. the paper's 2 b / T for d = 0, and with a fractional delay the
exact limit of a spring so delayed, :func:`stabkit.analysis.limits.default_k_lim`;
``b_eff`` = device ``b``). Numeric parameters are
batchable through ``simulate(..., batch={...})``.

Notation (paper sec. 3-4): P = -tau_h omega_hat (power into the interface),
sigma(P) = 1 if P < 0 else 0 (eq. 9), beta = min(|tau_h|, tau_sat)/|tau_h|
with beta = 1 at tau_h = 0 (eq. 8), S = beta (1 - sigma) + sigma (eq. 10).
"""
from __future__ import annotations

import dataclasses

from .._checks import nonnegative, positive
from ..errors import InputError
from .codes import ControllerCode, ObserverKind

__all__ = [
    "MotorOnly",
    "BrakeOnly",
    "BrakeDamping",
    "PowerSharing",
    "EnergyBounding",
    "StiffnessBounding",
    "EnergyStiffnessBounding",
    "PassivityController",
    "KimRyuEnergyBounding",
    "CONTROLLER_CODES",
    "OBSERVERS",
]

#: controller name -> its code in the simulator's kernels
CONTROLLER_CODES = {c.name.lower(): c for c in ControllerCode}


#: the forms of the sec. 4.1 observer (``observer`` of EnergyBounding and EnergyStiffnessBounding)
OBSERVERS = {k.name.lower(): k for k in ObserverKind}


def _opt(field, v, fn):
    return None if v is None else fn(field, v)


def _observer(v):
    if not isinstance(v, str) or v not in OBSERVERS:
        raise InputError("observer", f"expected one of {', '.join(map(repr, OBSERVERS))}, got {v!r}")
    return v


@dataclasses.dataclass(frozen=True)
class MotorOnly:
    """Active device: tau_m = sat(tau_h), brake off (paper Fig. 2a)."""

    name = "motor_only"


@dataclasses.dataclass(frozen=True)
class BrakeOnly:
    """Passive device (paper Fig. 2b): brake magnitude |tau_h| when P >= 0
    (tau_h opposes the velocity, or at rest: the brake holds), else 0."""

    name = "brake_only"


@dataclasses.dataclass(frozen=True)
class BrakeDamping:
    """Brake as a physical damping (paper sec. 2, condition b + B > T K / 2):
    the motor renders tau_h, the brake renders the magnitude B_brake |omega_hat|.

    Because the brake torque opposes the *true* velocity continuously, it is
    physical damping (up to the sample-and-hold of its magnitude).
    """

    B_brake: float = 0.0
    name = "brake_damping"

    def __post_init__(self) -> None:
        object.__setattr__(self, "B_brake", nonnegative("B_brake", self.B_brake))


@dataclasses.dataclass(frozen=True)
class PowerSharing:
    """Power-flow sharing, paper eq. (8)-(10).

    tau_m = S tau_h, saturated at the motor (so tau_m = beta tau_h);
    brake magnitude |(1 - S) tau_h|. When P < 0 (restoring) S = 1, the
    brake is off; when P >= 0 S = beta and the brake takes the excess over
    the motor's saturation.
    """

    tau_sat: float | None = None
    name = "power_sharing"

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_sat", _opt("tau_sat", self.tau_sat, positive))


@dataclasses.dataclass(frozen=True)
class EnergyBounding:
    """Energy bounding, paper eq. (11), (12).

    Observer (paper sec. 4.1) E(n) = -sum_k [tau_mh(k) + tau_b(k) sigma(P)] omega_hat(k) T,
    with tau_b the signed brake torque (opposing omega_hat). S as eq. (10)
    while E >= 0, else S = beta (1 - sigma): when E < 0 and P < 0 the motor
    is off and the brake (magnitude |tau_h|) dissipates the created energy;
    when P >= 0 the motor may work again (dissipative). alpha = sigma(P)
    (beta - 1) + 1 (eq. 12) is logged. E uses the *commanded* torques of
    sample k and the estimated velocity of sample k, as the paper writes it.

    ``observer`` chooses how E pairs torques with motion (:data:`OBSERVERS`):

    * ``"paper"`` (default): as above. It pairs the torques held over
      [kT, (k+1)T) with omega_hat(k), the (filtered) velocity of the samples
      *before* kT. When the brake engages it stops the shaft within the
      sample, yet E credits it |tau_b| |omega_hat(k)| T, at the speed before
      it engaged; with a soft hand (k_h = 5 N m/rad, k2 = 340 N m/rad on
      the bench's energy-bounding scenario) E credits the brake 38 mJ
      against the 20 mJ it dissipates, stays near 0 while the motor puts
      43 mJ into the shaft, and the operator gets 21.5 mJ back (the eq. 11
      guarantee assumes E measures the port energy;
      tests/test_energy_bounding_observer.py).
    * ``"displacement"``: E(k) = E(k-1) - [tau_mh(k-1) dtheta*(k) -
      sigma(k-1) |tau_b(k-1)| |dtheta*(k)|], each torque paired with the
      encoder displacement over the sample it was held, as the
      Hannaford-Ryu observer does (Hannaford & Ryu 2002, "Time-domain
      passivity control of haptic interfaces";
      :class:`PassivityController`); sigma(k-1) is that of the sample the
      torques were commanded in, as the paper's observer takes sigma with
      the torques. A shaft the brake holds still credits no brake work. With
      an ideal encoder, no current-loop lag and no fractional delay the
      motor term is exactly minus the motor's work, and the brake term is at
      most the brake's dissipation (a friction limit F held over a sample
      dissipates F int |omega| dt >= F |dtheta|). The switch of eq. (11) is
      unchanged (P from omega_hat), so E's floor is no longer one sample's
      cost -tau_max max|omega_hat| T: after a reversal the filtered
      omega_hat lags the motion, and a motor that P >= 0 lets work may push
      along the displacement (the soft-hand grid of the bench: E down to
      -1.7 mJ, the operator passive at every point).
    """

    tau_sat: float | None = None
    observer: str = "paper"
    name = "energy_bounding"

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_sat", _opt("tau_sat", self.tau_sat, positive))
        object.__setattr__(self, "observer", _observer(self.observer))


@dataclasses.dataclass(frozen=True)
class StiffnessBounding:
    """Stiffness bounding, paper eq. (13), (14).

    tau_sb is the motor's share of tau_h (eq. 13, "the effective torque sent
    to the motor"); dtheta = theta*(k) - theta*(k-1), D = tau_h(k) - tau_sb(k-1).

    * **In general** (loading, at rest, or unloading a soft environment):
      tau_sb(k) = tau_sb(k-1) + sign(D) min(|D|, k_lim |dtheta|): eq. (13)
      written without the division (with a quantized encoder dtheta is often
      0, docs/conventions.md, "The encoder"), so the motor's incremental
      stiffness never exceeds k_lim.
    * **Unloading a stiff environment** (moving with the push of tau_h,
      tau_h dtheta > 0, tau_sb on tau_h's side, and tau_h fell by more than
      k_lim |dtheta| since k-1): eq. (13) read as sec. 4.2's text says, the
      controller deduces the *environment's* stiffness from the variation of
      its torque, here above k_lim, so the second case applies,
      tau_sb(k) = k_lim dtheta + tau_sb(k-1) with the signed displacement:
      tau_sb goes back along k_lim, tau_sb(k-1) - sign(tau_sb) min(k_lim
      |dtheta|, |tau_sb|) (not past 0). The literal ratio
      (tau_h(k) - tau_sb(k-1)) / dtheta is negative at the first unloading
      sample (tau_sb lags below tau_h), which would jump the motor up to
      tau_h; and the symmetric form above would raise tau_sb towards tau_h
      while leaving. Either makes the motor push harder than its k_lim
      spring and, a few samples later, harder than the wall (tau_sb
      falling at k_lim while tau_h falls at K). A wall stiffer than k_lim is
      thus unloaded by the motor along its k_lim spring, back to about 0 at
      the wall's surface; the brake is off (P < 0: it cannot restore energy,
      paper sec. 4.1). tau_h(k-1) is kept in the controller state ``tau_prev``.
    * **Never beyond tau_h** on its side: where tau_sb tau_h > 0,
      |tau_sb| <= |tau_h| (S = tau_sb / tau_h <= 1: beta of eq. 14 is an
      unsaturation ratio, <= 1 like eq. 8's). A larger tau_sb would make the
      motor push harder than the wall, or, while the brake renders the
      difference, make the brake hold the device inside the wall.
      This can move tau_sb by more than k_lim |dtheta| (towards 0 only).
    * **Release reset** (our choice, as in :class:`EnergyStiffnessBounding`):
      tau_sb = 0 where tau_h = 0, so that the motor does not keep a lagging
      torque in free space.

    The motor gets sat(tau_sb) (beta of eq. 14 times tau_h, in both power
    phases); while dissipating (P >= 0) the brake supplies the part of
    tau_h - tau_m that opposes the velocity (all of it at rest).
    Implemented by ``stabkit.simulation.control_laws.bound_np`` / ``bound_nb``.
    """

    k_lim: float | None = None
    tau_sat: float | None = None
    name = "stiffness_bounding"

    def __post_init__(self) -> None:
        object.__setattr__(self, "k_lim", _opt("k_lim", self.k_lim, nonnegative))
        object.__setattr__(self, "tau_sat", _opt("tau_sat", self.tau_sat, positive))


@dataclasses.dataclass(frozen=True)
class EnergyStiffnessBounding(StiffnessBounding):
    """Energy and stiffness bounding running together (paper sec. 6: "these
    algorithms work simultaneously"; sec. 4.2: S of eq. 14 "is defined by (11)").

    As :class:`StiffnessBounding` (eq. 13, 14), plus the observer of
    :class:`EnergyBounding`, E(n) = -sum_k [tau_mh(k) + tau_b(k) sigma(P)] omega_hat(k) T
    (sec. 4.1, unchanged), with two additions needed once the motor's torque
    is the stiffness-bounded sat(tau_sb) rather than S tau_h:

    * **Energy switch on the motor's own power.** While E < 0 the motor is off
      (tau_m = 0, brake magnitude |tau_h|) if P < 0 (eq. 11, as the paper) *or*
      if its command would inject energy, tau_m,cmd omega_hat > 0 (motor port
      power -tau_m omega_hat < 0). In eq. (11) the environment's power P decides
      because there tau_m = beta tau_h has the sign of tau_h; with eq. (13)
      tau_sb lags tau_h, so for P >= 0 the motor may still push along the
      velocity (e.g. tau_h = 0 when leaving a spring stiffer than k_lim, where
      P = 0 counts as dissipative). With the extra condition every sample with
      E < 0 has -tau_m,cmd omega_hat >= 0 and, if P < 0, a brake opposing
      omega_hat, so E does not decrease while negative and
      E >= -tau_max max|omega_hat| T, as for :class:`EnergyBounding`. When
      P >= 0 and the motor is off, the brake renders tau_h (it opposes the
      velocity or holds).
    * **Release reset of tau_sb (our choice, shared with
      :class:`StiffnessBounding`).** When tau_h = 0 (the
      environment let go), tau_sb = 0 at once instead of eq. (13)'s bounded
      step. Otherwise tau_sb keeps its lag and moves only by k_lim |dtheta|,
      not at all at rest, so the motor keeps pushing with tau_h = 0 (up to
      tau_max, for tens of samples) while the brake holds against it, and
      with E >= 0 that push spends the observer's energy on the operator.
      Dropping the motor's torque to 0 cannot inject energy (the motor's port
      power is then 0). At this one sample |d tau_m| may exceed
      k_lim |dtheta*|; the next contact rises from tau_sb = 0 under eq. (13).

    The observer keeps sigma(P) of eq. (11), not sigma of the motor's power:
    with the switch above, E cannot decrease while negative either way. Counting
    the brake in the new motor-off case (P >= 0) would credit the motor's
    observer with the brake's dissipation of a dissipative environment torque.
    That is the coupled observer E_c that sec. 4.1 rejects, because the brake
    (2 N m) is far stronger than the motor. And E stays comparable with
    :class:`EnergyBounding`'s. :class:`EnergyBounding` is unchanged.

    ``observer``: ``"paper"`` (default) or ``"displacement"``, as for
    :class:`EnergyBounding`.
    """

    observer: str = "paper"
    name = "energy_stiffness_bounding"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "observer", _observer(self.observer))


@dataclasses.dataclass(frozen=True)
class PassivityController:
    """Hannaford-Ryu passivity observer / controller on the motor-only device.

    Hannaford & Ryu 2002, "Time-domain passivity control of haptic
    interfaces" (IEEE T-RA 18(1)), impedance-causality series PC, sampled form:
    the observer sums the energy that entered through the motor port,
    E_obs(k) = E_obs(k-1) - tau(k-1) (theta*(k) - theta*(k-1)) (held torque
    times quantized displacement, so it sees the ZOH's energy); if
    E_obs(k) < 0 and omega_hat != 0 a variable damper
    alpha = -E_obs(k) / (T omega_hat^2) is added: tau(k) = tau_h - alpha omega_hat
    (its dissipation shows in the next sample's observer). The logged
    ``alpha`` series holds this damper [N m s/rad].
    """

    name = "passivity_controller"


@dataclasses.dataclass(frozen=True)
class KimRyuEnergyBounding:
    """Kim-Ryu energy bounding (EBA) on the motor-only device.

    Kim & Ryu 2004, "Energy bounding algorithm based on passivity theorem for
    stable haptic interaction control" (HAPTICS'04). The energy generated by
    the ZOH in a sample is bounded by the energy the physical damping can
    consume. Implementation (documented approximation): a reservoir
    E(k) = E(k-1) + b_eff dtheta(k)^2 / T - G(k), where
    G(k) = -(1/2) (tau(k) - tau(k-1)) dtheta(k) is the energy the ZOH
    generates through the torque change (the held torque lags the continuous
    one by half a sample; a spring tau = -K theta gives G = K dtheta^2 / 2,
    Colgate & Schenkel 1997). When G(k) would exceed E(k-1) + b_eff
    dtheta^2/T the torque change is shortened so that E(k) = 0. With an
    empty reservoir this is |d tau| <= (2 b_eff / T) |dtheta|, i.e. the
    k_lim = 2 b / T of Colgate & Schenkel, as Kim & Ryu show. When the
    quantized position did not move (dtheta = 0) the estimate says nothing;
    then only changes that reduce |tau| are let through (our choice), so a
    bounded backlog is not released at once at rest.
    """

    b_eff: float | None = None
    name = "kim_ryu"

    def __post_init__(self) -> None:
        object.__setattr__(self, "b_eff", _opt("b_eff", self.b_eff, nonnegative))
