"""Shared by the ROS importers and writers: topic <-> stream, decoding, assembly.

Stream names and topics follow docs/RECORDING_FORMAT.md: ``ft_robot``, ``ft_human``,
``robot_pose``, ``robot_twist_cmd`` from ``config.streams``; every
``/qualisys/<body>/pose`` topic is the stream ``mocap/<body>``; a
``tf2_msgs/TFMessage`` topic gives one pose stream per
``config.streams.tf_child_frames`` entry.

Repairs are bounded and reported (decided here, documented in
:func:`assemble`): samples are sorted by stamp when a few are out of order,
exact duplicates are dropped; more than :data:`MAX_REPAIR_FRACTION` of
the samples needing either is an error.  NaN rows are kept (NaN is phri's
"missing" marker, e.g. a mocap dropout) and counted in a warning.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import TrialConfig
from phri_analysis.errors import FormatError, MissingStreamError, RecordingError
from phri_analysis.io._cdr import FIXED_TYPES, decode_block, normalize_type
from phri_analysis.io.events import (
    EVENT_COLUMNS,
    EVENT_TYPES,
    START_WORDS,
    STOP_WORDS,
    alternates,
    alternating,
    event_stream_name,
    event_value,
    has_stamp,
    is_event_type,
    ros_time_ns,
)
from phri_analysis.recording import KIND_COLUMNS, Recording, Stream, StreamKind

__all__ = [
    "KIND_TYPES",
    "MAX_REPAIR_FRACTION",
    "Accumulator",
    "RepairBudget",
    "StreamParts",
    "StreamRequest",
    "assemble",
    "event_requests",
    "message_values",
    "missing_error",
    "plan_requests",
    "stream_topics",
]

#: Stream names that must be there; a mapping gives each one's role, named in the error.
Required = Sequence[str] | Mapping[str, str]

#: More than this fraction of out-of-order or duplicated samples is an error.
MAX_REPAIR_FRACTION = 0.01

#: Message type written for each stream kind (ROS 2 spelling).
KIND_TYPES: Mapping[str, str] = {
    "wrench": "geometry_msgs/msg/WrenchStamped",
    "pose": "geometry_msgs/msg/PoseStamped",
    "twist": "geometry_msgs/msg/TwistStamped",
}

#: Types accepted per kind when reading.
_READ_KIND = {
    "geometry_msgs/msg/WrenchStamped": "wrench",
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/msg/TransformStamped": "pose",
    "nav_msgs/msg/Odometry": "pose",
    "geometry_msgs/msg/TwistStamped": "twist",
    # header-less: stamped with the log time, and said so (assemble)
    "geometry_msgs/msg/Pose": "pose",
    "sensor_msgs/msg/JointState": "joints",
}
_POSE = "geometry_msgs/msg/Pose"
_JOINT_STATE = "sensor_msgs/msg/JointState"
#: TF topics read edge by edge for ``[pose] source = "tf"``: stream ``tf:<parent>-><child>``.
TF_TOPICS: Mapping[str, str] = {"/tf": "tf", "/tf_static": "tf_static"}
#: Stream name of the joint positions for ``[pose] source = "joints"``.
JOINTS_STREAM = "joint_states"


def tf_edge_name(prefix: str, parent: str, child: str) -> str:
    """Stream name of one TF edge: ``tf:base_link->tool0`` (``tf_static:`` for /tf_static)."""
    return f"{prefix}:{parent.lstrip('/')}->{child.lstrip('/')}"


def parse_tf_edge_name(name: str) -> tuple[bool, str, str] | None:
    """(static, parent, child) of a TF edge stream name, else None."""
    prefix, sep, rest = name.partition(":")
    if not sep or prefix not in TF_TOPICS.values() or "->" not in rest:
        return None
    parent, _, child = rest.partition("->")
    return prefix == "tf_static", parent, child


_TF_TYPES = {"tf2_msgs/msg/TFMessage", "tf/msg/tfMessage"}
_MOCAP_RE = re.compile(r"^/?qualisys/([^/]+)/pose$")

#: Stream kind each role holds (the closest-topic hint lists topics of this kind first).
ROLE_KINDS: Mapping[str, str] = {
    "ft_robot": "wrench",
    "ft_human": "wrench",
    "robot_pose": "pose",
    "robot_twist_cmd": "twist",
}

#: Frame each stream carries in a Recording (docs/MATH.md frame names).
_DEFAULT_FRAMES = {"ft_robot": "s_r", "ft_human": "s_h"}


def default_frame(name: str) -> str:
    """The phri frame of a stream read from a ROS file (``s_r``, ``s_h``, ``s_wrist``, ``w``)."""
    if name in _DEFAULT_FRAMES:
        return _DEFAULT_FRAMES[name]
    return f"s_{name[3:]}" if name.startswith("ft_") and len(name) > 3 else "w"


def _body_of(topic: str) -> str | None:
    m = _MOCAP_RE.match(topic)
    return m.group(1) if m else None


def match_topic(wanted: str, topics: Iterable[str]) -> str | None:
    """The topic of ``topics`` that the configured ``wanted`` names, or None.

    The same name wins; else the one that differs only by the leading slash
    (ROS 1 bags may hold ``pose_data_stamped``, a config ``/pose_data_stamped``).
    """
    present = sorted(set(topics))
    if wanted in present:
        return wanted
    bare = wanted.lstrip("/")
    return next((t for t in present if t.lstrip("/") == bare), None)


def closest_topics(
    wanted: str,
    topics: Mapping[str, str],
    *,
    kind: str | None = None,
    n: int = 3,
    prefer: Callable[[str], bool] | None = None,
) -> str:
    """``topic (type)`` of the ``n`` topics nearest ``wanted``, those of ``kind`` first.

    topics : topic -> message type of the recording; ``(none)`` when empty;
    prefer : instead of ``kind``, whether a message type goes first.
    """
    import difflib

    if not topics:
        return "(none)"
    bare = wanted.lstrip("/")

    def rank(t: str) -> tuple[int, float, str]:
        if prefer is not None:
            same_kind = prefer(topics[t])
        else:
            same_kind = (
                kind is not None and kind_of_type(topics[t]) == kind and not is_tf(topics[t])
            )
        ratio = difflib.SequenceMatcher(None, bare, t.lstrip("/")).ratio()
        return (0 if same_kind else 1, -ratio, t)

    best = sorted(topics, key=rank)[:n]
    return ", ".join(f"{t} ({normalize_type(topics[t])})" for t in best)


def stream_topics(config: TrialConfig) -> dict[str, str]:
    """Stream name -> topic for the configured streams (not the extra mocap bodies).

    The F/T sensors of ``[ft_sensors]`` (every setup, docs/MATH.md "Setups")
    come with their own topics.
    """
    s = config.streams
    body = _body_of(s.mocap_human) or "human"
    out = {
        "ft_robot": s.ft_robot,
        "ft_human": s.ft_human,
        "robot_pose": s.robot_pose,
        f"mocap/{body}": s.mocap_human,
        "robot_twist_cmd": s.robot_twist_cmd,
    }
    out.update({sensor.name: sensor.topic for sensor in config.ft_sensors})
    return out


def topic_for_stream(name: str, config: TrialConfig) -> str:
    """Topic a writer uses for stream ``name``."""
    topics = stream_topics(config)
    if name in topics:
        return topics[name]
    if name.startswith("mocap/") and "/" not in name[6:] and name[6:]:
        return f"/qualisys/{name[6:]}/pose"
    msg = f"stream {name!r} has no topic: expected one of {', '.join(topics)} or mocap/<body>"
    raise RecordingError(msg)


@dataclass(frozen=True)
class StreamRequest:
    """One stream to read: from ``topic``, optionally a TF child frame."""

    name: str
    topic: str
    child_frame: str | None = None
    #: read under the topic's own name (no role maps it)
    extra: bool = False
    #: a marker topic read as an event stream (:mod:`phri_analysis.io.events`)
    event: bool = False


def plan_requests(
    topics: Mapping[str, str], config: TrialConfig, *, extras: bool = False
) -> tuple[list[StreamRequest], list[str]]:
    """Which streams to read from a file whose topics -> types are ``topics``.

    Configured topics match with or without their leading slash
    (:func:`match_topic`).  With ``extras``, every other topic of a readable
    non-TF type is read too, as a stream named by the topic without its
    leading slash.  Returns the requests and the names of configured streams
    whose topic is absent (for the missing-stream error).
    """
    reqs: list[StreamRequest] = []
    absent: list[str] = []
    tf_frames = dict(config.streams.tf_child_frames)
    for name, wanted in stream_topics(config).items():
        topic = match_topic(wanted, topics)
        if topic is None:
            if name not in tf_frames:
                absent.append(name)
            continue
        t = normalize_type(topics[topic])
        if t in _TF_TYPES:
            child = tf_frames.get(name)
            if child is None:
                absent.append(name)
                continue
            reqs.append(StreamRequest(name, topic, child))
        else:
            reqs.append(StreamRequest(name, topic))
    have = {r.name for r in reqs}
    for topic in sorted(topics):
        body = _body_of(topic)
        if body is not None and f"mocap/{body}" not in have:
            reqs.append(StreamRequest(f"mocap/{body}", topic))
            have.add(f"mocap/{body}")
    # TF child frames for streams not given (or not found) as a topic: /tf, /tf_static
    for name, child in tf_frames.items():
        if name in have:
            continue
        for tf_topic in ("/tf", "/tf_static"):
            found = match_topic(tf_topic, topics)
            if found is not None and normalize_type(topics[found]) in _TF_TYPES:
                reqs.append(StreamRequest(name, found, child))
        if any(r.name == name for r in reqs):
            have.add(name)
            if name in absent:
                absent.remove(name)
    reqs += _pose_source_requests(topics, config)
    if extras:
        reqs.extend(_extra_requests(topics, reqs))
    return reqs, absent


def _extra_requests(
    topics: Mapping[str, str], taken: Sequence[StreamRequest]
) -> list[StreamRequest]:
    """Unmapped topics of a readable, non-TF type, each under its own name."""
    used = {r.topic for r in taken}
    names = {r.name for r in taken}
    out = []
    for topic in sorted(topics):
        if topic in used or is_tf(topics[topic]) or kind_of_type(topics[topic]) is None:
            continue
        name = topic.lstrip("/") or topic
        if name in names:
            continue  # a role of that name is read from another topic
        names.add(name)
        out.append(StreamRequest(name, topic, extra=True))
    return out


def pose_source_topics(config: TrialConfig) -> set[str]:
    """Topics the ``[pose]`` source reads besides ``[streams]``: /tf + /tf_static or joints."""
    if config.pose.source == "tf":
        return set(TF_TOPICS)
    if config.pose.source == "joints":
        return {config.pose.topic or "/joint_states"}
    return set()


def _pose_source_requests(topics: Mapping[str, str], config: TrialConfig) -> list[StreamRequest]:
    """Every TF edge (``[pose] source = "tf"``) or the JointState topic (``joints``)."""
    out = []
    if config.pose.source == "tf":
        for wanted, prefix in TF_TOPICS.items():
            found = match_topic(wanted, topics)
            if found is not None and normalize_type(topics[found]) in _TF_TYPES:
                out.append(StreamRequest(prefix, found, "*"))
    elif config.pose.source == "joints":
        found = match_topic(config.pose.topic or "/joint_states", topics)
        if found is not None:
            out.append(StreamRequest(JOINTS_STREAM, found))
    return out


def kind_of_type(msgtype: str) -> str | None:
    """Stream kind read from a message type, ``pose`` for TF; None if not readable."""
    t = normalize_type(msgtype)
    if t in _TF_TYPES:
        return "pose"
    return _READ_KIND.get(t)


def is_tf(msgtype: str) -> bool:
    """Whether ``msgtype`` is a TF message (several transforms per message)."""
    return normalize_type(msgtype) in _TF_TYPES


def _stamp(header: Any) -> int:
    return ros_time_ns(header.stamp)


def _v3(v: Any) -> list[float]:
    return [float(v.x), float(v.y), float(v.z)]


def _q(q: Any) -> list[float]:
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


def message_values(msgtype: str, msg: Any) -> tuple[int, list[float], str, str | None]:
    """(stamp ns, values, frame_id, child_frame_id) of one deserialized message.

    A header-less ``geometry_msgs/Pose`` has stamp 0 (the log time replaces it).
    """
    t = normalize_type(msgtype)
    if t == _POSE:
        return 0, _v3(msg.position) + _q(msg.orientation), "", None
    if t == _JOINT_STATE:
        return _stamp(msg.header), [float(x) for x in msg.position], str(msg.header.frame_id), None
    stamp = _stamp(msg.header)
    frame = str(msg.header.frame_id)
    if t == "geometry_msgs/msg/WrenchStamped":
        return stamp, _v3(msg.wrench.force) + _v3(msg.wrench.torque), frame, None
    if t == "geometry_msgs/msg/PoseStamped":
        return stamp, _v3(msg.pose.position) + _q(msg.pose.orientation), frame, None
    if t == "geometry_msgs/msg/TwistStamped":
        return stamp, _v3(msg.twist.linear) + _v3(msg.twist.angular), frame, None
    if t == "geometry_msgs/msg/TransformStamped":
        tr = msg.transform
        return stamp, _v3(tr.translation) + _q(tr.rotation), frame, str(msg.child_frame_id)
    if t == "nav_msgs/msg/Odometry":
        p = msg.pose.pose
        return stamp, _v3(p.position) + _q(p.orientation), frame, str(msg.child_frame_id)
    msg_ = f"message type {msgtype} is not a stream type"
    raise RecordingError(msg_)


@dataclass
class StreamParts:
    """Decoded samples of one stream: log times, header stamps (ns), values (N, K)."""

    log: list[NDArray[np.int64]] = field(default_factory=list)
    stamp: list[NDArray[np.int64]] = field(default_factory=list)
    values: list[NDArray[np.float64]] = field(default_factory=list)
    frame_ids: set[str] = field(default_factory=set)


class Accumulator:
    """Collects decoded samples per stream, from fast blocks or single messages."""

    def __init__(self, requests: Sequence[StreamRequest], source: str) -> None:
        self.requests = list(requests)
        self.source = source
        self.by_topic: dict[str, list[StreamRequest]] = {}
        for r in self.requests:
            self.by_topic.setdefault(r.topic, []).append(r)
        self.parts: dict[str, StreamParts] = {r.name: StreamParts() for r in self.requests}
        self.kinds: dict[str, str] = {}
        self.types: dict[str, str] = {}
        self.warnings: list[str] = []
        self._pending: dict[str, list[tuple[int, int, list[float]]]] = {}
        #: TF edge stream name -> its topic (requests with child frame ``*``)
        self.edges: dict[str, str] = {}
        #: joint names of JointState streams (columns), from the first message
        self.joint_names: dict[str, tuple[str, ...]] = {}

    def set_type(self, topic: str, msgtype: str) -> None:
        """Check ``topic``'s type is readable as the requested streams."""
        for r in self.by_topic.get(topic, []):
            kind = "other" if r.event else kind_of_type(msgtype)
            if kind is None:
                readable = ", ".join(sorted({*FIXED_TYPES, *_READ_KIND, "tf2_msgs/msg/TFMessage"}))
                msg = (
                    f"{self.source}: topic {topic} (stream {r.name}) has type {msgtype}, "
                    f"which phri cannot read as a stream; readable types: {readable}"
                )
                raise RecordingError(msg)
            t = (
                "tf2_msgs/msg/TFMessage"
                if is_tf(msgtype) and not r.event
                else normalize_type(msgtype)
            )
            if r.name in self.kinds and self.types.get(r.name) != t:
                msg = (
                    f"{self.source}: stream {r.name} (topic {topic}) has connections of "
                    f"different types ({self.types[r.name]}, {t})"
                )
                raise RecordingError(msg)
            self.kinds[r.name] = kind
            self.types[r.name] = t

    def wants(self, topic: str) -> bool:
        """Whether any request reads ``topic``."""
        return topic in self.by_topic

    def add_block(
        self,
        topic: str,
        msgtype: str,
        log_ns: NDArray[np.int64],
        rows: NDArray[np.uint8],
        *,
        ros1: bool,
        deserialize: Callable[[bytes], Any],
    ) -> None:
        """Payload rows (N, L) of one length; fast decode, else one by one."""
        reqs = self.by_topic.get(topic, [])
        if not reqs or len(log_ns) == 0:
            return
        if not is_tf(msgtype):
            dec = decode_block(msgtype, rows, ros1=ros1)
            if dec is not None:
                for r in reqs:
                    if r.child_frame is not None:
                        continue
                    p = self.parts[r.name]
                    p.log.append(np.asarray(log_ns, np.int64))
                    p.stamp.append(dec.stamp_ns)
                    p.values.append(dec.values)
                    p.frame_ids.add(dec.frame_id)
                return
        elif len(log_ns) > 1:
            tf = decode_tf_block(rows, deserialize, ros1=ros1)
            if tf is not None:
                for parent, child, stamp_ns, values in tf:
                    self._tf_columns(reqs, log_ns, parent, child, stamp_ns, values)
                return
        for i in range(len(log_ns)):
            self.add_message(topic, msgtype, int(log_ns[i]), deserialize(rows[i].tobytes()))

    def _tf_columns(
        self,
        reqs: Sequence[StreamRequest],
        log_ns: NDArray[np.int64],
        parent: str,
        child: str,
        stamp_ns: NDArray[np.int64],
        values: NDArray[np.float64],
    ) -> None:
        """One transform's samples of a TF block into the streams that want it."""
        for r in reqs:
            if r.child_frame == "*":
                name, frame = self._edge_name(r, parent, child), parent.lstrip("/")
            elif r.child_frame is not None and r.child_frame.lstrip("/") == child.lstrip("/"):
                name, frame = r.name, parent
            else:
                continue
            p = self.parts[name]
            p.log.append(np.asarray(log_ns, np.int64))
            p.stamp.append(stamp_ns)
            p.values.append(values)
            p.frame_ids.add(frame)

    def add_message(self, topic: str, msgtype: str, log_ns: int, msg: Any) -> None:
        """One deserialized message (the slow path and TF)."""
        reqs = self.by_topic.get(topic, [])
        if not reqs:
            return
        self._log_ns = log_ns
        if reqs[0].event:  # a marker topic is read only as events
            stamp, event = event_value(msgtype, msg)
            for r in reqs:
                self._one(r.name, log_ns, stamp, [event], "")
            return
        if is_tf(msgtype):
            for tr in msg.transforms:
                child = str(tr.child_frame_id).lstrip("/")
                for r in reqs:
                    if r.child_frame == "*":
                        self._edge(r, tr)
                    elif r.child_frame is not None and r.child_frame.lstrip("/") == child:
                        st, vals, frame, _ = message_values(
                            "geometry_msgs/msg/TransformStamped", tr
                        )
                        self._one(r.name, log_ns, st, vals, frame)
            return
        st, vals, frame, _ = message_values(msgtype, msg)
        for r in reqs:
            if normalize_type(msgtype) == _JOINT_STATE:
                vals = self._joint_order(r.name, topic, [str(n) for n in msg.name], vals)
            self._one(r.name, log_ns, st, vals, frame)

    def _edge(self, r: StreamRequest, tr: Any) -> None:
        """One transform of a TF message into its edge's stream (created on first sight)."""
        st, vals, parent, _ = message_values("geometry_msgs/msg/TransformStamped", tr)
        name = self._edge_name(r, parent, str(tr.child_frame_id))
        self._one(name, self._log_ns, st, vals, parent.lstrip("/"))

    def _edge_name(self, r: StreamRequest, parent: str, child: str) -> str:
        """The edge's stream name, its parts created on first sight."""
        name = tf_edge_name(r.name, parent, child)
        if name not in self.parts:
            self.parts[name] = StreamParts()
            self.kinds[name] = "pose"
            self.types[name] = "tf2_msgs/msg/TFMessage"
            self.edges[name] = r.topic
        return name

    def _joint_order(
        self, name: str, topic: str, names: list[str], vals: list[float]
    ) -> list[float]:
        """Positions in the first message's joint order; other joint sets are an error."""
        first = self.joint_names.setdefault(name, tuple(names))
        if len(vals) != len(names):
            msg = (
                f"{self.source}: {topic}: a JointState with {len(names)} names but "
                f"{len(vals)} positions"
            )
            raise RecordingError(msg)
        if tuple(names) == first:
            return vals
        if sorted(names) != sorted(first):
            msg = (
                f"{self.source}: {topic}: the JointState joint names change from "
                f"{', '.join(first)} to {', '.join(names)}"
            )
            raise RecordingError(msg)
        by_name = dict(zip(names, vals, strict=True))
        return [by_name[n] for n in first]

    def _one(self, name: str, log_ns: int, stamp: int, vals: list[float], frame: str) -> None:
        self.parts[name].frame_ids.add(frame)
        self._pending.setdefault(name, []).append((log_ns, stamp, vals))
        if len(self._pending[name]) >= 65536:
            self._flush(name)

    def _flush(self, name: str) -> None:
        items = self._pending.pop(name, [])
        if not items:
            return
        p = self.parts[name]
        p.log.append(np.array([a for a, _, _ in items], dtype=np.int64))
        p.stamp.append(np.array([b for _, b, _ in items], dtype=np.int64))
        p.values.append(np.array([c for _, _, c in items], dtype=np.float64))

    def take_parts(self, *, join: bool = True) -> dict[str, StreamParts]:
        """The samples decoded since the last call, per stream (in arrival order; one
        array each when ``join``); forgotten here (the frame ids seen are kept)."""
        for name in list(self._pending):
            self._flush(name)
        out: dict[str, StreamParts] = {}
        for name, p in self.parts.items():
            out[name] = StreamParts(frame_ids=set(p.frame_ids))
            if not join:
                out[name].log, out[name].stamp, out[name].values = p.log, p.stamp, p.values
            elif p.log:
                out[name].log = [np.concatenate(p.log)]
                out[name].stamp = [np.concatenate(p.stamp)]
                out[name].values = [np.concatenate(p.values)]
            p.log, p.stamp, p.values = [], [], []
        return out

    def _event_stream(self, name: str, source: str, p: StreamParts) -> tuple[Stream, list[str]]:
        """A marker topic's samples as an ``event`` stream (value-less types alternate).

        Whole streams only: :func:`phri_analysis.io.mcap.iter_mcap` reads no marker topics.
        """
        t = self.types[name]
        stream, warnings = assemble(
            name=name,
            kind="other",
            log=p.log,
            stamp=p.stamp,
            values=p.values,
            source=source,
            frame="",
            columns=EVENT_COLUMNS,
            headerless="" if has_stamp(t) else t.replace("/msg/", "/"),
        )
        if alternates(t):
            return stream.with_values(values=alternating(len(stream))), warnings
        neither = int(np.count_nonzero(stream.values[:, 0] == 0))
        if neither:
            warnings.append(
                f"{source}: {neither} of {len(stream)} marker messages are neither start nor "
                f"stop (words: {', '.join(sorted(START_WORDS))} / "
                f"{', '.join(sorted(STOP_WORDS))}); ignored"
            )
        return stream, warnings

    def _edge_stream(
        self, name: str, topic: str, p: StreamParts, *, piece: bool = False
    ) -> tuple[Stream, list[str]]:
        """One TF edge as a pose stream in its parent frame (static: its last value)."""
        src = f"{self.source}:{topic}[{name.partition(':')[2]}]"
        log = np.concatenate(p.log).astype(np.int64)
        stamp = np.concatenate(p.stamp).astype(np.int64)
        values = np.concatenate(p.values).astype(np.float64)
        warnings: list[str] = []
        edge = parse_tf_edge_name(name)
        if edge is not None and edge[0]:
            stamp = np.where(stamp == 0, log, stamp)
            stamp, values, warnings = _static_last(stamp, values, src)
            log = stamp
        stream, w = assemble(
            name=name,
            kind="pose",
            log=[log],
            stamp=[stamp],
            values=[values],
            source=src,
            all_nan_error=not piece,
        )
        parent = sorted(p.frame_ids)[0] if p.frame_ids else ""
        return stream.with_values(frame=parent), warnings + w

    def _stream(
        self,
        r: StreamRequest,
        src: str,
        p: StreamParts,
        piece: bool,
        budget: RepairBudget | None,
    ) -> tuple[Stream, list[str]]:
        """One requested stream (not TF edges or events) assembled from ``p``."""
        return assemble(
            name=r.name,
            kind=self.kinds[r.name],
            log=p.log,
            stamp=p.stamp,
            values=p.values,
            source=src,
            frame=sorted(p.frame_ids)[0] if r.extra and p.frame_ids else None,
            columns=self.joint_names.get(r.name),
            headerless="geometry_msgs/Pose" if self.types.get(r.name) == _POSE else "",
            all_nan_error=not piece,
            budget=budget,
        )

    def finish(
        self,
        config: TrialConfig,
        metadata: Mapping[str, Any],
        *,
        parts: Mapping[str, StreamParts] | None = None,
        piece: bool = False,
        budgets: Mapping[str, RepairBudget] | None = None,
    ) -> Recording:
        """All requested streams that got a type, assembled (see :func:`assemble`).

        parts : the samples (from :meth:`take_parts`) instead of all that were added;
        piece : they are one piece of the file: a stream all NaN is no error
        budgets : the repairs of each whole stream so far (see :func:`assemble`)
        """
        for name in list(self._pending):
            self._flush(name)
        parts = self.parts if parts is None else parts
        streams: dict[str, Stream] = {}
        warnings = list(self.warnings)
        frame_ids: dict[str, str] = {}
        for r in self.requests:
            if r.name in streams or r.name not in self.kinds or r.child_frame == "*":
                continue
            p = parts.get(r.name, StreamParts())
            if r.child_frame is not None and not any(len(x) for x in p.stamp):
                continue  # no transform with this child frame: the stream is absent
            src = f"{self.source}:{r.topic}" + (f"[{r.child_frame}]" if r.child_frame else "")
            if r.event:
                streams[r.name], w = self._event_stream(r.name, src, p)
                warnings.extend(w)
                continue
            streams[r.name], w = self._stream(r, src, p, piece, (budgets or {}).get(r.name))
            warnings.extend(w)
            if p.frame_ids:
                frame_ids[r.name] = sorted(p.frame_ids)[0]
                if len(p.frame_ids) > 1:
                    warnings.append(
                        f"{src}: header.frame_id varies ({', '.join(sorted(p.frame_ids))})"
                    )
        for name, topic in self.edges.items():
            if name not in parts:
                continue
            stream, w = self._edge_stream(name, topic, parts[name], piece=piece)
            streams[name] = stream
            warnings.extend(w)
        meta = dict(metadata)
        meta["warnings"] = [*meta.get("warnings", []), *warnings]
        meta["ros_frame_ids"] = frame_ids
        meta.setdefault("config", config.to_dict())
        return Recording(streams, meta)


def decode_tf_block(
    rows: NDArray[np.uint8], deserialize: Callable[[bytes], Any], *, ros1: bool
) -> list[tuple[str, str, NDArray[np.int64], NDArray[np.float64]]] | None:
    """TF messages of one length decoded with numpy when they share one layout, else None.

    The first message is deserialized; each transform's stamp and seven doubles
    are located in its bytes, and every other row must equal it outside those
    fields (the same frames, in the same order: one layout), so their values
    are read at the same offsets.  Anything else (big-endian CDR, frames that
    change) returns None and goes the per-message way.  Returns (parent,
    child, stamp_ns (N,), values (N, 7)) per transform.
    """
    row0 = rows[0].tobytes()
    try:
        transforms = list(deserialize(row0).transforms)
    except RecordingError:
        return None
    mask = np.ones(rows.shape[1], dtype=bool)
    fields = []
    start = 0
    for tr in transforms:
        st, vals, parent, _ = message_values("geometry_msgs/msg/TransformStamped", tr)
        v_off = row0.find(np.asarray(vals, "<f8").tobytes(), start)
        sec, nsec = divmod(st, 1_000_000_000)
        if v_off < 0 or not -(2**31) <= sec < 2**31:
            return None
        s_off = row0.rfind(
            np.array([sec], "<i4").tobytes() + np.array([nsec], "<u4").tobytes(), start, v_off
        )
        if s_off < 0:
            return None
        mask[s_off : s_off + 8] = False
        mask[v_off : v_off + 56] = False
        if ros1:
            mask[max(s_off - 4, 0) : s_off] = False  # the header's seq counts up
        fields.append((parent, str(tr.child_frame_id), s_off, v_off))
        start = v_off + 56
    if not fields or not np.array_equal(
        rows[:, mask], np.broadcast_to(rows[0, mask], rows[:, mask].shape)
    ):
        return None
    out = []
    for parent, child, s_off, v_off in fields:
        sec_a = np.ascontiguousarray(rows[:, s_off : s_off + 4]).view("<i4")[:, 0].astype(np.int64)
        nsec_a = np.ascontiguousarray(rows[:, s_off + 4 : s_off + 8]).view("<u4")[:, 0]
        values = np.ascontiguousarray(rows[:, v_off : v_off + 56]).view("<f8").astype(np.float64)
        out.append((parent, child, sec_a * 1_000_000_000 + nsec_a.astype(np.int64), values))
    return out


def _static_last(
    stamp: NDArray[np.int64], values: NDArray[np.float64], source: str
) -> tuple[NDArray[np.int64], NDArray[np.float64], list[str]]:
    """A static transform is one value: the last published (republished copies are common)."""
    if len(values) > 1 and not np.all(values == values[-1]):
        changed = f"{source}: the static transform changes; the last is used"
        return stamp[-1:], values[-1:], [changed]
    return stamp[-1:], values[-1:], []


def _joined(parts: list[NDArray[Any]], empty: NDArray[Any]) -> NDArray[Any]:
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts) if parts else empty


@dataclass
class RepairBudget:
    """Repairs of a stream read in pieces: ``n`` samples in all (the bound is a
    fraction of it), samples out of order and duplicates found so far."""

    n: int
    back: int = 0
    dup: int = 0


def assemble(
    *,
    name: str,
    kind: str,
    log: Iterable[NDArray[np.int64]],
    stamp: Iterable[NDArray[np.int64]],
    values: Iterable[NDArray[np.float64]],
    source: str,
    frame: str | None = None,
    columns: Sequence[str] | None = None,
    headerless: str = "",
    all_nan_error: bool = True,
    budget: RepairBudget | None = None,
) -> tuple[Stream, list[str]]:
    """Concatenate decoded parts into a Stream, with the bounded repairs.

    columns : the value columns when the kind has none fixed (JointState names);
    headerless : the type, when it has no header (``geometry_msgs/Pose``): log time, said so;
    all_nan_error : a stream all NaN is an error (not for one piece of a file);
    budget : the repairs of the whole stream when these parts are one piece of it.

    * a zero ``header.stamp`` is replaced by the log time (stamp_source
      ``log`` when every stamp was zero), with a warning;
    * samples are sorted by stamp (stable) and exact duplicates (same stamp,
      same values) dropped, each with a warning, when at most
      :data:`MAX_REPAIR_FRACTION` of the samples need it; beyond that, or
      for duplicated stamps with different values beyond it, RecordingError;
    * NaN rows are kept and counted in a warning.

    ``frame`` overrides the phri frame of a role (:func:`default_frame`); a
    topic read under its own name keeps its ``header.frame_id``.
    """
    cols = tuple(columns) if columns is not None else KIND_COLUMNS[kind]
    k = len(cols)
    # one part is used as it is (the readers' parts are theirs to give away): a
    # 1-hour file's streams are not copied once more
    logs = _joined(list(log), np.zeros(0, np.int64))
    st = _joined(list(stamp), np.zeros(0, np.int64))
    vals = _joined(list(values), np.zeros((0, k)))
    if len(logs) > 1 and np.any(np.diff(logs) < 0):
        # parts come per connection and per payload length: restore arrival order
        by_log = np.argsort(logs, kind="stable")
        logs, st, vals = logs[by_log], st[by_log], vals[by_log]
    st, stamp_source, warnings = _zero_stamps(st, logs, headerless, source)
    budget = RepairBudget(len(st)) if budget is None else budget
    st, vals = _sort_and_dedup(st, vals, source, budget, warnings)
    nan_rows = int(np.count_nonzero(np.isnan(vals).any(axis=1))) if len(vals) else 0
    if nan_rows:
        if nan_rows == len(vals) and all_nan_error:
            msg = f"{source}: every sample of stream {name} is NaN"
            raise RecordingError(msg)
        warnings.append(
            f"{source}: {nan_rows} of {len(vals)} samples contain NaN (kept as missing)"
        )
    stream_kind: StreamKind = kind  # type: ignore[assignment]
    stream = Stream(
        stamp_ns=st,
        values=vals,
        kind=stream_kind,
        columns=cols,
        frame=default_frame(name) if frame is None else frame,
        source=source,
        clock="ros",
        stamp_source=stamp_source,  # type: ignore[arg-type]
    )
    return stream, warnings


def _zero_stamps(
    st: NDArray[np.int64], logs: NDArray[np.int64], headerless: str, source: str
) -> tuple[NDArray[np.int64], str, list[str]]:
    """Stamps with the log time where the header's is zero (or there is no header):
    (stamps, stamp_source, warnings)."""
    if headerless:
        return logs, "log", [f"{source}: {headerless} has no header; stamps are the log time"]
    zero = st == 0
    nz = int(zero.sum())
    if not nz:
        return st, "header", []
    if nz == len(st):
        return logs, "log", [f"{source}: header.stamp is zero in every message; using log time"]
    text = (
        f"{source}: header.stamp is zero in {nz} of {len(st)} messages; using log time for those"
    )
    return np.where(zero, logs, st), "header", [text]


def _sort_and_dedup(
    st: NDArray[np.int64],
    vals: NDArray[np.float64],
    source: str,
    budget: RepairBudget,
    warnings: list[str],
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Sorted by stamp (stable), exact duplicates dropped, within ``budget``."""
    n = len(st)
    if n < 2:
        return st, vals
    back = int(np.count_nonzero(np.diff(st) < 0))
    if back:
        budget.back += back
        if budget.back > MAX_REPAIR_FRACTION * budget.n:
            msg = (
                f"{source}: stamps not monotonic: {budget.back} of {budget.n} samples go "
                f"back in time (more than {MAX_REPAIR_FRACTION:.0%}; refusing to reorder)"
            )
            raise RecordingError(msg)
        order = np.argsort(st, kind="stable")
        st, vals = st[order], vals[order]
        warnings.append(f"{source}: {back} samples out of order; sorted by stamp")
    dup = np.flatnonzero(np.diff(st) == 0) + 1
    if not len(dup):
        return st, vals
    same = np.all(
        (vals[dup] == vals[dup - 1]) | (np.isnan(vals[dup]) & np.isnan(vals[dup - 1])),
        axis=1,
    )
    n_diff = int(np.count_nonzero(~same))
    budget.dup += len(dup)
    if budget.dup > MAX_REPAIR_FRACTION * budget.n or n_diff:
        msg = (
            f"{source}: {budget.dup} duplicated stamps of {budget.n} "
            f"({n_diff} with different values), e.g. {int(st[dup[0]])} ns"
        )
        raise RecordingError(msg)
    keep = np.ones(n, bool)
    keep[dup] = False
    warnings.append(f"{source}: {len(dup)} duplicated messages dropped")
    return st[keep], vals[keep]


def named_streams(config: TrialConfig) -> list[str]:
    """Streams whose topic the config file names, other than the default topic.

    Such a topic must be in the recording (a misspelt topic is an error, never an
    empty stream).  A file that spells out a default (``phri config init``
    output, a simulator's ``to_toml``) does not make an optional role required.
    """
    defaults = stream_topics(TrialConfig())
    topics = stream_topics(config)
    out = [
        n
        for n, t in topics.items()
        if config.is_given("streams", config_key(n)) and t != defaults.get(n)
    ]
    out += [s.name for s in config.ft_sensors if s.topic != defaults.get(s.name)]
    out += [n for n in config.streams.tf_child_frames if n not in out]
    return list(dict.fromkeys(out))


def config_key(name: str) -> str:
    """The ``[streams]`` key of stream ``name`` (``mocap/<body>`` -> ``mocap_human``)."""
    return "mocap_human" if name.startswith("mocap/") else name


def missing_error(
    source: str,
    require: Required,
    recording: Recording | Collection[str],
    config: TrialConfig,
    topics: Iterable[str] | Mapping[str, str],
    *,
    needed_by: str = "",
) -> None:
    """Raise MissingStreamError for the ``require``-d streams that are absent or empty.

    The message names each missing stream and its configured topic, what
    needs it (``needed_by``, e.g. ``"needed by estimate (...)"``), the
    closest topics present with their types (:func:`closest_topics`) and
    every topic present.
    """
    if isinstance(recording, Recording):
        missing = [r for r in require if r not in recording.streams or not len(recording[r])]
    else:  # the names of the streams there (with samples)
        missing = [r for r in require if r not in recording]
    if not missing:
        return
    types = dict(topics) if isinstance(topics, Mapping) else dict.fromkeys(topics, "?")
    roles = require if isinstance(require, Mapping) else None
    raise MissingStreamError(
        missing_message(source, missing, config, types, needed_by=needed_by, roles=roles)
    )


def missing_message(
    source: str,
    missing: Sequence[str],
    config: TrialConfig,
    topics: Mapping[str, str],
    *,
    needed_by: str = "",
    roles: Mapping[str, str] | None = None,
) -> str:
    """The text of the missing-stream error (see :func:`missing_error`).

    roles : stream name -> its role (``F/T sensor ft_wrist (topic /wrist/ft)``),
    named instead of the bare topic.
    """
    names = stream_topics(config)
    tf = dict(config.streams.tf_child_frames)
    what = []
    for m in missing:
        topic = names.get(m, m)
        if roles and m in roles:
            what.append(roles[m])
        else:
            what.append(f"topic {topic} (child frame {tf[m]})" if m in tf else f"topic {topic}")
    first = missing[0]
    kind = ROLE_KINDS.get(first, "wrench" if first.startswith("ft_") else None)
    closest = closest_topics(names.get(first, first), topics, kind=kind)
    listed = sorted(topics)
    present = ", ".join(listed[:12]) + (
        f" ... ({len(listed) - 12} more)" if len(listed) > 12 else ""
    )
    why = f", {needed_by}" if needed_by else ""
    return (
        f"{source}: {'; '.join(what)} not found (stream {', '.join(missing)}){why}; "
        f"closest topics present: {closest}; topics present: {present or '(none)'}"
    )


# ---------------------------------------------------------------- the driver


@dataclass(frozen=True)
class Conn:
    """One connection (ROS) or channel (MCAP) of a recording file.

    encoding : ``cdr``, ``ros1``, ``json`` or what the file says
    msgdef_format : ``msg``, ``idl``, ``jsonschema`` or ``""`` (none embedded)
    """

    key: Any
    topic: str
    msgtype: str
    encoding: str
    msgdef: str = ""
    msgdef_format: str = ""
    count: int = 0


Blocks = Callable[[Sequence[Conn]], Iterable[tuple[Conn, NDArray[np.int64], NDArray[np.uint8]]]]


class _AttrView:
    """Attribute access over JSON-decoded dicts (``msg.header.stamp.sec``)."""

    def __init__(self, data: Mapping[str, Any]) -> None:
        self._data = data

    def __getattr__(self, key: str) -> Any:
        try:
            value = self._data[key]
        except KeyError:
            raise AttributeError(key) from None
        return _wrap(value)


def _wrap(value: Any) -> Any:
    if isinstance(value, Mapping):
        return _AttrView(value)
    if isinstance(value, list):
        return [_wrap(v) for v in value]
    return value


def make_deserializer(conn: Conn, source: str) -> Callable[[bytes], Any]:
    """Per-message deserializer of ``conn`` (the slow path), typestore from the file."""
    import json

    if conn.encoding == "json":

        def from_json(raw: bytes) -> Any:
            try:
                return _wrap(json.loads(raw))
            except (ValueError, RecursionError) as err:  # JSONDecodeError, UnicodeDecodeError
                msg = f"{source}: topic {conn.topic}: a message is not valid JSON: {err}"
                raise RecordingError(msg) from None

        return from_json
    ros1 = conn.encoding == "ros1"
    msgtype = conn.msgtype if "/msg/" in conn.msgtype else normalize_type(conn.msgtype)
    # building a typestore costs ~0.5 s; connections with one definition share one
    key = (ros1, msgtype, conn.msgdef, conn.msgdef_format)
    ts = _TYPESTORES.get(key)
    if ts is None:
        ts = _typestore(conn, source, ros1, msgtype)
        _TYPESTORES[key] = ts

    def deser(raw: bytes) -> Any:
        try:
            return ts.deserialize_ros1(raw, msgtype) if ros1 else ts.deserialize_cdr(raw, msgtype)
        except Exception as err:
            msg = f"{source}: cannot deserialize a {conn.msgtype} message on {conn.topic}: {err}"
            raise RecordingError(msg) from err

    return deser


#: Typestores by (ros1, type, definition, format): one per message definition seen.
_TYPESTORES: dict[tuple[bool, str, str, str], Any] = {}


def _typestore(conn: Conn, source: str, ros1: bool, msgtype: str) -> Any:
    """rosbags typestore with the defaults and ``conn``'s embedded definition."""
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    base = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    ts = get_typestore(Stores.EMPTY)
    types = dict(base.fielddefs)
    if conn.msgdef:
        try:
            if conn.msgdef_format == "idl":
                sep = "=" * 80 + "\n"
                parts = (
                    conn.msgdef.split(sep)[1:] if conn.msgdef.startswith(sep) else [conn.msgdef]
                )
                for part in parts:
                    body = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
                    types.update(get_types_from_idl(body))
            else:
                types.update(get_types_from_msg(conn.msgdef, msgtype))
        except Exception as err:
            msg = f"{source}: cannot parse the message definition of {conn.topic} ({conn.msgtype})"
            raise RecordingError(msg) from err
    ts.register(types)
    if msgtype not in ts.types:
        msg = f"{source}: no definition of message type {conn.msgtype} (topic {conn.topic})"
        raise RecordingError(msg)
    return ts


_ENCODINGS = ("cdr", "ros1", "json")


@dataclass(frozen=True)
class ReadPlan:
    """What :func:`read_connections` decodes, decided before any message is read.

    requests : the streams to read; wanted : the connections they read;
    topics : topic -> type of every connection; given : the streams the config
    file names (they must be there); warnings : requested topics skipped.
    """

    requests: list[StreamRequest]
    wanted: list[Conn]
    topics: dict[str, str]
    given: list[str]
    warnings: list[str]

    def accumulator(self, source: str) -> Accumulator:
        """An Accumulator of the requests, every wanted connection's type checked."""
        acc = Accumulator(self.requests, source)
        for c in self.wanted:
            acc.set_type(c.topic, c.msgtype)
        return acc

    def metadata(self, metadata: Mapping[str, Any], *, warnings: bool = True) -> dict[str, Any]:
        """``metadata`` plus the file's topics and (``warnings``) the plan's warnings."""
        meta = dict(metadata)
        meta["warnings"] = [*meta.get("warnings", []), *(self.warnings if warnings else [])]
        meta["topics"] = {t: normalize_type(m) for t, m in sorted(self.topics.items())}
        return meta

    def check(
        self,
        source: str,
        require: Required,
        rec: Recording,
        config: TrialConfig,
        *,
        needed_by: str = "",
    ) -> None:
        """MissingStreamError for required (or config-named) streams absent from ``rec``."""
        self.check_present(
            source, require, {n for n in rec.streams if len(rec[n])}, config, needed_by=needed_by
        )

    def check_present(
        self,
        source: str,
        require: Required,
        present: Collection[str],
        config: TrialConfig,
        *,
        needed_by: str = "",
    ) -> None:
        """MissingStreamError for required (or config-named) streams not in ``present``."""
        missing_error(source, require, present, config, self.topics, needed_by=needed_by)
        where = f"[streams] of {config.source}" if config.source else "the config's [streams]"
        missing_error(
            source, self.given, present, config, self.topics, needed_by=f"named in {where}"
        )


def plan_connections(
    *,
    source: str,
    conns: Sequence[Conn],
    config: TrialConfig,
    require: Required,
    extras: bool = False,
    events: Sequence[str] = (),
) -> ReadPlan:
    """The streams to read from ``conns`` (see :func:`read_connections`).

    A requested topic of an unreadable type or encoding is an error when the
    stream is ``require``-d, named by the config file or a marker topic
    (``events``, :func:`event_requests`), else a plan warning.
    """
    topics: dict[str, str] = {}
    for c in conns:
        topics.setdefault(c.topic, c.msgtype)
    reqs, _absent = plan_requests(topics, config, extras=extras)
    reqs += event_requests(source, topics, events)
    given = named_streams(config)
    warnings: list[str] = []
    kept: list[StreamRequest] = []
    for r in reqs:
        cs = [c for c in conns if c.topic == r.topic]
        bad = [c for c in cs if not _readable(r, c.msgtype) or c.encoding not in _ENCODINGS]
        if bad:
            c = bad[0]
            why = (
                f"encoding {c.encoding!r} is not supported (expected cdr, ros1 or json)"
                if c.encoding not in _ENCODINGS
                else f"type {c.msgtype} cannot be read as a stream"
            )
            text = f"{source}: topic {r.topic} (stream {r.name}): {why}"
            if r.name in require or r.name in given or r.event:
                raise (RecordingError if c.encoding in _ENCODINGS else FormatError)(text)
            warnings.append(text + "; skipped")
            continue
        kept.append(r)
    wanted_topics = {r.topic for r in kept}
    wanted = [c for c in conns if c.topic in wanted_topics]
    return ReadPlan(kept, wanted, topics, given, warnings)


def feed(
    acc: Accumulator,
    blocks: Iterable[tuple[Conn, NDArray[np.int64], NDArray[np.uint8]]],
    source: str,
    desers: dict[Any, Callable[[bytes], Any]],
) -> None:
    """Decode ``blocks`` (connection, log times (N,), payload rows (N, L)) into ``acc``.

    desers : per-connection deserializers, built on first need (kept across calls)
    """
    for c, log, rows in blocks:
        if c.key not in desers:
            desers[c.key] = _lazy(c, source)
        if c.encoding == "json":
            _feed_json(acc, c, log, rows, source, desers[c.key])
        else:
            acc.add_block(
                c.topic, c.msgtype, log, rows, ros1=c.encoding == "ros1", deserialize=desers[c.key]
            )


def _feed_json(
    acc: Accumulator,
    c: Conn,
    log: NDArray[np.int64],
    rows: NDArray[np.uint8],
    source: str,
    deser: Callable[[bytes], Any],
) -> None:
    for i in range(len(log)):
        msg = deser(rows[i].tobytes())
        try:
            acc.add_message(c.topic, c.msgtype, int(log[i]), msg)
        except RecordingError:
            raise
        except (AttributeError, TypeError, ValueError, OverflowError) as err:
            # a JSON message is untyped: any field may be missing or of another type
            text = (
                f"{source}: topic {c.topic}: the JSON message logged at {int(log[i])} ns "
                f"does not have the fields of {c.msgtype}: {type(err).__name__}: {err}"
            )
            raise RecordingError(text) from None


def read_connections(
    *,
    source: str,
    conns: Sequence[Conn],
    blocks: Blocks,
    config: TrialConfig,
    require: Required,
    metadata: Mapping[str, Any],
    extras: bool = False,
    needed_by: str = "",
    events: Sequence[str] = (),
) -> Recording:
    """Decode the configured streams of a file's connections into a Recording.

    A requested stream whose topic has an unreadable type or encoding is an
    error when ``require``-d or named by the config file, else a warning.  A
    stream whose topic the config file gives (not a default) must be there;
    ``needed_by`` says what needs the required ones (in the error).  With ``extras`` every
    other readable topic is decoded under its own name (:func:`plan_requests`),
    else other topics are never decoded.  ``events`` are marker topics read
    as event streams (:func:`event_requests`: each must be there).
    """
    plan = plan_connections(
        source=source, conns=conns, config=config, require=require, extras=extras, events=events
    )
    acc = plan.accumulator(source)
    feed(acc, blocks(plan.wanted), source, {})
    rec = acc.finish(config, plan.metadata(metadata))
    plan.check(source, require, rec, config, needed_by=needed_by)
    return rec


def _readable(r: StreamRequest, msgtype: str) -> bool:
    return is_event_type(msgtype) if r.event else kind_of_type(msgtype) is not None


def event_requests(
    source: str, topics: Mapping[str, str], events: Sequence[str]
) -> list[StreamRequest]:
    """Requests of the marker topics ``events``, matched with or without the leading slash.

    Each must be there (MissingStreamError naming ``source`` and the closest
    topics, marker types first) with a marker type (RecordingError otherwise).
    """
    out = []
    for wanted in events:
        topic = match_topic(wanted, topics)
        if topic is None:
            closest = closest_topics(wanted, topics, prefer=is_event_type)
            msg = f"{source}: marker topic {wanted} not found; closest topics present: {closest}"
            raise MissingStreamError(msg)
        if not is_event_type(topics[topic]):
            readable = ", ".join(sorted(t.replace("/msg/", "/") for t in EVENT_TYPES))
            msg = (
                f"{source}: marker topic {topic} has type {normalize_type(topics[topic])}, "
                f"which phri cannot read as start/stop events; marker types: {readable}"
            )
            raise RecordingError(msg)
        out.append(StreamRequest(event_stream_name(topic), topic, event=True))
    return out


def _lazy(conn: Conn, source: str) -> Callable[[bytes], Any]:
    state: dict[str, Callable[[bytes], Any]] = {}

    def call(raw: bytes) -> Any:
        if "f" not in state:
            state["f"] = make_deserializer(conn, source)
        return state["f"](raw)

    return call


def group_by_length(
    logs: NDArray[np.int64], datas: Sequence[bytes]
) -> Iterable[tuple[NDArray[np.int64], NDArray[np.uint8]]]:
    """Payload bytes of varying length -> (log, rows) blocks of one length each."""
    if not datas:
        return
    lens = np.fromiter(map(len, datas), dtype=np.int64, count=len(datas))
    uniq = np.unique(lens)
    if len(uniq) == 1:
        rows = np.frombuffer(b"".join(datas), np.uint8).reshape(len(datas), int(uniq[0]))
        yield logs, rows
        return
    for length in uniq:
        idx = np.flatnonzero(lens == length)
        blob = b"".join([datas[int(i)] for i in idx])
        yield logs[idx], np.frombuffer(blob, np.uint8).reshape(len(idx), int(length))
