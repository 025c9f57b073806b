"""Marker topics of plain ROS types, in an MCAP file, a ROS 2 bag and a ROS 1 bag, as events."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from phri_analysis.errors import MissingStreamError, RecordingError
from phri_analysis.io import read_recording
from phri_analysis.io.events import event_value, is_event_type, string_event
from phri_analysis.io.writers import ros_typestore

T0 = 1_700_000_000_000_000_000
K = 6  # events: start, stop, three times
LOG_LAG_NS = 777  # log time after the header stamp: tells which one stamped a sample
START_STOP = np.tile([1.0, -1.0], K // 2)
STRINGS = ["start", "STOP", "Trial_Start", "end of trial 2", " Begin ", "stop"]


@pytest.mark.parametrize(
    ("text", "event"),
    [
        ("start", 1.0),
        ("STOP", -1.0),
        ("trial_start", 1.0),
        ("Stop trial 3", -1.0),
        ("begin", 1.0),
        ("END", -1.0),
        ("on", 1.0),
        ("off", -1.0),
        ("1", 1.0),
        ("0", -1.0),
        ("-1", -1.0),
        ("pause", 0.0),
        ("start stop", 0.0),
        ("restart", 0.0),  # a word that contains start is not start
        ("", 0.0),
    ],
)
def test_string_markers(text: str, event: float) -> None:
    assert string_event(text) == event


def test_numbers_above_zero_start() -> None:
    T = ros_typestore(ros1=False).types
    for t, start, stop in [
        ("std_msgs/msg/Int8", 1, -1),
        ("std_msgs/msg/UInt8", 1, 0),
        ("std_msgs/msg/Int32", 3, 0),
        ("std_msgs/msg/Bool", True, False),
    ]:
        assert event_value(t, T[t](data=start)) == (0, 1.0)
        assert event_value(t, T[t](data=stop)) == (0, -1.0)
    assert is_event_type("std_msgs/Empty")
    assert not is_event_type("geometry_msgs/msg/PoseStamped")


def _marker_messages(*, ros1: bool) -> list[tuple[str, str, int, Any]]:
    """(topic, type, log ns, message) of one marker topic per type, K events each."""
    T = ros_typestore(ros1=ros1).types

    def time(ns: int) -> Any:
        return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    out = []
    for k in range(K):
        st = T0 + k * 10**9
        log = st + LOG_LAG_NS
        start = k % 2 == 0
        hdr = T["std_msgs/msg/Header"](**({"seq": k} if ros1 else {}), stamp=time(st), frame_id="")
        tmsg = T["std_msgs/msg/Time"](data=time(st)) if ros1 else time(st)
        ttype = "std_msgs/msg/Time" if ros1 else "builtin_interfaces/msg/Time"
        out += [
            ("/m/int8", "std_msgs/msg/Int8", log, T["std_msgs/msg/Int8"](data=1 if start else -1)),
            ("/m/uint8", "std_msgs/msg/UInt8", log, T["std_msgs/msg/UInt8"](data=int(start))),
            ("/m/bool", "std_msgs/msg/Bool", log, T["std_msgs/msg/Bool"](data=start)),
            ("/m/string", "std_msgs/msg/String", log, T["std_msgs/msg/String"](data=STRINGS[k])),
            ("/m/empty", "std_msgs/msg/Empty", log, T["std_msgs/msg/Empty"]()),
            ("/m/header", "std_msgs/msg/Header", log, hdr),
            ("/m/time", ttype, log, tmsg),
        ]
    pause = T["std_msgs/msg/String"](data="pause")
    return [*out, ("/m/string", "std_msgs/msg/String", T0 + K * 10**9, pause)]


def _write(path: Path, container: str) -> Path:
    ros1 = container == "bag"
    ts = ros_typestore(ros1=ros1)
    msgs = _marker_messages(ros1=ros1)
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    if container == "mcap":
        from mcap.writer import Writer

        with path.open("wb") as fh:
            w = Writer(fh)
            w.start("ros2", "test")
            chans: dict[str, int] = {}
            for topic, t, log, m in msgs:
                if topic not in chans:
                    text = ts.generate_msgdef(t, ros_version=2)[0].encode()
                    chans[topic] = w.register_channel(
                        topic, "cdr", w.register_schema(t, "ros2msg", text)
                    )
                w.add_message(chans[topic], log, bytes(ser(m, t)), log)
            w.finish()
        return path
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import Writer as Writer2

    writer = Writer1(path) if ros1 else Writer2(path, version=8)
    with writer:
        conns: dict[str, Any] = {}
        for topic, t, log, m in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, t, typestore=ts)
            writer.write(conns[topic], log, bytes(ser(m, t)))
    return path


@pytest.fixture(scope="module", params=["mcap", "db3", "bag"])
def marker_file(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    c = str(request.param)
    name = {"mcap": "m.mcap", "db3": "m2", "bag": "m.bag"}[c]
    return _write(tmp_path_factory.mktemp(c) / name, c)


TOPICS = ("/m/int8", "m/uint8", "/m/bool", "m/string", "/m/empty", "/m/header", "m/time")


def test_every_marker_type_reads_as_events(marker_file: Path) -> None:
    rec = read_recording(marker_file, require=(), events=TOPICS)
    header_stamps = T0 + np.arange(K, dtype=np.int64) * 10**9
    for topic in TOPICS:
        st = rec[topic.lstrip("/")]  # named by the topic without its leading slash
        assert (st.kind, st.columns) == ("other", ("event",))
        ev = st.values[:, 0]
        if topic.endswith("string"):
            np.testing.assert_array_equal(ev, [*START_STOP, 0.0])  # "pause": neither
            continue
        np.testing.assert_array_equal(ev, START_STOP)
        own = topic.endswith(("header", "time"))
        np.testing.assert_array_equal(st.stamp_ns, header_stamps + (0 if own else LOG_LAG_NS))
        assert st.stamp_source == ("header" if own else "log")
    assert any(
        "int8: std_msgs/Int8 has no header; stamps are the log time" in w for w in rec.warnings
    )
    assert any("1 of 7 marker messages are neither start nor stop" in w for w in rec.warnings)
    assert not any("/m/header" in w and "no header" in w for w in rec.warnings)


def test_an_unknown_marker_topic_names_the_file_and_the_closest(marker_file: Path) -> None:
    with pytest.raises(MissingStreamError) as err:
        read_recording(marker_file, require=(), events=("/m/strnig",))
    text = str(err.value)
    assert text.startswith(f"{marker_file.name}: marker topic /m/strnig not found")
    assert "closest topics present: /m/string (std_msgs/msg/String)" in text


def test_a_marker_topic_of_another_type_is_an_error(tmp_path: Path) -> None:
    from phri_analysis.simulate.session import simulate_session

    rec = simulate_session(
        rng=np.random.default_rng(1), n_trials=1, trial_s=0.5, rest_s=0.5, lead_s=0.2
    ).recording
    from phri_analysis.io import write_recording

    path = write_recording(rec, tmp_path / "s.mcap", fmt="mcap")
    with pytest.raises(RecordingError, match=r"/ft/robot has type geometry_msgs/msg/Wrench"):
        read_recording(path, events=("ft/robot",))
    # the session's own marker stream, written as std_msgs/Int8, reads back
    back = read_recording(path, events=("events/trial",))["events/trial"]
    np.testing.assert_array_equal(back.stamp_ns, rec["events/trial"].stamp_ns)
    np.testing.assert_array_equal(back.values, rec["events/trial"].values)


def test_phri_info_points_a_marker_topic_to_split(marker_file: Path) -> None:
    from phri_analysis.io import inspect_recording

    notes = {t.topic: t.note for t in inspect_recording(marker_file).topics}
    assert notes["/m/empty"] == notes["/m/string"] == "a marker type: phri split --markers TOPIC"
