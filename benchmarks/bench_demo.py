"""Benchmark: ``phri demo`` (what ``make demo`` runs once .venv exists).  Target: < 120 s.

Printed beside it, measured in the same run: the demo's own phases (identification run,
simulating the study, analysing it, the report), from its output line.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 120.0


def main() -> int:
    exe = Path(sys.executable).with_name("phri")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = subprocess.run(
            [
                str(exe) if exe.exists() else "phri",
                "demo",
                "--out",
                str(Path(tmp) / "demo"),
                "--force",
            ],
            capture_output=True,
            text=True,
        )
        elapsed = time.perf_counter() - t0
    print(res.stdout.strip())
    if res.returncode != 0:
        print(res.stderr[-3000:])
        print(f"FAIL: phri demo exited {res.returncode}")
        return 1
    print(f"phri demo: {elapsed:.1f} s   (target < {TARGET_S:.0f} s)")
    ok = elapsed < TARGET_S
    print("PASS" if ok else "FAIL: missed the target")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
