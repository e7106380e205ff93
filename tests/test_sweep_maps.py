"""Agreement maps of a sweep: `stabkit sweep --html/--png` and a `[report] sweep` in the report."""
from __future__ import annotations

import re
import struct
import zlib
from html import unescape

import pytest

from stabkit.cli.main import main
from stabkit.errors import SpecError
from stabkit.spec import parse_spec

from devices import SMALL_DEVICE_TOML

MOTOR_SPEC = SMALL_DEVICE_TOML + "[motor]\ntau_max = 0.5\n[encoder]\ncounts_per_rev = 4000\n"
GRID = ["--param", "K=1:30:3", "--param", "B=0:0.004:2", "--duration", "0.05", "--workers", "1"]


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    """One tiny sweep of the bench's virtual-wall writing both the page and the image."""
    d = tmp_path_factory.mktemp("maps")
    html, png = d / "maps.html", d / "maps.png"
    assert main(["sweep", "--scenario", "virtual-wall", *GRID, "--html", str(html), "--png", str(png)]) == 0
    return html.read_text("utf-8"), png.read_bytes()


def _svg_texts(svg: str) -> list[str]:
    # matplotlib writes each text drawn as paths with its string in a comment
    return [unescape(t.strip()) for t in re.findall(r"<!-- (.*?) -->", svg)]


def test_html_page_is_self_contained(maps):
    html, _ = maps
    assert html.lstrip().lower().startswith("<!doctype html>")
    assert not re.search(r"<(script|link|img|iframe)\b", html, flags=re.I)
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html, flags=re.I)
    assert not re.search(r"url\(\s*['\"]?(https?:)?//", html)


def test_html_maps_label_both_axes_with_units_and_have_a_legend(maps):
    html, _ = maps
    svgs = re.findall(r"<svg.*?</svg>", html, flags=re.S)
    assert len(svgs) == 1
    texts = _svg_texts(svgs[0])
    # the three panels (bounded, at rest, passive) label K and B with their units
    assert sum(t.startswith("virtual stiffness K [N m/rad]") for t in texts) == 3, texts
    assert sum(t.startswith("virtual damping B [N m s/rad]") for t in texts) == 3, texts
    for title in ("bounded", "at rest", "passive"):
        assert any(t.startswith(title + " (") for t in texts), title
    assert 'id="legend_1"' in svgs[0]
    for label in ("both", "simulation only", "analysis only", "neither", "predicted boundary of bounded",
                  "predicted boundary of at rest"):
        assert any(t.startswith(label) for t in texts), label


def test_png_is_a_valid_image_of_both_maps(maps):
    _, png = maps
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    length, kind = struct.unpack(">I4s", png[8:16])
    assert kind == b"IHDR" and length == 13
    width, height = struct.unpack(">II", png[16:24])
    assert zlib.crc32(png[12:29]) == struct.unpack(">I", png[29:33])[0]  # the header's checksum
    assert width >= 800 and 0.3 * width < height < width  # three maps side by side, legend below
    assert png.endswith(b"IEND\xaeB`\x82")


def test_maps_need_a_two_dimensional_grid(capsys, tmp_path):
    out = tmp_path / "m.html"
    code = main(["sweep", "--scenario", "virtual-wall", "--param", "K=1:30:3", "--html", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--html" in err and "two --param" in err
    assert not out.exists()


def test_maps_and_json_cannot_both_go_to_stdout(capsys):
    code = main(["sweep", "--scenario", "virtual-wall", *GRID, "--json", "--html", "-"])
    assert code == 2 and "stdout" in capsys.readouterr().err


# ----------------------------------------------------------------------------- [report] sweep
REPORT = '[report]\nsweep = { scenario = "virtual-wall", params = ["K=1:30:3", "B=0:0.004:2"], duration = 0.1 }\n'


def test_report_sweep_is_read_from_the_spec():
    spec = parse_spec(MOTOR_SPEC + REPORT, source="knob.toml")
    rs = spec.report_sweep
    assert (rs.scenario, rs.params, rs.duration) == ("virtual-wall", ("K=1:30:3", "B=0:0.004:2"), 0.1)


@pytest.mark.parametrize("body, where, what", [
    ("sweep = 3", "[report]", "sweep: expected a table"),
    ("swep = {}", "[report]", "unknown field 'swep'"),
    ('sweep = { params = ["K=1:2:2", "B=0:1:2"] }', "[report.sweep]", "missing field 'scenario'"),
    ('sweep = { scenario = "nope", params = ["K=1:2:2", "B=0:1:2"] }', "[report.sweep]", "scenario: unknown scenario"),
    ('sweep = { scenario = "virtual-wall", params = ["K=1:2:2"] }', "[report.sweep]", "params: "),
    ('sweep = { scenario = "virtual-wall", params = ["K=1:2", "B=0:1:2"] }', "[report.sweep]", "params: "),
    ('sweep = { scenario = "virtual-wall", params = ["K=1:2:2", "B=0:1:2"], duration = -1 }', "[report.sweep]",
     "duration: "),
    ('sweep = { scenario = "virtual-wall", params = ["K=1:2:2", "B=0:1:2"], colour = 1 }', "[report.sweep]",
     "unknown field 'colour'"),
    ('sweep = { scenario = "virtual-wall", params = ["K=1:60:3", "K=0:0.005:2"] }', "[report.sweep]",
     "params: "),  # the same axis twice is no 2-D map
])
def test_report_sweep_errors_name_file_table_and_field(body, where, what):
    with pytest.raises(SpecError) as exc:
        parse_spec(MOTOR_SPEC + "[report]\n" + body + "\n", source="knob.toml")
    msg = str(exc.value)
    assert msg.startswith(f"knob.toml: {where}: ") and what in msg, msg


@pytest.mark.slow
def test_report_includes_the_spec_sweep(tmp_path):
    spec = tmp_path / "knob.toml"
    spec.write_text(MOTOR_SPEC + REPORT)
    out = tmp_path / "knob.html"
    assert main(["report", str(spec), "-o", str(out), "--quiet"]) == 0
    html = out.read_text("utf-8")
    sec = re.search(r'<section id="sweep">(.*?)</section>', html, flags=re.S)
    assert sec, "no sweep section"
    body = sec.group(1)
    assert 'id="fig-sweep"' in body and "K=1:30:3" in unescape(body)
    texts = _svg_texts(re.search(r"<svg.*?</svg>", body, flags=re.S).group(0))
    assert any(t.startswith("virtual stiffness K [N m/rad]") for t in texts)
    assert any(t.startswith("virtual damping B [N m s/rad]") for t in texts)
