"""Benchmark: ``phri study run`` on the paper's simulated study (5 x 3 x 20 = 300 trials,
10 s each, MCAP), with --jobs 1 and --jobs 2.  Target: under 60 s with two jobs.

Printed beside it, measured in the same run: the baseline of the straightforward
per-trial path (full 1 kHz preprocessing with the clock-offset search, as ``phri
estimate`` does) on a few trials, scaled to 300 trials on one core.  Also prints
the paper's finding as it comes out of the study (interaction error per axis).

Also states the report folder's size (index.html, trials.html with every trial's
interactive page, the CSV tables, figures): the study's recordings stay outside it.

Environment: PHRI_BENCH_STUDY=<folder> reuses an existing simulated study.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 60.0


def _phri() -> str:
    exe = Path(sys.executable).with_name("phri")
    return str(exe) if exe.exists() else "phri"


def _run(study: Path, out: Path, jobs: int) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(
        [_phri(), "study", "run", str(study), "--out", str(out), "--jobs", str(jobs), "--force"],
        capture_output=True,
        text=True,
    )
    elapsed = time.perf_counter() - t0
    if res.returncode != 0:
        print(res.stdout, res.stderr, sep="\n")
        msg = f"phri study run --jobs {jobs} exited {res.returncode}"
        raise SystemExit(msg)
    return elapsed


def _baseline(study: Path, n: int = 3) -> float:
    """Seconds per trial of the straightforward path (1 kHz, aligned preprocessing + OLS)."""
    from phri_analysis.config import paper_setup
    from phri_analysis.estimation import estimate
    from phri_analysis.io import read_recording
    from phri_analysis.preprocess import preprocess
    from phri_analysis.study.manifest import read_manifest

    rows = read_manifest(study).rows[:n]
    cfg = paper_setup()
    t0 = time.perf_counter()
    for r in rows:
        estimate(preprocess(read_recording(r.path, cfg), cfg), method="ols")
    return (time.perf_counter() - t0) / len(rows)


def main() -> int:
    from phri_analysis.simulate.study import simulate_study

    given = os.environ.get("PHRI_BENCH_STUDY")
    with tempfile.TemporaryDirectory() as tmp:
        if given:
            study = Path(given)
        else:
            t0 = time.perf_counter()
            simulate_study(Path(tmp) / "study", seed=0, subjects=5, trials=20, jobs=2)
            study = Path(tmp) / "study"
            print(f"(simulated the 300-trial study in {time.perf_counter() - t0:.1f} s)")
        per_trial = _baseline(study)
        t1 = _run(study, Path(tmp) / "rep1", 1)
        t2 = _run(study, Path(tmp) / "rep2", 2)
        rep = Path(tmp) / "rep2"
        metrics = json.loads((rep / "metrics.json").read_text())
        sizes = {f.name: f.stat().st_size for f in rep.rglob("*") if f.is_file()}
        data_mb = sum(f.stat().st_size for f in study.rglob("*") if f.is_file()) / 1e6
    print(
        f"baseline (1 kHz aligned preprocessing per trial): {per_trial:.3f} s/trial "
        f"-> 300 trials on 1 core ~ {300 * per_trial:.0f} s"
    )
    print(f"phri study run, 300 trials, --jobs 1: {t1:.1f} s")
    print(f"phri study run, 300 trials, --jobs 2: {t2:.1f} s   (target < {TARGET_S:.0f} s)")
    total = sum(sizes.values()) / 1e6
    parts = ", ".join(
        f"{n} {sizes[n] / 1e6:.2f} MB"
        for n in ("index.html", "trials.html", "trials.csv", "metrics.json")
        if n in sizes
    )
    print(
        f"report folder: {total:.1f} MB ({parts}); the recordings, {data_mb:.0f} MB, "
        "stay outside it"
    )
    for cond, s in metrics["interaction_error"].items():
        mean = ", ".join(f"{v:.2f}" for v in s["mean"])
        mx = ", ".join(f"{v:.2f}" for v in s["max"])
        print(f"  {cond:<9} interaction error mean [{mean}] max [{mx}] (x, y, z)")
    print(
        "  paper:    proposed mean [1.3, 1.0, 1.0] max [2.4, 1.5, 1.2]; "
        "naive mean [2.3, 3.8, 1.4] max [3.6, 6.0, 2.1]"
    )
    for t in metrics["tests"]:
        if t["method"] in ("paired_t", "mixedlm"):
            print(
                f"  {t['method']:<8} {t['model'] or '':<16} {t['contrast']:<22} {t['axis']}: "
                f"{t['estimate']:+.2f} p_holm {t['p_holm']:.3g}"
            )
    s0 = metrics["sensitivity"][0]
    print(
        f"  sensitivity: {s0['n_subjects']} subjects, paired t detects d_z >= "
        f"{s0['min_dz']:.2f} at 80 % power (alpha {s0['alpha']})"
    )
    ok = t2 < TARGET_S
    print("PASS" if ok else "FAIL: --jobs 2 missed the target")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
