"""preprocess(): accuracy against analytic truth, modes, frames, alignment."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.preprocess import preprocess, preprocess_human_force
from phri_analysis.recording import POSE_COLUMNS, Stream
from tests.preprocess._synth import _position, _rot, synthetic_trial


def _at(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_new, t, x[:, i]) for i in range(x.shape[1])], axis=1)


def _rms(sig, truth, attr: str, true: np.ndarray) -> float:
    core = slice(400, -400)
    est = getattr(sig, attr)
    ref = _at(sig.t_s, truth.t_s, true)
    return float(np.sqrt(np.mean((est[core] - ref[core]) ** 2)))


@pytest.fixture(scope="module")
def trial():
    return synthetic_trial(np.random.default_rng(7), duration_s=5.0)


def test_rms_against_truth_both_modes(trial) -> None:
    rec, tr = trial
    sm = preprocess(rec, clock_offset_s=0.0)
    ca = preprocess(rec, mode="causal", clock_offset_s=0.0)
    assert sm.log.mode == "smoothed"
    assert ca.log.mode == "causal"
    scale = {"a": tr.a, "omega": tr.omega, "omega_dot": tr.omega_dot, "g": tr.g, "y": tr.y}
    for attr, true in scale.items():
        rms_s = _rms(sm, tr, attr, true)
        rms_c = _rms(ca, tr, attr, true)
        size = float(np.sqrt(np.mean(true**2)))
        assert rms_s < 0.02 * size, attr
        assert rms_s < 0.2 * rms_c, attr  # smoothed clearly better than causal


def test_quaternion_sign_flips_do_not_matter() -> None:
    rec, _ = synthetic_trial(np.random.default_rng(3), duration_s=2.0)
    pose = rec["robot_pose"]
    q = pose.values[:, 3:].copy()
    flip = np.random.default_rng(4).random(len(q)) < 0.4
    q[flip] *= -1.0
    flipped = rec.with_streams(
        robot_pose=pose.with_values(values=np.hstack([pose.values[:, :3], q]))
    )
    a = preprocess(rec, clock_offset_s=0.0)
    b = preprocess(flipped, clock_offset_s=0.0)
    for attr in ("a", "g", "omega", "omega_dot", "y"):
        np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), atol=1e-9)
    dots = np.einsum("ij,ij->i", b.q_w_r_xyzw[1:], b.q_w_r_xyzw[:-1])
    assert np.all(dots > 0)  # sign-continuous output


@pytest.mark.parametrize("offset_s", [0.0043, -0.0071])
def test_clock_offset_recovered_within_1ms(offset_s: float) -> None:
    rec, _ = synthetic_trial(np.random.default_rng(11), duration_s=6.0, clock_offset_s=offset_s)
    sig = preprocess(rec)
    assert sig.log.clock_offset_source == "estimated"
    assert sig.log.clock_offset_s == pytest.approx(offset_s, abs=1e-3)


def test_known_offset_from_config_and_keyword() -> None:
    rec, tr = synthetic_trial(np.random.default_rng(5), duration_s=3.0, clock_offset_s=0.006)
    cfg = TrialConfig.from_mapping({"clock": {"pose_minus_ft_s": 0.006}})
    sig = preprocess(rec, cfg)
    assert (sig.log.clock_offset_s, sig.log.clock_offset_source) == (0.006, "config")
    kw = preprocess(rec, cfg, clock_offset_s=0.0)
    assert kw.log.clock_offset_source == "keyword"
    # with the right offset the kinematics match the truth far better
    assert _rms(sig, tr, "omega_dot", tr.omega_dot) < 0.5 * _rms(kw, tr, "omega_dot", tr.omega_dot)


@pytest.mark.parametrize(
    "signs",
    [{"robot_sign": -1}, {"human_sign": -1}, {"robot_sign": -1, "human_sign": -1}],
    ids=["robot-1", "human-1", "both-1"],
)
def test_wrench_transform_to_r_independent(signs: dict[str, int]) -> None:
    """Non-trivial sensor frames and signs: u_*_r and y against the truth split of y.

    A sensor with sign -1 reports the wrench the object applies to it; the recording
    is generated with that sign on force and torque, preprocessing must undo it on both.
    """
    cfg = TrialConfig.from_mapping(
        {
            "frames": {
                "p_r_sr_m": [0.01, -0.02, 0.05],
                "q_r_sr_xyzw": list(Rotation.from_euler("xyz", [0.1, -0.2, 0.4]).as_quat()),
                "p_h_sh_m": [0.0, 0.03, -0.04],
                "q_h_sh_xyzw": list(Rotation.from_euler("zyx", [1.0, 0.3, -0.5]).as_quat()),
            },
            "sensors": signs,
        }
    )
    rec, tr = synthetic_trial(np.random.default_rng(2), duration_s=3.0, noise=False, config=cfg)
    sig = preprocess(rec, cfg, clock_offset_s=0.0)
    core = slice(300, -300)
    u_h = _at(sig.t_s, tr.t_s, tr.u_human_r)
    y = _at(sig.t_s, tr.t_s, tr.y)
    scale = np.max(np.abs(y))
    for part in (slice(0, 3), slice(3, 6)):  # force and torque, each against its own size
        size = np.max(np.abs(y[:, part]))
        assert np.max(np.abs(sig.u_human_r[core, part] - u_h[core, part])) < 2e-3 * size
        assert np.max(np.abs(sig.u_robot_r[core, part] - (y - u_h)[core, part])) < 2e-3 * size
    assert np.max(np.abs(sig.y[core] - y[core])) < 2e-3 * scale
    f_w = _at(sig.t_s, tr.t_s, tr.f_human_w)
    assert np.max(np.abs(sig.f_human_w[core] - f_w[core])) < 2e-3 * scale
    # the handle sensor force, rotated back with the config's fixed frames, is the h force
    R_r_sh = Rotation.from_quat(cfg.frames.q_r_h_xyzw) * Rotation.from_quat(cfg.frames.q_h_sh_xyzw)
    np.testing.assert_allclose(R_r_sh.apply(sig.f_human_sensor), sig.u_human_r[:, :3], atol=1e-9)


def test_human_force_path_matches_full_path(trial) -> None:
    rec, _ = trial
    full = preprocess(rec, clock_offset_s=0.0)
    cheap = preprocess_human_force(rec, clock_offset_s=0.0)
    np.testing.assert_array_equal(cheap.t_s, full.t_s)
    np.testing.assert_allclose(cheap.f_human_w, full.f_human_w, atol=1e-9)
    np.testing.assert_allclose(cheap.f_human_sensor, full.f_human_sensor, atol=1e-9)


def test_mocap_body_resampled_with_dropouts(trial) -> None:
    rec, _ = trial
    t_m = np.arange(0.0, 5.0, 0.01)
    p = np.stack([np.sin(t_m), np.cos(t_m), 0.1 * t_m], axis=1)
    p[200:240] = np.nan  # a 0.4 s dropout
    vals = np.hstack([p, np.tile([0.0, 0.0, 0.0, 1.0], (len(t_m), 1))])
    t0 = int(rec["ft_robot"].stamp_ns[0])
    mocap = Stream(
        t0 + np.round(t_m * 1e9).astype(np.int64),
        vals,
        "pose",
        POSE_COLUMNS,
        frame="w",
        clock="mocap",
        source="synth:mocap",
    )
    sig = preprocess(rec.with_streams(**{"mocap/human": mocap}), clock_offset_s=0.0, align=False)
    assert sig.p_w_h_mocap is not None
    ok = np.isfinite(sig.p_w_h_mocap[:, 0])
    np.testing.assert_allclose(sig.p_w_h_mocap[ok, 0], np.sin(sig.t_s[ok]), atol=2e-5)
    assert not ok[(sig.t_s > 2.0) & (sig.t_s < 2.39)].any()
    assert any(g.stream == "mocap/human" and not g.bridged for g in sig.log.gaps)
    assert preprocess(rec, clock_offset_s=0.0).p_w_h_mocap is None


def test_metadata_copied_and_time_base(trial) -> None:
    rec, _ = trial
    sig = preprocess(rec, paper_setup(), clock_offset_s=0.0)
    assert sig.metadata["trial"] == "synthetic"
    assert np.allclose(np.diff(sig.t_s), 1e-3)
    assert sig.regressor().shape == (len(sig), 6, 10)


def test_simulator_offset_recovered() -> None:
    from phri_analysis.simulate import simulate_identification

    sim = simulate_identification(
        rng=np.random.default_rng(21), duration_s=8.0, clock_offset_s=0.007, motion="smooth"
    )
    sig = preprocess(sim.recording)
    assert sig.log.clock_offset_s == pytest.approx(0.007, abs=1e-3)


def test_mocap_clock_offset_estimated(trial) -> None:
    """The tracked handle, on a 100 Hz clock 20 ms ahead, is aligned to the handle pose."""
    rec, _ = trial
    cfg = paper_setup()
    t_m = np.arange(0.0, 5.0, 0.01)
    p_r_h = np.asarray(cfg.frames.p_r_h_m)
    p_w_h = _position(t_m) + _rot(t_m).apply(p_r_h) + np.array([0.0, 0.02, 0.05])
    vals = np.hstack([p_w_h, np.tile([0.0, 0.0, 0.0, 1.0], (len(t_m), 1))])
    t0 = int(rec["ft_robot"].stamp_ns[0])
    stamps = t0 + np.round((t_m + 0.02) * 1e9).astype(np.int64)
    mocap = Stream(stamps, vals, "pose", POSE_COLUMNS, frame="w", clock="mocap")
    sig = preprocess(rec.with_streams(**{"mocap/human": mocap}), cfg, clock_offset_s=0.0)
    assert sig.log.mocap_offset_s == pytest.approx(0.02, abs=1e-3)
    assert sig.p_w_h_mocap is not None
    ok = np.isfinite(sig.p_w_h_mocap[:, 0])
    assert ok.mean() > 0.98
    expect = _position(sig.t_s) + _rot(sig.t_s).apply(p_r_h) + np.array([0.0, 0.02, 0.05])
    np.testing.assert_allclose(sig.p_w_h_mocap[ok], expect[ok], atol=2e-3)


def test_slow_pose_stream_and_cj_model() -> None:
    """A 250 Hz pose (spline path), the constant-jerk model, an explicit rate."""
    rec, tr = synthetic_trial(np.random.default_rng(8), duration_s=4.0, pose_rate_hz=250.0)
    cfg = TrialConfig.from_mapping({"preprocess": {"model": "cj", "rate_hz": 500.0}})
    sig = preprocess(rec, cfg, clock_offset_s=0.0)
    assert sig.dt_s == pytest.approx(2e-3)
    assert "spline" in sig.log.filters["pose_interpolation"]
    assert "cj model" in sig.log.filters["all"]
    for attr, true in (("a", tr.a), ("omega", tr.omega), ("omega_dot", tr.omega_dot)):
        size = float(np.sqrt(np.mean(true**2)))
        assert _rms(sig, tr, attr, true) < 0.03 * size, attr


@pytest.mark.parametrize("mode", ["smoothed", "causal"])
def test_same_filter_keeps_regression_unbiased(mode: str) -> None:
    """Noise-free trial: OLS on the filtered y and Φ returns θ in both modes (no lag)."""
    rec, tr = synthetic_trial(np.random.default_rng(12), duration_s=5.0, noise=False)
    sig = preprocess(rec, mode=mode, clock_offset_s=0.0)
    core = slice(800, -800)
    Phi_k = sig.regressor()[core]
    theta, *_ = np.linalg.lstsq(Phi_k.reshape(-1, 10), sig.y[core].reshape(-1), rcond=None)
    scale = np.maximum(np.abs(tr.theta), 0.01)
    assert np.max(np.abs(theta - tr.theta) / scale) < 5e-3
    # a lag between wrench and kinematics would not pass: shift y by 5 ms
    lagged = Phi_k[:-30].reshape(-1, 10)
    theta_lag, *_ = np.linalg.lstsq(lagged, sig.y[core][5:-25].reshape(-1), rcond=None)
    assert np.max(np.abs(theta_lag - tr.theta) / scale) > 5e-3


def test_filter_edges_are_dropped_and_reported(trial) -> None:
    from phri_analysis.config import TrialConfig

    rec, _ = trial
    full = preprocess(rec, clock_offset_s=0.0)
    none = preprocess(
        rec, TrialConfig.from_mapping({"preprocess": {"edge_trim_s": 0.0}}), clock_offset_s=0.0
    )
    n_edge = round(0.15 / full.dt_s)
    assert len(none) - len(full) == 2 * n_edge
    np.testing.assert_array_equal(full.t_s, none.t_s[n_edge:-n_edge])
    np.testing.assert_array_equal(full.y, none.y[n_edge:-n_edge])
    assert any("filter edges" in n for n in full.log.notes)
    assert not any("filter edges" in n for n in none.log.notes)


def test_the_offset_search_of_a_long_recording_takes_its_most_rotating_window() -> None:
    from phri_analysis.preprocess import pipeline
    from phri_analysis.preprocess.resample import TimedStream
    from phri_analysis.preprocess.settings import PreprocessSettings

    t = np.arange(0.0, 400.0, 0.01)
    angle = np.where((t > 250) & (t < 330), 0.5 * np.sin(t), 0.0)  # turns only there
    q = np.column_stack([np.sin(angle / 2), np.zeros((len(t), 2)), np.cos(angle / 2)])
    pose = TimedStream("robot_pose", t, np.column_stack([np.zeros((len(t), 3)), q]))
    ft = TimedStream("ft_robot", t, np.zeros((len(t), 6)))
    loaded = pipeline._Loaded(0, {"ft_robot": ft, "robot_pose": pose}, None, 100.0, ())
    settings = PreprocessSettings()
    cut = pipeline._align_window(loaded, settings)
    span = cut.streams["robot_pose"].t_s
    margin = settings.align_range_s + settings.edge_trim_s + 1.0
    assert span[-1] - span[0] == pytest.approx(pipeline.ALIGN_WINDOW_S + 2 * margin, abs=0.02)
    assert span[0] < 250 + 1  # the rotating stretch is inside
    assert span[-1] > 330 - 1
    assert cut.streams["ft_robot"].t_s[0] == span[0]
    short = pipeline._Loaded(
        0, {"robot_pose": TimedStream("robot_pose", t[:9000], pose.values[:9000])}, None, 100.0, ()
    )
    assert pipeline._align_window(short, settings) is short
