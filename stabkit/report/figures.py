"""Figures of the report, drawn from result objects (no computation here).

Each function takes results and returns a :class:`~.document.Figure` holding
inline SVG. The analysis results draw themselves (``result.plot(ax)``); the
multi-panel figures of the paper (Fig. 8, Fig. 9) are laid out here from a
simulation member's series.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .document import Figure
from .svg import figure_to_svg, new_figure


def from_plot(fig_id: str, result: Any, caption: str, size: tuple[float, float] = (6.4, 4.2), **plot_kw: Any) -> Figure:
    """A figure of one result drawn by its own ``plot(ax)`` method."""
    fig, ax = new_figure(*size)
    result.plot(ax=ax, **plot_kw)
    return Figure(fig_id, figure_to_svg(fig, title=caption), caption)


def regions_figure(active: Any, passive: Any | None, caption: str) -> Figure:
    """Paper Fig. 3: R_H* with -1/H for the motor (left) and the brake (right)."""
    import matplotlib.pyplot as plt

    n = 2 if passive is not None else 1
    fig, axes = plt.subplots(1, n, figsize=(6.2 * n, 4.8), layout="constrained", squeeze=False)
    active.plot(ax=axes[0, 0])
    axes[0, 0].set_title("active (motor) rendering: $R_H^*$ and $-1/H$")
    if passive is not None:
        passive.plot(ax=axes[0, 1])
        axes[0, 1].set_title("passive (brake) rendering: $V/(j\\omega)$ and $-1/H_b$")
    return Figure("fig-regions", figure_to_svg(fig, title=caption), caption)


def kb_plane_figure(region: Any, passive_B: np.ndarray, passive_K: np.ndarray,
                    points: Mapping[str, np.ndarray] | None, caption: str) -> Figure:
    """(K, B) plane: passivity boundary, exact stability boundary, simulated points."""
    fig, ax = new_figure(6.8, 4.6)
    ax.plot(region.B, region.K_max, color="#1f78b4", lw=2, label="exact stability boundary")
    ax.plot(passive_B, passive_K, color="#33a02c", lw=2, ls="--", label="passivity boundary (Colgate-Schenkel)")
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
    ax.set_xlabel("virtual damping B [N m s/rad]")
    ax.set_ylabel("virtual stiffness K [N m/rad]")
    top = ax.get_ylim()[1]
    ax.set_ylim(0, 1.5 * top)  # headroom: the legend sits above the data, not on it
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", ncols=2)
    ax.set_title(f"(K, B) plane, delay d = {region.delay}")
    return Figure("fig-kb", figure_to_svg(fig, title=caption), caption)


def _events_on(ax: Any, events: Sequence[tuple[float, str]], names: Sequence[str]) -> None:
    seen = set()
    for t, name in events:
        if name in names and name not in seen:
            ax.axvline(t, color="0.5", lw=0.8, ls=":")
            ax.annotate(name.replace("_", " "), (t, 1.0), xycoords=("data", "axes fraction"),
                        rotation=90, va="top", ha="right", fontsize=7, color="0.3")
            seen.add(name)


def fig8_figure(t: np.ndarray, m: Mapping[str, np.ndarray], events: Sequence[tuple[float, str]], caption: str) -> Figure:
    """Paper Fig. 8: reference, motor and brake torques, the observer, S(u) and alpha(u)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7.6, 8.4), sharex=True, layout="constrained")
    ax = axes[0]
    ax.plot(t, m["theta"], color="k", lw=1.2, label="theta")
    ax.set_ylabel("angle [rad]")
    ax.legend(fontsize=8, loc="upper left")
    _events_on(ax, events, ("contact", "reversal", "observer_negative", "observer_nonnegative"))
    ax = axes[1]
    ax.plot(t, m["tau_h"], color="k", lw=1.0, label=r"reference $\tau_h$")
    ax.plot(t, m["tau_m"], color="#1f78b4", lw=1.2, label=r"motor $\tau_m$")
    ax.plot(t, -np.sign(m["tau_h"]) * 0 + _signed_brake(m), color="#e66101", lw=1.2, label=r"brake $\tau_b$ (signed)")
    ax.set_ylabel("torque [N m]")
    ax.legend(fontsize=8, loc="lower left")
    ax = axes[2]
    ax.plot(t, m["E"] * 1e3, color="#6a3d9a", lw=1.2, label="motor energy observer E")
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_ylabel("E [mJ]")
    ax.legend(fontsize=8, loc="upper left")
    ax = axes[3]
    ax.plot(t, m["S"], color="#1f78b4", lw=1.2, label="S(u) (eq. 10-11)")
    ax.plot(t, m["alpha"], color="#33a02c", lw=1.2, ls="--", label=r"$\alpha$(u) (eq. 12)")
    ax.set_ylim(-0.05, 1.1)
    ax.set_ylabel("ratio")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8, loc="lower left")
    for a in axes:
        a.grid(True, alpha=0.3)
    return Figure("fig-8", figure_to_svg(fig, title=caption), caption)


def _signed_brake(m: Mapping[str, np.ndarray]) -> np.ndarray:
    # The brake torque opposes the velocity; tau_b in the series is its magnitude.
    return -np.sign(m["omega"]) * m["tau_b"]


def fig9_figure(m: Mapping[str, np.ndarray], theta_w: float, fits: Mapping[str, float], caption: str,
                compression: slice = slice(None)) -> Figure:
    """Paper Fig. 9: torque against angle, with motor, brake and total shares, while compressing."""
    fig, ax = new_figure(6.8, 4.6)
    m = {k: np.asarray(v)[compression] for k, v in m.items() if k != "t"}
    th = m["theta"]
    inside = th >= theta_w - 0.002
    tm = -m["tau_m"]
    tb = np.abs(m["tau_b"])
    ax.plot(th[inside], tm[inside], color="#1f78b4", lw=1.2, label=f"motor (fit {fits.get('motor', float('nan')):.3g} N m/rad)")
    ax.plot(th[inside], tb[inside], color="#e66101", lw=1.2, label=f"brake (fit {fits.get('brake', float('nan')):.3g} N m/rad)")
    ax.plot(th[inside], tm[inside] + tb[inside], color="k", lw=1.4, label=f"total (fit {fits.get('total', float('nan')):.3g} N m/rad)")
    ax.plot(th[inside], -m["tau_h"][inside], color="0.6", lw=0.8, ls="--", label="reference")
    ax.axvline(theta_w, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("angle [rad]")
    ax.set_ylabel("resisting torque [N m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("high-stiffness wall with stiffness bounding")
    return Figure("fig-9", figure_to_svg(fig, title=caption), caption)
