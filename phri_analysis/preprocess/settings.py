"""The ``[preprocess]`` section of a trial config, validated.

Keys (all optional)::

    [preprocess]
    mode = "smoothed"          # or "causal" (forward Kalman filter only)
    model = "ca"               # "ca" constant acceleration, "cj" constant jerk
    cutoff_hz = 10.0           # half-power frequency of the smoother (sets q)
    position_jerk_psd = 1e-3   # or: q directly (m²/s⁵ for "ca"); overrides cutoff_hz
    rate_hz = 1000.0           # common time base rate (default: the F/T rate)
    max_gap_s = 0.05           # longest gap that may be bridged by interpolation
    gap_factor = 2.5           # an interval > gap_factor x the nominal period is a gap
    max_trim_s = 0.5           # stream starts/ends may differ this much (trimmed, reported)
    edge_trim_s = 0.15         # filter start-up/run-out dropped at both ends of TrialSignals
    on_gap = "error"           # or "trim": keep the longest clean stretch, reported
    align = true               # estimate the pose-vs-wrench clock offset when not given
    align_range_s = 0.05       # search range of the offset (s)
    mocap_max_gap_s = 0.1      # gaps of the optional mocap body beyond this become NaN
    mocap_align_range_s = 0.1  # search range of the mocap clock offset (s)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from phri_analysis.config import TrialConfig, check_section_keys
from phri_analysis.errors import ConfigError

__all__ = ["PreprocessSettings", "settings_from_config"]


@dataclass(frozen=True)
class PreprocessSettings:
    """Validated ``[preprocess]`` options (see the module docstring)."""

    mode: str = "smoothed"
    model: str = "ca"
    cutoff_hz: float = 10.0
    position_jerk_psd: float | None = None
    rate_hz: float | None = None
    max_gap_s: float = 0.05
    gap_factor: float = 2.5
    max_trim_s: float = 0.5
    edge_trim_s: float = 0.15
    on_gap: str = "error"
    align: bool = True
    align_range_s: float = 0.05
    mocap_max_gap_s: float = 0.1
    mocap_align_range_s: float = 0.1

    def __post_init__(self) -> None:
        where = "[preprocess]"
        choices = {
            "mode": ("smoothed", "causal"),
            "model": ("ca", "cj"),
            "on_gap": ("error", "trim"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                got = getattr(self, name)
                msg = f"{where} {name}: expected one of {', '.join(allowed)}, got {got!r}"
                raise ConfigError(msg)
        if not isinstance(self.align, bool):
            msg = f"{where} align: expected true or false, got {self.align!r}"
            raise ConfigError(msg)
        positive = (
            "cutoff_hz",
            "max_gap_s",
            "gap_factor",
            "align_range_s",
            "mocap_max_gap_s",
            "mocap_align_range_s",
        )
        optional_positive = ("position_jerk_psd", "rate_hz")
        non_negative = ("max_trim_s", "edge_trim_s")
        for name in (*positive, *optional_positive, *non_negative):
            value = getattr(self, name)
            if value is None and name in optional_positive:
                continue
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            ok = (
                ok
                and bool(np.isfinite(value))
                and (value >= 0 if name in non_negative else value > 0)
            )
            if not ok:
                msg = f"{where} {name}: expected a positive number, got {value!r}"
                raise ConfigError(msg)
            object.__setattr__(self, name, float(value))
        if self.gap_factor <= 1.0:
            msg = f"{where} gap_factor: must exceed 1, got {self.gap_factor!r}"
            raise ConfigError(msg)


def settings_from_config(config: TrialConfig | None, **overrides: Any) -> PreprocessSettings:
    """Read ``config.section("preprocess")``; unknown keys are errors naming the known ones.

    ``overrides`` with value ``None`` are ignored (keyword arguments not given).
    """
    raw: Mapping[str, Any] = {} if config is None else config.section("preprocess")
    known = {f.name for f in fields(PreprocessSettings)}
    src = (config.source if config is not None else None) or "config"
    check_section_keys(raw, known, where=src, section="preprocess")
    settings = PreprocessSettings(**dict(raw))
    given = {k: v for k, v in overrides.items() if v is not None}
    return replace(settings, **given) if given else settings
