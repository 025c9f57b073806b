"""Import speed: 200 000 WrenchStamped per format, phri beside the straightforward baseline.

Baseline (measured in the same run): rosbags' ``AnyReader`` + ``deserialize_cdr``
(``deserialize_ros1`` for ROS 1) per message into Python objects, then into
numpy arrays; the bare MCAP is read as a one-file ROS 2 bag (rosbags'
reader accepts a bare ``.mcap``).  phri: ``read_recording`` (raw bytes +
numpy block decoding).  Target: >= 5x the baseline for every format.  Peak
memory of phri's read (tracemalloc, Python allocations incl. numpy) is
printed beside the size of the decoded arrays.

    .venv/bin/python benchmarks/bench_import.py [--n 200000]

Exit status 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from phri_analysis.io import read_recording, write_recording
from phri_analysis.recording import WRENCH_COLUMNS, Recording, Stream

TARGET = 5.0
FORMATS = (
    ("mcap", "trial.mcap"),
    ("rosbag2", "trial_mcap"),
    ("db3", "trial_db3"),
    ("bag", "trial.bag"),
)


def _recording(n: int) -> Recording:
    rng = np.random.default_rng(0)
    t = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000
    return Recording(
        {"ft_robot": Stream(t, rng.normal(size=(n, 6)), "wrench", WRENCH_COLUMNS, "s_r")}
    )


def _baseline(path: Path, ros1: bool) -> tuple[int, np.ndarray]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    rows = []
    stamps = []
    with AnyReader([path], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic == "/ft/robot"]
        for conn, _t, raw in reader.messages(connections=conns):
            msg = (
                store.deserialize_ros1(raw, conn.msgtype)
                if ros1
                else store.deserialize_cdr(raw, conn.msgtype)
            )
            f, tq = msg.wrench.force, msg.wrench.torque
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            rows.append((f.x, f.y, f.z, tq.x, tq.y, tq.z))
    return len(rows), np.array(rows)


def _best(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n = args.n
    rec = _recording(n)
    failed = []
    print(f"{n} geometry_msgs/WrenchStamped per format; target >= {TARGET:.0f}x baseline")
    print(
        f"{'format':8s} {'baseline msg/s':>15s} {'phri msg/s':>12s} {'ratio':>7s} "
        f"{'peak MiB':>9s} {'arrays MiB':>10s}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, name in FORMATS:
            path = write_recording(rec, Path(tmp) / name, fmt=fmt)
            ros1 = fmt == "bag"
            got = read_recording(path, require=("ft_robot",))
            ref_n, ref_vals = _baseline(path, ros1)
            if ref_n != n or not np.array_equal(got["ft_robot"].values, ref_vals):
                print(f"{fmt}: phri and the baseline disagree")
                failed.append(fmt)
                continue
            t_base = _best(lambda p=path, r=ros1: _baseline(p, r), 1)
            t_phri = _best(lambda p=path: read_recording(p, require=("ft_robot",)), args.repeat)
            tracemalloc.start()
            out = read_recording(path, require=("ft_robot",))
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            s = out["ft_robot"]
            arrays = s.values.nbytes + s.stamp_ns.nbytes
            ratio = t_base / t_phri
            print(
                f"{fmt:8s} {n / t_base:15,.0f} {n / t_phri:12,.0f} {ratio:6.1f}x "
                f"{peak / 2**20:9.1f} {arrays / 2**20:10.1f}"
            )
            if ratio < TARGET:
                failed.append(fmt)
    if failed:
        print(f"target missed for: {', '.join(failed)}")
        return 1
    print("all targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
