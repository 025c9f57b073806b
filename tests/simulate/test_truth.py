"""truth.json round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.errors import OutputExistsError, RecordingError
from phri_analysis.simulate import SensorNoise, read_truth, simulate_identification, write_truth
from phri_analysis.simulate.truth import TRUTH_SERIES


def test_truth_round_trip(tmp_path: Path) -> None:
    sim = simulate_identification(
        rng=np.random.default_rng(2),
        duration_s=1.0,
        sensor_offsets=True,
        seed=2,
        clock_offset_s=-0.002,
    )
    tr = sim.truth
    path = write_truth(tmp_path / "truth.json", tr)
    back = read_truth(path)
    np.testing.assert_array_equal(back.theta, tr.theta)
    assert back.body == tr.body
    assert back.seed == 2
    assert back.noise == tr.noise
    assert back.clock_offset_s == -0.002
    assert back.stamp0_ns == tr.stamp0_ns
    np.testing.assert_array_equal(back.offsets, tr.offsets)
    for name in TRUTH_SERIES:
        np.testing.assert_array_equal(getattr(back, name), getattr(tr, name))
    assert back.frames["p_r_h_m"] == [0.775, 0.0, 0.0]
    with pytest.raises(OutputExistsError, match="exists"):
        write_truth(path, tr)
    small = write_truth(tmp_path / "small.json", tr, kinematics=False)
    lite = read_truth(small)
    assert not lite.has_kinematics
    assert lite.a_r.shape == (0, 3)
    np.testing.assert_array_equal(lite.theta, tr.theta)


def test_read_truth_errors(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="not found"):
        read_truth(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(RecordingError, match="cannot read"):
        read_truth(bad)
    other = tmp_path / "other.json"
    other.write_text('{"a": 1}')
    with pytest.raises(RecordingError, match="theta"):
        read_truth(other)
    broken = tmp_path / "broken.json"
    broken.write_text('{"theta": [1,0,0,0,1,0,0,1,0,1], "series": {"a_r": {"x": 1}}}')
    with pytest.raises(RecordingError, match="a_r"):
        read_truth(broken)


def test_sensor_noise_validation() -> None:
    from phri_analysis.errors import ConfigError

    with pytest.raises(ConfigError, match="force_sigma_n"):
        SensorNoise(force_sigma_n=-1.0)
