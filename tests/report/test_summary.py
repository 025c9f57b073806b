"""The report's summary: the identified object first, the finding from what the design
supports (subject-level tests with few subjects), the sensitivity, the mixed model's place."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import numpy as np

from phri_analysis.report.html import (
    IdentificationRun,
    build_report,
    finding_sentences,
    object_sentence,
)
from phri_analysis.report.provenance import collect_provenance
from tests.study.synthetic import synthetic_analysis


class _Section(HTMLParser):
    """Text inside <div id="summary-lead">."""

    def __init__(self) -> None:
        super().__init__()
        self.depth = 0
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if self.depth:
            self.depth += tag != "br"
        elif tag == "div" and dict(attrs).get("id") == "summary-lead":
            self.depth = 1

    def handle_endtag(self, tag: str) -> None:
        if self.depth:
            self.depth -= 1

    def handle_data(self, data: str) -> None:
        if self.depth:
            self.text.append(data)


def _summary_text(html: str) -> str:
    p = _Section()
    p.feed(html)
    return " ".join(p.text)


def _p_values(text: str) -> list[float]:
    out = []
    for m in re.finditer(r"\bp (?:≤ |= )?(< )?(\d\.\d+(?:e-?\d+)?)", text):
        out.append(1e-4 if m.group(1) else float(m.group(2)))
    return out


def test_three_subjects_lead_with_what_subject_level_tests_attain() -> None:
    a = synthetic_analysis(np.random.default_rng(4), subjects=("S1", "S2", "S3"), trials=6)
    mixed = [t.p for t in a.tests if t.method == "mixedlm" and np.isfinite(t.p)]
    subject_level = [
        t.p_holm for t in a.tests if t.method in ("paired_t", "wilcoxon") and np.isfinite(t.p_holm)
    ]
    floor = min(subject_level)
    assert min(mixed) < floor  # the trap: trial-level p far below what 3 subjects support
    prov = collect_provenance(inputs=[], command=["phri"], seed=1)
    text = _summary_text(build_report(analysis=a, provenance=prov, with_figures=False).html)
    ps = _p_values(text)
    assert ps, text
    assert min(ps) >= floor * (1 - 1e-3)
    assert "Finding (paired t-test on subject means, 3 subject(s))" in text
    assert "cannot go below p = 0.2500 with 3 subjects" in text
    assert "do not lead this summary" in text


def test_finding_names_the_direction_and_sensitivity() -> None:
    a = synthetic_analysis(np.random.default_rng(3))
    lines = finding_sentences(a)
    assert lines[0].startswith("Finding (paired t-test on subject means, 5 subject(s)): ")
    assert "naive is higher on" in lines[0]
    sens = next(x for x in a.sensitivity if x.test == "paired_t")
    assert any(f"d_z ≥ {sens.min_dz:.3g}"[:12] in ln for ln in lines)
    assert any("a follow-up needs" in ln for ln in lines)


def test_object_sentence_states_mass_com_inertia_and_consistency() -> None:
    theta = np.array([2.0, 0.2, 0.0, 0.1, 0.05, 0.0, -0.01, 0.06, 0.0, 0.06])
    est = {"theta": list(theta), "theta_std": [0.004] + [0.001] * 9}
    run = IdentificationRun(
        t_s=np.zeros(2), theta=np.zeros((2, 10)), estimates={"wls": est, "consistent": est}
    )
    text = object_sentence(None, run)
    assert text is not None
    assert text.startswith("Identified object (consistent estimate of the identification run)")
    assert "mass 2 ± 0.004 kg" in text
    assert "CoM (0.1, 0, 0.05) m" in text
    # about the CoM: J_c = J + m [c]x[c]x, J_xx = 0.05 - 2 (0 + 0.05²) = 0.045
    assert "diag (0.045, 0.035, 0.04)" in text
    assert "physically consistent: yes" in text
