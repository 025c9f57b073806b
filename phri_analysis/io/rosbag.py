"""ROS 1 ``.bag`` files, ROS 2 bag folders (sqlite3 or MCAP storage) and bare ``.db3``.

Files are opened with rosbags' readers (``rosbags.rosbag1.Reader``,
``rosbags.rosbag2.Reader``: metadata, connections, split bags, file
compression), never with ``AnyReader``, so that one unparsable schema on a
topic nobody asked for does not stop the import.  Payloads come off the file
as raw bytes and are decoded as fixed-layout blocks with numpy:

* sqlite3 storage: one ``SELECT timestamp, data`` per topic and file;
* MCAP storage: the record-level MCAP reader of :mod:`phri_analysis.io._mcapfile`;
* ROS 1: each chunk decompressed once, message records gathered with numpy
  through the bag's index (offsets into the chunk);
* anything else (per-message compression, odd records): rosbags' raw
  ``messages()`` iterator.

Messages whose layout is not fixed are deserialized one by one with a
typestore built from the definitions in the file (ROS 1 Noetic / ROS 2 latest
as default).
"""

from __future__ import annotations

import os
import sqlite3
import struct
from collections import defaultdict
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.errors import FormatError, RecordingError
from phri_analysis.io._mcapfile import read_mcap_raw
from phri_analysis.io._streams import Conn, Required, group_by_length, read_connections
from phri_analysis.recording import Recording

__all__ = ["open_ros1", "open_ros2", "read_rosbag"]

_DEFAULT_REQUIRE = ("ft_robot", "ft_human", "robot_pose")

Block = tuple[Conn, NDArray[np.int64], NDArray[np.uint8]]


def _wrap_open(p: Path, err: Exception, what: str) -> RecordingError:
    text = str(err).strip() or type(err).__name__
    if "Serialization format" in text:
        return FormatError(f"{p}: unknown serialization format: {text} (expected cdr)")
    return RecordingError(f"{p}: cannot read {what}: {text}")


# ------------------------------------------------------------------ ROS 1


class _Ros1:
    def __init__(self, path: Path) -> None:
        from rosbags.rosbag1 import Reader

        self.path = path
        if path.stat().st_size == 0:
            msg = f"{path}: empty file (0 bytes), not a ROS 1 bag"
            raise RecordingError(msg)
        try:
            self.reader = Reader(path)
            self.reader.open()
        except Exception as err:
            raise _wrap_open(path, err, "ROS 1 bag (truncated or corrupt?)") from err
        self.conns = [
            Conn(
                key=c.id,
                topic=c.topic,
                msgtype=c.msgtype,
                encoding="ros1",
                msgdef=c.msgdef.data,
                msgdef_format="msg",
                count=c.msgcount,
            )
            for c in self.reader.connections
        ]

    def close(self) -> None:
        self.reader.close()

    def log_times(self, conn: Conn) -> NDArray[np.int64]:
        idx = self.reader.indexes.get(conn.key, [])
        return np.fromiter((e.time for e in idx), dtype=np.int64, count=len(idx))

    def blocks(self, conns: Sequence[Conn]) -> Iterator[Block]:
        for c in conns:
            try:
                yield from self._fast(c)
            except _NotFixed:
                yield from self._slow(c)
            except RecordingError:
                raise
            except Exception as err:
                msg = f"{self.path}: cannot read {c.topic}: {type(err).__name__}: {err}"
                raise RecordingError(msg) from err

    def _slow(self, c: Conn) -> Iterator[Block]:
        conn = next(x for x in self.reader.connections if x.id == c.key)
        logs: list[int] = []
        datas: list[bytes] = []
        for _, t, raw in self.reader.messages(connections=[conn]):
            logs.append(t)
            datas.append(bytes(raw))
        for lg, rows in group_by_length(np.array(logs, dtype=np.int64), datas):
            yield c, lg, rows

    def _fast(self, c: Conn) -> Iterator[Block]:
        reader: Any = self.reader
        entries = reader.indexes[c.key]
        if not entries:
            return
        times = np.fromiter((e.time for e in entries), dtype=np.int64, count=len(entries))
        pos = np.fromiter((e.chunk_pos for e in entries), dtype=np.int64, count=len(entries))
        offs = np.fromiter((e.offset for e in entries), dtype=np.int64, count=len(entries))
        for chunk_pos in np.unique(pos):
            m = pos == chunk_pos
            chunk = reader.chunks[int(chunk_pos)]
            reader.bio.seek(chunk.datapos)
            data = chunk.decompressor(reader.bio.read(chunk.datasize))
            arr = np.frombuffer(data, np.uint8)
            o = offs[m]
            if o.max() + 4 > len(arr):
                raise _NotFixed
            hl = np.ascontiguousarray(arr[o[:, None] + np.arange(4)]).view("<u4")[:, 0]
            hl = hl.astype(np.int64)
            for h in np.unique(hl):
                g = hl == h
                og = o[g]
                _check_msgdata(data, int(og[0]), int(h), og, arr, c.key)
                dl_pos = og + 4 + h
                dl = np.ascontiguousarray(arr[dl_pos[:, None] + np.arange(4)]).view("<u4")[:, 0]
                dl = dl.astype(np.int64)
                for d in np.unique(dl):
                    k = dl == d
                    start = dl_pos[k] + 4
                    if start.max() + d > len(arr):
                        raise _NotFixed
                    rows = arr[start[:, None] + np.arange(int(d))]
                    yield c, times[m][g][k], rows


class _NotFixed(Exception):
    """The chunk is not laid out as the fast path expects: use rosbags' iterator."""


def _check_msgdata(
    data: bytes, first: int, hlen: int, offs: NDArray[np.int64], arr: NDArray[np.uint8], cid: int
) -> None:
    """Check (vectorised) that the records at ``offs`` are MSGDATA of connection ``cid``."""
    pos = first + 4
    end = pos + hlen
    op_at = conn_at = -1
    while pos < end:
        (flen,) = struct.unpack_from("<I", data, pos)
        field = data[pos + 4 : pos + 4 + flen]
        name = field.split(b"=", 1)[0]
        value_pos = pos + 4 + len(name) + 1 - first
        if name == b"op":
            op_at = value_pos
        elif name == b"conn":
            conn_at = value_pos
        pos += 4 + flen
    if op_at < 0 or conn_at < 0:
        raise _NotFixed
    if not np.all(arr[offs + op_at] == 2):
        raise _NotFixed
    conn = np.ascontiguousarray(arr[(offs + conn_at)[:, None] + np.arange(4)]).view("<u4")[:, 0]
    if not np.all(conn == cid):
        raise _NotFixed


def open_ros1(path: Path) -> _Ros1:
    """Open a ROS 1 bag (caller closes)."""
    return _Ros1(path)


# ------------------------------------------------------------------ ROS 2


class _Ros2:
    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2 import Reader

        self.path = path
        if path.is_file() and path.stat().st_size == 0:
            msg = f"{path}: empty file (0 bytes), not a ROS 2 bag"
            raise RecordingError(msg)
        try:
            self.reader = Reader(path)
            self.reader.open()
        except Exception as err:
            raise _wrap_open(path, err, "ROS 2 bag") from err
        storage: Any = self.reader.storage
        subs = getattr(storage, "storages", None) or [storage]
        self.files = [Path(s.path) for s in subs]
        self.storage_id = "mcap" if all(f.suffix == ".mcap" for f in self.files) else "sqlite3"
        self.message_compressed = self.reader.compression_mode == "message"
        self.custom = dict(getattr(self.reader, "custom_data", None) or {})
        meta = getattr(storage, "metadata", None)
        if meta is not None and getattr(meta, "custom", None):
            self.custom = dict(meta.custom)
        self.conns = [
            Conn(
                key=c.id,
                topic=c.topic,
                msgtype=c.msgtype,
                encoding=getattr(c.ext, "serialization_format", "cdr"),
                msgdef=c.msgdef.data,
                msgdef_format="idl" if c.msgdef.format.name == "IDL" else "msg",
                count=c.msgcount,
            )
            for c in self.reader.connections
        ]

    def close(self) -> None:
        self.reader.close()

    def blocks(self, conns: Sequence[Conn]) -> Iterator[Block]:
        try:
            if self.message_compressed:
                yield from self._slow(conns)
            elif self.storage_id == "sqlite3":
                yield from self._sqlite(conns)
            else:
                yield from self._mcap(conns)
        except RecordingError:
            raise
        except Exception as err:
            msg = f"{self.path}: cannot read messages: {type(err).__name__}: {err}"
            raise RecordingError(msg) from err

    def log_times(self) -> dict[str, NDArray[np.int64]]:
        """Log times per topic, from the storage directly (not rosbags' iterator)."""
        parts: dict[str, list[NDArray[np.int64]]] = defaultdict(list)
        if self.message_compressed:
            names = {c.id: c.topic for c in self.reader.connections}
            acc: dict[str, list[int]] = defaultdict(list)
            for x, t, _raw in self.reader.messages():
                acc[names[x.id]].append(t)
            return {k: np.array(v, dtype=np.int64) for k, v in acc.items()}
        for f in self.files:
            if self.storage_id == "sqlite3":
                db = sqlite3.connect(f"file:{f}?immutable=1", uri=True)
                try:
                    q = (
                        "SELECT topics.name, group_concat(messages.timestamp) FROM messages "
                        "JOIN topics ON topics.id = messages.topic_id GROUP BY topics.name"
                    )
                    for name, txt in db.execute(q).fetchall():
                        parts[name].append(np.array(txt.split(","), dtype=np.int64))
                finally:
                    db.close()
            else:
                raw = read_mcap_raw(f, want=lambda ch: False)
                for cid, logs in raw.log_times.items():
                    parts[raw.channels[cid].topic].extend(logs)
        return {k: np.concatenate(v) for k, v in parts.items()}

    def _sqlite(self, conns: Sequence[Conn]) -> Iterator[Block]:
        by_topic = {c.topic: c for c in conns}
        for f in self.files:
            db = sqlite3.connect(f"file:{f}?immutable=1", uri=True)
            try:
                ids = dict(db.execute("SELECT name, id FROM topics").fetchall())
                for topic, c in by_topic.items():
                    if topic not in ids:
                        continue
                    # two scans in rowid order: stamps as one text (parsed by numpy),
                    # payloads as a flat list; cheaper than (int, bytes) row tuples
                    (stamps_txt,) = db.execute(
                        "SELECT group_concat(timestamp) FROM (SELECT timestamp FROM messages "
                        "WHERE topic_id = ? ORDER BY id)",
                        (ids[topic],),
                    ).fetchone()
                    if not stamps_txt:
                        continue
                    logs = np.array(stamps_txt.split(","), dtype=np.int64)
                    datas = [
                        d
                        for (d,) in db.execute(
                            "SELECT data FROM messages WHERE topic_id = ? ORDER BY id",
                            (ids[topic],),
                        )
                    ]
                    if len(datas) != len(logs):
                        msg = f"{f}: messages of {topic} changed while reading"
                        raise RecordingError(msg)
                    for lg, block in group_by_length(logs, datas):
                        yield c, lg, block
            finally:
                db.close()

    def _mcap(self, conns: Sequence[Conn]) -> Iterator[Block]:
        by_topic = {c.topic: c for c in conns}
        for f in self.files:
            raw = read_mcap_raw(f, want=lambda ch: ch.topic in by_topic)
            for cid, blocks in raw.blocks.items():
                c = by_topic[raw.channels[cid].topic]
                for b in blocks:
                    yield c, b.log_time_ns, b.rows

    def _slow(self, conns: Sequence[Conn]) -> Iterator[Block]:
        keys = {c.key: c for c in conns}
        rconns = [x for x in self.reader.connections if x.id in keys]
        logs: dict[int, list[int]] = defaultdict(list)
        datas: dict[int, list[bytes]] = defaultdict(list)
        for x, t, raw in self.reader.messages(connections=rconns):
            logs[x.id].append(t)
            datas[x.id].append(bytes(raw))
        for k, c in keys.items():
            for lg, rows in group_by_length(np.array(logs[k], dtype=np.int64), datas[k]):
                yield c, lg, rows


def open_ros2(path: Path) -> _Ros2:
    """Open a ROS 2 bag folder or bare ``.db3`` (caller closes)."""
    return _Ros2(path)


def read_rosbag(
    path: str | os.PathLike[str],
    config: TrialConfig | None = None,
    *,
    require: Required = _DEFAULT_REQUIRE,
    extras: bool = False,
    needed_by: str = "",
) -> Recording:
    """Read a ROS 1 ``.bag``, a ROS 2 bag folder or a bare ``.db3`` into a Recording.

    Parameters
    ----------
    path : the bag file or folder
    config : topics (``config.streams``); the paper's setup when None
    require : stream names that must be present
    extras : also read every other readable topic under its own name
    needed_by : what needs the required streams, for the error message
    """
    cfg = config or paper_setup()
    p = Path(path)
    if not p.exists():
        msg = f"{p}: path does not exist"
        raise RecordingError(msg)
    ros1 = p.is_file() and p.suffix == ".bag"
    bag: _Ros1 | _Ros2 = _Ros1(p) if ros1 else _Ros2(p)
    try:
        meta: dict[str, Any] = {
            "source_path": str(p),
            "format": "bag" if ros1 else ("rosbag2" if p.is_dir() else "db3"),
        }
        if isinstance(bag, _Ros2):
            meta["format"] = (
                ("rosbag2" if bag.storage_id == "mcap" else "db3") if p.is_dir() else "db3"
            )
            meta["storage"] = bag.storage_id
            for k in ("subject", "condition", "trial"):
                if k in bag.custom:
                    v = bag.custom[k]
                    meta[k] = int(v) if k == "trial" and str(v).lstrip("-").isdigit() else v
        return read_connections(
            source=p.name,
            conns=bag.conns,
            blocks=bag.blocks,
            config=cfg,
            require=require,
            metadata=meta,
            extras=extras,
            needed_by=needed_by,
        )
    finally:
        bag.close()
