"""`stabkit report`: a self-contained page, checked as a reader sees it (headless Chromium)."""
from __future__ import annotations

import re
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import pytest

from stabkit.cli.main import main
from stabkit.report import make_report_html
from stabkit.spec import load_spec, parse_spec
from stabkit.validation.study import run_study

import browser  # tests/browser.py, the Chromium harness (on pytest's pythonpath)
from devices import SMALL_DEVICE_TOML

ROOT = Path(__file__).resolve().parents[1]
SMALL = SMALL_DEVICE_TOML + "[motor]\ntau_max = 0.5\n[encoder]\ncounts_per_rev = 4000\n"


@pytest.fixture(scope="module")
def default_report(tmp_path_factory):
    """The README's main job: the embedded bench, through the real CLI."""
    out = tmp_path_factory.mktemp("rep") / "rossa2013.html"
    assert main(["report", "-o", str(out), "--quiet"]) == 0
    return out


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def _reads_well(rep, min_figures):
    assert rep.console_errors == []
    assert rep.external_requests == []
    assert rep.headline_in_first_viewport  # what the device renders, before scrolling
    assert rep.verdict_table_visible
    assert rep.n_figures() >= min_figures
    assert rep.zero_size() == []
    assert rep.page_size[0] <= 1280  # nothing forces horizontal scrolling
    assert rep.svg_text_overlaps == []  # no label printed over another
    assert rep.legends_on_data == []  # every legend outside the plotting area
    widths = set(rep.graphic_widths().values())
    assert len(widths) == 1, rep.graphic_widths()  # one rendered width for every figure
    rep.assert_ok(min_figures=min_figures)


def _one_font_scale(html):
    """Every SVG has the same viewBox width: at one rendered width, one font scale."""
    widths = {float(w) for w in re.findall(r'<svg[^>]*viewBox="0 0 ([0-9.]+) [0-9.]+"', html)}
    assert len(widths) == 1, widths


@pytest.mark.browser
@pytest.mark.slow
def test_default_report_in_a_browser(default_report, chromium):
    rep = chromium.inspect(default_report, browser.artifact_path("report-rossa2013.png"),
                           viewport_screenshot_path=browser.artifact_path("report-rossa2013-first-viewport.png"))
    _reads_well(rep, 6)
    _one_font_scale(default_report.read_text())


@pytest.mark.browser
@pytest.mark.slow
def test_other_device_report_in_a_browser(tmp_path, chromium):
    """A device unlike the bench (linear, 1 kHz, delay 1, motor only): same checks, its own wording."""
    out = tmp_path / "desktop1khz.html"
    assert main(["report", str(ROOT / "analyses" / "desktop1khz.toml"), "-o", str(out), "--quiet"]) == 0
    rep = chromium.inspect(out, browser.artifact_path("report-desktop1khz.png"),
                           viewport_screenshot_path=browser.artifact_path("report-desktop1khz-first-viewport.png"))
    _reads_well(rep, 4)
    html = out.read_text()
    _one_font_scale(html)
    text = unescape(html)
    assert "the paper's Fig." not in text and "Paper Fig." not in text  # not the paper's experiment
    assert "with the brake's damping" in text and "no [brake]" in text  # said, not silently left out


def test_default_report_is_self_contained_and_complete(default_report):
    html = default_report.read_text()
    p = _Tags()
    p.feed(html)
    tags = {t for t, _ in p.tags}
    assert "script" not in tags and "link" not in tags and "img" not in tags and "iframe" not in tags
    for _, attrs in p.tags:
        for k in ("src", "href"):
            v = attrs.get(k)
            assert v is None or v.startswith("#"), v  # only in-page anchors
    assert html.count("<svg") >= 6 and html.count("<math") >= 5
    for needle in ("Verdicts", "Analytic bounds", "Nyquist regions", "Z-width", "Fig. 8", "Fig. 9",
                   "SHA-256", "numpy", "kg m²", "N m/rad", "ASSUMPTION"):
        assert needle in html, needle
    assert html.index("id=\"headline\"") < html.index("id=\"verdicts\"") < html.index("id=\"device\"")
    text = unescape(html)
    assert "After the paper's Fig. 8" in text and "After the paper's Fig. 9" in text  # the bench is the paper's
    assert "NOT confirmed" not in html
    spec = load_spec()
    assert spec.sha256 in html


@pytest.mark.slow
def test_escaping_of_spec_strings(tmp_path):
    evil = tmp_path / "evil.toml"
    evil.write_text('title = "<script>alert(1)</script> & <b>bold</b>"\n' + SMALL)
    out = tmp_path / "evil.html"
    assert main(["report", str(evil), "-o", str(out), "--quiet"]) == 0
    html = out.read_text()
    assert "<script" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt; &amp; &lt;b&gt;bold&lt;/b&gt;" in html


@pytest.mark.slow
def test_same_inputs_same_bytes_except_the_footer_date():
    study = run_study(parse_spec(SMALL, source="small.toml", name="small"))
    a = make_report_html(study, date="2026-01-01 00:00 UTC")
    b = make_report_html(study, date="2026-01-01 00:00 UTC")
    assert a == b
    study2 = run_study(parse_spec(SMALL, source="small.toml", name="small"))
    c = make_report_html(study2, date="2030-12-31 23:59 UTC")
    assert c.replace("2030-12-31 23:59 UTC", "2026-01-01 00:00 UTC") == a
    # no date inside the figures
    for svg in re.findall(r"<svg.*?</svg>", a, flags=re.S):
        assert "2026-01-01" not in svg and "dc:date" not in svg


@pytest.mark.slow
def test_default_output_path_and_folder_created(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = tmp_path / "mydev.toml"
    spec.write_text(SMALL)
    assert main(["report", str(spec), "--quiet"]) == 0
    out = tmp_path / "reports" / "mydev.html"
    assert out.exists() and out.stat().st_size > 10_000
    assert [p.name for p in (tmp_path / "reports").iterdir()] == ["mydev.html"]


def test_errors_leave_existing_report_untouched(tmp_path, capsys):
    out = tmp_path / "r.html"
    out.write_text("previous report")
    bad = tmp_path / "bad.toml"
    bad.write_text("[device]\nJ = -1\nb = 1\nT = 1\n")
    assert main(["report", str(bad), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[device]: J: must be > 0" in err and err.count("\n") == 1
    assert out.read_text() == "previous report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "r.html"]


def test_unwritable_output_folder(tmp_path, capsys):
    target = tmp_path / "file-not-dir"
    target.write_text("x")
    assert main(["report", "-o", str(target / "r.html"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not writable" in err or "cannot" in err
    assert main(["report", "-o", str(tmp_path), "--quiet"]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    import stabkit.output as w

    out = tmp_path / "r.html"
    out.write_text("old")

    class Boom(Exception):
        pass

    real_replace = w.os.replace

    def failing_replace(src, dst):
        raise Boom()

    monkeypatch.setattr(w.os, "replace", failing_replace)
    with pytest.raises(Boom):
        w.write_output(out, "new text")
    monkeypatch.setattr(w.os, "replace", real_replace)
    assert out.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r.html"]


@pytest.mark.slow
def test_diverging_scenario_is_a_failed_verdict_not_a_crash(tmp_path):
    spec = tmp_path / "div.toml"
    spec.write_text((SMALL + """
[environments.stiff]
type = "spring-damper"
K = 1.0e6
[controllers.m]
type = "motor-only"
[operators.rel]
type = "none"
theta0 = 0.01
[scenarios.blowup]
environment = "stiff"
controller = "m"
operator = "rel"
duration = 0.2
""").replace("tau_max = 0.5", "tau_max = 1.0e9"))  # a motor that never saturates: it diverges
    out = tmp_path / "div.html"
    assert main(["report", str(spec), "-o", str(out), "--quiet"]) == 0
    html = out.read_text()
    assert "NOT confirmed" in html and "diverged at t =" in html
