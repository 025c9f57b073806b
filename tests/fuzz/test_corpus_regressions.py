"""The fuzz targets' seed corpus and every input a fuzzing run found interesting
(``corpus_regressions/TARGET/``) replayed through the targets without atheris."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

HERE = Path(__file__).resolve().parent
REGRESSIONS = HERE / "corpus_regressions"


def _harness_module() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fuzz_readers", HERE / "fuzz_readers.py")
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fuzz_readers", mod)
    spec.loader.exec_module(mod)
    return mod


FR = _harness_module()


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("fuzz")
    FR.seed(out, testdata=False)
    return out


def _files(target: str, work: Path) -> list[Path]:
    found = sorted((work / "corpus" / target).iterdir())
    if (REGRESSIONS / target).is_dir():
        found += sorted((REGRESSIONS / target).iterdir())
    return found


@pytest.mark.parametrize("target", FR.TARGETS)
def test_corpus_replays_without_a_crash(target: str, work: Path) -> None:
    files = _files(target, work)
    assert files, f"no seeds for {target}"
    crashes = list(FR.replay(target, files, work / "base"))
    assert not crashes, [(f.name, f"{type(e).__name__}: {e}") for f, e in crashes]


def test_a_crash_is_reported_by_replay(work: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The replay would see a crash: an untyped error inside a reader comes back out."""
    import phri_analysis.io.mcap as mcap

    def broken(*args: object, **kwargs: object) -> None:
        raise KeyError("boom")

    monkeypatch.setattr(mcap, "read_mcap_summary", broken)
    files = _files("mcap", work)[:1]
    crashes = list(FR.replay("mcap", files, work / "base"))
    assert [type(e) for _, e in crashes] == [KeyError]
