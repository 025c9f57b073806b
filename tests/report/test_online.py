"""The online-estimators section of the study report (report/online.py)."""

from __future__ import annotations

import numpy as np

from phri_analysis.estimation.online import compare_online, online_problem
from phri_analysis.report import StudyReport
from phri_analysis.report.online import online_section, truth_beside
from tests.estimation.synth import body_theta, kinematics


def _comparison(source: str):
    from phri_analysis.dynamics import regressor

    rng = np.random.default_rng(2)
    kin = kinematics(rng, 2500, case="full")
    theta = body_theta(rng)
    Phi = regressor(kin["a"], kin["g"], kin["omega"], kin["omega_dot"])
    y = np.einsum("nij,j->ni", Phi, theta) + rng.normal(scale=0.05, size=(2500, 6))
    pr = online_problem(Phi, y, kin["t_s"])
    return compare_online(pr, theta, methods=("window", "consistent"), source=source)


def test_section_in_a_study_report() -> None:
    cmp = _comparison("<script>alert(1)</script>.mcap")
    sec = online_section(cmp)
    assert sec.figure is not None
    assert "<script>" not in sec.html  # the recording name is escaped
    rep = StudyReport(title="online")
    rep.add_html("Online estimators", sec.html, figures=[sec.figure])
    text = rep.build(with_figures=False).html
    assert "online-table" in text
    assert text.count("<tr><td class='l'>") >= 2
    assert "data:image/png;base64," in sec.html


def test_truth_beside(tmp_path) -> None:
    rec = tmp_path / "trial.mcap"
    rec.write_bytes(b"")
    assert truth_beside(rec) is None
    (tmp_path / "truth.json").write_text("{}")
    assert truth_beside(rec) == tmp_path / "truth.json"
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "truth.json").write_text("{}")
    assert truth_beside(folder) == folder / "truth.json"
