"""The identification run: physics against the regressor, pose against truth, sensors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig
from phri_analysis.dynamics import check_consistency, regressor
from phri_analysis.errors import ConfigError
from phri_analysis.frames import transform_wrench
from phri_analysis.simulate import (
    SensorNoise,
    paper_plate,
    random_body,
    simulate_identification,
)


def test_paper_plate_is_the_papers_and_consistent() -> None:
    body = paper_plate()
    np.testing.assert_allclose(
        body.theta, [3.16, 3.16 * 0.324, 0, 3.16 * 0.004, 0.0235, 0, 0.005, 0.458, 0, 0.48]
    )
    assert check_consistency(body.theta)


@pytest.mark.parametrize("motion", ["square", "smooth"])
def test_noise_free_wrenches_satisfy_regressor(rng: np.random.Generator, motion: str) -> None:
    body = random_body(rng)
    sim = simulate_identification(
        rng=rng, duration_s=3.0, body=body, noise=SensorNoise.none(), motion=motion
    )
    tr = sim.truth
    Phi = regressor(tr.a_r, tr.g_r, tr.omega_r, tr.omega_dot_r)
    np.testing.assert_allclose(Phi @ body.theta, tr.y_r, rtol=0, atol=1e-9)
    # the sensors (noise-free, identity frames, sign +1) sum to the same y (16)
    rec = sim.recording
    u_r = rec["ft_robot"].values
    u_h = rec["ft_human"].values
    R_r_h = Rotation.from_quat([0, 0, 1, 0]).as_matrix()
    f_h, t_h = transform_wrench(u_h[:, :3], u_h[:, 3:], R_r_h, np.array([0.775, 0, 0]))
    y = u_r + np.concatenate([f_h, t_h], axis=1)
    np.testing.assert_allclose(y, Phi @ body.theta, atol=1e-9)
    assert np.abs(tr.omega_r).max() > 0.05  # it really moved


def test_pose_stream_consistent_with_truth_kinematics(rng: np.random.Generator) -> None:
    sim = simulate_identification(
        rng=rng, duration_s=4.0, noise=SensorNoise.none(), motion="smooth"
    )
    tr = sim.truth
    pose = sim.recording["robot_pose"]
    np.testing.assert_array_equal(pose.stamp_ns - sim.recording["ft_robot"].stamp_ns, 0)
    p = pose.values[:, :3]
    rot = Rotation.from_quat(pose.values[:, 3:])
    R = rot.as_matrix()
    h = 1e-3
    # second differences of the position against the truth acceleration (world)
    a_fd = (p[2:] - 2 * p[1:-1] + p[:-2]) / h**2
    a_w = np.einsum("nij,nj->ni", R, tr.a_r)[1:-1]
    assert np.abs(a_fd - a_w).max() < 1e-3 * max(1.0, np.abs(a_w).max())
    # relative rotations against the truth angular velocity (trapezoid)
    w_fd = (rot[1:] * rot[:-1].inv()).as_rotvec() / h
    w_w = np.einsum("nij,nj->ni", R, tr.omega_r)
    assert np.abs(w_fd - 0.5 * (w_w[1:] + w_w[:-1])).max() < 1e-4
    wd_fd = (w_w[2:] - w_w[:-2]) / (2 * h)
    wd_w = np.einsum("nij,nj->ni", R, tr.omega_dot_r)[1:-1]
    assert np.abs(wd_fd - wd_w).max() < 2e-3
    # the human's grasp point stays where it was: the robot rotates about it
    x_h = p + rot.apply([0.775, 0.0, 0.0])
    assert np.abs(x_h - x_h[0]).max() < 2e-4
    np.testing.assert_allclose(tr.g_r, np.einsum("nji,j->ni", R, [0, 0, -9.81]), atol=1e-12)


def test_sensor_noise_offsets_signs_and_clock() -> None:
    cfg = TrialConfig.from_mapping({"sensors": {"robot_sign": -1}})
    sim = simulate_identification(
        rng=np.random.default_rng(5),
        duration_s=2.0,
        config=cfg,
        sensor_offsets=True,
        clock_offset_s=0.004,
    )
    rec, tr = sim.recording, sim.truth
    ft = rec["ft_robot"]
    assert ft.rate_hz() == pytest.approx(1000.0)
    assert ft.stamp_ns[0] > 1.6e18
    assert ft.stamp_ns.dtype == np.int64
    np.testing.assert_array_equal(rec["robot_pose"].stamp_ns - ft.stamp_ns, 4_000_000)
    # a sign -1 sensor reports the negative of the robot's wrench on the object
    resid = ft.values - (-tr.u_robot_r) - tr.sensor_offsets_robot
    assert np.std(resid[:, 0]) == pytest.approx(0.15, rel=0.15)
    assert np.std(resid[:, 5]) == pytest.approx(0.008, rel=0.15)
    assert np.abs(resid.mean(axis=0)).max() < 0.02
    assert np.abs(tr.sensor_offsets_robot).max() > 0.0
    # the combined bias in r is what the offsets add to the summed wrench (16)
    u_h = rec["ft_human"].values
    R_r_h = Rotation.from_quat([0, 0, 1, 0]).as_matrix()
    f_h, t_h = transform_wrench(u_h[:, :3], u_h[:, 3:], R_r_h, np.array([0.775, 0, 0]))
    y = -ft.values + np.concatenate([f_h, t_h], axis=1)
    np.testing.assert_allclose((y - tr.y_r).mean(axis=0), tr.offsets, atol=0.03)
    mocap = rec["mocap/human"]
    assert mocap.clock == "mocap"
    assert 0.9 * 200 < len(mocap) <= 201
    assert mocap.rate_hz() == pytest.approx(100.0)
    assert "robot_twist_cmd" in rec


def test_mocap_dropouts_remove_samples() -> None:
    noise = SensorNoise(mocap_dropout_rate=0.05, mocap_dropout_max_samples=5)
    sim = simulate_identification(rng=np.random.default_rng(3), duration_s=5.0, noise=noise)
    m = sim.recording["mocap/human"]
    gaps = np.diff(m.stamp_ns)
    assert len(m) < 501
    assert gaps.max() >= 2 * 10_000_000


def test_identification_errors() -> None:
    with pytest.raises(ConfigError, match="duration_s"):
        simulate_identification(rng=np.random.default_rng(0), duration_s=0.0)
    with pytest.raises(ConfigError, match="motion"):
        simulate_identification(rng=np.random.default_rng(0), duration_s=1.0, motion="zigzag")
    cfg = TrialConfig.from_mapping({"sensors": {"mocap_rate_hz": 300.0}})
    with pytest.raises(ConfigError, match="mocap_rate_hz"):
        simulate_identification(rng=np.random.default_rng(0), duration_s=1.0, config=cfg)
    with pytest.raises(ConfigError, match="sensor_offsets"):
        simulate_identification(
            rng=np.random.default_rng(0), duration_s=1.0, sensor_offsets={"ft_robot": [1, 2]}
        )


def test_determinism_for_a_seed() -> None:
    a = simulate_identification(rng=np.random.default_rng(11), duration_s=1.0, seed=11)
    b = simulate_identification(rng=np.random.default_rng(11), duration_s=1.0, seed=11)
    assert a.recording.equals(b.recording)
    c = simulate_identification(rng=np.random.default_rng(12), duration_s=1.0)
    assert not a.recording.equals(c.recording)
