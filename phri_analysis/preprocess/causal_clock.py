"""A causal clock offset: the pose-vs-F/T offset from the data up to each time only.

:func:`~phri_analysis.preprocess.preprocess` searches the offset over the whole record
(its most rotating ``ALIGN_WINDOW_S``), which a controller never has (issue 21.4).
:func:`causal_offset_schedule` reruns the same search (the pipeline's, through
:func:`~phri_analysis.preprocess.align.estimate_pose_offset`) on the growing prefix:

* updates at ``every_s``, ``2 every_s``, ... of data; once ``growth`` times the data
  so far is longer, at that interval (every 25 % of the elapsed time by default: the
  total cost is a fixed multiple of one whole-record search, however long the record);
* the update at ``t`` uses the samples of every stream stamped at most
  ``t - align_range_s`` (on their own clocks): the pose samples a controller has at
  ``t`` whatever the offset within the search range;
* the offset is 0 until a search is identifiable and not weak
  (:attr:`~phri_analysis.preprocess.align.OffsetEstimate.weak`, "enough excitation");
  from then on every identifiable search is applied, weak or not (it saw more data
  than the one before, and the whole-record search uses a weak one too: a light
  object's first short prefix can give a deep but wrong curve, 40 ms for a planted 7,
  that only the later, weak searches correct); a flat or failed search holds the
  value in force; a change smaller than a tenth of the sample period is not applied
  (it moves no zero-order-hold sample).

:func:`preprocess_causal_clock` preprocesses causally with that schedule: from each
change on, the samples are those of the causal preprocessing with the new offset (the
forward filter rerun over the buffered past with it, so no step enters the
kinematics); the samples before it stay as they were.  Every output sample therefore
depends on the data up to its time only (tested by altering every later sample).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.errors import PreprocessError
from phri_analysis.preprocess.pipeline import (
    _align_window,
    _Loaded,
    _offset_estimate,
    _prepare,
    preprocess,
)
from phri_analysis.preprocess.resample import TimedStream
from phri_analysis.preprocess.signals import TrialSignals
from phri_analysis.recording import Recording

__all__ = [
    "CAUSAL_EVERY_S",
    "CAUSAL_GROWTH",
    "CausalOffsetSchedule",
    "OffsetUpdate",
    "causal_offset_schedule",
    "preprocess_causal_clock",
]

#: Seconds of data between two causal offset searches (at first).
CAUSAL_EVERY_S = 1.0
#: Later, a search each time the data grows by this fraction.
CAUSAL_GROWTH = 0.25


@dataclass(frozen=True)
class OffsetUpdate:
    """One causal search of the clock offset.

    Parameters
    ----------
    t_s : float
        When (trial time base, s): the search used the samples stamped at most
        ``t_s - align_range_s``; ``offset_s`` applies from ``t_s`` on.
    estimate_s : float or None
        What the search found (pose minus F/T, s); None when flat or failed.
    status : str
        ``estimated`` (applied), ``weak`` (the residual hardly depends on the offset:
        held before the first ``estimated``, applied after it), ``not identifiable``
        (held: flat), or ``failed: <why>`` (held: too few samples, minimum at the edge
        of the range).
    offset_s : float
        The offset in force from ``t_s`` on, s.
    """

    t_s: float
    estimate_s: float | None
    status: str
    offset_s: float


@dataclass(frozen=True)
class CausalOffsetSchedule:
    """The causal clock offset of one recording (module docstring).

    Parameters
    ----------
    updates : tuple of OffsetUpdate
        Every search, in time order.
    every_s, growth : float
        The cadence used (:data:`CAUSAL_EVERY_S`, :data:`CAUSAL_GROWTH`).
    start_s : float, default 0.0
        The offset in force before the first applied estimate, s.
    """

    updates: tuple[OffsetUpdate, ...]
    every_s: float
    growth: float
    start_s: float = 0.0

    def offset_at(self, t_s: float) -> float:
        """The offset in force at ``t_s`` (trial time, s)."""
        value = self.start_s
        for u in self.updates:
            if u.t_s > t_s:
                break
            value = u.offset_s
        return value

    @property
    def final_s(self) -> float:
        """The offset in force at the end of the record, s."""
        return self.updates[-1].offset_s if self.updates else self.start_s

    @property
    def changes(self) -> tuple[tuple[float, float], ...]:
        """``(from_s, offset_s)`` at each change of the offset in force (the start first)."""
        out = [(0.0, self.start_s)]
        for u in self.updates:
            if u.offset_s != out[-1][1]:
                out.append((u.t_s, u.offset_s))
        return tuple((float(t), float(v)) for t, v in out)

    @property
    def first_applied_s(self) -> float | None:
        """When the first estimate was applied (trial time, s); None: never."""
        return next((u.t_s for u in self.updates if u.status == "estimated"), None)

    def describe(self) -> str:
        """One line for the user: the cadence, when it was first determined, the last value."""
        first = self.first_applied_s
        cadence = (
            f"every {self.every_s:g} s of data, later every {100 * self.growth:g} % of the "
            "elapsed time"
            if self.growth > 0
            else f"every {self.every_s:g} s of data"
        )
        if first is None:
            held = sum(u.status == "weak" for u in self.updates)
            why = f"{held} weak" if held else "none identifiable"
            return (
                f"clock offset estimated causally ({len(self.updates)} searches, {cadence}): "
                f"never determined ({why}), {1e3 * self.start_s:.2f} ms used throughout"
            )
        return (
            f"clock offset estimated causally from the data up to each time "
            f"({len(self.updates)} searches, {cadence}): {1e3 * self.start_s:.2f} ms until "
            f"{first:.2f} s, {len(self.changes) - 1} change(s), {1e3 * self.final_s:.2f} ms "
            "at the end; the replay is strictly causal"
        )


def _prefix(loaded: _Loaded, t_max_s: float) -> _Loaded:
    """``loaded`` with every stream cut to the samples stamped at most ``t_max_s``."""

    def cut(ts: TimedStream) -> TimedStream:
        keep = ts.t_s <= t_max_s
        return TimedStream(ts.name, ts.t_s[keep], ts.values[keep], ts.notes)

    streams = {n: cut(ts) for n, ts in loaded.streams.items()}
    return _Loaded(loaded.t_ref_ns, streams, None, loaded.rate_hz, loaded.notes)


def _update_times(t_end_s: float, every_s: float, growth: float) -> list[float]:
    out: list[float] = []
    t = every_s
    while t <= t_end_s:
        out.append(t)
        t += max(every_s, growth * t)
    return out


def causal_offset_schedule(
    recording: Recording,
    config: TrialConfig | None = None,
    *,
    every_s: float = CAUSAL_EVERY_S,
    growth: float = CAUSAL_GROWTH,
) -> CausalOffsetSchedule:
    """The pose-minus-F/T offset at each time from the data up to that time (module docstring).

    Parameters
    ----------
    recording : Recording
        The trial (its ``[calibration]`` applied here, as :func:`preprocess` does).
    config : TrialConfig, optional
        Its setup (default the paper's); ``[preprocess] align_range_s`` is the search
        range, and the cut-off of each search (the samples ``align_range_s`` old).
    every_s : float, default :data:`CAUSAL_EVERY_S`
        Seconds of data between searches (> 0).
    growth : float, default :data:`CAUSAL_GROWTH`
        Later, a search each time the data grows by this fraction (>= 0; 0: always
        ``every_s``).

    Returns
    -------
    CausalOffsetSchedule

    Raises
    ------
    PreprocessError
        A bad cadence, or the recording's own errors (:func:`preprocess`'s).
    """
    if not (np.isfinite(every_s) and every_s > 0 and np.isfinite(growth) and growth >= 0):
        msg = f"causal clock offset: every_s must be > 0 and growth >= 0, got {every_s}, {growth}"
        raise PreprocessError(msg)
    cfg = config or paper_setup()
    prep = _prepare(recording, cfg, "causal")
    settings, loaded = prep.settings, prep.loaded
    t_end = min(float(ts.t_s[-1]) for ts in loaded.streams.values())
    dt = 1.0 / loaded.rate_hz
    lag = settings.align_range_s
    updates: list[OffsetUpdate] = []
    value = 0.0
    started = False
    for t in _update_times(t_end, every_s, growth):
        try:
            est = _offset_estimate(
                _align_window(_prefix(loaded, t - lag), settings), cfg, settings
            )
        except PreprocessError as err:  # too few samples yet, minimum at the edge, a gap
            updates.append(OffsetUpdate(t, None, f"failed: {err}", value))
            continue
        if not est.identifiable or est.offset_s is None:
            updates.append(OffsetUpdate(t, None, "not identifiable", value))
        else:
            started = started or not est.weak
            if started and abs(est.offset_s - value) > 0.1 * dt:
                value = est.offset_s
            status = "weak" if est.weak else "estimated"
            updates.append(OffsetUpdate(t, est.offset_s, status, value))
    return CausalOffsetSchedule(tuple(updates), float(every_s), float(growth))


_SPLICED = (
    "t_s",
    "y",
    "a",
    "g",
    "omega",
    "omega_dot",
    "u_robot_r",
    "u_human_r",
    "f_human_w",
    "f_human_sensor",
    "p_w_r",
    "q_w_r_xyzw",
)


def preprocess_causal_clock(
    recording: Recording,
    config: TrialConfig | None = None,
    *,
    every_s: float = CAUSAL_EVERY_S,
    growth: float = CAUSAL_GROWTH,
    schedule: CausalOffsetSchedule | None = None,
) -> TrialSignals:
    """Causal preprocessing with the causal clock offset (module docstring).

    A configured offset (``[clock] pose_minus_ft_s``) or ``[preprocess] align = false``
    needs no search: then this is ``preprocess(recording, config, mode="causal")``.

    Parameters
    ----------
    recording : Recording
        The trial.
    config : TrialConfig, optional
        Its setup (default the paper's).
    every_s, growth : float
        The cadence of the searches (:func:`causal_offset_schedule`).
    schedule : CausalOffsetSchedule, optional
        One already found (the searches are not rerun).

    Returns
    -------
    TrialSignals
        ``log.clock_offset_source`` is ``causal``, ``log.clock_offset_s`` the final
        offset, ``log.clock_offset_schedule`` its changes, and a note says how it was
        found (:meth:`CausalOffsetSchedule.describe`); ``p_w_h_mocap`` is None (the
        mocap's own clock is not aligned here).
    """
    cfg = config or paper_setup()
    if cfg.clock.pose_minus_ft_s is not None or not cfg.preprocess.align:
        return preprocess(recording, cfg, mode="causal")
    sch = (
        schedule
        if schedule is not None
        else causal_offset_schedule(recording, cfg, every_s=every_s, growth=growth)
    )
    changes = sch.changes
    parts: dict[str, list[np.ndarray]] = {k: [] for k in _SPLICED}
    first: TrialSignals | None = None
    for i, (t_from, off) in enumerate(changes):
        t_to = changes[i + 1][0] if i + 1 < len(changes) else np.inf
        # the grid is k / rate on every run: the segments meet without a gap or overlap
        sig = preprocess(recording, cfg, mode="causal", clock_offset_s=off, align=False)
        first = first or sig
        sel = (sig.t_s >= t_from) & (sig.t_s < t_to)
        for k in _SPLICED:
            parts[k].append(np.asarray(getattr(sig, k))[sel])
    assert first is not None  # changes holds the start at least
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    log = replace(
        first.log,
        clock_offset_s=sch.final_s,
        clock_offset_source="causal",
        clock_offset_schedule=changes,
        notes=(*first.log.notes, sch.describe()),
    )
    return TrialSignals(
        **arrays,
        p_w_h_mocap=None,  # the mocap clock is not aligned here (no online estimator uses it)
        metadata=first.metadata,
        log=log,
    )
