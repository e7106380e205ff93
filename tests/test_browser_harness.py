"""Tests of the headless-Chromium harness (tests/browser.py) on synthetic pages.

The pages are written here, so the expected sizes, pixel counts, requests and
errors follow from the HTML/CSS itself (independently of the harness):

* a good self-contained page (inline SVG figures with CSS-fixed sizes, a
  ``data:`` image, a ``table.verdicts``) must come out clean, with the sizes the
  CSS prescribes and the figures' exact pixel counts in the screenshot;
* a deliberately broken page (an inline script that throws, a console.error,
  a zero-size figure, a hidden figure, no verdict table) must be flagged for
  each defect, so the harness can fail;
* external resources must be recorded and blocked (fast, no network);
* the verdict-table visibility check must reject missing, hidden and
  off-page tables.
"""

from __future__ import annotations

import io
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import browser  # tests/browser.py, on pytest's pythonpath (pyproject.toml)
from browser import (
    ARTIFACT_DIR,
    ChromiumNotFound,
    artifact_path,
    chromium_path,
    inspect_page,
    require_chromium,
)


def _png_data_uri(w: int, h: int, rgb: tuple[float, float, float]) -> str:
    import base64

    import matplotlib.image

    buf = io.BytesIO()
    arr = np.empty((h, w, 3))
    arr[...] = rgb
    matplotlib.image.imsave(buf, arr, format="png")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _read_png(path: Path) -> np.ndarray:
    import matplotlib.image

    img = matplotlib.image.imread(str(path))
    return np.round(np.asarray(img)[..., :3] * 255).astype(int)


def _count(img: np.ndarray, rgb: tuple[int, int, int]) -> int:
    return int(np.all(img == np.array(rgb), axis=-1).sum())


STYLE = """
html, body { margin: 0; padding: 0; background: #ffffff; }
body { padding: 16px; font-family: sans-serif; }
figure { margin: 0 0 16px 0; }
svg { display: block; }
#fig-red svg { width: 400px; height: 300px; }
#box-blue { width: 600px; }
#fig-blue svg { width: 100%; height: auto; }
table.verdicts { border-collapse: collapse; }
table.verdicts td, table.verdicts th { border: 1px solid #000; padding: 2px 6px; }
"""

GOOD = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Harness good page</title>
<style>{style}</style></head>
<body>
<h1>Synthetic report</h1>
<table class="verdicts">
<thead><tr><th>case</th><th>predicted</th><th>simulated</th></tr></thead>
<tbody>
<tr><td>wall K=10 N m/rad</td><td>stable</td><td>stable</td></tr>
<tr><td>wall K=400 N m/rad</td><td>unstable</td><td>unstable</td></tr>
<tr><td>brake 2 N m</td><td>stable</td><td>stable</td></tr>
</tbody></table>
<figure id="fig-red">
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 400 300">
<rect x="0" y="0" width="400" height="300" fill="#ff0000"/></svg>
<figcaption>Red figure, 400 x 300 px by CSS.</figcaption></figure>
<div id="box-blue"><figure id="fig-blue">
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 100">
<rect x="0" y="0" width="200" height="100" fill="#0000ff"/></svg>
<figcaption>Blue figure, 100% of a 600 px box, aspect 2:1.</figcaption></figure></div>
<figure id="fig-img"><img alt="green" src="{png}" style="display:block;width:20px;height:10px">
<figcaption>Inline data: image.</figcaption></figure>
</body></html>
"""

BROKEN = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Harness broken page</title>
<style>{style}</style>
<script>console.error("deliberate console error");</script>
<script>throw new Error("deliberate uncaught error");</script>
</head>
<body>
<h1>Broken report</h1>
<figure id="fig-zero"><svg xmlns="http://www.w3.org/2000/svg" width="0" height="0"></svg></figure>
<figure id="fig-ok"><svg xmlns="http://www.w3.org/2000/svg" style="width:100px;height:50px">
<rect width="100" height="50" fill="#00ff00"/></svg></figure>
<figure id="fig-hidden" style="visibility:hidden"><svg xmlns="http://www.w3.org/2000/svg"
 style="width:100px;height:50px"><rect width="100" height="50"/></svg></figure>
<figure id="fig-caption-only"><figcaption>A caption but no plot.</figcaption></figure>
<script>document.body.appendChild(document.createElement("p")).textContent = undefinedName;</script>
</body></html>
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# --------------------------------------------------------------------------
# Locating the browser
# --------------------------------------------------------------------------
@pytest.mark.browser
def test_chromium_found_and_matches_launched_version(chromium):
    exe = require_chromium()
    assert exe == chromium_path()
    out = subprocess.run(
        [str(exe), "--version"], capture_output=True, text=True, timeout=60
    ).stdout
    m = re.search(r"Chromium\s+(\d+(?:\.\d+){3})", out)
    assert m, out
    assert chromium.version == m.group(1)


def test_missing_chromium_is_an_error_not_a_skip(monkeypatch, tmp_path):
    monkeypatch.setenv("CHROMIUM", str(tmp_path / "no-such-chromium"))
    assert chromium_path() is None
    with pytest.raises(ChromiumNotFound, match="CHROMIUM=.*no-such-chromium"):
        require_chromium()
    # Nothing anywhere: the message says how to install it.
    monkeypatch.delenv("CHROMIUM")
    monkeypatch.setattr(browser, "DEFAULT_PATHS", (str(tmp_path / "nothing"),))
    monkeypatch.setenv("PATH", str(tmp_path))
    assert chromium_path() is None
    with pytest.raises(ChromiumNotFound, match="apt-get install -y chromium"):
        require_chromium()
    # ChromiumNotFound is an ordinary exception (a failure), not pytest's Skipped.
    assert not issubclass(ChromiumNotFound, pytest.skip.Exception)


@pytest.mark.browser
def test_chromium_env_var_wins(monkeypatch, tmp_path):
    real = chromium_path()
    fake = tmp_path / "my-chromium"
    fake.write_text("#!/bin/sh\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CHROMIUM", str(fake))
    assert chromium_path() == fake
    monkeypatch.setenv("CHROMIUM", str(real))
    assert chromium_path() == real


def test_artifact_dir_is_repo_root_test_artifacts():
    root = Path(__file__).resolve().parents[1]
    assert ARTIFACT_DIR == root / "test-artifacts"
    p = artifact_path("browser-harness-probe.txt")
    assert p.parent.is_dir() and p.parent == ARTIFACT_DIR


# --------------------------------------------------------------------------
# A good page
# --------------------------------------------------------------------------
@pytest.mark.browser
def test_good_page_is_clean_with_css_sizes(chromium, tmp_path):
    html = _write(
        tmp_path, "good.html",
        GOOD.format(style=STYLE, png=_png_data_uri(20, 10, (0.0, 1.0, 0.0))),
    )
    shot = artifact_path("browser-harness-good.png")
    shot.unlink(missing_ok=True)
    rep = chromium.inspect(html, shot)

    assert rep.title == "Harness good page"
    assert rep.console_errors == []
    assert rep.external_requests == []          # data: image is not a request
    assert rep.problems(min_figures=3) == []
    rep.assert_ok(min_figures=3)
    assert rep.figure_ids == ["fig-red", "fig-blue", "fig-img"]
    sizes = {b.id: (b.width, b.height) for b in rep.figures}
    # Sizes prescribed by the CSS above.
    assert sizes["fig-red svg"] == (400.0, 300.0)
    assert sizes["fig-blue svg"] == (600.0, 300.0)      # 100% of 600 px, viewBox 2:1
    assert sizes["fig-img img"] == (20.0, 10.0)
    assert sizes["fig-blue"][0] == 600.0
    # A figure is at least as tall as its graphic (plus the caption).
    for f in rep.figure_ids:
        g = next(b for b in rep.figures if b.id.startswith(f + " "))
        assert sizes[f][1] > g.height
    assert rep.verdict_table_visible and rep.verdict_table_in_first_viewport
    assert rep.verdict_rows == 3
    assert rep.viewport == (1280, 800)
    assert rep.elapsed < 10.0

    # The screenshot is a full-page PNG showing each figure's exact pixels.
    assert shot.is_file() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = _read_png(shot)
    assert img.shape[1] == 1280
    assert img.shape[0] == rep.page_size[1] > 800    # taller than one viewport
    assert _count(img, (255, 0, 0)) == 400 * 300
    assert _count(img, (0, 0, 255)) == 600 * 300
    assert _count(img, (0, 255, 0)) == 20 * 10


@pytest.mark.browser
def test_width_parameter_sets_the_viewport(chromium, tmp_path):
    html = _write(
        tmp_path, "narrow.html",
        "<!DOCTYPE html><html><head><title>narrow</title><style>"
        "html,body,figure{margin:0;padding:0} svg{display:block;width:100%;height:auto}"
        "</style></head><body><figure id='wide'><svg viewBox='0 0 4 1'>"
        "<rect width='4' height='1' fill='#ff0000'/></svg></figure></body></html>",
    )
    shot = artifact_path("browser-harness-narrow.png")
    rep = chromium.inspect(html, shot, width=640)
    sizes = {b.id: (b.width, b.height) for b in rep.figures}
    assert sizes["wide svg"] == (640.0, 160.0)
    img = _read_png(shot)
    assert img.shape[1] == 640
    assert _count(img, (255, 0, 0)) == 640 * 160
    # No verdict table on this page: the harness must say so when it is required.
    assert not rep.verdict_table_visible and rep.verdict_rows == 0
    assert any("verdict table" in p for p in rep.problems())
    assert rep.problems(require_verdicts=False) == []


@pytest.mark.browser
def test_inspect_page_launches_its_own_browser(tmp_path):
    html = _write(tmp_path, "own.html", GOOD.format(style=STYLE, png=_png_data_uri(20, 10, (0, 1, 0))))
    t0 = time.perf_counter()
    rep = inspect_page(html, tmp_path / "sub" / "own.png", width=1024)
    assert time.perf_counter() - t0 < 20.0
    assert (tmp_path / "sub" / "own.png").is_file()
    assert rep.viewport == (1024, 800)
    rep.assert_ok(min_figures=3)


# --------------------------------------------------------------------------
# A broken page: the harness must fail it
# --------------------------------------------------------------------------
@pytest.mark.browser
def test_broken_page_is_flagged(chromium, tmp_path):
    html = _write(tmp_path, "broken.html", BROKEN.format(style=STYLE))
    shot = artifact_path("browser-harness-broken.png")
    rep = chromium.inspect(html, shot)
    errs = "\n".join(rep.console_errors)
    assert "deliberate console error" in errs
    assert "uncaught Error: deliberate uncaught error" in errs
    assert "undefinedName" in errs and "ReferenceError" in errs
    assert len(rep.console_errors) == 3

    zero = rep.zero_size()
    assert "fig-zero" in zero and "fig-zero svg" in zero
    assert "fig-hidden" in zero and "fig-hidden svg" in zero   # not rendered
    assert "fig-ok" not in zero and "fig-ok svg" not in zero
    sizes = {b.id: (b.width, b.height) for b in rep.figures}
    assert sizes["fig-ok svg"] == (100.0, 50.0)
    assert rep.figures_without_graphic == ["fig-caption-only"]
    assert not rep.verdict_table_visible

    probs = rep.problems()
    assert any(p.startswith("console error:") for p in probs)
    assert "zero rendered size: fig-zero" in probs
    assert "figure without graphic: fig-caption-only" in probs
    with pytest.raises(AssertionError, match="deliberate uncaught error"):
        rep.assert_ok()
    assert shot.is_file()            # the screenshot is saved even for a bad page


@pytest.mark.browser
def test_external_resources_are_recorded_and_blocked(chromium, tmp_path):
    (tmp_path / "sibling.css").write_text("body { color: #000; }")
    html = _write(
        tmp_path, "external.html",
        "<!DOCTYPE html><html><head><title>ext</title>"
        "<link rel='stylesheet' href='sibling.css'>"
        "<script src='https://cdn.example.invalid/plotly.min.js'></script>"
        "</head><body><table class='verdicts'><tr><td>x</td></tr></table>"
        f"<figure id='f'><img alt='' src='{_png_data_uri(4, 4, (1, 0, 0))}'></figure>"
        "<figure id='g'><img alt='' src='http://example.invalid/logo.png'></figure>"
        "<script src='missing.js'></script></body></html>",
    )
    t0 = time.perf_counter()
    rep = chromium.inspect(html, artifact_path("browser-harness-external.png"))
    assert time.perf_counter() - t0 < 10.0           # blocked, not timed out
    base = tmp_path.resolve().as_uri()
    assert sorted(rep.external_requests) == sorted([
        base + "/sibling.css",
        "https://cdn.example.invalid/plotly.min.js",
        "http://example.invalid/logo.png",
        base + "/missing.js",
    ])
    assert not any(u.startswith("data:") for u in rep.external_requests)
    failed = [e for e in rep.console_errors if e.startswith("request failed:")]
    assert sorted(e.split()[2] for e in failed) == sorted([
        "https://cdn.example.invalid/plotly.min.js",
        "http://example.invalid/logo.png",
        base + "/missing.js",
    ])
    # Remote URLs never reach the network: the harness itself aborts them.
    for e in failed:
        if e.split()[2].startswith("http"):
            assert "ERR_BLOCKED_BY_CLIENT" in e, e
        else:
            assert "ERR_FILE_NOT_FOUND" in e, e
    assert rep.verdict_table_visible and rep.verdict_rows == 1   # rows without tbody
    assert any(p.startswith("external request:") for p in rep.problems())


# --------------------------------------------------------------------------
# Verdict-table visibility
# --------------------------------------------------------------------------
_TABLE = ("<table class='verdicts' style='{css}'><thead><tr><th>case</th></tr></thead>"
          "<tbody><tr><td>a</td></tr><tr><td>b</td></tr></tbody></table>")


@pytest.mark.browser
@pytest.mark.parametrize(
    "before, css, visible, first",
    [
        ("", "", True, True),
        ("<div style='height:3000px'></div>", "", True, False),     # below the fold
        ("", "display:none", False, False),
        ("", "visibility:hidden", False, False),
        ("", "position:absolute; left:-10000px; top:0", False, False),  # off page
        ("", "position:absolute; top:-5000px", False, False),
        (None, "", False, False),                                       # no table
    ],
)
def test_verdict_table_visibility(chromium, tmp_path, before, css, visible, first):
    body = "<h1>t</h1>" + (before + _TABLE.format(css=css) if before is not None else "")
    html = _write(tmp_path, "table.html",
                  f"<!DOCTYPE html><html><head><title>t</title></head><body>{body}</body></html>")
    rep = chromium.inspect(html, tmp_path / "table.png")
    assert rep.verdict_table_visible is visible
    assert rep.verdict_table_in_first_viewport is first
    assert rep.verdict_rows == (0 if before is None else 2)
    assert rep.console_errors == []
