"""The report's formulas as sympy expressions (rendered to MathML).

Closed forms come from the analysis modules' own sympy derivations; the
relations around them are written with the same symbols. The MathML is kept
in the user's cache (:mod:`stabkit.disk_cache`, keyed by the versions
and by the sources of the derivation), so that only the first report of a
device shape imports sympy for it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..disk_cache import cached_json
from .document import Formula

# the files whose code decides the formulas' text (part of the cache key)
_HERE = Path(__file__).resolve().parent
_SOURCES = (_HERE / "formulas.py", _HERE / "mathml.py", _HERE.parent / "analysis" / "passivity.py",
            _HERE.parent / "analysis" / "zoh.py")


def formulas(delay: int, has_brake: bool, has_encoder: bool) -> list[Formula]:
    """Formulas of the bounds section for a device with ``delay`` samples of delay.

    Parameters
    ----------
    delay : int
        Samples of delay of the device.
    has_brake, has_encoder : bool
        Whether the device has a brake and an encoder (each adds a formula).

    Returns
    -------
    list of Formula
    """
    params = [int(delay), bool(has_brake), bool(has_encoder)]
    rows = cached_json("formulas", params, _SOURCES,
                       lambda: [[f.name, f.mathml, f.source] for f in _derive(*params)], validate=_is_rows)
    return [Formula(*r) for r in rows]


def _is_rows(value: Any) -> bool:
    """Whether a cached value is a list of [name, mathml, source] strings."""
    return isinstance(value, list) and all(
        isinstance(r, list) and len(r) == 3 and all(isinstance(x, str) for x in r) for r in value)


def _derive(delay: int, has_brake: bool, has_encoder: bool) -> list[Formula]:
    """The formulas, derived and printed with sympy (what :func:`formulas` caches)."""
    import sympy as sp

    from ..analysis.passivity import wall_passivity_expression
    from ..analysis.zoh import derive_zoh
    from .mathml import to_mathml

    K, B, T, b, w, c, z, J, delta = sp.symbols("K B T b omega c z J delta", real=True)
    Bb, fc, Delta, d = sp.symbols("B_brake f_c Delta d", real=True)
    H, Re, maxc = sp.Function("H"), sp.Function("Re"), sp.Function("maxc")
    out = []
    cs = sp.Gt(b, T / 2 * Re((1 - sp.exp(-sp.I * w * T)) * sp.exp(-sp.I * d * w * T) * H(sp.exp(sp.I * w * T)))
               / (1 - sp.cos(w * T)), evaluate=False)
    out.append(Formula("Colgate–Schenkel passivity of any H(z) with delay d, for all 0 < ωT ≤ π",
                       to_mathml(cs), "Colgate & Schenkel 1997; paper eq. 1"))
    for dd in sorted({0, delay}):
        expr = wall_passivity_expression(dd)
        rel = sp.Ge(b, maxc(sp.factor_terms(sp.expand(expr))))
        out.append(Formula(f"spring-damper wall K + B(1 − z⁻¹)/T, d = {dd}, c = cos ωT (sympy derivation)",
                           to_mathml(rel), "d = 0: b > KT/2 + |B| (paper eq. 1)"))
    # with d samples of delay the limit is 2b/((2d+1)T), d filled in (never 2b/T on a delayed device)
    out.append(Formula("sampling limit of a pure spring" + (f", d = {delay}" if delay else ""),
                       to_mathml(sp.Eq(sp.Symbol("k_lim"), 2 * b / ((2 * delay + 1) * T))),
                       "paper sec. 4.2" if delay == 0 else "Colgate & Schenkel 1997, with the delay"))
    if has_brake:
        out.append(Formula("brake as physical damping", to_mathml(sp.Gt(b + Bb, T * K / 2)), "paper sec. 2 [14]"))
    if has_encoder:
        out.append(Formula("quantization and Coulomb friction",
                           to_mathml(sp.Le(K, sp.Min(2 * b / ((2 * delay + 1) * T), 2 * fc / Delta))), "Abbott & Okamura 2005"))
    num, den, dsym = derive_zoh()["integrator"]
    M = derive_zoh()["symbols"][1]
    subs = {dsym: delta, M: J}
    n1, n0 = (sp.sympify(x).subs(subs) for x in num)
    a = [sp.sympify(x).subs(subs) for x in den]
    char = sp.Eq(z ** (delay + 1) * (a[0] * z**2 + a[1] * z + a[2])
                 + (sp.simplify(n1) * z + sp.simplify(n0)) * ((K + B / T) * z - B / T), 0)
    out.append(Formula(f"characteristic equation of the sampled loop (ZOH, δ = bT/J, d = {delay}); "
                       "stable iff every root has |z| < 1",
                       to_mathml(char), "ZOH discretisation derived with sympy; Gil et al. 2004"))
    return out
