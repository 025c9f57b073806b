"""A trial's page data from a simulated recording: raw vs filtered force, the growing
least-squares estimate against the simulated truth."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.config import paper_setup
from phri_analysis.io import read_recording, write_recording
from phri_analysis.preprocess import preprocess
from phri_analysis.simulate import simulate_identification
from phri_analysis.study.traces import TRACE_POINTS, decode_column, traces_json, trial_traces


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    cfg = paper_setup()
    sim = simulate_identification(rng=np.random.default_rng(2), duration_s=6.0)
    path = write_recording(sim.recording, tmp_path_factory.mktemp("tr") / "r.mcap", fmt="mcap")
    rec = read_recording(path, cfg)
    signals = preprocess(rec, cfg)
    return trial_traces(signals, rec, cfg), signals, sim


def test_traces_shapes_and_the_filtered_force(traced) -> None:
    tr, signals, _ = traced
    assert tr["t_s"].shape == (TRACE_POINTS,)
    for k in ("f_raw_s", "f_filt_s", "f_world", "p_w_r"):
        assert tr[k].shape == (TRACE_POINTS, 3)
        assert tr[k].dtype == np.float32
    ref = np.stack(
        [np.interp(tr["t_s"], signals.t_s, signals.f_human_sensor[:, k]) for k in range(3)], 1
    )
    np.testing.assert_allclose(tr["f_filt_s"], ref, atol=1e-3)
    # raw is the recorded samples (sign applied): close to the filtered force, not equal
    diff = np.abs(tr["f_raw_s"] - tr["f_filt_s"])
    assert 0 < float(np.median(diff)) < 1.0


def test_growing_estimate_reaches_the_truth(traced) -> None:
    tr, _, sim = traced
    m = tr["mass_kg"][np.isfinite(tr["mass_kg"])]
    assert abs(m[-1] - sim.truth.theta[0]) < 0.02 * sim.truth.theta[0]
    com = tr["com_m"][-1]
    np.testing.assert_allclose(com, sim.truth.theta[1:4] / sim.truth.theta[0], atol=0.01)
    cols = traces_json(tr)
    assert set(cols) >= {"t_s", "f_raw_s_x", "mass_kg", "com_m_z"}
    for name, k, arr in (("f_raw_s_y", 1, tr["f_raw_s"]), ("mass_kg", None, tr["mass_kg"])):
        want = np.asarray(arr if k is None else arr[:, k], dtype=np.float64)
        got = decode_column(cols[name])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        span = np.nanmax(want) - np.nanmin(want)
        np.testing.assert_allclose(got[~np.isnan(want)], want[~np.isnan(want)], atol=span / 65534)
