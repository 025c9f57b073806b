"""The simulated study reproduces the paper's interaction-error pattern (V-C, Fig. 5).

Scored by the study analysis itself (phri_analysis.study.interaction) on the true
human force of a small in-memory study: the proposed command stays like the
reference, the naive one disturbs y (the yaw drag) most and z clearly.
"""

from __future__ import annotations

import numpy as np

from phri_analysis.simulate import simulate_study_trial
from phri_analysis.simulate.models import default_subjects
from phri_analysis.study.interaction import interaction_error, trial_force


def _small_study(seed: int, subjects: int, trials: int) -> dict[str, np.ndarray]:
    gen = np.random.default_rng(seed)
    forces = []
    for subj in default_subjects(subjects, gen):
        for cond in ("reference", "proposed", "naive"):
            for k in range(trials):
                tr = simulate_study_trial(
                    rng=np.random.default_rng(gen.integers(2**63)),
                    condition=cond,
                    subject=subj,
                    trial=k + 1,
                    duration_s=10.0,
                ).truth
                forces.append(
                    trial_force(
                        tr.t_s, tr.f_human_w, subject=subj.name, condition=cond, trial=str(k)
                    )
                )
    ie = interaction_error(forces)
    return {c: np.asarray(ie.summary[c]["mean"]) for c in ("proposed", "naive")}


def test_interaction_error_pattern_matches_paper() -> None:
    err = _small_study(seed=11, subjects=3, trials=8)
    prop, naive = err["proposed"], err["naive"]
    # proposed is indistinguishable from the reference (paper: 1.3, 1.0, 1.0)
    assert np.all((prop > 0.6) & (prop < 1.6)), prop
    # naive drags the hand: y (yaw about r) most, z (pitch about r) clearly
    # (paper: 2.3, 3.8, 1.4)
    assert naive[1] > 2.0 * prop[1], (naive, prop)
    assert naive[2] > 1.2 * prop[2], (naive, prop)
    assert int(np.argmax(naive)) == 1, naive
    # same order of magnitude as the paper, not the 9x of an undamped vertical loop
    assert naive[1] < 8.0, naive
    assert naive[2] < 4.0, naive


def test_trial_variability_reaches_the_reference_spread() -> None:
    # the human re-grasps every trial: the weight share it carries varies, so the
    # reference's vertical force spreads by ~ sd(share) * m g across trials
    subj = default_subjects(1, np.random.default_rng(3))[0]
    z0 = []
    for k in range(8):
        tr = simulate_study_trial(
            rng=np.random.default_rng(50 + k), condition="reference", subject=subj, duration_s=0.5
        ).truth
        z0.append(tr.f_human_w[: len(tr.t_s) // 2, 2].mean())
        draw = subj.draw_trial(np.random.default_rng(k))
        assert draw.weight_share_sd == 0.0
        assert draw.impedance_jitter == 0.0
    expected = subj.weight_share_sd * 3.16 * 9.81
    assert 0.4 * expected < np.std(z0, ddof=1) < 2.5 * expected
