"""Study -> ReportDocument: tables, formulas and figures laid out (no computation).

Every number shown comes from :class:`stabkit.validation.study.Study`; this
module formats them and asks the result objects to draw themselves.
"""
from __future__ import annotations

import math
import platform
from importlib import metadata
from typing import Any

from ..models.controllers import EnergyBounding, EnergyStiffnessBounding, StiffnessBounding
from ..models.environment import ActiveSpring, UnilateralWall
import numpy as np

from ..validation.measure import first_after, wall_stiffness
from ..validation.study import Study
from . import figures as F
from .document import Footer, ReportDocument, Section, Table, VerdictRow, fmt
from .formulas import formulas

DEPENDENCIES = ("numpy", "scipy", "sympy", "control", "matplotlib", "jinja2", "numba")


def _value(v: Any, unit: str) -> str:
    if isinstance(v, str):
        return v
    return fmt(v, unit)


def verdict_rows_of(verdicts) -> list[VerdictRow]:
    """Verdicts formatted for display (numbers with units)."""
    return [VerdictRow(v.name, _value(v.predicted, v.unit), _value(v.measured, v.unit), v.tolerance, v.agree, v.detail)
            for v in verdicts]


def verdict_rows(study: Study) -> list[VerdictRow]:
    return verdict_rows_of(study.verdicts)


def device_section(study: Study) -> Section:
    s = study.spec
    d = s.device
    rows = [
        ["inertia J", fmt(d.J, "kg m²"), ""],
        ["viscous damping b", fmt(d.b, "N m s/rad"), f"k_lim = 2b/T = {fmt(d.k_lim, 'N m/rad')}"],
        ["sampling period T", fmt(d.T, "s"), f"{fmt(1 / d.T, 'Hz')} loop"],
        ["computational delay d", f"{d.delay} samples", ""],
        ["Coulomb friction f_c", fmt(d.coulomb, "N m"), ""],
        ["δ = bT/J", fmt(d.delta), "dimensionless damping per sample"],
    ]
    if s.motor:
        rows.append(["motor saturation τ_max", fmt(s.motor.tau_max, "N m"),
                     f"current-loop lag {fmt(s.motor.current_lag, 's')}"])
    else:
        rows.append(["motor", "none", "passive-only device"])
    if s.brake:
        rows.append(["brake torque τ_b,max", fmt(s.brake.tau_max, "N m"),
                     f"residual {fmt(s.brake.residual, 'N m')}, viscous {fmt(s.brake.viscous, 'N m s/rad')}"])
    else:
        rows.append(["brake", "none", "active-only device"])
    if s.encoder:
        counts = f"{s.encoder.counts_per_rev} counts/rev" if s.encoder.counts_per_rev else "linear scale"
        rows.append(["encoder resolution Δ", fmt(s.encoder.resolution, "rad"), counts])
    else:
        rows.append(["encoder", "ideal", "no quantization"])
    tables = [Table(["quantity", "value", "note"], rows, title="Hardware")]
    if s.scenarios:
        sc_rows = [[n, sc.operator_name, sc.environment_name, sc.controller_name, fmt(sc.duration, "s"),
                    sc.description] for n, sc in s.scenarios.items()]
        tables.append(Table(["scenario", "operator", "environment", "controller", "duration", "description"],
                            sc_rows, title="Scenarios", numeric=(4,)))
    return Section("device", "Device, actuators and assumptions", s.description or "", tables)


def bounds_section(study: Study) -> Section:
    b = study.bounds
    rows = [
        ["k_lim = 2b/T", fmt(b.k_lim, "N m/rad"), "paper sec. 4.2"],
        ["passive K_max (B = 0)", fmt(b.passive_K_max, "N m/rad"), "Colgate–Schenkel, with the device's delay"],
        ["stable K_max (B = 0, no operator)", fmt(b.stable_K_max, "N m/rad"),
         f"exact; lost through a {b.stable_crossing} crossing at {fmt(b.stable_omega / (2 * math.pi), 'Hz')}"],
    ]
    if b.K is not None:
        rows.append([f"b_min for K = {fmt(b.K)}", fmt(b.b_min, "N m s/rad"), "least physical damping for passivity"])
        rows.append([f"brake damping for K = {fmt(b.K)}", fmt(b.brake_damping_min, "N m s/rad"), "b + B_brake ≥ b_min"])
    q = b.quantization_K_max
    rows.append(["quantization K_max = 2 f_c/Δ", fmt(q, "N m/rad") if q is not None else "n/a",
                 "Abbott & Okamura 2005" if q is not None else
                 ("no Coulomb friction: the condition admits no K > 0" if b.resolution else "no encoder")])
    t1 = Table(["bound", "value", "note"], rows, title="Limits of the device")
    rows2 = [[r.label, fmt(r.B, "N m s/rad"), fmt(r.b_total, "N m s/rad"), fmt(r.passive_K_max, "N m/rad"),
              fmt(r.stable_K_max, "N m/rad")] for r in study.bounds_rows]
    t2 = Table(["configuration", "virtual damping B", "physical damping", "passive K_max", "stable K_max"], rows2,
               numeric=(1, 2, 3, 4),
               title="Passivity and stability side by side",
               note="Passivity holds against every passive operator; stability is the isolated device's. "
                    "Roughly K < 2(b − |B|)/T against K < 2(b + B)/T.")
    s = study.spec
    return Section("bounds", "Analytic bounds", "", [t1, t2],
                   formulas(s.device.delay, s.brake is not None, s.encoder is not None))


def regions_section(study: Study) -> Section | None:
    if study.regions_active is None:
        return None
    ra = study.regions_active
    cap = (f"Paper Fig. 3. Left: the region R_H* of operator + device seen through the hold, and the locus −1/H of a "
           f"spring 20 % above the passive limit; first contact at gain {ra.contact_gain:.3g} of it, i.e. "
           f"K = 2b/((2d+1)T). Right: brake rendering never meets V.")
    fig = F.regions_figure(ra, study.regions_passive, cap)
    return Section("regions", "Nyquist regions", "", figures=[fig])


def describing_section(study: Study) -> Section | None:
    lc = study.limit_cycles
    if lc is None:
        return None
    rows = [[f"{c.amplitude:.4g}", f"{c.frequency_hz:.4g}", "stable" if c.stable else "unstable"] for c in lc.cycles]
    t = Table(["commanded-torque amplitude [N m]", "frequency [Hz]", "cycle"], rows, numeric=(0, 1),
              title="Predicted limit cycles: wall at 1.6 × stable K_max with motor saturation",
              note="Harmonic balance 1 + N(A) L(e^{jωT}) = 0 on the unit circle; verdicts above compare with simulation.")
    fig = F.from_plot("fig-df", lc, "Describing function: −1/N(A) of the motor saturation against the sampled loop "
                      "L(e^{jωT}); intersections are predicted limit cycles.")
    return Section("describing", "Describing functions and limit cycles", "", [t], figures=[fig])


def zwidth_section(study: Study) -> Section:
    figs = [F.from_plot("fig-zwidth", study.zwidth,
                        f"Paper Fig. 1: impedance range of motor, brake and hybrid rendering at a displacement "
                        f"amplitude of {study.zwidth.theta0:g} rad.", size=(6.8, 4.4))]
    kb = study.kb
    note = ""
    if kb.agreement:
        a = kb.agreement
        note = (f"Simulated points: the isolated device released into the wall (1 s each); simulation and exact "
                f"stability analysis agree on {100 * a['stable']:.1f} % of the points "
                f"({a['stable_analysis_only']} stable only by analysis, {a['stable_sim_only']} only by simulation); "
                f"measured passivity (free response and imposed periodic motions up to the Nyquist frequency) "
                f"and Colgate–Schenkel agree on {100 * a['passive']:.1f} % ({a['passive_analysis_only']} passive "
                f"only by analysis, {a['passive_sim_only']} only by simulation).")
    figs.append(F.kb_plane_figure(kb.region, kb.passive_B, kb.passive_K, kb.points,
                                  "The (K, B) plane, the Z-width in Colgate & Brown's (1994) sense (the walls a device renders "
                                  "passively): Colgate–Schenkel passivity boundary, exact stability boundary "
                                  "and simulated walls (filled: stable and passive). " + note))
    return Section("zwidth", "Z-width and the (K, B) plane", note, figures=figs)


def paper_section(study: Study) -> Section | None:
    figs = []
    tables = []
    hit = study.run(EnergyBounding, ActiveSpring)
    if hit:
        name, res = hit
        figs.append(F.fig8_figure(res.t, res.member(0), res.member_events(0),
                                  f"Paper Fig. 8 (scenario '{name}'): active spring k2 = 10 k1 with energy bounding: "
                                  f"reference, motor and brake torques, the motor's energy observer, S(u) and α(u)."))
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
                                      f"Paper Fig. 9 (scenario '{name}'): {env.K:g} N m/rad wall at {env.theta_w:g} rad "
                                      f"with stiffness bounding; resisting torque against angle while compressing. "
                                      f"The steps are the encoder's counts.", compression=slice(i0, i1)))
            break
    rows = []
    for name, res in study.validation.runs.items():
        judged = res.passive_known is None or bool(res.passive_known)
        rows.append([name, study.spec.scenarios[name].controller_name,
                     ("yes" if bool(res.passive) else "no") if judged else "not judged (diverged)",
                     fmt(float(res.min_observer), "J"), fmt(float(res.max_penetration), "rad"),
                     fmt(float(res.ledger_error), "J")])
    if rows:
        tables.append(Table(["scenario", "controller", "passive", "observer min", "max penetration", "ledger error"],
                            rows, title="Simulated scenarios", numeric=(3, 4, 5),
                            note="Energy ledger: operator and motor work, brake, viscous and Coulomb dissipation, "
                                 "kinetic energy; the ledger error is the largest imbalance."))
    if not figs and not tables:
        return None
    return Section("paper", "The paper's experiments in simulation", "", tables, figures=figs)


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
    sections = [device_section(study), bounds_section(study), regions_section(study), describing_section(study),
                zwidth_section(study), paper_section(study)]
    return ReportDocument(
        title=study.spec.title,
        description="",
        spec_source=study.spec.source,
        verdicts=verdict_rows(study),
        sections=[s for s in sections if s is not None],
        footer=footer(study, command, date),
    )
