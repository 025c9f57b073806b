"""Bad input: gaps, early stops, no overlap, NaN, bad settings -> errors or reported trims."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.config import TrialConfig
from phri_analysis.errors import ConfigError, MissingStreamError, PreprocessError
from phri_analysis.preprocess import preprocess, preprocess_human_force
from phri_analysis.recording import Recording
from tests.preprocess._synth import synthetic_trial


@pytest.fixture(scope="module")
def rec() -> Recording:
    return synthetic_trial(np.random.default_rng(1), duration_s=3.0)[0]


def _drop(rec: Recording, name: str, keep: np.ndarray) -> Recording:
    st = rec[name]
    return rec.with_streams(
        **{name: st.with_values(stamp_ns=st.stamp_ns[keep], values=st.values[keep])}
    )


def _trim_cfg(**kw: object) -> TrialConfig:
    return TrialConfig.from_mapping({"preprocess": {"on_gap": "trim", **kw}})


def test_pose_gap_longer_than_allowed(rec: Recording) -> None:
    t = rec["robot_pose"].t_s
    bad = _drop(rec, "robot_pose", (t < 1.0) | (t > 1.2))
    with pytest.raises(PreprocessError, match=r"'robot_pose' has a gap of 0\.20"):
        preprocess(bad, clock_offset_s=0.0)
    # trimmed instead when configured: reported, never bridged
    sig = preprocess(bad, _trim_cfg(), clock_offset_s=0.0)
    assert sig.t_s[0] > 1.19
    # the longest clean stretch ends at 3.0 s, less the filter's run-out
    assert sig.t_s[-1] == pytest.approx(3.0 - 0.15)
    assert any(g.stream == "robot_pose" and not g.bridged for g in sig.log.gaps)
    assert any("trimmed" in n for n in sig.log.notes)


def test_short_gap_is_bridged_and_reported(rec: Recording) -> None:
    t = rec["robot_pose"].t_s
    sig = preprocess(_drop(rec, "robot_pose", (t < 1.0) | (t > 1.02)), clock_offset_s=0.0)
    gaps = [g for g in sig.log.gaps if g.stream == "robot_pose"]
    assert len(gaps) == 1
    assert gaps[0].bridged
    assert gaps[0].duration_s == pytest.approx(0.022)


def test_wrench_stream_stops_early(rec: Recording) -> None:
    short = _drop(rec, "ft_human", rec["ft_human"].t_s < 2.0)
    with pytest.raises(PreprocessError, match=r"ft_human stops 1\.001 s before"):
        preprocess(short, clock_offset_s=0.0)
    sig = preprocess(short, _trim_cfg(), clock_offset_s=0.0)
    assert sig.t_s[-1] <= 2.0
    assert any("ft_human stops" in n for n in sig.log.notes)


def test_streams_do_not_overlap(rec: Recording) -> None:
    pose = rec["robot_pose"]
    late = rec.with_streams(robot_pose=pose.with_values(stamp_ns=pose.stamp_ns + 10_000_000_000))
    with pytest.raises(PreprocessError, match=r"do not overlap.*robot_pose"):
        preprocess(late, clock_offset_s=0.0)
    with pytest.raises(PreprocessError, match=r"do not overlap.*robot_pose"):
        preprocess_human_force(late)


def test_nan_values(rec: Recording) -> None:
    st = rec["ft_robot"]
    vals = st.values.copy()
    vals[1500, 2] = np.nan
    with pytest.raises(PreprocessError, match=r"'ft_robot': 1 sample\(s\) with NaN.*1\.5000 s"):
        preprocess(rec.with_streams(ft_robot=st.with_values(values=vals)), clock_offset_s=0.0)


def test_missing_stream(rec: Recording) -> None:
    streams = {k: v for k, v in rec.streams.items() if k != "ft_human"}
    with pytest.raises(MissingStreamError, match="ft_human"):
        preprocess(Recording(streams, rec.metadata))


def test_bad_settings(rec: Recording) -> None:
    with pytest.raises(ConfigError, match=r"unknown key.*cutof_hz"):
        preprocess(rec, TrialConfig.from_mapping({"preprocess": {"cutof_hz": 5}}))
    with pytest.raises(ConfigError, match="mode"):
        preprocess(rec, mode="online")
    with pytest.raises(ConfigError, match="max_gap_s"):
        preprocess(rec, TrialConfig.from_mapping({"preprocess": {"max_gap_s": -1}}))


def test_offset_outside_search_range() -> None:
    rec, _ = synthetic_trial(np.random.default_rng(9), duration_s=4.0, clock_offset_s=0.03)
    cfg = TrialConfig.from_mapping({"preprocess": {"align_range_s": 0.01}})
    with pytest.raises(PreprocessError, match="edge of the search range"):
        preprocess(rec, cfg)
