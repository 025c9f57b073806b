"""Filtering, SO(3) derivatives and alignment: Recording -> TrialSignals."""

from phri_analysis.preprocess.align import OffsetEstimate, estimate_pose_offset
from phri_analysis.preprocess.filtering import SignalFilter, make_signal_filter
from phri_analysis.preprocess.kalman import (
    LtiModel,
    integrator_model,
    kalman_filter,
    q_from_cutoff,
    rts_smoother,
)
from phri_analysis.preprocess.pipeline import (
    HumanForceSignals,
    preprocess,
    preprocess_human_force,
)
from phri_analysis.preprocess.settings import PreprocessSettings, settings_from_config
from phri_analysis.preprocess.signals import Gap, ProcessingLog, TrialSignals

__all__ = [
    "Gap",
    "HumanForceSignals",
    "LtiModel",
    "OffsetEstimate",
    "PreprocessSettings",
    "ProcessingLog",
    "SignalFilter",
    "TrialSignals",
    "estimate_pose_offset",
    "integrator_model",
    "kalman_filter",
    "make_signal_filter",
    "preprocess",
    "preprocess_human_force",
    "q_from_cutoff",
    "rts_smoother",
    "settings_from_config",
]
