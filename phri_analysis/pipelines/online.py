"""``phri online compare``: every online estimator replayed over one recording and scored.

:func:`compare_recording` reads the trial through :func:`~phri_analysis.pipelines.fit_trial`
(the pose sources, ``[ft_sensors]``), preprocesses it causally (what a real-time
controller had; ``clock_offset="causal"`` estimates the clock offset from the data up to
each time too, when it is not configured), replays the online estimators and scores
them against the truth (a simulated trial's ``truth.json`` beside the recording) or else
the full-record batch fit (smoothed, the config's ``[estimation]`` method, default wls).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from phri_analysis._blas import single_threaded_blas
from phri_analysis.config import EstimationOptions, TrialConfig
from phri_analysis.errors import ConfigError
from phri_analysis.estimation.online.compare import OnlineComparison, compare_online
from phri_analysis.estimation.online.replay import ONLINE_METHODS

__all__ = ["CLOCK_OFFSET_MODES", "compare_recording"]


#: How ``compare_recording`` gets the clock offset when it is not configured.
CLOCK_OFFSET_MODES: tuple[str, ...] = ("whole", "causal")


def compare_recording(
    recording: str | os.PathLike[str],
    *,
    config: TrialConfig | None = None,
    methods: Sequence[str] = ONLINE_METHODS,
    clock_offset: str = "whole",
) -> OnlineComparison:
    """Read, preprocess causally, replay ``methods`` and score them (module docstring).

    Parameters
    ----------
    recording : the trial (file or folder); config : its setup (default the paper's);
    methods : a subset of :data:`~phri_analysis.estimation.online.ONLINE_METHODS`;
    clock_offset : when ``[clock] pose_minus_ft_s`` is not set, ``whole`` (default)
    estimates the pose-vs-F/T offset from the whole record (not strictly causal),
    ``causal`` from the data up to each time
    (:func:`~phri_analysis.preprocess.causal_clock.preprocess_causal_clock`); the notes
    say which was used.  On the spread (bench_online, a planted 7 ms) ``consistent``
    meets every target within 2 s on 37 % with ``whole`` and 28 % with ``causal`` (the
    first second runs at offset 0, the next on a 1 s estimate), right or honestly not
    determined on 95 % and 97 %: so ``whole`` stays the default.

    Returns
    -------
    OnlineComparison
    """
    from phri_analysis.config import paper_setup
    from phri_analysis.pipelines.fit import fit_trial
    from phri_analysis.pipelines.read import fit_recording
    from phri_analysis.preprocess import preprocess
    from phri_analysis.preprocess.causal_clock import preprocess_causal_clock
    from phri_analysis.report.online import truth_beside
    from phri_analysis.simulate.truth import read_truth

    if clock_offset not in CLOCK_OFFSET_MODES:
        msg = (
            f"clock offset: expected one of {', '.join(CLOCK_OFFSET_MODES)}, got {clock_offset!r}"
        )
        raise ConfigError(msg)
    cfg = config if config is not None else paper_setup()
    opts = EstimationOptions.from_config(cfg, {"static": False, "diagnose": False})
    rec = fit_trial(recording, cfg, opts, command="online compare", stage="read").recording
    assert rec is not None  # the read stage reads the recording whole
    with single_threaded_blas():
        if clock_offset == "causal":
            causal = preprocess_causal_clock(rec, cfg)
        else:
            causal = preprocess(rec, cfg, mode="causal")
    clock = (
        f"clock offset {1e3 * (causal.log.clock_offset_s or 0.0):.2f} ms "
        f"({causal.log.clock_offset_source})"
    )
    if causal.log.clock_offset_source == "estimated":
        # issue 21.4: the alignment searched the whole record, which a real-time
        # controller never has; the replay is causal given that offset only
        clock += (
            ", estimated from the whole record (its most rotating window, future samples "
            "included): the replay is causal given this offset, not strictly causal "
            "(--clock-offset causal estimates it from the past only; or set [clock] "
            "pose_minus_ft_s)"
        )
    elif causal.log.clock_offset_source == "causal":
        clock += f": {causal.log.notes[-1].removeprefix('clock offset ')}"
    notes = [f"causal preprocessing: {causal.log.filters.get('all', '')}", clock]
    truth_path = truth_beside(recording)
    if truth_path is not None:
        ref = read_truth(truth_path).theta
        label = "truth"
        notes.append(f"reference: {truth_path}")
    else:
        # the same recording, smoothed and fitted whole (one read)
        batch = fit_recording(rec, cfg, opts.replace(causal=False, blocks=False)).estimate
        ref, label = batch.theta, f"batch {batch.method}"
        notes.append(f"reference: the {batch.method} fit of the whole record (smoothed)")
    return compare_online(
        causal,
        ref,
        reference=label,
        methods=methods,
        config=cfg,
        source=str(recording),
        notes=notes,
    )
