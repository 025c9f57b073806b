"""``phri estimate`` and ``phri excitation`` on small simulated recordings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.io import write_recording
from phri_analysis.simulate import simulate_identification
from tests.estimation.contract import ESTIMATE_JSON_KEYS

runner = CliRunner()


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("est")
    moving = simulate_identification(rng=np.random.default_rng(7), duration_s=3.0)
    still = simulate_identification(
        rng=np.random.default_rng(8), duration_s=2.0, amplitude=(0.0, 0.0, 0.0)
    )
    return {
        "moving": write_recording(moving.recording, root / "moving.mcap", fmt="mcap"),
        "still": write_recording(still.recording, root / "still.mcap", fmt="mcap"),
        "truth_mass": float(moving.truth.theta[0]),
    }


def _run(*args: str) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_estimate_prints_the_table(recordings: dict[str, Any]) -> None:
    res = _run("estimate", recordings["moving"])
    assert res.exit_code == 0, res.output
    for word in ("mass", "c_x", "c_z", "J_xx", "inertia about the CoM", "excitation:", "±"):
        assert word in res.output
    assert "all parameters identifiable" in res.output


def test_estimate_json_to_stdout(recordings: dict[str, Any]) -> None:
    res = _run("estimate", recordings["moving"], "--method", "consistent", "--json", "-")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for key in ESTIMATE_JSON_KEYS:
        assert key in d
    assert d["method"] == "consistent"
    assert d["physically_consistent"] is True
    assert d["offsets"] is None
    truth_mass = recordings["truth_mass"]
    assert abs(d["mass_kg"] - truth_mass) / truth_mass < 0.01
    assert set(d["excitation"]) >= {"min_eigenvalue", "condition_number", "unidentifiable"}


def test_estimate_files_plot_and_force(recordings: dict[str, Any], tmp_path: Path) -> None:
    out, fig = tmp_path / "est.json", tmp_path / "rls.png"
    res = _run("estimate", recordings["moving"], "--offsets", "--json", out, "--plot", fig)
    assert res.exit_code == 0, res.output
    assert len(json.loads(out.read_text())["offsets"]) == 6
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = _run("estimate", recordings["moving"], "--json", out)
    assert again.exit_code == 2
    assert "exists" in again.output
    forced = _run("estimate", recordings["moving"], "--method", "rls", "--json", out, "--force")
    assert forced.exit_code == 0, forced.output
    assert json.loads(out.read_text())["method"] == "rls"


def test_static_hold_names_what_it_cannot_identify(recordings: dict[str, Any]) -> None:
    res = _run("estimate", recordings["still"])
    assert res.exit_code == 0, res.output
    assert "not identifiable" in res.output
    assert "c_z" in res.output
    bad = _run("estimate", recordings["still"], "--require", "inertia")
    assert bad.exit_code == 2
    assert "error:" in bad.output
    assert "cannot identify" in bad.output


def test_bad_method_and_missing_file(recordings: dict[str, Any], tmp_path: Path) -> None:
    res = _run("estimate", recordings["moving"], "--method", "magic")
    assert res.exit_code == 2
    assert "--method" in res.output
    missing = _run("estimate", tmp_path / "nope.mcap")
    assert missing.exit_code == 2


def test_excitation_command(recordings: dict[str, Any]) -> None:
    res = _run("excitation", recordings["moving"], "--window", "1.0")
    assert res.exit_code == 0, res.output
    assert "all ten identifiable" in res.output
    js = _run("excitation", recordings["still"], "--json", "-")
    assert js.exit_code == 0, js.output
    d = json.loads(js.stdout)
    assert "c_z" in d["summary"]["unidentifiable"]
    assert d["time_to_full_s"] is None
