"""A small synthetic trial with analytic motion, for the preprocessing tests.

Orientation ``R_w_r = Rz(α) Ry(β) Rx(γ)`` with sinusoidal angles (Euler angles
only to *generate* the motion); body angular velocity from the closed form,
angular acceleration by a high-order central difference of that closed form
(error ~1e-10); translation sinusoidal with analytic second derivative.  The
total wrench is ``Φ θ`` (dynamics.regressor), split between the partners and
expressed in each sensor frame by inverting (16) independently of
frames.transform_wrench.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.dynamics import InertialParameters, regressor
from phri_analysis.recording import POSE_COLUMNS, WRENCH_COLUMNS, Recording, Stream

G_W = np.array([0.0, 0.0, -9.81])

# (amplitude rad, frequency Hz, phase) for alpha (z), beta (y), gamma (x)
ANGLES = ((0.35, 0.6, 0.3), (0.25, 1.1, 1.0), (0.3, 0.8, -0.5))
# (amplitude m, frequency Hz, phase) for x, y, z
TRANS = ((0.08, 0.5, 0.0), (0.06, 0.9, 0.7), (0.05, 1.3, 2.0))


@dataclass
class Truth:
    t_s: np.ndarray
    a: np.ndarray
    g: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    y: np.ndarray
    u_human_r: np.ndarray
    f_human_w: np.ndarray
    theta: np.ndarray


def _angles(t: np.ndarray, d: int = 0) -> np.ndarray:
    out = []
    for amp, f, ph in ANGLES:
        w = 2 * np.pi * f
        out.append(amp * w**d * np.sin(w * t + ph + d * np.pi / 2))
    return np.stack(out, axis=-1)


def _rot(t: np.ndarray) -> Rotation:
    ang = _angles(t)
    return Rotation.from_euler("ZYX", ang)


def _omega_body(t: np.ndarray) -> np.ndarray:
    ang, dang = _angles(t), _angles(t, 1)
    beta, gamma = ang[:, 1], ang[:, 2]
    Rx_T = Rotation.from_euler("X", -gamma[:, None])
    Ry_T = Rotation.from_euler("Y", -beta[:, None])
    ez = np.zeros((len(t), 3))
    ez[:, 2] = dang[:, 0]
    ey = np.zeros((len(t), 3))
    ey[:, 1] = dang[:, 1]
    ex = np.zeros((len(t), 3))
    ex[:, 0] = dang[:, 2]
    return Rx_T.apply(Ry_T.apply(ez)) + Rx_T.apply(ey) + ex


def _position(t: np.ndarray, d: int = 0) -> np.ndarray:
    out = []
    for amp, f, ph in TRANS:
        w = 2 * np.pi * f
        out.append(amp * w**d * np.sin(w * t + ph + d * np.pi / 2))
    return np.stack(out, axis=-1) + (np.array([0.5, 0.0, 0.8]) if d == 0 else 0.0)


def plate() -> InertialParameters:
    return InertialParameters.from_com_inertia(
        3.16, [0.324, 0.0, 0.004], np.diag([0.03, 0.12, 0.14])
    )


def truth_at(t: np.ndarray, theta: np.ndarray) -> Truth:
    h = 1e-4
    omega = _omega_body(t)
    omega_dot = (
        -_omega_body(t + 2 * h)
        + 8 * _omega_body(t + h)
        - 8 * _omega_body(t - h)
        + _omega_body(t - 2 * h)
    ) / (12 * h)
    rot = _rot(t)
    R = rot.as_matrix()
    a = np.einsum("nji,nj->ni", R, _position(t, 2))
    g = np.einsum("nji,j->ni", R, G_W)
    y = regressor(a, g, omega, omega_dot) @ theta
    # the human carries a share of the load plus a slow push, the robot the rest
    u_h = 0.45 * y + np.stack(
        [np.sin(2 * np.pi * 0.2 * t), 0.5 * np.cos(2 * np.pi * 0.3 * t)] + [0 * t] * 4, axis=-1
    )
    f_h_w = np.einsum("nij,nj->ni", R, u_h[:, :3])  # R_w_r f_h_in_r
    return Truth(t, a, g, omega, omega_dot, y, u_h, f_h_w, theta)


def _to_sensor(u_r: np.ndarray, R_r_s: np.ndarray, p_r_s: np.ndarray) -> np.ndarray:
    """Invert (16): the wrench in s about s's origin that gives ``u_r`` in r."""
    f_r, tau_r = u_r[:, :3], u_r[:, 3:]
    f_s = f_r @ R_r_s  # R_r_sᵀ f_r
    tau_s = (tau_r - np.cross(p_r_s, f_r)) @ R_r_s
    return np.hstack([f_s, tau_s])


def synthetic_trial(
    rng: np.random.Generator,
    *,
    duration_s: float = 6.0,
    rate_hz: float = 1000.0,
    pose_rate_hz: float | None = None,
    clock_offset_s: float = 0.0,
    noise: bool = True,
    config: TrialConfig | None = None,
    flip_signs: bool = False,
) -> tuple[Recording, Truth]:
    """Recording (ft_robot, ft_human, robot_pose) and the truth on the F/T stamps."""
    cfg = config or paper_setup()
    theta = plate().theta
    n = round(duration_s * rate_hz) + 1
    t = np.arange(n) / rate_hz
    tr = truth_at(t, theta)
    fr = cfg.frames
    R_r_sr = Rotation.from_quat(fr.q_r_sr_xyzw).as_matrix()
    R_r_h = Rotation.from_quat(fr.q_r_h_xyzw).as_matrix()
    R_h_sh = Rotation.from_quat(fr.q_h_sh_xyzw).as_matrix()
    R_r_sh = R_r_h @ R_h_sh
    p_r_sh = np.asarray(fr.p_r_h_m) + R_r_h @ np.asarray(fr.p_h_sh_m)
    u_r = tr.y - tr.u_human_r
    w_robot = cfg.sensors.robot_sign * _to_sensor(u_r, R_r_sr, np.asarray(fr.p_r_sr_m))
    w_human = cfg.sensors.human_sign * _to_sensor(tr.u_human_r, R_r_sh, p_r_sh)
    s = cfg.sensors
    if noise:
        sig = np.array([s.force_sigma_n] * 3 + [s.torque_sigma_nm] * 3)
        w_robot = w_robot + rng.standard_normal(w_robot.shape) * sig
        w_human = w_human + rng.standard_normal(w_human.shape) * sig
    # pose: true time t_p, stamped t_p + offset (docs/MATH.md, "Clocks")
    pr = pose_rate_hz or rate_hz
    t_p = np.arange(round(duration_s * pr) + 1) / pr
    p = _position(t_p)
    rot = _rot(t_p)
    if noise:
        p = p + rng.standard_normal(p.shape) * s.pose_position_sigma_m
        rot = rot * Rotation.from_rotvec(
            rng.standard_normal((len(t_p), 3)) * s.pose_rotation_sigma_rad
        )
    q = rot.as_quat()
    if flip_signs:
        flip = rng.random(len(q)) < 0.3
        q[flip] *= -1
    t0_ns = 1_700_000_000_000_000_000
    ft_ns = t0_ns + np.round(t * 1e9).astype(np.int64)
    pose_ns = t0_ns + np.round((t_p + clock_offset_s) * 1e9).astype(np.int64)
    rec = Recording(
        {
            "ft_robot": Stream(
                ft_ns, w_robot, "wrench", WRENCH_COLUMNS, frame="s_r", source="synth:/ft/robot"
            ),
            "ft_human": Stream(
                ft_ns, w_human, "wrench", WRENCH_COLUMNS, frame="s_h", source="synth:/ft/human"
            ),
            "robot_pose": Stream(
                pose_ns,
                np.hstack([p, q]),
                "pose",
                POSE_COLUMNS,
                frame="w",
                source="synth:/robot/ee_pose",
            ),
        },
        {"trial": "synthetic", "source_path": "synth"},
    )
    return rec, tr
