"""A session of ten trials separated by rest, cut at rest, at markers and at listed times."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from phri_analysis.errors import StudyError
from phri_analysis.recording import Recording, read_parquet, write_parquet
from phri_analysis.simulate.session import MARKER_STREAM, SimulatedSession, simulate_session
from phri_analysis.study.manifest import read_manifest
from phri_analysis.study.split import (
    TrialSpan,
    find_trials,
    split_session,
    trials_at_markers,
    trials_at_rest,
    trials_from_csv,
)

runner = CliRunner()
TOL_S = 0.1  # the acceptance bound on a boundary


@pytest.fixture(scope="module")
def session() -> SimulatedSession:
    return simulate_session(
        rng=np.random.default_rng(11), n_trials=10, trial_s=4.0, rest_s=2.0, lead_s=2.0, seed=11
    )


def _assert_truth(spans: tuple[TrialSpan, ...], truth: tuple[tuple[float, float], ...]) -> None:
    assert len(spans) == len(truth) == 10
    for sp, (a, b) in zip(spans, truth, strict=True):
        assert abs(sp.start_s - a) < TOL_S
        assert abs(sp.stop_s - b) < TOL_S


def test_rest_finds_the_ten_trials(session: SimulatedSession) -> None:
    _assert_truth(trials_at_rest(session.recording), session.spans_s)


def test_truth_boundaries_are_in_the_truth(session: SimulatedSession) -> None:
    assert session.truth.extra["moving_s"] == [list(ab) for ab in session.spans_s]


def test_markers_and_csv_give_the_truth(session: SimulatedSession, tmp_path: Path) -> None:
    _assert_truth(trials_at_markers(session.recording, MARKER_STREAM), session.spans_s)
    csv_path = tmp_path / "times.csv"
    rows = "".join(f"{a},{b}\n" for a, b in session.spans_s)
    csv_path.write_text("start_s,stop_s\n" + rows)
    _assert_truth(trials_from_csv(csv_path), session.spans_s)
    by_name = find_trials(session.recording, method="times", times=csv_path)
    assert by_name == trials_from_csv(csv_path)


def test_a_short_pause_is_not_a_rest(session: SimulatedSession) -> None:
    # with rests of 2 s, asking for 3 s of rest leaves one long trial
    spans = trials_at_rest(session.recording, min_rest_s=3.0)
    assert len(spans) == 1
    assert spans[0].start_s == pytest.approx(session.spans_s[0][0], abs=TOL_S)
    assert spans[0].stop_s == pytest.approx(session.spans_s[-1][1], abs=TOL_S)


def test_a_still_recording_cannot_be_split_at_rest(session: SimulatedSession) -> None:
    pose = session.recording["robot_pose"]
    still = replace(pose, values=np.tile(pose.values[0], (len(pose), 1)))
    with pytest.raises(StudyError, match="never moves"):
        trials_at_rest(session.recording.with_streams(robot_pose=still))


def test_split_writes_one_recording_per_trial_and_a_manifest(
    session: SimulatedSession, tmp_path: Path
) -> None:
    spans = trials_at_markers(session.recording, MARKER_STREAM)
    out = split_session(session.recording, tmp_path / "trials", spans, pad_s=0.5)
    t0 = int(session.recording["ft_robot"].stamp_ns[0])
    assert [p.name for p in out.paths] == [f"trial_{i:02d}.parquet" for i in range(1, 11)]
    for k, (path, sp) in enumerate(zip(out.paths, spans, strict=True)):
        trial = read_parquet(path)
        st = trial["ft_robot"].stamp_ns
        # the span plus the padding, no more: 0.5 s of rest either side (gaps are 2 s)
        assert (st[0] - t0) * 1e-9 == pytest.approx(sp.start_s - 0.5, abs=2e-3)
        assert (st[-1] - t0) * 1e-9 == pytest.approx(sp.stop_s + 0.5, abs=2e-3)
        assert trial.metadata["trial"] == k + 1
        assert len(trial[MARKER_STREAM]) == 2  # its own start and stop
    man = read_manifest(out.manifest)
    assert [Path(r.path).name for r in man.rows] == [p.name for p in out.paths]
    assert {r.subject for r in man.rows} == {"S1"}


def test_the_padding_stops_halfway_to_the_neighbour(
    session: SimulatedSession, tmp_path: Path
) -> None:
    spans = trials_at_markers(session.recording, MARKER_STREAM)
    out = split_session(session.recording, tmp_path / "t", spans, pad_s=5.0)
    t0 = int(session.recording["ft_robot"].stamp_ns[0])
    second = read_parquet(out.paths[1])["ft_robot"].stamp_ns
    assert (second[0] - t0) * 1e-9 == pytest.approx(spans[1].start_s - 1.0, abs=2e-3)


@pytest.mark.parametrize(
    ("events", "match"),
    [([1.0, 1.0, -1.0], "two starts"), ([-1.0, 1.0], "without a start"), ([1.0], "no stop")],
)
def test_unbalanced_markers(session: SimulatedSession, events: list[float], match: str) -> None:
    mk = session.recording[MARKER_STREAM]
    n = len(events)
    bad = replace(mk, stamp_ns=mk.stamp_ns[:n], values=np.array(events)[:, None])
    rec = Recording({**session.recording.streams, MARKER_STREAM: bad})
    with pytest.raises(StudyError, match=match):
        trials_at_markers(rec, MARKER_STREAM)


def test_bad_inputs(session: SimulatedSession, tmp_path: Path) -> None:
    with pytest.raises(StudyError, match="not in the session"):
        trials_at_markers(session.recording, "events/nothing")
    bad = tmp_path / "bad.csv"
    bad.write_text("start_s,stop_s\n1.0,x\n")
    with pytest.raises(StudyError, match="line 2"):
        trials_from_csv(bad)
    bad.write_text("start_s,stop_s\n3.0,1.0\n")
    with pytest.raises(StudyError, match="after start_s"):
        trials_from_csv(bad)
    overlap = (TrialSpan(1.0, 3.0), TrialSpan(2.0, 4.0))
    with pytest.raises(StudyError, match="overlap"):
        split_session(session.recording, tmp_path / "o", overlap)
    with pytest.raises(StudyError, match="unknown method"):
        find_trials(session.recording, method="magic")


def test_cli_split_then_batch_estimate_unchanged(
    session: SimulatedSession, tmp_path: Path
) -> None:
    src = tmp_path / "session.parquet"
    write_parquet(session.recording, src)
    out = tmp_path / "trials"
    res = runner.invoke(
        app, ["split", str(src), str(out), "--at", "markers", "--markers", MARKER_STREAM]
    )
    assert res.exit_code == 0, res.output
    assert "wrote 10 trials" in res.output
    again = runner.invoke(app, ["split", str(src), str(out)])
    assert again.exit_code == 2
    assert "error:" in again.output
    # batch estimate reads the folder as written; the first trial is enough here
    lines = (out / "study.csv").read_text().splitlines()
    (out / "study.csv").write_text("\n".join(lines[:2]) + "\n")
    res = runner.invoke(app, ["batch", "estimate", str(out), "--out", str(tmp_path / "be")])
    assert res.exit_code == 0, res.output
    assert "1 ok" in res.output


def test_cli_simulate_session_writes_times_and_truth(tmp_path: Path) -> None:
    out = tmp_path / "s" / "session.parquet"
    res = runner.invoke(
        app,
        [
            "simulate",
            "session",
            str(out),
            "--trials",
            "2",
            "--trial-s",
            "2",
            "--rest-s",
            "2",
            "--format",
            "parquet",
        ],
    )
    assert res.exit_code == 0, res.output
    spans = trials_from_csv(out.parent / "times.csv")
    assert [(s.start_s, s.stop_s) for s in spans] == [(3.0, 5.0), (7.0, 9.0)]
    assert MARKER_STREAM in read_parquet(out)
