"""Static calibration sets: hold detection, hold means and the gravity model.

A static set is a recording (or a table) of holds: the robot stops in K
orientations, the sensor's readings are averaged per hold, and a gravity model
gives the payload's mass, centre of mass and the sensor's six biases — and,
when asked, the sensor's mounting rotation and the gravity direction (Bagge
Carlson, "On the calibration of force/torque sensors in robotics", 2019;
docs/MATH.md, "Static calibration").

The model of hold k, in the sensor frame ``s`` (sign ``σ``: +1 when the sensor
reports the wrench applied to the payload):

    g_s,k = R_r_sᵀ R_w_r,kᵀ g_w          gravity in s
    f_k   = σ (-m g_s,k) + b_f            the sensor holds the payload up
    τ_k   = σ (g_s,k × h) + b_τ           h = m c_s, c_s the CoM in s

It is linear in ``(m, h, b)``; the mounting rotation ``R_r_s = R_r_s0 Exp(δ)``
and the gravity direction ``g_w = g₀ Exp(φ) u₀`` enter nonlinearly and are
refined by Gauss–Newton from the linear (Procrustes) start.  Several sensors
on one object are summed in r, which leaves only their combined offset (in r)
identifiable.  Hold means are weighted by their sample count; force and torque
noise levels are estimated from the residuals (two groups), so the standard
errors carry the scatter actually seen.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from phri_analysis.config import StaticConfig, TrialConfig
from phri_analysis.errors import ConfigError, EstimationError, RecordingError
from phri_analysis.estimation._common import identifiability
from phri_analysis.frames import R_from_q_xyzw, skew
from phri_analysis.io.holds import HoldTable
from phri_analysis.recording import Recording, Stream

__all__ = [
    "BIAS_NAMES",
    "G0_M_S2",
    "HoldSet",
    "HoldSettings",
    "SensorMount",
    "StaticFit",
    "detect_holds",
    "effective_window_s",
    "fit_static",
    "gravity_snippet",
    "hold_means",
    "holds_from_recording",
    "holds_from_table",
    "is_static_recording",
    "sensor_mounts",
    "static_defaults",
    "static_settings",
    "wrench_in_sensor_frame",
]

Array = NDArray[np.float64]

#: Magnitude of gravity (m/s²), as preprocessing's ``G_W``.
G0_M_S2 = 9.81
#: Gravity direction in w when it is not estimated.
_U0_W = np.array([0.0, 0.0, -1.0])
#: Names of the six biases of a sensor, in its own frame (N, N m).
BIAS_NAMES: tuple[str, ...] = ("b_fx", "b_fy", "b_fz", "b_tx", "b_ty", "b_tz")
_BASE_NAMES = ("m", "h_x", "h_y", "h_z", *BIAS_NAMES)
_ROT_NAMES = ("rot_x", "rot_y", "rot_z")
_GRAV_NAMES = ("grav_1", "grav_2")


#: How holds are found and a static set is fitted: ``[static]`` of the config, parsed
#: and validated by the config (:class:`~phri_analysis.config.StaticConfig`).
HoldSettings = StaticConfig


def static_settings(config: TrialConfig | None, **overrides: Any) -> HoldSettings:
    """:class:`HoldSettings` from ``[static]`` of ``config`` and keyword overrides.

    Parameters
    ----------
    config : TrialConfig or None
        Its parsed ``[static]`` (:attr:`~phri_analysis.config.TrialConfig.static`);
        None: the defaults.
    **overrides
        Field values (validated again); None is not given.

    Returns
    -------
    HoldSettings
    """
    st = config.static if config is not None else StaticConfig()
    changes = {k: v for k, v in overrides.items() if v is not None}
    return replace(st, **changes) if changes else st


@dataclass(frozen=True)
class SensorMount:
    """A wrench sensor on the object: stream name, sign, pose of its frame in r.

    Parameters
    ----------
    name : str
        The wrench stream's name (e.g. ``ft_robot``).
    sign : int
        +1 when it reports the wrench applied to the object, -1 when the opposite
        (docs/MATH.md, measured wrench).
    R_r_s : ndarray, shape (3, 3)
        Rotation of the sensor frame s into r.
    p_r_s : ndarray, shape (3,)
        Origin of s in r, m.
    """

    name: str
    sign: int
    R_r_s: Array = field(repr=False)
    p_r_s: Array = field(repr=False)

    def with_rotation(self, Q: ArrayLike) -> SensorMount:
        """The same sensor mounted rotated by ``Q`` (R_r_s Q).

        Parameters
        ----------
        Q : array_like, shape (3, 3)
            Rotation applied on the sensor side, s' → s.

        Returns
        -------
        SensorMount
        """
        return replace(self, R_r_s=self.R_r_s @ np.asarray(Q, dtype=np.float64))


def sensor_mounts(config: TrialConfig, names: Sequence[str]) -> tuple[SensorMount, ...]:
    """The mounts of the wrench streams ``names`` from the setup's F/T sensors.

    Parameters
    ----------
    config : TrialConfig
        Setup whose F/T sensors give sign, ``q_r_s_xyzw`` and ``p_r_s_m``.
    names : sequence of str
        Wrench stream names, in the order of the holds' sensors.

    Returns
    -------
    tuple of SensorMount
        One per name, in order.

    Raises
    ------
    ConfigError
        A name that is not an F/T sensor of the setup.
    """
    table = {s.name: s for s in config.wrench_sensors()}
    out = []
    for n in names:
        if n not in table:
            msg = f"no F/T sensor {n!r} in the {config.setup_name()}; known: {', '.join(table)}"
            raise ConfigError(msg)
        s = table[n]
        R = R_from_q_xyzw(s.array("q_r_s_xyzw"))
        out.append(SensorMount(n, int(s.sign), np.asarray(R), s.array("p_r_s_m")))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class HoldSet:
    """Averaged holds of a static set.

    Parameters
    ----------
    R_w_r : ndarray, shape (K, 3, 3)
        Orientation of r in w per hold.
    p_w_r : ndarray, shape (K, 3)
        Position of r in w per hold, m.
    wrench : ndarray, shape (K, S, 6)
        Mean reading of each of S sensors in its own frame, as reported (before sign
        and bias), ``[f (N), τ (N m)]``.
    wrench_std : ndarray, shape (K, S, 6)
        Within-hold standard deviation of the readings (NaN when unknown).
    n_samples : ndarray of int, shape (K,)
        Samples averaged per hold (the fewest over the sensors).
    t_start_s, t_stop_s : ndarray, shape (K,)
        Span averaged, s on the pose clock from its first stamp; NaN for tables.
    sensors : tuple of str
        The S wrench stream names.
    source : str
        Where the holds come from (path), for messages.

    Raises
    ------
    RecordingError
        Arrays of inconsistent shapes, or NaN/inf in the wrenches or orientations.
    """

    R_w_r: Array = field(repr=False)
    p_w_r: Array = field(repr=False)
    wrench: Array = field(repr=False)
    wrench_std: Array = field(repr=False)
    n_samples: NDArray[np.int64] = field(repr=False)
    t_start_s: Array = field(repr=False)
    t_stop_s: Array = field(repr=False)
    sensors: tuple[str, ...] = ("ft_robot",)
    source: str = ""

    def __post_init__(self) -> None:
        K = len(self.R_w_r)
        S = len(self.sensors)
        shapes = {
            "R_w_r": (self.R_w_r, (K, 3, 3)),
            "p_w_r": (self.p_w_r, (K, 3)),
            "wrench": (self.wrench, (K, S, 6)),
            "wrench_std": (self.wrench_std, (K, S, 6)),
            "n_samples": (self.n_samples, (K,)),
            "t_start_s": (self.t_start_s, (K,)),
            "t_stop_s": (self.t_stop_s, (K,)),
        }
        for name, (arr, shape) in shapes.items():
            if np.shape(arr) != shape:
                msg = (
                    f"{self.source or 'holds'}: {name} has shape {np.shape(arr)}, expected {shape}"
                )
                raise RecordingError(msg)
        if not (np.all(np.isfinite(self.wrench)) and np.all(np.isfinite(self.R_w_r))):
            msg = f"{self.source or 'holds'}: hold wrenches or orientations contain NaN or inf"
            raise RecordingError(msg)

    def __len__(self) -> int:
        return len(self.R_w_r)

    def subset(self, keep: ArrayLike) -> HoldSet:
        """The holds selected by the boolean mask or indices ``keep``.

        Parameters
        ----------
        keep : array_like
            Boolean mask of shape (K,) or integer indices of the holds to keep.

        Returns
        -------
        HoldSet
        """
        k = np.asarray(keep)
        return replace(
            self,
            R_w_r=self.R_w_r[k],
            p_w_r=self.p_w_r[k],
            wrench=self.wrench[k],
            wrench_std=self.wrench_std[k],
            n_samples=self.n_samples[k],
            t_start_s=self.t_start_s[k],
            t_stop_s=self.t_stop_s[k],
        )

    def with_poses(self, R_w_r: ArrayLike) -> HoldSet:
        """A copy with other orientations (diagnosis: an inverted pose).

        Parameters
        ----------
        R_w_r : array_like, shape (K, 3, 3)
            New orientation of r in w per hold.

        Returns
        -------
        HoldSet
        """
        return replace(self, R_w_r=np.asarray(R_w_r, dtype=np.float64))


def wrench_in_sensor_frame(holds: HoldSet, mounts: Sequence[SensorMount]) -> HoldSet:
    """Holds whose wrenches were saved in w, rotated back into each sensor's frame.

    A wrench ``w_s`` in s saved in w reads ``(R_w_s f_s, R_w_s τ_s)`` with
    ``R_w_s,k = R_w_r,k R_r_s`` (rotated, the torque about the same point): its
    inverse is ``R_w_s,kᵀ``.

    Parameters
    ----------
    holds : HoldSet
        Holds whose ``wrench`` (K, S, 6) is expressed in w (N, N m).
    mounts : sequence of SensorMount
        One per sensor of ``holds``, giving ``R_r_s``.

    Returns
    -------
    HoldSet
        The same holds with each wrench in its sensor's frame s.

    Raises
    ------
    EstimationError
        When the number of mounts differs from the number of sensors.
    """
    if len(mounts) != len(holds.sensors):
        msg = f"{len(mounts)} sensor mounts for {len(holds.sensors)} sensors of the holds"
        raise EstimationError(msg)
    w = holds.wrench.copy()
    for i, m in enumerate(mounts):
        R_w_s = np.einsum("kij,jl->kil", holds.R_w_r, m.R_r_s)  # (K, 3, 3)
        w[:, i, :3] = np.einsum("kji,kj->ki", R_w_s, holds.wrench[:, i, :3])
        w[:, i, 3:] = np.einsum("kji,kj->ki", R_w_s, holds.wrench[:, i, 3:])
    return replace(holds, wrench=w)


def _windowed_rates(t_s: Array, p: Array, rot: Rotation, window_s: float) -> tuple[Array, Array]:
    """Speed (m/s) and angular rate (rad/s) over a centred window of ``window_s``."""
    lo = np.searchsorted(t_s, t_s - window_s / 2, side="left")
    hi = np.searchsorted(t_s, t_s + window_s / 2, side="right") - 1
    lo = np.clip(lo, 0, len(t_s) - 1)
    hi = np.clip(hi, 0, len(t_s) - 1)
    dt = t_s[hi] - t_s[lo]
    ok = dt > 0
    dt = np.where(ok, dt, 1.0)
    speed = np.linalg.norm(p[hi] - p[lo], axis=1) / dt
    angle = (rot[lo].inv() * rot[hi]).magnitude() / dt
    return np.where(ok, speed, np.inf), np.where(ok, angle, np.inf)


#: The still window spans at least this many sample periods (a window of 0.1 s holds no
#: two samples of a 10 Hz pose: holds at 10 Hz were never found).
MIN_WINDOW_PERIODS = 2.5


def effective_window_s(t_s: ArrayLike, settings: HoldSettings) -> float:
    """The still window (s) used on stamps ``t_s`` (N,): ``window_s``, widened to
    :data:`MIN_WINDOW_PERIODS` median sample periods at low rates (10 Hz: 0.25 s).

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Pose stamps, s, increasing.
    settings : HoldSettings
        Gives ``window_s``.

    Returns
    -------
    float
        The window, s; ``window_s`` with fewer than two stamps.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if len(t) < 2:
        return float(settings.window_s)
    return float(max(settings.window_s, MIN_WINDOW_PERIODS * float(np.median(np.diff(t)))))


def static_defaults() -> dict[str, Any]:
    """The ``[static]`` keys and their defaults, for ``phri config init`` / ``config show``.

    Returns
    -------
    dict of str to Any
        Key -> default (TOML-ready: tuples as lists); ``window_s`` is a minimum,
        widened to 2.5 sample periods at low pose rates (:func:`effective_window_s`).
    """
    return StaticConfig().defaults()


def still_mask(
    t_s: Array, p_w_r: ArrayLike, q_w_r_xyzw: ArrayLike, settings: HoldSettings
) -> NDArray[np.bool_]:
    """(N,) True where the pose is still over the centred ``window_s`` (local: a sample
    depends on the samples within ``window_s / 2`` only)."""
    rot = Rotation.from_quat(np.asarray(q_w_r_xyzw, dtype=np.float64))
    window = effective_window_s(t_s, settings)
    speed, rate = _windowed_rates(t_s, np.asarray(p_w_r, dtype=np.float64), rot, window)
    return np.asarray((speed <= settings.max_speed_m_s) & (rate <= settings.max_rate_rad_s))


def detect_holds(
    t_s: ArrayLike, p_w_r: ArrayLike, q_w_r_xyzw: ArrayLike, settings: HoldSettings
) -> list[tuple[float, float]]:
    """Still segments of a pose stream, each ``(start_s, stop_s)`` after trimming.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Pose stamps, s, increasing.
    p_w_r : array_like, shape (N, 3)
        Position of r in w, m.
    q_w_r_xyzw : array_like, shape (N, 4)
        Orientation of r in w, quaternion ``[x, y, z, w]``.
    settings : HoldSettings
        Still thresholds, window, trim and minimum duration.

    Returns
    -------
    list of (float, float)
        ``(start_s, stop_s)`` on the clock of ``t_s`` of every still segment lasting
        at least ``min_duration_s`` once ``trim_s`` is cut from each end; empty with
        fewer than 3 samples.
    """
    t = np.asarray(t_s, dtype=np.float64)
    if len(t) < 3:
        return []
    still = still_mask(t, p_w_r, q_w_r_xyzw, settings)
    edges = np.diff(np.concatenate([[0], still.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    out = []
    for a, b in zip(starts, stops, strict=True):
        t0, t1 = t[a] + settings.trim_s, t[b] - settings.trim_s
        if t1 - t0 >= settings.min_duration_s:
            out.append((float(t0), float(t1)))
    return out


def hold_means(
    pose: Stream,
    wrenches: Mapping[str, Stream],
    segments: Sequence[tuple[float, float]],
    *,
    pose_minus_ft_s: float = 0.0,
    source: str = "",
) -> HoldSet:
    """Average the pose and every wrench stream over each segment (pose clock, s).

    A wrench sample at stamp ``t`` belongs to the pose instant ``t + pose_minus_ft_s``.
    Segments where a wrench stream has no sample are dropped.

    Parameters
    ----------
    pose : Stream
        ``robot_pose``: values (N, 7) ``[p_w_r (m), q_w_r_xyzw]``.
    wrenches : mapping of str to Stream
        Wrench streams by name, values (M, 6) ``[f (N), τ (N m)]`` in each sensor's
        frame.
    segments : sequence of (float, float)
        ``(start_s, stop_s)`` on the pose clock (s from its first stamp), e.g. from
        :func:`detect_holds`.
    pose_minus_ft_s : float
        Clock offset, s: pose time minus F/T time of the same instant.
    source : str
        Where from, for messages.

    Returns
    -------
    HoldSet
        One hold per segment that every wrench stream has samples in; orientations
        are the rotation mean.
    """
    t0_ns = int(pose.stamp_ns[0])
    tp = (pose.stamp_ns - t0_ns) * 1e-9
    names = tuple(wrenches)
    rows: list[tuple[Array, Array, Array, Array, int, float, float]] = []
    for a, b in segments:
        sel = (tp >= a) & (tp <= b)
        if not np.any(sel):
            continue
        R = Rotation.from_quat(pose.values[sel, 3:7]).mean().as_matrix()
        p = pose.values[sel, :3].mean(axis=0)
        means, stds, counts = [], [], []
        for n in names:
            w = wrenches[n]
            tw = (w.stamp_ns - t0_ns) * 1e-9 + pose_minus_ft_s
            ws = (tw >= a) & (tw <= b)
            if not np.any(ws):
                break
            means.append(w.values[ws].mean(axis=0))
            stds.append(w.values[ws].std(axis=0, ddof=1) if ws.sum() > 1 else np.full(6, np.nan))
            counts.append(int(ws.sum()))
        else:
            rows.append((R, p, np.array(means), np.array(stds), min(counts), a, b))
    K = len(rows)
    return HoldSet(
        R_w_r=np.array([r[0] for r in rows]).reshape(K, 3, 3),
        p_w_r=np.array([r[1] for r in rows]).reshape(K, 3),
        wrench=np.array([r[2] for r in rows]).reshape(K, len(names), 6),
        wrench_std=np.array([r[3] for r in rows]).reshape(K, len(names), 6),
        n_samples=np.array([r[4] for r in rows], dtype=np.int64).reshape(K),
        t_start_s=np.array([r[5] for r in rows], dtype=np.float64).reshape(K),
        t_stop_s=np.array([r[6] for r in rows], dtype=np.float64).reshape(K),
        sensors=names,
        source=source,
    )


def _wrench_names(recording: Recording, config: TrialConfig) -> tuple[str, ...]:
    wanted = [s.name for s in config.wrench_sensors()]
    names = tuple(n for n in wanted if n in recording and len(recording[n]))
    if not names:
        src = recording.metadata.get("source_path", "recording")
        msg = (
            f"{src}: none of the F/T streams of the {config.setup_name()} is in the "
            f"recording (streams: {', '.join(sorted(recording.streams))})"
        )
        raise RecordingError(msg)
    return names


def holds_from_recording(
    recording: Recording, config: TrialConfig, settings: HoldSettings | None = None
) -> HoldSet:
    """Detect the holds of ``recording`` (its ``robot_pose``) and average every wrench stream.

    Parameters
    ----------
    recording : Recording
        Has ``robot_pose`` and at least one of the setup's F/T streams.
    config : TrialConfig
        The setup's F/T sensors, the ``[clock]`` pose-minus-F/T offset and
        ``[static]``.
    settings : HoldSettings, optional
        Overrides ``[static]`` of ``config``.

    Returns
    -------
    HoldSet

    Raises
    ------
    RecordingError
        No F/T stream of the setup in the recording, or fewer than 3 pose samples.
    """
    st = settings or static_settings(config)
    pose = recording["robot_pose"]
    names = _wrench_names(recording, config)
    if len(pose) < 3:
        msg = f"{pose.source or 'robot_pose'}: {len(pose)} pose samples, too few for holds"
        raise RecordingError(msg)
    t = (pose.stamp_ns - pose.stamp_ns[0]) * 1e-9
    segs = detect_holds(t, pose.values[:, :3], pose.values[:, 3:7], st)
    offset = config.clock.pose_minus_ft_s or 0.0
    src = str(recording.metadata.get("source_path", ""))
    return hold_means(
        pose, {n: recording[n] for n in names}, segs, pose_minus_ft_s=offset, source=src
    )


def is_static_recording(
    recording: Recording, config: TrialConfig, settings: HoldSettings | None = None
) -> bool:
    """True when the pose is still in at least ``min_holds`` holds covering enough of it.

    Parameters
    ----------
    recording : Recording
        Looked at through its ``robot_pose`` (False without one).
    config : TrialConfig
        Gives ``[static]`` when ``settings`` is None.
    settings : HoldSettings, optional
        Thresholds, ``min_holds`` and ``min_still_fraction``.

    Returns
    -------
    bool
        Whether the holds (trimmed ends included) cover ``min_still_fraction`` of the
        recording's duration.
    """
    st = settings or static_settings(config)
    if "robot_pose" not in recording or len(recording["robot_pose"]) < 3:
        return False
    pose = recording["robot_pose"]
    t = (pose.stamp_ns - pose.stamp_ns[0]) * 1e-9
    segs = detect_holds(t, pose.values[:, :3], pose.values[:, 3:7], st)
    if len(segs) < st.min_holds or t[-1] <= 0:
        return False
    # the trimmed ends count as still too
    covered = sum(b - a + 2 * st.trim_s for a, b in segs)
    return bool(covered >= st.min_still_fraction * t[-1])


# ----------------------------------------------------------------------------- the fit


@dataclass(frozen=True, eq=False)
class StaticFit:
    """The gravity-model fit of a static set (SI units).

    Parameters
    ----------
    mass_kg, mass_std_kg : float
        Payload mass and its standard error, kg.
    com_r_m, com_r_std_m : ndarray, shape (3,)
        Centre of mass in r and its standard errors, m.
    com_s_m : ndarray, shape (3,)
        Centre of mass in the (first) sensor frame s, m.
    bias, bias_std : ndarray, shape (6,)
        The sensor's biases ``[b_f (N), b_τ (N m)]`` in its own frame as it reports
        them (:data:`BIAS_NAMES`), and their standard errors; with several sensors,
        their combined offset in r.
    R_r_s : ndarray, shape (3, 3)
        Mounting rotation used, s → r (estimated or the configured one).
    rotation_deg, rotation_std_deg : float or None
        Angle of the change of mounting the fit found and its standard error, deg;
        None when not estimated.
    gravity_w : ndarray, shape (3,)
        Unit gravity direction in w used.
    gravity_deg, gravity_std_deg : float or None
        Its angle from -z and the standard error, deg; None when not estimated.
    x, cov : ndarray, shapes (p,) and (p, p)
        The fitted vector ``[m, h (kg m, h = m c_s), biases, rotation (rad),
        gravity (rad)]`` and its covariance.
    names : tuple of str
        The p names of ``x``.
    residual : ndarray, shape (K, 6)
        Hold residuals, N and N m.
    hold_ratio : ndarray, shape (K,)
        Each hold's RMS residual over the configured sensor noise.
    residual_ratio : float
        The same over the whole set.
    noise_sigma : ndarray, shape (2,)
        Force (N) and torque (N m) scatter of the hold means the fit saw.
    outliers : tuple of int
        Indices of the holds the outlier test rejects.
    unidentifiable : tuple of str
        Names of ``x`` the set does not determine.
    add_orientations : tuple of (ndarray, ndarray)
        Suggested holds to add: the gravity direction in r (3,) and the
        roll-pitch-yaw (xyz) of r in w (3,), deg.
    sensors : tuple of str
        The wrench streams fitted.
    n_holds : int
        K, the holds used.
    warnings : tuple of str
        Human-readable remarks.
    """

    mass_kg: float
    mass_std_kg: float
    com_r_m: Array = field(repr=False)
    com_r_std_m: Array = field(repr=False)
    com_s_m: Array = field(repr=False)
    bias: Array = field(repr=False)
    bias_std: Array = field(repr=False)
    R_r_s: Array = field(repr=False)
    rotation_deg: float | None
    rotation_std_deg: float | None
    gravity_w: Array = field(repr=False)
    gravity_deg: float | None
    gravity_std_deg: float | None
    x: Array = field(repr=False)
    cov: Array = field(repr=False)
    names: tuple[str, ...]
    residual: Array = field(repr=False)
    hold_ratio: Array = field(repr=False)
    residual_ratio: float
    noise_sigma: Array = field(repr=False)
    outliers: tuple[int, ...]
    unidentifiable: tuple[str, ...]
    add_orientations: tuple[tuple[Array, Array], ...] = field(repr=False)
    sensors: tuple[str, ...]
    n_holds: int
    warnings: tuple[str, ...] = ()

    @property
    def identifies_all(self) -> bool:
        """Whether the holds identify every parameter of the fit."""
        return not self.unidentifiable

    def first_moments_r(self) -> tuple[Array, Array]:
        """The mass and first moments in r and the set's information about them.

        The fitted vector holds the first moments ``h_s = m c_s`` in the sensor frame;
        in r they are ``h_r = m p_r_s + R_r_s Exp(δ) h_s`` (δ the mounting's chart
        coordinates when the rotation is fitted).  The information of the whole vector
        (the pseudo-inverse of :attr:`cov`) is carried to ``(m, h_r, nuisance)`` and the
        nuisance (biases, mounting, gravity) marginalised out (its Schur complement).

        Returns
        -------
        theta4 : ndarray, shape (4,)
            ``[m, m c_x, m c_y, m c_z]`` in r (kg, kg m).
        information : ndarray, shape (4, 4)
            Its information (inverse covariance, on the identifiable subspace),
            units kg⁻², kg⁻² m⁻¹, kg⁻² m⁻².
        """
        if not np.all(np.isfinite(self.cov)):
            msg = (
                "the static fit has no covariance (as many parameters as equations): "
                "add holds to apply an object prior"
            )
            raise EstimationError(msg)
        m = float(self.mass_kg)
        R = np.asarray(self.R_r_s, dtype=np.float64)
        c_s = np.asarray(self.com_s_m, dtype=np.float64)
        p_r_s = np.asarray(self.com_r_m, dtype=np.float64) - R @ c_s
        h_s = m * c_s
        n = len(self.x)
        # J = ∂x/∂x' at the fit, x' = (m, h_r, nuisance): h_s = Exp(-δ) Rᵀ (h_r - m p)
        J = np.eye(n)
        J[1:4, 0] = -R.T @ p_r_s
        J[1:4, 1:4] = R.T
        if "rot_x" in self.names:
            i = self.names.index("rot_x")
            J[1:4, i : i + 3] = skew(h_s)  # ∂(Exp(-δ) v)/∂δ = [v]×
        F = np.linalg.pinv(0.5 * (self.cov + self.cov.T), rcond=1e-12, hermitian=True)
        Fp = J.T @ F @ J
        A, Bm, Dm = Fp[:4, :4], Fp[:4, 4:], Fp[4:, 4:]
        info = A - Bm @ np.linalg.pinv(Dm, rcond=1e-12, hermitian=True) @ Bm.T
        theta4 = np.concatenate([[m], m * np.asarray(self.com_r_m, dtype=np.float64)])
        return theta4, np.asarray(0.5 * (info + info.T), dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (non-finite numbers become ``null``).

        Returns
        -------
        dict of str to Any
            The fields under their report names (``com_m``, ``hold_residual``, ...),
            arrays as nested lists, plus ``"mode": "static"``.
        """

        def fl(a: Any) -> Any:
            arr = np.asarray(a, dtype=np.float64)
            if arr.ndim == 0:
                v = float(arr)
                return v if np.isfinite(v) else None
            return [fl(v) for v in arr]

        return {
            "mode": "static",
            "sensors": list(self.sensors),
            "holds": self.n_holds,
            "mass_kg": fl(self.mass_kg),
            "mass_std_kg": fl(self.mass_std_kg),
            "com_m": fl(self.com_r_m),
            "com_std_m": fl(self.com_r_std_m),
            "com_sensor_m": fl(self.com_s_m),
            "bias": fl(self.bias),
            "bias_std": fl(self.bias_std),
            "bias_names": list(BIAS_NAMES),
            "R_r_s": fl(self.R_r_s),
            "rotation_deg": self.rotation_deg,
            "rotation_std_deg": self.rotation_std_deg,
            "gravity_w": fl(self.gravity_w),
            "gravity_deg": self.gravity_deg,
            "gravity_std_deg": self.gravity_std_deg,
            "parameter_names": list(self.names),
            "x": fl(self.x),
            "cov": fl(self.cov),
            "hold_residual": fl(self.residual),
            "hold_ratio": fl(self.hold_ratio),
            "residual_ratio": fl(self.residual_ratio),
            "noise_sigma": fl(self.noise_sigma),
            "outlier_holds": list(self.outliers),
            "unidentifiable": list(self.unidentifiable),
            "add_orientations": [
                {"gravity_r": fl(d), "rpy_w_r_deg": fl(rpy)} for d, rpy in self.add_orientations
            ],
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True, eq=False)
class _Problem:
    """Hold data reduced to one (virtual) sensor frame s.

    ``R_r_s0`` and ``u_w`` are where the nonlinear parameters are zero: the
    mounting ``R_r_s = R_r_s0 Exp(δ)`` and gravity ``g_w = g₀ Exp(B φ) u_w``.
    The fit moves them to its start and then to its solution (a chart centred
    on the estimate, so the covariance is that of perturbations at the fit).
    """

    w: Array  # (K, 6) readings in s
    G: Array  # (K, 3, 3) R_w_r,kᵀ: w -> r
    weight: Array  # (K,) sample counts
    sign: int
    R_r_s0: Array
    p_r_s: Array
    single: bool
    u_w: Array  # (3,) unit gravity direction in w at φ = 0


def _problem(holds: HoldSet, mounts: Sequence[SensorMount], u_w: ArrayLike = _U0_W) -> _Problem:
    if len(mounts) != len(holds.sensors):
        msg = f"{len(mounts)} sensor mounts for {len(holds.sensors)} sensors of the holds"
        raise EstimationError(msg)
    u = np.asarray(u_w, dtype=np.float64)
    u = u / np.linalg.norm(u)
    G = np.transpose(holds.R_w_r, (0, 2, 1))
    n = np.maximum(holds.n_samples.astype(np.float64), 1.0)
    if len(mounts) == 1:
        m = mounts[0]
        return _Problem(holds.wrench[:, 0], G, n, m.sign, m.R_r_s, m.p_r_s, True, u)
    # several sensors on one object: the summed wrench in r (16), s = r
    y = np.zeros((len(holds), 6))
    for i, m in enumerate(mounts):
        f = m.sign * holds.wrench[:, i, :3] @ m.R_r_s.T
        tau = m.sign * holds.wrench[:, i, 3:] @ m.R_r_s.T + np.cross(m.p_r_s, f)
        y += np.hstack([f, tau])
    return _Problem(y, G, n, 1, np.eye(3), np.zeros(3), False, u)


def _cross(a: Array, b: Array) -> Array:
    """``a × b`` along the last axis (np.cross's overhead dominates the fit's model)."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _tangent_basis(u: Array) -> Array:
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(u, a)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, _cross(u, e1)], axis=1)  # (3, 2)


@dataclass(frozen=True)
class _Layout:
    rot: bool
    grav: bool

    @property
    def names(self) -> tuple[str, ...]:
        return _BASE_NAMES + (_ROT_NAMES if self.rot else ()) + (_GRAV_NAMES if self.grav else ())

    def split(self, x: Array) -> tuple[float, Array, Array, Array, Array]:
        d = x[10:13] if self.rot else np.zeros(3)
        phi = x[13 if self.rot else 10 :][:2] if self.grav else np.zeros(2)
        return float(x[0]), x[1:4], x[4:10], d, phi


def _exp(rv: Array) -> Array:
    """Rotation matrix of the rotation vector ``rv`` (Rodrigues; scipy's objects cost
    more than the whole model of a hold set, and the fit evaluates it thousands of times)."""
    th = float(np.sqrt(rv @ rv))
    K = skew(rv)
    if th < 1e-8:
        return np.asarray(np.eye(3) + K + 0.5 * K @ K, dtype=np.float64)
    return np.asarray(
        np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K, dtype=np.float64
    )


def _gravity_w(phi: Array, u_w: Array) -> Array:
    """Gravity in w (m/s²): ``g₀ Exp(B φ) u_w``, B an orthonormal tangent basis at u_w."""
    B = _tangent_basis(u_w)
    return np.asarray(_exp(B @ phi) @ u_w * G0_M_S2)


def _predict(pr: _Problem, lay: _Layout, x: Array) -> Array:
    m, h, b, d, phi = lay.split(x)
    R_r_s = pr.R_r_s0 @ _exp(d)
    g_r = np.einsum("kij,j->ki", pr.G, _gravity_w(phi, pr.u_w))
    g_s = g_r @ R_r_s  # R_r_sᵀ g_r, row-wise
    f = pr.sign * (-m * g_s) + b[:3]
    tau = pr.sign * _cross(g_s, h) + b[3:]
    return np.hstack([f, tau])


def _linear_start(pr: _Problem, lay: _Layout, x_prev: Array | None = None) -> Array:
    """(m, h, b) by weighted linear least squares at the rotation and gravity of ``x_prev``
    (at the chart's centre, δ = φ = 0, without it): exact, the model is linear in them."""
    K = len(pr.w)
    d0 = np.zeros(3)
    phi0 = np.zeros(2)
    if x_prev is not None:
        _m, _h, _b, d0, phi0 = lay.split(x_prev)
    g_r = np.einsum("kij,j->ki", pr.G, _gravity_w(phi0, pr.u_w))
    R = pr.R_r_s0 @ _exp(d0)
    g_s = g_r @ R
    A_f = np.zeros((K, 3, 10))
    A_f[:, :, 0] = -pr.sign * g_s
    A_f[:, :, 4:7] = np.eye(3)
    A_t = np.zeros((K, 3, 10))
    A_t[:, :, 1:4] = pr.sign * skew(g_s)  # σ g_s × h = σ [g_s]x h
    A_t[:, :, 7:10] = np.eye(3)
    sw = np.repeat(np.sqrt(pr.weight), 6)
    A = np.concatenate([A_f, A_t], axis=1).reshape(-1, 10) * sw[:, None]
    sol, *_ = np.linalg.lstsq(A, pr.w.reshape(-1) * sw, rcond=None)
    x = np.concatenate([sol, d0 if lay.rot else [], phi0 if lay.grav else []])
    return np.asarray(x, dtype=np.float64)


def _kabsch(pr: _Problem, g_r: Array) -> Array:
    """R_r_s in closed form from the forces (Procrustes; Bagge Carlson 2019).

    With the bias removed by centring, ``f_k - f̄ = -σ m R_r_sᵀ (g_r,k - ḡ)`` with
    ``m > 0``: the rotation maximising ``Σ n_k (-σ f̃_k)ᵀ R_r_sᵀ g̃_k`` is
    ``R_r_s = U D Vᵀ`` for ``H = Σ n_k g̃_k (-σ f̃_k)ᵀ = U S Vᵀ``; it needs three
    holds whose gravity directions in r are not all on one line.
    """
    w = pr.weight / np.sum(pr.weight)
    gc = g_r - w @ g_r
    fc = pr.w[:, :3] - w @ pr.w[:, :3]
    H = (gc * w[:, None]).T @ (-pr.sign * fc)
    U, _sv, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt))) or 1.0])
    return np.asarray(U @ D @ Vt, dtype=np.float64)


def _gravity_closed_form(pr: _Problem, R_r_s: Array) -> Array | None:
    """The unit gravity direction in w that the forces give, at the mounting ``R_r_s``.

    With a free gravity vector the force model is linear: ``f_k = R_r_sᵀ R_w_r,kᵀ L + b_f``
    with ``L = -σ m g₀ u`` (u the direction, m > 0): its least-squares solution is the
    global one.  None when the holds do not determine L.
    """
    K = len(pr.w)
    A = np.zeros((K, 3, 6))
    A[:, :, :3] = np.einsum("ji,kjl->kil", R_r_s, pr.G)  # R_r_sᵀ G_k
    A[:, :, 3:] = np.eye(3)
    sw = np.repeat(np.sqrt(pr.weight), 3)
    sol, *_ = np.linalg.lstsq(
        A.reshape(-1, 6) * sw[:, None], pr.w[:, :3].reshape(-1) * sw, rcond=None
    )
    L = sol[:3]
    nL = float(np.linalg.norm(L))
    if not np.isfinite(nL) or nL < 1e-12:
        return None
    return np.asarray(-pr.sign * L / nL, dtype=np.float64)


def _sphere(n: int = 120) -> Array:
    """``n`` nearly even unit vectors (Fibonacci sphere) plus the 26 of the cube."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z**2)
    a = np.pi * (1 + 5**0.5) * i
    fib = np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)
    return np.asarray(np.concatenate([_candidates(), fib]), dtype=np.float64)


def _force_cost(pr: _Problem, R_r_s: Array, u_w: Array) -> float:
    """Weighted force RSS at mounting ``R_r_s`` and gravity ``u_w``, mass and bias solved."""
    w = pr.weight / np.sum(pr.weight)
    g_s = np.einsum("kij,j->ki", pr.G, u_w * G0_M_S2) @ R_r_s
    x = -pr.sign * (g_s - w @ g_s)
    fc = pr.w[:, :3] - w @ pr.w[:, :3]
    den = float(np.sum(w[:, None] * x**2))
    m = max(float(np.sum(w[:, None] * x * fc)) / den, 0.0) if den > 0 else 0.0
    return float(np.sum(w[:, None] * (fc - m * x) ** 2))


def _starts(pr: _Problem, lay: _Layout, n_best: int = 3) -> list[tuple[Array, Array]]:
    """Starting mountings and gravity directions ``(R_r_s, u_w)`` for the nonlinear fit.

    Each comes from a global solve: the configured values; the closed-form gravity
    (linear in a free gravity vector); the Procrustes mounting at that gravity;
    with both free, the Procrustes mounting at each direction of a sphere grid,
    ranked by the force residual (mass and bias solved), the best ``n_best`` kept.
    """
    R0, u0 = pr.R_r_s0, pr.u_w
    K = len(pr.w)
    out: list[tuple[Array, Array]] = [(R0, u0)]
    if lay.grav:
        u = _gravity_closed_form(pr, R0)
        if u is not None:
            out.append((R0, u))
    if lay.rot and K >= 3:
        dirs = [u0] if not lay.grav else [*(u for _R, u in out[1:]), *_sphere()]
        scored = []
        for u in dirs:
            R = _kabsch(pr, np.einsum("kij,j->ki", pr.G, u * G0_M_S2))
            scored.append((_force_cost(pr, R, u), R, u))
        scored.sort(key=lambda t: t[0])
        kept: list[tuple[Array, Array]] = []
        for _c, R, u in scored:
            if all(float(u @ v) < 0.99 for _R, v in kept):
                kept.append((R, u))
            if len(kept) == n_best:
                break
        out += kept
    return out


def _recentre(pr: _Problem, lay: _Layout, x: Array) -> tuple[_Problem, Array]:
    """The same fit in the chart centred on ``x``: δ = φ = 0 there."""
    _m, _h, _b, d, phi = lay.split(x)
    R = pr.R_r_s0 @ _exp(d)
    u = _gravity_w(phi, pr.u_w) / G0_M_S2
    x2 = x.copy()
    x2[10:] = 0.0
    return replace(pr, R_r_s0=R, u_w=u / np.linalg.norm(u)), x2


def _chart_x(lay: _Layout, x: Array, R_conf: Array, u_conf: Array, pr: _Problem) -> Array:
    """``x`` with its rotation and gravity as rotation vectors from the configured ones."""
    out = x.copy()
    if lay.rot:
        out[10:13] = Rotation.from_matrix(R_conf.T @ pr.R_r_s0).as_rotvec()
    if lay.grav:
        i = 13 if lay.rot else 10
        c = np.cross(u_conf, pr.u_w)
        ang = float(np.arctan2(np.linalg.norm(c), float(u_conf @ pr.u_w)))
        axis = c / np.linalg.norm(c) if np.linalg.norm(c) > 1e-12 else _tangent_basis(u_conf)[:, 0]
        out[i : i + 2] = _tangent_basis(u_conf).T @ (axis * ang)
    return out


def _scales(m: float, lay: _Layout) -> Array:
    """Column scale ``c`` making each ``x_j / c_j`` a wrench (N or N m), for identifiability."""
    mg = max(abs(m), 1e-3) * G0_M_S2
    n_extra = (3 if lay.rot else 0) + (2 if lay.grav else 0)
    return np.concatenate([np.full(4, 1 / G0_M_S2), np.ones(6), np.full(n_extra, 1 / mg)])


def _wjac(pr: _Problem, lay: _Layout, x: Array, s2: Array) -> Array:
    """Jacobian of the weighted model (6K, p): rows scaled by √n_k / σ_group."""
    group = np.array([0, 0, 0, 1, 1, 1])
    sw = (np.sqrt(pr.weight)[:, None] / np.sqrt(s2[group])[None, :]).ravel()
    return np.asarray(_jacobian(lambda xx: _predict(pr, lay, xx).ravel(), x) * sw[:, None])


def _sigma_channels(config: TrialConfig | None) -> Array:
    s = (config or TrialConfig()).sensors
    sf = s.force_sigma_n if s.force_sigma_n > 0 else 1.0
    st = s.torque_sigma_nm if s.torque_sigma_nm > 0 else 1.0
    return np.array([sf] * 3 + [st] * 3)


def _candidates() -> Array:
    """26 gravity directions: faces, edges and corners of the cube."""
    d = np.array(
        [
            (i, j, k)
            for i in (-1, 0, 1)
            for j in (-1, 0, 1)
            for k in (-1, 0, 1)
            if (i, j, k) != (0, 0, 0)
        ],
        dtype=np.float64,
    )
    return np.asarray(d / np.linalg.norm(d, axis=1)[:, None], dtype=np.float64)


def _jacobian(fun: Any, x: Array) -> Array:
    eps = 1e-6 * np.maximum(1.0, np.abs(x))
    cols = []
    for j in range(len(x)):
        dx = np.zeros_like(x)
        dx[j] = eps[j]
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * eps[j]))
    return np.stack(cols, axis=-1)


def fit_static(
    holds: HoldSet,
    mounts: Sequence[SensorMount],
    *,
    config: TrialConfig | None = None,
    estimate_rotation: bool | None = None,
    estimate_gravity: bool | None = None,
    settings: HoldSettings | None = None,
    rtol: float = 1e-6,
) -> StaticFit:
    """Fit the gravity model to the holds (see the module docstring).

    Parameters
    ----------
    holds : HoldSet
        The averaged holds; wrenches in each sensor's frame (or in w with
        ``wrench_frame = "w"``).
    mounts : sequence of SensorMount
        One per sensor of ``holds``.
    config : TrialConfig, optional
        The sensor noise (for the residual ratio) and ``[static]``.
    estimate_rotation, estimate_gravity : bool, optional
        Override ``[static]``: also fit the mounting rotation / gravity direction.
    settings : HoldSettings, optional
        Overrides ``[static]`` of ``config``.
    rtol : float
        Relative eigenvalue below which a direction is unidentifiable.

    Returns
    -------
    StaticFit

    Raises
    ------
    EstimationError
        Fewer equations (6 per hold) than parameters, a rotation asked for several
        sensors, mounts that do not match the sensors, or a zero or non-finite mass.
    """
    st = settings or static_settings(config)
    rot = st.estimate_rotation if estimate_rotation is None else estimate_rotation
    grav = st.estimate_gravity if estimate_gravity is None else estimate_gravity
    u_conf = np.asarray(st.gravity_w, dtype=np.float64)
    if st.wrench_frame == "w":
        holds = wrench_in_sensor_frame(holds, mounts)
    pr = _problem(holds, mounts, u_conf)
    R_conf = pr.R_r_s0
    if rot and not pr.single:
        msg = "the mounting rotation is estimated for one sensor only, got " + ", ".join(
            holds.sensors
        )
        raise EstimationError(msg)
    lay = _Layout(rot, grav)
    p = len(lay.names)
    K = len(holds)
    if p > 6 * K:
        msg = (
            f"{holds.source or 'holds'}: a static fit of {p} parameters needs at least "
            f"{-(-p // 6)} holds (6 equations each), got {K}"
        )
        raise EstimationError(msg)
    sigma = _sigma_channels(config)
    group = np.array([0, 0, 0, 1, 1, 1])
    s2 = np.array([sigma[0] ** 2, sigma[3] ** 2])
    sw = np.sqrt(pr.weight)[:, None]

    def wres(xx: Array, s2_: Array, pr_: _Problem) -> Array:
        return np.asarray(((pr_.w - _predict(pr_, lay, xx)) * sw / np.sqrt(s2_[group])).ravel())

    def full(nl: Array, pr_: _Problem) -> Array:
        return _linear_start(pr_, lay, np.concatenate([np.zeros(10), nl]))

    def vp_res(nl: Array, s2_: Array, pr_: _Problem) -> Array:
        return wres(full(nl, pr_), s2_, pr_)

    def refine(pr_: _Problem, x0: Array, s2_: Array) -> tuple[_Problem, Array, float]:
        # variable projection: at a given mounting and gravity the model is linear in
        # (m, h, b), with force and torque rows apart, so their solve is the weighted
        # optimum; Levenberg-Marquardt moves only the 3-5 nonlinear parameters
        sol = least_squares(vp_res, x0[10:], args=(s2_, pr_), method="lm", x_scale="jac")
        xx = full(sol.x, pr_)
        pr2, x2 = _recentre(pr_, lay, xx)
        if lay.grav and xx[0] < 0:
            # (m, g_w) and (-m, -g_w) are the same model; with a free direction the mass
            # is positive (u as in _gravity_closed_form), else which of the two a start
            # reaches is decided by round-off (gravity along ±x from a -z start: a tie)
            pr2 = replace(pr2, u_w=-pr2.u_w)
        return pr2, _linear_start(pr2, lay, x2), float(np.sum(wres(xx, s2_, pr_) ** 2))

    x = _linear_start(pr, lay)
    if rot or grav:
        # every start from a global (linear or closed-form) solve; the best refinement wins
        tried = []
        for R_s, u_s in _starts(pr, lay):
            pr_s = replace(pr, R_r_s0=R_s, u_w=u_s)
            tried.append(refine(pr_s, _linear_start(pr_s, lay), s2))
        pr, x, _cost = min(tried, key=lambda t: t[2])  # m > 0: refine() took it
    dof = max(6 * K - p, 0)
    for it in range(3):  # reweight the force / torque groups by the scatter they show
        if (rot or grav) and it > 0:
            pr, x, _cost = refine(pr, x, s2)
        e = (pr.w - _predict(pr, lay, x)) * sw
        if dof > 0:
            # E[RSS_group] = σ² dof / 2: each group holds half the equations and parameters
            s2_new = np.array(
                [
                    np.sum(e[:, :3] ** 2) / max(dof * 0.5, 1e-9),
                    np.sum(e[:, 3:] ** 2) / max(dof * 0.5, 1e-9),
                ]
            )
            s2 = np.maximum(s2_new, 1e-30)
        if not (rot or grav):
            x = _linear_start(pr, lay, x)  # linear in (m, h, b): exact
    J = _wjac(pr, lay, x, s2)
    info = J.T @ J
    scale = _scales(float(x[0]), lay)
    ident = identifiability(info * np.outer(scale, scale), rtol=rtol, names=lay.names)
    cov = np.asarray(np.linalg.pinv(info, rcond=1e-12), dtype=np.float64)
    if dof == 0:
        cov = np.full_like(cov, np.nan)
    std = np.asarray(np.sqrt(np.maximum(np.diag(cov), 0.0)), dtype=np.float64)
    bad = np.array([n in ident.unidentifiable for n in lay.names])
    std[bad] = np.inf
    return _result(
        holds,
        pr,
        lay,
        x,
        cov,
        std,
        J,
        s2,
        sigma,
        ident.unidentifiable,
        st,
        dof,
        rtol,
        R_conf=R_conf,
        u_conf=u_conf,
    )


def _derived(pr: _Problem, lay: _Layout, x: Array) -> Array:
    """[c_r (3), c_s (3)] from the fitted vector."""
    m, h, _b, d, _phi = lay.split(x)
    R = pr.R_r_s0 @ _exp(d)
    c_s = h / m
    return np.concatenate([pr.p_r_s + R @ c_s, c_s])


def _result(
    holds: HoldSet,
    pr: _Problem,
    lay: _Layout,
    x: Array,
    cov: Array,
    std: Array,
    J: Array,
    s2: Array,
    sigma: Array,
    unident: tuple[str, ...],
    st: HoldSettings,
    dof: int,
    rtol: float,
    *,
    R_conf: Array,
    u_conf: Array,
) -> StaticFit:
    K = len(holds)
    m, _h, b, d, phi = lay.split(x)
    warnings: list[str] = []
    if m == 0 or not np.isfinite(m):
        msg = f"{holds.source or 'holds'}: the static fit's mass is zero or not finite"
        raise EstimationError(msg)
    D = _jacobian(lambda xx: _derived(pr, lay, xx), x)
    c = _derived(pr, lay, x)
    c_std = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", D, cov, D), 0.0))
    touched = (
        (np.abs(D[:, ~np.isfinite(std)]) > 1e-12).any(axis=1)
        if np.any(~np.isfinite(std))
        else np.zeros(6, bool)
    )
    c_std[touched] = np.inf
    R_r_s = pr.R_r_s0 @ _exp(d)
    x_out = _chart_x(lay, x, R_conf, u_conf, replace(pr, R_r_s0=R_r_s))
    rot_deg = rot_std = None
    if lay.rot:
        # the chart is centred on the fit: δ's block is the perturbation R_r_s Exp(δ)
        rot_deg = float(np.degrees(Rotation.from_matrix(R_conf.T @ R_r_s).magnitude()))
        rot_std = float(np.degrees(np.sqrt(np.trace(cov[10:13, 10:13]))))
    g_w = _gravity_w(phi, pr.u_w) / G0_M_S2
    grav_deg = grav_std = None
    if lay.grav:
        i = 13 if lay.rot else 10
        grav_deg = float(np.degrees(np.arccos(np.clip(float(g_w @ u_conf), -1.0, 1.0))))
        grav_std = float(np.degrees(np.sqrt(np.trace(cov[i : i + 2, i : i + 2]))))
    resid = pr.w - _predict(pr, lay, x)
    ratio_k = np.sqrt(np.mean((resid / sigma) ** 2, axis=1))
    outliers = _outliers(J, resid, pr.weight, s2, dof, st.outlier_p)
    if outliers:
        warnings.append(
            "outlier hold(s) "
            + ", ".join(str(k) for k in outliers)
            + " (their residual is far beyond the others'; check them or drop them)"
        )
    if not pr.single:
        warnings.append(
            "several sensors: only their combined offset in r is identifiable (bias in r)"
        )
    adds = _orientations_to_add(pr, lay, x, J.T @ J, s2, rtol) if unident else ()
    return StaticFit(
        mass_kg=m,
        mass_std_kg=float(std[0]),
        com_r_m=c[:3],
        com_r_std_m=c_std[:3],
        com_s_m=c[3:],
        bias=np.asarray(b, dtype=np.float64),
        bias_std=np.asarray(std[4:10], dtype=np.float64),
        R_r_s=R_r_s,
        rotation_deg=rot_deg,
        rotation_std_deg=rot_std,
        gravity_w=g_w,
        gravity_deg=grav_deg,
        gravity_std_deg=grav_std,
        x=x_out,
        cov=cov,
        names=lay.names,
        residual=resid,
        hold_ratio=ratio_k,
        residual_ratio=float(np.sqrt(np.mean((resid / sigma) ** 2))),
        noise_sigma=np.sqrt(s2),
        outliers=outliers,
        unidentifiable=unident,
        add_orientations=adds,
        sensors=holds.sensors,
        n_holds=K,
        warnings=tuple(warnings),
    )


def _outliers(
    J: Array, resid: Array, weight: Array, s2: Array, dof: int, p_level: float
) -> tuple[int, ...]:
    """Holds whose deleted residual fails an F test at the Bonferroni level.

    Hold k's statistic is ``(q / r) / ((RSS - q) / (dof - r))`` with
    ``q = e_kᵀ (I - H_kk)⁺ e_k`` the drop of the RSS when the hold is left out, against
    F(r, dof - r) at ``1 - p / K``.  ``r`` is the rank of ``I - H_kk``: 6, unless
    leaving the hold out leaves directions of the parameters undetermined (e.g. 3 holds:
    two do not determine h).  Those directions fit the hold exactly, carry no residual
    and no test (the pseudo-inverse drops them; a solve would divide 0 by 0 there).
    """
    K = len(resid)
    if dof - 6 <= 0 or K < 3:
        return ()
    group = np.array([0, 0, 0, 1, 1, 1])
    e = (resid * np.sqrt(weight)[:, None] / np.sqrt(s2[group])).reshape(K, 6)
    # the hat matrix from J's own singular vectors: through Jᵀ J the condition number is
    # squared, and force rows far noisier than torque rows lost directions in the pinv
    U, sv, _Vt = np.linalg.svd(J, full_matrices=False)
    U = U[:, sv > 1e-10 * sv[0]]
    H = U @ U.T
    rss = float(np.sum(e**2))
    out = []
    for k in range(K):
        idx = slice(6 * k, 6 * k + 6)
        lam, V = np.linalg.eigh(np.eye(6) - H[idx, idx])
        keep = lam > 1e-9  # the eigenvalues of I - H_kk are in [0, 1]
        r = int(np.sum(keep))
        if r == 0 or dof - r <= 0:
            continue
        q = float(np.sum((V[:, keep].T @ e[k]) ** 2 / lam[keep]))
        s2_del = (rss - q) / (dof - r)
        if s2_del > 0 and q / r / s2_del > stats.f.ppf(1 - p_level / K, r, dof - r):
            out.append(k)
    return tuple(out)


def _orientations_to_add(
    pr: _Problem,
    lay: _Layout,
    x: Array,
    info: Array,
    s2: Array,
    rtol: float,
    n_max: int = 3,
) -> tuple[tuple[Array, Array], ...]:
    """Greedy E-optimal gravity directions in r (and an orientation of r) that fill the gaps."""
    sc = _scales(float(x[0]), lay)
    S = 1.0 / np.outer(sc, sc)
    w_mean = float(np.mean(pr.weight))
    chosen: list[tuple[Array, Array]] = []
    cands = [(d, Rotation.align_vectors([d], [pr.u_w])[0]) for d in _candidates()]
    for _ in range(n_max):
        best: tuple[Array, Rotation, Array] | None = None
        best_val = -np.inf
        for d, R_r_w in cands:
            one = replace(pr, w=pr.w[:1], G=R_r_w.as_matrix()[None], weight=np.array([w_mean]))
            Jc = _wjac(one, lay, x, s2)
            M = info + Jc.T @ Jc
            val = float(np.linalg.eigvalsh(M / S)[0])
            if val > best_val:
                best, best_val = (d, R_r_w, M), val
        if best is None:  # pragma: no cover - there are always candidates
            break
        d, R_r_w, info = best
        chosen.append((d.copy(), _rpy_deg(R_r_w.inv())))
        if not identifiability(info / S, rtol=rtol, names=lay.names).unidentifiable:
            break
    return tuple(chosen)


def gravity_snippet(fit: StaticFit) -> str:
    """Config lines that give later fits the gravity direction ``fit`` estimated.

    Parameters
    ----------
    fit : StaticFit
        A static fit, with or without ``estimate_gravity``.

    Returns
    -------
    str
        ``[static]`` ``gravity_w = [x, y, z]`` (the unit direction in w, 9
        significant digits) when the fit estimated gravity, else an empty string; for
        ``phri calibrate``'s snippet (issue 21.3).
    """
    if fit.gravity_deg is None:
        return ""
    g = ", ".join(f"{float(v):.9g}" for v in fit.gravity_w)
    return f"[static]\ngravity_w = [{g}]"


def _rpy_deg(rot: Rotation) -> Array:
    """Roll-pitch-yaw (xyz, deg) of ``rot``; at a gimbal lock scipy sets the third angle
    to zero, still an exact representation, so its warning is not the user's concern."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock", category=UserWarning)
        return np.asarray(rot.as_euler("xyz", degrees=True), dtype=np.float64)


def holds_from_table(table: HoldTable, *, sensor: str) -> HoldSet:
    """A :class:`HoldSet` of one sensor from a table of holds (io.holds).

    Joint-angle tables need the robot's forward kinematics first.

    Parameters
    ----------
    table : HoldTable
        Rows of orientation of r in w and wrench (N, N m) in the sensor frame.
    sensor : str
        The wrench stream name the table's readings belong to.

    Returns
    -------
    HoldSet
        K holds of one sensor; positions zero, spans and standard deviations NaN.

    Raises
    ------
    ConfigError
        A table of joint angles (no orientation) without forward kinematics.
    """
    if table.R_w_r is None:
        msg = (
            f"{table.source}: the table gives joint angles; the orientation needs the "
            "robot's URDF (forward kinematics), which is not configured"
        )
        raise ConfigError(msg)
    K = len(table)
    nan = np.full(K, np.nan)
    return HoldSet(
        R_w_r=np.asarray(table.R_w_r, dtype=np.float64),
        p_w_r=np.zeros((K, 3)),
        wrench=np.asarray(table.wrench, dtype=np.float64)[:, None, :],
        wrench_std=np.full((K, 1, 6), np.nan),
        n_samples=np.asarray(table.n_samples, dtype=np.int64),
        t_start_s=nan,
        t_stop_s=nan.copy(),
        sensors=(sensor,),
        source=table.source,
    )
