"""Bare ``.mcap`` files: ROS 2 (CDR), ROS 1 and JSON channels, the ``trial`` record.

The file is walked at the record level (:mod:`phri_analysis.io._mcapfile`):
chunks are decompressed once and the payloads of the configured topics are
gathered through the message indexes, then decoded as fixed-layout blocks
with numpy (:mod:`phri_analysis.io._cdr`); blocks that are not fixed-layout
(and JSON channels) are deserialized message by message with a typestore
built from the schemas in the file.  Only configured topics are decoded:
unknown or unparsable schemas elsewhere are listed, never fatal.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.io._mcapfile import ChannelInfo, McapRaw, read_mcap_raw
from phri_analysis.io._streams import (
    Conn,
    Required,
    is_tf,
    kind_of_type,
    pose_source_topics,
    read_connections,
    stream_topics,
)
from phri_analysis.recording import Recording

__all__ = ["mcap_conns", "read_mcap", "trial_metadata"]

_DEFAULT_REQUIRE = ("ft_robot", "ft_human", "robot_pose")


def _encoding(ch: ChannelInfo) -> str:
    enc = ch.message_encoding.lower()
    return {"cdr": "cdr", "ros1": "ros1", "json": "json"}.get(enc, ch.message_encoding)


def _msgdef_format(ch: ChannelInfo) -> str:
    return {
        "ros2msg": "msg",
        "ros1msg": "msg",
        "ros2idl": "idl",
        "jsonschema": "jsonschema",
    }.get(ch.schema_encoding, "")


def mcap_conns(raw: McapRaw) -> list[Conn]:
    """The channels of an MCAP file as :class:`Conn` (type = schema name)."""
    return [
        Conn(
            key=cid,
            topic=ch.topic,
            msgtype=ch.schema_name,
            encoding=_encoding(ch),
            msgdef=ch.schema_data.decode("utf-8", "replace")
            if _msgdef_format(ch) != "jsonschema"
            else "",
            msgdef_format=_msgdef_format(ch),
            count=raw.counts.get(cid, 0),
        )
        for cid, ch in sorted(raw.channels.items())
    ]


def trial_metadata(raw: McapRaw) -> dict[str, Any]:
    """subject, condition, trial from the MCAP metadata record ``trial`` (ints as ints)."""
    out: dict[str, Any] = {}
    for k, v in raw.metadata.get("trial", {}).items():
        out[k] = int(v) if k == "trial" and v.lstrip("-").isdigit() else v
    return out


def _wanted_topic(config: TrialConfig) -> set[str]:
    """Configured topics, bare (no leading slash: either spelling matches)."""
    wanted = {t.lstrip("/") for t in stream_topics(config).values()}
    if config.streams.tf_child_frames:
        wanted |= {"tf", "tf_static"}
    return wanted | {t.lstrip("/") for t in pose_source_topics(config)}


def _want(config: TrialConfig, *, extras: bool = False) -> Any:
    wanted = _wanted_topic(config)

    def want(ch: ChannelInfo) -> bool:
        t = ch.topic.lstrip("/")
        if t in wanted or (t.startswith("qualisys/") and t.endswith("/pose")):
            return True
        return extras and kind_of_type(ch.schema_name) is not None and not is_tf(ch.schema_name)

    return want


def raw_blocks(
    raw: McapRaw,
) -> Any:
    """A ``blocks`` callable for :func:`read_connections` over one file's raw payloads."""

    def blocks(
        conns: Sequence[Conn],
    ) -> Iterator[tuple[Conn, NDArray[np.int64], NDArray[np.uint8]]]:
        for c in conns:
            for b in raw.blocks.get(c.key, []):
                yield c, b.log_time_ns, b.rows

    return blocks


def read_mcap(
    path: str | os.PathLike[str],
    config: TrialConfig | None = None,
    *,
    require: Required = _DEFAULT_REQUIRE,
    extras: bool = False,
    needed_by: str = "",
    salvage: bool = False,
) -> Recording:
    """Read a bare MCAP file into a Recording.

    Parameters
    ----------
    path : the ``.mcap`` file
    config : topics (``config.streams``); the paper's setup when None
    require : stream names that must be present (MissingStreamError names
        the topics that are there otherwise)
    extras : also read every other readable topic under its own name
    needed_by : what needs the required streams, for the error message
    salvage : a chunk whose CRC does not match is skipped with a warning, and counts
        that disagree with the statistics are warnings (RecordingError otherwise)
    """
    cfg = config or paper_setup()
    p = Path(path)
    raw = read_mcap_raw(p, want=_want(cfg, extras=extras), salvage=salvage)
    meta: dict[str, Any] = {
        "warnings": list(raw.warnings),
        "source_path": str(p),
        "format": "mcap",
        "mcap_profile": raw.profile,
        "mcap_library": raw.library,
        **trial_metadata(raw),
    }
    return read_connections(
        source=p.name,
        conns=mcap_conns(raw),
        blocks=raw_blocks(raw),
        config=cfg,
        require=require,
        metadata=meta,
        extras=extras,
        needed_by=needed_by,
    )
