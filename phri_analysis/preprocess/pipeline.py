"""Recording -> TrialSignals: resample, align, differentiate on SO(3), filter, sum (16).

Steps of :func:`preprocess`:

1. check the streams (``ft_robot``, ``ft_human``, ``robot_pose``; optional
   ``mocap/human``), put them on the trial time base (F/T clock, zero at the
   first ``ft_robot`` sample);
2. the pose clock offset: the keyword, else ``[clock] pose_minus_ft_s``, else
   estimated (:mod:`phri_analysis.preprocess.align`) when ``align``, else 0;
3. one uniform grid (the F/T rate) inside every stream; gaps longer than
   ``max_gap_s`` are an error or a reported trim, never bridged silently;
4. wrenches interpolated linearly, sign applied, moved to ``r`` and summed
   (docs/MATH.md (16)); positions interpolated, orientations by Slerp;
5. raw kinematics in ``r``: ``a = R_w_rᵀ p̈_w_r``, ``g = R_w_rᵀ g_w``,
   ``ω``, ``ω̇`` from relative rotations (never Euler angles);
6. the same Kalman operator on every signal (zero-phase RTS smoother by
   default, forward filter in ``causal`` mode) — see
   :mod:`phri_analysis.preprocess.filtering` for why this keeps ``y = Φθ`` unbiased.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.errors import MissingStreamError, PreprocessError
from phri_analysis.frames import R_from_q_xyzw, continuous_q_xyzw, transform_wrench
from phri_analysis.preprocess.align import (
    OffsetEstimate,
    estimate_mocap_offset,
    estimate_pose_offset,
)
from phri_analysis.preprocess.calibration import apply_calibration, gravity_w_m_s2
from phri_analysis.preprocess.filtering import make_signal_filter
from phri_analysis.preprocess.resample import (
    TimedStream,
    common_window,
    find_gaps,
    grid_indices,
    interp_hold,
    interp_linear,
    longest_clean_stretch,
    timed_stream,
)
from phri_analysis.preprocess.settings import PreprocessSettings, settings_from_config
from phri_analysis.preprocess.signals import Gap, ProcessingLog, TrialSignals
from phri_analysis.preprocess.so3 import body_rates, second_difference, slerp_q_xyzw
from phri_analysis.recording import Recording

__all__ = ["G_W", "HumanForceSignals", "preprocess", "preprocess_human_force"]

Array = NDArray[np.float64]

#: Gravity in the world frame (docs/MATH.md), m/s².
G_W = np.array([0.0, 0.0, -9.81])

_MOCAP_HUMAN = "mocap/human"


@dataclass(frozen=True, eq=False)
class HumanForceSignals:
    """What the study needs from a trial (the cheap path, no kinematics).

    Parameters
    ----------
    t_s : (N,) trial time base (s); f_human_w : (N, 3) handle force in w (N);
    f_human_sensor : (N, 3) in the handle sensor frame (N); p_w_h_mocap :
    (N, 3) or None; metadata, log as in :class:`TrialSignals`.
    """

    t_s: Array
    f_human_w: Array
    f_human_sensor: Array
    p_w_h_mocap: Array | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    log: ProcessingLog = field(default_factory=lambda: ProcessingLog(mode="smoothed"))


@dataclass(frozen=True, eq=False)
class _Loaded:
    t_ref_ns: int
    streams: dict[str, TimedStream]
    mocap: TimedStream | None
    rate_hz: float
    notes: tuple[str, ...]


def _check_present(recording: Recording, config: TrialConfig, names: tuple[str, ...]) -> None:
    """MissingStreamError naming the missing stream's role in the setup."""
    missing = [n for n in names if n not in recording]
    if not missing:
        return
    src = recording.metadata.get("source_path", "recording")
    roles = [
        f"{n} ({'the robot pose' if n == 'robot_pose' else 'an F/T sensor'} of the "
        f"{config.setup_name()})"
        for n in missing
    ]
    msg = (
        f"{src}: stream {', '.join(roles)} not found; streams present: "
        f"{', '.join(sorted(recording.streams)) or '(none)'}"
    )
    raise MissingStreamError(msg)


def unit_pose_q(q_xyzw: Array, t_s: Array) -> Array:
    """``robot_pose``'s quaternions (N, 4) made sign-continuous and unit; a norm off by
    more than 1e-3 is an error naming the time (s) of the worst."""
    q = continuous_q_xyzw(q_xyzw)
    norms = np.linalg.norm(q, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        i = int(np.argmax(np.abs(norms - 1.0)))
        msg = f"stream 'robot_pose': quaternion of norm {norms[i]:.6g} at {t_s[i]:.4f} s"
        raise PreprocessError(msg)
    return np.asarray(q / norms[:, None])


def _load(recording: Recording, settings: PreprocessSettings, names: tuple[str, ...]) -> _Loaded:
    # the trial time base is the robot F/T clock (zero at its first sample) when present
    ref_name = "ft_robot" if "ft_robot" in names else names[0]
    ref = recording[ref_name]
    if len(ref) == 0:
        msg = f"{ref.source or 'recording'}: stream {ref_name!r} is empty"
        raise PreprocessError(msg)
    t_ref_ns = int(np.min(ref.stamp_ns))
    streams: dict[str, TimedStream] = {}
    notes: list[str] = []
    clock = ref.clock
    for name in names:
        st = recording[name]
        if len(st) == 0:
            msg = f"{st.source or 'recording'}: stream {name!r} is empty"
            raise PreprocessError(msg)
        ts = timed_stream(
            name, st, kind="pose" if name == "robot_pose" else "wrench", t_ref_ns=t_ref_ns
        )
        if name == "robot_pose":
            q = unit_pose_q(ts.values[:, 3:7], ts.t_s)
            ts = TimedStream(name, ts.t_s, np.hstack([ts.values[:, :3], q]), ts.notes)
        if st.clock != clock:
            notes.append(f"{name} is on clock {st.clock!r}, the F/T on {clock!r}")
        streams[name] = ts
        notes.extend(ts.notes)
    mocap = None
    if _MOCAP_HUMAN in recording and len(recording[_MOCAP_HUMAN]):
        mc = recording[_MOCAP_HUMAN]
        mocap = timed_stream(_MOCAP_HUMAN, mc, kind="pose", t_ref_ns=t_ref_ns, allow_nan_rows=True)
        notes.extend(mocap.notes)
    steps = np.diff(np.sort(ref.stamp_ns)).astype(np.float64)
    rate = settings.rate_hz or 1e9 / float(np.median(steps))
    return _Loaded(t_ref_ns, streams, mocap, float(rate), tuple(notes))


def _grid(
    loaded: _Loaded, settings: PreprocessSettings, shifts: dict[str, float]
) -> tuple[Array, list[Gap], list[str]]:
    """The common uniform grid, every gap found, notes (trims)."""
    spans = {n: ts.span(shifts.get(n, 0.0)) for n, ts in loaded.streams.items()}
    gaps: list[Gap] = []
    for n, ts in loaded.streams.items():
        gaps += find_gaps(
            ts,
            gap_factor=settings.gap_factor,
            max_gap_s=settings.max_gap_s,
            shift_s=shifts.get(n, 0.0),
        )
    win = grid_window(spans, gaps, settings, loaded.rate_hz)
    grid = np.arange(win.k0, win.k1 + 1, dtype=np.float64) / loaded.rate_hz
    return grid, gaps, list(win.notes)


@dataclass(frozen=True)
class GridWindow:
    """The common window of a trial's streams on the grid ``k / rate_hz``.

    Attributes
    ----------
    k0, k1 : int
        The first and last grid indices (times ``k / rate_hz``, s on the trial base).
    notes : tuple of str
        The trims made (a late start, an early stop, a gap cut away).
    """

    k0: int
    k1: int
    notes: tuple[str, ...] = ()


def grid_window(
    spans: dict[str, tuple[float, float]],
    gaps: list[Gap],
    settings: PreprocessSettings,
    rate_hz: float,
) -> GridWindow:
    """Grid indices ``k0..k1`` (times ``k / rate_hz``) of the common window, and its notes.

    spans : each stream's (first, last) time on the trial base (clock offsets applied);
    gaps : every gap of every stream (:func:`find_gaps`).  Streams that start late or
    stop early and unbridged gaps are errors or reported trims (``[preprocess] on_gap``).
    """
    window = common_window(
        spans,
        max_trim_s=settings.max_trim_s,
        on_gap=settings.on_gap,
        quiet_s=2.0 / rate_hz,
    )
    t0, t1, notes = window.t0_s, window.t1_s, list(window.notes)
    bad = [g for g in gaps if not g.bridged and g.stop_s > t0 and g.start_s < t1]
    if bad:
        if settings.on_gap == "error":
            g = max(bad, key=lambda x: x.duration_s)
            msg = (
                f"stream {g.stream!r} has a gap of {g.duration_s:.3f} s from {g.start_s:.3f} s "
                f"to {g.stop_s:.3f} s (trial time), longer than "
                f"max_gap_s = {settings.max_gap_s:g} s"
                f"{f' ({len(bad)} such gaps)' if len(bad) > 1 else ''}; "
                'set [preprocess] on_gap = "trim" to keep the longest clean stretch'
            )
            raise PreprocessError(msg)
        s0, s1 = longest_clean_stretch(t0, t1, bad)
        notes.append(
            f"trimmed to [{s0:.3f}, {s1:.3f}] s, the longest stretch without a gap longer than "
            f"{settings.max_gap_s:g} s ({len(bad)} gap(s): "
            + ", ".join(f"{g.stream} {g.start_s:.3f}-{g.stop_s:.3f} s" for g in bad)
            + ")"
        )
        t0, t1 = s0, s1
    k0, k1 = grid_indices(t0, t1, rate_hz)
    return GridWindow(k0, k1, tuple(notes))


def _pose_on_grid(
    ts: TimedStream, grid: Array, shift_s: float, *, causal: bool = False
) -> tuple[Array, Array, str]:
    t = ts.t_s - shift_s
    if causal:  # what a controller reads at each tick: the latest pose, nothing later
        p = interp_hold(t, ts.values[:, :3], grid)
        q = continuous_q_xyzw(interp_hold(t, ts.values[:, 3:7], grid))
        return p, q, "zero-order hold (causal)"
    dt_grid = float(grid[1] - grid[0])
    if ts.nominal_dt_s > 1.5 * dt_grid:
        # slower than the grid: C2 interpolants, so second differences stay meaningful
        p = np.asarray(CubicSpline(t, ts.values[:, :3], axis=0)(grid))
        sel = (grid >= t[0]) & (grid <= t[-1])
        rot = RotationSpline(t, Rotation.from_quat(ts.values[:, 3:7]))(np.clip(grid, t[0], t[-1]))
        if not np.all(sel):  # pragma: no cover - the grid is inside the span
            msg = "robot_pose: grid outside the pose samples"
            raise PreprocessError(msg)
        return p, continuous_q_xyzw(rot.as_quat()), "cubic spline + rotation spline"
    p = interp_linear(t, ts.values[:, :3], grid)
    q = slerp_q_xyzw(t, ts.values[:, 3:7], grid)
    return p, q, "linear + Slerp"


def _frames(config: TrialConfig) -> dict[str, Array]:
    fr = config.frames
    return {
        "R_w_mocap": R_from_q_xyzw(fr.array("q_w_mocap_xyzw")),
        "p_w_mocap": fr.array("p_w_mocap_m"),
    }


def _mocap_on_grid(
    mocap: TimedStream,
    grid: Array,
    shift_s: float,
    settings: PreprocessSettings,
    fr: dict[str, Array],
) -> tuple[Array, list[Gap], list[str]]:
    """Mocap positions in w on the grid; NaN outside its span and in long gaps (reported)."""
    t = mocap.t_s - shift_s
    p_w = mocap.values[:, :3] @ fr["R_w_mocap"].T + fr["p_w_mocap"]
    out = np.full((len(grid), 3), np.nan)
    inside = (grid >= t[0]) & (grid <= t[-1])
    notes: list[str] = []
    if np.any(inside):
        interp = interp_hold if settings.mode == "causal" else interp_linear
        out[inside] = interp(t, p_w, grid[inside])
    if not np.all(inside):
        notes.append(
            f"{_MOCAP_HUMAN}: {int((~inside).sum())} grid sample(s) outside the mocap span "
            f"[{t[0]:.3f}, {t[-1]:.3f}] s left NaN (no extrapolation)"
        )
    gaps = find_gaps(
        mocap, gap_factor=settings.gap_factor, max_gap_s=settings.mocap_max_gap_s, shift_s=shift_s
    )
    for g in gaps:
        if not g.bridged:
            out[(grid > g.start_s) & (grid < g.stop_s)] = np.nan
    if any(not g.bridged for g in gaps):
        notes.append(
            f"{_MOCAP_HUMAN}: gaps longer than mocap_max_gap_s = "
            f"{settings.mocap_max_gap_s:g} s left NaN"
        )
    return out, gaps, notes


@dataclass(frozen=True, eq=False)
class _Raw:
    grid: Array
    p_w_r: Array
    q_w_r: Array
    channels: Array  # (N, 30): a, g, omega, omega_dot, u_robot_r, u_human_r, f_h_w, f_h_s
    gaps: list[Gap]
    notes: list[str]
    interp: str


def _raw(
    loaded: _Loaded,
    config: TrialConfig,
    settings: PreprocessSettings,
    offset_s: float,
    *,
    kinematics: bool = True,
    grid: Array | None = None,
    dt_s: float | None = None,
) -> _Raw:
    """The raw channels on the common grid (or on ``grid``, a part of it, given with
    the whole grid's period ``dt_s``: differences of nearby float times differ in
    their last bits, and the filter's gains are sensitive to the period)."""
    gaps: list[Gap] = []
    notes: list[str] = []
    if grid is None:
        grid, gaps, notes = _grid(loaded, settings, {"robot_pose": offset_s})
    dt = float(grid[1] - grid[0]) if dt_s is None else dt_s
    n = len(grid)
    causal = settings.mode == "causal"
    # causal mode holds the latest sample (nothing stamped after the tick)
    on_grid = interp_hold if causal else interp_linear
    # (16): each sensor's wrench, sign applied, moved to r; the human's apart (the
    # study's force), every other sensor summed into u_robot_r.  y is their sum.
    u_robot, u_human, f_sh = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 3))
    for sensor in config.wrench_sensors():
        if sensor.name not in loaded.streams:
            continue
        ts = loaded.streams[sensor.name]
        w = sensor.sign * on_grid(ts.t_s, ts.values, grid)
        f_r, tau_r = transform_wrench(
            w[:, :3], w[:, 3:], R_from_q_xyzw(sensor.array("q_r_s_xyzw")), sensor.array("p_r_s_m")
        )
        if sensor.name == "ft_human":
            u_human, f_sh = np.hstack([f_r, tau_r]), w[:, :3]
        else:
            u_robot = u_robot + np.hstack([f_r, tau_r])
    p, q, interp = _pose_on_grid(loaded.streams["robot_pose"], grid, offset_s, causal=causal)
    R_w_r = R_from_q_xyzw(q)
    f_h_w = np.einsum("nij,nj->ni", R_w_r, u_human[:, :3])  # R_w_h f_h = R_w_r R_r_sh f_sh
    cols: list[Array] = []
    if kinematics:
        a_raw = np.einsum("nji,nj->ni", R_w_r, second_difference(p, dt))  # a = R_w_rᵀ p̈_w_r
        # g = R_w_rᵀ g_w, g_w of the config ([frames] gravity_w; G_W by default)
        g_raw = np.einsum("nji,j->ni", R_w_r, gravity_w_m_s2(config))
        omega_raw, omega_dot_raw = body_rates(q, dt)
        cols = [a_raw, g_raw, omega_raw, omega_dot_raw, u_robot, u_human]
    cols += [f_h_w, f_sh]
    return _Raw(grid, p, q, np.hstack(cols), gaps, notes, interp)


def _resolve_offset(
    name: str, keyword: float | None, configured: float | None
) -> tuple[float | None, str]:
    if keyword is not None:
        if not np.isfinite(keyword):
            msg = f"{name}: expected a finite number of seconds, got {keyword!r}"
            raise PreprocessError(msg)
        return float(keyword), "keyword"
    if configured is not None:
        return float(configured), "config"
    return None, "none"


#: Longest stretch (s) the pose-offset search smooths and fits: a longer recording
#: is searched on its ALIGN_WINDOW_S of most rotation (the offset is one number of
#: the clocks; two minutes of motion fix it, and the search then costs the same for
#: an hour as for two minutes, in time and in memory).
ALIGN_WINDOW_S = 120.0


def _align_window(loaded: _Loaded, settings: PreprocessSettings) -> _Loaded:
    """``loaded`` cut to the ALIGN_WINDOW_S with the most rotation of ``robot_pose``."""
    pose = loaded.streams["robot_pose"]
    t = pose.t_s
    if t[-1] - t[0] <= ALIGN_WINDOW_S:
        return loaded
    q = pose.values[:, 3:7]
    step = 2.0 * np.arccos(np.clip(np.abs(np.sum(q[1:] * q[:-1], axis=1)), 0.0, 1.0))
    turned = np.concatenate([[0.0], np.cumsum(step)])
    ends = np.searchsorted(t, t + ALIGN_WINDOW_S, side="right") - 1
    ok = t + ALIGN_WINDOW_S <= t[-1]
    i = int(np.argmax(np.where(ok, turned[ends] - turned, -1.0)))
    margin = settings.align_range_s + settings.edge_trim_s + 1.0
    lo, hi = t[i] - margin, t[i] + ALIGN_WINDOW_S + margin

    def cut(ts: TimedStream) -> TimedStream:
        keep = (ts.t_s >= lo) & (ts.t_s <= hi)
        return TimedStream(ts.name, ts.t_s[keep], ts.values[keep], ts.notes)

    streams = {n: cut(ts) for n, ts in loaded.streams.items()}
    return _Loaded(loaded.t_ref_ns, streams, None, loaded.rate_hz, loaded.notes)


def _offset_estimate(
    loaded: _Loaded, cfg: TrialConfig, settings: PreprocessSettings
) -> OffsetEstimate:
    """:func:`estimate_pose_offset` on ``loaded`` (smoothed, whatever the output's mode)."""
    raw0 = _raw(loaded, cfg, settings, 0.0)
    # the offset is a property of the clocks, not of the mode: estimate it with
    # the zero-phase smoother, whichever mode the output uses
    filt0 = make_signal_filter(
        replace(settings, mode="smoothed"),
        cfg.sensors,
        dt_s=float(raw0.grid[1] - raw0.grid[0]),
        n_samples=len(raw0.grid),
    )
    sm = filt0(raw0.channels[:, :24])
    y0 = sm[:, 12:18] + sm[:, 18:24]
    sens = cfg.sensors
    sigma = [s if s > 0 else 1.0 for s in (sens.force_sigma_n, sens.torque_sigma_nm)]
    sigma = [sigma[0]] * 3 + [sigma[1]] * 3
    return estimate_pose_offset(
        raw0.grid,
        y0,
        sm[:, 0:3],
        sm[:, 3:6],
        sm[:, 6:9],
        sm[:, 9:12],
        range_s=settings.align_range_s,
        sigma=sigma,
        margin_s=3.0 / filt0.model.cutoff_hz(),
    )


def _search_offset(
    loaded: _Loaded, cfg: TrialConfig, settings: PreprocessSettings, notes: list[str]
) -> tuple[float, str]:
    """The pose-minus-F/T offset by :func:`estimate_pose_offset`, and its source."""
    est = _offset_estimate(loaded, cfg, settings)
    if est.identifiable and est.offset_s is not None:
        if est.weak:
            notes.append(
                f"warning: clock offset {1000 * est.offset_s:+.1f} ms weakly determined (the "
                f"residual varies by {100 * est.relative_depth:.0f} % over the search): a "
                "light object or little motion; give [clock] pose_minus_ft_s if known"
            )
        return est.offset_s, "estimated"
    notes.append("clock offset not identifiable (the model residual is flat); 0 used")
    return 0.0, "none"


@dataclass(frozen=True, eq=False)
class _Prepared:
    recording: Recording  # its [calibration] applied
    settings: PreprocessSettings
    loaded: _Loaded


def _prepare(recording: Recording, cfg: TrialConfig, mode: str | None) -> _Prepared:
    """The trial as every preprocessing starts from it (:func:`preprocess`, the causal
    clock's searches): ``[calibration]`` applied (biases, payload, pose), the settings of
    ``mode``, the wrench sensors and the pose checked present and loaded."""
    recording = apply_calibration(recording, cfg)
    settings = settings_from_config(cfg, mode=mode)
    names = (*(sensor.name for sensor in cfg.wrench_sensors()), "robot_pose")
    _check_present(recording, cfg, names)
    return _Prepared(recording, settings, _load(recording, settings, names))


def preprocess(
    recording: Recording,
    config: TrialConfig | None = None,
    *,
    mode: str | None = None,
    clock_offset_s: float | None = None,
    align: bool = True,
) -> TrialSignals:
    """Filter, align and differentiate one trial (see the module docstring).

    Parameters
    ----------
    recording : streams ``ft_robot``, ``ft_human``, ``robot_pose`` (and
    optionally ``mocap/human``); config : frames, sensor signs and noise,
    ``[clock]``, ``[preprocess]`` (default: the paper's setup);
    mode : ``smoothed`` (default) or ``causal``; clock_offset_s : pose minus
    F/T clock (s), overrides the config; align : estimate the offset when it
    is neither given nor configured (and ``[preprocess] align`` is true).
    Raises :class:`~phri_analysis.errors.PreprocessError` for streams that do
    not overlap, stop early, have long gaps or NaN values.

    Returns
    -------
    TrialSignals
        The filtered, aligned signals on one time base (shapes, units and frames in
        :class:`~phri_analysis.preprocess.signals.TrialSignals`) and what was done.
    """
    cfg = config or paper_setup()
    prep = _prepare(recording, cfg, mode)
    recording, settings, loaded = prep.recording, prep.settings, prep.loaded
    notes = list(loaded.notes)
    offset, source = _resolve_offset("clock_offset_s", clock_offset_s, cfg.clock.pose_minus_ft_s)
    try:  # the alignments' errors name the recording (the CLI's error line names the file)
        if offset is None and align and settings.align:
            offset, source = _search_offset(_align_window(loaded, settings), cfg, settings, notes)
        if offset is None:
            offset = 0.0
        raw = _raw(loaded, cfg, settings, offset)
        fl = _filter_raw(loaded, cfg, settings, raw, notes, align=align)
    except PreprocessError as err:
        src = str(recording.metadata.get("source_path", ""))
        if not src or src in str(err):
            raise
        raise PreprocessError(f"{src}: {err}") from err
    out, p_mocap, n_edge = fl.out, fl.p_mocap, fl.n_edge
    if "ft_human" not in loaded.streams:
        # no human sensor in this setup: its force is unknown, not zero
        out[:, 24:30] = np.nan
        notes.append(f"{cfg.setup_name()}: no ft_human sensor, the human force is NaN")
    log = ProcessingLog(
        mode=settings.mode,
        filters={
            "all": fl.filter_description,
            "pose_interpolation": raw.interp,
            "wrench_interpolation": "zero-order hold" if settings.mode == "causal" else "linear",
        },
        clock_offset_s=float(offset),
        clock_offset_source=source,
        mocap_offset_s=fl.mocap_offset_s,
        gaps=tuple(fl.gaps),
        trimmed_s=fl.trimmed_s,
        notes=tuple(notes),
    )
    metadata = {**recording.metadata, "t0_ns": loaded.t_ref_ns}
    signals = TrialSignals(
        t_s=raw.grid,
        y=out[:, 12:18] + out[:, 18:24],  # (16): y = u_robot_in_r + u_human_in_r
        a=out[:, 0:3],
        g=out[:, 3:6],
        omega=out[:, 6:9],
        omega_dot=out[:, 9:12],
        u_robot_r=out[:, 12:18],
        u_human_r=out[:, 18:24],
        f_human_w=out[:, 24:27],
        f_human_sensor=out[:, 27:30],
        p_w_r=raw.p_w_r,
        q_w_r_xyzw=raw.q_w_r,
        p_w_h_mocap=p_mocap,
        metadata=metadata,
        log=log,
    )
    return signals.slice(n_edge, len(signals) - n_edge) if n_edge else signals


@dataclass(frozen=True, eq=False)
class _Filtered:
    out: Array  # the filtered channels of _Raw
    filter_description: str
    p_mocap: Array | None
    mocap_offset_s: float | None
    gaps: list[Gap]
    n_edge: int
    trimmed_s: tuple[float, float]


def _filter_raw(
    loaded: _Loaded,
    cfg: TrialConfig,
    settings: PreprocessSettings,
    raw: _Raw,
    notes: list[str],
    *,
    align: bool,
) -> _Filtered:
    """Filter ``raw``'s channels, put the mocap on its grid, count the edge samples.

    Appends ``raw``'s, the mocap's and the edge trim's notes to ``notes``.
    """
    dt = float(raw.grid[1] - raw.grid[0])
    filt = make_signal_filter(settings, cfg.sensors, dt_s=dt, n_samples=len(raw.grid))
    # in place: the raw channels are not needed after filtering, and a long
    # recording's (N, 30) channels are its largest array
    out = filt(raw.channels, out=raw.channels)
    notes += raw.notes
    p_mocap = None
    mocap_offset = None
    gaps = list(raw.gaps)
    if loaded.mocap is not None:
        mocap_offset, p_mocap, m_gaps, m_notes = _mocap(
            loaded, cfg, settings, raw, _frames(cfg), align=align
        )
        gaps += m_gaps
        notes += m_notes
    n_edge = _edge_samples(settings, dt, len(raw.grid), notes)
    trimmed_s = (
        loaded.t_ref_ns * 1e-9 + float(raw.grid[0]),
        loaded.t_ref_ns * 1e-9 + float(raw.grid[-1]),
    )
    return _Filtered(out, filt.describe(), p_mocap, mocap_offset, gaps, n_edge, trimmed_s)


def _mocap(
    loaded: _Loaded,
    cfg: TrialConfig,
    settings: PreprocessSettings,
    raw: _Raw,
    fr: dict[str, Array],
    *,
    align: bool,
) -> tuple[float, Array, list[Gap], list[str]]:
    assert loaded.mocap is not None
    grid = raw.grid
    notes: list[str] = []
    if cfg.clock.mocap_minus_ft_s is not None:
        m_off = float(cfg.clock.mocap_minus_ft_s)
        notes.append(f"{_MOCAP_HUMAN}: clock offset {m_off:+.4f} s from [clock]")
    else:
        m_off = 0.0
        span = loaded.mocap.span()
        if span[1] < grid[0] or span[0] > grid[-1]:
            # another clock with no configured offset: assume both recordings start together
            m_off = span[0] - float(grid[0])
            notes.append(
                f"{_MOCAP_HUMAN}: its clock does not overlap the F/T clock and [clock] "
                "mocap_minus_ft_s is not set; assumed it starts with the trial "
                f"(offset {m_off:.3f} s)"
            )
        if align and settings.align:
            # overlay the tracked body on the handle seen through the robot pose
            p_w_h = raw.p_w_r + np.einsum(
                "nij,j->ni", R_from_q_xyzw(raw.q_w_r), cfg.frames.array("p_r_h_m")
            )
            mc = loaded.mocap
            p_w_m = mc.values[:, :3] @ fr["R_w_mocap"].T + fr["p_w_mocap"]
            est = estimate_mocap_offset(
                grid, p_w_h, mc.t_s - m_off, p_w_m, range_s=settings.mocap_align_range_s
            )
            if est.identifiable and est.offset_s is not None:
                m_off += est.offset_s
                notes.append(f"{_MOCAP_HUMAN}: clock offset {m_off:+.4f} s estimated")
            else:
                notes.append(
                    f"{_MOCAP_HUMAN}: clock offset not identifiable (the handle hardly moves); "
                    f"{m_off:+.4f} s used"
                )
    p, gaps, m_notes = _mocap_on_grid(loaded.mocap, grid, m_off, settings, fr)
    return m_off, p, gaps, notes + m_notes


def _edge_samples(settings: PreprocessSettings, dt: float, n: int, notes: list[str]) -> int:
    """Samples to drop at each end: the filter's start-up and run-out.

    The filter knows nothing before the first sample or after the last; its
    start-up and run-out (about 1.5/cutoff) leave residuals tens of times the
    noise there, which bias plain least squares.  Dropped, and said so.
    """
    n_edge = round(settings.edge_trim_s / dt)
    if not n_edge or n <= 4 * n_edge:
        return 0
    notes.append(
        f"filter edges: {n_edge} samples ({n_edge * dt:.3f} s) dropped at each end "
        "([preprocess] edge_trim_s)"
    )
    return int(n_edge)


def preprocess_human_force(
    recording: Recording,
    config: TrialConfig | None = None,
    *,
    mode: str | None = None,
    clock_offset_s: float | None = None,
    align: bool = True,
) -> HumanForceSignals:
    """The study's cheap path: the handle force in w and in the sensor frame.

    Uses ``ft_human`` and ``robot_pose`` only (no kinematics, no alignment
    search for the pose offset: the keyword, else ``[clock] pose_minus_ft_s``,
    else 0; the mocap offset is estimated as in :func:`preprocess` when
    ``align``), with the same filter and time base as :func:`preprocess`, so
    ``f_human_w`` equals :attr:`TrialSignals.f_human_w` when ``ft_robot``
    has the same stamps as ``ft_human``.

    Parameters
    ----------
    recording : Recording
        With ``ft_human`` and ``robot_pose`` (and optionally ``mocap/human``).
    config : TrialConfig or None
        Frames, signs, ``[clock]``, ``[preprocess]``; None: the paper's setup.
    mode : str or None
        ``smoothed`` or ``causal``; None: ``[preprocess] mode``.
    clock_offset_s : float or None
        Pose minus F/T clock (s); None: ``[clock] pose_minus_ft_s``, else 0.
    align : bool
        Estimate the mocap offset as :func:`preprocess` does.

    Returns
    -------
    HumanForceSignals
        The human's force (N) in w and in the handle sensor frame, on the time base.
    """
    cfg = config or paper_setup()
    recording = apply_calibration(recording, cfg)  # [calibration]: biases, payload, pose
    settings = settings_from_config(cfg, mode=mode)
    if "ft_human" not in {sensor.name for sensor in cfg.wrench_sensors()}:
        msg = (
            f"{cfg.source or 'config'}: the study's human force needs an ft_human sensor; "
            f"the {cfg.setup_name()} has none ([ft_sensors])"
        )
        raise PreprocessError(msg)
    _check_present(recording, cfg, ("ft_human", "robot_pose"))
    loaded = _load(recording, settings, ("ft_human", "robot_pose"))
    offset, source = _resolve_offset("clock_offset_s", clock_offset_s, cfg.clock.pose_minus_ft_s)
    off = 0.0 if offset is None else offset
    raw = _raw(loaded, cfg, settings, off, kinematics=False)
    notes = list(loaded.notes)
    fl = _filter_raw(loaded, cfg, settings, raw, notes, align=align)
    out, p_mocap, n_edge = fl.out, fl.p_mocap, fl.n_edge
    keep = slice(n_edge, len(raw.grid) - n_edge)
    log = ProcessingLog(
        mode=settings.mode,
        filters={"all": fl.filter_description, "pose_interpolation": raw.interp},
        clock_offset_s=off,
        clock_offset_source=source,
        mocap_offset_s=fl.mocap_offset_s,
        gaps=tuple(fl.gaps),
        trimmed_s=fl.trimmed_s,
        notes=tuple(notes),
    )
    return HumanForceSignals(
        t_s=raw.grid[keep],
        f_human_w=out[keep, 0:3],
        f_human_sensor=out[keep, 3:6],
        p_w_h_mocap=None if p_mocap is None else p_mocap[keep],
        metadata={**recording.metadata, "t0_ns": loaded.t_ref_ns},
        log=log,
    )
