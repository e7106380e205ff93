"""ReportDocument -> one self-contained HTML page (jinja2, autoescaped)."""
from __future__ import annotations

from importlib import resources

import jinja2

from .document import ReportDocument


def _environment() -> jinja2.Environment:
    loader = jinja2.PackageLoader("stabkit.report", "templates")
    return jinja2.Environment(loader=loader, autoescape=jinja2.select_autoescape(["html"]), undefined=jinja2.StrictUndefined)


def render_html(doc: ReportDocument) -> str:
    """Render the page. Spec strings are escaped; SVG and MathML are trusted output of stabkit."""
    css = resources.files("stabkit.report").joinpath("style.css").read_text("utf-8")
    template = _environment().get_template("report.html")
    n_agree = sum(1 for v in doc.verdicts if v.status == "agree")
    n_na = sum(1 for v in doc.verdicts if v.status == "not_applicable")
    return template.render(
        title=doc.title,
        description=doc.description,
        spec_source=doc.spec_source,
        verdicts=doc.verdicts,
        n_agree=n_agree,
        n_disagree=len(doc.verdicts) - n_agree - n_na,
        n_na=n_na,
        headline=doc.headline,
        sections=doc.sections,
        footer=doc.footer,
        css=css,
    )


def render_verdicts_html(verdicts) -> str:
    """The report's verdict table alone (for notebooks: ``ValidationRun._repr_html_``)."""
    from .build import verdict_rows_of

    css = resources.files("stabkit.report").joinpath("style.css").read_text("utf-8")
    table = _environment().get_template("verdicts.html").render(verdicts=verdict_rows_of(verdicts))
    status = [getattr(v, "status", "agree" if v.agree else "disagree") for v in verdicts]
    n_na = status.count("not_applicable")
    na = f", {n_na} not applicable" if n_na else ""
    return (f"<div class='stabkit'><style>{css}</style><p><strong>{status.count('agree')} of "
            f"{len(verdicts) - n_na} predictions confirmed{na}</strong></p>{table}</div>")
