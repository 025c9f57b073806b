"""TrialSignals: what preprocessing hands to estimation and to the study."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.dynamics import regressor

__all__ = ["Gap", "ProcessingLog", "TrialSignals"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Gap:
    """A stretch of a stream without samples.

    Parameters
    ----------
    stream : stream name; start_s, stop_s : on the trial time base (s);
    bridged : True when it was interpolated over (it was within the limit).
    """

    stream: str
    start_s: float
    stop_s: float
    bridged: bool

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


@dataclass(frozen=True)
class ProcessingLog:
    """What preprocessing did, for the report and ``phri info``.

    Parameters
    ----------
    mode : ``smoothed`` (RTS, zero phase) or ``causal`` (forward filter only)
    filters : a description per signal (model, noise parameters)
    clock_offset_s : pose minus wrench offset used (estimated or configured)
    clock_offset_source : ``estimated`` (from the whole record), ``causal`` (from the
    data up to each time, :mod:`~phri_analysis.preprocess.causal_clock`), ``config``,
    ``keyword`` or ``none``
    clock_offset_schedule : ``(from_s, offset_s)`` pairs of a ``causal`` offset: the
    offset in force from each time on (trial base, s); () otherwise
    mocap_offset_s : mocap minus wrench offset used, or None
    gaps : every gap found, bridged or not
    trimmed_s : (start, stop) of the common window on the source clock
    notes : anything else worth telling the user
    """

    mode: str
    filters: Mapping[str, str] = field(default_factory=dict)
    clock_offset_s: float | None = None
    clock_offset_source: str = "none"
    clock_offset_schedule: tuple[tuple[float, float], ...] = ()
    mocap_offset_s: float | None = None
    gaps: tuple[Gap, ...] = ()
    trimmed_s: tuple[float, float] | None = None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class TrialSignals:
    """Filtered, aligned signals of one trial on one time base.

    Parameters
    ----------
    t_s : shape (N,) — seconds from the trial's start, uniform (the F/T rate)
    y : shape (N, 6) — total wrench on the object in r about r's origin (16), N, N m
    a : shape (N, 3) — linear acceleration of r's origin, in r, m/s²
    g : shape (N, 3) — gravity in r, m/s²
    omega : shape (N, 3) — angular velocity in r, rad/s
    omega_dot : shape (N, 3) — angular acceleration in r, rad/s²
    u_robot_r, u_human_r : shape (N, 6) — each partner's wrench moved to r
    f_human_w : shape (N, 3) — the human's force in the world frame, N
    f_human_sensor : shape (N, 3) — the human's force in the handle sensor frame, N
    p_w_r : shape (N, 3), q_w_r_xyzw : shape (N, 4) — pose of r in w
    p_w_h_mocap : shape (N, 3) or None — the human's tracked position in w (m)
    metadata : trial, subject, condition, source_path, config, ...
    log : :class:`ProcessingLog`
    """

    t_s: Array
    y: Array
    a: Array
    g: Array
    omega: Array
    omega_dot: Array
    u_robot_r: Array
    u_human_r: Array
    f_human_w: Array
    f_human_sensor: Array
    p_w_r: Array
    q_w_r_xyzw: Array
    p_w_h_mocap: Array | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)
    log: ProcessingLog = field(default_factory=lambda: ProcessingLog(mode="smoothed"))

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def dt_s(self) -> float:
        """Sample period (s)."""
        return float(self.t_s[1] - self.t_s[0]) if len(self.t_s) > 1 else float("nan")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if len(self.t_s) else 0.0

    def regressor(self) -> Array:
        """Φ (18) for every sample, shape (N, 6, 10)."""
        return regressor(self.a, self.g, self.omega, self.omega_dot)

    def slice(self, start: int, stop: int) -> TrialSignals:
        """Samples ``start:stop`` (a new object; arrays are views)."""
        s = slice(start, stop)
        return TrialSignals(
            t_s=self.t_s[s],
            y=self.y[s],
            a=self.a[s],
            g=self.g[s],
            omega=self.omega[s],
            omega_dot=self.omega_dot[s],
            u_robot_r=self.u_robot_r[s],
            u_human_r=self.u_human_r[s],
            f_human_w=self.f_human_w[s],
            f_human_sensor=self.f_human_sensor[s],
            p_w_r=self.p_w_r[s],
            q_w_r_xyzw=self.q_w_r_xyzw[s],
            p_w_h_mocap=None if self.p_w_h_mocap is None else self.p_w_h_mocap[s],
            metadata=self.metadata,
            log=self.log,
        )
