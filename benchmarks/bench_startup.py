"""Whole-process start-up and import time: phri beside the interpreter and a rosbags script.

Every figure is the wall time of a whole process (fork, interpreter start, imports, work,
exit), best of N, measured side by side in one run:

* ``python -c pass``: the floor any Python command pays;
* ``phri --version``: target within 0.3 s;
* ``phri info small.mcap`` (a 2 s simulated trial): target within 0.5 s;
* ``phri import trial.mcap out.parquet`` of a 200 s simulated trial against the
  straightforward script (rosbags' ``AnyReader`` + ``deserialize_cdr`` per message, each
  stream into numpy, written to Parquet with pandas; ``benchmarks/_rosbags_import.py``):
  target at least 8x faster.

    .venv/bin/python benchmarks/bench_startup.py [--repeat 7] [--duration 200]

The children run without ``PYTHONDONTWRITEBYTECODE`` (this sandbox sets it): with it,
every phri process compiles phri's own sources anew (~0.1 s), which no installed copy
does after its first run; best of N assumes warm caches, so bytecode is cached too.
Both sides of every comparison run in that same environment.

Exit status 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent
PHRI = str(BIN / "phri")
TARGET_VERSION_S = 0.3
TARGET_INFO_S = 0.5
TARGET_IMPORT_SPEEDUP = 8.0


#: The children's environment: bytecode may be cached (see the module docstring).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _best(cmd: Sequence[str], repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(
            cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV
        )
        best = min(best, time.perf_counter() - t0)
    return best


def _simulate(out: Path, duration: float) -> None:
    cmd = [PHRI, "simulate", "trial", str(out), "--duration", str(duration), "--format", "mcap"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=ENV)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--duration", type=float, default=200.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "small").mkdir()
        (d / "long").mkdir()
        small, long = d / "small" / "trial.mcap", d / "long" / "trial.mcap"
        _simulate(small, 2.0)
        _simulate(long, args.duration)
        out = d / "out.parquet"
        t_pass = _best([sys.executable, "-c", "pass"], args.repeat)
        t_version = _best([PHRI, "--version"], args.repeat)
        t_info = _best([PHRI, "info", str(small)], args.repeat)
        r = max(2, args.repeat // 2)
        t_import = _best([PHRI, "import", str(long), str(out), "--force"], r)
        base = [sys.executable, str(HERE / "_rosbags_import.py"), str(long), str(d / "b.parquet")]
        t_base = _best(base, r)
    speedup = t_base / t_import
    ok_v, ok_i, ok_imp = (
        t_version <= TARGET_VERSION_S,
        t_info <= TARGET_INFO_S,
        speedup >= TARGET_IMPORT_SPEEDUP,
    )
    print(f"whole process, best of {args.repeat} (import: best of {r})")
    print(f"  python -c pass                 {t_pass:7.3f} s")
    print(f"  phri --version                 {t_version:7.3f} s   target <= {TARGET_VERSION_S} s")
    print(f"  phri info small.mcap (2 s)     {t_info:7.3f} s   target <= {TARGET_INFO_S} s")
    print(f"  rosbags-per-message script     {t_base:7.3f} s   ({args.duration:.0f} s trial)")
    print(
        f"  phri import                    {t_import:7.3f} s   {speedup:.1f}x the script, "
        f"target >= {TARGET_IMPORT_SPEEDUP}x"
    )
    for name, ok in (("--version", ok_v), ("info", ok_i), ("import", ok_imp)):
        print(f"  {name:10s} {'met' if ok else 'MISSED'}")
    return 0 if ok_v and ok_i and ok_imp else 1


if __name__ == "__main__":
    sys.exit(main())
