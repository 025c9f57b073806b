"""Mocap files on their own: a bare QTM TSV, a folder of exports, [streams] mocap_file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.config import TrialConfig
from phri_analysis.errors import FormatError, MissingStreamError, RecordingError
from phri_analysis.io import detect_format, read_recording, write_recording
from phri_analysis.io.c3d import write_c3d
from phri_analysis.io.qualisys import write_qtm_3d, write_qtm_6d
from phri_analysis.recording import MARKER_COLUMNS, POSE_COLUMNS, Recording, Stream, read_parquet
from tests.io.test_writers import make_recording

runner = CliRunner()


def _body(n: int = 100, t0: int = 0, seed: int = 1) -> Stream:
    rng = np.random.default_rng(seed)
    q = Rotation.random(n, random_state=seed).as_quat()
    q[q[:, 3] < 0] *= -1
    t = t0 + np.arange(n, dtype=np.int64) * 10_000_000
    return Stream(t, np.c_[rng.uniform(-1, 1, (n, 3)), q], "pose", POSE_COLUMNS, clock="mocap")


def test_a_bare_qtm_6d_export_is_a_mocap_recording(tmp_path: Path) -> None:
    body = _body()
    path = write_qtm_6d(tmp_path / "session_6D.tsv", {"human": body}, rate_hz=100.0)
    assert detect_format(path) == "qtm"
    rec = read_recording(path, require=())
    np.testing.assert_array_equal(rec["mocap/human"].stamp_ns, body.stamp_ns)
    np.testing.assert_allclose(rec["mocap/human"].values[:, :3], body.values[:, :3], atol=1e-9)
    # renamed without its suffix it is still recognised by its content
    bare = tmp_path / "export"
    bare.write_bytes(path.read_bytes())
    assert detect_format(bare) == "qtm"
    notqtm = tmp_path / "x.tsv"
    notqtm.write_text("a\tb\n1\t2\n")
    with pytest.raises(FormatError, match="the name says qtm"):
        detect_format(notqtm)


def test_a_folder_holding_only_exports_is_a_mocap_recording(tmp_path: Path) -> None:
    folder = tmp_path / "qtm"
    folder.mkdir()
    write_qtm_6d(folder / "s_6D.tsv", {"human": _body()}, rate_hz=100.0)
    mk = Stream(np.arange(50) * 10_000_000, np.ones((50, 3)), "markers", MARKER_COLUMNS)
    write_qtm_3d(folder / "s_3D.tsv", {"m1": mk}, rate_hz=100.0)
    write_c3d(folder / "box.c3d", bodies={"box": _body(seed=2)}, rate_hz=100.0)
    (folder / "notes.txt").write_text("trial 3")
    assert detect_format(folder) == "csv"
    rec = read_recording(folder, require=())
    assert set(rec.streams) == {"mocap/human", "markers/m1", "mocap/box"}
    # two exports of one body are ambiguous: an error, not a silent pick
    write_c3d(folder / "human.c3d", bodies={"human": _body()}, rate_hz=100.0)
    with pytest.raises(RecordingError, match="mocap/human is also in another file"):
        read_recording(folder, require=())
    empty = tmp_path / "none"
    empty.mkdir()
    (empty / "x.tsv").write_text("not qtm")
    with pytest.raises(FormatError, match=r"no QTM \.tsv or \.c3d export"):
        detect_format(empty)


@pytest.mark.parametrize("suffix", [".tsv", ".c3d"])
def test_mocap_file_beside_a_bag_is_the_trial_mocap(
    tmp_path: Path, rng: np.random.Generator, suffix: str
) -> None:
    full = make_recording(rng, 300)
    rec = Recording({k: v for k, v in full.streams.items() if not k.startswith("mocap/")})
    path = write_recording(rec, tmp_path / "t07.mcap", fmt="mcap")
    body = _body(30)
    if suffix == ".tsv":
        write_qtm_6d(tmp_path / "t07_6D.tsv", {"human": body}, rate_hz=100.0)
    else:
        write_c3d(tmp_path / "t07_6D.c3d", bodies={"human": body}, rate_hz=100.0)
    cfg = TrialConfig.from_mapping({"streams": {"mocap_file": "{stem}_6D" + suffix}})
    got = read_recording(path, cfg)
    np.testing.assert_array_equal(got["mocap/human"].stamp_ns, body.stamp_ns)
    np.testing.assert_allclose(got["mocap/human"].values[:, :3], body.values[:, :3], atol=1e-6)
    assert got["mocap/human"].clock == "mocap"
    assert got["ft_robot"].clock == "ros"
    missing = TrialConfig.from_mapping({"streams": {"mocap_file": "other.c3d"}})
    with pytest.raises(MissingStreamError, match=r"other\.c3d.*t07\.mcap"):
        read_recording(path, missing)
    both = write_recording(full, tmp_path / "full.mcap", fmt="mcap")
    twice = TrialConfig.from_mapping({"streams": {"mocap_file": "t07_6D" + suffix}})
    with pytest.raises(RecordingError, match="both in the recording and in"):
        read_recording(both, twice)


@pytest.mark.parametrize("fmt", ["tsv", "c3d"])
def test_mocap_only_files_info_import_but_do_not_estimate(tmp_path: Path, fmt: str) -> None:
    path = tmp_path / f"m.{fmt}"
    if fmt == "tsv":
        write_qtm_6d(path, {"human": _body()}, rate_hz=100.0)
    else:
        write_c3d(path, bodies={"human": _body()}, rate_hz=100.0)
    res = runner.invoke(app, ["info", str(path)])
    assert res.exit_code == 0, res.output
    assert "mocap/human" in res.output
    out = tmp_path / "m.parquet"
    res = runner.invoke(app, ["import", str(path), str(out)])
    assert res.exit_code == 0, res.output
    assert len(read_parquet(out)["mocap/human"]) == 100
    res = runner.invoke(app, ["estimate", str(path)])
    assert res.exit_code == 2
    (line,) = [x for x in res.output.splitlines() if x.startswith("error:")]
    assert "stream ft_robot, ft_human, robot_pose not found" in line
    assert "needed by estimate (method wls)" in line
