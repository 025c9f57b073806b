"""The HTML report and metrics.json from a synthetic study (no files needed)."""

from __future__ import annotations

import base64
import json
from html.parser import HTMLParser

import numpy as np
import pytest

from phri_analysis.errors import OutputExistsError
from phri_analysis.report.html import build_report, write_report
from phri_analysis.report.provenance import collect_provenance
from phri_analysis.study.pipeline import StudyOptions, summarise
from tests.report.conftest import REPORT_FIGURES
from tests.study.synthetic import L, synthetic_results


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))


def test_report_has_figures_tables_and_provenance(analysis, report) -> None:
    p = _Collect()
    p.feed(report.html)
    imgs = [a for tag, a in p.tags if tag == "img"]
    names = {f.name for f in report.figures}
    assert names >= REPORT_FIGURES
    assert len(imgs) == len(report.figures)
    for a in imgs:
        src = a["src"] or ""
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    ids = {a.get("id") for tag, a in p.tags if tag == "table"}
    assert {
        "summary-table",
        "design-table",
        "tests-table",
        "per-subject-table",
        "identification-table",
        "provenance-table",
        "inputs-table",
    } <= ids
    # sha256 of b"abc"
    assert "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad" in report.html
    assert "http://" not in report.html.replace("http://www.w3.org", "")  # self-contained
    m = report.metrics
    for c in ("proposed", "naive"):
        assert len(m["interaction_error"][c]["mean"]) == 3
        assert len(m["interaction_error"][c]["max"]) == 3
    assert set(m["per_subject"]) == set(analysis.subjects)
    assert m["trials"] == {"reference": 20, "proposed": 20, "naive": 20}
    assert {"contrast", "axis", "method", "estimate", "ci95", "p", "p_holm"} <= set(m["tests"][0])
    assert m["provenance"]["seed"] == 7


def test_user_names_are_escaped(rng: np.random.Generator) -> None:
    from dataclasses import replace

    evil = "<script>alert(1)</script>"

    def rename(s: str) -> str:
        return evil if s == "S1" else s

    results = [
        replace(
            r,
            row=replace(r.row, subject=rename(r.row.subject)),
            force=replace(r.force, subject=rename(r.force.subject)),
        )
        for r in synthetic_results(rng)
    ]
    a = summarise(results, options=StudyOptions(length=L))
    html = build_report(
        analysis=a, provenance=collect_provenance(command="x"), with_figures=False
    ).html
    assert evil not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html


def test_write_report_is_atomic_and_refuses_to_overwrite(analysis, report, tmp_path) -> None:
    out = tmp_path / "rep"
    index = write_report(out, report)
    assert index == out / "index.html"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["subjects"] == list(analysis.subjects)
    assert (out / "figures" / "fig5_interaction_error.svg").read_text().startswith("<svg")
    with pytest.raises(OutputExistsError, match="--force"):
        write_report(out, report)
    (out / "stale.txt").write_text("old")
    write_report(out, report, force=True)
    assert not (out / "stale.txt").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
