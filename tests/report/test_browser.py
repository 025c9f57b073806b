"""The report renders in a real browser (headless Chromium): figures and tables in the DOM."""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from tests.report.conftest import REPORT_FIGURES

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        CHROMIUM is None,
        reason="headless Chromium not installed (Debian: apt-get install chromium; "
        "make test installs it where it can)",
    ),
]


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
    ]


class _Dom(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.imgs: list[dict[str, str | None]] = []
        self.tables: list[str | None] = []
        self.figures: list[str | None] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a)
        elif tag == "table":
            self.tables.append(a.get("id"))
        elif tag == "figure":
            self.figures.append(a.get("id"))


def test_dom_has_figures_and_tables(report_dir: Path, tmp_path: Path) -> None:
    url = (report_dir / "index.html").resolve().as_uri()
    res = subprocess.run(
        [*_flags(tmp_path), "--dump-dom", url], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr[-2000:]
    dom = _Dom()
    dom.feed(res.stdout)
    assert set(dom.figures) >= REPORT_FIGURES
    assert all((i.get("src") or "").startswith("data:image/png;base64,") for i in dom.imgs)
    assert len(dom.imgs) >= 6
    assert {
        "summary-table",
        "design-table",
        "tests-table",
        "identification-table",
        "estimates-table",
        "provenance-table",
    } <= set(dom.tables)


def test_screenshot(report_dir: Path, tmp_path: Path) -> None:
    shot = tmp_path / "report.png"
    url = (report_dir / "index.html").resolve().as_uri()
    res = subprocess.run(
        [*_flags(tmp_path), f"--screenshot={shot}", "--window-size=1280,2000", url],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    # a rendered page, not a blank one: many distinct colours in the screenshot
    from PIL import Image

    img = Image.open(shot).convert("RGB")
    assert img.size == (1280, 2000)
    colours = img.resize((320, 500)).getcolors(maxcolors=320 * 500)  # never None
    assert colours is not None
    assert len(colours) > 50
