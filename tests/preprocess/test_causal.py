"""Causal preprocessing uses no sample after t: alter every later sample, nothing at t moves."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from phri_analysis.config import paper_setup
from phri_analysis.preprocess import preprocess
from phri_analysis.recording import Recording
from phri_analysis.simulate import paper_plate, simulate_identification

_OFFSET_S = 0.0037  # pose minus F/T stamps
_TOLD_S = 0.0032  # what preprocessing is told: the pose samples fall between grid ticks
_FIELDS = ("y", "a", "g", "omega", "omega_dot", "u_robot_r", "u_human_r", "f_human_w")


@pytest.fixture(scope="module")
def recording() -> Recording:
    sim = simulate_identification(
        rng=np.random.default_rng(1), body=paper_plate(), duration_s=2.0, clock_offset_s=_OFFSET_S
    )
    return sim.recording


def _alter_after(rec: Recording, t_cut_s: float, rng: np.random.Generator) -> Recording:
    """Every sample whose trial time is after ``t_cut_s`` replaced by garbage."""
    t0 = int(rec["ft_robot"].stamp_ns[0])
    out = {}
    for name, st in rec.streams.items():
        shift_ns = _TOLD_S * 1e9 if name in ("robot_pose", "robot_twist_cmd") else 0.0
        later = (st.stamp_ns - t0 - shift_ns) > t_cut_s * 1e9
        v = np.array(st.values, copy=True)
        if st.kind == "pose":
            v[later, :3] += rng.normal(scale=0.05, size=(int(later.sum()), 3))
            q = v[later, 3:] + rng.normal(scale=0.2, size=(int(later.sum()), 4))
            v[later, 3:] = q / np.linalg.norm(q, axis=1, keepdims=True)
        else:
            v[later] += rng.normal(scale=10.0, size=v[later].shape)
        out[name] = dataclasses.replace(st, values=v)
    return Recording(out, rec.metadata)


@pytest.mark.parametrize("edge_trim_s", [0.0, 0.15])
def test_causal_output_at_t_ignores_every_later_sample(recording, edge_trim_s) -> None:
    cfg = paper_setup().with_section("preprocess", {"edge_trim_s": edge_trim_s})
    kw = {"mode": "causal", "clock_offset_s": _TOLD_S, "align": False}
    base = preprocess(recording, cfg, **kw)
    rng = np.random.default_rng(3)
    for t_cut in (0.0105, 0.4, 1.3):
        alt = preprocess(_alter_after(recording, t_cut, rng), cfg, **kw)
        k = int(np.searchsorted(base.t_s, t_cut + 1e-9, side="right"))
        assert np.array_equal(alt.t_s, base.t_s)
        for f in _FIELDS:
            a, b = getattr(alt, f), getattr(base, f)
            assert np.array_equal(a[:k], b[:k]), (t_cut, f)
            assert not np.allclose(a[k + 5 :], b[k + 5 :]), (t_cut, f)  # the change is seen


def test_smoothed_mode_does_look_ahead(recording) -> None:
    """The guard above can fail: the zero-phase smoother uses later samples."""
    kw = {"clock_offset_s": _TOLD_S, "align": False}
    base = preprocess(recording, **kw)
    alt = preprocess(_alter_after(recording, 0.4, np.random.default_rng(3)), **kw)
    k = int(np.searchsorted(base.t_s, 0.4, side="right"))
    assert not np.array_equal(alt.y[:k], base.y[:k])


def test_causal_log_says_hold(recording) -> None:
    sig = preprocess(recording, mode="causal", clock_offset_s=_TOLD_S, align=False)
    assert sig.log.filters["pose_interpolation"] == "zero-order hold (causal)"
    assert sig.log.filters["wrench_interpolation"] == "zero-order hold"
