"""phri info / phri import through typer's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.io import write_recording
from phri_analysis.recording import read_parquet
from tests.io.test_writers import make_recording

runner = CliRunner()


@pytest.fixture
def trial(tmp_path: Path, rng: np.random.Generator) -> Path:
    return write_recording(make_recording(rng, 200), tmp_path / "trial.mcap", fmt="mcap")


def _errors(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.startswith("error:")]


def test_info_text_and_json(trial: Path) -> None:
    res = runner.invoke(app, ["info", str(trial)])
    assert res.exit_code == 0, res.output
    assert "/ft/robot" in res.output
    assert "geometry_msgs/msg/WrenchStamped" in res.output
    assert "stamps header" in res.output
    assert "subject: S03" in res.output
    res = runner.invoke(app, ["info", str(trial), "--json"])
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    streams = {s["name"]: s for s in data["streams"]}
    assert streams["ft_robot"]["count"] == 200
    assert streams["mocap/human"]["stamp_source"] == "header"
    assert data["format"] == "mcap"
    assert data["duration_s"] > 0


def test_import_writes_parquet_and_refuses_to_overwrite(trial: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.parquet"
    res = runner.invoke(app, ["import", str(trial), str(out)])
    assert res.exit_code == 0, res.output
    rec = read_parquet(out)
    assert len(rec["ft_robot"]) == 200
    before = out.read_bytes()
    res = runner.invoke(app, ["import", str(trial), str(out)])
    assert res.exit_code == 2
    assert len(_errors(res.output)) == 1
    assert "--force" in res.output
    assert out.read_bytes() == before
    res = runner.invoke(app, ["import", str(trial), str(out), "--force"])
    assert res.exit_code == 0


def test_import_with_config_renaming_topics(trial: Path, tmp_path: Path) -> None:
    cfg = tmp_path / "cfg.toml"
    cfg.write_text('[streams]\nft_human = "/ft/other"\n')
    out = tmp_path / "out.parquet"
    res = runner.invoke(app, ["import", str(trial), str(out), "--config", str(cfg)])
    assert res.exit_code == 2
    (line,) = _errors(res.output)
    assert "/ft/other" in line
    assert "topics present" in line
    assert not out.exists()
    assert list(tmp_path.glob(".out.parquet*")) == []


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.mcap", None, "does not exist"),
        ("empty.bag", b"", "empty file"),
        ("x.txt", b"hi", "format not recognised"),
    ],
)
def test_bad_input_is_one_error_line(
    tmp_path: Path, name: str, content: bytes | None, message: str
) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    out = tmp_path / "o.parquet"
    for args in (["info", str(path)], ["import", str(path), str(out)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, res.output
        (line,) = _errors(res.output)
        assert message in line
        assert "Traceback" not in res.output
    assert not out.exists()


def test_truncated_mcap_is_one_error_line(trial: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(trial.read_bytes()[:5000])
    res = runner.invoke(app, ["info", str(cut)])
    assert res.exit_code == 2
    (line,) = _errors(res.output)
    assert "truncated" in line


SUBSETS = {
    "wrench-only": (("ft_robot", "ft_human"), "robot_pose"),
    "pose-only": (("robot_pose",), "ft_robot"),
    "mocap-only": (("mocap/human",), "ft_robot"),
}


@pytest.mark.parametrize("subset", SUBSETS, ids=str)
def test_subsets_import_but_do_not_estimate(
    tmp_path: Path, rng: np.random.Generator, subset: str
) -> None:
    from phri_analysis.recording import Recording

    names, missing = SUBSETS[subset]
    full = make_recording(rng, 120)
    rec = Recording({k: full.streams[k] for k in names}, full.metadata)
    path = write_recording(rec, tmp_path / "t.mcap", fmt="mcap")
    res = runner.invoke(app, ["info", str(path)])
    assert res.exit_code == 0, res.output
    assert not _errors(res.output)
    out = tmp_path / "t.parquet"
    res = runner.invoke(app, ["import", str(path), str(out)])
    assert res.exit_code == 0, res.output
    got = read_parquet(out)
    assert set(got.streams) == set(names)
    for k in names:
        np.testing.assert_array_equal(got[k].values, rec[k].values)
    res = runner.invoke(app, ["estimate", str(path)])
    assert res.exit_code == 2
    (line,) = _errors(res.output)
    assert f"(stream {missing}" in line
    assert "needed by estimate (method wls) on the" in line


def test_import_of_a_file_with_nothing_readable_is_one_error(tmp_path: Path) -> None:
    from tests.conftest import TESTDATA

    out = tmp_path / "o.parquet"
    res = runner.invoke(
        app, ["import", str(TESTDATA / "ros1" / "rosbagjs_no-messages.bag"), str(out)]
    )
    assert res.exit_code == 2
    (line,) = _errors(res.output)
    assert "no stream phri can read" in line
    assert not out.exists()
