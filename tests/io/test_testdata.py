"""Every third-party recording in tests/data: listed and decoded, or one clear error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.config import TrialConfig
from phri_analysis.errors import FormatError, PhriError
from phri_analysis.io import inspect_recording, read_recording
from tests.conftest import TESTDATA

ROS1 = TESTDATA / "ros1"
ROS2 = TESTDATA / "ros2_rosbag2"


def _files() -> list[Path]:
    assert ROS1.is_dir(), f"vendored test data missing at {ROS1}"
    assert ROS2.is_dir(), f"vendored test data missing at {ROS2}"
    return sorted(ROS1.glob("*.bag")) + sorted(p for p in ROS2.iterdir() if p.name != "LICENSE")


BROKEN = {"sqlite3_wrong_rmw_test": (FormatError, "unknown serialization format")}


@pytest.mark.parametrize("path", _files(), ids=lambda p: p.name)
def test_every_recording_lists_its_topics_or_fails_cleanly(path: Path) -> None:
    if path.name in BROKEN:
        err, match = BROKEN[path.name]
        with pytest.raises(err, match=match):
            inspect_recording(path)
        with pytest.raises(err, match=match):
            read_recording(path, require=())
        return
    info = inspect_recording(path)
    if path.name == "rosbagjs_no-messages.bag":
        assert info.topics == ()
        assert info.streams == ()
        return
    assert info.topics, path
    for t in info.topics:
        assert t.count >= 0
        assert t.msgtype
    # nothing in these files is one of our streams: importing asks for ours
    with pytest.raises(PhriError, match="topics present: "):
        read_recording(path)


def test_service_event_schemas_are_listed_not_fatal() -> None:
    for name in ("mcap_bag_with_topics_and_service_events", "topics_and_services.mcap"):
        info = inspect_recording(ROS2 / name)
        events = [t for t in info.topics if t.topic.endswith("/_service_event")]
        assert events
        assert not any(t.readable for t in events)


def test_split_bag_counts_every_file() -> None:
    for name in ("sqlite3_wbag", "mcap_wbag"):
        info = inspect_recording(ROS2 / name)
        assert sum(t.count for t in info.topics) == 6074  # metadata.yaml message_count


@pytest.mark.parametrize(
    "name",
    ["rosbagjs_example.bag", "rosbagjs_example-bz2.bag", "rosbagjs_example-lz4.bag"],
)
def test_ros1_tf_as_pose_streams_by_child_frame(name: str) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    cfg = TrialConfig.from_mapping(
        {"streams": {"robot_pose": "/tf", "tf_child_frames": {"robot_pose": "turtle1"}}}
    )
    rec = read_recording(ROS1 / name, cfg, require=("robot_pose",))
    pose = rec["robot_pose"]
    # independent decode: rosbags, every transform with child turtle1
    ref = []
    with AnyReader([ROS1 / name], default_typestore=get_typestore(Stores.ROS1_NOETIC)) as r:
        conns = [c for c in r.connections if c.topic == "/tf"]
        for c, _t, raw in r.messages(connections=conns):
            for tr in r.deserialize(raw, c.msgtype).transforms:
                if tr.child_frame_id == "turtle1":
                    st = tr.header.stamp
                    t, q = tr.transform.translation, tr.transform.rotation
                    ref.append((st.sec * 10**9 + st.nanosec, [t.x, t.y, t.z, q.x, q.y, q.z, q.w]))
    ref.sort(key=lambda x: x[0])
    assert len(pose) == len(ref) == 1344
    np.testing.assert_array_equal(pose.stamp_ns, np.array([a for a, _ in ref], dtype=np.int64))
    np.testing.assert_array_equal(pose.values, np.array([b for _, b in ref]))
    assert pose.kind == "pose"
    assert pose.stamp_source == "header"


def test_missing_tf_child_frame_names_it() -> None:
    cfg = TrialConfig.from_mapping(
        {"streams": {"robot_pose": "/tf", "tf_child_frames": {"robot_pose": "gripper"}}}
    )
    with pytest.raises(PhriError, match=r"topic /tf \(child frame gripper\) not found"):
        read_recording(ROS1 / "rosbagjs_example.bag", cfg, require=("robot_pose",))
