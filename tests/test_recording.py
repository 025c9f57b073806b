from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.errors import MissingStreamError, OutputExistsError, RecordingError
from phri_analysis.recording import (
    POSE_COLUMNS,
    WRENCH_COLUMNS,
    Recording,
    Stream,
    read_parquet,
    write_parquet,
)


def _recording(rng: np.random.Generator) -> Recording:
    stamps = 1_700_000_000_000_000_000 + np.arange(500, dtype=np.int64) * 1_000_000
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Recording(
        {
            "ft_robot": Stream(stamps, rng.normal(size=(500, 6)), "wrench", WRENCH_COLUMNS, "s_r"),
            "mocap/human": Stream(
                stamps[::10] + 3,
                np.hstack([rng.normal(size=(50, 3)), q]),
                "pose",
                POSE_COLUMNS,
                "w",
                clock="qtm",
            ),
            "empty": Stream(np.zeros(0, np.int64), np.zeros((0, 6)), "wrench", WRENCH_COLUMNS),
        },
        {"trial": 3, "subject": "S1", "warnings": ["x"]},
    )


def test_parquet_round_trip_is_exact(tmp_path: Path, rng: np.random.Generator) -> None:
    rec = _recording(rng)
    out = write_parquet(rec, tmp_path / "r.parquet")
    back = read_parquet(out)
    assert back.equals(rec)
    assert back["mocap/human"].clock == "qtm"
    assert back.metadata["subject"] == "S1"
    assert back.warnings == ("x",)


def test_parquet_never_overwrites_without_force(tmp_path: Path, rng: np.random.Generator) -> None:
    rec = _recording(rng)
    path = write_parquet(rec, tmp_path / "r.parquet")
    with pytest.raises(OutputExistsError, match="--force"):
        write_parquet(rec, path)
    write_parquet(rec, path, force=True)
    assert list(tmp_path.iterdir()) == [path]


def test_missing_stream_names_the_present_ones(rng: np.random.Generator) -> None:
    with pytest.raises(MissingStreamError, match="ft_robot"):
        _ = _recording(rng)["ft_human"]


def test_stream_rejects_mismatched_shapes() -> None:
    with pytest.raises(RecordingError, match="do not match"):
        Stream(np.arange(3), np.zeros((4, 6)), "wrench", WRENCH_COLUMNS)
    with pytest.raises(RecordingError, match="value columns"):
        Stream(np.arange(3), np.zeros((3, 5)), "wrench", WRENCH_COLUMNS)


def test_read_parquet_errors(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="not found"):
        read_parquet(tmp_path / "none.parquet")
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"not parquet")
    with pytest.raises(RecordingError, match="not a readable Parquet"):
        read_parquet(junk)
