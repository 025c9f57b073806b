"""``phri split`` on a ROS 2 bag session: --markers TOPIC alone, then batch estimate unchanged."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app

runner = CliRunner()


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two 4 s trials in a ROS 2 bag (MCAP storage), written by ``phri simulate session``."""
    out = tmp_path_factory.mktemp("split_cli") / "session"
    args = ["simulate", "session", str(out), "--trials", "2", "--trial-s", "4", "--rest-s", "2"]
    res = runner.invoke(app, [*args, "--format", "rosbag2", "--seed", "5"])
    assert res.exit_code == 0, res.output
    return out


def test_markers_topic_alone_splits_and_batch_estimate_reads_it(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "trials"
    res = runner.invoke(app, ["split", str(bag), str(out), "--markers", "/events/trial"])
    assert res.exit_code == 0, res.output
    assert "wrote 2 trials" in res.output
    # the spans of times.csv, to the ms printed
    assert "trial_01.parquet:     3.000 -     7.000 s" in res.output
    assert "trial_02.parquet:     9.000 -    13.000 s" in res.output
    res = runner.invoke(app, ["batch", "estimate", str(out), "--out", str(tmp_path / "be")])
    assert res.exit_code == 0, res.output
    assert "2 ok" in res.output


def test_an_unknown_marker_topic_is_one_error_and_writes_nothing(
    bag: Path, tmp_path: Path
) -> None:
    out = tmp_path / "trials"
    res = runner.invoke(app, ["split", str(bag), str(out), "--markers", "events/trail"])
    assert res.exit_code == 2
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1
    assert "session: marker topic events/trail not found" in errors[0]
    assert "closest topics present: /events/trial (std_msgs/msg/Int8)" in errors[0]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_markers_and_another_method_contradict(bag: Path, tmp_path: Path) -> None:
    res = runner.invoke(
        app, ["split", str(bag), str(tmp_path / "t"), "--at", "rest", "--markers", "x"]
    )
    assert res.exit_code == 2
    assert "--markers goes with --at markers" in res.output
    assert list(tmp_path.iterdir()) == []


def test_simulate_session_refuses_existing_outputs_before_simulating(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from phri_analysis.simulate import session

    (tmp_path / "truth.json").write_text("{}")

    def no_simulation(**_: object) -> None:
        raise AssertionError("simulated before checking the outputs")

    monkeypatch.setattr(session, "simulate_session", no_simulation)
    res = runner.invoke(app, ["simulate", "session", str(tmp_path / "s.mcap")])
    assert res.exit_code == 2
    assert "truth.json" in res.output
    assert "--force" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["truth.json"]
    assert (tmp_path / "truth.json").read_text() == "{}"
