"""read_trial: the setup's roles are required, the error names what is missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.config import TrialConfig
from phri_analysis.errors import MissingStreamError
from phri_analysis.io import write_recording
from phri_analysis.recording import Recording
from phri_analysis.sources import read_trial, required_roles
from tests.io.test_writers import make_recording

SUBSETS = {
    "wrench-only": (("ft_robot", "ft_human"), ["robot_pose"]),
    "pose-only": (("robot_pose",), ["ft_robot", "ft_human"]),
    "mocap-only": (("mocap/human",), ["ft_robot", "ft_human", "robot_pose"]),
}


def test_the_paper_setup_needs_two_sensors_and_the_pose() -> None:
    assert tuple(required_roles(TrialConfig())) == ("ft_robot", "ft_human", "robot_pose")


@pytest.mark.parametrize("subset", SUBSETS, ids=str)
def test_a_missing_role_names_itself_the_setup_and_the_method(
    tmp_path: Path, rng: np.random.Generator, subset: str
) -> None:
    names, missing = SUBSETS[subset]
    full = make_recording(rng, 50)
    rec = Recording({k: full.streams[k] for k in names}, full.metadata)
    path = write_recording(rec, tmp_path / "t.mcap", fmt="mcap")
    with pytest.raises(MissingStreamError) as e:
        read_trial(path, TrialConfig(), method="tls")
    text = str(e.value)
    assert f"(stream {', '.join(missing)})" in text
    setup = TrialConfig().setup_name()
    assert f"needed by estimate (method tls) on the {setup}" in text
    assert "closest topics present: " in text
    # the config's [estimation] method is the default method named
    cfg = TrialConfig.from_mapping({"estimation": {"method": "consistent"}})
    with pytest.raises(MissingStreamError, match=r"batch estimate \(method consistent\)"):
        read_trial(path, cfg, command="batch estimate")


def test_all_roles_present_reads(tmp_path: Path, rng: np.random.Generator) -> None:
    path = write_recording(make_recording(rng, 50), tmp_path / "t.mcap", fmt="mcap")
    rec = read_trial(path, TrialConfig())
    assert set(required_roles(TrialConfig())) <= set(rec.streams)


def test_a_one_sensor_setup_names_its_sensor(tmp_path: Path, rng: np.random.Generator) -> None:
    full = make_recording(rng, 50)
    rec = Recording({"robot_pose": full.streams["robot_pose"]}, full.metadata)
    path = write_recording(rec, tmp_path / "t.mcap", fmt="mcap")
    cfg = TrialConfig.from_mapping({"ft_sensors": {"ft_wrist": {"topic": "/wrist/ft"}}})
    with pytest.raises(MissingStreamError) as e:
        read_trial(path, cfg)
    text = str(e.value)
    assert "F/T sensor ft_wrist (topic /wrist/ft, sign +1) not found (stream ft_wrist)" in text
    assert "one-sensor setup (ft_wrist)" in text
