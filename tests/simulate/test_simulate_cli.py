"""``phri simulate trial`` / ``phri simulate study`` through typer's runner."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.simulate import read_truth


def test_simulate_trial_and_study(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "id" / "trial.mcap"
    res = runner.invoke(
        app,
        [
            "simulate",
            "trial",
            str(out),
            "--duration",
            "1",
            "--offsets",
            "--clock-offset-ms",
            "2",
            "--seed",
            "4",
        ],
    )
    assert res.exit_code == 0, res.output
    assert out.is_file()
    truth = read_truth(out.parent / "truth.json")
    assert truth.clock_offset_s == pytest.approx(0.002)
    assert truth.seed == 4
    res = runner.invoke(app, ["simulate", "trial", str(out), "--duration", "1"])
    assert res.exit_code == 2
    assert "exists" in res.output
    res = runner.invoke(
        app, ["simulate", "trial", str(tmp_path / "b.mcap"), "--scenario", "sideways"]
    )
    assert res.exit_code == 2
    assert "--scenario" in res.output
    res = runner.invoke(
        app,
        [
            "simulate",
            "study",
            str(tmp_path / "st"),
            "--subjects",
            "1",
            "--trials",
            "1",
            "--duration",
            "0.5",
        ],
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "st" / "study.csv").is_file()
