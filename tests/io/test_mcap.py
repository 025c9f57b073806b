"""Bare MCAP files written by the mcap library itself: CDR, ROS 1, JSON; indexes or not."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from phri_analysis.errors import RecordingError
from phri_analysis.io import inspect_recording, read_recording

WRENCH_MSGDEF = (
    "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"
    "================================================================================\n"
    "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    "================================================================================\n"
    "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    "================================================================================\n"
    "MSG: geometry_msgs/Wrench\ngeometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"
    "================================================================================\n"
    "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
)


def _wrench_dict(stamp: int, v: np.ndarray, frame: str) -> dict:  # type: ignore[type-arg]
    return {
        "header": {"stamp": {"sec": stamp // 10**9, "nanosec": stamp % 10**9}, "frame_id": frame},
        "wrench": {
            "force": {"x": v[0], "y": v[1], "z": v[2]},
            "torque": {"x": v[3], "y": v[4], "z": v[5]},
        },
    }


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_ros2_writer_files(
    tmp_path: Path, rng: np.random.Generator, compression: str
) -> None:
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    n = 120
    stamps = 5 * 10**9 + np.arange(n, dtype=np.int64) * 1_000_000
    vals = rng.normal(size=(n, 6))
    path = tmp_path / "lib.mcap"
    with path.open("wb") as fh:
        w = Writer(fh, compression=CompressionType[compression.upper()])
        schema = w.register_msgdef("geometry_msgs/msg/WrenchStamped", WRENCH_MSGDEF)
        for i in range(n):
            # frame ids of two lengths: two fixed-layout blocks
            frame = "s_r" if i % 3 else "sensor"
            msg = _wrench_dict(int(stamps[i]), vals[i], frame)
            w.write_message("/ft/robot", schema, msg, int(stamps[i]))
        w.finish()
    rec = read_recording(path, require=("ft_robot",))
    np.testing.assert_array_equal(rec["ft_robot"].stamp_ns, stamps)
    np.testing.assert_array_equal(rec["ft_robot"].values, vals)
    assert set(rec.metadata["ros_frame_ids"].values()) <= {"s_r", "sensor"}


def test_json_and_ros1_channels_and_unparsable_schema(
    tmp_path: Path, rng: np.random.Generator
) -> None:
    from mcap.writer import IndexType, Writer
    from rosbags.typesys import Stores, get_typestore

    from phri_analysis.io._cdr import encode_block

    n = 30
    stamps = 10**9 + np.arange(n, dtype=np.int64) * 2_000_000
    vals = rng.normal(size=(n, 6))
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    ros1_def, _ = ts1.generate_msgdef("geometry_msgs/msg/WrenchStamped")
    ros1_rows = encode_block("geometry_msgs/msg/WrenchStamped", stamps, vals, "s_h", ros1=True)
    path = tmp_path / "mixed.mcap"
    with path.open("wb") as fh:
        w = Writer(fh, index_types=IndexType.NONE)  # no message indexes: records walked
        w.start("", "test")
        js = w.register_schema("geometry_msgs/msg/WrenchStamped", "jsonschema", b"{}")
        r1 = w.register_schema("geometry_msgs/WrenchStamped", "ros1msg", ros1_def.encode())
        bad = w.register_schema("odd/msg/Odd", "ros2msg", b"not a ( definition")
        c_js = w.register_channel("/ft/robot", "json", js)
        c_r1 = w.register_channel("/ft/human", "ros1", r1)
        c_bad = w.register_channel("/odd", "cdr", bad)
        for i in range(n):
            t = int(stamps[i])
            w.add_message(c_js, t, json.dumps(_wrench_dict(t, vals[i], "s_r")).encode(), t)
            w.add_message(c_r1, t, ros1_rows[i].tobytes(), t)
            w.add_message(c_bad, t, b"\x00\x01\x00\x00garbage", t)
        w.add_metadata("trial", {"subject": "S1", "condition": "naive", "trial": "4"})
        w.finish()
    rec = read_recording(path, require=("ft_robot", "ft_human"))
    for name in ("ft_robot", "ft_human"):
        np.testing.assert_array_equal(rec[name].stamp_ns, stamps)
        np.testing.assert_allclose(rec[name].values, vals, rtol=0, atol=0)
    assert (rec.metadata["subject"], rec.metadata["condition"], rec.metadata["trial"]) == (
        "S1",
        "naive",
        4,
    )
    info = inspect_recording(path)
    odd = next(t for t in info.topics if t.topic == "/odd")
    assert odd.count == n
    assert not odd.readable
    # asking for the unparsable topic as a stream is an error naming it
    from phri_analysis.config import TrialConfig

    cfg = TrialConfig.from_mapping({"streams": {"robot_pose": "/odd"}})
    with pytest.raises(RecordingError, match=r"/odd \(stream robot_pose\).*odd/msg/Odd"):
        read_recording(path, cfg, require=("robot_pose",))


def test_not_an_mcap(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"\x89MCAP0\r\n" + b"\x01" + b"\xff" * 8)
    with pytest.raises(RecordingError, match="truncated"):
        read_recording(p)
