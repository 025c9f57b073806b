"""The simulator's setups: one wrist sensor (no human, no mocap) with its truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig, load_config
from phri_analysis.dynamics import regressor
from phri_analysis.errors import ConfigError
from phri_analysis.simulate import SensorNoise, random_body, simulate_identification

REPO = Path(__file__).resolve().parents[2]


def test_wrist_sensor_carries_the_whole_wrench(rng: np.random.Generator) -> None:
    cfg = load_config(REPO / "data" / "configs" / "wrist_setup.toml")
    body = random_body(rng)
    sim = simulate_identification(
        rng=rng, duration_s=2.0, body=body, config=cfg, noise=SensorNoise.none()
    )
    rec, tr = sim.recording, sim.truth
    assert sorted(rec.streams) == ["ft_wrist", "robot_pose", "robot_twist_cmd"]
    assert rec["ft_wrist"].frame == "s_wrist"
    np.testing.assert_array_equal(tr.f_human_w, 0.0)
    y = regressor(tr.a_r, tr.g_r, tr.omega_r, tr.omega_dot_r) @ body.theta
    # the sensor 4 cm along z of r, turned 45° about z: move its reading to r by hand
    R_r_s = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    w = rec["ft_wrist"].values
    f_r = w[:, :3] @ R_r_s.T
    tau_r = w[:, 3:] @ R_r_s.T + np.cross([0.0, 0.0, 0.04], f_r)
    np.testing.assert_allclose(np.hstack([f_r, tau_r]), y, atol=1e-9)


def test_wrist_offsets_and_sign_in_truth(rng: np.random.Generator) -> None:
    cfg = TrialConfig.from_mapping(
        {"ft_sensors": {"ft_robot": {"sign": -1, "p_r_s_m": [0.0, 0.1, 0.0]}}}
    )
    off = np.array([1.0, -2.0, 0.5, 0.1, 0.02, -0.03])
    sim = simulate_identification(
        rng=rng,
        duration_s=1.0,
        config=cfg,
        noise=SensorNoise.none(),
        sensor_offsets={"ft_robot": off},
    )
    tr = sim.truth
    # the reading is -(wrench on the object) + offset; the bias in r is sign * offset moved
    f_b = -off[:3]
    np.testing.assert_allclose(tr.offsets[:3], f_b, atol=1e-12)
    np.testing.assert_allclose(
        tr.offsets[3:], -off[3:] + np.cross([0.0, 0.1, 0.0], f_b), atol=1e-12
    )
    w = sim.recording["ft_robot"].values
    np.testing.assert_allclose(-(w[:, :3] - off[:3]), tr.y_r[:, :3], atol=1e-9)


def test_unsupported_sensor_sets_are_named(rng: np.random.Generator) -> None:
    cfg = TrialConfig.from_mapping(
        {"ft_sensors": {"ft_a": {"topic": "/a"}, "ft_b": {"topic": "/b"}}}
    )
    with pytest.raises(ConfigError, match="declares ft_a, ft_b"):
        simulate_identification(rng=rng, duration_s=1.0, config=cfg)


def test_wrist_config_file_equals_the_builtin() -> None:
    from phri_analysis.simulate.setups import wrist_config

    assert load_config(REPO / "data" / "configs" / "wrist_setup.toml").to_dict() == (
        wrist_config().to_dict()
    )


@pytest.mark.parametrize("name", ["paper", "wrist"])
def test_simulate_setup_writes_a_readable_folder(tmp_path: Path, name: str) -> None:
    from phri_analysis.simulate import read_truth
    from phri_analysis.simulate.setups import simulate_setup
    from phri_analysis.sources import read_trial

    w = simulate_setup(name, tmp_path / name, rng=np.random.default_rng(1), duration_s=1.0)
    assert sorted(p.name for p in w.folder.iterdir()) == ["setup.toml", "trial.mcap", "truth.json"]
    cfg = load_config(w.folder / "setup.toml")
    rec = read_trial(w.path, cfg)
    assert {s.name for s in cfg.wrench_sensors()} <= set(rec.streams)
    np.testing.assert_array_equal(read_truth(w.folder / "truth.json").theta, w.truth.theta)
