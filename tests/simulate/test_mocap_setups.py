"""The simulator's mocap-file setups: a bare QTM TSV or a C3D beside the recording, with truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import load_config
from phri_analysis.estimation import estimate
from phri_analysis.io import read_recording
from phri_analysis.preprocess import preprocess
from phri_analysis.simulate import read_truth, simulate_identification
from phri_analysis.simulate.setups import MOCAP_FILES, simulate_setup
from phri_analysis.sources import read_trial


@pytest.mark.parametrize("name", sorted(MOCAP_FILES))
def test_mocap_file_setup_is_the_trial_mocap(tmp_path: Path, name: str) -> None:
    w = simulate_setup(name, tmp_path / name, rng=np.random.default_rng(11), duration_s=20.0)
    mocap = tmp_path / name / MOCAP_FILES[name]
    assert mocap.is_file()
    truth = read_truth(tmp_path / name / "truth.json")
    assert truth.extra["mocap_file"] == MOCAP_FILES[name]
    # the same draw again: the mocap stream the simulator had before writing the file
    sim = simulate_identification(rng=np.random.default_rng(11), duration_s=20.0)
    ref = sim.recording["mocap/human"]
    t0 = int(truth.extra["mocap_t0_ns"])
    assert t0 == int(ref.stamp_ns[0])
    cfg = load_config(tmp_path / name / "setup.toml")
    assert "mocap/human" not in read_recording(w.path, require=()).streams  # not in the bag
    rec = read_trial(w.path, cfg)
    got = rec["mocap/human"]
    np.testing.assert_array_equal(got.stamp_ns, ref.stamp_ns - t0)
    np.testing.assert_allclose(got.values[:, :3], ref.values[:, :3], atol=1e-6, rtol=0)
    ang = Rotation.from_quat(got.values[:, 3:]) * Rotation.from_quat(ref.values[:, 3:]).inv()
    assert float(np.max(ang.magnitude())) < 1e-6
    signals = preprocess(rec, cfg)
    assert signals.p_w_h_mocap is not None
    assert np.isfinite(signals.p_w_h_mocap).mean() > 0.9
    est = estimate(signals, config=cfg)
    body = truth.body
    assert abs(est.mass_kg - body.mass_kg) / body.mass_kg < 2e-3
    assert float(np.max(np.abs(est.com_m - body.com_m))) < 1e-3
