from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from phri_analysis.recording import WRENCH_COLUMNS, Recording, Stream, write_parquet


def test_a_closed_pipe_is_not_an_internal_error(tmp_path: Path) -> None:
    import numpy as np

    # enough topics and lines that `phri info` outlives the reader's buffer
    streams = {
        f"s{i}": Stream(np.arange(3, dtype=np.int64), np.zeros((3, 6)), "wrench", WRENCH_COLUMNS)
        for i in range(3000)
    }
    path = write_parquet(Recording(streams), tmp_path / "many.parquet")
    proc = subprocess.Popen(
        [sys.executable, "-c", "from cli.main import app; app()", "info", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert proc.stdout is not None
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away, as `| head -1` does
    _, err = proc.communicate(timeout=120)
    assert b"internal error" not in err, err.decode()
    assert b"Traceback" not in err, err.decode()
    assert proc.returncode in (0, 1)


@pytest.mark.parametrize(("args", "expected"), [(["--version"], "phri 0"), (["--help"], "info")])
def test_entry_point_runs(args: list[str], expected: str) -> None:
    out = subprocess.run(
        [sys.executable, "-c", "from cli.main import app; app()", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert out.returncode == 0, out.stderr
    assert expected in out.stdout
