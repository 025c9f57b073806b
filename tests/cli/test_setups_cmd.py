"""``phri simulate trial`` + ``phri estimate`` on every setup, and the missing-role error."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from cli.main import app
from phri_analysis.simulate import read_truth

REPO = Path(__file__).resolve().parents[2]
WRIST = REPO / "data" / "configs" / "wrist_setup.toml"
runner = CliRunner()


def _run(*args: object) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_wrist_setup_simulated_and_estimated(tmp_path: Path) -> None:
    bag = tmp_path / "wrist.bag"
    res = _run("simulate", "trial", bag, "--format", "bag", "--duration", "4", "--config", WRIST)
    assert res.exit_code == 0, res.output
    out = tmp_path / "est.json"
    res = _run("estimate", bag, "--config", WRIST, "--json", out)
    assert res.exit_code == 0, res.output
    est = json.loads(out.read_text())
    truth = read_truth(tmp_path / "truth.json")
    assert abs(est["mass_kg"] - truth.theta[0]) / truth.theta[0] < 2e-3
    assert max(abs(c - t) for c, t in zip(est["com_m"], truth.body.com_m, strict=True)) < 1e-3


def test_estimate_names_the_missing_role_setup_and_method(tmp_path: Path) -> None:
    bag = tmp_path / "wrist.mcap"
    assert _run("simulate", "trial", bag, "--duration", "1", "--config", WRIST).exit_code == 0
    out = tmp_path / "est.json"
    res = _run("estimate", bag, "--method", "ols", "--json", out)  # the paper's config
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    for word in (
        "method ols",
        "paper's two-sensor setup (ft_robot + ft_human)",
        "F/T sensor ft_human (topic /ft/human",
        "/wrist/ft",  # what is there instead
    ):
        assert word in lines[0]
    assert not out.exists()
