"""Benchmark: the simulated user study's interaction error beside the paper's (V-C).

Simulates the study in memory exactly as ``simulate_study(seed=...)`` draws it
(same subjects, plan and per-trial seeds), scores the true human force with
:func:`phri_analysis.study.interaction.interaction_error` (whole trial, L = 200)
and prints the time-mean and time-max per axis of the across-subject mean for
both conditions beside the paper's numbers, plus the mixed model's naive vs
proposed contrast.  ``phri study run`` on the written study gives the same
pattern from the recorded, preprocessed sensor force.

Exit 1 when the pattern fails: proposed < 1.6 on every axis, naive y > 2,
naive z > proposed z, naive y the largest naive axis.

    .venv/bin/python benchmarks/bench_study_calibration.py [--subjects 5] [--trials 20]
        [--seed 0] [--jobs 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

PAPER = {
    "proposed": {"mean": (1.3, 1.0, 1.0), "max": (2.4, 1.5, 1.2)},
    "naive": {"mean": (2.3, 3.8, 1.4), "max": (3.6, 6.0, 2.1)},
}
PROPOSED_MAX = 1.6
NAIVE_Y_MIN = 2.0


def _one(args: tuple[Any, ...]) -> tuple[str, str, int, np.ndarray]:
    from phri_analysis.simulate import simulate_study_trial
    from phri_analysis.study.interaction import trial_force

    seed_seq, cond, subject, trial, duration_s = args
    sim = simulate_study_trial(
        rng=np.random.default_rng(seed_seq),
        condition=cond,
        subject=subject,
        trial=trial,
        duration_s=duration_s,
    )
    tr = sim.truth
    f = trial_force(tr.t_s, tr.f_human_w, subject=subject.name, condition=cond, trial=str(trial)).f
    return subject.name, cond, trial, f


def simulated_forces(
    *, seed: int, subjects: int, trials: int, duration_s: float = 10.0, jobs: int = 2
) -> list[Any]:
    """TrialForce of every trial of ``simulate_study(seed=seed, ...)``, from the truth."""
    from phri_analysis.simulate import study_plan
    from phri_analysis.simulate.models import default_subjects
    from phri_analysis.study.interaction import TrialForce

    gen = np.random.default_rng(seed)
    models = default_subjects(subjects, gen)
    plan = study_plan(gen, subjects=len(models), trials=trials)
    seeds = np.random.SeedSequence(int(gen.integers(0, 2**63 - 1))).spawn(len(plan))
    args = [
        (ss, cond, models[s], k, duration_s) for (s, cond, k), ss in zip(plan, seeds, strict=True)
    ]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            rows = list(pool.map(_one, args, chunksize=8))
    else:
        rows = [_one(a) for a in args]
    return [TrialForce(subject=s, condition=c, trial=str(k), f=f) for s, c, k, f in rows]


def pattern_failures(summary: Any) -> list[str]:
    """What of the paper's pattern the summary misses (empty: all held)."""
    prop = np.asarray(summary["proposed"]["mean"])
    naive = np.asarray(summary["naive"]["mean"])
    out = []
    if not np.all(prop < PROPOSED_MAX):
        out.append(f"proposed mean {np.round(prop, 2)} not < {PROPOSED_MAX} on every axis")
    if not naive[1] > NAIVE_Y_MIN:
        out.append(f"naive y {naive[1]:.2f} not > {NAIVE_Y_MIN}")
    if not naive[2] > prop[2]:
        out.append(f"naive z {naive[2]:.2f} not > proposed z {prop[2]:.2f}")
    if int(np.argmax(naive)) != 1:
        out.append(f"naive y is not the largest naive axis: {np.round(naive, 2)}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=5)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()

    from phri_analysis.study.interaction import interaction_error
    from phri_analysis.study.stats import contrast_tests

    t0 = time.perf_counter()
    forces = simulated_forces(seed=a.seed, subjects=a.subjects, trials=a.trials, jobs=a.jobs)
    ie = interaction_error(forces)
    elapsed = time.perf_counter() - t0
    print(
        f"simulated study {a.subjects} x 3 x {a.trials} (seed {a.seed}), true human force, "
        f"world frame, whole trial, L = {ie.length}: {elapsed:.1f} s"
    )
    print(f"{'':9s}{'':5s}{'ours x, y, z':>22s}   {'paper x, y, z':>18s}")
    for cond in ("proposed", "naive"):
        for stat in ("mean", "max"):
            ours = ", ".join(f"{v:5.2f}" for v in ie.summary[cond][stat])
            paper = ", ".join(f"{v:4.1f}" for v in PAPER[cond][stat])
            print(f"{cond:9s}{stat:5s}{ours:>22s}   {paper:>18s}")
    sig = np.mean([ie.sigma_ref[s].mean(axis=0) for s in ie.subjects], axis=0)
    print(f"sigma_ref (time-mean, mean over subjects), N: {np.round(sig, 2)}")
    tests = contrast_tests(list(ie.trial_scores), methods=("mixedlm",))
    for t in tests:
        if (t.a, t.b) == ("proposed", "naive"):
            print(f"mixedlm {t.a} - {t.b} on {t.axis}: {t.estimate:+.2f} (p_holm {t.p_holm:.2g})")
    failures = pattern_failures(ie.summary)
    if failures:
        print("PATTERN MISSED: " + "; ".join(failures))
        return 1
    print(
        "pattern holds: proposed < 1.6 on every axis, naive y > 2 and the largest, "
        "naive z > proposed z"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
