"""``phri study run`` on a tiny simulated study: report, bad trials, --strict, --force."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app

runner = CliRunner()


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    from phri_analysis.io import write_recording
    from phri_analysis.simulate import simulate_identification

    root = tmp_path_factory.mktemp("cli_study")
    rng = np.random.default_rng(3)
    lines = ["subject,condition,trial,path"]
    for s in ("A<b>", "B"):
        for c, n in (("reference", 3), ("proposed", 2), ("naive", 2)):
            for k in range(n):
                sim = simulate_identification(rng=rng, duration_s=1.5)
                rel = f"{s[0]}/{c}_{k}.mcap"
                write_recording(sim.recording, root / rel, fmt="mcap")
                lines.append(f"{s},{c},{k},{rel}")
    lines.append("B,naive,9,broken.mcap")
    (root / "broken.mcap").write_bytes(b"\x89MCAP0\r\nnot really")
    (root / "study.csv").write_text("\n".join(lines) + "\n")
    return root


def test_report_with_a_bad_trial_exits_1(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    res = runner.invoke(
        app, ["study", "run", str(study), "--out", str(out), "--length", "40", "--method", "none"]
    )
    assert res.exit_code == 1, res.output
    assert "bad trial B/naive/9" in res.output
    assert f"report: {out / 'index.html'}" in res.output
    html = (out / "index.html").read_text()
    assert "broken.mcap" in html
    assert "A&lt;b&gt;" in html
    assert "A<b>" not in html
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["failed_trials"][0]["trial"] == "9"
    assert metrics["trials"] == {"reference": 6, "proposed": 4, "naive": 4}
    # an existing report is not replaced without --force
    res = runner.invoke(app, ["study", "run", str(study), "--out", str(out)])
    assert res.exit_code == 2
    assert "--force" in res.output


def test_strict_fails_before_writing(study: Path, tmp_path: Path) -> None:
    out = tmp_path / "strict"
    res = runner.invoke(
        app, ["study", "run", str(study), "--out", str(out), "--strict", "--method", "none"]
    )
    assert res.exit_code == 2
    assert "error:" in res.output
    assert "B/naive/9 (broken.mcap)" in res.output
    assert not out.exists()


def test_bad_options_exit_2(study: Path, tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["study", "run", str(study), "--out", str(tmp_path / "x"), "--frame", "body"]
    )
    assert res.exit_code == 2
    assert "frame must be 'world' or 'sensor'" in res.output
    res = runner.invoke(app, ["study", "run", str(tmp_path / "nowhere")])
    assert res.exit_code == 2
    assert "study manifest not found" in res.output


@pytest.fixture(scope="module")
def lab_study(tmp_path_factory) -> Path:
    """Four renamed conditions, unequal trial counts, subject C never did 'fixed'."""
    from phri_analysis.io import write_recording
    from phri_analysis.simulate import simulate_identification

    root = tmp_path_factory.mktemp("lab_study")
    rng = np.random.default_rng(8)
    lines = ["subject,condition,trial,path"]
    for s in ("A", "B", "C"):
        paths = []
        for k in range(5):
            sim = simulate_identification(rng=rng, duration_s=1.5)
            rel = f"{s}/t{k}.mcap"
            write_recording(sim.recording, root / rel, fmt="mcap")
            paths.append(rel)
        plan = {"none": paths[:3], "adaptive": paths[3:], "fixed": paths[2:], "slow": paths[4:]}
        for c, rels in plan.items():
            if (s, c) == ("C", "fixed"):
                continue
            lines += [f"{s},{c},{k},{rel}" for k, rel in enumerate(rels)]
    (root / "study.csv").write_text("\n".join(lines) + "\n")
    (root / "study.toml").write_text(
        '[design]\nconditions = ["adaptive", "fixed", "none", "slow"]\nreference = "none"\n'
    )
    return root


def test_lab_design_is_analysed_and_the_missing_condition_reported(
    lab_study: Path, tmp_path: Path
) -> None:
    out = tmp_path / "rep"
    res = runner.invoke(
        app,
        ["study", "run", str(lab_study), "--out", str(out), "-L", "40", "--method", "none"],
    )
    assert res.exit_code == 0, res.output
    assert "warning:" in res.output
    assert "subject 'C' has no 'fixed' trials" in res.output
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["trials"] == {"none": 9, "adaptive": 6, "fixed": 6, "slow": 3}
    assert list(metrics["interaction_error"]) == ["adaptive", "fixed", "slow"]
    contrasts = {t["contrast"] for t in metrics["tests"]}
    assert contrasts == {
        "adaptive vs none",
        "fixed vs none",
        "slow vs none",
        "adaptive vs fixed",
        "adaptive vs slow",
        "fixed vs slow",
    }
    paired = {
        t["contrast"]: t["n_subjects"] for t in metrics["tests"] if t["method"] == "paired_t"
    }
    assert paired["fixed vs none"] == 2
    assert paired["adaptive vs none"] == 3
    assert any("subject 'C' has no 'fixed' trials" in p for p in metrics["problems"])
    # the sensitivity is statsmodels' power function for the subjects each contrast has
    from statsmodels.stats.power import tt_solve_power

    for x in metrics["sensitivity"]:
        if x["test"] == "paired_t":
            want = tt_solve_power(nobs=x["n_subjects"], alpha=0.05, power=0.8)
            assert x["min_dz"] == pytest.approx(want)
    assert "subject &#39;C&#39; has no &#39;fixed&#39; trials" in (out / "index.html").read_text()


def test_lab_design_typo_is_an_error(lab_study: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    text = (lab_study / "study.csv").read_text().replace("A,adaptive,1,", "A,adaptve,1,")
    (bad / "study.csv").write_text(text.replace(",A/", f",{lab_study}/A/"))
    (bad / "study.toml").write_text((lab_study / "study.toml").read_text())
    res = runner.invoke(app, ["study", "run", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    line = next(x for x in res.output.splitlines() if x.startswith("error:"))
    assert "condition 'adaptve' at line(s) 6 (did you mean 'adaptive'?)" in line
    assert "known conditions: none, adaptive, fixed, slow" in line
    assert not (tmp_path / "o").exists()
