"""`phri batch estimate` on 100 simulated recordings: --jobs 1, --jobs 2, a 2-worker Dask cluster.

Prints the wall time of each mode side by side (the baseline is ``--jobs 1`` in
the same run), the overhead of the Dask path per task, and a cached re-run.
Targets (exit status 1 when one is missed):

* every mode estimates all recordings, with results identical to ``--jobs 1``;
* ``--jobs 2`` at least 1.2x faster than ``--jobs 1`` (the machine has 2 cores);
* Dask overhead per task (no-op round trip through scheduler and worker) < 25 ms;
* a cached re-run executes nothing and takes < 25 % of the ``--jobs 1`` time.

    .venv/bin/python benchmarks/bench_batch.py [--n 100] [--duration 10]
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

PHRI = [sys.executable, "-c", "from cli.main import app; app()"]
#: A frozen copy of the sources every mode runs (others may edit the tree meanwhile).
SNAPSHOT: Path | None = None


def _snapshot(tmp: Path) -> Path:
    """Copy phri_analysis/ and cli/ so that all modes time and compare the same code."""
    src = tmp / "src"
    for pkg in ("phri_analysis", "cli"):
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return src


def simulate_one(item: tuple[int, float, str]) -> str:
    """Write one 10 s identification run (seeded) as MCAP; return its path."""
    from phri_analysis.io import write_recording
    from phri_analysis.simulate import simulate_identification

    seed, duration_s, out = item
    trial = simulate_identification(rng=np.random.default_rng(seed), duration_s=duration_s)
    path = Path(out) / f"run_{seed:03d}.mcap"
    write_recording(trial.recording, path, fmt="mcap", force=True)
    return str(path)


def noop(x: int) -> int:
    return x


def _phri(*args: str) -> tuple[float, subprocess.CompletedProcess[str]]:
    src = SNAPSHOT or ROOT
    env = {**os.environ, "PYTHONPATH": str(src)}
    t0 = time.perf_counter()
    proc = subprocess.run(
        [*PHRI, *args], capture_output=True, text=True, cwd=src, env=env, check=False
    )
    return time.perf_counter() - t0, proc


def _numeric(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if c not in ("cached", "attempts", "path")]
    return df[cols].reset_index(drop=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100, help="recordings (default 100)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds each (default 10)")
    args = ap.parse_args()
    global SNAPSHOT

    failures: list[str] = []
    with tempfile.TemporaryDirectory(prefix="phri-bench-batch-") as tmp_name:
        tmp = Path(tmp_name)
        SNAPSHOT = _snapshot(tmp)
        sys.path.insert(0, str(SNAPSHOT))  # before any phri import; workers inherit it
        from distributed import LocalCluster

        from phri_analysis.execution import run_tasks

        data = tmp / "data"
        data.mkdir()
        t0 = time.perf_counter()
        items = [(seed, args.duration, str(data)) for seed in range(args.n)]
        sims = run_tasks(simulate_one, items, keys=[str(s) for s, _, _ in items], jobs=2)
        bad = [o for o in sims if not o.ok]
        if bad:
            print(f"simulation failed: {bad[0].key}: {bad[0].error}")
            return 1
        print(
            f"simulated {args.n} identification runs of {args.duration:g} s "
            f"in {time.perf_counter() - t0:.1f} s (not part of the timings)"
        )
        pattern = str(data / "*.mcap")
        cache = tmp / "cache"

        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )
        try:
            address = cluster.scheduler_address
            # warm the workers' imports once, as a long-lived cluster would be
            _phri("batch", "estimate", str(data / "run_000.mcap"), "--out", str(tmp / "warm"),
                  "--no-cache", "--scheduler", address)  # fmt: skip

            modes = [
                ("--jobs 1", ["--jobs", "1"]),
                ("--jobs 2", ["--jobs", "2"]),
                ("Dask LocalCluster (2 workers)", ["--scheduler", address]),
            ]
            walls: dict[str, float] = {}
            tables: dict[str, pd.DataFrame] = {}
            for label, opts in modes:
                out = tmp / f"out-{len(walls)}"
                wall, proc = _phri(
                    "batch", "estimate", pattern, "--out", str(out), "--no-cache", *opts
                )
                walls[label] = wall
                if proc.returncode != 0:
                    failures.append(f"{label}: exit {proc.returncode}: {proc.stderr[-500:]}")
                    continue
                tables[label] = pd.read_parquet(out / "summary.parquet")

            # the Dask path's own cost: a no-op task through scheduler and worker vs. the pool
            ids = list(range(args.n))
            t0 = time.perf_counter()
            run_tasks(noop, ids, keys=[str(i) for i in ids], jobs=2)
            pool_noop = (time.perf_counter() - t0) / args.n
            t0 = time.perf_counter()
            run_tasks(noop, ids, keys=[str(i) for i in ids], scheduler=address)
            dask_noop = (time.perf_counter() - t0) / args.n
        finally:
            cluster.close()

        # cached: the first run fills the cache, the second must execute nothing
        _phri("batch", "estimate", pattern, "--out", str(tmp / "c1"), "--cache-dir", str(cache))
        cached_wall, proc = _phri(
            "batch", "estimate", pattern, "--out", str(tmp / "c2"), "--cache-dir", str(cache)
        )
        cached_df = (
            pd.read_parquet(tmp / "c2" / "summary.parquet") if proc.returncode == 0 else None
        )

    base = walls["--jobs 1"]
    print()
    print(f"phri batch estimate, {args.n} recordings x {args.duration:g} s, method wls, 2 cores")
    print(f"{'mode':32s} {'wall s':>8s} {'per task ms':>12s} {'speed-up':>9s} {'ok':>5s}")
    for label, wall in walls.items():
        df = tables.get(label)
        ok = int((df["status"] == "ok").sum()) if df is not None else 0
        print(f"{label:32s} {wall:8.2f} {1000 * wall / args.n:12.1f} {base / wall:8.2f}x {ok:5d}")
    if cached_df is not None:
        n_cached = int(cached_df["cached"].sum())
        print(
            f"{'cached re-run (--jobs 1)':32s} {cached_wall:8.2f} "
            f"{1000 * cached_wall / args.n:12.1f} {base / cached_wall:8.2f}x {n_cached:5d} cached"
        )
    d_label = "Dask LocalCluster (2 workers)"
    per_task_dask = (walls[d_label] - walls["--jobs 2"]) / args.n
    print()
    print(
        f"Dask path overhead per task, end to end (Dask - jobs 2): {1000 * per_task_dask:+.1f} ms"
    )
    print(
        f"no-op task round trip: local pool {1000 * pool_noop:.2f} ms, "
        f"Dask {1000 * dask_noop:.2f} ms per task"
    )

    ref = tables.get("--jobs 1")
    for label, df in tables.items():
        if (df["status"] != "ok").any():
            failures.append(f"{label}: {int((df['status'] != 'ok').sum())} recording(s) failed")
        if ref is not None and not _numeric(df).equals(_numeric(ref)):
            a, b = _numeric(df), _numeric(ref)
            rows = sorted(set(a.compare(b).index)) if a.shape == b.shape else "all"
            failures.append(f"{label}: results differ from --jobs 1 (rows {rows})")
    if len(tables) != len(walls):
        failures.append("a mode did not complete")
    speedup = base / walls["--jobs 2"]
    if speedup < 1.2:
        failures.append(f"--jobs 2 speed-up {speedup:.2f}x < 1.2x")
    if dask_noop > 0.025:
        failures.append(f"Dask overhead {1000 * dask_noop:.1f} ms per task > 25 ms")
    if cached_df is None or not cached_df["cached"].all():
        failures.append("cached re-run executed work")
    elif cached_wall > 0.25 * base:
        failures.append(f"cached re-run {cached_wall:.1f} s > 25 % of --jobs 1 ({base:.1f} s)")
    print()
    if failures:
        for f in failures:
            print(f"TARGET MISSED: {f}")
        return 1
    print("all targets met")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    sys.exit(main())
