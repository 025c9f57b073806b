"""Atomic outputs: a writer killed with SIGKILL leaves nothing a rerun does not clean;
modes follow the umask."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from phri_analysis.errors import OutputExistsError
from phri_analysis.fsutil import atomic_dir, atomic_path, clean_leftovers, write_bytes_atomic

_WRITER = """
import sys, time
from pathlib import Path
from phri_analysis.fsutil import atomic_dir, atomic_path
out, kind = Path(sys.argv[1]), sys.argv[2]
ctx = atomic_dir(out, force=True) if kind == "dir" else atomic_path(out, force=True)
with ctx as tmp:
    if kind == "dir":
        (tmp / "index.html").write_text("half")
    else:
        tmp.write_bytes(b"half" * 1000)
    print("ready", flush=True)
    time.sleep(600)
"""


def _killed_mid_write(out: Path, kind: str) -> None:
    """Run a writer of ``out`` in another process and SIGKILL it inside the write."""
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(_WRITER), str(out), kind],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


def _beside(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir())


def test_a_killed_file_write_leaves_a_temporary_the_rerun_removes(tmp_path: Path) -> None:
    out = tmp_path / "OUT.parquet"
    _killed_mid_write(out, "file")
    left = _beside(out)
    assert len(left) == 1
    assert left[0].startswith(".OUT.parquet.")
    assert left[0].endswith(".tmp")
    write_bytes_atomic(out, b"complete")
    assert _beside(out) == ["OUT.parquet"]
    assert out.read_bytes() == b"complete"


def test_a_killed_dir_write_over_an_old_output_keeps_the_old_one(tmp_path: Path) -> None:
    out = tmp_path / "report"
    with atomic_dir(out) as tmp:
        (tmp / "index.html").write_text("old")
    _killed_mid_write(out, "dir")
    assert (out / "index.html").read_text() == "old"
    with atomic_dir(out, force=True) as tmp:
        (tmp / "index.html").write_text("new")
    assert _beside(out) == ["report"]
    assert (out / "index.html").read_text() == "new"


def test_killed_between_the_renames_the_old_output_is_put_back(tmp_path: Path) -> None:
    out = tmp_path / "report"
    old = tmp_path / ".report.old"
    old.mkdir()
    (old / "index.html").write_text("old")  # the state after os.replace(out, old)
    with pytest.raises(OutputExistsError), atomic_dir(out):
        pass
    assert (out / "index.html").read_text() == "old"
    assert not old.exists()


def test_a_live_writers_temporary_is_left_alone(tmp_path: Path) -> None:
    out = tmp_path / "OUT.parquet"
    mine = tmp_path / f".OUT.parquet.{os.getpid()}.abc.tmp"
    mine.write_bytes(b"in progress")
    dead = tmp_path / ".OUT.parquet.999999999.abc.tmp"  # beyond pid_max: no such process
    dead.write_bytes(b"left")
    other = tmp_path / ".OTHER.parquet.999999999.abc.tmp"
    other.write_bytes(b"not ours")
    assert clean_leftovers(out) == [dead]
    assert mine.exists()
    assert other.exists()


@pytest.fixture
def umask_027() -> Iterator[None]:
    old = os.umask(0o027)
    try:
        yield
    finally:
        os.umask(old)


@pytest.mark.usefixtures("umask_027")
def test_modes_follow_the_umask(tmp_path: Path) -> None:
    f = tmp_path / "a.parquet"
    with atomic_path(f) as tmp:
        tmp.write_bytes(b"x")
    d = tmp_path / "report"
    with atomic_dir(d) as tmp:
        (tmp / "index.html").write_text("x")
    assert stat.S_IMODE(f.stat().st_mode) == 0o640
    assert stat.S_IMODE(d.stat().st_mode) == 0o750
