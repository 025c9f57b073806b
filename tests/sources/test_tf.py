"""TF chains: composition along the tree against closed forms and the simulator's truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.errors import MissingStreamError, RecordingError
from phri_analysis.recording import POSE_COLUMNS, Recording, Stream
from phri_analysis.simulate import SensorNoise
from phri_analysis.simulate.setups import simulate_setup
from phri_analysis.sources import read_trial
from phri_analysis.sources.tf import tf_chain_pose

T0 = 1_700_000_000_000_000_000
W_A = np.array([0.3, -0.2, 0.5])  # rad/s, constant: SLERP between samples is exact
V_A = np.array([0.1, 0.05, -0.02])  # m/s, constant: linear interpolation is exact
W_B = np.array([0.0, 0.4, 0.1])


def _edge(t_s: np.ndarray, w: np.ndarray, v: np.ndarray, p0: list[float], frame: str) -> Stream:
    rot = Rotation.from_rotvec(t_s[:, None] * w)
    p = np.asarray(p0) + t_s[:, None] * v
    stamps = T0 + np.round(t_s * 1e9).astype(np.int64)
    return Stream(stamps, np.hstack([p, rot.as_quat()]), "pose", POSE_COLUMNS, frame=frame)


def _static(p: list[float], q: list[float], frame: str) -> Stream:
    return Stream(np.array([T0]), np.array([[*p, *q]]), "pose", POSE_COLUMNS, frame=frame)


def test_chain_composes_edges_on_their_own_stamps() -> None:
    """world->a (100 Hz), b->a walked backwards (250 Hz, other phase), b->c static."""
    t_a = np.arange(0, 2.0, 0.01)
    t_b = 0.0013 + np.arange(0, 2.0, 0.004)
    q_bc = list(Rotation.from_euler("xyz", [0.2, 0.1, -0.4]).as_quat())
    rec = Recording(
        {
            "tf:world->a": _edge(t_a, W_A, V_A, [1.0, 0.0, 0.5], "world"),
            "tf:b->a": _edge(t_b, W_B, np.zeros(3), [0.0, 0.2, 0.0], "b"),
            "tf_static:b->c": _static([0.05, 0.0, 0.1], q_bc, "b"),
            "tf_static:world->camera": _static([2.0, 0.0, 1.0], [0, 0, 0, 1], "world"),
        }
    )
    pose = tf_chain_pose(rec, "world", "c")
    t = (pose.stamp_ns - T0) * 1e-9
    # the fastest moving edge's stamps, inside both spans
    np.testing.assert_array_equal(pose.stamp_ns, rec["tf:b->a"].stamp_ns[t_b <= t_a[-1]])
    # closed form: T_world_c = T_world_a T_b_a^-1 T_b_c
    R_wa = Rotation.from_rotvec(t[:, None] * W_A)
    p_wa = np.array([1.0, 0.0, 0.5]) + t[:, None] * V_A
    R_ba = Rotation.from_rotvec(t[:, None] * W_B)
    p_ba = np.array([0.0, 0.2, 0.0])
    R_ab = R_ba.inv()
    p_ab = -R_ab.apply(p_ba)
    R_bc = Rotation.from_quat(q_bc)
    p_wc = p_wa + R_wa.apply(p_ab + R_ab.apply([0.05, 0.0, 0.1]))
    R_wc = R_wa * R_ab * R_bc
    np.testing.assert_allclose(pose.values[:, :3], p_wc, atol=1e-9)
    dq = (Rotation.from_quat(pose.values[:, 3:]) * R_wc.inv()).magnitude()
    assert np.max(dq) < 1e-9
    assert pose.frame == "world"
    assert "world -> a -> b -> c" in pose.source


def test_tf_setup_chain_is_the_simulators_true_pose(tmp_path: Path) -> None:
    w = simulate_setup(
        "tf",
        tmp_path / "tf",
        rng=np.random.default_rng(3),
        duration_s=2.0,
        noise=SensorNoise.none(),
    )
    rec = read_trial(w.path, w.config)
    assert "tf_static:world->base_link" in rec.streams  # /tf_static was read
    pose = rec["robot_pose"]
    tr = w.truth
    assert len(pose) == len(tr.t_s)
    np.testing.assert_allclose(pose.values[:, :3], tr.p_w_r, atol=1e-9)
    dq = Rotation.from_quat(pose.values[:, 3:]) * Rotation.from_quat(tr.q_w_r_xyzw).inv()
    assert np.max(dq.magnitude()) < 1e-9


def test_missing_edge_names_the_edge_and_the_frames() -> None:
    t = np.arange(0, 1.0, 0.01)
    rec = Recording(
        {
            "tf_static:world->base_link": _static([0, 0, 0], [0, 0, 0, 1], "world"),
            "tf:tool0->grasp": _edge(t, W_A, V_A, [0, 0, 0], "tool0"),
        },
        {"source_path": "lab.bag"},
    )
    with pytest.raises(MissingStreamError) as err:
        tf_chain_pose(rec, "world", "grasp")
    text = str(err.value)
    assert text.startswith("lab.bag: TF chain world -> grasp: missing edge")
    assert "no transform has child frame 'tool0'" in text
    assert "frames in the recording: base_link, grasp, tool0, world" in text
    with pytest.raises(MissingStreamError, match=r"'flange' is not in the TF tree; frames: base"):
        tf_chain_pose(rec, "world", "flange")


def test_static_only_chain_and_disjoint_edges_are_errors() -> None:
    rec = Recording({"tf_static:world->a": _static([0, 0, 0], [0, 0, 0, 1], "world")})
    with pytest.raises(RecordingError, match="no moving"):
        tf_chain_pose(rec, "world", "a")
    early = _edge(np.arange(0, 1.0, 0.01), W_A, V_A, [0, 0, 0], "world")
    late = _edge(np.arange(2.0, 3.0, 0.01), W_B, V_A, [0, 0, 0], "a")
    rec = Recording({"tf:world->a": early, "tf:a->b": late})
    with pytest.raises(RecordingError, match="do not overlap"):
        tf_chain_pose(rec, "world", "b")
