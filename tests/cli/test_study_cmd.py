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
