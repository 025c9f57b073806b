"""[calibration]: biases and a payload's weight taken out before preprocessing."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.config import TrialConfig
from phri_analysis.dynamics import InertialParameters, regressor
from phri_analysis.errors import ConfigError
from phri_analysis.estimation import estimate
from phri_analysis.frames import R_from_q_xyzw
from phri_analysis.preprocess import preprocess, preprocess_human_force
from phri_analysis.preprocess.calibration import apply_calibration, calibration_from_config
from phri_analysis.simulate import simulate_identification
from phri_analysis.simulate.sensors import wrench_to_sensor
from phri_analysis.simulate.setups import wrist_config


def _with_calibration(cfg: TrialConfig, table: dict) -> TrialConfig:
    return TrialConfig.from_mapping({**cfg.to_dict(), "calibration": table}, source="test")


def test_bias_and_payload_are_removed_from_a_later_recording() -> None:
    cfg = wrist_config()
    sim = simulate_identification(rng=np.random.default_rng(0), duration_s=8.0, config=cfg)
    sensor = cfg.wrench_sensors()[0]
    R_r_s, p_r_s = R_from_q_xyzw(sensor.array("q_r_s_xyzw")), sensor.array("p_r_s_m")
    # a 0.4 kg gripper between sensor and object, CoM 3 cm out along the sensor's z
    gripper_c_s = np.array([0.0, 0.01, 0.03])
    gripper = InertialParameters(0.4, p_r_s + R_r_s @ gripper_c_s, np.zeros((3, 3)))
    w = sim.recording[sensor.name]
    pose = sim.recording["robot_pose"]
    assert np.array_equal(w.stamp_ns, pose.stamp_ns)  # same clock, no offset
    # its weight as the sensor reads it, computed independently: (18) at rest, then (16)⁻¹
    g_r = np.einsum("nji,j->ni", R_from_q_xyzw(pose.values[:, 3:7]), [0.0, 0.0, -9.81])
    y_r = (
        regressor(np.zeros_like(g_r), g_r, np.zeros_like(g_r), np.zeros_like(g_r)) @ gripper.theta
    )
    bias = np.array([1.5, -0.7, 2.2, 0.05, -0.02, 0.08])
    reading = w.values + wrench_to_sensor(y_r, R_r_s, p_r_s) + bias
    rec = sim.recording.with_streams(**{sensor.name: w.with_values(values=reading)})
    cal = _with_calibration(
        cfg,
        {
            f"bias_{sensor.name}": bias.tolist(),
            f"payload_mass_kg_{sensor.name}": 0.4,
            f"payload_com_m_{sensor.name}": gripper_c_s.tolist(),
        },
    )
    np.testing.assert_allclose(
        apply_calibration(rec, cal)[sensor.name].values, w.values, atol=1e-9
    )
    est = estimate(preprocess(rec, cal), config=cal)
    assert est.mass_kg == pytest.approx(sim.truth.mass_kg, rel=2e-3)
    raw = estimate(preprocess(rec, cfg), config=cfg, offsets=True)
    # uncalibrated, the gripper's weight (which follows no acceleration) spoils the fit
    assert abs(raw.mass_kg - sim.truth.mass_kg) > 0.1


def test_the_study_path_gets_the_bias_too() -> None:
    cfg = TrialConfig()
    sim = simulate_identification(rng=np.random.default_rng(1), duration_s=3.0, config=cfg)
    bias = np.array([0.3, 0.2, -0.1, 0.0, 0.01, 0.0])
    h = sim.recording["ft_human"]
    rec = sim.recording.with_streams(ft_human=h.with_values(values=h.values + bias))
    cal = _with_calibration(cfg, {"bias_ft_human": bias.tolist()})
    a = preprocess_human_force(rec, cal)
    b = preprocess_human_force(sim.recording, cfg)
    np.testing.assert_allclose(a.f_human_sensor, b.f_human_sensor, atol=1e-9)


def test_invert_pose_and_the_input_is_not_modified() -> None:
    cfg = _with_calibration(wrist_config(), {"invert_pose": True})
    sim = simulate_identification(
        rng=np.random.default_rng(2), duration_s=1.0, config=wrist_config()
    )
    before = sim.recording["robot_pose"].values.copy()
    twice = apply_calibration(apply_calibration(sim.recording, cfg), cfg)
    np.testing.assert_allclose(
        np.abs(twice["robot_pose"].values), np.abs(before), atol=1e-12
    )  # q and -q are one rotation
    np.testing.assert_array_equal(sim.recording["robot_pose"].values, before)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"bias_ft_nothing": [0] * 6}, "unknown key"),
        ({"bias_ft_wrist": [0] * 5}, "6 finite numbers"),
        ({"payload_mass_kg_ft_wrist": "1 kg"}, "number of kg"),
        ({"invert_pose": 1}, "true or false"),
    ],
)
def test_bad_calibration_tables(table: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        calibration_from_config(_with_calibration(wrist_config(), table))
