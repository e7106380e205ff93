"""The public API's shape: the analysis namespace and the notebook reprs."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import stabkit.analysis as analysis
from stabkit.validation.run import ValidationRun
from stabkit.validation.verdict import Verdict, not_applicable


def _result_classes() -> set[str]:
    """Names of every ``class X(Result)`` in stabkit/analysis, read from the source."""
    names = set()
    for path in Path(analysis.__file__).parent.glob("*.py"):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ClassDef) and any(getattr(b, "id", "") == "Result" for b in node.bases):
                names.add(node.name)
    return names


def test_analysis_exports_every_result_class_and_lists_its_names():
    found = _result_classes()
    assert {"StabilityResult", "PassivityResult"} <= found  # the scan sees the result classes at all
    assert found <= set(analysis.__all__)
    assert set(analysis.__all__) <= set(dir(analysis))
    for name in analysis.__all__:
        assert getattr(analysis, name).__name__ == name


def _run(verdicts):
    class _Spec:
        source = "bench.toml"

    return ValidationRun(_Spec(), tuple(verdicts), {})


VERDICTS = [Verdict("good", 1.0, 1.0, "1 %", True, unit="N m/rad", detail="method A"),
            Verdict("bad", 1.0, 3.0, "1 %", False),
            not_applicable("absent", "no brake")]


def test_notebook_repr_styles_only_its_own_elements():
    html = _run(VERDICTS)._repr_html_()
    css = "".join(re.findall(r"<style>(.*?)</style>", html, re.S))
    assert css, "the repr carries its stylesheet"
    css = re.sub(r"/\*.*?\*/", "", css, flags=re.S)
    selectors = [s.strip() for block in re.findall(r"([^{}]+)\{", css) for s in block.split(",")]
    assert selectors and all(s.startswith(".stabkit-verdicts") for s in selectors), selectors
    # the report's page rules (body, h1, bare table) must not leak into a notebook
    assert not re.search(r"\b(body|h1|html)\b", css)
    assert re.findall(r"<tr class='stabkit-status-(\w+)'", html) == ["agree", "disagree", "not_applicable"]
    assert "<script" not in html


def test_two_reprs_in_one_notebook_do_not_share_radio_groups():
    a, b = _run(VERDICTS)._repr_html_(), _run(VERDICTS)._repr_html_()
    ids_a, ids_b = set(re.findall(r"id='([^']+)'", a)), set(re.findall(r"id='([^']+)'", b))
    assert ids_a and not ids_a & ids_b


def test_text_repr_is_a_short_summary_with_a_fallback_in_the_html():
    run = _run(VERDICTS)
    text = repr(run)
    assert text.splitlines()[0] == "ValidationRun of bench.toml"
    assert "1 of 2 predictions confirmed, 1 not applicable" in text
    assert "NO  bad" in text and "n/a absent: no brake" in text
    assert "1 N m/rad" in text
    assert "<pre class='stabkit-text-repr-fallback'>" in run._repr_html_()

    class _Printer:
        def __init__(self):
            self.out = ""

        def text(self, s):
            self.out += s

    p = _Printer()
    run._repr_pretty_(p, False)
    assert p.out == text
