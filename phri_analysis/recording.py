"""Raw recordings: per-stream samples in each stream's own clock, SI units.

A :class:`Stream` holds integer nanosecond stamps and a value matrix whose
columns are named by its kind (``WRENCH_COLUMNS``, ``POSE_COLUMNS``, ...).
A :class:`Recording` maps stream names (``ft_robot``, ``ft_human``,
``robot_pose``, ``mocap/<body>``, ``robot_twist_cmd``) to streams.  Nothing is
resampled or filtered here.  Parquet round trip keeps every stamp and value.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike, NDArray

from phri_analysis._jsonutil import json_default_with_mappings
from phri_analysis.errors import MissingStreamError, RecordingError
from phri_analysis.fsutil import atomic_path

__all__ = [
    "KIND_COLUMNS",
    "MARKER_COLUMNS",
    "POSE_COLUMNS",
    "TWIST_COLUMNS",
    "WRENCH_COLUMNS",
    "Recording",
    "Stream",
    "StreamKind",
    "read_parquet",
    "write_parquet",
]

StreamKind = Literal["wrench", "pose", "twist", "markers", "joints", "other"]
StampSource = Literal["header", "log", "file", "rate"]

WRENCH_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
POSE_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw")
TWIST_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")
MARKER_COLUMNS = ("x", "y", "z")
KIND_COLUMNS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {"wrench": WRENCH_COLUMNS, "pose": POSE_COLUMNS, "twist": TWIST_COLUMNS}
)
_UNITS = {
    "wrench": "N, N m",
    "pose": "m, unit quaternion xyzw",
    "twist": "m/s, rad/s",
    "joints": "rad (revolute), m (prismatic)",
}

_FORMAT_VERSION = "1"


@dataclass(frozen=True, eq=False)
class Stream:
    """One time series, time on axis 0.

    stamp_ns : shape (N,), int64 — nanoseconds in the stream's ``clock``
    values : shape (N, K), float64 — SI units; columns named by ``columns``
    kind : ``wrench`` (fx..tz, N and N m), ``pose`` (x, y, z, qx, qy, qz, qw; m),
        ``twist`` (vx..wz; m/s, rad/s), ``markers`` (x, y, z per marker; m),
        ``joints`` (one column per joint, named as in the JointState; rad or m)
    frame : the frame the values are expressed in (``s_r``, ``w``, ...)
    source : where it came from (``trial.mcap:/ft/robot``)
    clock : which clock the stamps are in (streams of one clock share it)
    stamp_source : ``header`` (header.stamp), ``log`` (log time, the stamp
        was zero), ``file`` (a time column), ``rate`` (from a nominal rate)
    """

    stamp_ns: NDArray[np.int64]
    values: NDArray[np.float64]
    kind: StreamKind
    columns: tuple[str, ...]
    frame: str = ""
    source: str = ""
    clock: str = "ros"
    stamp_source: StampSource = "header"
    unit: str = ""

    def __post_init__(self) -> None:
        stamps = np.ascontiguousarray(self.stamp_ns, dtype=np.int64)
        values = np.ascontiguousarray(self.values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        if stamps.ndim != 1 or values.ndim != 2 or len(stamps) != len(values):
            msg = (
                f"{self.source or 'stream'}: stamps {stamps.shape} and values {values.shape} "
                "do not match (expected (N,) and (N, K))"
            )
            raise RecordingError(msg)
        if values.shape[1] != len(self.columns):
            msg = (
                f"{self.source or 'stream'}: {values.shape[1]} value columns but "
                f"{len(self.columns)} names {self.columns}"
            )
            raise RecordingError(msg)
        stamps.setflags(write=False)
        values.setflags(write=False)
        object.__setattr__(self, "stamp_ns", stamps)
        object.__setattr__(self, "values", values)
        if not self.unit:
            object.__setattr__(self, "unit", _UNITS.get(self.kind, "m"))

    def __len__(self) -> int:
        return len(self.stamp_ns)

    @property
    def t_s(self) -> NDArray[np.float64]:
        """Stamps in seconds relative to the first sample, shape (N,)."""
        if len(self.stamp_ns) == 0:
            return np.zeros(0)
        return np.asarray((self.stamp_ns - self.stamp_ns[0]) * 1e-9)

    def column(self, name: str) -> NDArray[np.float64]:
        """One column by name, shape (N,)."""
        try:
            return np.asarray(self.values[:, self.columns.index(name)])
        except ValueError as err:
            msg = f"{self.source}: no column {name!r}; columns: {', '.join(self.columns)}"
            raise RecordingError(msg) from err

    def rate_hz(self) -> float:
        """Median sample rate (Hz); NaN with fewer than two samples."""
        if len(self.stamp_ns) < 2:
            return float("nan")
        dt = np.diff(self.stamp_ns)
        med = float(np.median(dt))
        return 1e9 / med if med > 0 else float("nan")

    def with_values(
        self, stamp_ns: ArrayLike | None = None, values: ArrayLike | None = None, **changes: Any
    ) -> Stream:
        """A copy with new stamps, values or metadata fields."""
        kw: dict[str, Any] = {
            "stamp_ns": self.stamp_ns if stamp_ns is None else stamp_ns,
            "values": self.values if values is None else values,
            "kind": self.kind,
            "columns": self.columns,
            "frame": self.frame,
            "source": self.source,
            "clock": self.clock,
            "stamp_source": self.stamp_source,
            "unit": self.unit,
        }
        kw.update(changes)
        return Stream(**kw)

    def equals(self, other: Stream, *, atol: float = 0.0) -> bool:
        """Same metadata, same stamps, values within ``atol``."""
        return (
            self.kind == other.kind
            and self.columns == other.columns
            and self.frame == other.frame
            and np.array_equal(self.stamp_ns, other.stamp_ns)
            and self.values.shape == other.values.shape
            and bool(np.allclose(self.values, other.values, rtol=0.0, atol=atol, equal_nan=True))
        )

    def meta(self) -> dict[str, Any]:
        """Metadata without the arrays (for Parquet and ``phri info``)."""
        return {
            "kind": self.kind,
            "columns": list(self.columns),
            "frame": self.frame,
            "source": self.source,
            "clock": self.clock,
            "stamp_source": self.stamp_source,
            "unit": self.unit,
        }


@dataclass(frozen=True, eq=False)
class Recording:
    """All streams of one trial plus metadata.

    streams : stream name -> :class:`Stream`
    metadata : ``trial``, ``subject``, ``condition``, ``source_path``, ``format``,
        ``config`` (a dict), ``warnings`` (list of str) and anything else
        JSON-serialisable.
    """

    streams: Mapping[str, Stream]
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "streams", dict(self.streams))
        object.__setattr__(self, "metadata", dict(self.metadata))

    def __getitem__(self, name: str) -> Stream:
        try:
            return self.streams[name]
        except KeyError:
            src = self.metadata.get("source_path", "recording")
            msg = (
                f"{src}: stream {name!r} not found; streams present: "
                f"{', '.join(sorted(self.streams)) or '(none)'}"
            )
            raise MissingStreamError(msg) from None

    def __contains__(self, name: object) -> bool:
        return name in self.streams

    def __iter__(self) -> Iterator[str]:
        return iter(self.streams)

    @property
    def warnings(self) -> tuple[str, ...]:
        """Warnings the importer recorded (stamps from log time, skipped topics...)."""
        return tuple(self.metadata.get("warnings", ()))

    def with_streams(self, **streams: Stream) -> Recording:
        """A copy with streams added or replaced."""
        return Recording({**self.streams, **streams}, self.metadata)

    def with_metadata(self, **metadata: Any) -> Recording:
        """A copy with metadata added or replaced."""
        return Recording(self.streams, {**self.metadata, **metadata})

    def equals(self, other: Recording, *, atol: float = 0.0) -> bool:
        """Same stream names and equal streams (metadata is not compared)."""
        return set(self.streams) == set(other.streams) and all(
            self.streams[k].equals(other.streams[k], atol=atol) for k in self.streams
        )

    def time_span_ns(self) -> tuple[int, int]:
        """Earliest and latest stamp over all non-empty streams."""
        spans = [
            (int(s.stamp_ns[0]), int(s.stamp_ns[-1])) for s in self.streams.values() if len(s)
        ]
        if not spans:
            return (0, 0)
        return (min(a for a, _ in spans), max(b for _, b in spans))


def _arrow(a: NDArray[Any], kind: pa.DataType) -> pa.Array:
    """A numeric numpy array as an Arrow array without copying.

    ``pa.array(ndarray)`` imports pandas to test for pandas objects: 0.4 s of a
    ``phri import`` process. ``from_buffers`` wraps the same memory directly.
    """
    a = np.ascontiguousarray(a, dtype=kind.to_pandas_dtype())
    return pa.Array.from_buffers(kind, len(a), [None, pa.py_buffer(a)])


def _arrow_strings(names: list[str]) -> pa.Array:
    """Strings as an Arrow array, built from buffers for the reason of :func:`_arrow`."""
    data = [n.encode() for n in names]
    offsets = np.concatenate([[0], np.cumsum([len(b) for b in data])]).astype(np.int32)
    buffers = [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))]
    return pa.Array.from_buffers(pa.string(), len(names), buffers)


def write_parquet(
    recording: Recording, path: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """Write ``recording`` to one Parquet file, atomically.

    Layout: one row per sample with ``stream`` (dictionary), ``stamp_ns``
    (int64) and ``values`` (list<float64>); stream metadata and the
    recording's metadata as JSON in the schema metadata.
    """
    names = list(recording.streams)
    lengths = [len(recording.streams[n]) for n in names]
    stream_idx = np.repeat(np.arange(len(names), dtype=np.int32), lengths)
    stamps = (
        np.concatenate([recording.streams[n].stamp_ns for n in names])
        if names
        else np.zeros(0, np.int64)
    )
    flat = [recording.streams[n].values.reshape(-1) for n in names]
    offsets = np.concatenate(
        [[0], np.cumsum([recording.streams[n].values.size for n in names])]
    ).astype(np.int64)
    row_offsets: list[NDArray[np.int64]] = []
    for n, start in zip(names, offsets[:-1], strict=True):
        s = recording.streams[n]
        k = s.values.shape[1]
        row_offsets.append(start + np.arange(len(s), dtype=np.int64) * k)
    all_offsets = np.concatenate([*row_offsets, [offsets[-1]]]).astype(np.int64)
    values = pa.LargeListArray.from_arrays(
        _arrow(all_offsets, pa.int64()),
        _arrow(np.concatenate(flat) if flat else np.zeros(0), pa.float64()),
    )
    table = pa.table(
        {
            "stream": pa.DictionaryArray.from_arrays(
                _arrow(stream_idx, pa.int32()), _arrow_strings(names)
            ),
            "stamp_ns": _arrow(stamps, pa.int64()),
            "values": values,
        }
    )
    meta = {
        "phri_format": _FORMAT_VERSION,
        "streams": {n: recording.streams[n].meta() for n in names},
        "metadata": dict(recording.metadata),
    }
    table = table.replace_schema_metadata(
        {"phri": json.dumps(meta, default=json_default_with_mappings)}
    )
    with atomic_path(path, force=force) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def read_parquet(path: str | os.PathLike[str]) -> Recording:
    """Read a Parquet file written by :func:`write_parquet`."""
    p = Path(path)
    try:
        table = pq.read_table(p)
    except FileNotFoundError as err:
        msg = f"{p}: file not found"
        raise RecordingError(msg) from err
    except (OSError, pa.ArrowInvalid) as err:
        msg = f"{p}: not a readable Parquet file: {err}"
        raise RecordingError(msg) from err
    raw = (table.schema.metadata or {}).get(b"phri")
    if raw is None:
        msg = f"{p}: Parquet file has no phri metadata (not written by phri import)"
        raise RecordingError(msg)
    meta = json.loads(raw)
    stream_col = table.column("stream").combine_chunks()
    idx = np.asarray(stream_col.indices)
    names = list(stream_col.dictionary.to_pylist())
    stamps = np.asarray(table.column("stamp_ns").combine_chunks())
    values_col = table.column("values").combine_chunks()
    flat = np.asarray(values_col.values)
    offs = np.asarray(values_col.offsets)
    streams: dict[str, Stream] = {}
    for i, name in enumerate(names):
        rows = np.flatnonzero(idx == i)
        m = meta["streams"][name]
        k = len(m["columns"])
        if len(rows):
            start, stop = int(offs[rows[0]]), int(offs[rows[-1] + 1])
            vals = flat[start:stop].reshape(-1, k)
        else:
            vals = np.zeros((0, k))
        streams[name] = _stream_from_meta(stamps[rows], vals, m)
    for name, m in meta["streams"].items():
        if name not in streams:
            streams[name] = _stream_from_meta(
                np.zeros(0, np.int64), np.zeros((0, len(m["columns"]))), m
            )
    return Recording(streams, meta.get("metadata", {}))


def _stream_from_meta(
    stamp_ns: NDArray[np.int64], values: NDArray[np.float64], m: Mapping[str, Any]
) -> Stream:
    """A Stream from its samples and its ``Stream.meta()`` entry of the file's metadata."""
    return Stream(
        stamp_ns=stamp_ns,
        values=values,
        kind=m["kind"],
        columns=tuple(m["columns"]),
        frame=m["frame"],
        source=m["source"],
        clock=m["clock"],
        stamp_source=m["stamp_source"],
        unit=m["unit"],
    )
