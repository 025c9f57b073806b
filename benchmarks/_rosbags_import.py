"""The straightforward import a lab would write: rosbags per message, then numpy and Parquet.

    python benchmarks/_rosbags_import.py trial.mcap out.parquet

Reads every WrenchStamped, PoseStamped and TwistStamped topic with rosbags'
``AnyReader`` and ``deserialize_cdr``, one Python object per message, stacks each topic
into a numpy array (header stamp + values) and writes one long Parquet table with pandas.
The baseline of ``bench_startup.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def _values(msg: object, msgtype: str) -> tuple[float, ...]:
    if msgtype.endswith("WrenchStamped"):
        f, t = msg.wrench.force, msg.wrench.torque  # type: ignore[attr-defined]
        return (f.x, f.y, f.z, t.x, t.y, t.z)
    if msgtype.endswith("PoseStamped"):
        p, q = msg.pose.position, msg.pose.orientation  # type: ignore[attr-defined]
        return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    v, w = msg.twist.linear, msg.twist.angular  # type: ignore[attr-defined]
    return (v.x, v.y, v.z, w.x, w.y, w.z)


def main(src: str, dst: str) -> None:
    store = get_typestore(Stores.LATEST)
    kinds = ("WrenchStamped", "PoseStamped", "TwistStamped")
    rows: dict[str, list[tuple[float, ...]]] = {}
    stamps: dict[str, list[int]] = {}
    with AnyReader([Path(src)], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.msgtype.endswith(kinds)]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            st = msg.header.stamp
            stamps.setdefault(conn.topic, []).append(st.sec * 1_000_000_000 + st.nanosec)
            rows.setdefault(conn.topic, []).append(_values(msg, conn.msgtype))
    frames = []
    for topic, vals in rows.items():
        a = np.asarray(vals)
        df = pd.DataFrame(a, columns=[f"v{i}" for i in range(a.shape[1])])
        df.insert(0, "stamp_ns", np.asarray(stamps[topic], dtype=np.int64))
        df.insert(0, "topic", topic)
        frames.append(df)
    pd.concat(frames, ignore_index=True).to_parquet(dst)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
