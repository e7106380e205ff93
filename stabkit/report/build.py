"""Study -> ReportDocument: tables, formulas and figures laid out (no computation).

Every number shown comes from :class:`stabkit.validation.study.Study`; this
module formats them and asks the result objects to draw themselves. Every
unit goes through :class:`~.units.Units` (rotary or linear axis). Captions
say "after the paper's Fig. N" only for the scenarios the study recognises
as the paper's experiments (:func:`stabkit.validation.study.paper_scenarios`);
on another device they name the scenario.
"""
from __future__ import annotations

import math
import platform
from importlib import metadata
from typing import Any

from ..models.controllers import EnergyBounding, EnergyStiffnessBounding, StiffnessBounding
from ..models.environment import ActiveSpring, UnilateralWall
import numpy as np

from ..simulation.measure import first_after, wall_stiffness
from ..validation.formatting import value_text
from ..validation.study import Study
from . import figures as F
from .document import (Footer, HeadlineBox, HeadlineLine, ReportDocument, Section, Table, VerdictRow, fmt)
from .formulas import formulas
from ..models.units import Units, units_of

DEPENDENCIES = ("numpy", "scipy", "sympy", "control", "matplotlib", "jinja2", "numba")


def verdict_rows_of(verdicts, units: Units | None = None) -> list[VerdictRow]:
    """Verdicts formatted for display (numbers with units)."""
    u = units or Units()
    return [VerdictRow(u.text(v.name), u.text(value_text(v.predicted, v.unit)), u.text(value_text(v.measured, v.unit)),
                       u.text(v.tolerance), v.agree, u.text(v.detail), getattr(v, "status", ""),
                       u.text(getattr(v, "reason", "")))
            for v in verdicts]


def verdict_rows(study: Study) -> list[VerdictRow]:
    return verdict_rows_of(study.verdicts, units_of(study.spec))


# ----------------------------------------------------------------------------- headline
def _headline_line(c: Any, h: Any, u: Units) -> HeadlineLine:
    """One configuration (:class:`stabkit.analysis.limits.ConfigurationLimits`): the words of ``stabkit bounds``."""
    if not c.applies:
        return HeadlineLine(c.name, False, "does not apply", "", c.reason)

    def n(x: float, unit: str) -> str:
        return "no limit" if math.isinf(x) else fmt(x, unit, digits=3)

    K = u.stiffness
    th0 = n(h.theta0, u.position)
    f = c.facts
    over = c.binds != c.small_binds
    binds = "; ".join(([u.text(c.small_summary)] if c.small_binding is not None and c.small_binding.tied else [])
                      + ([f"over ±{th0}: " + u.text(c.summary)] if over else []))
    if c.name == "with stiffness bounding":
        value = f"{n(c.K_max, K)} over ±{th0}"
        if math.isfinite(f.get("theta_brake", math.nan)):
            value = f"the spec's {n(f['wall_K'], K)} wall up to {n(f['theta_brake'], u.position)} past contact · " + value
        why = (f"The motor renders at most k_lim = {n(f['k_lim'], K)}, the brake the rest while compressing "
               f"(brake {u.effort} τ_b = {n(f['tau_b'], u.torque)}); {c.reason}.")
        return HeadlineLine(c.name, True, value, binds, why)
    value = f"passive to {n(c.passive_K_max, K)}, stable to {n(c.stable_K_max, K)}"
    if over:
        value += f" · {n(c.K_max, K)} over ±{th0}"
    why = [f"the motor reaches τ_max = {n(f['tau_max'], u.torque)} at {n(f['theta_linear'], u.position)}"]
    if "B_brake" in f:
        value_of = {x.name: x.value for x in c.candidates}
        lag = (f"; with the motor's current loop, beside the brake as an ideal damper: "
               f"{n(value_of['current loop'], K)}" if "current loop" in value_of else "")
        why.insert(0, f"B_brake = {n(f['B_brake'], u.damping)} ({u.text(c.reason)}), which the brake supplies up to "
                      f"{n(f['omega_max'], u.velocity)}; as an ideal damper (paper sec. 2) it would allow "
                      f"{n(value_of['brake as ideal damper'], K)}, but the controller commands a held, delayed "
                      f"friction limit from the backward-difference velocity: "
                      f"{n(value_of['brake as commanded (sinusoidal motions)'], K)} against the worst sinusoid, "
                      f"{n(f['K_max_commanded_sampled_linear'], K)} against sampled-linear motions, "
                      f"{n(f['K_max_commanded_lower'], K)} (the motor alone's, as an ideal torque source) for any motion{lag}")
    text = "; ".join(why) + "."
    return HeadlineLine(c.name, True, value, binds, text[0].upper() + text[1:])


def headline_box(study: Study) -> HeadlineBox | None:
    h = study.headline
    if h is None:
        return None
    u = units_of(study.spec)
    lines = [_headline_line(c, h, u) for c in h.configurations]
    if h.dynamic_range_db:
        ranges = ", ".join(f"{edge} {v:.1f} dB" for edge, v in h.dynamic_range_db.items())
        zw = f"Z-width dynamic range at {h.frequency_hz:g} Hz and ±{fmt(h.theta0, u.position)}: {ranges}."
    else:
        zw = "Z-width: no actuator, no range beyond the free device."
    n_app = h.n_verdicts - h.n_not_applicable
    na = f", {h.n_not_applicable} not applicable" if h.n_not_applicable else ""
    if h.n_disagree == 0:
        ver = f"Verdicts: {h.n_agree} of {n_app} predictions confirmed by simulation{na}."
    else:
        ver = f"Verdicts: {h.n_disagree} of {n_app} predictions NOT confirmed by simulation ({h.n_agree} confirmed{na})."
    return HeadlineBox(lines, zw, ver, h.n_disagree == 0)


# ----------------------------------------------------------------------------- sections
def device_section(study: Study) -> Section:
    s = study.spec
    d = s.device
    u = units_of(s)
    rows = [
        ["inertia J", fmt(d.J, u.inertia), ""],
        ["viscous damping b", fmt(d.b, u.damping), f"k_lim = {study.bounds.k_lim_formula} = "
                                                   f"{fmt(study.bounds.k_lim_delay, u.stiffness)}"],
        ["sampling period T", fmt(d.T, "s"), f"{fmt(1 / d.T, 'Hz')} loop"],
        ["computational delay d", f"{d.delay} samples", ""],
        ["Coulomb friction f_c", fmt(d.coulomb, u.torque), ""],
        ["δ = bT/J", fmt(d.delta), "dimensionless damping per sample"],
    ]
    if s.motor:
        rows.append([f"motor saturation τ_max", fmt(s.motor.tau_max, u.torque),
                     f"current-loop lag {fmt(s.motor.current_lag, 's')}"])
    else:
        rows.append(["motor", "none", "passive-only device"])
    if s.brake:
        rows.append([f"brake {u.effort} τ_b,max", fmt(s.brake.tau_max, u.torque),
                     f"residual {fmt(s.brake.residual, u.torque)}, viscous {fmt(s.brake.viscous, u.damping)}"])
    else:
        rows.append(["brake", "none", "active-only device"])
    if s.encoder:
        counts = f"{s.encoder.counts_per_rev} counts/rev" if s.encoder.counts_per_rev else "linear scale"
        rows.append(["encoder resolution Δ", fmt(s.encoder.resolution, u.position), counts])
    else:
        rows.append(["encoder", "ideal", "no quantization"])
    rows.append(["axis", s.axis, "units " + ", ".join((u.position, u.torque, u.stiffness, u.damping, u.inertia))])
    tables = [Table(["quantity", "value", "note"], rows, title="Hardware")]
    if s.scenarios:
        sc_rows = [[n, sc.operator_name, sc.environment_name, sc.controller_name, fmt(sc.duration, "s"),
                    u.text(sc.description)] for n, sc in s.scenarios.items()]
        tables.append(Table(["scenario", "operator", "environment", "controller", "duration", "description"],
                            sc_rows, title="Scenarios", numeric=(4,)))
    return Section("device", "Device, actuators and assumptions", u.text(s.description or ""), tables)


def _loop_words(b: Any, with_delay: bool = True) -> str:
    """What the bounds' loop includes, in words: the device's delay, and its fractional delay and current loop."""
    parts = ["the device's delay"] if with_delay else []
    if b.fractional_delay:
        parts.append(f"the fractional delay {fmt(b.fractional_delay, 's')}")
    if b.current_lag:
        parts.append(f"the current loop {fmt(b.current_lag, 's')}")
    return ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]


def bounds_section(study: Study) -> Section:
    b = study.bounds
    u = units_of(study.spec)
    K, B = u.stiffness, u.damping
    d = study.spec.device.delay
    rows = [
        [f"k_lim = {b.k_lim_formula}", fmt(b.k_lim_delay, K),
         "paper sec. 4.2" if d == 0 and not b.fractional_delay else "a pure spring with the device's delay"],
        ["passive K_max (B = 0)", fmt(b.passive_K_max, K), "Colgate–Schenkel, with " + _loop_words(b)],
        ["stable K_max (B = 0, no operator)", fmt(b.stable_K_max, K),
         f"exact, with {_loop_words(b)}; lost through a {b.stable_crossing} crossing at "
         f"{fmt(b.stable_omega / (2 * math.pi), 'Hz')}"],
    ]
    if b.K is not None:
        rows.append([f"b_min for K = {fmt(b.K, K)}", fmt(b.b_min, B), "least physical damping for passivity"])
        rows.append([f"brake damping for K = {fmt(b.K, K)}", fmt(b.brake_damping_min, B), "b + B_brake ≥ b_min"])
    q = b.quantization_K_max
    rows.append(["quantization K_max = 2 f_c/Δ", fmt(q, K) if q is not None else "n/a",
                 ("Abbott & Okamura 2005" + (", f_c = coulomb + the brake's residual" if b.brake_residual else ""))
                 if q is not None else
                 ("no Coulomb friction: the condition admits no K > 0" if b.resolution else "no encoder")])
    t1 = Table(["bound", "value", "note"], rows, title="Limits of the device")
    rows2 = [[u.text(r.label), fmt(r.B, B), fmt(r.b_total, B), fmt(r.passive_K_max, K),
              fmt(r.stable_K_max, K)] for r in study.bounds_rows]
    t2 = Table(["configuration", "virtual damping B", "physical damping", "passive K_max", "stable K_max"], rows2,
               numeric=(1, 2, 3, 4),
               title="Passivity and stability side by side",
               note="Passivity holds against every passive operator; stability is the isolated device's. "
                    f"Both with {_loop_words(b)}. Roughly K < 2(b − |B|)/T against K < 2(b + B)/T without delay.")
    s = study.spec
    return Section("bounds", "Analytic bounds", "", [t1, t2],
                   formulas(s.device.delay, s.brake is not None, s.encoder is not None))


def regions_section(study: Study) -> Section | None:
    if study.regions_active is None:
        return None
    ra = study.regions_active
    u = units_of(study.spec)
    d = study.spec.device.delay
    bound = "K = 2b/T" if d == 0 else f"K = 2b/({2 * d + 1}T)"
    fig_ref = "After the paper's Fig. 3. " if study.paper_scenarios else ""
    right = " Right: brake rendering never meets V." if study.regions_passive is not None else ""
    cap = (f"{fig_ref}Left: the region R_H* of operator + device seen through the hold, and the locus −1/H of a "
           f"spring 20 % above the passive limit; first contact at gain {ra.contact_gain:.3g} of it, i.e. "
           f"{bound}.{right}")
    b = study.bounds
    if b.current_lag or b.fractional_delay:  # the regions are the paper's construction, of the ideal hold
        cap += (" The regions are those of the held command (Colgate & Schenkel's hold, whole samples of delay): "
                f"{_loop_words(b, with_delay=False)} of this device are not in them; the bounds above and the "
                "verdicts include them.")
    fig = F.regions_figure(ra, study.regions_passive, cap, u)
    return Section("regions", "Nyquist regions", "", figures=[fig])


def describing_section(study: Study) -> Section | None:
    lc = study.limit_cycles
    if lc is None:
        return None
    u = units_of(study.spec)
    rows = [[f"{c.amplitude:.4g}", f"{c.frequency_hz:.4g}", "stable" if c.stable else "unstable"] for c in lc.cycles]
    t = Table([f"commanded-{u.effort} amplitude [{u.torque}]", "frequency [Hz]", "cycle"], rows, numeric=(0, 1),
              title="Predicted limit cycles: wall at 1.6 × stable K_max with motor saturation",
              note="Harmonic balance 1 + N(A) L(e^(jωT)) = 0 on the unit circle; verdicts above compare with simulation.")
    fig = F.from_plot("fig-df", lc, "Describing function: −1/N(A) of the motor saturation against the sampled loop "
                      "L(e^(jωT)); intersections are predicted limit cycles.", u)
    return Section("describing", "Describing functions and limit cycles", "", [t], figures=[fig])


def zwidth_section(study: Study) -> Section:
    u = units_of(study.spec)
    zw = study.zwidth
    s = study.spec
    fig_ref = "After the paper's Fig. 1: i" if study.paper_scenarios else "I"
    parts = [f"{fig_ref}mpedance range of the device's rendering at a displacement amplitude of "
             f"{fmt(zw.theta0, u.position)}: the free device is the lower edge of every band."]
    if s.motor is not None:
        parts.append("The motor's upper edge is the stiffest passive sampled spring after its saturation.")
    if s.brake is not None:
        parts.append(f"The brake's upper edge is dissipative: a brake slipping at full {u.effort} opposes the "
                     f"velocity, so it resists motion but cannot render a spring alone (it stores no energy and "
                     f"cannot push back).")
    if s.motor is not None and s.brake is not None:
        parts.append("The hybrid edge (dashed) adds the motor's spring to the brake; it lies just above the "
                     "brake's, since at this amplitude the brake's torque dominates.")
    figs = [F.zwidth_figure(zw, " ".join(parts), u)]
    kb = study.kb
    note = ""
    if kb.agreement:
        a = kb.agreement
        note = (f"Simulated points: the isolated device released into the wall (1 s each); simulation (at rest: "
                f"no cycle above the chatter threshold) and analysis (the exact linear boundary with the "
                f"describing functions of the encoder and the motor followed from the release) agree on "
                f"{100 * a['stable']:.1f} % of the points "
                f"({a['stable_analysis_only']} at rest only by analysis, {a['stable_sim_only']} only by simulation); "
                f"measured passivity (free response and imposed periodic motions up to the Nyquist frequency) "
                f"and Colgate–Schenkel agree on {100 * a['passive']:.1f} % ({a['passive_analysis_only']} passive "
                f"only by analysis, {a['passive_sim_only']} only by simulation).")
        if a["stable_analysis_only"] or a["stable_sim_only"] or a["passive_analysis_only"] or a["passive_sim_only"]:
            note += (" Squares ring the points where they disagree: they lie next to a boundary, where the "
                     "decay or growth is so slow that one simulated second does not settle it (a run counts as "
                     "at rest only if its tail swings by at most 3 encoder counts plus 2 % of the release), "
                     "and where cycles the describing functions miss (the encoder's multi-count orbits) coexist "
                     "with rest: the release decides which it reaches.")
    figs.append(F.kb_plane_figure(kb.region, kb.passive_B, kb.passive_K, kb.points,
                                  "The (K, B) plane, the Z-width in Colgate & Brown's (1994) sense (the walls a device "
                                  "renders passively): Colgate–Schenkel passivity boundary, exact stability boundary "
                                  "and simulated walls (filled: stable and passive). " + note, u))
    return Section("zwidth", "Z-width and the (K, B) plane", "", figures=figs)


def _experiment(study: Study, name: str, fig: str) -> str:
    """'After the paper's Fig. N (scenario 'x')' on the bench, 'Scenario 'x'' elsewhere."""
    if name in study.paper_scenarios:
        return f"After the paper's Fig. {fig} (scenario '{name}')"
    return f"Scenario '{name}'"


def paper_section(study: Study) -> Section | None:
    u = units_of(study.spec)
    figs = []
    tables = []
    hit = study.run(EnergyBounding, ActiveSpring)
    if hit:
        name, res = hit
        m = res.member(0)
        T = study.spec.device.T
        smooth = {"S": study.running_mean(m["S"], T), "tau_m": study.running_mean(m["tau_m"], T),
                  "tau_b_signed": study.running_mean(-np.sign(m["omega"]) * m["tau_b"], T)}
        env = study.spec.scenarios[name].environment
        figs.append(F.fig8_figure(res.t, m, smooth, res.member_events(0),
                                  f"{_experiment(study, name, '8')}: active spring with energy bounding: the events "
                                  f"(a mark for each), reference, motor and brake {u.effort}s, the motor's energy "
                                  f"observer, S(u) and α(u). The motor and brake {u.effort}s and S(u) are drawn as 5 ms "
                                  f"means: where the controller switches every few samples (the dense marks of the "
                                  f"event strip), S(u) reads as the fraction of time the motor is on.",
                                  u))
    for ctrl in (EnergyStiffnessBounding, StiffnessBounding):
        hit = study.run(ctrl, UnilateralWall)
        if hit:
            name, res = hit
            env = study.spec.scenarios[name].environment
            events = res.member_events(0)
            fit = wall_stiffness(res.t, res.member(0), events, study.spec.brake.tau_max if study.spec.brake else None,
                                 study.spec.device.delay)
            fits = {"motor": fit.motor, "brake": fit.brake, "total": fit.total} if fit else {}
            t_c = first_after(events, "contact", 0.0)
            t_r = first_after(events, "reversal", t_c)
            i0 = max(int(np.searchsorted(res.t, t_c)) - 20, 0)
            i1 = int(np.searchsorted(res.t, t_r)) if math.isfinite(t_r) else None
            figs.append(F.fig9_figure(res.member(0), env.theta_w, fits,
                                      f"{_experiment(study, name, '9')}: {fmt(env.K, u.stiffness)} wall at "
                                      f"{fmt(env.theta_w, u.position)} with stiffness bounding; resisting {u.effort} "
                                      f"against {u.text('angle')} while compressing. The steps are the encoder's counts.",
                                      compression=slice(i0, i1), units=u))
            break
    rows = []
    for name, res in study.validation.runs.items():
        judged = res.passive_known is None or bool(res.passive_known)
        rows.append([name, study.spec.scenarios[name].controller_name,
                     ("yes" if bool(res.passive) else "no") if judged else "not judged (diverged)",
                     fmt(float(res.min_observer), "J"), fmt(float(res.max_penetration), u.position),
                     fmt(float(res.ledger_error), "J")])
    if rows:
        tables.append(Table(["scenario", "controller", "passive", "observer min", "max penetration", "ledger error"],
                            rows, title="Simulated scenarios", numeric=(3, 4, 5),
                            note="Energy ledger: operator and motor work, brake, viscous and Coulomb dissipation, "
                                 "kinetic energy; the ledger error is the largest imbalance."))
    if not figs and not tables:
        return None
    title = "The paper's experiments in simulation" if study.paper_scenarios else "The scenarios in simulation"
    return Section("paper", title, "", tables, figures=figs)


def footer(study: Study, command: str, date: str) -> Footer:
    from .. import __version__

    versions = []
    for dep in DEPENDENCIES:
        try:
            versions.append((dep, metadata.version(dep)))
        except metadata.PackageNotFoundError:
            versions.append((dep, "not installed"))
    return Footer(date=date, command=command, stabkit_version=__version__, versions=versions,
                  python=platform.python_version(), spec_sha256=study.spec.sha256)


def build_document(study: Study, command: str, date: str) -> ReportDocument:
    """Lay the study out as a report document."""
    from .parallel import build_sections
    from .sweep_maps import sweep_section

    # two halves of about equal drawing time; a forked child draws the second when a CPU is idle
    first, second = build_sections(study, [device_section, bounds_section, describing_section, zwidth_section],
                                   [regions_section, sweep_section, paper_section])
    device, bounds, describing, zwidth = first
    regions, sweep, paper = second
    sections = [device, bounds, regions, describing, zwidth, sweep, paper]
    return ReportDocument(
        title=study.spec.title,
        description="",
        spec_source=study.spec.source,
        verdicts=verdict_rows(study),
        sections=[s for s in sections if s is not None],
        footer=footer(study, command, date),
        headline=headline_box(study),
    )
