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
