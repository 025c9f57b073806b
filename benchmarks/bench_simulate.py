"""Benchmark: ``simulate_study`` for the paper's study (5 subjects x 3 conditions x 20 trials,
10 s each, MCAP) on 2 worker processes.  Target: under 60 s.

Printed beside it, measured in the same run: the simulation alone of one 10 s trial
(no writing), scaled to the study's 300 trials on 2 cores, as the floor the writers add to.
"""

from __future__ import annotations

import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_S = 60.0


def main() -> int:
    from phri_analysis.simulate import SubjectModel, simulate_study, simulate_study_trial

    t0 = time.perf_counter()
    for cond in ("reference", "proposed", "naive"):
        simulate_study_trial(
            rng=np.random.default_rng(0), condition=cond, subject=SubjectModel(), duration_s=10.0
        )
    one = (time.perf_counter() - t0) / 3
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        simulate_study(Path(tmp) / "study", seed=0, subjects=5, trials=20, fmt="mcap", jobs=2)
        elapsed = time.perf_counter() - t0
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = ru.ru_utime + ru.ru_stime
        size = sum(p.stat().st_size for p in (Path(tmp) / "study").rglob("*") if p.is_file())
    print(
        f"simulate one 10 s trial (no writing): {one:.3f} s -> 300 trials on 2 cores ~ "
        f"{one * 150:.1f} s"
    )
    print(
        f"simulate_study 5 x 3 x 20 x 10 s, mcap, jobs=2: {elapsed:.1f} s "
        f"({size / 1e6:.0f} MB)  target < {TARGET_S:.0f} s"
    )
    print(
        f"  worker CPU {cpu:.1f} s (ideal wall on 2 idle cores ~ {cpu / 2:.1f} s); "
        f"load average at start {load:.1f}"
    )
    if elapsed > TARGET_S:
        print("TARGET MISSED")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
