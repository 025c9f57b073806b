"""Every fuzzer crash reproducer, replayed through ``phri info`` and ``phri import``.

``reproducers.tar.xz`` is the fuzz-crashes collection (INDEX.md, one folder per crash
signature with its CRASH.md; solid xz: 32 MB of mutants of a few recordings in 2 MB).
Each input must give exactly one ``error:`` line and exit 2 — never an internal
error, never a traceback — or be read (exit 0) with a warning saying what was wrong.
``import`` must leave no output behind when it fails.
"""

from __future__ import annotations

import lzma
import tarfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app

ARCHIVE = Path(__file__).with_name("reproducers.tar.xz")


def _inputs(root: Path) -> list[tuple[str, Path]]:
    """(case id, path to give phri) per reproducer: CRASH.md's ``input:`` line."""
    out = []
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        if d.name == "probe_config":  # config files: tests/cli/test_info_exit.py
            continue
        text = (d / "CRASH.md").read_text(encoding="utf-8")
        inp = next(
            ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("input:")
        )
        if inp.endswith("(folder)"):
            target = next(p for p in d.iterdir() if p.is_dir())  # the trial folder / bag inside
        else:
            target = d / inp
        out.append((d.name, target))
    return out


@pytest.fixture(scope="module")
def crashes(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("fuzz-crashes")
    with lzma.open(ARCHIVE) as xz, tarfile.open(fileobj=xz) as tar:
        tar.extractall(dest, filter="data")
    return dest / "fuzz-crashes"


def _case_ids() -> Iterator[str]:
    with lzma.open(ARCHIVE) as xz, tarfile.open(fileobj=xz) as tar:
        names = {m.name.split("/")[1] for m in tar.getmembers() if m.name.count("/") >= 1}
    yield from sorted(n for n in names if n not in ("INDEX.md", "probe_config"))


CASES = list(_case_ids())


def test_archive_holds_every_indexed_reproducer(crashes: Path) -> None:
    index = (crashes / "INDEX.md").read_text(encoding="utf-8")
    listed = {ln.split("`")[1] for ln in index.splitlines() if ln.startswith("| ") and "`" in ln}
    assert listed == {*CASES, "probe_config"}
    assert len(CASES) >= 48


def _check(result: object, what: str) -> None:
    code = result.exit_code  # type: ignore[attr-defined]
    err = result.stderr  # type: ignore[attr-defined]
    out = result.stdout  # type: ignore[attr-defined]
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert "Traceback" not in err + out, what
    assert code in (0, 2), f"{what}: exit {code}: {err}"
    if code == 2:
        assert len(errors) == 1, f"{what}: {err}"
        assert "internal error" not in errors[0], f"{what}: {errors[0]}"
    else:
        assert not errors, what
        assert "warning:" in err + out, f"{what}: read without a word about the damage"


@pytest.mark.parametrize("case", CASES)
def test_reproducer_info_and_import(case: str, crashes: Path, tmp_path: Path) -> None:
    target = dict(_inputs(crashes))[case]
    runner = CliRunner()
    _check(runner.invoke(app, ["info", str(target)]), f"info {case}")
    out = tmp_path / "out.parquet"
    res = runner.invoke(app, ["import", str(target), str(out)])
    _check(res, f"import {case}")
    if res.exit_code == 2:
        assert not out.exists()
        assert not list(tmp_path.iterdir()), "a failed import left files behind"
