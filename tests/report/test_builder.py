"""A lab's own sections through StudyReport (text, table, figure, HTML), escaped."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from phri_analysis.report import StudyReport


def test_sections_are_rendered_escaped_and_saved(analysis, tmp_path: Path) -> None:
    rep = StudyReport(analysis, title="Carry <study>")
    rep.add_text("Protocol", "Two carries per condition.\n\n<script>alert(1)</script>")
    rep.add_table(
        "Questionnaire", [{"subject": "S1", "tlx": 41.5}, {"subject": "S<2>", "tlx": 30}]
    )
    fig = Figure()
    fig.subplots().plot(np.arange(3))
    rep.add_figure("EMG", fig, caption="biceps RMS")
    rep.add_html("Online", "<section><b id='raw-html'>trusted</b></section>")
    sec = rep.add_text("Protocol", "again")  # a second section of the same title
    assert sec.id == "lab-protocol-2"
    index = rep.save(tmp_path / "rep")
    html = index.read_text()
    for sid in ("lab-protocol", "lab-questionnaire", "lab-emg", "lab-online", "lab-protocol-2"):
        assert f'id="{sid}"' in html
        assert f'href="#{sid}"' in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<script>alert(1)</script>" not in html
    assert "S&lt;2&gt;" in html
    assert "41.5" in html
    assert "<b id='raw-html'>trusted</b>" in html
    assert (tmp_path / "rep" / "figures" / "lab-emg.png").is_file()
    assert (tmp_path / "rep" / "figures" / "lab-emg.svg").is_file()
    # after the built-in sections, before the provenance
    assert (
        html.index('id="tests"') < html.index('id="lab-protocol"') < html.index('id="provenance"')
    )


def test_sections_only_report(tmp_path: Path) -> None:
    rep = StudyReport(title="notes")
    rep.add_text("Note", "just text")
    html = rep.build().html
    assert 'id="lab-note"' in html
    with pytest.raises(TypeError, match="add_table"):
        rep.add_table("bad", 3)
