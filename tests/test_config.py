from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.config import TrialConfig, load_config, paper_setup
from phri_analysis.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_paper_setup_file_equals_builtin_defaults() -> None:
    cfg = load_config(REPO / "data" / "configs" / "paper_setup.toml")
    default = paper_setup()
    assert cfg.frames == default.frames
    assert cfg.streams == default.streams
    assert cfg.sensors.force_sigma_n == default.sensors.force_sigma_n
    np.testing.assert_allclose(
        cfg.sensors.mocap_rotation_sigma_rad, default.sensors.mocap_rotation_sigma_rad
    )
    np.testing.assert_array_equal(cfg.frames.array("p_r_h_m"), [0.775, 0.0, 0.0])
    assert cfg.frames.q_r_h_xyzw == (0.0, 0.0, 1.0, 0.0)


def test_toml_round_trip(tmp_path: Path) -> None:
    cfg = TrialConfig.from_mapping(
        {
            "frames": {"p_r_h_m": [0.5, 0.1, 0.0]},
            "sensors": {"human_sign": -1},
            "estimation": {"method": "wls"},
        }
    )
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    back = load_config(path)
    assert back.to_dict() == cfg.to_dict()
    assert back.digest() == cfg.digest()
    assert back.section("estimation") == {"method": "wls"}


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"frames": {"p_r_h_m": [1, 2]}}, r"p_r_h_m: expected 3"),
        ({"frames": {"q_r_h_xyzw": [0, 0, 2, 0]}}, "unit norm"),
        ({"sensors": {"robot_sign": 2}}, "robot_sign"),
        ({"streams": {"ft_robot": ""}}, "ft_robot"),
        ({"frames": {"p_r_x": [0, 0, 0]}}, r"unknown key\(s\) in \[frames\]: p_r_x"),
        ({"bogus": {}}, r"unknown section \[bogus\]"),
    ],
)
def test_invalid_config_is_named(data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TrialConfig.from_mapping(data)


def test_missing_and_broken_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[frames\n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)


def test_ft_sensors_parse_default_topics_and_round_trip(tmp_path: Path) -> None:
    cfg = TrialConfig.from_mapping(
        {
            "ft_sensors": {
                "ft_robot": {"p_r_s_m": [0, 0, 0.04]},
                "ft_wrist2": {"topic": "/w2", "sign": -1},
            }
        }
    )
    robot, wrist2 = cfg.wrench_sensors()
    assert (robot.name, robot.topic, robot.p_r_s_m) == ("ft_robot", "/ft/robot", (0.0, 0.0, 0.04))
    assert (wrist2.topic, wrist2.sign, wrist2.q_r_s_xyzw) == ("/w2", -1, (0.0, 0.0, 0.0, 1.0))
    assert cfg.setup_name() == "two-sensor setup (ft_robot + ft_wrist2)"
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    assert load_config(path).wrench_sensors() == cfg.wrench_sensors()


def test_paper_configs_keep_their_digest_and_two_sensors() -> None:
    """Backwards compatible: no [ft_sensors] -> the paper's two, unchanged to_dict."""
    cfg = load_config(REPO / "data" / "configs" / "paper_setup.toml")
    assert "ft_sensors" not in cfg.to_dict()
    assert "pose" not in cfg.to_dict()
    robot, human = cfg.wrench_sensors()
    assert (robot.name, human.name) == ("ft_robot", "ft_human")
    np.testing.assert_allclose(human.p_r_s_m, [0.775, 0.0, 0.0])
    np.testing.assert_allclose(np.abs(human.q_r_s_xyzw), [0.0, 0.0, 1.0, 0.0])
    wrist = load_config(REPO / "data" / "configs" / "wrist_setup.toml")
    assert [s.name for s in wrist.wrench_sensors()] == ["ft_wrist"]


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"ft_sensors": {}}, "at least one"),
        ({"ft_sensors": {"ft_x": {}}}, r"\[ft_sensors.ft_x\] topic: required"),
        ({"ft_sensors": {"ft_robot": {"sign": True}}}, r"sign: expected 1 or -1, got True"),
        ({"ft_sensors": {"ft_robot": {"sign": 0}}}, "sign"),
        ({"ft_sensors": {"ft_robot": {"p_r_s": [0, 0, 0]}}}, r"unknown key\(s\).*p_r_s"),
        ({"ft_sensors": {"ft_robot": {"q_r_s_xyzw": [0, 0, 0, 2]}}}, "unit norm"),
        ({"ft_sensors": {"ft_robot": 3}}, "must be a table"),
        ({"pose": {"source": "gps"}}, r"\[pose\] source: expected one of topic, tf, joints"),
        ({"pose": {"source": "tf", "parent_frame": "base"}}, "child_frame: required"),
        ({"pose": {"source": "joints", "parent_frame": "a", "child_frame": "b"}}, "urdf"),
    ],
)
def test_invalid_setup_is_named(data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TrialConfig.from_mapping(data)
