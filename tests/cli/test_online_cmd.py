"""``phri online compare`` on small simulated recordings (with and without truth.json)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.io import write_recording
from phri_analysis.simulate import simulate_identification, write_truth

runner = CliRunner()


@pytest.fixture(scope="module")
def trials(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("online")
    sim = simulate_identification(rng=np.random.default_rng(7), duration_s=3.0)
    with_truth = root / "sim"
    with_truth.mkdir()
    path = write_recording(sim.recording, with_truth / "trial.mcap", fmt="mcap")
    write_truth(with_truth / "truth.json", sim.truth)
    bare = write_recording(sim.recording, root / "bare.mcap", fmt="mcap")
    return {"truth": path, "bare": bare, "root": root, "theta": sim.truth.theta}


def _run(*args: object) -> Any:
    return runner.invoke(app, [str(a) for a in args])


def test_compare_prints_the_table_and_writes_json_and_plot(trials: dict[str, Any]) -> None:
    out = trials["root"] / "cmp.json"
    fig = trials["root"] / "cmp.svg"
    res = _run(
        "online", "compare", trials["truth"], "--methods", "rls_paper,consistent",
        "--json", out, "--plot", fig,
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "against the truth" in res.output
    lines = res.output.splitlines()
    assert any(line.strip().startswith("rls_paper") for line in lines)
    assert any(line.strip().startswith("consistent") for line in lines)
    data = json.loads(out.read_text())
    assert data["reference"] == "truth"
    assert [m["method"] for m in data["methods"]] == ["rls_paper", "consistent"]
    np.testing.assert_allclose(data["reference_theta"], trials["theta"])
    cons = data["methods"][1]
    assert cons["realisable"] is True
    assert set(cons["errors_at"]) == {"1", "2"}  # a 3 s trial (after the edge trim)
    assert fig.read_text().lstrip().startswith("<svg") or "<svg" in fig.read_text()[:400]
    # outputs are never replaced without --force
    res = _run("online", "compare", trials["truth"], "--methods", "window", "--json", out)
    assert res.exit_code == 2
    assert "error:" in res.output


def test_without_truth_the_reference_is_the_batch_fit(trials: dict[str, Any]) -> None:
    res = _run("online", "compare", trials["bare"], "--methods", "window", "--json", "-")
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert data["reference"].startswith("batch")
    assert abs(data["reference_theta"][0] - trials["theta"][0]) < 0.02 * trials["theta"][0]


def test_unknown_method_is_one_error_line(trials: dict[str, Any]) -> None:
    res = _run("online", "compare", trials["truth"], "--methods", "window,nope")
    assert res.exit_code == 2
    assert res.output.strip().startswith("error:")
    assert "nope" in res.output


def test_missing_recording_is_an_error(tmp_path: Path) -> None:
    res = _run("online", "compare", tmp_path / "none.mcap")
    assert res.exit_code == 2


def test_the_output_says_when_the_clock_offset_came_from_the_whole_record(
    trials: dict[str, Any],
) -> None:
    # issue 21.4: the replay is called causal; an offset searched over the whole record
    # is not, and the output says so; a configured offset makes the replay strictly causal
    for extra in ((), ("--clock-offset", "whole")):  # the default, and said explicitly
        res = _run("online", "compare", trials["truth"], "--methods", "window", *extra)
        assert res.exit_code == 0, res.output
        notes = [
            ln for ln in res.output.splitlines() if ln.strip().startswith("note: clock offset")
        ]
        assert len(notes) == 1
        assert "(estimated), estimated from the whole record" in notes[0]
        assert "not strictly causal" in notes[0]
        assert "--clock-offset causal" in notes[0]
    cfg = trials["root"] / "clock.toml"
    cfg.write_text("[clock]\npose_minus_ft_s = 0.0\n")
    res = _run("online", "compare", trials["truth"], "--methods", "window", "--config", cfg)
    assert res.exit_code == 0, res.output
    assert "note: clock offset 0.00 ms (config)" in res.output
    assert "whole record" not in res.output


def test_clock_offset_causal_estimates_it_from_the_past_and_says_so(
    trials: dict[str, Any],
) -> None:
    # issue 21.4: --clock-offset causal estimates the offset from the data up to each time
    res = _run(
        "online", "compare", trials["truth"], "--methods", "window", "--json", "-",
        "--clock-offset", "causal",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    notes = [n for n in json.loads(res.output)["notes"] if n.startswith("clock offset")]
    assert len(notes) == 1
    assert "(causal)" in notes[0]
    assert "estimated causally from the data up to each time" in notes[0]
    assert "the replay is strictly causal" in notes[0]
    assert "whole record" not in notes[0]


def test_an_unknown_clock_offset_mode_is_one_error_line(trials: dict[str, Any]) -> None:
    res = _run("online", "compare", trials["truth"], "--clock-offset", "future")
    assert res.exit_code == 2
    assert res.output.strip().startswith("error:")
    assert "whole, causal" in res.output
