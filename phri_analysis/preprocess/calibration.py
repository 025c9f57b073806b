"""``[calibration]``: corrections applied to a recording before preprocessing.

What ``phri calibrate`` writes (docs/MATH.md "Static calibration"), per F/T
sensor ``<s>`` of the setup:

* ``bias_<s> = [fx, fy, fz, tx, ty, tz]`` — subtracted from the sensor's readings
  (its own frame, as it reports them; N, N m);
* ``payload_mass_kg_<s>``, ``payload_com_m_<s>`` — a payload between the sensor
  and the object (a gripper) whose weight is subtracted at every instant (its
  CoM in the sensor frame, m; gravity only: its inertia is not compensated);

and ``invert_pose = true`` when the pose source gives ``T_r_w`` instead of ``T_w_r``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig
from phri_analysis.errors import ConfigError
from phri_analysis.frames import R_from_q_xyzw, continuous_q_xyzw
from phri_analysis.preprocess.so3 import slerp_q_xyzw
from phri_analysis.recording import Recording

__all__ = ["SensorCalibration", "apply_calibration", "calibration_from_config"]

Array = NDArray[np.float64]

#: Gravity in w (m/s²), as preprocessing's.
_G_W = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class SensorCalibration:
    """One sensor's bias (6,) and payload (mass kg, CoM (3,) in the sensor frame, m)."""

    bias: Array = field(default_factory=lambda: np.zeros(6))
    payload_mass_kg: float = 0.0
    payload_com_m: Array = field(default_factory=lambda: np.zeros(3))


def _numbers(value: Any, n: int, where: str) -> Array:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as err:
        msg = f"{where}: expected {n} numbers, got {value!r}"
        raise ConfigError(msg) from err
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        msg = f"{where}: expected {n} finite numbers, got {value!r}"
        raise ConfigError(msg)
    return arr


def calibration_from_config(config: TrialConfig) -> tuple[dict[str, SensorCalibration], bool]:
    """Per-sensor calibrations and ``invert_pose`` from ``[calibration]``."""
    sec: Mapping[str, Any] = config.section("calibration")
    where = f"{config.source or 'config'}: [calibration]"
    names = [s.name for s in config.wrench_sensors()]
    keys = {"invert_pose"}
    for n in names:
        keys |= {f"bias_{n}", f"payload_mass_kg_{n}", f"payload_com_m_{n}"}
    unknown = sorted(set(sec) - keys)
    if unknown:
        msg = (
            f"{where}: unknown key(s) {', '.join(unknown)}; known for the "
            f"{config.setup_name()}: {', '.join(sorted(keys))}"
        )
        raise ConfigError(msg)
    invert = sec.get("invert_pose", False)
    if not isinstance(invert, bool):
        msg = f"{where} invert_pose: expected true or false, got {invert!r}"
        raise ConfigError(msg)
    out: dict[str, SensorCalibration] = {}
    for n in names:
        if not any(k.endswith(f"_{n}") for k in sec):
            continue
        mass = sec.get(f"payload_mass_kg_{n}", 0.0)
        if isinstance(mass, bool) or not isinstance(mass, int | float) or not np.isfinite(mass):
            msg = f"{where} payload_mass_kg_{n}: expected a number of kg, got {mass!r}"
            raise ConfigError(msg)
        out[n] = SensorCalibration(
            bias=_numbers(sec.get(f"bias_{n}", [0.0] * 6), 6, f"{where} bias_{n}"),
            payload_mass_kg=float(mass),
            payload_com_m=_numbers(
                sec.get(f"payload_com_m_{n}", [0.0] * 3), 3, f"{where} payload_com_m_{n}"
            ),
        )
    return out, bool(invert)


def apply_calibration(
    recording: Recording, config: TrialConfig, *, bias: bool = True, payload: bool = True
) -> Recording:
    """``recording`` with ``[calibration]`` applied (a new Recording; the input is unchanged).

    bias, payload : apply those corrections (``phri calibrate`` applies neither,
    it measures them).  The payload's weight needs the orientation at each
    wrench stamp: the pose is slerped there (``[clock] pose_minus_ft_s`` applied).
    """
    cals, invert = calibration_from_config(config)
    out = recording
    if invert and "robot_pose" in out:
        p = out["robot_pose"]
        R_inv = Rotation.from_quat(np.array(p.values[:, 3:7])).inv()
        pos = -R_inv.apply(np.array(p.values[:, :3]))
        q = continuous_q_xyzw(R_inv.as_quat())
        out = out.with_streams(robot_pose=p.with_values(values=np.hstack([pos, q])))
    sensors = {s.name: s for s in config.wrench_sensors()}
    changed = {}
    for name, cal in cals.items():
        if name not in out or not len(out[name]):
            continue
        st = out[name]
        w = np.array(st.values)
        if bias:
            w -= cal.bias[None, :]
        if payload and cal.payload_mass_kg != 0.0:
            w -= _payload_reading(out, config, st.stamp_ns, sensors[name], cal)
        changed[name] = st.with_values(values=w)
    return out.with_streams(**changed) if changed else out


def _payload_reading(
    recording: Recording,
    config: TrialConfig,
    stamp_ns: NDArray[np.int64],
    sensor: Any,
    cal: SensorCalibration,
) -> Array:
    """What the sensor reads of the payload's weight at each stamp (N, 6)."""
    pose = recording["robot_pose"]
    offset = config.clock.pose_minus_ft_s or 0.0
    t0 = int(pose.stamp_ns[0])
    tp = (pose.stamp_ns - t0) * 1e-9
    tw = (stamp_ns - t0) * 1e-9 + offset
    q = slerp_q_xyzw(tp, pose.values[:, 3:7], np.clip(tw, tp[0], tp[-1]))
    R_r_s = R_from_q_xyzw(sensor.array("q_r_s_xyzw"))
    g_r = Rotation.from_quat(q).inv().apply(_G_W)  # R_w_rᵀ g_w
    g_s = g_r @ R_r_s
    h = cal.payload_mass_kg * cal.payload_com_m
    # the sensor holds the payload up: σ (-m g_s), torque σ (g_s × h) (MATH.md)
    return np.asarray(sensor.sign * np.hstack([-cal.payload_mass_kg * g_s, np.cross(g_s, h)]))
