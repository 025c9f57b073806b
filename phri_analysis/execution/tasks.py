"""Per-trial task functions that workers import by name (pure: path + config in).

They import the pipeline stages inside the function, so that importing the
execution layer costs nothing and a worker loads only what it runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from phri_analysis.config import TrialConfig

__all__ = ["ESTIMATION_METHODS", "EstimateTask", "estimate_recording", "jsonable"]

ESTIMATION_METHODS = ("rls", "ols", "wls", "tls", "consistent")


@dataclass(frozen=True)
class EstimateTask:
    """Re-estimate one recording.

    path : the recording (file or folder) — read by the worker itself
    config : the resolved trial configuration
    method, offsets, mode : as in :func:`phri_analysis.estimation.estimate` and
        :func:`phri_analysis.preprocess.preprocess`
    """

    path: Path
    config: TrialConfig
    method: str = "wls"
    offsets: bool = False
    mode: str = "smoothed"


def jsonable(value: Any) -> Any:
    """Plain JSON types: arrays to lists, numpy scalars to Python, NaN/inf to None."""
    import numpy as np

    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def estimate_recording(task: EstimateTask) -> dict[str, Any]:
    """read_trial -> preprocess -> estimate -> ``Estimate.to_dict()`` (JSON types); a long
    recording in blocks (:mod:`phri_analysis.streamed`: an MCAP file decoded in pieces,
    anything else read whole and moved to disk first)."""
    from phri_analysis.estimation import estimate
    from phri_analysis.preprocess import preprocess
    from phri_analysis.recording import Recording
    from phri_analysis.streamed import estimate_spill, trial_spill

    rec, sp = trial_spill(task.path, task.config, method=task.method, command="batch estimate")
    est = None
    if sp is not None:  # long: in blocks (bounded memory)
        done = estimate_spill(
            sp,
            task.path,
            task.config,
            method=task.method,
            offsets=task.offsets,
            causal=task.mode == "causal",
        )
        if isinstance(done, Recording):  # stamps that step back: the whole arrays after all
            rec = done
        else:
            est = done
    if est is None:
        assert rec is not None
        signals = preprocess(rec, task.config, mode=task.mode)
        est = estimate(signals, method=task.method, offsets=task.offsets, config=task.config)
    out: dict[str, Any] = jsonable(est.to_dict())
    return out
