"""Interactive Z-width explorer for Jupyter: sliders, live limits, a simulation a click away.

:class:`ZWidthExplorer` puts ipywidgets sliders on the virtual wall
``K + B (1 - z^-1)/T`` (paper eq. 1) and on the device (J, b, T, delay d,
the brake as a damper, paper sec. 2) and redraws, at every change, four
panels from the analyses' own results:

* the (K, B) plane: the exact stability boundary
  (:func:`~stabkit.analysis.stability.stability_region`), the passivity
  boundary (:func:`~stabkit.analysis.passivity.passive_K_max`, with delay)
  and the chosen point;
* the Z-width (:func:`~stabkit.analysis.zwidth.zwidth`, paper Fig. 1);
* the Nyquist regions R_H* and the locus of the chosen wall
  (:func:`~stabkit.analysis.regions.nyquist_regions`, paper Fig. 3);
* the closed-loop root locus with the chosen point's poles
  (:meth:`~stabkit.analysis.stability.StabilityResult.plot`).

Nothing is computed here that the analyses do not compute; this module only
calls them and draws. The analytic limits take well under a second; the
"simulate this point" button runs :func:`stabkit.simulation.simulate` on the
released device against the chosen wall and draws theta(t) and the energy
ledger. ipywidgets is an optional dependency (``pip install stabkit[notebook]``).
"""
from __future__ import annotations

import dataclasses
import io
import math
from typing import Any, Mapping

import numpy as np

from .analysis.passivity import passive_K_max, passive_K_range
from .analysis.regions import RegionsResult, nyquist_regions
from .analysis.stability import StabilityRegion, StabilityResult, is_stable, stability_boundary, stability_region
from .analysis.transfer import wall_tf
from .analysis.zwidth import ZWidthResult, zwidth
from .errors import InputError, StabkitError
from .report.figures import style_zwidth_edges
from .report.svg import STYLE, legend_outside
from .models.units import Units, units_of

__all__ = ["ExplorerState", "explore_state", "ZWidthExplorer", "PARAMS"]

#: The explorer's parameters, in slider order, with their rotary units.
PARAMS = {"K": "N m/rad", "B": "N m s/rad", "delay": "samples", "T": "s", "J": "kg m^2", "b": "N m s/rad",
          "B_brake": "N m s/rad"}
_N_B = 41  # points of the B axis of the (K, B) plane: 41 exact boundaries take ~0.2 s


@dataclasses.dataclass(frozen=True)
class ExplorerState:
    """Every analysis result the explorer shows for one set of parameters.

    Attributes
    ----------
    params : dict
        K [N m/rad], B [N m s/rad], delay [samples], T [s], J [kg m^2],
        b [N m s/rad], B_brake [N m s/rad].
    b_total : float
        Physical damping the wall sees: b, the brake's viscous part and the
        brake damping B_brake (paper sec. 2) [N m s/rad].
    boundary : StabilityResult
        Exact stability boundary at the chosen B.
    region : StabilityRegion
        Exact boundary over the B axis of the plane.
    passive_B, passive_K : ndarray
        Passivity boundary K(B) over the same axis [N m s/rad], [N m/rad] (nan: none).
    passive_K_max : float
        Largest passive K at the chosen B [N m/rad] (nan: none).
    stable, passive : bool
        The chosen (K, B) point is stable / passive by the analysis.
    zwidth : ZWidthResult
    regions : RegionsResult
        Active-mode regions of the chosen wall.
    """

    params: dict
    b_total: float
    boundary: StabilityResult
    region: StabilityRegion
    passive_B: np.ndarray
    passive_K: np.ndarray
    passive_K_max: float
    stable: bool
    passive: bool
    zwidth: ZWidthResult
    regions: RegionsResult

    @property
    def binding(self) -> str:
        """Which limit binds at the chosen B: ``"passivity"`` or ``"stability"``."""
        kp = self.passive_K_max
        return "passivity" if math.isfinite(kp) and kp <= self.boundary.K_max else "stability"

    def numbers(self) -> dict[str, float]:
        """The readout's numbers: K_max, passive K_max, the binding K and the Z-width range [dB]."""
        kp = self.passive_K_max
        return {"stable_K_max": float(self.boundary.K_max), "passive_K_max": float(kp),
                "binding_K_max": float(min(kp, self.boundary.K_max) if math.isfinite(kp) else 0.0),
                "zwidth_range_db": float(np.nanmax(self.zwidth.dynamic_range_db(self._edge())))}

    def _edge(self) -> str:
        z = self.zwidth
        return "hybrid" if z.z_hybrid is not None else ("motor" if z.z_motor is not None else "brake")


def explore_state(spec: Any, *, K: float, B: float, delay: int, T: float, J: float, b: float,
                  B_brake: float = 0.0, B_axis: Any = None, theta0: float = 0.005) -> ExplorerState:
    """Run the analyses for one set of explorer parameters (no widgets, no drawing).

    Parameters
    ----------
    spec : Spec
        Motor and brake (their torque limits enter the Z-width).
    K, B : float
        The chosen wall [N m/rad], [N m s/rad].
    delay : int
        Samples of computational delay.
    T, J, b : float
        Sampling period [s], inertia [kg m^2], physical damping [N m s/rad].
    B_brake : float
        Brake damping while the motor renders (paper sec. 2) [N m s/rad].
    B_axis : array_like, optional
        B values of the (K, B) plane; default 41 points from -b_total to 4 b_total.
    theta0 : float
        Displacement amplitude of the Z-width's describing functions [rad].

    Returns
    -------
    ExplorerState
    """
    device = dataclasses.replace(spec.device, J=J, b=b, T=T, delay=int(delay))
    brake = spec.brake
    b_total = b + (brake.viscous if brake is not None else 0.0) + B_brake
    B_axis = np.linspace(-b_total, 4 * b_total, _N_B) if B_axis is None else np.asarray(B_axis, float)
    region = stability_region(J, b_total, T, B_axis, delay=device.delay)
    passive_K = np.array([passive_K_max(b_total, x, T, device.delay) for x in B_axis])
    lo, hi = passive_K_range(b_total, B, T, device.delay)
    return ExplorerState(
        params={"K": K, "B": B, "delay": device.delay, "T": T, "J": J, "b": b, "B_brake": B_brake},
        b_total=b_total,
        boundary=stability_boundary(J, b_total, T, B, device.delay, closed_form=False),
        region=region, passive_B=B_axis, passive_K=passive_K, passive_K_max=hi,
        stable=is_stable(J, b_total, T, K, B, device.delay),
        passive=bool(math.isfinite(hi) and lo <= K <= hi * (1 + 1e-9)),
        zwidth=zwidth(device, spec.motor, brake, theta0=theta0, brake_damping=B_brake),
        regions=nyquist_regions(J, b_total, T, H=wall_tf(K, B, T), delay=device.delay),
    )


def _draw_plane(ax: Any, s: ExplorerState) -> None:
    """(K, B) plane as in the report (:func:`stabkit.report.figures.kb_plane_figure`), plus the chosen point."""
    r = s.region
    ok = r.K_max > 0
    ax.fill_between(r.B, np.where(ok, np.nan_to_num(r.K_min), np.nan), np.where(ok, r.K_max, np.nan),
                    color="#1f78b4", alpha=0.15, lw=0, label="stable (exact)")
    ax.plot(r.B, np.where(ok, r.K_max, np.nan), color="#1f78b4", lw=2, label="exact stability boundary")
    ax.plot(s.passive_B, s.passive_K, color="#33a02c", lw=2, ls="--", label="passivity boundary (Colgate–Schenkel)")
    K, B = s.params["K"], s.params["B"]
    verdict = ("stable" if s.stable else "unstable") + (", passive" if s.passive else ", not passive")
    ax.plot([B], [K], "o", ms=8, mfc="#ff7f00" if s.stable else "none", mec="k",
            label=f"chosen point ({verdict})")
    ax.set_xlabel("virtual damping B [N m s/rad]")
    ax.set_ylabel("virtual stiffness K [N m/rad]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"(K, B) plane, d = {s.params['delay']}, b + B_brake = {s.b_total:.3g} N m s/rad")


def _draw_poles(ax: Any, s: ExplorerState) -> None:
    s.boundary.plot(ax=ax)
    p = s.boundary.poles(s.params["K"])
    ax.plot(p.real, p.imag, "o", ms=7, mfc="none", mec="#ff7f00", mew=1.6,
            label=f"poles at the chosen K = {s.params['K']:.4g} N m/rad")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)


def _draw_zwidth(ax: Any, s: ExplorerState) -> None:
    s.zwidth.plot(ax=ax)
    style_zwidth_edges(ax)  # as in the report: the hybrid edge stays visible
    ax.axhline(s.params["K"], color="#ff7f00", ls=":", lw=1.4, label=f"chosen K = {s.params['K']:.4g} N m/rad")


def _merge_legends(ax: Any) -> None:
    """One legend for ``ax`` and its twin axes, below the plotting area (never on the data)."""
    handles, labels = ax.get_legend_handles_labels()
    for a in ax.figure.axes:
        if a is not ax and a.bbox.bounds == ax.bbox.bounds:
            h, lab = a.get_legend_handles_labels()
            handles, labels = handles + h, labels + lab
            if a.get_legend() is not None:
                a.get_legend().remove()
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16), borderaxespad=0.0,
              ncols=3, fontsize=STYLE["legend.fontsize"])


def _in_units(fig: Any, units: Units) -> None:
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        t.set_text(units.text(t.get_text()))


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


class ZWidthExplorer:
    """Sliders on the wall and the device, the limits redrawn live, a simulation on click.

    Parameters
    ----------
    spec : Spec, str, Path or None
        The device (a loaded spec or a spec file); None: the paper's bench.
    theta0 : float
        Displacement amplitude of the Z-width [rad].
    duration : float
        Simulated time of "simulate this point" [s].
    sim_options : mapping, optional
        Extra keyword arguments of :func:`stabkit.simulation.simulate` (e.g. ``engine``).

    Attributes
    ----------
    sliders : dict
        ``K, B, delay, T, J, b`` and (with a brake) ``B_brake``: ipywidgets sliders.
    button : ipywidgets.Button
        "simulate this point".
    readout : ipywidgets.HTML
        K_max, passive K_max, the binding limit, the Z-width's range.
    figure, sim_figure : matplotlib.figure.Figure
        The four analysis panels (``axes``: ``plane``, ``zwidth``, ``regions``,
        ``poles``) and the simulation (``sim_axes``: ``theta``, ``ledger``).
    state : ExplorerState
        The analyses of the current parameters.
    sim : SimResult or None
        The last simulation.
    """

    def __init__(self, spec: Any = None, *, theta0: float = 0.005, duration: float = 0.5,
                 sim_options: Mapping[str, Any] | None = None) -> None:
        try:
            import ipywidgets as w
        except ImportError:  # pragma: no cover - depends on the environment
            raise StabkitError("the explorer needs ipywidgets: pip install 'stabkit[notebook]'") from None
        from matplotlib.figure import Figure

        from .spec import Spec, load_spec

        self.spec = spec if isinstance(spec, Spec) else load_spec(spec)
        if self.spec.motor is None:
            raise InputError("spec", "the explorer renders the wall with the motor, but the spec has no [motor]")
        self.units = units_of(self.spec)
        self.theta0, self.duration = theta0, duration
        self.sim_options = dict(sim_options or {})
        self.sim = None
        dev = self.spec.device
        sc = self.spec.scenarios.get("virtual-wall")
        self.release = getattr(getattr(sc, "operator", None), "theta0", 0.01) or 0.01
        b0 = dev.b if dev.b > 0 else 1e-3
        u = self.units.text
        style, layout = {"description_width": "9em"}, w.Layout(width="30em")

        def log_slider(desc, value, lo, hi):
            return w.FloatLogSlider(value=value, base=10, min=math.log10(lo), max=math.log10(hi), step=0.02,
                                    description=desc, readout_format=".3g", continuous_update=False,
                                    style=style, layout=layout)

        self.sliders: dict[str, Any] = {
            "K": w.FloatSlider(value=1.0, min=0.0, max=1.0, description=u("K [N m/rad]"), readout_format=".4g",
                               continuous_update=False, style=style, layout=layout),
            "B": w.FloatSlider(value=0.0, min=-b0, max=4 * b0, step=b0 / 40, description=u("B [N m s/rad]"),
                               readout_format=".3g", continuous_update=False, style=style, layout=layout),
            "delay": w.IntSlider(value=dev.delay, min=0, max=max(5, dev.delay), description="delay d [samples]",
                                 continuous_update=False, style=style, layout=layout),
            "T": log_slider("T [s]", dev.T, min(1e-4, dev.T), max(2e-3, dev.T)),
            "J": log_slider(u("J [kg m^2]"), dev.J, dev.J / 10, dev.J * 10),
            "b": log_slider(u("b [N m s/rad]"), b0, b0 / 10, b0 * 10),
        }
        if self.spec.brake is not None:
            self.sliders["B_brake"] = w.FloatSlider(
                value=0.0, min=0.0, max=5 * b0, step=b0 / 20, description=u("brake B_b [N m s/rad]"),
                readout_format=".3g", continuous_update=False, style=style, layout=layout)
        self.button = w.Button(description="simulate this point", icon="play", button_style="primary")
        self.readout = w.HTML()
        self.status = w.HTML()
        self.out = w.Output()
        self.sim_out = w.Output()
        with _style():
            self.figure = Figure(figsize=(13, 9.5), layout="constrained")
            grid = self.figure.subplots(2, 2)
            self.sim_figure = Figure(figsize=(13, 3.6), layout="constrained")
            sim_axes = self.sim_figure.subplots(1, 2)
        self.axes = {"plane": grid[0, 0], "zwidth": grid[0, 1], "regions": grid[1, 0], "poles": grid[1, 1]}
        self.sim_axes = {"theta": sim_axes[0], "ledger": sim_axes[1]}
        self._busy = False
        self._layout_sig: tuple = ()
        self._rescale()
        self._wanted = {"K": round(0.8 * self._k_ref(), 3), "B": 0.0}
        self.sliders["K"].value = self._wanted["K"]
        for s in self.sliders.values():
            s.observe(self._changed, names="value")
        self.button.on_click(lambda _b: self.simulate())
        self.widget = w.VBox([w.HBox([w.VBox(list(self.sliders.values())[:3]), w.VBox(list(self.sliders.values())[3:])]),
                              self.readout, self.out, w.HBox([self.button, self.status]), self.sim_out])
        self._redraw()

    # -- parameters ---------------------------------------------------------------------------
    @property
    def params(self) -> dict[str, float]:
        """The sliders' values (``B_brake`` is 0 without a brake)."""
        p = {k: s.value for k, s in self.sliders.items()}
        p.setdefault("B_brake", 0.0)
        return p

    def _b_total(self, p: Mapping[str, float]) -> float:
        br = self.spec.brake
        return p["b"] + (br.viscous if br is not None else 0.0) + p["B_brake"]

    def _k_ref(self) -> float:
        """Stability limit at B = 0 for the sliders' device: the scale of the K slider."""
        p = self.params
        return float(stability_boundary(p["J"], self._b_total(p), p["T"], 0.0, p["delay"], closed_form=False).K_max)

    def _rescale(self) -> None:
        """K up to 3x the stability limit at B = 0, B from -(b + B_b) to 4 (b + B_b)."""
        k_hi = 3.0 * self._k_ref()
        _set_range(self.sliders["K"], k_hi / 300, k_hi)  # K > 0: K = 0 has no locus -1/K
        bt = self._b_total(self.params)
        _set_range(self.sliders["B"], -bt, 4 * bt)
        for name in getattr(self, "_wanted", {}):  # the K, B last asked for, as far as the new range allows
            s = self.sliders[name]
            s.value = min(max(self._wanted[name], s.min), s.max)

    def update(self, **params: float) -> ExplorerState:
        """Set any of K, B, delay, T, J, b, B_brake, recompute and redraw once.

        Device parameters are applied first (they rescale the K and B sliders),
        then K and B. A value outside its slider's range is an InputError.

        Returns
        -------
        ExplorerState
        """
        unknown = sorted(set(params) - set(self.sliders))
        if unknown:
            raise InputError(unknown[0], f"not a parameter of the explorer; expected one of {', '.join(self.sliders)}")
        self._busy = True
        try:
            for name in [k for k in self.sliders if k not in ("K", "B")] + ["B", "K"]:
                if name in params:
                    self._set(name, params[name])
                    if name not in ("K", "B"):
                        self._rescale()
        finally:
            self._busy = False
        return self._redraw()

    def _set(self, name: str, value: float) -> None:
        s = self.sliders[name]
        v = float(value)
        lo, hi = (s.base ** s.min, s.base ** s.max) if hasattr(s, "base") else (s.min, s.max)  # log: exponents
        tol = 1e-9 * (hi - lo)
        if not (lo - tol <= v <= hi + tol):
            raise InputError(name, f"expected a value in [{lo:.4g}, {hi:.4g}] {PARAMS[name]}, got {value!r}")
        s.value = int(v) if name == "delay" else min(max(v, lo), hi)
        if name in self._wanted:
            self._wanted[name] = v

    def _changed(self, change: Any) -> None:
        """A slider moved: a device parameter rescales K and B first, then one redraw."""
        if self._busy:
            return
        self._busy = True
        try:
            for name in ("K", "B"):
                if change["owner"] is self.sliders[name]:
                    self._wanted[name] = change["new"]
            if change["owner"] not in (self.sliders["K"], self.sliders["B"]):
                self._rescale()
        finally:
            self._busy = False
        self._redraw()

    # -- drawing ------------------------------------------------------------------------------
    def _redraw(self) -> ExplorerState:
        self.state = explore_state(self.spec, **self.params, theta0=self.theta0)
        with _style():
            for name, draw in (("plane", _draw_plane), ("zwidth", _draw_zwidth),
                               ("regions", lambda ax, s: s.regions.plot(ax=ax)), ("poles", _draw_poles)):
                ax = self.axes[name]
                ax.clear()
                draw(ax, self.state)
                legend_outside(ax, "below")
            _in_units(self.figure, self.units)
            self._layout()
        self.readout.value = self._readout_html()
        self._show(self.out, self.figure)
        return self.state

    def _layout(self) -> None:
        """Lay the panels out again only when a legend changed its entries.

        The constrained layout costs about as much as drawing the figure; the
        legends' entries (not their numbers) decide the panels' positions.
        """
        sig = tuple(tuple(len(t) // 8 for t in ax.get_legend_handles_labels()[1]) for ax in self.axes.values())
        if sig != self._layout_sig:
            self.figure.set_layout_engine("constrained")
            self.figure.draw_without_rendering()  # runs the layout
            self.figure.set_layout_engine("none")
            self._layout_sig = sig

    def _readout_html(self) -> str:
        s, u = self.state, self.units
        n = s.numbers()
        kp = "none" if not math.isfinite(n["passive_K_max"]) else f"{n['passive_K_max']:.4g}"
        pt = ("stable" if s.stable else "<b>unstable</b>") + ", " + ("passive" if s.passive else "<b>not passive</b>")
        lost = (f"lost by a {s.boundary.crossing} crossing at {s.boundary.omega_cross / (2 * math.pi):.4g} Hz"
                if s.boundary.stabilizable else "no K > 0 is stable")
        rows = [
            (f"stable K_max at B = {s.params['B']:.3g}", f"{n['stable_K_max']:.4g} {u.stiffness}", lost),
            ("passive K_max", f"{kp} {u.stiffness}", "Colgate–Schenkel, with delay"),
            ("binding limit", f"{n['binding_K_max']:.4g} {u.stiffness}", s.binding),
            (f"chosen K = {s.params['K']:.4g}", pt,
             "−1/H enters R_H*" if s.regions.intersects else "−1/H stays out of R_H*"),
            (f"Z-width ({s._edge()})", f"{n['zwidth_range_db']:.1f} dB", f"largest range, θ0 = {self.theta0:g} {u.position}"),
        ]
        body = "".join(f"<tr><td>{a}</td><td style='text-align:right'>{b}</td><td>{c}</td></tr>" for a, b, c in rows)
        return f"<table style='font-size:90%'>{u.text(body)}</table>"

    @staticmethod
    def _show(out: Any, fig: Any) -> None:
        """Replace ``out``'s content by ``fig`` as PNG (works with any matplotlib backend)."""
        from IPython import get_ipython
        from IPython.display import Image, clear_output, display

        if get_ipython() is None:  # plain Python (scripts, tests): the figure objects are the output
            return
        with out:
            clear_output(wait=True)
            display(Image(data=_png(fig), format="png"))

    def snapshot(self, which: str = "analysis") -> Any:
        """The analysis (or ``"simulation"``) figure as an IPython PNG image, e.g. to keep in a notebook."""
        from IPython.display import Image

        return Image(data=_png(self.sim_figure if which == "simulation" else self.figure), format="png")

    # -- simulation ---------------------------------------------------------------------------
    def simulate(self) -> Any:
        """Release the device from the spec's release angle into the chosen wall; draw theta(t) and the ledger.

        Motor alone (:class:`~stabkit.models.controllers.MotorOnly`), or with the
        brake as a damper (:class:`~stabkit.models.controllers.BrakeDamping`)
        when ``B_brake > 0``.

        Returns
        -------
        SimResult
        """
        from .models.controllers import BrakeDamping, MotorOnly
        from .models.environment import SpringDamperWall
        from .models.operator import NoOperator
        from .simulation import simulate

        p = self.params
        br = self.spec.brake
        damped = p["B_brake"] > 0
        brake = br if (br is not None and (damped or br.residual > 0 or br.viscous > 0)) else None
        self.status.value = "simulating…"
        self.sim = simulate(
            dataclasses.replace(self.spec.device, J=p["J"], b=p["b"], T=p["T"], delay=int(p["delay"])),
            self.spec.motor, brake, self.spec.encoder, NoOperator(theta0=self.release),
            SpringDamperWall(K=p["K"], B=p["B"], theta_w=0.0),
            BrakeDamping(B_brake=p["B_brake"]) if damped else MotorOnly(), self.duration, **self.sim_options)
        self._draw_sim(p)
        self._show(self.sim_out, self.sim_figure)
        return self.sim

    def _draw_sim(self, p: Mapping[str, float]) -> None:
        r, u = self.sim, self.units
        fig = self.sim_figure
        with _style():
            for a in list(fig.axes):
                if a not in self.sim_axes.values():
                    a.remove()  # the previous run's twin axis
            ax, lx = self.sim_axes["theta"], self.sim_axes["ledger"]
            ax.clear()
            lx.clear()
            r.plot(ax=ax, what=("theta", "tau_m"))
            for a in fig.axes:
                for line in a.get_lines():
                    if line.get_label() == "tau_m":
                        line.set(label="motor torque τ_m (right axis)", color="#e66101", lw=0.8)
                    elif line.get_label() == "theta":
                        line.set_label("angle θ")
            ax.axhline(0.0, color="0.5", lw=0.8, ls=":", label="wall θ_w = 0")
            ax.set_title(f"released from {self.release:g} rad into K = {p['K']:.4g} N m/rad, "
                         f"B = {p['B']:.3g} N m s/rad ({r.controller})")
            _merge_legends(ax)
            m = r.member(0)
            for key, label in (("W_motor", "work of the motor"), ("D_viscous", "dissipated by b"),
                               ("D_brake", "dissipated by the brake"), ("KE", "kinetic energy")):
                if key != "D_brake" or np.any(m[key]):
                    lx.plot(r.t, m[key], label=label)
            lx.set_xlabel("t [s]")
            lx.set_ylabel("energy [J]")
            lx.set_title(f"energy ledger (balance error {float(np.max(r.ledger_error)):.1e} J)")
            lx.grid(True, alpha=0.3)
            legend_outside(lx, "below", ncols=2)
            _in_units(fig, u)
        q = self.spec.encoder.resolution if self.spec.encoder is not None else math.nan
        tail = float(r.tail_ptp)
        verdict = "diverged: " + str(r.reason) if not bool(r.stable) else "did not diverge"
        counts = f" = {tail / q:.1f} encoder counts" if math.isfinite(q) else ""
        self.status.value = u.text(f"{verdict}; peak-to-peak over the last quarter {tail:.3g} rad{counts}")

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.widget)


def _set_range(slider: Any, lo: float, hi: float) -> None:
    """Set a float slider's range (widening first: ipywidgets refuses max < min on the way)."""
    slider.min = min(slider.min, lo)
    slider.max = max(slider.max, hi)
    slider.min, slider.max = lo, hi
    slider.step = (hi - lo) / 300


def _style() -> Any:
    import matplotlib

    return matplotlib.rc_context(STYLE)
