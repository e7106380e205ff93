r"""Nyquist regions of the haptic loop (paper sec. 2, Fig. 3).

The paper's section 2 reads the characteristic equation
``1 + H(e^{jwT}) G(jw) = 0`` as the intersection of the *Nyquist region* of
G (every value the operator + device can take) with the locus
``-1/H(e^{jwT})``. This module makes that construction exact.

Fig. 3a-3c: the admittance disk V
---------------------------------
The operator is any passive impedance, ``Re Z0(jw) >= 0`` (closed right half
plane, Fig. 3a). Adding the device ``Jjw + b`` shifts it right by b (Fig. 3b):
the reactance ``jwJ`` is absorbed, because ``x -> x + jwJ`` maps the closed
right half plane onto itself and Z0 may already contain any reactance. So the
set of total impedances at any w is ``{b + x : Re x >= 0}`` and the admittance
(torque -> velocity) is

    V = {1/(b + x) : Re x >= 0} = closed disk, centre 1/(2b), radius 1/(2b)

(Fig. 3c): the Moebius map ``y -> 1/y`` sends the line ``Re y = b`` to the
circle through 0 and 1/b symmetric about the real axis, and the half plane
``Re y >= b`` (which contains y = infinity but not 0) to its inside. In
formulas, ``|v - 1/(2b)| <= 1/(2b)  <=>  Re(1/v) >= b``.

Fig. 3d: the region R_H*(w) of the active (motor) interface
------------------------------------------------------------
With a motor behind a zero-order hold, the loop from the reference torque
back to the *sampled* position is not ``V/(jw)``: the hold "injects energy
in an amount proportional to the displayed force" (paper sec. 2, citing
Colgate & Schenkel). We take the reading that makes the region test
*equivalent* to the exact passivity condition of Colgate & Schenkel (1997,
Theorem; Abbott & Okamura 2005, eq. 6): the sampled-data loop is passive iff
for every ``0 < wT <= pi``

    b > g_H(w) = Re{ c(w) H(e^{jwT}) },   c(w) = T (1 - e^{-jwT}) / (2 (1 - cos wT)).   (CS)

Writing the locus point ``p = -1/H`` and ``v = -p/c``, the violation
``g_H(w) >= b`` reads ``Re(1/v) >= b``, i.e. ``v in V``. Hence

    R_H*(w) = -c(w) V = { T/(e^{jwT} - 1) * v : v in V },

the disk V carried through ``-c(w) = T/(e^{jwT} - 1) = e^{-jwT/2} / (j w_T)``,
``w_T = (2/T) sin(wT/2)``: the sampled integrator (torque -> velocity ->
sampled position) with the hold's half-sample lag ``e^{-jwT/2}``. For small wT,
``-c ~ 1/(jw) - T/2``: the disk ``V/(jw)`` of the continuous loop (centred on
the negative imaginary axis) shifted left by ``T/2`` times V: into the third
quadrant, as the paper says. Derived with sympy (``_region_closed_form``;
``_active_disks`` evaluates the derived expressions with numpy):

    centre(w) = -T/(4b) - j (T/(4b)) cot(wT/2),   radius(w) = T / (4 b sin(wT/2)).

Every disk passes through 0 and through ``-T/(2b)`` on the negative real axis.

Consequences, both exact:

(i)  ``-1/H(e^{jwT})`` lies in ``R_H*(w)`` for some w  <=>  (CS) fails, for any
     LTI H (not only springs). Raising the gain kappa of the environment from
     0, the locus ``-1/(kappa H)`` first touches the regions at
     ``kappa* = b / max_w g_H(w)`` (``contact_gain``), at the frequency of the
     maximum (``first_contact_omega``).
(ii) Pure spring ``H = K z^{-d}``: ``g = (KT/2) sin((d + 1/2) wT) / sin(wT/2)``, a
     Dirichlet kernel bounded by its limit ``(2d + 1) KT/2`` at ``w -> 0``.
     The first contact is as ``w -> 0``; for ``d = 0`` the bound is reached
     at every w: the point ``-1/K = -T/(2b)`` is on every circle, so
     ``k_lim = 2b/T`` (paper sec. 2 and 4.2), and with delay
     ``K = 2b/((2d+1)T)`` (Colgate & Schenkel 1997 with delay).

Note this is the *passivity* region (the paper's construction). Exact
discrete-time stability of the loop with no operator allows larger K
(Gil et al. 2004; Diolaiti et al. 2006).

The passive (brake) interface, Fig. 2b
---------------------------------------
A brake holds no energy and no hold acts on its direction: its torque is
``-|tau_h| sgn(theta_dot)`` (Karnopp model, docs/conventions.md, "The brake"). Its first-harmonic
equivalent ``H_b`` (:func:`~stabkit.analysis.describing.brake_rendering_gain`,
command taken through the hold ``H(e^{jwT})(1 - e^{-jwT})/(jwT)``) has the
impedance ``H_b/(jw)`` with real part ``>= 2|H|/(pi w) > 0``: "the locus of the
actuator and of the virtual environment occupies the right half plane"
(paper sec. 2). The region is the continuous ``V/(jw)`` (no hold), the locus
``-1/H_b``; ``-1/H_b in V/(jw)`` would need ``Re(-H_b/(jw)) >= b > 0``, which
never happens: no intersection for any H, as the paper argues. The code does
not assume this, it evaluates the same disk test.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from .._checks import positive
from ._delay import delay_samples
from ..errors import InputError
from ..plotting import PlotHandle, axes_or_new, merged
from ._result import Result
from .describing import brake_rendering_gain
from .transfer import TFLike, as_tf, delayed, unit_circle_response

__all__ = ["RegionsResult", "ContactStiffness", "nyquist_regions", "min_contact_stiffness"]


@functools.lru_cache(maxsize=None)
def _region_closed_form() -> dict[str, Any]:
    """Derive the region R_H*(w) and the spring contact limit with sympy.

    Returns lambdified ``centre_re, centre_im, radius`` as functions of
    ``(theta, T, b)`` (theta = wT), ``c_re, c_im`` of ``(theta, T)``, and
    ``spring_limit(d, T)`` = lim_{theta -> 0} Re{c e^{-j d theta}}. The
    derivation also checks that ``-T/(2b)`` lies on every circle.
    """
    import sympy as sp

    th, T, b = sp.symbols("theta T b", positive=True)
    d = sp.symbols("d", integer=True, nonnegative=True)
    c = T * (1 - sp.exp(-sp.I * th)) / (2 * (1 - sp.cos(th)))  # (CS) weight
    c = sp.expand_complex(c)
    c_re = sp.simplify(sp.re(c))
    c_im = sp.simplify(sp.im(c))
    # R_H* = -c V, V = disk(1/(2b), 1/(2b))
    centre_re = sp.simplify(-c_re / (2 * b))
    centre_im = sp.simplify(-c_im / (2 * b))
    radius = sp.simplify(sp.sqrt(c_re**2 + c_im**2) / (2 * b))
    on_circle = sp.simplify((-T / (2 * b) - centre_re) ** 2 + centre_im**2 - radius**2)
    if on_circle != 0:  # pragma: no cover - a property of the derivation
        raise RuntimeError(f"derivation check failed: {on_circle}")
    g_spring = sp.simplify(sp.re(sp.expand_complex(c * sp.exp(-sp.I * d * th))))
    spring_limit = sp.limit(g_spring, th, 0)  # (2d + 1) T / 2
    lam = functools.partial(sp.lambdify, modules="numpy")
    return {
        "centre_re": lam((th, T, b), centre_re),
        "centre_im": lam((th, T, b), centre_im),
        "radius": lam((th, T, b), radius),
        "c_re": lam((th, T), c_re),
        "c_im": lam((th, T), c_im),
        "spring_limit": lam((d, T), spring_limit),
        "exprs": {
            "c_re": c_re,
            "c_im": c_im,
            "centre_re": centre_re,
            "centre_im": centre_im,
            "radius": radius,
            "g_spring": g_spring,
            "spring_limit": spring_limit,
        },
    }


def _active_disks(theta: np.ndarray, T: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres and radii of R_H*(w) at ``theta = w T``: :func:`_region_closed_form`'s expressions in numpy.

    The same expressions, written out so that a report does not import sympy
    and simplify them (about a second); ``tests/test_regions.py`` checks them
    against the sympy derivation.
    """
    theta = np.asarray(theta, dtype=float)
    cos1 = np.cos(theta) - 1
    centre_re = -1 / 4 * T / b
    centre_im = (1 / 4) * T * np.sin(theta) / (b * cos1)
    radius = (1 / 4) * T * np.sqrt(2 - 2 * np.cos(theta)) / (b * np.abs(cos1))
    return centre_re + 1j * centre_im, radius


@dataclasses.dataclass(frozen=True)
class RegionsResult(Result):
    """Nyquist regions R(w) (disks) and the locus of the environment.

    Attributes
    ----------
    mode : str
        ``"active"`` (motor through a ZOH: R_H*) or ``"passive"`` (brake: V/(jw)).
    J, b, T : float
        Device inertia [kg m^2], damping [N m s/rad], sampling period [s].
    delay : int
        Samples of delay applied to H.
    omega : ndarray
        Frequencies [rad/s], ascending, in (0, pi/T].
    centre, radius : ndarray
        Disk R(w) in the plane of -1/H (position per torque, [rad/(N m)]).
    locus : ndarray or None
        ``-1/H(e^{jwT})`` (active) or ``-1/H_b(w)`` (passive); None if no H.
    kappa : ndarray or None
        Gain of H at which the locus touches R(w) at each w (inf: never).
    intersects : bool
        True if the locus enters a region (``contact_gain <= 1``): in active
        mode exactly when the Colgate-Schenkel passivity condition fails.
    contact_gain : float
        Smallest gain kappa* at which ``-1/(kappa H)`` touches a region.
    first_contact_omega : float
        Frequency [rad/s] of that first contact (lowest w among ties; nan if never).
    first_contact_point : complex
        ``-1/(kappa* H)`` at the first contact (on the circle); nan if never.
    """

    mode: str
    J: float
    b: float
    T: float
    delay: int
    omega: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    locus: np.ndarray | None
    kappa: np.ndarray | None
    intersects: bool
    contact_gain: float
    first_contact_omega: float
    first_contact_point: complex

    _units = {
        "J": "kg m^2",
        "b": "N m s/rad",
        "T": "s",
        "delay": "samples",
        "first_contact_omega": "rad/s",
        "first_contact_point": "rad/(N m)",
    }

    def as_dict(self) -> dict[str, Any]:
        """Scalar fields as a plain dict, plus the complex ``first_contact_point``.

        Returns
        -------
        dict
            mode, J, b, T, delay, intersects, contact_gain,
            first_contact_omega and first_contact_point [rad/(N m)] (arrays
            left out).
        """
        out = super().as_dict()
        out["first_contact_point"] = self.first_contact_point
        return out

    def plot(self, ax: Any = None, n_disks: int = 12, **kwargs: Any) -> PlotHandle:
        """Draw a sample of disks (semi-transparent), the locus and the first contact.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (a new figure when ``None``).
        n_disks : int
            Number of disks drawn (w T evenly from pi/8 to pi).
        **kwargs
            matplotlib line properties of the environment's locus.

        Returns
        -------
        PlotHandle
            ``lines``: the locus.
        """
        import matplotlib.pyplot as plt
        from matplotlib.patches import Circle

        ax = axes_or_new(ax)
        n = self.omega.size
        # Disks at w T from pi/8 to pi: lower frequencies give ever larger disks
        # (radius T / (4 b sin(w T / 2))) that all pass through 0 and -T/(2b) too.
        wT = self.omega * self.T
        targets = np.linspace(np.pi / 8, np.pi, min(n_disks, n))
        idx = np.unique([int(np.argmin(np.abs(wT - x))) for x in targets])
        cmap = plt.get_cmap("viridis")
        # Outlines, coloured from low (dark) to high (light) frequency: filled
        # disks of every frequency would cover the whole half plane.
        for k, i in enumerate(idx):
            ax.add_patch(
                Circle(
                    (self.centre[i].real, self.centre[i].imag),
                    self.radius[i],
                    fill=False,
                    color=cmap(k / max(len(idx) - 1, 1)),
                    alpha=0.9,
                    lw=1.0,
                    label="disk boundaries, low to high ω" if k == 0 else None,
                )
            )
        last = idx[-1]
        ax.add_patch(Circle((self.centre[last].real, self.centre[last].imag), self.radius[last],
                            color=cmap(1.0), alpha=0.15, lw=0))
        if self.mode == "active":
            scale = self.T / (2 * self.b)
            ax.plot([-scale], [0.0], "k+", ms=10, label="−T/(2b)")
        else:
            scale = 1.0 / (2 * self.b * self.omega[-1])
        pts = [0.0 + 0.0j, -scale + 0j]
        lines = []
        if self.locus is not None:
            fin = np.isfinite(self.locus)
            lab = r"locus $-1/H(e^{j\omega T})$" if self.mode == "active" else r"locus $-1/H_b$ (brake)"
            loc = self.locus[fin]
            if np.ptp(loc.real) + np.ptp(loc.imag) < 1e-9 * max(np.max(np.abs(loc)), 1e-300):
                lines = ax.plot([loc[0].real], [loc[0].imag], **merged(
                    {"marker": "s", "ls": "none", "color": "r", "ms": 6, "label": lab + " (a point: pure spring)"},
                    kwargs))
            else:
                lines = ax.plot(loc.real, loc.imag, **merged({"color": "r", "lw": 1.5, "label": lab}, kwargs))
            pts.extend(self.locus[fin][:: max(1, fin.sum() // 200)])
        if np.isfinite(self.first_contact_point):
            p = self.first_contact_point
            ax.plot([p.real], [p.imag], "ko", label="first contact (gain %.3g)" % self.contact_gain)
            pts.append(p)
        pts = np.asarray(pts)
        span = max(np.max(np.abs(pts)), scale) * 1.6
        lo = np.median(pts.real)
        ax.set_xlim(lo - span, lo + span)
        ax.set_ylim(-span, span)
        ax.set_aspect("equal", adjustable="box")
        ax.axhline(0, color="0.6", lw=0.5)
        ax.axvline(0, color="0.6", lw=0.5)
        ax.set_xlabel("Re [rad/(N m)]")
        ax.set_ylabel("Im [rad/(N m)]")
        title = r"$R_H^*(\omega)$ (active, ZOH)" if self.mode == "active" else r"$V/(j\omega)$ (passive, brake)"
        ax.set_title(f"Nyquist regions: {title}")
        ax.legend(loc="best", fontsize="small")
        return PlotHandle(ax, lines)


def _omega_grid(T: float, omega: Any) -> np.ndarray:
    wN = math.pi / T
    if omega is None:
        return np.geomspace(1e-4 * wN, wN, 4000)
    try:
        w = np.sort(np.atleast_1d(np.asarray(omega, dtype=float)).ravel())
    except (TypeError, ValueError):
        raise InputError("omega", "expected an array of frequencies [rad/s]") from None
    if w.size == 0 or not np.all(np.isfinite(w)) or w[0] <= 0 or w[-1] > wN * (1 + 1e-12):
        raise InputError("omega", f"frequencies must be finite, > 0 and <= pi/T = {wN:g} rad/s")
    return np.minimum(w, wN)


def _disk_contact(p: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Gain kappa >= 0 at which p/kappa enters a disk through 0 with given centre.

    ``|p/k - C|^2 <= |C|^2  <=>  |p|^2 <= 2 k Re(p conj C)``. inf if never.
    """
    num = np.abs(p) ** 2
    den = 2.0 * np.real(p * np.conj(centre))
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
    k = np.where(np.isfinite(p), k, np.inf)  # H(e^{jwT}) = 0: locus at infinity
    k = np.where(p == 0, 0.0, k)  # pole of H on the unit circle: touches at 0
    return k


def nyquist_regions(
    J: float,
    b: float,
    T: float,
    H: TFLike | None = None,
    delay: int = 0,
    omega: Any = None,
    mode: str = "active",
) -> RegionsResult:
    """Nyquist regions of the operator + device seen by the environment (paper sec. 2, Fig. 3).

    Parameters
    ----------
    J : float
        Inertia [kg m^2] (> 0; it does not move the regions, see module doc).
    b : float
        Physical damping [N m s/rad] (> 0: V is a disk of radius 1/(2b)).
    T : float
        Sampling period [s].
    H : control.TransferFunction or (num, den), optional
        Environment ``tau = -H(z) theta*`` (descending powers of z). Without
        it only the regions are computed.
    delay : int
        Extra samples of delay, ``z^{-d} H(z)``.
    omega : array_like, optional
        Frequencies [rad/s] in (0, pi/T]; default 4000 log-spaced points
        from 1e-4 pi/T to pi/T.
    mode : {"active", "passive"}
        ``"active"``: motor through a ZOH, regions R_H*(w) = -c(w) V
        (Colgate & Schenkel 1997 reading of the paper's Fig. 3d).
        ``"passive"``: brake (Fig. 2b), regions V/(jw) and the brake's
        first-harmonic locus.

    Returns
    -------
    RegionsResult

    Raises
    ------
    InputError
        Bad device values, improper H, bad omega or mode.

    Examples
    --------
    >>> from stabkit.analysis.transfer import wall_tf
    >>> r = nyquist_regions(1e-4, 2.5e-3, 2e-4, H=wall_tf(20.0, 0.0, 2e-4))
    >>> r.intersects, round(r.contact_gain, 6)
    (False, 1.25)
    """
    J = positive("J", J)
    b = positive("b", b)
    T = positive("T", T)
    d = delay_samples(delay)
    if mode not in ("active", "passive"):
        raise InputError("mode", f"expected 'active' or 'passive', got {mode!r}")
    w = _omega_grid(T, omega)
    theta = w * T
    if mode == "active":
        centre, radius = _active_disks(theta, T, b)
    else:
        centre = 1.0 / (2.0 * b * 1j * w)
        radius = 1.0 / (2.0 * b * w)

    locus = kappa = None
    gain, w_c, p_c = math.inf, math.nan, complex(math.nan, math.nan)
    if H is not None:
        num, den = as_tf(H, T)
        num, den = delayed(num, den, d)
        with np.errstate(divide="ignore", invalid="ignore"):
            Hw = unit_circle_response(num, den, theta)
            if mode == "passive":
                hold = (1.0 - np.exp(-1j * theta)) / (1j * theta)
                Hcmd = Hw * hold
                Hw = brake_rendering_gain(np.where(np.isfinite(Hcmd), Hcmd, 0.0))
            locus = -1.0 / Hw
        kappa = _disk_contact(locus, centre)
        gain = float(np.min(kappa))
        if math.isfinite(gain):
            i = int(np.argmax(kappa <= gain * (1 + 1e-9) + 1e-300))
            w_c = float(w[i])
            p_c = complex(locus[i] / gain) if gain > 0 else 0j
    return RegionsResult(
        mode=mode,
        J=J,
        b=b,
        T=T,
        delay=d,
        omega=w,
        centre=centre,
        radius=radius,
        locus=locus,
        kappa=kappa,
        intersects=bool(gain <= 1.0 + 1e-9),
        contact_gain=gain,
        first_contact_omega=w_c,
        first_contact_point=p_c,
    )


@dataclasses.dataclass(frozen=True)
class ContactStiffness(Result):
    """Stiffness at which ``-1/K`` first touches R_H* (active mode).

    Attributes
    ----------
    K : float
        ``b / lim_{w->0} Re{c(w) e^{-jdwT}} = 2b/((2d+1)T)`` [N m/rad].
    b, T : float
        Device damping and sampling period.
    delay : int
        Samples of delay d.
    contact_omega : float
        0.0: the contact is reached as w -> 0 (for d = 0, at every w).
    contact_point : float
        ``-1/K`` [rad/(N m)] (``-T/(2b)`` for d = 0).
    """

    K: float
    b: float
    T: float
    delay: int
    contact_omega: float
    contact_point: float

    _units = {"K": "N m/rad", "b": "N m s/rad", "T": "s", "delay": "samples", "contact_omega": "rad/s",
              "contact_point": "rad/(N m)"}

    def __float__(self) -> float:
        return self.K


def min_contact_stiffness(J: float, b: float, T: float, delay: int = 0) -> ContactStiffness:
    """Smallest pure stiffness whose locus ``-1/(K z^{-d})`` touches R_H*(w).

    ``g(w) = K Re{c(w) e^{-jdwT}} = (KT/2) sin((d+1/2)wT)/sin(wT/2)`` is K T/2
    times a Dirichlet kernel, ``1 + 2 sum_{k=1}^d cos(k wT) <= 2d + 1`` with
    the bound reached as ``w -> 0`` (sympy limit in ``_region_closed_form``). So
    the first contact is ``K = 2b/((2d+1)T)``: ``k_lim = 2b/T`` for d = 0
    (paper sec. 2 and 4.2; Colgate & Schenkel 1997), ``2b/(3T)`` for d = 1.

    Parameters
    ----------
    J : float
        Inertia [kg m^2] (validated; does not enter).
    b : float
        Damping [N m s/rad] > 0.
    T : float
        Sampling period [s] > 0.
    delay : int
        Samples of delay.

    Returns
    -------
    ContactStiffness
    """
    positive("J", J)
    b = positive("b", b)
    T = positive("T", T)
    d = delay_samples(delay)
    K = b / float(_region_closed_form()["spring_limit"](d, T))
    return ContactStiffness(K=K, b=b, T=T, delay=d, contact_omega=0.0, contact_point=-1.0 / K)
