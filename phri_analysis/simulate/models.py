"""The partners: a human (impedance model (6)) and a compliant, lagging robot."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfilt

from phri_analysis.errors import ConfigError

__all__ = ["RobotModel", "SubjectModel", "default_subjects", "tremor"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class SubjectModel:
    """One human partner.

    Impedance (6) at the handle, world axes:
    ``f_h = f_ff + K (x_d - x_h) + D (ẋ_d - ẋ_h) + tremor``,
    ``τ_h = K_rot log(R_d R_hᵀ) - D_rot ω``.
    stiffness_n_m, damping_n_s_m : (3,) translational K, D (N/m, N s/m);
    rot_stiffness_nm_rad, rot_damping_nms_rad : wrist K, D (isotropic);
    weight_share : share of the object's weight the human carries (feed-forward);
    pull_n : constant pull along the object's long axis (internal force, N);
    move_duration_s, onset_s : the minimum-jerk motion's duration and start;
    distance_m : how far the human moves along -y of the world;
    force_noise_n, noise_bandwidth_hz : tremor (low-pass Gaussian, per axis);
    duration_jitter, onset_jitter_s : trial-to-trial variation (relative sd, s).
    """

    name: str = "S1"
    stiffness_n_m: tuple[float, float, float] = (350.0, 350.0, 140.0)
    damping_n_s_m: tuple[float, float, float] = (35.0, 35.0, 14.0)
    rot_stiffness_nm_rad: float = 2.0
    rot_damping_nms_rad: float = 0.2
    weight_share: float = 0.4
    pull_n: float = 3.0
    move_duration_s: float = 4.5
    onset_s: float = 1.0
    distance_m: float = 0.5
    force_noise_n: float = 0.5
    noise_bandwidth_hz: float = 2.0
    duration_jitter: float = 0.08
    onset_jitter_s: float = 0.15

    def __post_init__(self) -> None:
        for name in ("stiffness_n_m", "damping_n_s_m"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.shape != (3,) or np.any(v < 0) or not np.all(np.isfinite(v)):
                msg = f"SubjectModel.{name}: expected 3 non-negative numbers, got {v}"
                raise ConfigError(msg)
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if not (0.0 <= self.weight_share <= 1.0):
            msg = f"SubjectModel.weight_share: expected 0..1, got {self.weight_share}"
            raise ConfigError(msg)
        if self.move_duration_s <= 0 or self.onset_s < 0 or self.noise_bandwidth_hz <= 0:
            msg = (
                f"SubjectModel: need move_duration_s > 0, onset_s >= 0, noise_bandwidth_hz > 0; "
                f"got {self.move_duration_s}, {self.onset_s}, {self.noise_bandwidth_hz}"
            )
            raise ConfigError(msg)

    @classmethod
    def random(cls, rng: np.random.Generator, name: str) -> SubjectModel:
        """A plausible subject: horizontal arm stiffness 250-450 N/m (vertical about
        0.4 of it: the arm gives way to vertical loads), movement 3.5-5.5 s."""
        k = rng.uniform(250.0, 450.0)
        kz = k * rng.uniform(0.3, 0.5)
        zeta = rng.uniform(0.9, 1.3)
        return cls(
            name=name,
            stiffness_n_m=(k, k * rng.uniform(0.9, 1.1), kz),
            damping_n_s_m=(0.1 * zeta * k, 0.1 * zeta * k, 0.1 * zeta * kz),
            rot_stiffness_nm_rad=float(rng.uniform(1.0, 3.0)),
            rot_damping_nms_rad=float(rng.uniform(0.1, 0.3)),
            weight_share=float(rng.uniform(0.3, 0.5)),
            pull_n=float(rng.uniform(2.0, 5.0)),
            move_duration_s=float(rng.uniform(3.5, 5.5)),
            onset_s=float(rng.uniform(0.6, 1.4)),
            force_noise_n=float(rng.uniform(0.4, 0.8)),
            noise_bandwidth_hz=float(rng.uniform(1.5, 3.0)),
            duration_jitter=float(rng.uniform(0.06, 0.12)),
            onset_jitter_s=float(rng.uniform(0.1, 0.25)),
        )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def default_subjects(n: int, rng: np.random.Generator) -> tuple[SubjectModel, ...]:
    """``n`` random subjects named S1..Sn."""
    if n < 1:
        msg = f"subjects: need at least 1, got {n}"
        raise ConfigError(msg)
    return tuple(SubjectModel.random(rng, f"S{i + 1}") for i in range(n))


@dataclass(frozen=True)
class RobotModel:
    """The robot: a lagging velocity follower with an admittance to the human.

    lag_s : time constant of the first-order lag to the commanded twist (s);
    admittance_m_s_per_n : velocity added per newton of the human's force
    relative to its static hold (the handle sensor is biased at rest), (m/s)/N;
    kf_accel_psd : white-acceleration spectral density of the constant-velocity
    Kalman filter that estimates the human's velocity from mocap (m²/s³);
    kf_meas_sigma_m : the filter's measurement noise (m); None uses the mocap noise
    (floored at 0.1 mm so a noise-free run still has a well-posed filter);
    hold_gain_1_s : in the identification run, the gain with which the robot keeps
    the human's grasp point where it was (its redundant motion ``ẋ_h^R = k (x_h0 - x_h)``),
    which removes the slow second-order drift of rotating about a moving point.
    """

    lag_s: float = 0.04
    admittance_m_s_per_n: float = 0.01
    kf_accel_psd: float = 2e-3
    kf_meas_sigma_m: float | None = None
    hold_gain_1_s: float = 5.0

    def __post_init__(self) -> None:
        if not (self.lag_s > 0 and self.admittance_m_s_per_n >= 0 and self.kf_accel_psd > 0):
            msg = (
                f"RobotModel: need lag_s > 0, admittance >= 0, kf_accel_psd > 0; got "
                f"{self.lag_s}, {self.admittance_m_s_per_n}, {self.kf_accel_psd}"
            )
            raise ConfigError(msg)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def tremor(
    rng: np.random.Generator, n: int, *, rate_hz: float, sigma: float, bandwidth_hz: float
) -> Array:
    """Band-limited Gaussian force noise (N), (n, 3), standard deviation ``sigma`` per axis."""
    white = rng.normal(size=(n, 3))
    if sigma == 0.0 or n == 0:
        return np.zeros((n, 3))
    wn = min(bandwidth_hz / (rate_hz / 2.0), 0.99)
    sos = butter(2, wn, output="sos")
    impulse = np.zeros(int(20 * rate_hz / bandwidth_hz) + 10)
    impulse[0] = 1.0
    gain = float(np.sqrt(np.sum(sosfilt(sos, impulse) ** 2)))
    return np.asarray(sosfilt(sos, white, axis=0) * (sigma / gain))
