"""The report and a per-trial page in a real browser (headless Chromium): no console
error, the interactive plots built, screenshots kept as test artefacts."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from tests.report.conftest import REPORT_FIGURES

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: Where the screenshots are kept (CI can collect them): $PHRI_TEST_ARTIFACTS or reports/.
ARTIFACTS = (
    Path(
        os.environ.get("PHRI_TEST_ARTIFACTS")
        or Path(__file__).resolve().parents[2] / "reports" / "test-artifacts"
    )
    / "browser"
)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium not installed (Debian: apt-get install chromium; "
        "make test installs it where it can)",
    ),
]

#: A console line that is a problem: uncaught exceptions, console.error/warn texts,
#: failed loads (a CDN the page must not need), BokehJS complaints.
_BAD = re.compile(r"uncaught|error|warn|failed|could not|refused|net::", re.IGNORECASE)


def _flags(tmp: Path) -> list[str]:
    return [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp / 'profile'}",
        "--virtual-time-budget=8000",
        "--enable-logging=stderr",
        "--v=0",
    ]


def _load(url: str, tmp: Path, *extra: str) -> tuple[str, list[str]]:
    """(DOM after the scripts ran, console lines) of ``url``."""
    res = subprocess.run([*_flags(tmp), *extra, url], capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr[-2000:]
    console = [ln for ln in res.stderr.splitlines() if ":CONSOLE" in ln]
    return res.stdout, console


def _errors(console: list[str]) -> list[str]:
    return [ln for ln in console if _BAD.search(ln.split("] ", 1)[-1])]


class _Dom(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.imgs: list[dict[str, str | None]] = []
        self.tables: list[str | None] = []
        self.figures: list[str | None] = []
        self.links: list[str] = []
        self.body: dict[str, str | None] = {}

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a)
        elif tag == "table":
            self.tables.append(a.get("id"))
        elif tag == "figure":
            self.figures.append(a.get("id"))
        elif tag == "a" and a.get("class") == "trial-link":
            self.links.append(a.get("href") or "")
        elif tag == "body":
            self.body = a


def _dom(text: str) -> _Dom:
    d = _Dom()
    d.feed(text)
    return d


def test_report_loads_without_console_errors(report_dir: Path, tmp_path: Path) -> None:
    url = (report_dir / "index.html").resolve().as_uri()
    html, console = _load(url, tmp_path, "--dump-dom")
    assert _errors(console) == []
    dom = _dom(html)
    assert set(dom.figures) >= REPORT_FIGURES
    assert all((i.get("src") or "").startswith("data:image/png;base64,") for i in dom.imgs)
    assert len(dom.imgs) >= 6
    assert {
        "summary-table",
        "design-table",
        "tests-table",
        "sensitivity-table",
        "identification-table",
        "estimates-table",
        "provenance-table",
    } <= set(dom.tables)
    assert dom.links  # the trial table links the per-trial page
    assert all(h.startswith("trials.html#") for h in dom.links)


def test_trial_page_is_interactive_and_offline(report_dir: Path, tmp_path: Path) -> None:
    page = report_dir / "trials.html"
    text = page.read_text()
    # BokehJS inline: no script or stylesheet is fetched from anywhere
    assert re.search(r"<script[^>]*\bsrc=", text) is None
    assert re.search(r"<link[^>]*\bhref=[\"']?https?:", text) is None
    assert "bokeh" in text.lower()
    key = "S3/naive/n1"
    url = page.resolve().as_uri() + "#" + key
    html, console = _load(url, tmp_path, "--dump-dom")
    assert _errors(console) == []
    body = _dom(html).body
    assert body.get("data-phri-trial") == key  # the URL's trial is the one shown
    assert body.get("data-phri-plots") == "5"  # BokehJS built every plot view
    # the trial's signals decoded in the page: 200 points over 0–10 s (conftest's traces)
    assert body.get("data-phri-points") == "200"
    assert body.get("data-phri-t-end") == "10.00"


def test_console_errors_are_caught(tmp_path: Path) -> None:
    """The check above can fail: a page that logs an error and throws is caught."""
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>console.error('boom'); null.x;</script></body></html>")
    _, console = _load(bad.as_uri(), tmp_path, "--dump-dom")
    assert len(_errors(console)) == 2


@pytest.mark.parametrize(
    ("page", "size"),
    [("index.html", "1280,2400"), ("trials.html#S1/proposed/p0", "1280,1600")],
)
def test_screenshots_are_kept(report_dir: Path, tmp_path: Path, page: str, size: str) -> None:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / (page.split("#")[0].replace(".html", "") + ".png")
    url = (report_dir / page.split("#")[0]).resolve().as_uri() + (
        "#" + page.split("#")[1] if "#" in page else ""
    )
    _load(url, tmp_path, f"--screenshot={shot}", f"--window-size={size}")
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    img = Image.open(shot).convert("RGB")
    assert img.size == tuple(int(v) for v in size.split(","))
    # a rendered page, not a blank one: many distinct colours in the screenshot
    colours = img.resize((320, 400)).getcolors(maxcolors=1 << 16)
    assert colours is None or len(colours) > 50
