"""Headless-Chromium harness for testing stabkit's self-contained HTML report.

This is a helper module for tests (it is not collected by pytest: its name does
not start with ``test_``).  It opens an HTML file in headless Chromium (the
Debian package ``chromium``, installed by ``.ci/run``) through Playwright's
bundled driver, and reports what a reader would see:

* console errors, uncaught page errors, failed and blocked requests;
* the rendered size of every ``<figure>`` and of the graphic (``svg``, ``img``,
  ``canvas``) inside it;
* whether the verdict table (``table.verdicts``) is visible;
* every request that is not the document itself or a ``data:`` URI (a
  self-contained report makes none);
* a full-page screenshot written as a test artifact.

Playwright is used only as a driver: ``playwright install`` is never needed
(nor wanted); the system Chromium is launched through ``executable_path``.
Requests to anything but ``file:`` URLs are aborted before they reach the
network, so a report that references a CDN fails fast and deterministically
instead of hanging on a sandboxed machine.

Typical use in a test module (one browser launch per module)::

    import pytest
    from browser import artifact_path, launch_browser

    @pytest.fixture(scope="module")
    def chromium():
        with launch_browser() as b:
            yield b

    def test_report_renders(chromium, tmp_path):
        html = write_report(tmp_path)          # however the report is made
        rep = chromium.inspect(html, artifact_path("report.png"))
        rep.assert_ok(min_figures=3)

A missing browser is a failure, never a skip: CI must install it.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import shutil
import time
from pathlib import Path
from typing import Any, NamedTuple, Sequence

__all__ = [
    "ARTIFACT_DIR",
    "CHROMIUM_ARGS",
    "Box",
    "ChromiumNotFound",
    "HeadlessChromium",
    "PageReport",
    "artifact_path",
    "chromium_path",
    "inspect_page",
    "launch_browser",
    "require_chromium",
]

#: Repository root (this file is ``<root>/tests/browser.py``).
REPO_ROOT = Path(__file__).resolve().parents[1]

#: Where screenshots and other test artifacts go (git-ignored).
ARTIFACT_DIR = REPO_ROOT / "test-artifacts"

#: Well-known install locations tried after the ``CHROMIUM`` variable.
DEFAULT_PATHS: tuple[str, ...] = ("/usr/bin/chromium",)

#: Names looked up on ``PATH`` after :data:`DEFAULT_PATHS`.
PATH_NAMES: tuple[str, ...] = ("chromium", "chromium-browser")

#: Command-line flags: headless, no sandbox (root in containers), no GPU, and
#: no background traffic of the browser's own (sync, updates, QUIC probes).
CHROMIUM_ARGS: tuple[str, ...] = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
)

#: Default viewport height in CSS pixels ("first screen" of the report).
VIEWPORT_HEIGHT = 800

#: Timeout for page loads and browser operations, in milliseconds.
TIMEOUT_MS = 30_000

_INSTALL_HINT = (
    "Install it with `apt-get install -y chromium` (Debian package, as .ci/run "
    "does) or point the CHROMIUM environment variable at a Chromium executable."
)


class ChromiumNotFound(RuntimeError):
    """Raised when no usable Chromium executable (or driver) can be found."""


# --------------------------------------------------------------------------
# Locating the browser
# --------------------------------------------------------------------------
def _is_executable(path: str | os.PathLike[str]) -> bool:
    p = Path(path)
    return p.is_file() and os.access(p, os.X_OK)


def chromium_path() -> Path | None:
    """Locate a Chromium executable.

    Looks, in order, at the ``CHROMIUM`` environment variable, at
    :data:`DEFAULT_PATHS` (``/usr/bin/chromium``), then for ``chromium`` /
    ``chromium-browser`` on ``PATH``.

    Returns
    -------
    pathlib.Path or None
        The executable, or ``None`` if none is found.  If ``CHROMIUM`` is set
        but does not name an executable file, ``None`` is returned (an explicit
        setting is not silently replaced by another browser).
    """
    env = os.environ.get("CHROMIUM", "").strip()
    if env:
        found = shutil.which(env) if os.sep not in env else env
        return Path(found) if found and _is_executable(found) else None
    for cand in DEFAULT_PATHS:
        if _is_executable(cand):
            return Path(cand)
    for name in PATH_NAMES:
        found = shutil.which(name)
        if found:
            return Path(found)
    return None


def require_chromium() -> Path:
    """Return the Chromium executable, or fail loudly.

    Meant to be called from tests and fixtures: a missing browser is a test
    *failure* (CI must install it), never a skip.

    Returns
    -------
    pathlib.Path
        Path of the Chromium executable.

    Raises
    ------
    ChromiumNotFound
        If no executable is found (the message says where it looked and how to
        install one), or if the Python driver ``playwright`` is not installed.
    """
    path = chromium_path()
    if path is None:
        env = os.environ.get("CHROMIUM", "").strip()
        if env:
            where = f"CHROMIUM={env!r} is not an executable file"
        else:
            where = (
                f"not found at {', '.join(DEFAULT_PATHS)} nor as "
                f"{' / '.join(PATH_NAMES)} on PATH"
            )
        raise ChromiumNotFound(
            f"Headless Chromium is required by the HTML report tests: {where}. "
            + _INSTALL_HINT
        )
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on environment
        raise ChromiumNotFound(
            "The Python package 'playwright' (browser driver) is required by the "
            "HTML report tests; install the test extras: pip install -e '.[test]'. "
            "Do not run `playwright install`: the system Chromium is used."
        ) from exc
    return path


def artifact_path(name: str) -> Path:
    """Path of a test artifact ``name`` in :data:`ARTIFACT_DIR` (created if missing)."""
    ARTIFACT_DIR.mkdir(parents=True, exist_ok=True)
    return ARTIFACT_DIR / name


# --------------------------------------------------------------------------
# Result of one inspection
# --------------------------------------------------------------------------
class Box(NamedTuple):
    """Rendered size, in CSS pixels, of one element.

    ``id`` is the figure's ``id`` (``figure[i]`` if it has none); a graphic
    inside it is named ``"<figure id> svg"`` (``svg[j]``, ``img``, ... when
    there are several).  An element that is not rendered (``display: none``,
    ``visibility: hidden``, ``opacity: 0``, or inside such an element) has
    size 0 x 0.
    """

    id: str
    width: float
    height: float


@dataclasses.dataclass(frozen=True)
class PageReport:
    """What headless Chromium saw when it opened a page.

    Attributes
    ----------
    url : str
        ``file:`` URL of the page.
    title : str
        ``document.title``.
    console_errors : list of str
        Console messages of type ``error``, uncaught page errors (with their
        location), failed or blocked requests, HTTP errors and crashes.
    figures : list of Box
        Rendered size of every ``<figure>`` followed by the graphics
        (``svg``/``img``/``canvas``, outermost only) inside it, in document
        order.
    figure_ids : list of str
        Ids of the ``<figure>`` elements alone, in document order.
    figures_without_graphic : list of str
        Ids of figures that contain no ``svg``, ``img`` or ``canvas``.
    verdict_table_visible : bool
        ``table.verdicts`` exists, is rendered (not hidden), has non-zero size
        and lies (at least partly) on the page.
    verdict_table_in_first_viewport : bool
        It also starts within the first viewport height.
    verdict_rows : int
        Number of body rows of the verdict table (0 if absent).
    external_requests : list of str
        URLs requested other than the page itself and ``data:`` URIs (non-
        ``file:`` ones were aborted before reaching the network).
    screenshot_path : pathlib.Path
        Full-page PNG screenshot.
    viewport : tuple of int
        Viewport (width, height) in CSS pixels.
    page_size : tuple of int
        Scroll width and height of the document in CSS pixels.
    elapsed : float
        Wall time of the inspection, in seconds (load + measure + screenshot).
    headline_in_first_viewport : bool
        A visible ``section.headline`` starts within the first viewport.
    svg_text_overlaps : list of str
        Pairs of text boxes (matplotlib ``text_*`` groups) of one figure's
        SVG that overlap by more than a pixel each way.
    legends_on_data : list of str
        Legends (``legend_*``) lying on their axes' plotting area.
    """

    url: str
    title: str
    console_errors: list[str]
    figures: list[Box]
    figure_ids: list[str]
    figures_without_graphic: list[str]
    verdict_table_visible: bool
    verdict_table_in_first_viewport: bool
    verdict_rows: int
    external_requests: list[str]
    screenshot_path: Path
    viewport: tuple[int, int]
    page_size: tuple[int, int]
    elapsed: float
    headline_in_first_viewport: bool = False
    svg_text_overlaps: list[str] = dataclasses.field(default_factory=list)
    legends_on_data: list[str] = dataclasses.field(default_factory=list)

    def graphic_widths(self) -> dict[str, float]:
        """Rendered width of each figure's graphic (``"<figure id> svg"``)."""
        return {b.id: b.width for b in self.figures if " " in b.id}

    def zero_size(self) -> list[str]:
        """Ids of figures or graphics whose rendered width or height is 0."""
        return [b.id for b in self.figures if not (b.width > 0 and b.height > 0)]

    def n_figures(self) -> int:
        """Number of ``<figure>`` elements on the page."""
        return len(self.figure_ids)

    def problems(
        self, *, min_figures: int = 1, require_verdicts: bool = True
    ) -> list[str]:
        """Everything that would make the report unusable, as readable lines.

        Parameters
        ----------
        min_figures : int
            Minimum number of ``<figure>`` elements expected.
        require_verdicts : bool
            Whether a visible, non-empty ``table.verdicts`` is required.
        """
        out = [f"console error: {e}" for e in self.console_errors]
        out += [f"external request: {u}" for u in self.external_requests]
        out += [f"zero rendered size: {i}" for i in self.zero_size()]
        out += [f"figure without graphic: {i}" for i in self.figures_without_graphic]
        if self.n_figures() < min_figures:
            out.append(f"{self.n_figures()} figure(s) found, expected >= {min_figures}")
        if require_verdicts:
            if not self.verdict_table_visible:
                out.append("verdict table (table.verdicts) missing or not visible")
            elif self.verdict_rows == 0:
                out.append("verdict table has no rows")
        return out

    def assert_ok(self, *, min_figures: int = 1, require_verdicts: bool = True) -> None:
        """Raise ``AssertionError`` listing :meth:`problems`, if there are any."""
        probs = self.problems(min_figures=min_figures, require_verdicts=require_verdicts)
        if probs:
            raise AssertionError(
                f"{self.url} (screenshot: {self.screenshot_path}):\n  - "
                + "\n  - ".join(probs)
            )


# --------------------------------------------------------------------------
# Browser session
# --------------------------------------------------------------------------
_DRIVER: Any = None


def _driver() -> Any:
    """One Playwright driver process per Python process (stopped at exit)."""
    global _DRIVER
    if _DRIVER is None:
        require_chromium()
        from playwright.sync_api import sync_playwright

        _DRIVER = sync_playwright().start()
        atexit.register(_stop_driver)
    return _DRIVER


def _stop_driver() -> None:
    global _DRIVER
    if _DRIVER is not None:
        try:
            _DRIVER.stop()
        finally:
            _DRIVER = None


_MEASURE_JS = r"""
() => {
  const shown = (el) => el.checkVisibility({opacityProperty: true,
                                            visibilityProperty: true});
  const size = (el) => {
    if (!shown(el)) return [0, 0];
    const r = el.getBoundingClientRect();
    return [r.width, r.height];
  };
  const figures = [], bare = [], ids = [];
  document.querySelectorAll('figure').forEach((f, i) => {
    const fid = f.id || `figure[${i}]`;
    ids.push(fid);
    figures.push([fid, ...size(f)]);
    const gs = Array.from(f.querySelectorAll('svg, img, canvas'))
      .filter((g) => !(g.parentElement && g.parentElement.closest('svg')));
    if (gs.length === 0) bare.push(fid);
    const counts = {};
    gs.forEach((g) => { const t = g.tagName.toLowerCase(); counts[t] = (counts[t] || 0) + 1; });
    const seen = {};
    gs.forEach((g) => {
      const t = g.tagName.toLowerCase();
      const j = seen[t] = (seen[t] === undefined ? 0 : seen[t] + 1);
      figures.push([counts[t] > 1 ? `${fid} ${t}[${j}]` : `${fid} ${t}`, ...size(g)]);
    });
  });
  const de = document.documentElement;
  const pageW = Math.max(de.scrollWidth, document.body ? document.body.scrollWidth : 0);
  const pageH = Math.max(de.scrollHeight, document.body ? document.body.scrollHeight : 0);
  let table = null;
  const t = document.querySelector('table.verdicts');
  if (t) {
    const r = t.getBoundingClientRect();
    const x = r.left + window.scrollX, y = r.top + window.scrollY;
    const body = t.tBodies.length
      ? Array.from(t.tBodies).reduce((n, b) => n + b.rows.length, 0)
      : t.rows.length - (t.tHead ? t.tHead.rows.length : 0);
    table = {x: x, y: y, w: r.width, h: r.height, shown: shown(t), rows: body};
  }
  // The headline box (what the device renders), if the page has one.
  let headline = null;
  const hb = document.querySelector('section.headline');
  if (hb && shown(hb)) {
    const r = hb.getBoundingClientRect();
    headline = {y: r.top + window.scrollY, h: r.height};
  }
  // Inside each figure's SVG (matplotlib's ids): text boxes that overlap
  // each other, and legends that lie on an axes' plotting area.
  const boxOf = (el) => el.getBoundingClientRect();
  const cross = (a, b) => Math.min(a.right, b.right) - Math.max(a.left, b.left) > 1 &&
                          Math.min(a.bottom, b.bottom) - Math.max(a.top, b.top) > 1;
  const overlaps = [], onData = [];
  document.querySelectorAll('figure').forEach((f, i) => {
    const fid = f.id || `figure[${i}]`;
    const svg = f.querySelector('svg');
    if (!svg) return;
    const texts = Array.from(svg.querySelectorAll('g[id^="text_"]'))
      .map((g) => [g.id, boxOf(g)]).filter(([, r]) => r.width > 0 && r.height > 0);
    for (let a = 0; a < texts.length; a++)
      for (let c = a + 1; c < texts.length; c++)
        if (cross(texts[a][1], texts[c][1])) overlaps.push(`${fid}: ${texts[a][0]} / ${texts[c][0]}`);
    svg.querySelectorAll('g[id^="axes_"]').forEach((ax) => {
      const bg = ax.querySelector(':scope > g[id^="patch_"]');
      if (!bg) return;
      const area = boxOf(bg);
      ax.querySelectorAll('g[id^="legend_"]').forEach((lg) => {
        if (cross(boxOf(lg), area)) onData.push(`${fid}: ${lg.id} on ${ax.id}`);
      });
    });
  });
  return {figures: figures, ids: ids, bare: bare, table: table, pageW: pageW, pageH: pageH,
          title: document.title, headline: headline, overlaps: overlaps, onData: onData};
}
"""

_SETTLE_JS = r"""
async () => {
  if (document.fonts) { await document.fonts.ready; }
  await new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)));
}
"""


class HeadlessChromium:
    """A running headless Chromium; inspect any number of pages with it.

    Use :func:`launch_browser` (a context manager works too) and call
    :meth:`close` when done.  Each :meth:`inspect` uses a fresh browser
    context, so pages do not share state.

    Parameters
    ----------
    executable : path-like, optional
        Chromium executable; default :func:`require_chromium`.
    args : sequence of str
        Command-line flags, default :data:`CHROMIUM_ARGS`.
    """

    def __init__(
        self,
        executable: str | os.PathLike[str] | None = None,
        args: Sequence[str] = CHROMIUM_ARGS,
    ) -> None:
        exe = Path(executable) if executable is not None else require_chromium()
        self.executable = exe
        self._browser = _driver().chromium.launch(
            executable_path=str(exe),
            headless=True,
            args=list(args),
            timeout=TIMEOUT_MS,
        )
        self.version: str = self._browser.version

    def close(self) -> None:
        """Shut the browser down (idempotent)."""
        if self._browser is not None:
            try:
                self._browser.close()
            finally:
                self._browser = None

    def __enter__(self) -> "HeadlessChromium":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def inspect(
        self,
        html_path: str | os.PathLike[str],
        screenshot_path: str | os.PathLike[str],
        width: int = 1280,
        height: int = VIEWPORT_HEIGHT,
        viewport_screenshot_path: str | os.PathLike[str] | None = None,
    ) -> PageReport:
        """Open ``html_path`` and report what it looks like; see :func:`inspect_page`.

        ``viewport_screenshot_path``, if given, also receives a PNG of the
        first viewport (what a reader sees before scrolling).
        """
        if self._browser is None:
            raise RuntimeError("browser is closed")
        t0 = time.perf_counter()
        html = Path(html_path).resolve()
        if not html.is_file():
            raise FileNotFoundError(f"no such HTML file: {html}")
        shot = Path(screenshot_path)
        shot.parent.mkdir(parents=True, exist_ok=True)
        url = html.as_uri()

        errors: list[str] = []
        external: list[str] = []

        def note_external(u: str) -> None:
            if u != url and not u.startswith(("data:", "about:")) and u not in external:
                external.append(u)

        def on_console(msg: Any) -> None:
            if msg.type == "error":
                loc = msg.location or {}
                where = loc.get("url") or ""
                if where:
                    where = f" ({where}:{loc.get('lineNumber', 0) + 1})"
                errors.append(f"console.error: {msg.text}{where}")

        def on_pageerror(err: Any) -> None:
            stack = (getattr(err, "stack", None) or "").splitlines()
            where = next((s.strip() for s in stack[1:] if s.strip().startswith("at ")), "")
            errors.append(
                f"uncaught {getattr(err, 'name', 'Error') or 'Error'}: "
                f"{getattr(err, 'message', str(err))}" + (f" [{where}]" if where else "")
            )

        def on_requestfailed(req: Any) -> None:
            errors.append(f"request failed: {req.url} ({req.failure})")

        def on_response(resp: Any) -> None:
            if resp.status >= 400:
                errors.append(f"HTTP {resp.status}: {resp.url}")

        def on_route(route: Any) -> None:
            u = route.request.url
            note_external(u)
            if u.startswith("file:"):
                route.continue_()
            else:  # never touch the network
                route.abort("blockedbyclient")

        context = self._browser.new_context(
            viewport={"width": int(width), "height": int(height)},
            device_scale_factor=1,
            service_workers="block",
        )
        try:
            context.set_default_timeout(TIMEOUT_MS)
            page = context.new_page()
            page.on("console", on_console)
            page.on("pageerror", on_pageerror)
            page.on("requestfailed", on_requestfailed)
            page.on("response", on_response)
            page.on("request", lambda req: note_external(req.url))
            page.on("crash", lambda _p: errors.append("page crashed"))
            context.route("**/*", on_route)

            page.goto(url, wait_until="load")
            page.evaluate(_SETTLE_JS)
            m = page.evaluate(_MEASURE_JS)
            page.screenshot(path=str(shot), full_page=True)
            if viewport_screenshot_path is not None:
                page.screenshot(path=str(viewport_screenshot_path), full_page=False)
        finally:
            context.close()

        figures = [Box(str(i), float(w), float(h)) for i, w, h in m["figures"]]
        page_w, page_h = int(m["pageW"]), int(m["pageH"])
        tab = m["table"]
        visible = in_first = False
        rows = 0
        if tab is not None:
            rows = int(tab["rows"])
            on_page = (
                tab["x"] + tab["w"] > 0
                and tab["y"] + tab["h"] > 0
                and tab["x"] < page_w
                and tab["y"] < page_h
            )
            visible = bool(tab["shown"]) and tab["w"] > 0 and tab["h"] > 0 and on_page
            in_first = visible and tab["y"] < height
        return PageReport(
            url=url,
            title=str(m["title"]),
            console_errors=errors,
            figures=figures,
            figure_ids=[str(i) for i in m["ids"]],
            figures_without_graphic=[str(b) for b in m["bare"]],
            verdict_table_visible=visible,
            verdict_table_in_first_viewport=in_first,
            verdict_rows=rows,
            external_requests=external,
            screenshot_path=shot,
            viewport=(int(width), int(height)),
            page_size=(page_w, page_h),
            elapsed=time.perf_counter() - t0,
            headline_in_first_viewport=bool(m["headline"] is not None and m["headline"]["y"] < height),
            svg_text_overlaps=[str(x) for x in m["overlaps"]],
            legends_on_data=[str(x) for x in m["onData"]],
        )


def launch_browser(executable: str | os.PathLike[str] | None = None) -> HeadlessChromium:
    """Launch headless Chromium (see :class:`HeadlessChromium`).

    Raises
    ------
    ChromiumNotFound
        If Chromium or the driver is missing (a failure, not a skip).
    """
    return HeadlessChromium(executable)


def inspect_page(
    html_path: str | os.PathLike[str],
    screenshot_path: str | os.PathLike[str],
    width: int = 1280,
    *,
    browser: HeadlessChromium | None = None,
) -> PageReport:
    """Open an HTML file in headless Chromium and report what a reader sees.

    Parameters
    ----------
    html_path : path-like
        The HTML file (opened as a ``file:`` URL).
    screenshot_path : path-like
        Where the full-page PNG screenshot is written (parents created).
    width : int
        Viewport width in CSS pixels; the height is :data:`VIEWPORT_HEIGHT`.
    browser : HeadlessChromium, optional
        A running browser to reuse (e.g. a module-scoped fixture); if omitted,
        one is launched for this call and closed afterwards.

    Returns
    -------
    PageReport
    """
    if browser is not None:
        return browser.inspect(html_path, screenshot_path, width)
    with launch_browser() as b:
        return b.inspect(html_path, screenshot_path, width)
