"""Filtering, SO(3) derivatives and alignment: Recording -> TrialSignals."""

from phri_analysis.preprocess.signals import Gap, ProcessingLog, TrialSignals

__all__ = ["Gap", "ProcessingLog", "TrialSignals"]
