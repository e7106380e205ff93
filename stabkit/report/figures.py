"""Figures of the report, drawn from result objects (no computation here).

Each function takes results and returns a :class:`~.document.Figure` holding
inline SVG. The analysis results draw themselves (``result.plot(ax)``); the
multi-panel figures of the paper (Fig. 8, Fig. 9) are laid out here from a
simulation member's series. Every figure is :data:`~.svg.WIDTH` wide with
the :data:`~.svg.STYLE` fonts, its legends outside the plotting area, and
every label in the units of the device's axis (:class:`~.units.Units`).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .document import Figure
from .svg import figure_to_svg, legend_outside, new_figure
from ..models.units import Units

ROTARY = Units()


def _finish(fig: Any, fig_id: str, caption: str, units: Units, legends: str | None = "right") -> Figure:
    """Units on every label, legends off the data, then the SVG."""
    from matplotlib.text import Text

    for ax in fig.axes:
        if legends and ax.get_legend() is not None:
            legend_outside(ax, legends)
    for t in fig.findobj(Text):
        t.set_text(units.text(t.get_text()))
    return Figure(fig_id, figure_to_svg(fig, title=caption), caption)


def from_plot(fig_id: str, result: Any, caption: str, units: Units = ROTARY, height: float = 3.8,
              legends: str = "right", **plot_kw: Any) -> Figure:
    """A figure of one result drawn by its own ``plot(ax)`` method."""
    fig, ax = new_figure(height)
    result.plot(ax=ax, **plot_kw)
    return _finish(fig, fig_id, caption, units, legends)


def zwidth_figure(zw: Any, caption: str, units: Units = ROTARY) -> Figure:
    """Paper Fig. 1: the Z-width bands; the hybrid edge drawn over the others so it stays visible."""
    fig, ax = new_figure(3.9)
    zw.plot(ax=ax)
    style_zwidth_edges(ax)
    ax.legend()
    return _finish(fig, "fig-zwidth", caption, units)


def style_zwidth_edges(ax: Any) -> None:
    """The hybrid edge dashed over the brake's (they coincide where the motor adds little); say what each edge is."""
    for line in ax.get_lines():
        if line.get_label().startswith("hybrid"):
            line.set_linestyle((0, (5, 2)))
            line.set_linewidth(2.2)
            line.set_zorder(5)
            line.set_label("hybrid (motor + brake): upper edge")
        elif line.get_label().startswith("brake"):
            line.set_label("brake: upper edge (dissipative)")


def regions_figure(active: Any, passive: Any | None, caption: str, units: Units = ROTARY) -> Figure:
    """Paper Fig. 3: R_H* with -1/H for the motor (left) and the brake (right)."""
    n = 2 if passive is not None else 1
    fig, axes = new_figure(4.6 if n == 2 else 3.8, 1, n, squeeze=False)
    active.plot(ax=axes[0, 0])
    axes[0, 0].set_title("active (motor) rendering: $R_H^*$ and $-1/H$")
    if passive is not None:
        passive.plot(ax=axes[0, 1])
        axes[0, 1].set_title("passive (brake) rendering: $V/(j\\omega)$ and $-1/H_b$")
    return _finish(fig, "fig-regions", caption, units, legends="below")


def kb_plane_figure(region: Any, passive_B: np.ndarray, passive_K: np.ndarray,
                    points: Mapping[str, np.ndarray] | None, caption: str, units: Units = ROTARY) -> Figure:
    """(K, B) plane: passivity boundary, exact stability boundary, simulated points.

    Points where the simulation and the analysis disagree (on stability or on
    passivity) are ringed.
    """
    fig, ax = new_figure(4.0)
    ax.plot(region.B, region.K_max, color="#1f78b4", lw=2, label="exact stability boundary")
    ax.plot(passive_B, passive_K, color="#33a02c", lw=2, ls="--", label="passivity boundary (Colgate–Schenkel)")
    if points is not None and len(points["K"]):
        st = np.asarray(points["stable"], bool)
        ps = np.asarray(points.get("passive", np.zeros_like(st)), bool) & st
        if ps.any():
            ax.plot(points["B"][ps], points["K"][ps], "o", ms=4, color="#1b7f3b",
                    label="simulated: stable and passive")
        sn = st & ~ps
        ax.plot(points["B"][sn], points["K"][sn], "o", ms=4, mfc="none", color="#1b7f3b",
                label="simulated: stable" + (", not passive" if "passive" in points else ""))
        ax.plot(points["B"][~st], points["K"][~st], "x", ms=5, color="#b3261e", label="simulated: unstable")
        if "predicted_stable" in points:
            pred = np.asarray(points["predicted_stable"], object)  # None: undecided, not a disagreement
            decided = np.array([v is not None for v in pred], bool)
            off = ((decided & (np.where(decided, pred, False).astype(bool) != st))
                   | (np.asarray(points["predicted_passive"], bool) != np.asarray(points["passive"], bool)))
            ax.plot(points["B"][off], points["K"][off], "s", ms=10, mfc="none", mec="#ff7f00", mew=1.6,
                    label=f"simulation ≠ analysis ({int(off.sum())} points)")
    ax.set_xlabel("virtual damping B [N m s/rad]")
    ax.set_ylabel("virtual stiffness K [N m/rad]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"(K, B) plane, delay d = {region.delay}")
    return _finish(fig, "fig-kb", caption, units)


#: Events of Fig. 8, top to bottom in the event strip, with their labels.
FIG8_EVENTS = (("contact", "contact"), ("reversal", "reversal"), ("motor_saturated", "motor saturated"),
               ("brake_on", "brake on"), ("observer_negative", "observer < 0"), ("power_negative", "power < 0"))


def fig8_figure(t: np.ndarray, m: Mapping[str, np.ndarray], smooth: Mapping[str, np.ndarray],
                events: Sequence[tuple[float, str]], caption: str, units: Units = ROTARY,
                window: float = 5e-3) -> Figure:
    """Paper Fig. 8: events, angle, torques, the observer, S(u) and alpha(u).

    ``smooth`` holds running means (over ``window`` seconds) of the fast-
    switching signals (``S``, ``tau_m``, ``tau_b_signed``): where the
    controller toggles every few samples they show the fraction of time on,
    not a solid block of toggles.
    """
    fig, axes = new_figure(8.6, 5, 1, sharex=True, height_ratios=(0.9, 1.4, 1.6, 1.2, 1.4))
    ev = axes[0]
    kinds = [(k, lab) for k, lab in FIG8_EVENTS if any(name == k for _, name in events)]
    labels = []
    for row, (kind, lab) in enumerate(kinds):
        ts = [tt for tt, name in events if name == kind]
        ev.plot(ts, np.full(len(ts), row), "|", ms=8, mew=0.5, color="0.15")
        labels.append(f"{lab} (×{len(ts)})" if len(ts) > 1 else lab)
    ev.set_yticks(range(len(kinds)), labels)
    ev.set_ylim(len(kinds) - 0.5, -0.5)
    ev.set_title("events (one mark per occurrence)", loc="left")
    ev.grid(True, axis="x", alpha=0.3)
    firsts = [next((tt for tt, name in events if name == k), None) for k in ("contact", "reversal")]
    ax = axes[1]
    ax.plot(t, m["theta"], color="k", lw=1.2, label="θ")
    ax.set_ylabel("angle [rad]")
    ax = axes[2]
    ax.plot(t, m["tau_h"], color="k", lw=1.0, label=r"reference $\tau_h$")
    ax.plot(t, smooth["tau_m"], color="#1f78b4", lw=1.3, label=r"motor $\tau_m$")
    ax.plot(t, smooth["tau_b_signed"], color="#e66101", lw=1.3, label=r"brake $\tau_b$ (signed)")
    ax.set_ylabel("torque [N m]")
    ax = axes[3]
    ax.plot(t, m["E"] * 1e3, color="#6a3d9a", lw=1.2, label="observer E")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_ylabel("E [mJ]")
    ax = axes[4]
    ax.plot(t, smooth["S"], color="#1f78b4", lw=1.3, label="S(u), eq. 10–11")
    ax.plot(t, m["alpha"], color="#33a02c", lw=1.2, ls="--", label="α(u), eq. 12")
    ax.set_ylim(-0.05, 1.1)
    ax.set_ylabel("ratio")
    ax.set_xlabel("time [s]")
    for a in axes:
        if a is not ev:
            a.grid(True, alpha=0.3)
            for tt in firsts:
                if tt is not None:
                    a.axvline(tt, color="0.5", lw=0.8, ls=":")
            a.legend()
    return _finish(fig, "fig-8", caption, units)


def _signed_brake(m: Mapping[str, np.ndarray]) -> np.ndarray:
    # The brake torque opposes the velocity; tau_b in the series is its magnitude.
    return -np.sign(m["omega"]) * m["tau_b"]


def fig9_figure(m: Mapping[str, np.ndarray], theta_w: float, fits: Mapping[str, float], caption: str,
                compression: slice = slice(None), units: Units = ROTARY) -> Figure:
    """Paper Fig. 9: torque against angle, with motor, brake and total shares, while compressing."""
    fig, ax = new_figure(3.9)
    m = {k: np.asarray(v)[compression] for k, v in m.items() if k != "t"}
    th = m["theta"]
    inside = th >= theta_w - 0.002
    tm = -m["tau_m"]
    tb = np.abs(m["tau_b"])
    K = units.stiffness
    ax.plot(th[inside], tm[inside], color="#1f78b4", lw=1.2, label=f"motor (fit {fits.get('motor', float('nan')):.3g} {K})")
    ax.plot(th[inside], tb[inside], color="#e66101", lw=1.2, label=f"brake (fit {fits.get('brake', float('nan')):.3g} {K})")
    ax.plot(th[inside], tm[inside] + tb[inside], color="k", lw=1.4, label=f"total (fit {fits.get('total', float('nan')):.3g} {K})")
    ax.plot(th[inside], -m["tau_h"][inside], color="0.6", lw=0.8, ls="--", label="reference")
    ax.axvline(theta_w, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("angle [rad]")
    ax.set_ylabel("resisting torque [N m]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title("high-stiffness wall with stiffness bounding")
    return _finish(fig, "fig-9", caption, units)
