"""Benchmark: estimation accuracy on every sensor setup and pose source, one row per setup.

Each setup is simulated by the simulator (30 s, the paper's square-wave excitation and
sensor noise, random carried objects), written to a recording file, read back with
``sources.read_trial`` (so the pose source, the TF chain or the joints + URDF, is
exercised), preprocessed and estimated with the default method (wls):

* ``paper``  — the paper's two sensors (ft_robot + ft_human), PoseStamped: the baseline;
* ``wrist``  — one F/T sensor between flange and object (data/configs/wrist_setup.toml);

Targets (the paper setup's, docs/MATH.md / issue 11): worst mass error < 0.2 %, CoM
< 1 mm per axis, every inertia entry < 2 % of the largest principal moment, over all
seeds.  ``--seeds N`` (default 6), ``--quick`` (2 seeds).  Exit 1 on a miss.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MASS_PCT, COM_MM, INERTIA_PCT = 0.2, 1.0, 2.0
REPO = Path(__file__).resolve().parents[1]


def errors(theta: np.ndarray, truth) -> tuple[float, float, float]:
    """Mass %, worst CoM mm, worst inertia entry % of the largest principal moment."""
    th = truth.theta
    jmax = float(np.max(np.linalg.eigvalsh(truth.body.inertia_com_kg_m2)))
    return (
        100 * abs(theta[0] - th[0]) / th[0],
        float(1000 * np.max(np.abs(theta[1:4] / theta[0] - truth.body.com_m))),
        float(100 * np.max(np.abs(theta[4:] - th[4:])) / jmax),
    )


def run_setup(name: str, seed: int, folder: Path) -> tuple[tuple[float, float, float], float]:
    from phri_analysis.estimation import estimate
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import random_carried_object
    from phri_analysis.simulate.setups import simulate_setup
    from phri_analysis.sources import read_trial

    rng = np.random.default_rng(seed)
    body = random_carried_object(rng)
    written = simulate_setup(name, folder / f"{name}_{seed}", rng=rng, body=body, fmt="mcap")
    t0 = time.perf_counter()
    rec = read_trial(written.path, written.config)
    t_read = time.perf_counter() - t0
    sig = preprocess(rec, written.config)
    est = estimate(sig, config=written.config)
    return errors(est.theta, written.truth), t_read


def main() -> int:
    from phri_analysis.simulate.setups import SETUPS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    seeds = list(range(2 if args.quick else max(1, args.seeds)))
    t0 = time.perf_counter()
    print(f"{len(seeds)} seeds per setup, random carried objects, 30 s paper excitation, wls")
    print(
        f"{'setup':8s} {'worst dm %':>10s} {'worst dc mm':>11s} {'worst dJ %Jmax':>14s} "
        f"{'read s':>7s}  targets < {MASS_PCT} % / < {COM_MM} mm / < {INERTIA_PCT} %  ok"
    )
    missed = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in SETUPS:
            errs, reads = [], []
            for seed in seeds:
                e, t_read = run_setup(name, seed, Path(tmp))
                errs.append(e)
                reads.append(t_read)
            m, c, j = (max(e[k] for e in errs) for k in range(3))
            ok = m < MASS_PCT and c < COM_MM and j < INERTIA_PCT
            if not ok:
                missed.append(name)
            print(
                f"{name:8s} {m:10.4f} {c:11.4f} {j:14.3f} {min(reads):7.2f}  "
                f"{'(baseline)' if name == 'paper' else '':>38s}  {'yes' if ok else 'MISSED'}"
            )
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s; the machine is shared)")
    if missed:
        print("TARGETS MISSED: " + ", ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
