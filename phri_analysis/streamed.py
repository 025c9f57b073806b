"""A long recording from file to a diagnosed fit in bounded memory (``phri estimate``).

An hour at 1 kHz is 3.6 M samples: ~600 MB of decoded streams, ~2 GB of
preprocessed channels, far more for the regressor.  For a file that can be read
in pieces (a bare MCAP file, :func:`phri_analysis.io.mcap.iter_mcap`), with a
topic pose source and a batch method that sums over samples (``ols``, ``wls``,
``consistent``):

1. the pieces are decoded once into a :class:`~phri_analysis.io.spill.Spill`
   (the decoded streams in a temporary folder, read back by rows);
2. recordings of fewer than ``STREAM_MIN_SAMPLES`` F/T samples are read back
   whole and take the whole-array path (the same result; nothing to gain);
3. static holds are detected a block of pose rows at a time;
4. :mod:`phri_analysis.preprocess.blocked` preprocesses block by block, each
   block's kinematics and wrench appended to a row file on disk;
5. :func:`~phri_analysis.estimation.estimate.estimate_chunked` reads that file
   chunk by chunk (the sums of :mod:`phri_analysis.estimation.streaming`);
6. the diagnosis runs on the stretch where the pose clock offset was searched
   (the ``ALIGN_WINDOW_S`` of most rotation), preprocessed whole: its checks
   refit with other signs, mountings and clocks, which a window decides as well
   as the hour.

Memory is a few blocks' arrays plus one float per sample (the robust weights);
the temporary files are removed at the end, whatever happens.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.config import TrialConfig
from phri_analysis.io.spill import (
    LONG_SAMPLES,
    RowFile,
    Spill,
    is_long_mcap,
    spill_mcap,
    spill_recording,
)
from phri_analysis.recording import Recording

__all__ = [
    "STREAM_MIN_SAMPLES",
    "StreamedFit",
    "blocks_apply",
    "estimate_spill",
    "fit_spill",
    "is_long_recording",
    "is_static_spill",
    "spill_if_long",
    "trial_spill",
]

Array = NDArray[np.float64]

#: F/T samples from which a recording is estimated in blocks (~2 min at 1 kHz).
STREAM_MIN_SAMPLES = LONG_SAMPLES


def is_long_recording(path: str | os.PathLike[str], config: TrialConfig) -> bool:
    """:func:`~phri_analysis.io.spill.is_long_mcap` with ``STREAM_MIN_SAMPLES``, unless
    ``[estimation] blocks = false`` (the whole arrays, whatever the memory)."""
    from phri_analysis.estimation.estimate import _options

    blocks = _options(config).get("blocks", True)
    return bool(blocks) and is_long_mcap(path, config, min_samples=STREAM_MIN_SAMPLES)


def trial_spill(
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None = None,
    static: bool | None = None,
    command: str = "estimate",
) -> tuple[Recording | None, Spill | None]:
    """:func:`~phri_analysis.sources.read_trial`, a long recording onto disk.

    Returns ``(None, spill)`` for a recording that is long and may run in blocks
    (:func:`blocks_apply`): a bare MCAP file with a topic pose decoded in pieces,
    anything else read whole and then moved to a spill (the decoded arrays are freed
    on return); ``(recording, None)`` otherwise.  The caller closes the spill.
    """
    from phri_analysis.sources import read_trial, trial_roles

    topic_pose = config.pose.source in ("", "topic")  # TF and joints compose the pose whole
    if blocks_apply(config, method, static) and topic_pose and is_long_recording(path, config):
        roles, needed_by = trial_roles(config, method=method, command=command)
        return None, spill_mcap(path, config, require=roles, needed_by=needed_by)
    rec = read_trial(path, config, method=method, command=command)
    sp = spill_if_long(rec, config, method, static)
    return (None, sp) if sp is not None else (rec, None)


def is_static_spill(sp: Spill, config: TrialConfig) -> bool:
    """:func:`~phri_analysis.estimation.static.is_static_recording` of a spill.

    The still mask (local: ``window_s / 2`` either side) is computed a block of pose
    rows at a time, one byte a row; the holds are its runs, as ``detect_holds``'.
    """
    from phri_analysis.estimation.static import static_settings, still_mask

    st = static_settings(config)
    if "robot_pose" not in sp or sp["robot_pose"].n < 3:
        return False
    pose = sp["robot_pose"]
    t0 = int(pose.first_ns or 0)
    half_ns = int(np.ceil(st.window_s / 2 * 1e9)) + 1
    still = np.zeros(pose.n, dtype=bool)
    for i0 in range(0, pose.n, 1 << 18):
        i1 = min(pose.n, i0 + (1 << 18))
        ends, _ = pose.rows(i0, i1)
        j0, _ = pose.row_range(int(ends[0]) - half_ns, int(ends[0]))
        _, j1 = pose.row_range(int(ends[-1]), int(ends[-1]) + half_ns)
        s, v = pose.rows(j0, j1)
        still[i0:i1] = still_mask(
            np.asarray((s - t0) * 1e-9, dtype=np.float64), v[:, :3], v[:, 3:7], st
        )[i0 - j0 : i1 - j0]

    def t_at(i: int) -> float:
        return float((int(pose.rows(i, i + 1)[0][0]) - t0) * 1e-9)

    edges = np.diff(np.concatenate([[0], still.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    holds, covered = 0, 0.0
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        t_a, t_b = t_at(a) + st.trim_s, t_at(b) - st.trim_s
        if t_b - t_a >= st.min_duration_s:
            holds += 1
            covered += t_b - t_a + 2 * st.trim_s
    t_last = t_at(pose.n - 1)
    if holds < st.min_holds or t_last <= 0:
        return False
    return bool(covered >= st.min_still_fraction * t_last)


@dataclass(frozen=True, eq=False)
class StreamedFit:
    """What :func:`fit_spill` gives ``identify``: the fit, its diagnosis, the window's signals."""

    estimate: Any
    diagnosis: Any
    signals: Any
    mode: str
    reason: str


@dataclass(frozen=True, eq=False)
class _KinematicsFile:
    """The blocks' kinematics and wrench on disk as a
    :class:`~phri_analysis.estimation.streaming.KinematicsSource` (18 columns a row:
    a, g, omega, omega_dot, y)."""

    rows: RowFile

    @property
    def n(self) -> int:
        return self.rows.n

    def read(self, i0: int, i1: int) -> tuple[Array, Array, Array, Array, Array]:
        r = self.rows.rows(i0, i1)
        return r[:, 0:3], r[:, 3:6], r[:, 6:9], r[:, 9:12], r[:, 12:18]


def _kinematics(sp: Spill, config: TrialConfig, plan: Any) -> RowFile:
    from phri_analysis.preprocess.blocked import iter_blocks

    rf = RowFile(sp.folder / "kinematics.f64", 18)
    for b in iter_blocks(sp, config, plan):
        rf.append(np.hstack([b.a, b.g, b.omega, b.omega_dot, b.y]))
    return rf


def _diagnosis_window(sp: Spill, plan: Any) -> tuple[Recording, tuple[float, float]]:
    """The recording's streams over the offset-search stretch (else the first 120 s)."""
    from phri_analysis.preprocess import pipeline

    win = plan.align_window_s
    if win is None or not np.all(np.isfinite(win)):
        t0 = plan.t0_s
        win = (t0, t0 + pipeline.ALIGN_WINDOW_S)
    lo = {n: plan.t_ref_ns + int(win[0] * 1e9) for n in plan.names}
    hi = {n: plan.t_ref_ns + int(win[1] * 1e9) for n in plan.names}
    return sp.window(lo, hi, plan.names), (float(win[0]), float(win[1]))


def fit_spill(
    sp: Spill,
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None,
    offsets: bool,
    causal: bool,
    require: Collection[str] | str | None,
    diagnose: bool = True,
) -> StreamedFit:
    """Preprocess ``sp`` in blocks, fit it in chunks, diagnose it on a window (``diagnose``).

    Run it with one BLAS thread (``phri_analysis._blas.single_threaded_blas``, as
    ``identify`` and the batch runner do): the chunks' products are small, and a second
    thread costs more than it gives (3.6 M samples, load 6: 54 s with two, 9 s with one).
    """
    from phri_analysis.estimation.diagnosis import diagnose_trial
    from phri_analysis.estimation.estimate import _flag, _options, estimate_chunked
    from phri_analysis.estimation.streaming import ChunkedProblem
    from phri_analysis.preprocess import preprocess
    from phri_analysis.preprocess.blocked import plan_blocks

    mode = "causal" if causal else "smoothed"
    plan = plan_blocks(sp, config, mode=mode)
    off = offsets or _flag(_options(config), "offsets")
    prob = ChunkedProblem.from_source(_KinematicsFile(_kinematics(sp, config, plan)), offsets=off)
    est = estimate_chunked(
        prob,
        dt_s=plan.dt_s,
        duration_s=plan.duration_s,
        clock_offset_s=plan.log.clock_offset_s,
        method=method,
        config=config,
        require=require,
        source=str(path),
    )
    reason = f"time series, {plan.n * plan.dt_s:.0f} s estimated in blocks (bounded memory)"
    if not diagnose:
        return StreamedFit(est, None, None, plan.log.mode, reason)
    rec_w, win = _diagnosis_window(sp, plan)
    sig_w = preprocess(rec_w, config, mode=mode, clock_offset_s=plan.log.clock_offset_s)
    diag = diagnose_trial(rec_w, sig_w, est, config)
    reason += f"; diagnosed on {win[0]:.1f}-{win[1]:.1f} s, the stretch of most rotation"
    return StreamedFit(est, diag, sig_w, plan.log.mode, reason)


def blocks_apply(config: TrialConfig, method: str | None, static: bool | None = None) -> bool:
    """Whether a long recording may run in blocks: a chunked method, not ``--static``,
    not ``[estimation] blocks = false``."""
    from phri_analysis.estimation.estimate import CHUNKED_METHODS, _options

    meth = method if method is not None else str(config.section("estimation").get("method", "wls"))
    return (
        meth in CHUNKED_METHODS
        and static is not True
        and bool(_options(config).get("blocks", True))
    )


def spill_if_long(
    rec: Recording, config: TrialConfig, method: str | None, static: bool | None = None
) -> Spill | None:
    """A long recording read whole (a bag, a TF or joints pose, ...) moved to a spill, so
    that preprocessing and the fit run in blocks; None for a short one.  The caller drops
    its own reference to ``rec`` so that the decoded arrays are freed."""
    ref = config.reference_sensor()
    if not blocks_apply(config, method, static) or ref not in rec:
        return None
    if len(rec[ref]) < STREAM_MIN_SAMPLES:
        return None
    return spill_recording([rec])


def estimate_spill(
    sp: Spill,
    path: str | os.PathLike[str],
    config: TrialConfig,
    *,
    method: str | None,
    offsets: bool,
    causal: bool,
) -> Any:
    """The Estimate of a spilled recording in blocks (no diagnosis), or the recording read
    back whole when its stamps do not increase (the caller estimates it whole).  Closes
    the spill."""
    from phri_analysis.preprocess.blocked import NotStreamableError

    with sp:
        try:
            fit = fit_spill(
                sp,
                path,
                config,
                method=method,
                offsets=offsets,
                causal=causal,
                require=None,
                diagnose=False,
            )
        except NotStreamableError:
            return sp.whole()
    return fit.estimate
