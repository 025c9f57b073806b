"""Long recordings: wall time and peak RSS of ``phri import`` and ``phri estimate``.

Issue 16's figures (``phri simulate trial --duration D``, identification, this
2-core machine, whole process) are printed beside today's, measured on the same
kind of recording.  Each command runs as a child process; its peak RSS is the
child's own ``ru_maxrss`` (``os.wait4``).  Recordings are generated once into
``--dir`` (not the repository) and reused.

Targets (issue 16): the 3600 s recording estimated in < 60 s with a peak RSS
< 1.5 GB; the estimate's peak RSS within 20 % from 300 s to 3600 s.  They are
judged when those durations are in ``--durations``; ``make bench`` runs the
short ones only (60 and 300 s).

    .venv/bin/python benchmarks/bench_long.py [--durations 60 300 900 3600] [--dir /tmp/x]

Exit status 1 when a judged target is missed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PHRI = [str(Path(sys.executable).with_name("phri"))]  # the installed entry point
ROOT = Path(__file__).resolve().parents[1]

#: Issue 16's measurements: duration -> (import s, import GB, estimate s, estimate GB).
BASELINE = {
    60: (0.99, 0.27, 6.7, 0.54),
    300: (1.76, 0.55, 31.5, 2.1),
    900: (4.23, 1.15, 88.0, 5.9),
    3600: (None, None, 360.0, 24.0),  # the extrapolation, not a measurement
}


def _run(args: list[str]) -> tuple[float, float, int]:
    """Wall time (s), peak RSS (GB) and exit status of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env()
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if proc.stderr is not None:
        err = proc.stderr.read().decode(errors="replace").strip()
        proc.stderr.close()
        if status and err:
            print(f"    ({' '.join(args[1:3])}: {err.splitlines()[-1]})")
    proc.returncode = os.waitstatus_to_exitcode(status)
    return wall, usage.ru_maxrss / 1024**2, proc.returncode


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _recording(root: Path, duration: int) -> Path:
    path = root / f"s{duration}" / "trial.mcap"
    if not path.exists():
        print(f"  simulating {duration} s into {path} ...", flush=True)
        args = ["simulate", "trial", str(path), "--duration", str(duration), "--seed", "1"]
        subprocess.run([*PHRI, *args], cwd=ROOT, check=True, env=_env(), capture_output=True)
    return path


def _fmt(v: float | None, unit: str) -> str:
    return f"{v:7.2f} {unit}" if v is not None else f"{'-':>7} {unit}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--durations", type=int, nargs="+", default=[60, 300])
    ap.add_argument("--dir", type=Path, default=None)
    ns = ap.parse_args()
    root = ns.dir or Path(tempfile.mkdtemp(prefix="phri_long_"))
    print(f"recordings in {root}; the machine is shared: wall times are under its load")
    rss: dict[tuple[int, str], float] = {}
    wall: dict[tuple[int, str], float] = {}
    failed = False
    for d in ns.durations:
        rec = _recording(root, d)
        base = BASELINE.get(d, (None, None, None, None))
        print(f"\n{d} s recording ({rec.stat().st_size / 1e6:.0f} MB)")
        runs = {
            "import": [*PHRI, "import", str(rec), str(rec.with_suffix(".parquet")), "--force"],
            "estimate wls": [*PHRI, "estimate", str(rec), "--method", "wls"],
            "estimate consistent": [*PHRI, "estimate", str(rec), "--method", "consistent"],
        }
        for name, args in runs.items():
            w, m, rc = _run(args)
            failed |= rc != 0
            wall[(d, name)], rss[(d, name)] = w, m
            b_w, b_m = (base[0], base[1]) if name == "import" else (base[2], base[3])
            print(
                f"  {name:20s} {_fmt(w, 's')}  peak RSS {_fmt(m, 'GB')}"
                f"   | issue: {_fmt(b_w, 's')}  {_fmt(b_m, 'GB')}" + ("  FAILED" if rc else "")
            )
    if 3600 in ns.durations:
        for meth in ("wls", "consistent"):
            w, m = wall[(3600, f"estimate {meth}")], rss[(3600, f"estimate {meth}")]
            ok = w < 60.0 and m < 1.5
            failed |= not ok
            print(
                f"target 3600 s estimate {meth}: {w:.1f} s (< 60), {m:.2f} GB (< 1.5): "
                + ("met" if ok else "MISSED")
            )
    if 300 in ns.durations and 3600 in ns.durations:
        for meth in ("wls", "consistent"):
            r = rss[(3600, f"estimate {meth}")] / rss[(300, f"estimate {meth}")]
            ok = r <= 1.2
            failed |= not ok
            print(
                f"target flat estimate RSS ({meth}): 3600 s / 300 s = {r:.2f} (<= 1.20): "
                + ("met" if ok else "MISSED")
            )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
