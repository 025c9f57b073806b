"""The causal clock offset (issue 21.4): from the data up to each time, converging to the
whole-record estimate; the signals it gives use no later sample."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri_analysis.config import ClockConfig, paper_setup
from phri_analysis.errors import PreprocessError
from phri_analysis.preprocess import preprocess
from phri_analysis.preprocess.causal_clock import (
    CausalOffsetSchedule,
    causal_offset_schedule,
    preprocess_causal_clock,
)
from phri_analysis.recording import Recording
from phri_analysis.simulate import simulate_identification

_PLANTED_S = 0.007  # pose minus F/T stamps
_RANGE_S = paper_setup().preprocess.align_range_s
_FIELDS = ("y", "a", "g", "omega", "omega_dot", "u_robot_r", "u_human_r", "f_human_w")


@pytest.fixture(scope="module")
def recording() -> Recording:
    sim = simulate_identification(
        rng=np.random.default_rng(2), duration_s=10.0, clock_offset_s=_PLANTED_S
    )
    return sim.recording


@pytest.fixture(scope="module")
def schedule(recording: Recording) -> CausalOffsetSchedule:
    return causal_offset_schedule(recording)


def _alter_after(rec: Recording, t_cut_s: float, *, pose_lag_s: float = 0.0) -> Recording:
    """Every sample stamped after ``t_cut_s`` (trial time; the pose's after ``t_cut_s +
    pose_lag_s`` on its own clock) replaced by garbage."""
    rng = np.random.default_rng(11)
    t0 = int(rec["ft_robot"].stamp_ns[0])
    out = {}
    for name, st in rec.streams.items():
        lag = pose_lag_s if name in ("robot_pose", "robot_twist_cmd") else 0.0
        later = (st.stamp_ns - t0) * 1e-9 > t_cut_s + lag
        v = np.array(st.values, copy=True)
        if st.kind == "pose":
            v[later, :3] += rng.normal(scale=0.05, size=(int(later.sum()), 3))
            q = v[later, 3:] + rng.normal(scale=0.2, size=(int(later.sum()), 4))
            v[later, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
        else:
            v[later] += rng.normal(scale=10.0, size=v[later].shape)
        out[name] = dataclasses.replace(st, values=v)
    return Recording(out, rec.metadata)


def test_the_estimate_at_t_ignores_every_later_sample(
    recording: Recording, schedule: CausalOffsetSchedule
) -> None:
    # perturb the future (every stream, on its own stamps), compare: each search up to
    # t_cut is the same to the bit, and a later one sees the change
    for t_cut in (2.5, 5.5):
        alt = causal_offset_schedule(_alter_after(recording, t_cut))
        assert [u.t_s for u in alt.updates] == [u.t_s for u in schedule.updates]
        before = [i for i, u in enumerate(schedule.updates) if u.t_s <= t_cut]
        assert before
        assert len(before) < len(schedule.updates)
        for i in before:
            assert alt.updates[i] == schedule.updates[i], (t_cut, i)
            assert alt.offset_at(schedule.updates[i].t_s) == schedule.offset_at(
                schedule.updates[i].t_s
            )
        assert any(alt.updates[i] != schedule.updates[i] for i in range(before[-1] + 1, 8))


def test_the_causal_signals_at_t_ignore_every_later_sample(
    recording: Recording, schedule: CausalOffsetSchedule
) -> None:
    base = preprocess_causal_clock(recording, schedule=schedule)
    assert base.log.clock_offset_source == "causal"
    assert len(base.log.clock_offset_schedule) > 1
    assert np.allclose(np.diff(base.t_s), base.dt_s)  # the segments meet without a gap
    t_cut = 4.5
    # a pose sample stamped s is at trial time s - offset, |offset| <= the search range
    alt_rec = _alter_after(recording, t_cut, pose_lag_s=_RANGE_S)
    alt = preprocess_causal_clock(alt_rec, schedule=causal_offset_schedule(alt_rec))
    k = int(np.searchsorted(base.t_s, t_cut + 1e-9, side="right"))
    # the grid's end may move: the last offset in force differs (garbage after t_cut)
    n = min(len(alt), len(base))
    assert np.array_equal(alt.t_s[:n], base.t_s[:n])
    for f in _FIELDS:
        a, b = getattr(alt, f)[:n], getattr(base, f)[:n]
        assert np.array_equal(a[:k], b[:k]), f
        assert not np.allclose(a[k + 5 :], b[k + 5 :]), f  # the change is seen


def test_it_converges_to_the_whole_record_estimate_of_a_planted_offset(
    schedule: CausalOffsetSchedule, recording: Recording
) -> None:
    whole = preprocess(recording, mode="causal").log
    assert whole.clock_offset_source == "estimated"
    assert whole.clock_offset_s is not None
    assert abs(whole.clock_offset_s - _PLANTED_S) < 3e-4
    first = schedule.first_applied_s
    assert first is not None
    assert first <= 2.0
    last = schedule.updates[-1]
    assert last.status == "estimated"
    assert last.t_s > 9.0
    assert last.estimate_s is not None
    assert abs(last.estimate_s - whole.clock_offset_s) < 1e-4
    # the offset in force differs from the last estimate by at most a tenth of a sample
    assert abs(schedule.final_s - last.estimate_s) <= 0.1e-3 + 1e-12
    # before the first estimate it is 0
    assert schedule.offset_at(0.5) == 0.0
    assert schedule.offset_at(first) != 0.0


def test_the_spliced_signals_match_a_known_offset_after_the_last_change(
    recording: Recording, schedule: CausalOffsetSchedule
) -> None:
    sig = preprocess_causal_clock(recording, schedule=schedule)
    t_last, off = sig.log.clock_offset_schedule[-1]
    known = preprocess(recording, mode="causal", clock_offset_s=off, align=False)
    sel = sig.t_s >= t_last
    ks = np.searchsorted(known.t_s, sig.t_s[sel][0])
    n = int(sel.sum())
    for f in _FIELDS:
        assert np.array_equal(getattr(sig, f)[sel], getattr(known, f)[ks : ks + n]), f
    assert "the replay is strictly causal" in sig.log.notes[-1]


def test_a_configured_offset_needs_no_search(recording: Recording) -> None:
    cfg = dataclasses.replace(paper_setup(), clock=ClockConfig(pose_minus_ft_s=_PLANTED_S))
    sig = preprocess_causal_clock(recording, cfg)
    assert sig.log.clock_offset_source == "config"
    assert sig.log.clock_offset_schedule == ()


def test_an_object_that_never_determines_it_keeps_zero() -> None:
    # no motion: every search is flat or weak; the offset stays 0 and the note says so
    sim = simulate_identification(
        rng=np.random.default_rng(3), duration_s=4.0, amplitude=(0.0, 0.0, 0.0)
    )
    sch = causal_offset_schedule(sim.recording)
    assert sch.first_applied_s is None
    assert sch.final_s == 0.0
    assert "never determined" in sch.describe()


def test_a_bad_cadence_is_refused(recording: Recording) -> None:
    with pytest.raises(PreprocessError, match="every_s"):
        causal_offset_schedule(recording, every_s=0.0)


def test_weak_searches_wait_for_the_first_firm_one_then_apply(
    recording: Recording, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the rule, on scripted searches: weak before the first firm one is held (0), after
    # it applied (more data than the firm one saw); flat or failed ones hold the value
    import phri_analysis.preprocess.causal_clock as cc
    from phri_analysis.preprocess.align import OffsetEstimate

    def est(offset: float | None, depth: float) -> OffsetEstimate:
        return OffsetEstimate(offset, np.zeros(1), np.zeros(1), offset is not None, depth)

    script = iter(
        [
            est(0.020, 0.5),  # weak: held at 0
            est(0.040, 5.0),  # firm: applied
            est(0.009, 0.5),  # weak, after a firm one: applied
            None,  # failed: held
            est(None, 0.0),  # flat: held
            est(0.00705, 0.5),  # weak: applied
            est(0.00708, 3.0),  # a change under a tenth of a sample: not applied
        ]
    )

    def scripted(*_: object) -> OffsetEstimate:
        e = next(script, est(0.00708, 3.0))
        if e is None:
            raise PreprocessError("clock alignment: the best offset lies at the edge")
        return e

    monkeypatch.setattr(cc, "_offset_estimate", scripted)
    sch = cc.causal_offset_schedule(recording)
    got = [(u.status.split(":")[0], u.offset_s) for u in sch.updates[:7]]
    assert got == [
        ("weak", 0.0),
        ("estimated", 0.040),
        ("weak", 0.009),
        ("failed", 0.009),
        ("not identifiable", 0.009),
        ("weak", 0.00705),
        ("estimated", 0.00705),
    ]
    assert sch.first_applied_s == sch.updates[1].t_s
