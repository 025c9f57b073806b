"""Tests that kill the surviving mutants of estimation/static.py
(issue 24, tools/mutation_2026-12-24.md).

The hold sets here are made by an independent forward model (the module docstring's
equations written out with numpy and scipy), not by the simulator, so they are exact
and cheap: each fit takes milliseconds.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig
from phri_analysis.errors import ConfigError, EstimationError, RecordingError
from phri_analysis.estimation import static as S
from phri_analysis.estimation.static import (
    BIAS_NAMES,
    HoldSet,
    HoldSettings,
    SensorMount,
    StaticFit,
    detect_holds,
    fit_static,
    hold_means,
    holds_from_table,
    static_settings,
    wrench_in_sensor_frame,
)
from phri_analysis.io.holds import HoldTable
from phri_analysis.recording import POSE_COLUMNS, WRENCH_COLUMNS, Stream
from phri_analysis.simulate.setups import wrist_config

CFG = wrist_config()
M, C_S = 1.3, np.array([0.01, -0.02, 0.07])
BIAS = np.array([0.8, -1.1, 2.5, 0.03, -0.05, 0.02])
R_S = Rotation.from_euler("xyz", [10.0, -20.0, 30.0], degrees=True).as_matrix()
P_S = np.array([0.0, 0.01, 0.04])


def _orientations(k: int, seed: int = 0) -> np.ndarray:
    base = Rotation.from_euler(
        "xyz", [[0, 0, 0], [180, 0, 0], [0, 90, 0], [0, -90, 0], [90, 0, 0], [-90, 0, 0]], True
    ).as_matrix()
    extra = Rotation.random(max(k - 6, 0), random_state=seed).as_matrix().reshape(-1, 3, 3)
    return np.concatenate([base, extra])[:k]


def _readings(
    R_w_r: np.ndarray,
    *,
    sign: int = 1,
    R_r_s: np.ndarray = R_S,
    g_w: np.ndarray = np.array([0.0, 0.0, -9.81]),
    bias: np.ndarray = BIAS,
    m: float = M,
    c_s: np.ndarray = C_S,
) -> np.ndarray:
    """(K, 6) what the sensor reports: sign · (wrench on the payload) + bias."""
    g_s = np.array([R_r_s.T @ R.T @ g_w for R in R_w_r])
    f = sign * (-m * g_s) + bias[:3]
    tau = sign * np.cross(g_s, m * c_s) + bias[3:]
    return np.hstack([f, tau])


def _holds(w: np.ndarray, R_w_r: np.ndarray, n: Any = 100, source: str = "") -> HoldSet:
    K = len(w)
    return HoldSet(
        R_w_r=R_w_r,
        p_w_r=np.zeros((K, 3)),
        wrench=w[:, None, :],
        wrench_std=np.full((K, 1, 6), np.nan),
        n_samples=np.broadcast_to(np.asarray(n, dtype=np.int64), (K,)).copy(),
        t_start_s=np.full(K, np.nan),
        t_stop_s=np.full(K, np.nan),
        sensors=("ft_wrist",),
        source=source,
    )


def _mount(sign: int = 1, R: np.ndarray = R_S) -> SensorMount:
    return SensorMount("ft_wrist", sign, R, P_S)


def _noisy(seed: int, k: int = 9, sf: float = 0.05, st: float = 0.002, **kw: Any) -> HoldSet:
    R = _orientations(k, seed)
    rng = np.random.default_rng(seed)
    w = _readings(R, **kw) + rng.normal(size=(k, 6)) * ([sf] * 3 + [st] * 3) / 10.0
    return _holds(w, R)


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"wrench_frame": "base"}, 'expected "sensor" or "w"'),
        ({"estimate_rotation": 1}, "estimate_rotation: expected true or false"),
        ({"estimate_gravity": "yes"}, "estimate_gravity: expected true or false"),
        ({"max_speed_m_s": True}, "max_speed_m_s: expected a number"),
        ({"trim_s": "0.2"}, "trim_s: expected a number"),
        ({"window_s": float("nan")}, "window_s: expected a number"),
        ({"min_duration_s": -0.1}, "min_duration_s: must be positive"),
        ({"max_speed_m_s": 0.0}, "max_speed_m_s: must be positive"),
        ({"max_rate_rad_s": 0}, "max_rate_rad_s: must be positive"),
        ({"window_s": 0.0}, "window_s: must be positive"),
        ({"outlier_p": 0.0}, "outlier_p: must be in (0, 1), got"),
        ({"outlier_p": 1.0}, "outlier_p: must be in (0, 1), got"),
        ({"min_still_fraction": 1.01}, "min_still_fraction: must be in [0, 1], got 1.01"),
    ],
)
def test_every_bad_static_setting_is_refused_with_its_message(kw: Any, words: str) -> None:
    with pytest.raises(ConfigError) as err:
        HoldSettings(**kw)
    assert words in str(err.value)


def test_the_boundary_settings_are_allowed() -> None:
    s = HoldSettings(min_duration_s=0.0, trim_s=0, min_still_fraction=0.0, min_holds=4.0)
    assert s.min_holds == 4
    assert isinstance(s.min_holds, int)
    assert HoldSettings(min_still_fraction=1.0).min_still_fraction == 1.0
    assert HoldSettings(outlier_p=0.5).outlier_p == 0.5
    # a zero gravity direction is refused by config.direction, a tilted one normalised
    np.testing.assert_allclose(HoldSettings(gravity_w=(0, 0, -2.0)).gravity_w, (0, 0, -1.0))


def test_static_settings_take_the_overrides_and_the_frames_gravity() -> None:
    assert static_settings(None) == HoldSettings()
    s = static_settings(None, trim_s=0.3, window_s=None)
    assert s.trim_s == 0.3
    assert s.window_s == HoldSettings().window_s
    data = CFG.to_dict()
    data["frames"] = {**data.get("frames", {}), "gravity_w": [1.0, 0.0, 0.0]}
    cfg = TrialConfig.from_mapping(data)
    assert static_settings(cfg).gravity_w == (1.0, 0.0, 0.0)
    data["static"] = {"gravity_w": [0.0, 1.0, 0.0], "min_holds": 5}
    data["frames"] = {}
    s2 = static_settings(TrialConfig.from_mapping(data))
    assert s2.gravity_w == (0.0, 1.0, 0.0)
    assert s2.min_holds == 5
    data["static"] = {"no_such_key": 1}
    with pytest.raises(ConfigError, match="no_such_key"):
        static_settings(TrialConfig.from_mapping(data))


# --------------------------------------------------------------------------- hold sets


def test_a_hold_set_checks_shapes_and_finiteness_naming_its_source() -> None:
    R = _orientations(4)
    w = _readings(R)
    good = _holds(w, R, source="set.csv")
    assert len(good) == 4
    with pytest.raises(RecordingError, match=r"set\.csv: n_samples has shape \(3,\)"):
        HoldSet(**{**{f.name: getattr(good, f.name) for f in fields(HoldSet)},
                   "n_samples": np.ones(3, dtype=np.int64)})  # fmt: skip
    with pytest.raises(RecordingError, match=r"^holds: wrench has shape"):
        _holds(w[:, :5], R)
    bad = w.copy()
    bad[2, 4] = np.nan
    with pytest.raises(RecordingError, match=r"set\.csv: hold wrenches or orientations"):
        _holds(bad, R, source="set.csv")
    Rb = R.copy()
    Rb[1, 0, 0] = np.inf
    with pytest.raises(RecordingError, match=r"^holds: hold wrenches or orientations"):
        _holds(w, Rb)


def test_subset_and_with_poses_keep_every_other_field() -> None:
    R = _orientations(5)
    h = _holds(_readings(R), R, n=[10, 20, 30, 40, 50])
    h = HoldSet(**{**{f.name: getattr(h, f.name) for f in fields(HoldSet)},
                   "t_start_s": np.arange(5.0), "t_stop_s": np.arange(5.0) + 0.5,
                   "p_w_r": np.arange(15.0).reshape(5, 3),
                   "wrench_std": np.arange(30.0).reshape(5, 1, 6)})  # fmt: skip
    sub = h.subset([4, 1])
    for f in ("R_w_r", "p_w_r", "wrench", "wrench_std", "n_samples", "t_start_s", "t_stop_s"):
        np.testing.assert_array_equal(getattr(sub, f), getattr(h, f)[[4, 1]])
    assert sub.sensors == h.sensors
    assert sub.source == h.source
    R2 = np.transpose(R, (0, 2, 1))
    wp = h.with_poses(R2.tolist())
    assert wp.R_w_r.dtype == np.float64
    np.testing.assert_array_equal(wp.R_w_r, R2)
    np.testing.assert_array_equal(wp.wrench, h.wrench)


def test_a_wrench_saved_in_w_is_rotated_back_into_the_sensor_frame() -> None:
    R = _orientations(8, 3)
    w_s = _readings(R)
    R_w_s = R @ R_S
    w_w = np.hstack(
        [np.einsum("kij,kj->ki", R_w_s, w_s[:, :3]), np.einsum("kij,kj->ki", R_w_s, w_s[:, 3:])]
    )
    back = wrench_in_sensor_frame(_holds(w_w, R), [_mount()])
    np.testing.assert_allclose(back.wrench[:, 0], w_s, atol=1e-12)
    with pytest.raises(EstimationError, match="2 sensor mounts for 1 sensors"):
        wrench_in_sensor_frame(_holds(w_w, R), [_mount(), _mount()])
    # and the fit does it when [static] wrench_frame = "w"
    fit = fit_static(_holds(w_w, R), [_mount()], settings=HoldSettings(wrench_frame="w"))
    assert fit.mass_kg == pytest.approx(M, rel=1e-9)
    np.testing.assert_allclose(fit.bias, BIAS, atol=1e-9)


def test_holds_from_a_table_and_a_joint_angle_table_refused() -> None:
    R = _orientations(6)
    w = _readings(R)
    t = HoldTable(w, R, None, np.arange(6) + 5, tuple("abcdef"), "matrix", "tab.csv")
    h = holds_from_table(t, sensor="ft_wrist")
    np.testing.assert_array_equal(h.wrench[:, 0], w)
    np.testing.assert_array_equal(h.n_samples, np.arange(6) + 5)
    assert h.sensors == ("ft_wrist",)
    assert h.source == "tab.csv"
    assert np.all(np.isnan(h.t_start_s))
    assert np.all(np.isnan(h.t_stop_s))
    assert np.all(np.isnan(h.wrench_std))
    assert np.all(h.p_w_r == 0)
    q = HoldTable(w, None, np.zeros((6, 6)), np.ones(6), tuple("abcdef"), "joints", "q.csv")
    with pytest.raises(ConfigError, match=r"q\.csv: the table gives joint angles"):
        holds_from_table(q, sensor="ft_wrist")


def _pose_stream(t_s: np.ndarray, q: np.ndarray) -> Stream:
    vals = np.hstack([np.zeros((len(t_s), 3)), q])
    return Stream((t_s * 1e9).astype(np.int64) + 10**18, vals, "pose", POSE_COLUMNS)


def test_hold_means_average_over_each_segment_on_the_pose_clock() -> None:
    t = np.arange(0, 3.0, 0.01)
    rot = Rotation.from_euler("z", np.where(t < 1.5, 0.0, 90.0)[:, None], degrees=True)
    pose = _pose_stream(t, rot.as_quat())
    tw = np.arange(0, 3.0, 0.001)
    vals = np.outer(tw, np.ones(6)) + np.arange(6)
    ft = Stream((tw * 1e9).astype(np.int64) + 10**18, vals, "wrench", WRENCH_COLUMNS)
    h = hold_means(pose, {"ft": ft}, [(0.2, 1.0), (1.8, 2.6), (5.0, 6.0)], pose_minus_ft_s=0.1)
    assert len(h) == 2  # the last segment has no sample
    # the wrench sample at t belongs to the pose instant t + 0.1: segment [0.2, 1.0]
    # averages the readings of t in [0.1, 0.9]
    sel = (tw + 0.1 >= 0.2 - 1e-12) & (tw + 0.1 <= 1.0 + 1e-12)
    np.testing.assert_allclose(h.wrench[0, 0], vals[sel].mean(axis=0), atol=2e-3)
    np.testing.assert_allclose(h.wrench_std[0, 0], vals[sel].std(axis=0, ddof=1), rtol=1e-2)
    assert abs(int(h.n_samples[0]) - int(sel.sum())) <= 1
    np.testing.assert_allclose(h.R_w_r[1], Rotation.from_euler("z", 90, True).as_matrix())
    np.testing.assert_array_equal(h.t_start_s, [0.2, 1.8])
    np.testing.assert_array_equal(h.t_stop_s, [1.0, 2.6])
    # one wrench sample in a segment: no standard deviation
    one = hold_means(pose, {"ft": ft}, [(1.0, 1.0)])
    assert one.n_samples.tolist() == [1]
    assert np.all(np.isnan(one.wrench_std))


def test_detect_holds_needs_three_samples_and_the_trimmed_duration() -> None:
    st = HoldSettings(min_duration_s=0.5, trim_s=0.2)
    t = np.arange(0, 2.0, 0.01)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    assert detect_holds(t[:2], np.zeros((2, 3)), q[:2], st) == []
    (seg,) = detect_holds(t, np.zeros((len(t), 3)), q, st)
    assert seg == pytest.approx((0.2, t[-1] - 0.2))
    # a hold lasting exactly min_duration_s after the trim is kept (binary-exact stamps)
    st2 = replace_settings(st, trim_s=0.25)
    t2 = np.arange(9) * 0.125
    (seg2,) = detect_holds(t2, np.zeros((9, 3)), q[:9], st2)
    assert seg2 == (0.25, 0.75)
    assert detect_holds(t2, np.zeros((9, 3)), q[:9], replace_settings(st2, trim_s=0.26)) == []


def replace_settings(st: HoldSettings, **kw: Any) -> HoldSettings:
    return HoldSettings(**{**{f.name: getattr(st, f.name) for f in fields(HoldSettings)}, **kw})


# --------------------------------------------------------------------------- the fit


@pytest.mark.parametrize("sign", [1, -1])
def test_an_exact_set_is_recovered_with_the_derived_figures(sign: int) -> None:
    R = _orientations(8, 1)
    fit = fit_static(_holds(_readings(R, sign=sign), R), [_mount(sign)])
    assert fit.mass_kg == pytest.approx(M, rel=1e-9)
    np.testing.assert_allclose(fit.com_s_m, C_S, atol=1e-9)
    np.testing.assert_allclose(fit.com_r_m, P_S + R_S @ C_S, atol=1e-9)
    np.testing.assert_allclose(fit.bias, BIAS, atol=1e-9)
    np.testing.assert_allclose(fit.R_r_s, R_S, atol=1e-12)
    np.testing.assert_allclose(fit.gravity_w, [0, 0, -1.0], atol=1e-12)
    assert fit.rotation_deg is None
    assert fit.rotation_std_deg is None
    assert fit.gravity_deg is None
    assert fit.gravity_std_deg is None
    assert fit.names == ("m", "h_x", "h_y", "h_z", *BIAS_NAMES)
    assert fit.n_holds == 8
    assert fit.sensors == ("ft_wrist",)
    assert fit.identifies_all
    assert fit.add_orientations == ()
    assert fit.warnings == ()
    np.testing.assert_allclose(fit.x[:4], [M, *(M * C_S)], rtol=1e-9)


def _z_of(seeds: range, **kw: Any) -> np.ndarray:
    z = []
    for seed in seeds:
        R = _orientations(9, seed)
        rng = np.random.default_rng(seed)
        sf, st = 0.5, 0.01  # per sample; 100 samples a hold
        w = _readings(R) + rng.normal(size=(9, 6)) * np.array([sf] * 3 + [st] * 3) / 10.0
        fit = fit_static(_holds(w, R), [_mount()], **kw)
        truth = np.concatenate([[M], M * C_S, BIAS])
        z.append((fit.x[:10] - truth) / np.sqrt(np.diag(fit.cov)[:10]))
    return np.array(z)


def test_the_standard_errors_of_an_independent_model_are_calibrated() -> None:
    # 150 sets × 10 parameters; rms z within 0.8-1.25 (a √2 error in the noise scale
    # gives 0.71 or 1.41; the rms of 1 500 z's scatters by about 0.02)
    z = _z_of(range(150))
    rms = float(np.sqrt(np.mean(z**2)))
    assert 0.8 < rms < 1.25
    # the force and torque noise scales are estimated apart (per-group rms within band)
    for cols in ([0, 4, 5, 6], [1, 2, 3, 7, 8, 9]):
        assert 0.8 < float(np.sqrt(np.mean(z[:, cols] ** 2))) < 1.25


def test_noise_sigma_is_rss_over_half_the_dof_per_group() -> None:
    R = _orientations(9, 4)
    rng = np.random.default_rng(4)
    w = _readings(R) + rng.normal(size=(9, 6)) * np.array([0.05] * 3 + [0.001] * 3)
    n = np.arange(9) + 50
    fit = fit_static(_holds(w, R, n=n), [_mount()])
    e = fit.residual * np.sqrt(n)[:, None]
    dof = 6 * 9 - 10
    want = [np.sqrt(np.sum(e[:, :3] ** 2) / (dof / 2)), np.sqrt(np.sum(e[:, 3:] ** 2) / (dof / 2))]
    np.testing.assert_allclose(fit.noise_sigma, want, rtol=1e-9)
    # the covariance is the inverse information of the rows weighted by √n / σ_group
    sig = np.repeat(np.asarray(want), 3)
    J = np.zeros((9, 6, 10))
    g_s = np.array([R_S.T @ Rk.T @ [0, 0, -9.81] for Rk in R])
    J[:, :3, 0] = -g_s
    J[:, :3, 4:7] = np.eye(3)
    for k in range(9):
        J[k, 3:, 1:4] = (
            -np.array(
                [
                    [0, -g_s[k, 2], g_s[k, 1]],
                    [g_s[k, 2], 0, -g_s[k, 0]],
                    [-g_s[k, 1], g_s[k, 0], 0],
                ]
            )
            * -1
        )
    J[:, 3:, 7:10] = np.eye(3)
    Jw = (J * (np.sqrt(n)[:, None] / sig[None, :])[:, :, None]).reshape(-1, 10)
    np.testing.assert_allclose(fit.cov, np.linalg.inv(Jw.T @ Jw), rtol=1e-5, atol=1e-14)
    # the reported standard deviations are the covariance's
    sd = np.sqrt(np.diag(fit.cov))
    assert fit.mass_std_kg == pytest.approx(sd[0], rel=1e-12)
    np.testing.assert_allclose(fit.bias_std, sd[4:10], rtol=1e-12)
    sigma = np.array([CFG.sensors.force_sigma_n] * 3 + [CFG.sensors.torque_sigma_nm] * 3)
    fit_c = fit_static(_holds(w, R, n=n), [_mount()], config=CFG)
    assert fit_c.residual_ratio == pytest.approx(
        float(np.sqrt(np.mean((fit_c.residual / sigma) ** 2))), rel=1e-12
    )
    # without a config, the default sensor noise
    d = TrialConfig().sensors
    sig0 = np.array([d.force_sigma_n] * 3 + [d.torque_sigma_nm] * 3)
    assert fit.residual_ratio == pytest.approx(
        float(np.sqrt(np.mean((fit.residual / sig0) ** 2))), rel=1e-12
    )


def test_a_zero_configured_noise_falls_back_to_one() -> None:
    data = CFG.to_dict()
    data["sensors"] = {**data.get("sensors", {}), "force_sigma_n": 0.0, "torque_sigma_nm": 0.0}
    cfg = TrialConfig.from_mapping(data)
    np.testing.assert_array_equal(S._sigma_channels(cfg), np.ones(6))
    data["sensors"] = {"force_sigma_n": 0.2, "torque_sigma_nm": 0.01}
    np.testing.assert_array_equal(
        S._sigma_channels(TrialConfig.from_mapping(data)), [0.2] * 3 + [0.01] * 3
    )


def test_the_rotation_and_gravity_std_come_from_their_covariance_blocks() -> None:
    h = _noisy(
        11,
        k=12,
        R_r_s=R_S @ Rotation.from_rotvec([0.02, -0.01, 0.03]).as_matrix(),
        g_w=Rotation.from_rotvec([0.01, 0.02, 0.0]).apply([0, 0, -9.81]),
    )
    fit = fit_static(h, [_mount()], estimate_rotation=True, estimate_gravity=True)
    assert fit.names[10:] == ("rot_x", "rot_y", "rot_z", "grav_1", "grav_2")
    c = fit.cov
    assert fit.rotation_std_deg == pytest.approx(np.degrees(np.sqrt(np.trace(c[10:13, 10:13]))))
    assert fit.gravity_std_deg == pytest.approx(np.degrees(np.sqrt(np.trace(c[13:15, 13:15]))))
    assert fit.rotation_deg == pytest.approx(
        np.degrees(Rotation.from_matrix(R_S.T @ fit.R_r_s).magnitude())
    )
    assert fit.gravity_deg == pytest.approx(
        np.degrees(np.arccos(np.clip(-fit.gravity_w[2], -1, 1)))
    )
    # x's rotation / gravity parts are measured from the configured values
    np.testing.assert_allclose(
        fit.x[10:13], Rotation.from_matrix(R_S.T @ fit.R_r_s).as_rotvec(), atol=1e-9
    )
    assert np.linalg.norm(fit.x[13:15]) == pytest.approx(np.radians(fit.gravity_deg), rel=1e-6)
    # gravity only: its block is the first after the base
    fg = fit_static(h, [_mount(R=fit.R_r_s)], estimate_gravity=True)
    assert fg.names[10:] == ("grav_1", "grav_2")
    assert fg.gravity_std_deg == pytest.approx(np.degrees(np.sqrt(np.trace(fg.cov[10:12, 10:12]))))


def test_a_40_degree_mounting_and_a_flipped_gravity_are_fitted() -> None:
    Q = Rotation.from_rotvec(np.radians(40) * np.array([0.6, -0.48, 0.64])).as_matrix()
    for sign in (1, -1):
        R = _orientations(9, 2)
        h = _holds(_readings(R, sign=sign, R_r_s=R_S @ Q), R)
        # the closed-form (Procrustes) start alone is the true mounting on exact holds
        pr = S._problem(h, [_mount(sign)])
        g_r = np.einsum("kij,j->ki", pr.G, [0.0, 0.0, -9.81])
        np.testing.assert_allclose(S._kabsch(pr, g_r), R_S @ Q, atol=1e-9)
        fit = fit_static(h, [_mount(sign)], estimate_rotation=True)
        np.testing.assert_allclose(fit.R_r_s, R_S @ Q, atol=1e-8)
        assert fit.rotation_deg == pytest.approx(40.0, abs=1e-6)
        assert fit.mass_kg == pytest.approx(M, rel=1e-8)
        g = np.array([0.0, 9.81, 0.0])
        h2 = _holds(_readings(R, sign=sign, R_r_s=R_S @ Q, g_w=g), R)
        # the closed-form gravity at the true mounting is the true direction
        u = S._gravity_closed_form(S._problem(h2, [_mount(sign)]), R_S @ Q)
        np.testing.assert_allclose(u, [0.0, 1.0, 0.0], atol=1e-9)
        f2 = fit_static(h2, [_mount(sign)], estimate_rotation=True, estimate_gravity=True)
        assert f2.mass_kg == pytest.approx(M, rel=1e-8)
        np.testing.assert_allclose(f2.gravity_w, [0, 1, 0], atol=1e-8)
        np.testing.assert_allclose(f2.R_r_s, R_S @ Q, atol=1e-8)


def test_rotation_needs_one_sensor_and_the_fit_enough_holds() -> None:
    R = _orientations(3)
    w = _readings(R)
    two = HoldSet(
        R_w_r=R,
        p_w_r=np.zeros((3, 3)),
        wrench=np.stack([w, w], axis=1),
        wrench_std=np.full((3, 2, 6), np.nan),
        n_samples=np.ones(3, dtype=np.int64),
        t_start_s=np.zeros(3),
        t_stop_s=np.zeros(3),
        sensors=("a", "b"),
    )
    mounts = [SensorMount("a", 1, np.eye(3), np.zeros(3)), SensorMount("b", 1, R_S, P_S)]
    with pytest.raises(EstimationError, match="estimated for one sensor only, got a, b"):
        fit_static(two, mounts, estimate_rotation=True)
    with pytest.raises(EstimationError, match="1 sensor mounts for 2 sensors"):
        fit_static(two, mounts[:1])
    fit = fit_static(two, mounts)
    assert any("only their combined offset in r" in x for x in fit.warnings)
    # 10 parameters need 2 holds, 15 need 3 (6 equations each)
    h2 = _holds(w[:2], R[:2], source="two.csv")
    with pytest.raises(
        EstimationError, match=r"two\.csv: a static fit of 15 parameters needs at least 3"
    ):
        fit_static(h2, [_mount()], estimate_rotation=True, estimate_gravity=True)
    with pytest.raises(
        EstimationError, match=r"^holds: a static fit of 13 parameters needs at least 3"
    ):
        fit_static(_holds(w[:2], R[:2]), [_mount()], estimate_rotation=True)
    f2 = fit_static(h2, [_mount()])  # 12 equations, 10 parameters
    assert np.all(np.isfinite(f2.cov))


def test_no_dof_gives_nan_covariance() -> None:
    # 12 equations for 12 parameters (gravity free): an exact fit, no scatter to scale by
    R = _orientations(2)
    fit = fit_static(_holds(_readings(R), R), [_mount()], estimate_gravity=True)
    assert np.all(np.isnan(fit.cov))


def test_the_export_is_every_field_under_its_name() -> None:
    R = _orientations(4)
    fit = fit_static(_holds(_readings(R), R), [_mount()], config=CFG)
    d = fit.to_dict()
    assert d["mode"] == "static"
    assert d["sensors"] == ["ft_wrist"]
    assert d["holds"] == 4
    assert d["mass_kg"] == pytest.approx(fit.mass_kg)
    assert d["mass_std_kg"] == pytest.approx(fit.mass_std_kg)
    pairs = {
        "com_m": fit.com_r_m,
        "com_std_m": fit.com_r_std_m,
        "com_sensor_m": fit.com_s_m,
        "bias": fit.bias,
        "bias_std": fit.bias_std,
        "R_r_s": fit.R_r_s,
        "gravity_w": fit.gravity_w,
        "x": fit.x,
        "cov": fit.cov,
        "hold_residual": fit.residual,
        "hold_ratio": fit.hold_ratio,
        "noise_sigma": fit.noise_sigma,
    }
    for k, v in pairs.items():
        np.testing.assert_allclose(np.array(d[k], dtype=float), v, rtol=1e-15, err_msg=k)
    assert d["residual_ratio"] == pytest.approx(fit.residual_ratio)
    assert d["bias_names"] == list(BIAS_NAMES)
    assert d["parameter_names"] == list(fit.names)
    assert d["rotation_deg"] is None
    assert d["rotation_std_deg"] is None
    assert d["gravity_deg"] is None
    assert d["gravity_std_deg"] is None
    assert d["outlier_holds"] == []
    assert d["unidentifiable"] == []
    assert d["warnings"] == []
    assert d["add_orientations"] == []
    # non-finite numbers become null; a fit that cannot identify exports what to add
    Rz = Rotation.from_euler("z", [[0], [60], [120], [200]], degrees=True).as_matrix()
    flat = fit_static(_holds(_readings(Rz), Rz), [_mount()])
    e = flat.to_dict()
    assert "m" in e["unidentifiable"]
    assert e["mass_std_kg"] is None
    assert None in e["bias_std"]
    first = e["add_orientations"][0]
    assert set(first) == {"gravity_r", "rpy_w_r_deg"}
    np.testing.assert_allclose(first["gravity_r"], flat.add_orientations[0][0])
    np.testing.assert_allclose(first["rpy_w_r_deg"], flat.add_orientations[0][1])
    rg = fit_static(_noisy(3, k=10), [_mount()], estimate_rotation=True, estimate_gravity=True)
    f = rg.to_dict()
    assert f["rotation_deg"] == rg.rotation_deg
    assert f["rotation_std_deg"] == rg.rotation_std_deg
    assert f["gravity_deg"] == rg.gravity_deg
    assert f["gravity_std_deg"] == rg.gravity_std_deg
    assert isinstance(StaticFit, type)


def test_an_outlier_hold_is_named_at_the_bonferroni_level() -> None:
    R = _orientations(12, 8)
    rng = np.random.default_rng(8)
    w = _readings(R) + rng.normal(size=(12, 6)) * np.array([0.05] * 3 + [0.001] * 3)
    w[5, :3] += [1.5, -1.0, 1.2]
    fit = fit_static(_holds(w, R, n=1), [_mount()])
    assert fit.outliers == (5,)
    assert fit.warnings == (
        "outlier hold(s) 5 (their residual is far beyond the others'; check them or drop them)",
    )
    # the deleted-residual F statistic of each hold, computed from scratch by refitting
    # without it, against the Bonferroni critical value
    from scipy import stats

    K, dof = 12, 6 * 12 - 10
    crit = stats.f.ppf(1 - 0.01 / K, 6, dof - 6)
    s2 = fit.noise_sigma**2
    e = fit.residual / np.sqrt(np.repeat(s2, 3))
    rss = float(np.sum(e**2))
    F = []
    for k in range(K):
        keep = np.arange(K) != k
        fk = fit_static(_holds(w[keep], R[keep], n=1), [_mount()])
        # the leave-one-out fit's residual of the other holds, in the full fit's scale
        e_del = fk.residual / np.sqrt(np.repeat(s2, 3))
        F.append(((rss - float(np.sum(e_del**2))) / 6) / (float(np.sum(e_del**2)) / (dof - 6)))
    F = np.array(F)
    assert F[5] > crit
    assert np.all(F[np.arange(K) != 5] < crit)
    # a milder outlier, between the uncorrected and the Bonferroni level: not flagged at a
    # family-wise 0.01, flagged at 0.12 (= 0.01 per hold)
    w2 = w.copy()
    w2[5, :3] -= 0.95 * np.array([1.5, -1.0, 1.2])
    assert fit_static(_holds(w2, R, n=1), [_mount()]).outliers == ()
    mild = fit_static(_holds(w2, R, n=1), [_mount()], settings=HoldSettings(outlier_p=0.12))
    assert mild.outliers == (5,)
    # K < 3 or too few dof: no test
    assert (
        S._outliers(np.zeros((12, 10)), np.zeros((2, 6)), np.ones(2), np.ones(2), 40, 0.01) == ()
    )
    assert S._outliers(np.zeros((30, 10)), np.zeros((5, 6)), np.ones(5), np.ones(2), 6, 0.01) == ()


def test_the_rodrigues_map_and_the_tangent_basis() -> None:
    for rv in ([0.0, 0.0, 0.0], [1e-9, -2e-9, 3e-9], [0.3, -0.2, 0.1], [2.0, 1.0, -2.5]):
        np.testing.assert_allclose(
            S._exp(np.array(rv)), Rotation.from_rotvec(rv).as_matrix(), atol=1e-15
        )
    for u in (
        [0, 0, -1.0],
        [1.0, 0, 0],
        [0.95, 0.31224989991991997, 0],
        [-0.9, 0.4358898943540673, 0],
    ):
        u = np.array(u)
        B = S._tangent_basis(u)
        np.testing.assert_allclose(B.T @ B, np.eye(2), atol=1e-14)
        np.testing.assert_allclose(u @ B, 0.0, atol=1e-14)
        # a right-handed frame (e1, e2, u)
        assert np.linalg.det(np.column_stack([B, u])) == pytest.approx(1.0)
    c = S._candidates()
    assert c.shape == (26, 3)
    np.testing.assert_allclose(np.linalg.norm(c, axis=1), 1.0)
    assert len({tuple(np.round(v, 6)) for v in c}) == 26


def test_two_outlier_holds_are_listed_in_the_warning() -> None:
    # _result__mutmut_170: the warning joins the outlier indices with ", "
    R = _orientations(14, 9)
    rng = np.random.default_rng(9)
    w = _readings(R) + rng.normal(size=(14, 6)) * np.array([0.05] * 3 + [0.001] * 3)
    w[8, :3] += [1.5, -1.0, 1.2]
    w[12, :3] += [-1.2, 1.4, 1.0]
    fit = fit_static(_holds(w, R, n=1), [_mount()])
    assert fit.outliers == (8, 12)
    assert fit.warnings[0].startswith("outlier hold(s) 8, 12 (their residual")


def _still_recording(t_s: np.ndarray, moving: np.ndarray) -> Any:
    from phri_analysis.recording import Recording

    ang = np.cumsum(np.where(moving, 0.5 * np.gradient(t_s), 0.0))  # 0.5 rad/s in the moves
    q = Rotation.from_rotvec(np.outer(ang, [0.0, 0.0, 1.0])).as_quat()
    return Recording({"robot_pose": _pose_stream(t_s, q)})


def test_a_static_recording_covers_its_fraction_of_the_time_from_the_first_stamp() -> None:
    # is_static_recording__mutmut_4 / _15: no pose or 2 samples -> False; the duration is
    # measured from the first stamp (one sample later changes the fraction at its boundary)
    from phri_analysis.recording import Recording

    st = HoldSettings(min_holds=2, trim_s=0.2, min_duration_s=0.5)
    assert not S.is_static_recording(Recording({}), CFG, st)
    t = np.arange(0, 6.0, 0.05)
    moving = (t > 2.0) & (t < 3.5)
    rec = _still_recording(t, moving)
    assert not S.is_static_recording(
        Recording({"robot_pose": _pose_stream(t[:2], np.tile([0, 0, 0, 1.0], (2, 1)))}), CFG, st
    )
    segs = detect_holds(t - t[0], np.zeros((len(t), 3)), rec["robot_pose"].values[:, 3:], st)
    assert len(segs) == 2
    covered = sum(b - a + 2 * st.trim_s for a, b in segs)
    dur = t[-1] - t[0]
    at = covered / (dur - 0.025)  # between covered / dur and covered / (dur - one sample)
    assert covered / dur < at < covered / (dur - 0.05)
    assert not S.is_static_recording(rec, CFG, replace_settings(st, min_still_fraction=at))
    assert S.is_static_recording(rec, CFG, replace_settings(st, min_still_fraction=covered / dur))
    assert not S.is_static_recording(rec, CFG, replace_settings(st, min_holds=3))


def test_the_sphere_search_finds_mounting_and_gravity_far_from_both_configured() -> None:
    # _starts__mutmut_17: with both free, the Procrustes mounting at each direction of a
    # sphere grid; the configured mounting and gravity alone are no start for this set
    Q = Rotation.from_rotvec(np.radians(150) * np.array([0.48, 0.6, -0.64])).as_matrix()
    g = np.array([0.6, -0.48, 0.64]) * 9.81
    for seed in (1, 2, 3):
        R = _orientations(10, seed)
        h = _holds(_readings(R, R_r_s=R_S @ Q, g_w=g), R)
        fit = fit_static(h, [_mount()], estimate_rotation=True, estimate_gravity=True)
        assert fit.mass_kg == pytest.approx(M, rel=1e-7)
        np.testing.assert_allclose(fit.gravity_w, g / 9.81, atol=1e-7)
        np.testing.assert_allclose(fit.R_r_s, R_S @ Q, atol=1e-7)


def test_two_sensors_are_summed_in_r() -> None:
    # _problem__mutmut_54: several sensors' wrenches, signed and rotated into r, summed
    R = _orientations(8, 2)
    Ra = Rotation.from_euler("xyz", [5, 10, -20], degrees=True).as_matrix()
    Rb = Rotation.from_euler("z", 120, degrees=True).as_matrix()
    pa, pb = np.array([0.0, 0.0, 0.05]), np.array([0.1, 0.0, 0.0])
    # the load's wrench in r (about r's origin), shared 60 / 40 by the two sensors
    g_r = np.array([Rk.T @ [0, 0, -9.81] for Rk in R])
    c_r = np.array([0.02, -0.01, 0.08])
    f_r = -M * g_r
    tau_r = np.cross(c_r, f_r)
    wr = []
    for share, Rm, p, sign in ((0.6, Ra, pa, 1), (0.4, Rb, pb, -1)):
        f = share * f_r
        tau = share * tau_r - np.cross(p, f)  # about the sensor's origin
        wr.append(sign * np.hstack([f @ Rm, tau @ Rm]))  # in the sensor frame, as reported
    h = HoldSet(
        R_w_r=R,
        p_w_r=np.zeros((8, 3)),
        wrench=np.stack(wr, axis=1),
        wrench_std=np.full((8, 2, 6), np.nan),
        n_samples=np.full(8, 10, dtype=np.int64),
        t_start_s=np.zeros(8),
        t_stop_s=np.zeros(8),
        sensors=("a", "b"),
    )
    mounts = [SensorMount("a", 1, Ra, pa), SensorMount("b", -1, Rb, pb)]
    fit = fit_static(h, mounts)
    assert fit.mass_kg == pytest.approx(M, rel=1e-9)
    np.testing.assert_allclose(fit.com_r_m, c_r, atol=1e-9)
    np.testing.assert_allclose(fit.bias, 0.0, atol=1e-9)


def test_recordings_without_wrench_or_enough_pose_are_refused_by_name() -> None:
    # _wrench_names__mutmut_14, holds_from_recording__mutmut_13/_16
    from phri_analysis.recording import Recording

    t = np.arange(0, 1.0, 0.1)
    q = np.tile([0, 0, 0, 1.0], (len(t), 1))
    rec = Recording({"robot_pose": _pose_stream(t, q)}, {"source_path": "set.mcap"})
    with pytest.raises(RecordingError, match=r"set\.mcap: none of the F/T streams of the .* "
                       r"is in the recording \(streams: robot_pose\)"):  # fmt: skip
        S.holds_from_recording(rec, CFG)
    name = CFG.wrench_sensors()[0].name
    tw = np.arange(0, 1.0, 0.01)
    ft = Stream((tw * 1e9).astype(np.int64) + 10**18, np.zeros((len(tw), 6)), "wrench",
                WRENCH_COLUMNS)  # fmt: skip
    short = Recording({"robot_pose": _pose_stream(t[:2], q[:2]), name: ft})
    with pytest.raises(RecordingError, match="robot_pose: 2 pose samples, too few for holds"):
        S.holds_from_recording(short, CFG)


def test_is_static_recording_reads_the_configs_static_section() -> None:
    # is_static_recording__mutmut_3: without settings, [static] of the config
    t = np.arange(0, 6.0, 0.05)
    rec = _still_recording(t, (t > 2.0) & (t < 3.5))  # 2 holds, 75 % still
    assert not S.is_static_recording(rec, CFG)  # min_holds = 3
    data = CFG.to_dict()
    data["static"] = {"min_holds": 2}
    assert S.is_static_recording(rec, TrialConfig.from_mapping(data))


def test_three_pose_samples_are_enough_to_look_for_holds() -> None:
    # holds_from_recording__mutmut_11 (`< 3` → `<= 3`): 3 samples are not refused
    from phri_analysis.recording import Recording

    t = np.arange(0, 0.3, 0.1)
    q = np.tile([0, 0, 0, 1.0], (len(t), 1))
    name = CFG.wrench_sensors()[0].name
    tw = np.arange(0, 1.0, 0.01)
    ft = Stream((tw * 1e9).astype(np.int64) + 10**18, np.zeros((len(tw), 6)), "wrench",
                WRENCH_COLUMNS)  # fmt: skip
    h = S.holds_from_recording(Recording({"robot_pose": _pose_stream(t, q), name: ft}), CFG)
    assert isinstance(h, HoldSet)


def test_the_first_moments_in_r_carry_the_covariance_of_the_fit() -> None:
    # StaticFit.first_moments_r__mutmut_20 / _47 (no covering test called it): with the
    # mounting free, the inverse of the marginal information is the delta-method
    # covariance of (m, h_r = m p_r_s + R_r_s Exp(δ) h_s) from the fit's covariance
    from phri_analysis.frames import skew

    fit = fit_static(_noisy(3, k=10), [_mount()], estimate_rotation=True)
    theta4, info = fit.first_moments_r()
    m = fit.mass_kg
    np.testing.assert_allclose(theta4, np.r_[m, m * np.asarray(fit.com_r_m)], rtol=1e-12)
    R = np.asarray(fit.R_r_s)
    c_s = np.asarray(fit.com_s_m)
    p = np.asarray(fit.com_r_m) - R @ c_s
    G = np.zeros((4, len(fit.x)))
    G[0, 0] = 1.0
    G[1:4, 0] = p
    G[1:4, 1:4] = R
    i = fit.names.index("rot_x")
    G[1:4, i : i + 3] = -R @ skew(m * c_s)  # ∂(Exp(δ) v)/∂δ = −[v]×
    np.testing.assert_allclose(np.linalg.inv(info), G @ fit.cov @ G.T, rtol=1e-6, atol=1e-12)


def test_the_holds_of_a_recording_are_on_the_pose_clock_from_its_first_stamp() -> None:
    # holds_from_recording__mutmut_20 (the clock from the second stamp): the holds'
    # bounds are detect_holds' segments of the stamps counted from the first pose stamp
    from phri_analysis.recording import Recording

    t = np.arange(0, 9.0, 0.05)
    moving = ((t > 2.5) & (t < 3.5)) | ((t > 5.5) & (t < 6.5))
    rec = _still_recording(t, moving)
    name = CFG.wrench_sensors()[0].name
    tw = np.arange(0, 9.0, 0.01)
    ft = Stream((tw * 1e9).astype(np.int64) + 10**18, np.zeros((len(tw), 6)), "wrench",
                WRENCH_COLUMNS)  # fmt: skip
    rec = Recording({"robot_pose": rec["robot_pose"], name: ft})
    pose = rec["robot_pose"]
    segs = S.detect_holds((pose.stamp_ns - pose.stamp_ns[0]) * 1e-9, pose.values[:, :3],
                          pose.values[:, 3:7], static_settings(CFG))  # fmt: skip
    h = S.holds_from_recording(rec, CFG)
    assert len(segs) == 3
    np.testing.assert_allclose(h.t_start_s, [a for a, _ in segs], atol=1e-9)
    np.testing.assert_allclose(h.t_stop_s, [b for _, b in segs], atol=1e-9)


# ------------------------------------------------ issue 24, 2026-12-25: the survivor classes
# (tests written per function of static.py, before the held-out sample of 100 was drawn)


def _cfg_two_sensors() -> TrialConfig:
    data = CFG.to_dict()
    data["ft_sensors"] = {
        "ft_a": {"topic": "/a/ft", "sign": -1, "p_r_s_m": [0.1, -0.2, 0.3],
                 "q_r_s_xyzw": [0.0, 0.0, 0.0, 1.0]},
        "ft_b": {"topic": "/b/ft", "sign": 1, "p_r_s_m": [0.0, 0.0, 0.05],
                 "q_r_s_xyzw": [0.2, -0.1, 0.3, 0.9273618495495703]},
    }  # fmt: skip
    return TrialConfig.from_mapping(data)


def test_sensor_mounts_read_each_named_sensors_sign_rotation_and_origin() -> None:
    cfg = _cfg_two_sensors()
    b, a = S.sensor_mounts(cfg, ("ft_b", "ft_a"))
    assert (b.name, a.name) == ("ft_b", "ft_a")
    assert a.sign == -1
    assert isinstance(a.sign, int)
    assert b.sign == 1
    np.testing.assert_allclose(a.R_r_s, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(
        b.R_r_s, Rotation.from_quat([0.2, -0.1, 0.3, 0.9273618495495703]).as_matrix(), atol=1e-12
    )
    np.testing.assert_array_equal(a.p_r_s, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(b.p_r_s, [0.0, 0.0, 0.05])
    with pytest.raises(ConfigError) as err:
        S.sensor_mounts(cfg, ("ft_a", "ft_x"))
    assert str(err.value) == f"no F/T sensor 'ft_x' in the {cfg.setup_name()}; known: ft_a, ft_b"
    # a mount turned on the sensor side: R_r_s Q, Q given as nested lists
    Q = Rotation.from_euler("y", 30, degrees=True).as_matrix()
    turned = b.with_rotation(Q.tolist())
    np.testing.assert_allclose(turned.R_r_s, b.R_r_s @ Q, atol=1e-15)
    assert turned.R_r_s.dtype == np.float64
    assert (turned.name, turned.sign) == (b.name, b.sign)
    np.testing.assert_array_equal(turned.p_r_s, b.p_r_s)


def _window_ends(t: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray]:
    """First and last sample within [t_i - w/2, t_i + w/2] of each sample, by a loop."""
    lo = np.array([min(j for j in range(len(t)) if t[j] >= ti - w / 2) for ti in t])
    hi = np.array([max(j for j in range(len(t)) if t[j] <= ti + w / 2) for ti in t])
    return lo, hi


def test_the_windowed_rates_are_the_ends_of_the_centred_window() -> None:
    # binary-exact stamps on the window's edges (either side counts), a gap wider than the
    # window (a sample alone in its window has no rate: inf)
    t = np.array([0.0, 0.125, 0.25, 0.375, 0.5, 0.75, 2.0, 3.0, 3.125, 3.25, 3.5])
    rng = np.random.default_rng(5)
    p = np.cumsum(rng.normal(size=(len(t), 3)) * 0.01, axis=0)
    rv = np.cumsum(rng.normal(size=(len(t), 3)) * 0.05, axis=0)
    rot = Rotation.from_rotvec(rv)
    speed, rate = S._windowed_rates(t, p, rot, 0.5)
    lo, hi = _window_ends(t, 0.5)
    q = rot.as_quat()
    for i in range(len(t)):
        dt = t[hi[i]] - t[lo[i]]
        if dt == 0:
            assert speed[i] == np.inf
            assert rate[i] == np.inf
            continue
        assert speed[i] == pytest.approx(np.linalg.norm(p[hi[i]] - p[lo[i]]) / dt, rel=1e-12)
        ang = 2 * np.arccos(min(1.0, abs(float(q[lo[i]] @ q[hi[i]]))))
        assert rate[i] == pytest.approx(ang / dt, rel=1e-6, abs=1e-9)
    assert speed[6] == np.inf  # t = 2.0 alone


def test_the_still_mask_keeps_a_speed_equal_to_its_threshold_and_needs_both() -> None:
    t = np.arange(0, 2.0, 0.125)
    p = np.outer(0.0625 * t, [1.0, 0.0, 0.0])  # 0.0625 m/s, exact in binary
    q0 = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    st = HoldSettings(window_s=0.5, max_speed_m_s=0.0625, max_rate_rad_s=0.1)
    assert np.all(S.still_mask(t, p, q0, st))
    below = replace_settings(st, max_speed_m_s=0.0625 * (1 - 1e-9))
    assert not np.any(S.still_mask(t, p, q0, below))
    # turning at 0.2 rad/s while the position is still: not still (both must hold)
    q = Rotation.from_rotvec(np.outer(0.2 * t, [0.0, 0.0, 1.0])).as_quat()
    assert not np.any(S.still_mask(t, np.zeros((len(t), 3)), q, st))
    faster = replace_settings(st, max_rate_rad_s=0.3)
    assert np.all(S.still_mask(t, np.zeros((len(t), 3)), q, faster))
    # the window is effective_window_s': at 8 Hz 2.5 periods (0.3125 s), not window_s 0.01
    st_small = replace_settings(st, window_s=0.01)
    assert np.all(S.still_mask(t, p, q0, st_small))


def test_the_still_window_of_two_stamps_is_widened_too() -> None:
    st = HoldSettings(window_s=0.1)
    assert S.effective_window_s([0.0, 0.2], st) == pytest.approx(0.5)
    assert S.effective_window_s([0.0], st) == 0.1
    assert S.effective_window_s([0, 1, 2], st) == pytest.approx(2.5)  # integer stamps


def test_detect_holds_of_exactly_three_samples() -> None:
    st = HoldSettings(min_duration_s=0.0, trim_s=0.0)
    q = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    assert detect_holds([0.0, 0.1, 0.2], np.zeros((3, 3)), q, st) == [(0.0, 0.2)]


def _ft(t_s: np.ndarray, vals: np.ndarray, t0_ns: int = 10**18) -> Stream:
    return Stream((np.round(t_s * 1e9)).astype(np.int64) + t0_ns, vals, "wrench", WRENCH_COLUMNS)


def test_hold_means_of_two_sensors_on_the_pose_clock() -> None:
    # the pose at 100 Hz with positions; sensor a at 1 kHz starting 0.5 s before the pose,
    # sensor b at 250 Hz starting 1.5 s after it: the first segment has no b sample
    t = np.arange(0, 4.0, 0.01)
    rng = np.random.default_rng(2)
    pos = np.cumsum(rng.normal(size=(len(t), 3)) * 1e-3, axis=0)
    rot = Rotation.from_euler("x", np.where(t < 2.0, 10.0, -40.0)[:, None], degrees=True)
    pose = Stream((t * 1e9).astype(np.int64) + 10**18, np.hstack([pos, rot.as_quat()]), "pose",
                  POSE_COLUMNS)  # fmt: skip
    ta = np.arange(-0.5, 4.0, 0.001)
    va = rng.normal(size=(len(ta), 6))
    tb = np.arange(1.5, 4.0, 0.004)
    vb = rng.normal(size=(len(tb), 6)) + 3.0
    segs = [(0.2, 1.0), (2.2, 3.5)]
    h = hold_means(pose, {"a": _ft(ta, va), "b": _ft(tb, vb, 10**18)}, segs, source="x.mcap")
    assert h.sensors == ("a", "b")
    assert h.source == "x.mcap"
    assert len(h) == 1  # (0.2, 1.0) has no sample of b: dropped
    a, b = 2.2, 3.5
    sp = (t >= a - 1e-9) & (t <= b + 1e-9)
    sa = (ta >= a - 1e-9) & (ta <= b + 1e-9)
    sb = (tb >= a - 1e-9) & (tb <= b + 1e-9)
    np.testing.assert_allclose(h.p_w_r[0], pos[sp].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(h.R_w_r[0], Rotation.from_euler("x", -40, True).as_matrix(),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(h.wrench[0, 0], va[sa].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(h.wrench[0, 1], vb[sb].mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(h.wrench_std[0, 1], vb[sb].std(axis=0, ddof=1), rtol=1e-10)
    assert h.n_samples.tolist() == [int(sb.sum())]  # the fewer: b's
    assert int(sb.sum()) < int(sa.sum())
    assert h.n_samples.dtype == np.int64
    np.testing.assert_array_equal(h.t_start_s, [a])
    np.testing.assert_array_equal(h.t_stop_s, [b])
    # sensor a alone: both segments, the first from a's samples of t in [0.2, 1.0] after
    # the pose's first stamp (a started before it)
    ha = hold_means(pose, {"a": _ft(ta, va)}, segs)
    assert len(ha) == 2
    assert ha.source == ""
    s0 = (ta >= 0.2 - 1e-9) & (ta <= 1.0 + 1e-9)
    np.testing.assert_allclose(ha.wrench[0, 0], va[s0].mean(axis=0), atol=1e-12)
    # no segment: an empty set of the right shapes
    none = hold_means(pose, {"a": _ft(ta, va)}, [])
    assert len(none) == 0
    assert none.wrench.shape == (0, 1, 6)
    assert none.R_w_r.shape == (0, 3, 3)


def test_holds_from_recording_take_the_non_empty_streams_the_source_and_the_settings() -> None:
    from phri_analysis.recording import Recording

    cfg = _cfg_two_sensors()
    t = np.arange(0, 9.0, 0.05)
    moving = ((t > 2.5) & (t < 3.5)) | ((t > 5.5) & (t < 6.5))
    pose = _still_recording(t, moving)["robot_pose"]
    tw = np.arange(0, 9.0, 0.01)
    vals = np.outer(tw, np.arange(1.0, 7.0))  # a ramp: the means show the clock offset
    ft = _ft(tw, vals)
    empty = _ft(np.zeros(0), np.zeros((0, 6)))
    rec = Recording({"robot_pose": pose, "ft_a": empty, "ft_b": ft}, {"source_path": "s.mcap"})
    h = S.holds_from_recording(rec, cfg)
    assert h.sensors == ("ft_b",)  # ft_a is in the recording but empty
    assert h.source == "s.mcap"
    assert len(h) == 3
    # no [clock] offset configured: the F/T samples of the hold's own span
    for k in range(3):
        sel = (tw >= h.t_start_s[k] - 1e-9) & (tw <= h.t_stop_s[k] + 1e-9)
        np.testing.assert_allclose(h.wrench[k, 0], vals[sel].mean(axis=0), rtol=1e-9)
    # settings given: they replace [static] (a minimum duration no hold reaches)
    st = replace_settings(static_settings(cfg), min_duration_s=5.0)
    assert len(S.holds_from_recording(rec, cfg, st)) == 0
    # no settings: [static] of the config
    data = cfg.to_dict()
    data["static"] = {"min_duration_s": 5.0}
    assert len(S.holds_from_recording(rec, TrialConfig.from_mapping(data))) == 0
    only_empty = Recording({"robot_pose": pose, "ft_a": empty})
    with pytest.raises(RecordingError, match=r"^recording: none of the F/T streams"):
        S.holds_from_recording(only_empty, cfg)


def test_a_recording_whose_stamps_do_not_advance_is_not_static() -> None:
    from phri_analysis.recording import Recording

    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    flat = Recording({"robot_pose": _pose_stream(np.zeros(4), q)})
    st = HoldSettings(min_holds=0, min_still_fraction=0.0)
    assert not S.is_static_recording(flat, CFG, st)
    t = np.arange(0, 2.0, 0.05)
    assert S.is_static_recording(_still_recording(t, t > 0.5), CFG, st)


def _jac_rows(g_s: np.ndarray, sign: int = 1) -> np.ndarray:
    """(K, 6, 10) ∂(reading)/∂(m, h, b) of the linear model at gravity g_s (K, 3) in s."""
    K = len(g_s)
    J = np.zeros((K, 6, 10))
    J[:, :3, 0] = -sign * g_s
    J[:, :3, 4:7] = np.eye(3)
    for k in range(K):
        gx, gy, gz = g_s[k]
        # τ = σ g × h = σ [g]× h
        J[k, 3:, 1:4] = sign * np.array([[0, -gz, gy], [gz, 0, -gx], [-gy, gx, 0]])
    J[:, 3:, 7:10] = np.eye(3)
    return J


def _info(R_w_r: np.ndarray, n: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """The information of (m, h, b), rows weighted by √n_k / σ_group (noise: (2,))."""
    g_s = np.array([R_S.T @ Rk.T @ [0, 0, -9.81] for Rk in R_w_r])
    sig = np.repeat(np.asarray(noise), 3)
    Jw = (_jac_rows(g_s) * (np.sqrt(n)[:, None] / sig[None, :])[:, :, None]).reshape(-1, 10)
    return Jw.T @ Jw


def test_the_fits_rtol_decides_what_is_unidentifiable() -> None:
    # fit_static__mutmut_293 (rtol not passed on): the decision is identifiability's on the
    # information in wrench units (m and h times g₀), at the rtol given; here the force
    # directions' relative eigenvalue is ~9e-4 (force scatter 25x the torque's), the
    # torque's 0.67 and 1
    from phri_analysis.estimation._common import identifiability

    R = _orientations(6, 0)
    rng = np.random.default_rng(6)
    w = _readings(R) + rng.normal(size=(6, 6)) * np.array([0.05] * 3 + [0.002] * 3)
    n = np.full(6, 20)
    names = ("m", "h_x", "h_y", "h_z", *BIAS_NAMES)
    scale = np.r_[np.full(4, 1 / 9.81), np.ones(6)]
    seen = set()
    for rtol in (1e-30, 1e-3, 0.7):
        fit = fit_static(_holds(w, R, n=n), [_mount()], rtol=rtol)
        want = identifiability(
            _info(R, n, fit.noise_sigma) * np.outer(scale, scale), rtol=rtol, names=names
        ).unidentifiable
        assert fit.unidentifiable == want
        seen.add(want)
        stds = dict(zip(("m", *BIAS_NAMES), [fit.mass_std_kg, *fit.bias_std], strict=True))
        for name, sd in stds.items():
            assert np.isinf(sd) == (name in want), name
        assert fit.identifies_all == (want == ())
        # what it cannot identify comes with orientations to add, up to 3: they stop when
        # the information with them is identifiable at the same rtol
        assert bool(fit.add_orientations) == bool(want)
        more = _info(R, n, fit.noise_sigma)
        done = []
        for _d, rpy in fit.add_orientations:
            R_add = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
            more = more + _info(R_add[None], np.array([20.0]), fit.noise_sigma)
            done.append(
                identifiability(more * np.outer(scale, scale), rtol=rtol, names=names)
                .unidentifiable == ()
            )  # fmt: skip
        if done:
            assert not any(done[:-1])
            assert done[-1] or len(done) == 3
    assert len(seen) == 3
    assert () in seen


def test_the_fits_default_rtol_is_one_in_a_million() -> None:
    # force scatter ~450x the torque's: the force directions' relative eigenvalue is between
    # 1e-6 (the fit's default) and 1e-5 (identifiability's)
    from phri_analysis.estimation._common import identifiability

    R = _orientations(6, 0)
    rng = np.random.default_rng(6)
    w = _readings(R) + rng.normal(size=(6, 6)) * np.array([0.9] * 3 + [0.002] * 3)
    n = np.full(6, 20)
    fit = fit_static(_holds(w, R, n=n), [_mount()])
    scale = np.r_[np.full(4, 1 / 9.81), np.ones(6)]
    info = _info(R, n, fit.noise_sigma) * np.outer(scale, scale)
    lam = np.linalg.eigvalsh(info)
    assert 1.5e-6 < lam[0] / lam[-1] < 0.7e-5
    assert fit.unidentifiable == ()
    assert identifiability(info).unidentifiable != ()  # at its own default, 1e-5
    assert fit_static(_holds(w, R, n=n), [_mount()], rtol=1e-5).unidentifiable != ()


def _reweighted_fixed_point(
    w: np.ndarray, R_w_r: np.ndarray, n: np.ndarray, x0: np.ndarray, grav: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The fit iterated to its fixed point, from scratch: Gauss-Newton (scipy) on the full
    vector (m, h, b, δ[, φ]) weighted by √n / σ_group, σ² = RSS_group / (dof / 2) again
    until it no longer moves."""
    from phri_analysis.estimation.static import _tangent_basis

    u0 = np.array([0.0, 0.0, -1.0])
    B = _tangent_basis(u0)

    def model(x: np.ndarray) -> np.ndarray:
        Rs = R_S @ Rotation.from_rotvec(x[10:13]).as_matrix()
        g_w = 9.81 * (Rotation.from_rotvec(B @ x[13:15]).apply(u0) if grav else u0)
        g_s = np.einsum("ji,kj->ki", Rs, np.einsum("kji,j->ki", R_w_r, g_w))
        return np.hstack([-x[0] * g_s + x[4:7], np.cross(g_s, x[1:4]) + x[7:10]])

    from scipy.optimize import least_squares

    s2, x = np.ones(2), x0.copy()
    dof = 6 * len(w) - len(x)
    for _ in range(100):
        sig = np.sqrt(np.repeat(s2, 3))

        def r(xx: np.ndarray, sig: np.ndarray = sig) -> np.ndarray:
            return ((w - model(xx)) * np.sqrt(n)[:, None] / sig).ravel()

        x = least_squares(r, x, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        e = (w - model(x)) * np.sqrt(n)[:, None]
        new = np.array([np.sum(e[:, :3] ** 2), np.sum(e[:, 3:] ** 2)]) / (dof / 2)
        if np.allclose(new, s2, rtol=1e-12, atol=0):
            break
        s2 = new
    return x, np.sqrt(s2)


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_the_reweighted_rotation_fit_is_near_its_fixed_point(seed: int) -> None:
    # fit_static__mutmut_211 (the refinement from the third pass only): with the mounting
    # free, each pass refines the rotation at the force / torque weights of the previous;
    # with a force scatter 400x the torque's the weights move a lot from the configured
    # noise (1 and 1), and the three passes must end near the reweighting's fixed point
    k = 7
    R = _orientations(k, seed)
    rng = np.random.default_rng(seed)
    Q = Rotation.from_rotvec([0.02, -0.01, 0.03]).as_matrix()
    w = _readings(R, R_r_s=R_S @ Q) + rng.normal(size=(k, 6)) * np.array([0.2] * 3 + [5e-4] * 3)
    n = np.array([1, 4, 1, 9, 2, 1, 16])  # sample counts weigh the holds' rows by √n
    w = w / np.sqrt(n)[:, None] + _readings(R, R_r_s=R_S @ Q) * (1 - 1 / np.sqrt(n))[:, None]
    fit = fit_static(_holds(w, R, n=n), [_mount()], estimate_rotation=True)
    x, sig = _reweighted_fixed_point(w, R, n, np.asarray(fit.x))
    np.testing.assert_allclose(fit.noise_sigma, sig, rtol=2e-2)
    np.testing.assert_allclose(fit.x[:10], x[:10], atol=7e-4)
    np.testing.assert_allclose(fit.R_r_s, R_S @ Rotation.from_rotvec(x[10:13]).as_matrix(),
                               atol=4e-4)  # fmt: skip


def _deleted_f(J: np.ndarray, e: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Each block's deleted-residual F statistic from scratch: the linear least-squares
    fits of e on J with and without the block's 6 rows (e already weighted), with the
    numerator dof the block's rows less the parameter directions only it determines."""
    n = len(J)

    def fit(A: np.ndarray, b: np.ndarray) -> tuple[float, int]:
        sol, _res, rank, _sv = np.linalg.lstsq(A, b, rcond=1e-10)
        return float(np.sum((b - A @ sol) ** 2)), int(rank)

    rss, rank = fit(J, e)
    dof = n - rank
    F, r_all = [], []
    for k in range(K):
        keep = np.ones(n, bool)
        keep[6 * k : 6 * k + 6] = False
        rss_k, rank_k = fit(J[keep], e[keep])
        dof_k = n - 6 - rank_k
        r = dof - dof_k
        F.append(((rss - rss_k) / r) / (rss_k / dof_k))
        r_all.append(r)
    return np.array(F), np.array(r_all), dof


@pytest.mark.parametrize(("K", "p"), [(3, 11), (3, 10), (4, 10), (5, 23)])
def test_the_outlier_test_is_the_deleted_residual_f_test_down_to_one_dof(K: int, p: int) -> None:
    # _outliers__mutmut_6 (`dof - 6 <= 1`) and _7 (`K <= 3`): the test runs for 3 blocks and
    # for a deletion test of a single residual dof (K = 3, p = 11: dof 7).  A generic linear
    # model; e is its residual (the fit's), block 0 made an outlier
    from scipy import stats

    rng = np.random.default_rng(K * 100 + p)
    J = rng.normal(size=(6 * K, p))
    y = rng.normal(size=6 * K) * 1e-3
    y[:6] += rng.normal(size=6) * 10.0
    beta, *_ = np.linalg.lstsq(J, y, rcond=None)
    e = y - J @ beta
    s2 = np.array([2.0, 0.5])  # the group scales: the F ratio does not depend on them
    resid = (e.reshape(K, 6) * np.sqrt(np.repeat(s2, 3))) / np.sqrt(3.0)
    weight = np.full(K, 3.0)
    f_del, r, dof = _deleted_f(J, e, K)
    assert np.all(r == 6)
    for level in (0.01, 0.5):
        crit = stats.f.ppf(1 - level / K, 6, dof - 6)
        want = tuple(int(k) for k in np.flatnonzero(f_del > crit))
        assert S._outliers(J, resid, weight, s2, dof, level) == want
    assert f_del[0] > stats.f.ppf(1 - 0.01 / K, 6, dof - 6)  # the outlier is flagged at 0.01


def test_three_holds_one_far_off_flag_it() -> None:
    # _outliers__mutmut_7 (`K <= 3`): 3 holds (8 residual dof) and one 1 000x the others'
    # scatter.  Without a hold the other two do not determine h (r = 5 of the 6 rows are
    # tested, 3 dof left), and the force rows are 10^5 times noisier than the torque rows
    # (a squared condition number of 4e12): the test is the F test of refits from scratch
    from scipy import stats

    R = _orientations(3, 0)
    rng = np.random.default_rng(3)
    w = _readings(R) + rng.normal(size=(3, 6)) * np.array([1e-4] * 3 + [1e-6] * 3)
    w[1, :3] += [0.3, -0.2, 0.25]
    fit = fit_static(_holds(w, R, n=1), [_mount()])
    sig = np.repeat(fit.noise_sigma, 3)
    g_s = np.array([R_S.T @ Rk.T @ [0, 0, -9.81] for Rk in R])
    J = (_jac_rows(g_s) / sig[None, :, None]).reshape(-1, 10)
    F, r, dof = _deleted_f(J, (fit.residual / sig).ravel(), 3)
    assert dof == 8
    assert r.tolist() == [5, 5, 5]
    crit = stats.f.ppf(1 - 0.01 / 3, 5, 3)
    assert F[1] > crit
    assert np.all(F[[0, 2]] < crit)
    assert fit.outliers == (1,)


def _force_cost_by_hand(h: HoldSet, R_r_s: np.ndarray, u_w: np.ndarray, sign: int = 1) -> float:
    """min over m >= 0 and b_f of Σ n̂_k |f_k - (-σ m g_s,k + b_f)|², n̂ the weights summing
    to 1 (scipy's bounded linear least squares)."""
    from scipy.optimize import lsq_linear

    n = h.n_samples / np.sum(h.n_samples)
    g_s = np.array([R_r_s.T @ Rk.T @ (9.81 * u_w) for Rk in h.R_w_r])
    A = np.zeros((len(h), 3, 4))
    A[:, :, 0] = -sign * g_s
    A[:, :, 1:] = np.eye(3)
    sw = np.repeat(np.sqrt(n), 3)
    A2 = A.reshape(-1, 4) * sw[:, None]
    b2 = h.wrench[:, 0, :3].reshape(-1) * sw
    sol = lsq_linear(A2, b2, bounds=([0, -np.inf, -np.inf, -np.inf], np.inf), tol=1e-14)
    return float(np.sum((A2 @ sol.x - b2) ** 2))


def test_the_force_cost_solves_a_non_negative_mass_and_the_bias() -> None:
    R = _orientations(8, 4)
    rng = np.random.default_rng(4)
    w = _readings(R) + rng.normal(size=(8, 6)) * 0.05
    h = _holds(w, R, n=np.arange(8) + 3)
    pr = S._problem(h, [_mount()])
    for u in ([0, 0, -1.0], [0.6, 0.0, -0.8], [0, 0, 1.0]):  # the last: m < 0 clipped to 0
        u = np.asarray(u)
        for Rm in (R_S, np.eye(3)):
            got = S._force_cost(pr, Rm, u)
            assert got == pytest.approx(_force_cost_by_hand(h, Rm, u), rel=1e-9, abs=1e-12)
    # constant forces (no mass seen): the scatter about their mean
    flat = _holds(np.tile(w[:1], (8, 1)), R)
    assert S._force_cost(S._problem(flat, [_mount()]), R_S, np.array([0, 0, -1.0])) == (
        pytest.approx(0.0, abs=1e-20)
    )
    # every hold in one orientation: gravity does not vary, no mass is solved, the cost is
    # the forces' weighted scatter
    same = _holds(w, np.tile(R[:1], (8, 1, 1)), n=np.arange(8) + 3)
    wt = same.n_samples / same.n_samples.sum()
    fc = w[:, :3] - wt @ w[:, :3]
    got = S._force_cost(S._problem(same, [_mount()]), R_S, np.array([0, 0, -1.0]))
    assert got == pytest.approx(float(np.sum(wt[:, None] * fc**2)), rel=1e-12)


def test_the_sphere_grid_is_the_cube_and_an_even_fibonacci_sphere() -> None:
    pts = S._sphere()
    assert pts.shape == (146, 3)
    assert pts.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(pts[:26], S._candidates())
    fib = pts[26:]
    # equal-area bands: z_i = 1 - (2 i + 1) / n, and the golden angle between neighbours
    np.testing.assert_allclose(fib[:, 2], 1 - (2 * np.arange(120) + 1) / 120, atol=1e-12)
    az = np.arctan2(fib[:, 1], fib[:, 0])
    golden = np.pi * (3 - 5**0.5)
    step = np.mod(az[1:] - az[:-1], 2 * np.pi)
    np.testing.assert_allclose(step, 2 * np.pi - golden, atol=1e-9)
    # every direction has a grid point within 14 degrees (12.7 on 3 000 random probes)
    probe = Rotation.random(3000, random_state=1).apply([0.0, 0.0, 1.0])
    worst = np.degrees(np.arccos(np.clip(np.max(probe @ pts.T, axis=1), -1, 1))).max()
    assert worst < 14.0
    assert S._sphere(10).shape == (36, 3)


def test_the_starts_are_the_configured_the_closed_form_and_three_separated_best() -> None:
    # _starts__mutmut_50 (one sphere start kept, not three) and the start list by layout
    R = _orientations(9, 5)
    Q = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    g = np.array([0.0, 0.6, -0.8]) * 9.81
    h = _holds(_readings(R, R_r_s=R_S @ Q, g_w=g), R)
    pr = S._problem(h, [_mount()])
    both = S._starts(pr, S._Layout(True, True))
    assert len(both) == 2 + 3
    np.testing.assert_allclose(both[0][0], R_S)
    np.testing.assert_allclose(both[0][1], [0, 0, -1.0])
    np.testing.assert_allclose(both[1][0], R_S)  # the closed-form gravity at R_S
    kept = both[2:]
    for i in range(3):
        for j in range(i):
            assert float(kept[i][1] @ kept[j][1]) < 0.99
    # the kept are the best-ranked directions tried (the closed form's and the grid's), each
    # with a cosine below 0.99 to those kept before it: the same selection from scratch
    dirs = [both[1][1], *S._sphere()]
    costs = [_force_cost_by_hand(h, S._kabsch(pr, np.einsum("kij,j->ki", pr.G, 9.81 * u)), u)
             for u in dirs]  # fmt: skip
    want: list[np.ndarray] = []
    for i in np.argsort(costs):
        if all(float(dirs[i] @ v) < 0.99 for v in want):
            want.append(dirs[i])
    np.testing.assert_allclose([u for _R, u in kept], want[:3], atol=1e-12)
    assert _force_cost_by_hand(h, kept[0][0], kept[0][1]) == pytest.approx(min(costs), rel=1e-6)
    # mounting only: the configured start and its Procrustes mounting; gravity only: the
    # configured and the closed form; too few holds for Procrustes: the configured alone
    rot = S._starts(pr, S._Layout(True, False))
    assert len(rot) == 2
    np.testing.assert_allclose(rot[1][1], [0, 0, -1.0])
    assert len(S._starts(pr, S._Layout(False, True))) == 2
    pr2 = S._problem(h.subset([0, 1]), [_mount()])
    assert len(S._starts(pr2, S._Layout(True, False))) == 1
    pr3 = S._problem(h.subset([0, 1, 2]), [_mount()])
    assert len(S._starts(pr3, S._Layout(True, False))) == 2


def test_the_closed_form_gravity_is_none_without_a_mass_to_see() -> None:
    R = _orientations(6)
    flat = _holds(np.tile(BIAS, (6, 1)), R)  # only the bias: L = 0
    assert S._gravity_closed_form(S._problem(flat, [_mount()]), R_S) is None
    tiny = _holds(_readings(R, m=5e-14), R)  # |L| = 5e-14 g₀ ≈ 4.9e-13 < 1e-12
    assert S._gravity_closed_form(S._problem(tiny, [_mount()]), R_S) is None
    small = _holds(_readings(R, m=1e-9), R)  # |L| ~ 1e-8: still a direction
    u = S._gravity_closed_form(S._problem(small, [_mount()]), R_S)
    np.testing.assert_allclose(u, [0, 0, -1.0], atol=1e-5)


def test_the_identifiability_scales_make_each_column_a_wrench() -> None:
    # m g₀ and h g₀ (N, N m), biases as they are, angles times m g₀ (a force), the mass
    # floored at 1 g
    for lay, n_extra in ((S._Layout(False, False), 0), (S._Layout(True, True), 5),
                         (S._Layout(True, False), 3), (S._Layout(False, True), 2)):  # fmt: skip
        for m, mg in ((2.0, 2.0 * 9.81), (-0.5, 0.5 * 9.81), (1e-5, 1e-3 * 9.81)):
            sc = S._scales(m, lay)
            np.testing.assert_allclose(
                sc, np.r_[np.full(4, 1 / 9.81), np.ones(6), np.full(n_extra, 1 / mg)], rtol=1e-15
            )


def test_a_hold_of_no_samples_weighs_as_one() -> None:
    R = _orientations(7, 6)
    rng = np.random.default_rng(6)
    w = _readings(R) + rng.normal(size=(7, 6)) * 0.01
    n0 = np.array([0, 5, 5, 5, 5, 5, 5])
    n1 = np.array([1, 5, 5, 5, 5, 5, 5])
    f0 = fit_static(_holds(w, R, n=n0), [_mount()])
    f1 = fit_static(_holds(w, R, n=n1), [_mount()])
    np.testing.assert_array_equal(f0.x, f1.x)
    np.testing.assert_array_equal(f0.cov, f1.cov)
    f2 = fit_static(_holds(w, R, n=np.array([2, 5, 5, 5, 5, 5, 5])), [_mount()])
    assert not np.allclose(f2.x, f1.x, rtol=1e-12, atol=0)


@pytest.mark.parametrize("rot", [False, True])
def test_the_com_std_is_the_delta_method_of_h_over_m(rot: bool) -> None:
    from phri_analysis.frames import skew

    fit = fit_static(_noisy(7, k=9, sf=0.5, st=0.02), [_mount()], estimate_rotation=rot)
    m = fit.mass_kg
    h = m * np.asarray(fit.com_s_m)
    R = np.asarray(fit.R_r_s)
    D = np.zeros((3, len(fit.x)))
    D[:, 0] = -R @ h / m**2
    D[:, 1:4] = R / m
    if rot:
        D[:, 10:13] = -R @ skew(h / m)  # ∂(R Exp(δ) c)/∂δ = -R [c]×
    want = np.sqrt(np.diag(D @ fit.cov @ D.T))
    np.testing.assert_allclose(fit.com_r_std_m, want, rtol=1e-5)
    assert np.all(np.isfinite(fit.com_r_std_m))


def test_with_every_direction_unidentifiable_no_com_std_is_finite() -> None:
    # _result__mutmut_60: an rtol above 1 puts every eigenvalue below rtol x the largest;
    # every parameter is then unidentifiable and so is the centre of mass
    fit = fit_static(_noisy(7, k=9), [_mount()], rtol=2.0)
    assert set(fit.unidentifiable) == set(fit.names)
    assert np.all(np.isinf(fit.com_r_std_m))
    assert np.isinf(fit.mass_std_kg)
    assert np.all(np.isinf(fit.bias_std))
    # a set turning about the vertical only: the mass is not determined, nor the CoM
    Rz = Rotation.from_euler("z", [[0], [60], [120], [200]], degrees=True).as_matrix()
    flat = fit_static(_holds(_readings(Rz), Rz), [_mount()])
    assert "m" in flat.unidentifiable
    assert np.all(np.isinf(flat.com_r_std_m))
    assert "b_tz" not in flat.unidentifiable
    assert np.isfinite(flat.bias_std[5])


def test_the_first_moments_in_r_of_a_fixed_mounting_and_without_covariance() -> None:
    fit = fit_static(_noisy(4, k=8), [_mount()])
    theta4, info = fit.first_moments_r()
    m = fit.mass_kg
    R = np.asarray(fit.R_r_s)
    G = np.zeros((4, 10))
    G[0, 0] = 1.0
    G[1:4, 0] = np.asarray(fit.com_r_m) - R @ np.asarray(fit.com_s_m)
    G[1:4, 1:4] = R
    np.testing.assert_allclose(np.linalg.inv(info), G @ fit.cov @ G.T, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(theta4, np.r_[m, m * np.asarray(fit.com_r_m)], rtol=1e-12)
    np.testing.assert_allclose(info, info.T, rtol=0, atol=0)
    R2 = _orientations(2)
    exact = fit_static(_holds(_readings(R2), R2), [_mount()], estimate_gravity=True)
    with pytest.raises(EstimationError) as err:
        exact.first_moments_r()
    assert str(err.value) == (
        "the static fit has no covariance (as many parameters as equations): "
        "add holds to apply an object prior"
    )


def test_the_exported_gravity_coordinates_turn_the_configured_direction_into_the_fit() -> None:
    # x's gravity part is the rotation vector B φ (B the tangent basis at the configured
    # direction) with Exp(B φ) u_conf = the fitted direction; also the opposite direction
    # (a 180° turn about some axis normal to u_conf)
    for g in (np.array([0.3, -0.4, -0.866]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])):
        g = g / np.linalg.norm(g)
        R = _orientations(8, 1)
        h = _holds(_readings(R, g_w=9.81 * g), R)
        fit = fit_static(h, [_mount()], estimate_gravity=True)
        np.testing.assert_allclose(fit.gravity_w, g, atol=1e-9)
        u0 = np.array([0.0, 0.0, -1.0])
        B = S._tangent_basis(u0)
        turned = Rotation.from_rotvec(B @ fit.x[10:12]).apply(u0)
        np.testing.assert_allclose(turned, g, atol=1e-8)
        assert fit.gravity_deg == pytest.approx(np.degrees(np.arccos(-g[2])), abs=1e-6)


def test_the_orientations_to_add_are_greedy_e_optimal_and_enough() -> None:
    # a set turning about the vertical: gravity is constant in r, m and h are not seen
    Rz = Rotation.from_euler("z", [[0], [60], [120], [200], [300]], degrees=True).as_matrix()
    rng = np.random.default_rng(12)
    w = _readings(Rz) + rng.normal(size=(5, 6)) * np.array([0.02] * 3 + [0.001] * 3)
    n = np.full(5, 30)
    fit = fit_static(_holds(w, Rz, n=n), [_mount()])
    adds = fit.add_orientations
    assert 1 <= len(adds) <= 3
    u_w = np.array([0.0, 0.0, -1.0])
    Rs_add = []
    for d, rpy in adds:
        R_w_r = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
        np.testing.assert_allclose(R_w_r.T @ u_w, d, atol=1e-9)  # gravity in r is d
        assert np.linalg.norm(d) == pytest.approx(1.0)
        Rs_add.append(R_w_r)
    # each is the candidate (the 26 of the cube) whose hold, at the mean sample count, raises
    # the smallest eigenvalue of the information in wrench units the most, given the holds
    # and the suggestions before it.  Here no single hold lifts it from 0 (the first pick
    # is among ties at round-off), two do: the last pick is a true maximum
    scale = np.outer(
        np.r_[np.full(4, 1 / 9.81), np.ones(6)], np.r_[np.full(4, 1 / 9.81), np.ones(6)]
    )
    info = _info(Rz, n, fit.noise_sigma)
    for R_prev in Rs_add[:-1]:
        info = info + _info(R_prev[None], np.array([30.0]), fit.noise_sigma)

    def lam_min(R_w_r: np.ndarray) -> float:
        more = _info(R_w_r[None], np.array([30.0]), fit.noise_sigma)
        return float(np.linalg.eigvalsh((info + more) * scale)[0])

    cands = [Rotation.align_vectors([c], [u_w])[0].inv().as_matrix() for c in S._candidates()]
    best = max(lam_min(R_c) for R_c in cands)
    assert best > 1.0
    assert lam_min(Rs_add[-1]) == pytest.approx(best, rel=1e-9)
    # holds at the suggested orientations make the set identifiable; one fewer does not
    R_all = np.concatenate([Rz, np.array(Rs_add)])
    w_all = _readings(R_all) + rng.normal(size=(len(R_all), 6)) * np.array(
        [0.02] * 3 + [0.001] * 3
    )
    n_all = np.full(len(R_all), 30)
    assert fit_static(_holds(w_all, R_all, n=n_all), [_mount()]).unidentifiable == ()
    if len(adds) > 1:
        k = len(Rz) + len(adds) - 1
        fewer = fit_static(_holds(w_all[:k], R_all[:k], n=n_all[:k]), [_mount()])
        assert fewer.unidentifiable != ()


def test_the_procrustes_mounting_and_the_closed_form_gravity_weigh_each_hold() -> None:
    # noisy holds of very different sample counts: the weighted solutions from scratch
    # (scipy's weighted alignment; a weighted linear least squares in a free gravity vector)
    R = _orientations(10, 8)
    rng = np.random.default_rng(8)
    Q = Rotation.from_rotvec([0.4, 0.1, -0.3]).as_matrix()
    w = _readings(R, R_r_s=R_S @ Q) + rng.normal(size=(10, 6)) * 0.4
    n = np.array([1, 50, 3, 200, 7, 20, 1, 90, 5, 400])
    for sign in (1, -1):
        h = _holds(sign * w, R, n=n)
        pr = S._problem(h, [_mount(sign)])
        g_r = np.einsum("kji,j->ki", R, [0.0, 0.0, -9.81])
        wt = n / n.sum()
        gc = g_r - wt @ g_r
        fc = sign * w[:, :3] - wt @ (sign * w[:, :3])
        # f̃ = -σ m R_r_sᵀ g̃: align -σ f̃ with g̃ rotated by R_r_sᵀ
        Rt, _ = Rotation.align_vectors(-sign * fc, gc, weights=wt)
        np.testing.assert_allclose(S._kabsch(pr, g_r), Rt.as_matrix().T, atol=1e-10)
        A = np.zeros((10, 3, 6))
        A[:, :, :3] = np.einsum("ji,kjl->kil", R_S @ Q, np.transpose(R, (0, 2, 1)))
        A[:, :, 3:] = np.eye(3)
        sw = np.repeat(np.sqrt(n), 3)
        sol, *_ = np.linalg.lstsq(A.reshape(-1, 6) * sw[:, None], (sign * w[:, :3]).ravel() * sw)
        L = sol[:3]
        u = S._gravity_closed_form(pr, R_S @ Q)
        np.testing.assert_allclose(u, -sign * L / np.linalg.norm(L), atol=1e-10)


def test_the_fit_takes_its_flags_and_gravity_from_the_settings_unless_given() -> None:
    R = _orientations(9, 2)
    Q = Rotation.from_rotvec([0.05, -0.02, 0.04]).as_matrix()
    g = np.array([1.0, 0.0, 0.0])
    h = _holds(_readings(R, R_r_s=R_S @ Q, g_w=9.81 * g), R)
    st = HoldSettings(estimate_rotation=True, gravity_w=(1.0, 0.0, 0.0))
    fit = fit_static(h, [_mount()], settings=st)
    assert fit.names[10:] == ("rot_x", "rot_y", "rot_z")
    np.testing.assert_allclose(fit.R_r_s, R_S @ Q, atol=1e-9)
    np.testing.assert_allclose(fit.gravity_w, g, atol=1e-15)
    assert fit.mass_kg == pytest.approx(M, rel=1e-9)
    off = fit_static(h, [_mount()], settings=st, estimate_rotation=False)
    assert off.names == _BASE
    np.testing.assert_allclose(off.R_r_s, R_S)
    st_g = HoldSettings(estimate_gravity=True)
    fg = fit_static(_holds(_readings(R, g_w=9.81 * g), R), [_mount()], settings=st_g)
    assert fg.names[10:] == ("grav_1", "grav_2")
    np.testing.assert_allclose(fg.gravity_w, g, atol=1e-9)
    assert fg.gravity_deg == pytest.approx(90.0, abs=1e-6)  # from the configured -z
    assert fit_static(h, [_mount()], settings=st_g, estimate_gravity=False).names == _BASE
    # [static] of the config when no settings are given
    data = CFG.to_dict()
    data["static"] = {"estimate_rotation": True, "gravity_w": [1.0, 0.0, 0.0]}
    fc = fit_static(h, [_mount()], config=TrialConfig.from_mapping(data))
    np.testing.assert_allclose(fc.R_r_s, R_S @ Q, atol=1e-9)


_BASE = ("m", "h_x", "h_y", "h_z", *BIAS_NAMES)


def test_the_gravity_snippet_is_the_fitted_direction_to_nine_digits() -> None:
    from dataclasses import replace

    R = _orientations(8, 1)
    plain = fit_static(_holds(_readings(R), R), [_mount()])
    assert S.gravity_snippet(plain) == ""
    g = np.array([0.28, -0.96, 0.0])
    fg = fit_static(_holds(_readings(R, g_w=9.81 * g), R), [_mount()], estimate_gravity=True)
    shown = replace(fg, gravity_w=np.array([0.28, -0.96, 1.0 / 3.0]))
    assert S.gravity_snippet(shown) == "[static]\ngravity_w = [0.28, -0.96, 0.333333333]"


def test_a_segment_without_a_pose_sample_is_dropped() -> None:
    t = np.arange(0, 1.0, 0.1)
    pose = _pose_stream(t, np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1)))
    tw = np.arange(0, 1.0, 0.001)
    ft = _ft(tw, np.ones((len(tw), 6)))
    h = hold_means(pose, {"ft": ft}, [(0.31, 0.39), (0.4, 0.6)])
    assert len(h) == 1
    np.testing.assert_array_equal(h.t_start_s, [0.4])


@pytest.mark.parametrize(
    ("m", "c_s"), [(0.5, np.array([-0.03, 0.02, -0.05])), (0.2, np.array([0.0, -0.04, 0.01]))]
)
def test_a_free_gravity_fit_keeps_a_light_payloads_mass_positive(m: float, c_s: Any) -> None:
    # refine()'s flip to m > 0 is for a negative mass only (not m < 1 kg, not h_x < 0)
    R = _orientations(9, 3)
    g = np.array([0.0, 0.6, -0.8])
    h = _holds(_readings(R, g_w=9.81 * g, m=m, c_s=c_s), R)
    for rot in (False, True):
        fit = fit_static(h, [_mount()], estimate_gravity=True, estimate_rotation=rot)
        assert fit.mass_kg == pytest.approx(m, rel=1e-8)
        np.testing.assert_allclose(fit.com_s_m, c_s, atol=1e-8)
        np.testing.assert_allclose(fit.gravity_w, g, atol=1e-8)


def test_the_noise_scale_without_residual_dof_is_the_configured_and_with_two_rss() -> None:
    # dof = 0 (2 holds, gravity free): nothing to estimate it from, the sensor's noise;
    # dof = 2 (2 holds, 10 parameters): RSS_group / (2 / 2), to the last digits
    R = _orientations(2)
    rng = np.random.default_rng(2)
    w = _readings(R) + rng.normal(size=(2, 6)) * 0.01
    data = CFG.to_dict()
    data["sensors"] = {**data.get("sensors", {}), "force_sigma_n": 0.3, "torque_sigma_nm": 0.02}
    cfg = TrialConfig.from_mapping(data)  # not the defaults (0.15 N, 0.008 N m)
    f0 = fit_static(_holds(w, R), [_mount()], estimate_gravity=True, config=cfg)
    np.testing.assert_array_equal(f0.noise_sigma, [0.3, 0.02])
    # the ratios are to the configured noise
    f1 = fit_static(_holds(w, R), [_mount()], config=cfg)
    sig = np.array([0.3] * 3 + [0.02] * 3)
    np.testing.assert_allclose(f1.hold_ratio, np.sqrt(np.mean((f1.residual / sig) ** 2, axis=1)))
    assert f1.residual_ratio == pytest.approx(float(np.sqrt(np.mean((f1.residual / sig) ** 2))))
    f2 = fit_static(_holds(w, R, n=7), [_mount()], config=CFG)
    e = f2.residual * np.sqrt(7)
    want = [np.sqrt(np.sum(e[:, :3] ** 2)), np.sqrt(np.sum(e[:, 3:] ** 2))]
    np.testing.assert_allclose(f2.noise_sigma, want, rtol=1e-12)


RTOLS_ANGLES = (1e-30, 1e-4, 1e-3)


def test_the_identifiability_of_a_free_mounting_and_gravity_is_in_wrench_units() -> None:
    # fit_static's scales for the angles: 1 / (m g₀), m the fitted mass (a set turning about
    # the vertical, 3 tilted holds: some directions weak); the information from scratch by
    # central differences of the model written with scipy's rotations
    from phri_analysis.estimation._common import identifiability

    Rz = Rotation.from_euler("zx", [[0, 0], [90, 0], [180, 0], [270, 0], [0, 8], [90, 8],
                                    [45, -8]], degrees=True).as_matrix()  # fmt: skip
    rng = np.random.default_rng(21)
    w = _readings(Rz, m=2.5) + rng.normal(size=(len(Rz), 6)) * np.array([0.03] * 3 + [0.002] * 3)
    n = np.full(len(Rz), 10)
    seen = set()
    for rtol in RTOLS_ANGLES:
        fit = fit_static(_holds(w, Rz, n=n), [_mount()], estimate_rotation=True,
                         estimate_gravity=True, rtol=rtol)  # fmt: skip
        Rf = np.asarray(fit.R_r_s)
        gf = np.asarray(fit.gravity_w)

        def model(x: np.ndarray, Rf: np.ndarray = Rf, gf: np.ndarray = gf) -> np.ndarray:
            Rs = Rf @ Rotation.from_rotvec(x[10:13]).as_matrix()
            Bf = S._tangent_basis(gf)
            g_w = 9.81 * Rotation.from_rotvec(Bf @ x[13:15]).apply(gf)
            g_s = np.einsum("ji,kj->ki", Rs, np.einsum("kji,j->ki", Rz, g_w))
            return np.hstack([-x[0] * g_s + x[4:7], np.cross(g_s, x[1:4]) + x[7:10]]).ravel()

        x0 = np.r_[fit.x[:10], np.zeros(5)]
        x0[1:4] = fit.mass_kg * np.asarray(fit.com_s_m)
        J = np.stack([(model(x0 + d) - model(x0 - d)) / 2e-7 for d in np.eye(15) * 1e-7], axis=1)
        sig = np.repeat(np.asarray(fit.noise_sigma), 3)
        Jw = J * np.tile(np.sqrt(10.0) / sig, len(Rz))[:, None]
        mg = fit.mass_kg * 9.81
        sc = np.r_[np.full(4, 1 / 9.81), np.ones(6), np.full(5, 1 / mg)]
        want = identifiability(Jw.T @ Jw * np.outer(sc, sc), rtol=rtol, names=fit.names)
        assert fit.unidentifiable == want.unidentifiable, rtol
        seen.add(want.unidentifiable)
    assert len(seen) == 3


def test_a_sensor_reading_nothing_gives_no_mass_and_is_refused_by_source() -> None:
    # all-zero hold means (a sensor that sends zeros): the linear solve gives m = 0 exactly
    R = _orientations(5)
    with pytest.raises(EstimationError) as err:
        fit_static(_holds(np.zeros((5, 6)), R, source="zeros.csv"), [_mount()])
    assert str(err.value) == "zeros.csv: the static fit's mass is zero or not finite"
    with pytest.raises(EstimationError, match=r"^holds: the static fit's mass is zero"):
        fit_static(_holds(np.zeros((5, 6)), R), [_mount()])
    # a mass of exactly 1 kg is a mass
    assert fit_static(_holds(_readings(R, m=1.0), R), [_mount()]).mass_kg == pytest.approx(1.0)


def test_a_segment_includes_the_samples_on_its_bounds() -> None:
    # holds_from_recording gives hold_means detect_holds' bounds, pose stamps themselves when
    # trim_s = 0: the first and last sample belong to the hold (pose and F/T on one clock)
    t = np.arange(0, 2.0, 0.01)
    stamps = (t * 1e9).astype(np.int64) + 10**18
    rng = np.random.default_rng(9)
    vals = rng.normal(size=(len(t), 6))
    pos = rng.normal(size=(len(t), 3))
    pose = Stream(stamps, np.hstack([pos, np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))]), "pose",
                  POSE_COLUMNS)  # fmt: skip
    ft = Stream(stamps.copy(), vals, "wrench", WRENCH_COLUMNS)
    tp = (stamps - stamps[0]) * 1e-9
    i, j = 37, 121
    h = hold_means(pose, {"ft": ft}, [(float(tp[i]), float(tp[j]))])
    assert h.n_samples.tolist() == [j - i + 1]
    np.testing.assert_allclose(h.wrench[0, 0], vals[i : j + 1].mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(h.p_w_r[0], pos[i : j + 1].mean(axis=0), rtol=1e-12)
    # two samples have a standard deviation, one has none (and no warning)
    two = hold_means(pose, {"ft": ft}, [(float(tp[i]), float(tp[i + 1]))])
    np.testing.assert_allclose(two.wrench_std[0, 0], vals[i : i + 2].std(axis=0, ddof=1))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = hold_means(pose, {"ft": ft}, [(float(tp[i]), float(tp[i]))])
    assert np.all(np.isnan(one.wrench_std))
    np.testing.assert_array_equal(one.wrench[0, 0], vals[i])


def test_the_problem_takes_a_unit_gravity_direction_and_the_sensor_as_it_is() -> None:
    R = _orientations(4)
    h = _holds(_readings(R), R, n=[0, 3, 5, 8])
    pr = S._problem(h, [_mount(-1)], [0.0, 0.0, -2.0])
    np.testing.assert_allclose(pr.u_w, [0.0, 0.0, -1.0], rtol=0, atol=0)
    np.testing.assert_array_equal(pr.weight, [1.0, 3.0, 5.0, 8.0])
    np.testing.assert_array_equal(pr.G, np.transpose(R, (0, 2, 1)))
    np.testing.assert_array_equal(pr.w, h.wrench[:, 0])
    assert pr.sign == -1
    assert pr.single
    np.testing.assert_array_equal(pr.R_r_s0, R_S)
    np.testing.assert_array_equal(pr.p_r_s, P_S)
    np.testing.assert_array_equal(S._problem(h, [_mount()]).u_w, [0.0, 0.0, -1.0])


# ------------------------------------------ Phase C: written after the held-out sample of 100
# (tools/mutation_2026-12-25_static.md; the figure after them is biased)


def test_the_cube_candidates_are_its_faces_edges_and_corners() -> None:
    # _candidates__mutmut_17: the 26 directions of the non-zero vectors of {-1, 0, 1}³
    from itertools import product

    want = {
        tuple(np.round(np.array(v) / np.linalg.norm(v), 12))
        for v in product((-1, 0, 1), repeat=3)
        if any(v)
    }
    got = {tuple(np.round(c, 12)) for c in S._candidates()}
    assert got == want
    assert len(want) == 26


def test_the_several_sensors_warning_is_its_whole_text() -> None:
    # _result__mutmut_175
    R = _orientations(3)
    w = _readings(R)
    two = HoldSet(
        R_w_r=R,
        p_w_r=np.zeros((3, 3)),
        wrench=np.stack([w, w], axis=1),
        wrench_std=np.full((3, 2, 6), np.nan),
        n_samples=np.ones(3, dtype=np.int64),
        t_start_s=np.zeros(3),
        t_stop_s=np.zeros(3),
        sensors=("a", "b"),
    )
    mounts = [SensorMount("a", 1, np.eye(3), np.zeros(3)), SensorMount("b", 1, R_S, P_S)]
    fit = fit_static(two, mounts)
    assert fit.warnings[-1] == (
        "several sensors: only their combined offset in r is identifiable (bias in r)"
    )


def test_the_still_mask_keeps_a_rate_equal_to_its_threshold() -> None:
    # still_mask__mutmut_28: the rate's threshold is inclusive, as the speed's
    t = np.arange(0, 2.0, 0.125)
    q = Rotation.from_rotvec(np.outer(0.2 * t, [0.0, 0.0, 1.0])).as_quat()
    st = HoldSettings(window_s=0.5, max_speed_m_s=0.01, max_rate_rad_s=1.0)
    _speed, rate = S._windowed_rates(t, np.zeros((len(t), 3)), Rotation.from_quat(q), 0.5)
    top = float(np.max(rate))
    at = S.still_mask(t, np.zeros((len(t), 3)), q, replace_settings(st, max_rate_rad_s=top))
    assert np.all(at)
    assert top == pytest.approx(0.2, rel=1e-9)


def test_a_hold_set_names_a_misshapen_orientation_array() -> None:
    # HoldSet.__post_init____mutmut_4
    R = _orientations(4)
    with pytest.raises(RecordingError, match=r"^holds: R_w_r has shape \(4, 3, 4\), expected"):
        _holds(_readings(R), np.concatenate([R, np.zeros((4, 3, 1))], axis=2))
