"""Tests that kill the surviving mutants of estimation/diagnosis.py
(issue 24, tools/mutation_2026-12-24.md).

The helpers are checked against independent computations; the static diagnosis on exact
hold sets made by the forward model of test_static_mutants (milliseconds a fit).
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig
from phri_analysis.errors import ConfigError
from phri_analysis.estimation import diagnosis as D
from phri_analysis.estimation.diagnosis import (
    AXIS_ROTATIONS,
    Diagnosis,
    DiagnosisSettings,
    PoseJump,
    Suggestion,
    channel_sigma,
    diagnose_static,
    diagnosis_settings,
    jump_mask,
    pose_jumps,
    sensor_snippet,
)
from phri_analysis.estimation.static import SensorMount, fit_static
from phri_analysis.simulate.setups import wrist_config

sys.path.insert(0, str(Path(__file__).parent))
from test_static_mutants import (
    BIAS,
    P_S,
    R_S,
    M,
    _holds,
    _orientations,
    _readings,
)

WRIST = wrist_config()


# --------------------------------------------------------------------------- settings


@pytest.mark.parametrize("bad", [0, -1.0, float("inf"), float("nan"), True, "3"])
def test_every_diagnosis_setting_must_be_a_positive_number(bad: object) -> None:
    for f in ("residual_ratio", "max_com_m", "clock_search_s"):
        with pytest.raises(ConfigError, match=f"diagnosis\\] {f}: expected a positive number"):
            DiagnosisSettings(**{f: bad})  # type: ignore[arg-type]


def test_diagnosis_settings_are_floats_read_from_the_config() -> None:
    s = DiagnosisSettings(residual_ratio=4, max_com_m=2)
    assert s.residual_ratio == 4.0
    assert isinstance(s.residual_ratio, float)
    assert isinstance(s.max_com_m, float)
    d = DiagnosisSettings()
    assert (d.residual_ratio, d.max_com_m, d.max_pose_speed_m_s, d.max_pose_rate_rad_s) == (
        3.0,
        1.5,
        4.0,
        12.0,
    )
    assert (d.jump_margin_s, d.clock_search_s, d.min_clock_offset_s) == (0.3, 1.0, 0.05)
    assert diagnosis_settings(None) == d
    data = WRIST.to_dict()
    data["diagnosis"] = {"residual_ratio": 5.0}
    assert diagnosis_settings(TrialConfig.from_mapping(data)).residual_ratio == 5.0
    data["diagnosis"] = {"residual": 5.0}
    with pytest.raises(ConfigError, match="residual"):
        diagnosis_settings(TrialConfig.from_mapping(data))


# --------------------------------------------------------------------------- records


def test_suggestion_and_diagnosis_exports() -> None:
    s = Suggestion("sign", "ft", "text", 1.25, "[x]\na = 1", 1.1)
    assert s.to_dict() == {
        "kind": "sign",
        "sensor": "ft",
        "text": "text",
        "residual_ratio": 1.25,
        "snippet": "[x]\na = 1",
        "mass_kg": 1.1,
    }
    assert Suggestion("sign", None, "t", math.inf, "").to_dict()["residual_ratio"] is None
    assert Suggestion("sign", None, "t", 2.0, "").mass_kg is None
    tare = Suggestion("tared", "ft", "t", 1.0, "")
    d = Diagnosis(1.5, 3.0, (), (tare,), ("a note",))
    assert d.trusted  # a tare is informational
    assert d.to_dict() == {
        "trusted": True,
        "residual_ratio": 1.5,
        "threshold": 3.0,
        "problems": [],
        "notes": ["a note"],
    }
    assert d.to_list() == [tare.to_dict()]
    assert not Diagnosis(1.5, 3.0, (), (s,)).trusted
    bad = Diagnosis(math.nan, 3.0, ("p",), ())
    assert not bad.trusted
    assert bad.to_dict()["residual_ratio"] is None
    assert bad.to_dict()["problems"] == ["p"]
    assert Diagnosis(1.0, 3.0, (), ()).notes == ()


# --------------------------------------------------------------------------- helpers


def test_the_24_axis_rotations_are_every_proper_signed_permutation() -> None:
    Rs = np.array(AXIS_ROTATIONS)
    assert len({tuple(R.ravel()) for R in Rs}) == 24
    np.testing.assert_array_equal(Rs[0], np.eye(3))
    for R in Rs:
        np.testing.assert_allclose(R @ R.T, np.eye(3))
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert sorted(np.abs(R).ravel().tolist()) == [0.0] * 6 + [1.0] * 3
    traces = [float(np.trace(R)) for R in Rs]
    assert traces == sorted(traces, reverse=True)
    # the 9 of trace -1 (180°), 6 of 1 (90° about an axis), 8 of 0 (120°), 1 of 3
    assert sorted(traces).count(-1.0) == 9
    assert sorted(traces).count(1.0) == 6
    assert sorted(traces).count(0.0) == 8


def test_channel_sigma_of_one_and_of_two_sensors() -> None:
    m1 = SensorMount("a", 1, R_S, P_S)
    np.testing.assert_array_equal(channel_sigma([m1], 0.2, 0.01), [0.2] * 3 + [0.01] * 3)
    np.testing.assert_array_equal(channel_sigma([m1], 0.0, -1.0), np.ones(6))
    R2 = Rotation.from_euler("y", 50, degrees=True).as_matrix()
    m2 = SensorMount("b", -1, R2, np.array([0.1, -0.2, 0.3]))
    # Monte Carlo of the summed wrench in r from independent noise of each sensor
    rng = np.random.default_rng(0)
    n = 40_000
    tot = np.zeros((n, 6))
    for m in (m1, m2):
        e = rng.normal(size=(n, 6)) * ([0.2] * 3 + [0.01] * 3)
        f = e[:, :3] @ m.R_r_s.T
        tot += np.hstack([f, e[:, 3:] @ m.R_r_s.T + np.cross(m.p_r_s, f)])
    np.testing.assert_allclose(channel_sigma([m1, m2], 0.2, 0.01), tot.std(axis=0), rtol=0.02)


def test_pose_jumps_and_their_mask() -> None:
    st = DiagnosisSettings()
    t = np.arange(0, 1.0, 0.01)
    p = np.zeros((100, 3))
    p[40:, 0] = 0.05  # 5 cm in 10 ms: 5 m/s > 4
    ang = np.zeros(100)
    ang[70:] = 0.2  # 0.2 rad in 10 ms: 20 rad/s > 12
    q = Rotation.from_rotvec(np.outer(ang, [0, 0, 1.0])).as_quat()
    jumps = pose_jumps(t, p, q, st)
    assert [j.t_s for j in jumps] == [pytest.approx(0.40), pytest.approx(0.70)]
    assert jumps[0].step_m == pytest.approx(0.05)
    assert jumps[0].step_deg == pytest.approx(0.0, abs=1e-9)
    assert jumps[1].step_deg == pytest.approx(np.degrees(0.2))
    # just below both limits: no jump
    p2 = np.zeros((100, 3))
    p2[40:, 0] = 0.039
    q2 = Rotation.from_rotvec(np.outer(np.where(t >= 0.7, 0.119, 0), [0, 0, 1.0])).as_quat()
    assert pose_jumps(t, p2, q2, st) == ()
    assert pose_jumps(t[:1], p[:1], q[:1], st) == ()
    keep = jump_mask(t, jumps, 0.055)
    far = (np.abs(t - 0.4) > 0.055) & (np.abs(t - 0.7) > 0.055)
    np.testing.assert_array_equal(keep, far)
    assert jump_mask(t, (), 0.05).all()


def test_the_jump_text_shows_five_jumps_and_counts_the_rest() -> None:
    jumps = [PoseJump(float(i), 0.012 * (i + 1), 1.5 * i) for i in range(7)]
    text = D._jump_text(jumps)
    assert text.startswith("the pose jumps 7 time(s), faster than a robot moves: at ")
    assert "0.000 s (1.2 cm, 0.0°), 1.000 s (2.4 cm, 1.5°)" in text
    assert "4.000 s (6.0 cm, 6.0°) and 2 more" in text
    assert "5.000 s" not in text
    five = D._jump_text(jumps[:5])
    assert five.endswith("4.000 s (6.0 cm, 6.0°)")  # nothing after the fifth


def test_toml_lists_and_rotation_words() -> None:
    assert D._toml_list([1.0, -0.5, 1234567.0, 1e-7]) == "[1, -0.5, 1.23457e+06, 1e-07]"
    assert D._toml_list(np.eye(2)) == "[1, 0, 0, 1]"
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    assert D._rotation_words(rz) == "90° about +z"
    assert D._rotation_words(rz.T) == "90° about -z"
    rx = Rotation.from_euler("x", -180 + 1e-9, degrees=True).as_matrix()
    assert D._rotation_words(rx) in ("180° about -x", "180° about +x")
    odd = Rotation.from_rotvec(np.radians(40) * np.array([0.6, 0.0, 0.8])).as_matrix()
    assert D._rotation_words(odd) == "40° about [+0.60, +0.00, +0.80]"


def test_ranking_groups_ratios_within_ten_percent_and_prefers_the_simpler() -> None:
    def s(kind: str, r: float) -> Suggestion:
        return Suggestion(kind, None, kind, r, "")

    ranked = D._rank([s("rotation", 1.0), s("sign", 1.02), s("gravity", 0.5), s("x", 1.0)])
    assert [r.kind for r in ranked] == ["gravity", "sign", "rotation", "x"]
    # 1.0 and 1.3 are three 10 % steps apart: the better ratio first, whatever the kind
    assert [r.kind for r in D._rank([s("sign", 1.3), s("clock_offset", 1.0)])] == [
        "clock_offset",
        "sign",
    ]
    last = D._rank([s("pose_jumps", math.nan), s("clock_offset", 50.0), s("sign", 0.0)])
    assert [r.kind for r in last] == ["clock_offset", "sign", "pose_jumps"]


def test_nearest_axis_rotation_and_axis() -> None:
    Q = Rotation.from_euler("xyz", [91.0, 0.5, -1.0], degrees=True).as_matrix()
    A, ang = D._nearest_axis_rotation(Q)
    np.testing.assert_array_equal(A, np.round(Rotation.from_euler("x", 90, True).as_matrix()))
    assert ang == pytest.approx(np.degrees(Rotation.from_matrix(A.T @ Q).magnitude()))
    a, ang2 = D._nearest_axis(np.array([0.1, -0.99, 0.1]) / np.linalg.norm([0.1, -0.99, 0.1]))
    np.testing.assert_array_equal(a, [0, -1.0, 0])
    assert ang2 == pytest.approx(np.degrees(np.arccos(0.99 / np.linalg.norm([0.1, 0.99, 0.1]))))


def test_the_physical_checks_of_a_parameter_vector() -> None:
    st = DiagnosisSettings(max_com_m=0.5)
    assert D._physical_theta(np.array([1.0, 0.2, 0.2, 0.2, *[0.0] * 6]), st) == []
    assert D._physical_theta(np.array([0.0, *[0.0] * 9]), st) == ["the mass 0 kg is not positive"]
    far = D._physical_theta(np.array([2.0, 1.2, 1.6, 0.0, *[0.0] * 6]), st)
    assert far == ["the CoM lies 1000 mm from r's origin, beyond [diagnosis] max_com_m = 0.5 m"]
    # 0.5 m exactly is allowed (h / m = (0.3, 0.4, 0))
    assert D._physical_theta(np.array([2.0, 0.6, 0.8, 0.0, *[0.0] * 6]), st) == []
    assert D._physical_theta(np.array([-1.0, *[0.0] * 9]), st) == [
        "the mass -1 kg is not positive"
    ]


def test_sensor_frames_round_trip() -> None:
    m = SensorMount("b", 1, R_S, P_S)
    rng = np.random.default_rng(2)
    w_s = rng.normal(size=(5, 6))
    u_r = D._to_r(w_s, m)
    f = w_s[:, :3] @ R_S.T
    np.testing.assert_allclose(u_r[:, :3], f)
    np.testing.assert_allclose(u_r[:, 3:], w_s[:, 3:] @ R_S.T + np.cross(P_S, f))
    np.testing.assert_allclose(D._to_sensor(u_r, m), w_s, atol=1e-12)
    tot = D._total({"a": np.ones((2, 6)), "b": 2 * np.ones((2, 6))})
    np.testing.assert_array_equal(tot, 3 * np.ones((2, 6)))


def test_the_series_solver_is_least_squares_with_offsets() -> None:
    rng = np.random.default_rng(3)
    Phi = rng.normal(size=(40, 6, 10))
    theta = rng.normal(size=10)
    off = rng.normal(size=6)
    sigma = np.array([0.5] * 3 + [0.02] * 3)
    y = np.einsum("nij,j->ni", Phi, theta) + off
    r, th = D._fit_series(Phi, y, sigma, offsets=True)
    assert r == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(th, theta, rtol=1e-8)
    r0, th0 = D._fit_series(Phi, y, sigma, offsets=False)
    A = (Phi / sigma[None, :, None]).reshape(-1, 10)
    b = (y / sigma).ravel()
    want, *_ = np.linalg.lstsq(A, b, rcond=None)
    np.testing.assert_allclose(th0, want, rtol=1e-8)
    assert r0 == pytest.approx(float(np.sqrt(np.mean((b - A @ want) ** 2))), rel=1e-9)


# --------------------------------------------------------------------------- snippets


def test_the_sensor_snippet_of_a_declared_sensor() -> None:
    (s,) = WRIST.ft_sensors
    m = SensorMount(
        s.name,
        int(s.sign),
        Rotation.from_quat(s.array("q_r_s_xyzw")).as_matrix(),
        s.array("p_r_s_m"),
    )
    Q = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    snip = sensor_snippet(WRIST, m, sign=-1, Q=Q)
    import tomllib

    t = tomllib.loads(snip)["ft_sensors"][s.name]
    assert t["sign"] == -1
    assert t["topic"] == s.topic
    np.testing.assert_allclose(t["p_r_s_m"], s.array("p_r_s_m"), atol=1e-6)
    R_new = Rotation.from_quat(t["q_r_s_xyzw"]).as_matrix()
    np.testing.assert_allclose(R_new, m.R_r_s @ Q, atol=1e-5)
    same = tomllib.loads(sensor_snippet(WRIST, m))["ft_sensors"][s.name]
    assert same["sign"] == s.sign
    np.testing.assert_allclose(
        Rotation.from_quat(same["q_r_s_xyzw"]).as_matrix(), m.R_r_s, atol=1e-5
    )


# --------------------------------------------------------------------------- static


def _mount(sign: int = 1, R: np.ndarray = R_S) -> SensorMount:
    # the wrist setup's sensor, its configured mounting replaced
    return SensorMount("ft_wrist", sign, R, P_S)


def _cfg() -> TrialConfig:
    data = WRIST.to_dict()
    data["ft_sensors"]["ft_wrist"]["q_r_s_xyzw"] = list(Rotation.from_matrix(R_S).as_quat())
    data["ft_sensors"]["ft_wrist"]["p_r_s_m"] = list(P_S)
    return TrialConfig.from_mapping(data)


def _noisy(R: np.ndarray, seed: int = 0, **kw: object) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sig = np.array([WRIST.sensors.force_sigma_n] * 3 + [WRIST.sensors.torque_sigma_nm] * 3)
    return _readings(R, **kw) + rng.normal(size=(len(R), 6)) * sig / 10.0  # type: ignore[arg-type]


def test_a_clean_set_is_trusted_with_no_suggestion() -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    h = _holds(_noisy(R), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert d.trusted
    assert d.problems == ()
    assert d.suggestions == ()
    assert d.threshold == 3.0
    assert d.residual_ratio == pytest.approx(fit.residual_ratio)


def test_a_tared_sensor_is_noted_within_ten_percent_of_the_weight() -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    # tared in hold 3: the bias is the load there, sign · (-m g_s,3)
    g_s3 = R_S.T @ R[3].T @ [0, 0, -9.81]
    for scale, noted in ((1.0, True), (1.09, True), (0.91, True), (1.12, False), (0.88, False)):
        b = BIAS.copy()
        b[:3] = scale * M * g_s3
        h = _holds(_noisy(R, bias=b), R, n=100)
        fit = fit_static(h, [_mount()], config=cfg)
        d = diagnose_static(h, fit, [_mount()], cfg)
        kinds = [s.kind for s in d.suggestions]
        assert kinds == (["tared"] if noted else []), scale
        if noted:
            (s,) = d.suggestions
            assert "nearest pose: hold 3" in s.text
            assert s.sensor == "ft_wrist"
            assert s.mass_kg == pytest.approx(fit.mass_kg)
            assert s.snippet.startswith("[calibration]\nbias_ft_wrist = [")
            assert d.trusted


def test_a_sign_error_is_found_and_its_fix_explains_the_data() -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    h = _holds(_noisy(R, sign=-1), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert not d.trusted
    # a flipped sign is a negated mass to the linear model: the fit is unphysical
    assert d.problems == (f"the mass {fit.mass_kg:.4g} kg is not positive",)
    assert fit.mass_kg == pytest.approx(-M, rel=1e-3)
    top = d.suggestions[0]
    assert top.kind == "sign"
    assert top.text == "ft_wrist reports the reaction: its sign is -1, not 1"
    assert top.residual_ratio < 3.0
    assert top.mass_kg == pytest.approx(M, rel=1e-3)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_a_sign_flipped_and_rotated_mounting_is_found(axis: str) -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    Q = Rotation.from_euler(axis, 90, degrees=True).as_matrix()
    h = _holds(_noisy(R, sign=-1, R_r_s=R_S @ Q), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    top = d.suggestions[0]
    assert top.kind == "rotation"
    assert "its sign is -1" in top.text
    assert f"90° about +{axis}" in top.text
    assert top.mass_kg == pytest.approx(M, rel=1e-3)


@pytest.mark.parametrize("g", [(9.81, 0.0, 0.0), (0.0, 9.81, 0.0), (0.0, 0.0, 9.81)])
def test_gravity_along_another_axis_is_found(g: tuple[float, float, float]) -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    h = _holds(_noisy(R, g_w=np.array(g)), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    top = d.suggestions[0]
    if g[2] > 0:  # gravity opposite to the configured -z is the sign (the same model)
        assert top.kind == "sign"
    else:
        assert top.kind == "gravity"
        assert top.sensor is None
        assert top.snippet == f"[static]\ngravity_w = {D._toml_list(np.array(g) / 9.81)}"
    assert top.mass_kg == pytest.approx(M, rel=1e-3)


def test_an_unphysical_fit_is_a_problem() -> None:
    cfg = _cfg()
    R = _orientations(9, 1)
    h = _holds(_noisy(R, m=-0.5), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert f"the mass {fit.mass_kg:.4g} kg is not positive" in d.problems
    assert not d.trusted
    data = cfg.to_dict()
    data["diagnosis"] = {"max_com_m": 0.01}
    tight = TrialConfig.from_mapping(data)
    h2 = _holds(_noisy(R), R, n=100)
    f2 = fit_static(h2, [_mount()], config=tight)
    d2 = diagnose_static(h2, f2, [_mount()], tight)
    want = (
        f"the CoM lies {1000 * np.linalg.norm(f2.com_r_m):.0f} mm from r's origin, beyond "
        "[diagnosis] max_com_m = 0.01 m"
    )
    assert d2.problems == (want,)


def test_two_sensors_one_mounted_90_degrees_off_is_a_rotation_suggestion() -> None:
    # _static_candidates__mutmut_116: with several sensors the axis-aligned mountings are
    # tried one sensor at a time, offered as kind "rotation"
    from phri_analysis.config import paper_setup
    from phri_analysis.estimation.static import HoldSet, sensor_mounts

    cfg = paper_setup()
    mounts = sensor_mounts(cfg, ("ft_robot", "ft_human"))
    a, b = mounts
    Q = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    R = _orientations(10, 4)
    # the robot sensor carries the payload, mounted R_r_s Q; the human sensor reads zero
    g_s = np.array([(a.R_r_s @ Q).T @ Rk.T @ [0, 0, -9.81] for Rk in R])
    c_s = np.array([0.01, 0.02, 0.05])
    w_a = np.hstack([a.sign * (-M * g_s), a.sign * np.cross(g_s, M * c_s)])
    rng = np.random.default_rng(5)
    sig = np.array([cfg.sensors.force_sigma_n] * 3 + [cfg.sensors.torque_sigma_nm] * 3)
    wr = np.stack([w_a, np.zeros_like(w_a)], axis=1) + rng.normal(size=(10, 2, 6)) * sig / 20
    h = HoldSet(
        R_w_r=R,
        p_w_r=np.zeros((10, 3)),
        wrench=wr,
        wrench_std=np.full((10, 2, 6), np.nan),
        n_samples=np.full(10, 100, dtype=np.int64),
        t_start_s=np.zeros(10),
        t_stop_s=np.zeros(10),
        sensors=("ft_robot", "ft_human"),
    )
    fit = fit_static(h, mounts, config=cfg)
    d = diagnose_static(h, fit, mounts, cfg)
    assert not d.trusted
    top = d.suggestions[0]
    assert top.kind == "rotation"
    assert top.sensor == "ft_robot"
    assert top.text == "ft_robot is mounted 90° about +y off the configured frame"
    assert top.mass_kg == pytest.approx(M, rel=1e-3)
    assert b.name == "ft_human"


def test_the_static_clock_offset_with_a_wrench_rate_that_changes() -> None:
    # static_clock_offset__mutmut_121: the wrench's windowed means divide the sums by
    # the sample counts; a stream whose rate drops to a quarter halfway needs it
    from phri_analysis.simulate.static import StaticSetOptions, simulate_static_set

    sim = simulate_static_set(
        rng=np.random.default_rng(14), options=StaticSetOptions(clock_offset_s=0.2)
    )
    rec = sim.recording
    w = rec["ft_wrist"]
    n = len(w)
    keep = np.r_[np.arange(n // 2), np.arange(n // 2, n, 4)]
    thin = w.with_values(values=w.values[keep], stamp_ns=w.stamp_ns[keep])
    rec2 = rec.with_streams(ft_wrist=thin)
    assert D.static_clock_offset(rec, "ft_wrist") == pytest.approx(0.2, abs=0.02)
    assert D.static_clock_offset(rec2, "ft_wrist") == pytest.approx(0.2, abs=0.02)


def test_an_outlier_hold_gets_a_note_with_the_fit_without_it() -> None:
    # diagnose_static__mutmut_51/_53/_65: the refit without the outlier holds, in a note
    cfg = _cfg()
    R = _orientations(12, 1)
    w = _noisy(R)
    w[7, :3] += [0.2, -0.2, 0.1]
    h = _holds(w, R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    assert fit.outliers == (7,)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert d.problems == ()
    keep = np.arange(12) != 7
    f2 = fit_static(_holds(w[keep], R[keep], n=100), [_mount()], config=cfg)
    assert d.notes == (
        f"without the outlier hold(s) 7: mass {f2.mass_kg:.4f} kg, "
        f"residual ratio {f2.residual_ratio:.3g}",
    )


def test_the_static_clock_offset_between_grid_lags() -> None:
    # static_clock_offset__mutmut_142/_213/_218: the windows either side of a grid point
    # and the parabolic refinement of the peak (0.205 s: half-way between two lags)
    from phri_analysis.simulate.static import StaticSetOptions, simulate_static_set

    sim = simulate_static_set(
        rng=np.random.default_rng(14), options=StaticSetOptions(clock_offset_s=0.205)
    )
    assert D.static_clock_offset(sim.recording, "ft_wrist") == pytest.approx(0.205, abs=0.0065)


def test_the_axis_rotations_built_by_the_function_are_proper_rotations() -> None:
    # _axis_rotations__mutmut_11 (signs ±1 → 1, −2): AXIS_ROTATIONS is built at import,
    # so mutmut sees no test calling the function; call it
    Rs = D._axis_rotations()
    assert len({tuple(R.ravel()) for R in Rs}) == 24
    for R in Rs:
        np.testing.assert_array_equal(R @ R.T, np.eye(3))
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_the_series_solver_scales_each_column_before_its_rank_cut() -> None:
    # _Solver.__init__ mutmut_37 (one scale for all columns): with a column 1e11 times
    # the others, a single scale puts every other singular value below the 1e-10 rank
    # cut, and their parameters come out 0; per-column scaling recovers all of them
    rng = np.random.default_rng(5)
    Phi = rng.normal(size=(40, 6, 10))
    Phi[:, :, 9] *= 1e11
    theta = rng.normal(size=10)
    sigma = np.ones(6)
    y = np.einsum("nij,j->ni", Phi, theta)
    _, th = D._fit_series(Phi, y, sigma, offsets=False)
    A = Phi.reshape(-1, 10)
    s = np.linalg.norm(A, axis=0)
    want, *_ = np.linalg.lstsq(A / s, y.ravel(), rcond=None)
    # y carries the other columns at 1e-11 of its size: they come out to ~1e-5
    np.testing.assert_allclose(th, want / s, rtol=1e-3)
    np.testing.assert_allclose(th, theta, rtol=1e-3)


# --------------------------------------------------------------------------- time series
# Exact synthetic signals (no preprocessing): smooth analytic kinematics, the wrench
# Φ θ shared by the paper's two sensors (the human pushing a few N at the handle, the
# robot sensor the rest), seeded noise at 0.3 σ on the robot sensor.  The diagnosis gets
# a stand-in estimate (an OLS of the signals as given) and a preprocess_fn stub, so a
# test costs well under a second, and every figure it checks is recomputed here with
# numpy's lstsq.

PAPER = TrialConfig()
DT = 0.01
N_SER = 900
#: [m, h (3), I about r (6)]: 1.2 kg, CoM (20, -10, 50) mm
THETA = np.array([1.2, 0.024, -0.012, 0.06, 0.03, 0.001, 0.0005, 0.035, 0.0008, 0.028])
MOUNTS = {m.name: m for m in D._mounts(PAPER, ("ft_robot", "ft_human"))}
SIG2 = channel_sigma(list(MOUNTS.values()), 0.15, 0.008)


def _kin(t: np.ndarray) -> dict[str, np.ndarray]:
    """Analytic kinematics of r (smooth, well below the robot's limits)."""
    rv = np.stack([0.5 * np.sin(1.1 * t), 0.4 * np.sin(0.7 * t + 1.0), 0.3 * np.sin(1.7 * t)], 1)
    rot = Rotation.from_rotvec(rv)

    def sines(c: float) -> np.ndarray:
        return np.stack(
            [
                c * np.sin(2.1 * t) + 0.3 * c * np.sin(5.3 * t + 1.0),
                c * np.sin(1.7 * t + 0.4) + 0.2 * c * np.sin(6.1 * t),
                c * np.sin(2.9 * t + 2.0) + 0.25 * c * np.sin(4.3 * t + 0.3),
            ],
            1,
        )

    return {
        "a": sines(1.5)[:, [2, 0, 1]],
        "g": rot.inv().apply([0.0, 0.0, -9.81]),
        "omega": sines(0.8),
        "omega_dot": sines(2.0)[:, [1, 2, 0]],
        "p": np.stack([0.1 * np.sin(0.9 * t), 0.05 * np.cos(1.3 * t), 0.02 * np.sin(t)], 1),
        "q": rot.as_quat(),
    }


def _human(t: np.ndarray) -> np.ndarray:
    """The human's wrench in r: a force of a few N at the handle (not in Φ's span)."""
    f = np.stack([3 * np.sin(2.3 * t + 0.2), 2 * np.sin(3.7 * t), 2.5 * np.cos(1.9 * t) + 1.0], 1)
    return np.hstack([f, np.cross(MOUNTS["ft_human"].p_r_s, f)])


def _phi(k: dict[str, np.ndarray]) -> np.ndarray:
    from phri_analysis.dynamics import regressor

    return regressor(k["a"], k["g"], k["omega"], k["omega_dot"])


def _series(
    u_robot: np.ndarray | None = None,
    u_human: np.ndarray | None = None,
    *,
    k: dict[str, np.ndarray] | None = None,
    log: object = None,
) -> object:
    from phri_analysis.preprocess.signals import ProcessingLog, TrialSignals

    t = np.arange(N_SER) * DT
    k = _kin(t) if k is None else k
    Phi = _phi(k)
    if u_human is None:
        u_human = _human(t)
    if u_robot is None:
        noise = np.random.default_rng(7).normal(size=(N_SER, 6)) * 0.3 * SIG2
        u_robot = Phi @ THETA - u_human + noise
    z = np.zeros((N_SER, 3))
    return TrialSignals(
        t_s=t,
        y=u_robot + u_human,
        a=k["a"],
        g=k["g"],
        omega=k["omega"],
        omega_dot=k["omega_dot"],
        u_robot_r=u_robot,
        u_human_r=u_human,
        f_human_w=z,
        f_human_sensor=z,
        p_w_r=k["p"],
        q_w_r_xyzw=k["q"],
        log=ProcessingLog(mode="smoothed") if log is None else log,  # type: ignore[arg-type]
    )


def _good() -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(u_robot, u_human, kinematics) of the correct trial."""
    s = _series()
    return s.u_robot_r, s.u_human_r, _kin(s.t_s)  # type: ignore[attr-defined]


def _ols(
    Phi: np.ndarray, y: np.ndarray, sigma: np.ndarray = SIG2, offsets: bool = False
) -> tuple[float, np.ndarray, np.ndarray]:
    """(residual ratio, θ, per-channel residual RMS), by lstsq on the σ-scaled stack."""
    n = len(Phi)
    A = np.concatenate([Phi, np.broadcast_to(np.eye(6), (n, 6, 6))], axis=2) if offsets else Phi
    A = (A / sigma[None, :, None]).reshape(6 * n, -1)
    b = (y / sigma).reshape(-1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    r = (b - A @ sol).reshape(n, 6)
    return float(np.sqrt(np.mean(r**2))), sol[:10], np.sqrt(np.mean((r * sigma) ** 2, axis=0))


def _estimate(sig: object, offsets: bool = False, consistent: bool = True) -> object:
    from types import SimpleNamespace

    _r, th, rms = _ols(sig.regressor(), sig.y, offsets=offsets)  # type: ignore[attr-defined]
    return SimpleNamespace(
        theta=th,
        residual_rms=rms,
        offsets=np.zeros(6) if offsets else None,
        physically_consistent=consistent,
        consistency=SimpleNamespace(failures=("J_xx < 0", "m c off the hull")),
    )


def _recording(names: tuple[str, ...] = ("ft_robot", "ft_human")) -> object:
    from phri_analysis.recording import Recording, Stream

    t = np.arange(N_SER) * DT
    k = _kin(t)
    ns = (t * 1e9).astype(np.int64)
    wcols = ("fx", "fy", "fz", "tx", "ty", "tz")
    streams = {n: Stream(ns, np.zeros((N_SER, 6)), "wrench", wcols) for n in names}
    pose = np.hstack([k["p"], k["q"]])
    streams["robot_pose"] = Stream(ns, pose, "pose", ("x", "y", "z", "qx", "qy", "qz", "qw"))
    return Recording(streams)


def _no_inversion(rec: object, cfg: object) -> object:
    from phri_analysis.errors import PreprocessError

    raise PreprocessError("not this test's subject")


def _diagnose(
    sig: object, est: object = None, cfg: TrialConfig = PAPER, **kw: object
) -> Diagnosis:
    kw.setdefault("preprocess_fn", _no_inversion)
    rec = kw.pop("recording", None) or _recording()
    return D.diagnose_trial(rec, sig, est or _estimate(sig), cfg, **kw)  # type: ignore[arg-type]


def _by_kind(d: Diagnosis) -> dict[tuple[str, str | None], Suggestion]:
    return {(s.kind, s.sensor): s for s in d.suggestions}


def test_a_correct_synthetic_trial_is_trusted_with_its_ratio() -> None:
    sig = _series()
    est = _estimate(sig)
    d = _diagnose(sig, est)
    want, _th, _rms = _ols(sig.regressor(), sig.y)  # type: ignore[attr-defined]
    assert d.residual_ratio == pytest.approx(want, rel=1e-9)
    assert 0.2 < d.residual_ratio < 0.4  # the planted 0.3 σ on the robot sensor
    assert (d.threshold, d.problems, d.suggestions, d.notes) == (3.0, (), (), ())
    assert d.trusted


def test_a_fitting_but_inconsistent_estimate_gets_the_note() -> None:
    sig = _series()
    d = _diagnose(sig, _estimate(sig, consistent=False))
    assert d.trusted
    assert d.notes == (
        "the estimate is not physically consistent (J_xx < 0; m c off the hull) although "
        "the model fits: noise on a body near the bound; --method consistent enforces it",
    )


def _misfit_problem(d: Diagnosis) -> str:
    return (
        f"the residual is {d.residual_ratio:.3g}× the configured sensor noise (threshold 3): "
        "the model does not fit the data"
    )


@pytest.mark.parametrize("sensor", ["ft_human", "ft_robot"])
@pytest.mark.parametrize("max_rows", [3000, 300])
def test_a_flipped_sensor_is_the_sign_suggestion_with_its_refit(
    max_rows: int, sensor: str
) -> None:
    u_r, u_h, _k = _good()
    sig = _series(u_r, -u_h) if sensor == "ft_human" else _series(-u_r, u_h)
    d = _diagnose(sig, max_rows=max_rows)
    assert d.residual_ratio > 10
    assert d.problems[0] == _misfit_problem(d)
    assert not d.trusted
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("sign", sensor)
    assert top.text == f"{sensor} reports the reaction: its sign is -1, not 1"
    key = "human_sign" if sensor == "ft_human" else "robot_sign"
    assert top.snippet == f"[sensors]\n{key} = -1"
    step = max(1, N_SER // max_rows)  # the candidates' fits use every step-th sample
    r, th, _ = _ols(sig.regressor()[::step], (u_r + u_h)[::step])  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)
    assert top.mass_kg == pytest.approx(THETA[0], rel=1e-3)


def test_a_rotated_and_flipped_robot_sensor_is_one_rotation_suggestion() -> None:
    u_r, u_h, _k = _good()
    Q = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    # ft_robot sits at r with the identity mounting: mounted R Q it reports -Qᵀ w
    bad = -np.hstack([u_r[:, :3] @ Q, u_r[:, 3:] @ Q])
    sig = _series(bad, u_h)
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("rotation", "ft_robot")
    assert (
        top.text == "ft_robot is mounted 90° about +z off the configured frame, and its sign is -1"
    )
    import tomllib

    snip = tomllib.loads(top.snippet)
    assert snip["sensors"] == {"robot_sign": -1}
    np.testing.assert_allclose(
        Rotation.from_quat(snip["frames"]["q_r_sr_xyzw"]).as_matrix(), Q, atol=1e-6
    )
    r, th, _ = _ols(sig.regressor(), u_r + u_h)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-6)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-6)
    # the rotation alone (sign kept) is no fix: not among the suggestions
    assert all("sign is" in s.text for s in d.suggestions if s.kind == "rotation")


def test_a_rotated_human_sensor_at_its_lever_is_found_in_its_own_frame() -> None:
    u_r, u_h, _k = _good()
    m = MOUNTS["ft_human"]
    Q = Rotation.from_euler("x", -90, degrees=True).as_matrix()
    # the wrench in the human sensor's frame, by hand: R_r_sᵀ f, R_r_sᵀ (τ - p × f)
    f_s = u_h[:, :3] @ m.R_r_s
    t_s = (u_h[:, 3:] - np.cross(m.p_r_s, u_h[:, :3])) @ m.R_r_s
    rep = np.hstack([f_s @ Q, t_s @ Q])  # mounted R_r_s Q: reports Qᵀ w_s
    f_r = rep[:, :3] @ m.R_r_s.T  # read with the configured mounting
    bad = np.hstack([f_r, rep[:, 3:] @ m.R_r_s.T + np.cross(m.p_r_s, f_r)])
    sig = _series(u_r, bad)
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("rotation", "ft_human")
    assert top.text == "ft_human is mounted 90° about -x off the configured frame"
    r, _th, _ = _ols(sig.regressor(), u_r + u_h)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-6)


def test_a_constant_offset_is_the_tared_suggestion_fitted_with_offsets() -> None:
    u_r, u_h, _k = _good()
    off = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    sig = _series(u_r + off, u_h)
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("tared", None)
    assert top.text == (
        "a constant offset explains the data: a sensor tared while loaded (or its bias); "
        "estimate the offsets, or run phri calibrate on a static set"
    )
    assert top.snippet == "[estimation]\noffsets = true"
    r, th, _ = _ols(sig.regressor(), u_r + off + u_h, offsets=True)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)
    assert not d.trusted  # a time-series fit without the offsets is wrong: not informational


def test_with_offsets_estimated_the_candidates_are_fitted_with_them() -> None:
    # a flipped human sensor and a constant offset: only the sign fix with the offsets
    # explains it, and with offsets already estimated no tare is offered
    u_r, u_h, _k = _good()
    off = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    sig = _series(u_r + off, -u_h)
    d = _diagnose(sig, _estimate(sig, offsets=True))
    kinds = [(s.kind, s.sensor) for s in d.suggestions]
    assert kinds[0] == ("sign", "ft_human")
    assert ("tared", None) not in kinds
    top = d.suggestions[0]
    r, th, _ = _ols(sig.regressor(), u_r + off + u_h, offsets=True)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)


def test_gravity_along_plus_x_of_w_is_the_gravity_suggestion() -> None:
    t = np.arange(N_SER) * DT
    k = _kin(t)
    kx = {**k, "g": Rotation.from_quat(k["q"]).inv().apply([9.81, 0.0, 0.0])}
    u_h = _human(t)
    noise = np.random.default_rng(7).normal(size=(N_SER, 6)) * 0.3 * SIG2
    u_r = _phi(kx) @ THETA - u_h + noise  # the world's gravity is +x
    sig = _series(u_r, u_h, k=k)  # preprocessing used the configured -z
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("gravity", None)
    assert top.text == (
        "the pose is in a world frame where gravity points along [1, 0, 0], not [0, 0, -1] "
        "as configured (a z-down world, or a base frame with gravity along another axis)"
    )
    assert top.snippet == "[frames]\ngravity_w = [1, 0, 0]"
    r, th, _ = _ols(_phi(kx), u_r + u_h)
    assert top.residual_ratio == pytest.approx(r, rel=1e-6)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-6)
    assert [s.kind for s in d.suggestions].count("gravity") == 1


def test_a_robot_wrench_saved_in_w_is_the_base_frame_suggestion() -> None:
    u_r, u_h, k = _good()
    R_w_s = Rotation.from_quat(k["q"]).as_matrix() @ MOUNTS["ft_robot"].R_r_s
    saved = np.hstack(
        [np.einsum("nij,nj->ni", R_w_s, u_r[:, :3]), np.einsum("nij,nj->ni", R_w_s, u_r[:, 3:])]
    )  # ft_robot at r's origin: its frame's wrench is u_r
    sig = _series(saved, u_h)
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("base_frame", "ft_robot")
    assert (
        top.text == "ft_robot's wrench is saved in the robot's base frame w, not the sensor frame"
    )
    assert top.snippet == '[calibration]\nwrench_frame_ft_robot = "w"'
    r, th, _ = _ols(sig.regressor(), u_r + u_h)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-6)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-6)


def test_a_human_wrench_saved_in_w_is_rotated_back_at_its_lever() -> None:
    u_r, u_h, k = _good()
    m = MOUNTS["ft_human"]
    f_s = u_h[:, :3] @ m.R_r_s
    t_s = (u_h[:, 3:] - np.cross(m.p_r_s, u_h[:, :3])) @ m.R_r_s
    R_w_s = Rotation.from_quat(k["q"]).as_matrix() @ m.R_r_s
    fw = np.einsum("nij,nj->ni", R_w_s, f_s)
    tw = np.einsum("nij,nj->ni", R_w_s, t_s)
    f_r = fw @ m.R_r_s.T  # read as if in the sensor frame
    bad = np.hstack([f_r, tw @ m.R_r_s.T + np.cross(m.p_r_s, f_r)])
    sig = _series(u_r, bad)
    d = _diagnose(sig)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("base_frame", "ft_human")
    r, _th, _ = _ols(sig.regressor(), u_r + u_h)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-6)


def _lagged(tau: float) -> tuple[object, np.ndarray, np.ndarray]:
    """Signals whose wrench follows the kinematics ``tau`` s later (k(t + τ) drives y(t))."""
    t = np.arange(N_SER) * DT
    u_h = _human(t)
    noise = np.random.default_rng(7).normal(size=(N_SER, 6)) * 0.3 * SIG2
    u_r = _phi(_kin(t + tau)) @ THETA - u_h + noise
    return u_r, u_h, t


@pytest.mark.parametrize("max_rows", [3000, 300])
def test_a_clock_offset_beyond_the_applied_one_is_found_and_refitted(max_rows: int) -> None:
    from phri_analysis.preprocess.signals import ProcessingLog

    u_r, u_h, t = _lagged(0.3)
    log = ProcessingLog(mode="smoothed", clock_offset_s=0.1, clock_offset_source="config")
    sig = _series(u_r, u_h, log=log)
    d = _diagnose(sig, max_rows=max_rows)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("clock_offset", None)
    import tomllib

    new = tomllib.loads(top.snippet)["clock"]["pose_minus_ft_s"]
    assert new == pytest.approx(0.1 + 0.3, abs=1e-3)  # applied + found
    assert top.snippet == f"[clock]\npose_minus_ft_s = {new:.4f}"
    assert top.text == (
        f"the pose clock is {1000 * new:+.0f} ms off the wrench clock (applied +100 ms), "
        "beyond the search range"
    )
    # the refit: every step-th sample, the kinematics at t + 0.3 s (exact here) where
    # they exist
    step = max(1, N_SER // max_rows)
    ts, ys = t[::step], (u_r + u_h)[::step]
    inner = ts + 0.3 <= t[-1]
    r, th, _ = _ols(_phi(_kin(ts[inner] + 0.3)), ys[inner])
    assert top.residual_ratio == pytest.approx(r, rel=0.02)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-3)
    assert top.mass_kg == pytest.approx(THETA[0], rel=1e-3)


def test_the_clock_search_range_is_the_configured_one() -> None:
    # 0.3 s is outside a ±0.25 s search: the offset's search stops at its edge, no fix
    u_r, u_h, _t = _lagged(0.3)
    sig = _series(u_r, u_h)
    data = PAPER.to_dict()
    data["diagnosis"] = {"clock_search_s": 0.25}
    d = _diagnose(sig, cfg=TrialConfig.from_mapping(data))
    assert "clock_offset" not in [s.kind for s in d.suggestions]
    assert not d.trusted
    # with the search range from the config the offset is found; its log says none applied
    data["diagnosis"] = {"clock_search_s": 0.5}
    d2 = _diagnose(sig, cfg=TrialConfig.from_mapping(data))
    top = d2.suggestions[0]
    assert top.kind == "clock_offset"
    assert "(applied +0 ms)" in top.text


def test_a_clock_offset_below_the_minimum_is_not_offered() -> None:
    # 40 ms of lag misfits at a threshold of 0.5: below [diagnosis] min_clock_offset_s
    # = 0.05 s no clock fix is offered, with the minimum at 0.03 s it is
    u_r, u_h, _t = _lagged(0.04)
    sig = _series(u_r, u_h)
    data = PAPER.to_dict()
    data["diagnosis"] = {"residual_ratio": 0.5}
    d = _diagnose(sig, cfg=TrialConfig.from_mapping(data))
    assert d.problems == (
        f"the residual is {d.residual_ratio:.3g}× the configured sensor noise (threshold "
        "0.5): the model does not fit the data",
    )
    assert "clock_offset" not in [s.kind for s in d.suggestions]
    data["diagnosis"] = {"residual_ratio": 0.5, "min_clock_offset_s": 0.03}
    d2 = _diagnose(sig, cfg=TrialConfig.from_mapping(data))
    top = d2.suggestions[0]
    assert top.kind == "clock_offset"
    assert top.snippet.startswith("[clock]\npose_minus_ft_s = 0.04")  # 40 ms, ±1 ms


def _garbled() -> object:
    """Signals no sensor, frame or clock fix explains (the robot sensor's noise 30 σ)."""
    u_r, u_h, _k = _good()
    noise = np.random.default_rng(8).normal(size=(N_SER, 6)) * 30 * SIG2
    return _series(u_r + noise, u_h)


@pytest.mark.parametrize("max_rows", [3000, 300])
def test_the_inverted_pose_is_preprocessed_again_and_refitted(max_rows: int) -> None:
    seen: list[object] = []
    off = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    u_r, u_h, _k = _good()
    fixed = _series(u_r + off, u_h)  # what preprocessing the inverted pose gives

    def pre(rec: object, cfg: object) -> object:
        seen.append((rec, cfg))
        return fixed

    sig = _garbled()
    rec = _recording()
    d = _diagnose(
        sig, _estimate(sig, offsets=True), recording=rec, preprocess_fn=pre, max_rows=max_rows
    )
    # the stub got the recording with T_r_w for T_w_r, and the config
    ((got, cfg),) = seen
    assert cfg is PAPER
    k = _kin(np.arange(N_SER) * DT)
    inv = Rotation.from_quat(k["q"]).inv()
    np.testing.assert_allclose(got["robot_pose"].values[:, :3], -inv.apply(k["p"]), atol=1e-12)
    q = got["robot_pose"].values[:, 3:]
    assert np.abs(np.abs(np.sum(q * inv.as_quat(), axis=1)) - 1).max() < 1e-12
    (top,) = [s for s in d.suggestions if s.kind == "inverted_pose"]
    assert d.suggestions[0] is top
    assert top.sensor is None
    assert top.text == "the pose is given as its inverse (T_r_w instead of T_w_r)"
    assert top.snippet == "[calibration]\ninvert_pose = true"
    # every step-th sample of the re-preprocessed signals (at most max_rows), with offsets
    step = max(1, N_SER // max_rows)
    y = (u_r + off + u_h)[::step]
    r, th, _ = _ols(fixed.regressor()[::step], y, offsets=True)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)


def test_the_inverted_pose_needs_its_refit_to_explain_the_data() -> None:
    # preprocessing the inverted pose gives signals that do not fit either: no suggestion
    sig = _garbled()
    d = _diagnose(sig, preprocess_fn=lambda rec, cfg: _garbled())
    assert d.suggestions == ()
    assert not d.trusted
    assert d.problems == (_misfit_problem(d),)


def test_an_unphysical_estimate_is_a_problem_even_when_it_fits() -> None:
    from types import SimpleNamespace

    sig = _series()
    est = _estimate(sig)
    neg = SimpleNamespace(**{**vars(est), "theta": np.r_[-0.5, est.theta[1:]]})  # type: ignore[attr-defined]
    d = _diagnose(sig, neg)
    assert d.problems == ("the mass -0.5 kg is not positive",)
    assert not d.trusted
    assert d.residual_ratio < 1
    # the candidates were run: of those, only the offsets leave correct data fitting
    r, th, _ = _ols(sig.regressor(), sig.y, offsets=True)  # type: ignore[attr-defined]
    assert [(s.kind, s.residual_ratio, s.mass_kg) for s in d.suggestions] == [
        ("tared", pytest.approx(r, rel=1e-9), pytest.approx(th[0], rel=1e-9))
    ]
    # a misfit and an unphysical mass: both are problems
    bad = _garbled()
    est2 = _estimate(bad)
    neg2 = SimpleNamespace(**{**vars(est2), "theta": np.r_[-0.5, est2.theta[1:]]})  # type: ignore[attr-defined]
    d2 = _diagnose(bad, neg2)
    assert d2.problems == (_misfit_problem(d2), "the mass -0.5 kg is not positive")


def _jumpy(spike: tuple[int, int] | None, far: bool = False) -> tuple[object, np.ndarray]:
    """A 5 cm pose glitch at samples 400-402 (jumps at 4.00 s and 4.03 s); the robot
    sensor 40 σ off over ``spike`` (sample indices), and 2-3 s when ``far``."""
    u_r, u_h, k = _good()
    k = {**k, "p": k["p"].copy()}
    k["p"][400:403, 1] += 0.05
    u_r = u_r.copy()
    bump = np.array([1.0, -1.0, 1.0, 1.0, 1.0, -1.0]) * 40 * SIG2
    if spike is not None:
        u_r[spike[0] : spike[1]] += bump
    if far:
        u_r[200:300] += bump
    return _series(u_r, u_h, k=k), u_r + u_h


def _jumps_text(sig: object) -> str:
    """The two jumps' words, their steps measured here."""
    p, q = sig.p_w_r, Rotation.from_quat(sig.q_w_r_xyzw)  # type: ignore[attr-defined]
    words = []
    for k in (400, 403):
        cm = 100 * np.linalg.norm(p[k] - p[k - 1])
        deg = np.degrees((q[k - 1].inv() * q[k]).magnitude())
        words.append(f"{k * DT:.3f} s ({cm:.1f} cm, {deg:.1f}°)")
    return "the pose jumps 2 time(s), faster than a robot moves: at " + ", ".join(words)


def _kept(t: np.ndarray, margin: float) -> np.ndarray:
    return (np.abs(t - 4.00) > margin) & (np.abs(t - 4.03) > margin)


@pytest.mark.parametrize("max_rows", [3000, 300])
def test_pose_jumps_that_explain_the_misfit_are_the_suggestion(max_rows: int) -> None:
    sig, y = _jumpy((380, 425))
    d = _diagnose(sig, max_rows=max_rows)
    assert d.problems == (_misfit_problem(d),)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("pose_jumps", None)
    assert top.text == _jumps_text(sig) + "; without 0.3 s around each the model fits"
    assert top.snippet == "[estimation]\nexclude_pose_jumps = true"
    t = np.arange(N_SER) * DT
    step = max(1, N_SER // max_rows)
    keep = _kept(t, 0.3)[::step]
    r, th, _ = _ols(sig.regressor()[::step][keep], y[::step][keep])  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)
    assert d.notes == ()


def test_pose_jumps_that_do_not_explain_the_misfit_are_a_note() -> None:
    sig, y = _jumpy((380, 425), far=True)
    d = _diagnose(sig)
    assert "pose_jumps" not in [s.kind for s in d.suggestions]
    t = np.arange(N_SER) * DT
    r, _th, _ = _ols(sig.regressor()[_kept(t, 0.3)], y[_kept(t, 0.3)])  # type: ignore[attr-defined]
    assert r > 3
    (note,) = d.notes
    assert note == (
        _jumps_text(sig) + f"; without 0.3 s around each the residual is still {r:.3g}× the noise"
    )


def test_the_jump_margin_is_the_configured_one() -> None:
    # the sensor off from 3.55 s to 4.45 s: 0.3 s around each jump leaves some of it in,
    # 0.5 s takes it all out
    sig, y = _jumpy((355, 445))
    assert "pose_jumps" not in [s.kind for s in _diagnose(sig).suggestions]
    data = PAPER.to_dict()
    data["diagnosis"] = {"jump_margin_s": 0.5}
    d = _diagnose(sig, cfg=TrialConfig.from_mapping(data))
    top = d.suggestions[0]
    assert top.kind == "pose_jumps"
    assert top.text.endswith("; without 0.5 s around each the model fits")
    t = np.arange(N_SER) * DT
    r, _th, _ = _ols(sig.regressor()[_kept(t, 0.5)], y[_kept(t, 0.5)])  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)


def test_harmless_pose_jumps_in_a_trial_that_fits_are_still_named() -> None:
    sig, y = _jumpy(None)
    d = _diagnose(sig)
    assert d.problems == ()
    (s,) = d.suggestions
    assert s.kind == "pose_jumps"
    assert s.text.endswith("; without 0.3 s around each the model fits")
    t = np.arange(N_SER) * DT
    r, _th, _ = _ols(sig.regressor()[_kept(t, 0.3)], y[_kept(t, 0.3)])  # type: ignore[attr-defined]
    assert s.residual_ratio == pytest.approx(r, rel=1e-9)
    assert not d.trusted  # a pose with glitches is to be looked at


def test_the_clock_refit_uses_the_offsets_and_must_explain_the_data() -> None:
    from phri_analysis.preprocess.align import estimate_pose_offset

    u_r, u_h, t = _lagged(0.3)
    off = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    sig = _series(u_r + off, u_h)
    d = _diagnose(sig, _estimate(sig, offsets=True))
    (top,) = [s for s in d.suggestions if s.kind == "clock_offset"]
    inner = t + 0.3 <= t[-1]
    r, th, _ = _ols(_phi(_kin(t[inner] + 0.3)), (u_r + off + u_h)[inner], offsets=True)
    assert top.residual_ratio == pytest.approx(r, rel=0.02)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-3)
    # the human sensor flipped as well: the search still finds the lag, but the lag
    # alone leaves the misfit, so it is not offered
    bad = _series(u_r, -u_h)
    res = estimate_pose_offset(
        bad.t_s,
        bad.y,
        bad.a,
        bad.g,
        bad.omega,
        bad.omega_dot,
        range_s=1.0,
        sigma=SIG2,  # type: ignore[attr-defined]
    )
    assert res.identifiable
    assert abs(res.offset_s) > 0.05
    d2 = _diagnose(bad)
    assert "clock_offset" not in [s.kind for s in d2.suggestions]


def test_the_pose_jump_refit_uses_the_offsets_when_they_are_estimated() -> None:
    sig0, y0 = _jumpy((380, 425))
    off = np.array([4.0, -3.0, 6.0, 0.2, -0.1, 0.15])
    sig = _series(sig0.u_robot_r + off, sig0.u_human_r, k=_kin_of(sig0))  # type: ignore[attr-defined]
    d = _diagnose(sig, _estimate(sig, offsets=True))
    top = d.suggestions[0]
    assert top.kind == "pose_jumps"
    keep = _kept(np.arange(N_SER) * DT, 0.3)
    r, th, _ = _ols(sig.regressor()[keep], (y0 + off)[keep], offsets=True)  # type: ignore[attr-defined]
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)


def _kin_of(sig: object) -> dict[str, np.ndarray]:
    names = ("a", "g", "omega", "omega_dot")
    k = {n: getattr(sig, n) for n in names}
    return {**k, "p": sig.p_w_r, "q": sig.q_w_r_xyzw}  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- static clock


def _turns(t: np.ndarray) -> np.ndarray:
    """Angle (rad) about z of eight smooth 0.8 s turns of different sizes, holds between."""
    starts = (1.0, 3.1, 4.6, 7.4, 9.0, 11.7, 13.2, 16.0)
    sizes = (0.5, -0.8, 0.6, 1.0, -0.4, 0.7, -0.9, 0.5)
    out = np.zeros_like(t)
    for s, a in zip(starts, sizes, strict=True):
        x = np.clip((t - s) / 0.8, 0.0, 1.0)
        out += a * (x - np.sin(2 * np.pi * x) / (2 * np.pi))
    return out


def _turning_recording(tau: float, noise_n: float = 0.0) -> object:
    """Pose and wrench at 1 kHz for 18 s; the pose stamped ``tau`` s late.  The force
    (10 N) turns with the pose, so the wrench's rate of change is the pose's angular
    rate times 10 N: the two rates' cross-correlation is symmetric about ``tau``."""
    from phri_analysis.recording import Recording, Stream

    t = np.arange(0.0, 18.0, 1e-3)
    th = _turns(t)
    q = Rotation.from_rotvec(np.outer(th, [0.0, 0.0, 1.0])).as_quat()
    pose = Stream(
        np.round((t + tau) * 1e9).astype(np.int64),
        np.hstack([np.zeros((len(t), 3)), q]),
        "pose",
        ("x", "y", "z", "qx", "qy", "qz", "qw"),
    )
    w = np.zeros((len(t), 6))
    w[:, 0], w[:, 1] = 10 * np.cos(th), 10 * np.sin(th)
    w[:, :3] += np.random.default_rng(3).normal(size=(len(t), 3)) * noise_n
    ft = Stream(
        np.round(t * 1e9).astype(np.int64), w, "wrench", ("fx", "fy", "fz", "tx", "ty", "tz")
    )
    return Recording({"robot_pose": pose, "ft_wrist": ft})


@pytest.mark.parametrize("tau", [0.2047, 0.3047, 0.1047, -0.2053])
def test_the_static_clock_offset_is_refined_between_the_grid_lags(tau: float) -> None:
    # tau is 4.7 ms (or 5.3) off the 10 ms grid: the nearest lag alone is ≥ 4.7 ms off
    # (and, as the overlap-mean correlation's peak sits ~1.5 ms farther from zero, the
    # lag it picks is ~5 ms off); the parabola through the peak and its neighbours finds
    # the planted offset to within 2.2 ms
    found = D.static_clock_offset(_turning_recording(tau), "ft_wrist")  # type: ignore[arg-type]
    assert found is not None
    assert abs(found - tau) < 2.2e-3
    assert abs(found - round(tau, 2)) > 2.0e-3  # not just the nearest lag


def test_the_static_clock_offset_search_edge_and_peak_height() -> None:
    # a peak at the last lag but one (0.24 s of ±0.25 s) is refined, one beyond the
    # range (0.3 s: the correlation still rising at the last lag) is refused
    found = D.static_clock_offset(_turning_recording(0.2403), "ft_wrist", search_s=0.25)  # type: ignore[arg-type]
    assert found == pytest.approx(0.2403, abs=2.2e-3)
    assert D.static_clock_offset(_turning_recording(-0.2397), "ft_wrist", search_s=0.25) == (  # type: ignore[arg-type]
        pytest.approx(-0.2397, abs=2.2e-3)
    )
    assert D.static_clock_offset(_turning_recording(0.3), "ft_wrist", search_s=0.25) is None  # type: ignore[arg-type]
    assert D.static_clock_offset(_turning_recording(-0.3), "ft_wrist", search_s=0.25) is None  # type: ignore[arg-type]
    # a wrench so noisy that the rates correlate below 0.7: no offset
    assert D.static_clock_offset(_turning_recording(0.2, noise_n=3.0), "ft_wrist") is None  # type: ignore[arg-type]


@functools.lru_cache(maxsize=1)
def _lagging_static_set() -> object:
    from phri_analysis.simulate.static import StaticSetOptions, simulate_static_set

    return simulate_static_set(
        rng=np.random.default_rng(14), options=StaticSetOptions(clock_offset_s=0.2)
    )


def _with_diagnosis(cfg: TrialConfig, **kw: object) -> TrialConfig:
    data = cfg.to_dict()
    data["diagnosis"] = dict(kw)
    return TrialConfig.from_mapping(data)


def test_the_static_clock_suggestion_refits_holds_taken_at_the_found_offset() -> None:
    import tomllib

    from phri_analysis.estimation.static import holds_from_recording, sensor_mounts

    rec = _lagging_static_set().recording  # type: ignore[attr-defined]
    holds = holds_from_recording(rec, WRIST)
    mounts = sensor_mounts(WRIST, holds.sensors)
    fit = fit_static(holds, mounts, config=WRIST)
    d = diagnose_static(holds, fit, mounts, WRIST, recording=rec)
    (s,) = [s for s in d.suggestions if s.kind == "clock_offset"]
    found = tomllib.loads(s.snippet)["clock"]["pose_minus_ft_s"]
    assert found == pytest.approx(0.2, abs=0.01)
    assert s.text == (
        f"the pose's moves lag the wrench's by {1000 * found:+.0f} ms "
        "(configured +0 ms): the clocks are offset"
    )
    # the suggestion's ratio: the holds of the recording taken again with the offset found
    data = WRIST.to_dict()
    data["clock"] = {"pose_minus_ft_s": D.static_clock_offset(rec, "ft_wrist")}
    cfg2 = TrialConfig.from_mapping(data)
    h2 = holds_from_recording(rec, cfg2)
    want = fit_static(h2, mounts, config=WRIST).residual_ratio
    assert s.residual_ratio == pytest.approx(want, rel=1e-6)
    # (the holds' margins keep most of the lag out: the refit is only ~12 % better here,
    # but it is another set of holds than the fit's)
    assert abs(s.residual_ratio / fit.residual_ratio - 1) > 0.05


def test_the_static_clock_search_range_and_minimum_are_the_configured_ones() -> None:
    from phri_analysis.estimation.static import holds_from_recording, sensor_mounts

    rec = _lagging_static_set().recording  # type: ignore[attr-defined]
    holds = holds_from_recording(rec, WRIST)
    mounts = sensor_mounts(WRIST, holds.sensors)
    fit = fit_static(holds, mounts, config=WRIST)
    for kw in ({"clock_search_s": 0.15}, {"min_clock_offset_s": 0.25}):
        cfg = _with_diagnosis(WRIST, **kw)
        d = diagnose_static(holds, fit, mounts, cfg, recording=rec)
        assert "clock_offset" not in [s.kind for s in d.suggestions], kw
    # the configured offset close to the found one: nothing to suggest
    data = WRIST.to_dict()
    data["clock"] = {"pose_minus_ft_s": 0.19}
    d = diagnose_static(holds, fit, mounts, TrialConfig.from_mapping(data), recording=rec)
    assert "clock_offset" not in [s.kind for s in d.suggestions]
    data["clock"] = {"pose_minus_ft_s": 0.1}
    d = diagnose_static(holds, fit, mounts, TrialConfig.from_mapping(data), recording=rec)
    (s,) = [s for s in d.suggestions if s.kind == "clock_offset"]
    assert "(configured +100 ms)" in s.text


# --------------------------------------------------------------------------- which sensors


def test_only_the_sensors_in_the_recording_are_diagnosed() -> None:
    # a recording with the human sensor only: its noise in its own frame, its sign
    t = np.arange(N_SER) * DT
    Phi = _phi(_kin(t))
    sig1 = np.array([0.15] * 3 + [0.008] * 3)
    u_h = Phi @ THETA + np.random.default_rng(9).normal(size=(N_SER, 6)) * 0.3 * sig1
    sig = _series(np.zeros((N_SER, 6)), -u_h)
    est = _estimate(sig)
    rec = _recording(("ft_human",))
    d = D.diagnose_trial(rec, sig, est, PAPER, preprocess_fn=_no_inversion)  # type: ignore[arg-type]
    _r0, _th0, rms = _ols(Phi, -u_h)
    assert d.residual_ratio == pytest.approx(np.sqrt(np.mean((rms / sig1) ** 2)), rel=1e-9)
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("sign", "ft_human")
    r, th, _ = _ols(Phi, u_h, sigma=sig1)
    assert top.residual_ratio == pytest.approx(r, rel=1e-9)
    assert top.mass_kg == pytest.approx(th[0], rel=1e-9)
    assert all(s.sensor != "ft_robot" for s in d.suggestions)


def _two_robot_sensors() -> TrialConfig:
    data = PAPER.to_dict()
    q_b = list(Rotation.from_euler("y", 30, degrees=True).as_quat())
    data["ft_sensors"] = {
        "ft_a": {"topic": "/a", "sign": 1, "p_r_s_m": [0.0, 0.0, 0.0], "q_r_s_xyzw": [0, 0, 0, 1]},
        "ft_b": {"topic": "/b", "sign": 1, "p_r_s_m": [0.1, 0.0, 0.05], "q_r_s_xyzw": q_b},
    }
    return TrialConfig.from_mapping(data)


def test_sensors_summed_by_preprocessing_are_not_given_a_sign_of_their_own() -> None:
    # two robot-side sensors (no human one): preprocessing sums them into u_robot_r, so a
    # flipped sum cannot be blamed on either; their noise is that of the sum in r
    cfg = _two_robot_sensors()
    mounts = D._mounts(cfg, ("ft_a", "ft_b"))
    sig_sum = channel_sigma(mounts, 0.15, 0.008)
    t = np.arange(N_SER) * DT
    Phi = _phi(_kin(t))
    u = Phi @ THETA + np.random.default_rng(9).normal(size=(N_SER, 6)) * 0.3 * sig_sum
    sig = _series(-u, np.zeros((N_SER, 6)))
    rec = _recording(("ft_a", "ft_b"))
    est = _estimate(sig)
    d = D.diagnose_trial(rec, sig, est, cfg, preprocess_fn=_no_inversion)  # type: ignore[arg-type]
    _r0, th0, rms = _ols(Phi, -u)
    assert th0[0] < 0
    assert d.residual_ratio == pytest.approx(np.sqrt(np.mean((rms / sig_sum) ** 2)), rel=1e-9)
    assert f"the mass {th0[0]:.4g} kg is not positive" in d.problems
    assert [s for s in d.suggestions if s.kind in ("sign", "rotation", "base_frame")] == []


def test_the_static_clock_check_needs_a_load_of_fifty_sigma() -> None:
    # the moves show in the wrench only with a load well above the noise: at a force
    # noise just under m g / 50 the clock is checked, just over it is not
    from phri_analysis.estimation.static import holds_from_recording, sensor_mounts

    rec = _lagging_static_set().recording  # type: ignore[attr-defined]
    holds = holds_from_recording(rec, WRIST)
    mounts = sensor_mounts(WRIST, holds.sensors)
    fit = fit_static(holds, mounts, config=WRIST)
    mg = abs(fit.mass_kg) * 9.81
    for scale, checked in ((0.994, True), (1.006, False)):
        data = WRIST.to_dict()
        data["sensors"]["force_sigma_n"] = scale * mg / 50
        cfg = TrialConfig.from_mapping(data)
        d = diagnose_static(holds, fit, mounts, cfg, recording=rec)
        assert ("clock_offset" in [s.kind for s in d.suggestions]) is checked, scale


def test_a_static_clock_refit_that_fails_still_names_the_offset() -> None:
    import math

    from phri_analysis.errors import EstimationError
    from phri_analysis.estimation.static import holds_from_recording, sensor_mounts

    rec = _lagging_static_set().recording  # type: ignore[attr-defined]
    holds = holds_from_recording(rec, WRIST)
    mounts = sensor_mounts(WRIST, holds.sensors)
    fit = fit_static(holds, mounts, config=WRIST)

    def refit(h: object, m: object) -> object:
        raise EstimationError("refused")

    d = diagnose_static(holds, fit, mounts, WRIST, recording=rec, refit=refit)  # type: ignore[arg-type]
    (s,) = [s for s in d.suggestions if s.kind == "clock_offset"]
    assert math.isnan(s.residual_ratio)
    assert s.to_dict()["residual_ratio"] is None


def _paper_robot_holds(**kw: object) -> tuple[object, object, list[SensorMount]]:
    from dataclasses import replace as _replace

    R = _orientations(9, 1)
    h = _replace(_holds(_noisy(R, **kw), R, n=100), sensors=("ft_robot",))
    mounts = list(D._mounts(PAPER, ("ft_robot",)))
    return h, fit_static(h, mounts, config=PAPER), mounts


def test_a_fitted_mounting_of_an_undeclared_sensor_changes_its_frame_only() -> None:
    import tomllib

    # the paper's robot sensor (identity at r) mounted 40° off: the [frames] rotation,
    # no [sensors] line (its sign is right)
    Q = np.array(_random_q(40.0))
    h, fit, mounts = _paper_robot_holds(R_r_s=Q)
    d = diagnose_static(h, fit, mounts, PAPER)  # type: ignore[arg-type]
    top = d.suggestions[0]
    assert top.kind == "rotation"
    snip = tomllib.loads(top.snippet)
    assert set(snip) == {"frames"}
    q = snip["frames"]["q_r_sr_xyzw"]
    assert (Rotation.from_quat(q).inv() * Rotation.from_matrix(Q)).magnitude() < 1e-3
    # and with the sign wrong as well: the sign line too
    h2, fit2, _ = _paper_robot_holds(R_r_s=Q, sign=-1)
    top2 = diagnose_static(h2, fit2, mounts, PAPER).suggestions[0]  # type: ignore[arg-type]
    assert top2.kind == "rotation"
    assert tomllib.loads(top2.snippet)["sensors"] == {"robot_sign": -1}
    assert top2.text.endswith("; ft_robot reports the reaction: its sign is -1, not 1")


def _random_q(deg: float) -> np.ndarray:
    ax = np.array([0.3, -0.5, 0.8])
    return Rotation.from_rotvec(np.radians(deg) * ax / np.linalg.norm(ax)).as_matrix()


def _two_sensor_holds(
    Q: np.ndarray, sign_a: int
) -> tuple[object, object, tuple[SensorMount, ...], TrialConfig]:
    from phri_analysis.config import paper_setup
    from phri_analysis.estimation.static import HoldSet, sensor_mounts

    cfg = paper_setup()
    mounts = sensor_mounts(cfg, ("ft_robot", "ft_human"))
    a = mounts[0]
    R = _orientations(10, 4)
    g_s = np.array([(a.R_r_s @ Q).T @ Rk.T @ [0, 0, -9.81] for Rk in R])
    c_s = np.array([0.01, 0.02, 0.05])
    w_a = sign_a * np.hstack([-M * g_s, np.cross(g_s, M * c_s)])
    rng = np.random.default_rng(5)
    sig = np.array([cfg.sensors.force_sigma_n] * 3 + [cfg.sensors.torque_sigma_nm] * 3)
    wr = np.stack([w_a, np.zeros_like(w_a)], axis=1) + rng.normal(size=(10, 2, 6)) * sig / 20
    h = HoldSet(
        R_w_r=R,
        p_w_r=np.zeros((10, 3)),
        wrench=wr,
        wrench_std=np.full((10, 2, 6), np.nan),
        n_samples=np.full(10, 100, dtype=np.int64),
        t_start_s=np.zeros(10),
        t_stop_s=np.zeros(10),
        sensors=("ft_robot", "ft_human"),
    )
    return h, fit_static(h, mounts, config=cfg), mounts, cfg


def test_two_sensors_one_mounted_off_and_flipped_is_one_rotation_suggestion() -> None:
    import tomllib

    Q = Rotation.from_euler("x", 90, degrees=True).as_matrix()
    h, fit, mounts, cfg = _two_sensor_holds(Q, -1)
    d = diagnose_static(h, fit, mounts, cfg)  # type: ignore[arg-type]
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("rotation", "ft_robot")
    assert (
        top.text == "ft_robot is mounted 90° about +x off the configured frame, and its sign is -1"
    )
    snip = tomllib.loads(top.snippet)
    assert snip["sensors"] == {"robot_sign": -1}
    R_new = Rotation.from_quat(snip["frames"]["q_r_sr_xyzw"]).as_matrix()
    np.testing.assert_allclose(R_new, mounts[0].R_r_s @ Q, atol=1e-6)
    assert top.mass_kg == pytest.approx(M, rel=1e-3)
    # the refit the suggestion reports: the rotated, flipped mounting fitted again
    want = fit_static(h, [replace(mounts[0].with_rotation(Q), sign=-1), mounts[1]], config=cfg)  # type: ignore[arg-type]
    assert top.residual_ratio == pytest.approx(want.residual_ratio, rel=1e-9)
    assert top.mass_kg == pytest.approx(want.mass_kg, rel=1e-12)


def test_a_simple_fix_that_explains_the_data_skips_the_mounting_and_gravity_fits() -> None:
    # a sign error: the nonlinear fits (which would offer the same fix as a 0° mounting
    # with the sign) are not run once a simple fix explains the set
    cfg = _cfg()
    R = _orientations(9, 1)
    h = _holds(_noisy(R, sign=-1), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert [(s.kind, s.text) for s in d.suggestions] == [
        ("sign", "ft_wrist reports the reaction: its sign is -1, not 1")
    ]
    want = fit_static(h, [_mount(sign=-1)], config=cfg)
    assert d.suggestions[0].residual_ratio == pytest.approx(want.residual_ratio, rel=1e-9)
    assert d.suggestions[0].snippet == D.sensor_snippet(cfg, _mount(), sign=-1)


@pytest.mark.parametrize("sign", [1, -1])
def test_a_snapped_mounting_reports_the_fit_at_the_exact_rotation(sign: int) -> None:
    # planted 90° about +y (with the sign right or wrong): the fitted rotation snaps to
    # the axis-aligned one, and the suggestion's figures are those of a fit with the
    # mounting fixed there (not the free fit's)
    cfg = _cfg()
    R = _orientations(9, 1)
    A = np.round(Rotation.from_euler("y", 90, degrees=True).as_matrix())
    h = _holds(_noisy(R, R_r_s=R_S @ A, sign=sign), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert d.problems[0] == (
        f"the residual is {fit.residual_ratio:.3g}× the configured sensor noise (threshold 3): "
        "the model does not fit the data"
    )
    top = d.suggestions[0]
    assert top.kind == "rotation"
    assert top.text.startswith("ft_wrist is mounted 90° about +y off the configured frame")
    want = fit_static(h, [_mount(sign=sign, R=R_S @ A)], config=cfg)
    assert top.residual_ratio == pytest.approx(want.residual_ratio, rel=1e-9)
    assert top.mass_kg == pytest.approx(want.mass_kg, rel=1e-9)


def test_a_tare_of_a_sign_minus_one_sensor_names_its_hold() -> None:
    # a sensor of sign -1 tared in hold 3 reports its bias σ m g_s,3 = -m g_s,3: the
    # nearest pose is hold 3, not the one with gravity the other way
    data = _cfg().to_dict()
    data["ft_sensors"]["ft_wrist"]["sign"] = -1
    cfg = TrialConfig.from_mapping(data)
    R = _orientations(9, 1)
    g_s3 = R_S.T @ R[3].T @ [0, 0, -9.81]
    b = BIAS.copy()
    b[:3] = -M * g_s3
    h = _holds(_noisy(R, sign=-1, bias=b), R, n=100)
    fit = fit_static(h, [_mount(sign=-1)], config=cfg)
    d = diagnose_static(h, fit, [_mount(sign=-1)], cfg)
    (s,) = d.suggestions
    assert s.kind == "tared"
    assert "nearest pose: hold 3" in s.text
    assert f"its force bias ({np.linalg.norm(fit.bias[:3]):.2f} N)" in s.text
    assert s.snippet == f"[calibration]\nbias_ft_wrist = {D._toml_list(fit.bias)}"
    assert s.residual_ratio == fit.residual_ratio


def test_an_outlier_refit_that_fails_leaves_no_note() -> None:
    from phri_analysis.errors import EstimationError

    cfg = _cfg()
    R = _orientations(12, 1)
    w = _noisy(R)
    w[7, :3] += [0.2, -0.2, 0.1]
    h = _holds(w, R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    assert fit.outliers == (7,)

    def refit(hh: object, m: object) -> object:
        raise EstimationError("refused")

    d = diagnose_static(h, fit, [_mount()], cfg, refit=refit)  # type: ignore[arg-type]
    assert d.notes == ()
    assert d.problems == ()


def test_the_static_clock_offset_of_a_sparse_wrench_and_a_peak_on_the_last_lag() -> None:
    # a wrench at 25 Hz: one or two samples in each 50 ms half-window, each mean over
    # its own count; the offset is still found
    rec = _turning_recording(0.2047)
    w = rec["ft_wrist"]  # type: ignore[index]
    k = np.arange(0, len(w), 40)
    sparse = rec.with_streams(ft_wrist=w.with_values(values=w.values[k], stamp_ns=w.stamp_ns[k]))  # type: ignore[attr-defined]
    assert D.static_clock_offset(sparse, "ft_wrist") == pytest.approx(0.2047, abs=2.2e-3)
    # a peak on the last lag of a ±0.25 s search (0.25 s, ~1.5 ms beyond by the
    # correlation's bias) is at the edge: refused
    assert D.static_clock_offset(_turning_recording(0.25), "ft_wrist", search_s=0.25) is None  # type: ignore[arg-type]
    assert D.static_clock_offset(_turning_recording(-0.25), "ft_wrist", search_s=0.25) is None  # type: ignore[arg-type]


def test_the_static_clock_offset_searches_one_second_by_default() -> None:
    rec = _turning_recording(1.5047)
    assert D.static_clock_offset(rec, "ft_wrist") is None  # type: ignore[arg-type]
    found = D.static_clock_offset(rec, "ft_wrist", search_s=2.0)  # type: ignore[arg-type]
    assert found == pytest.approx(1.5047, abs=0.01)
    rec2 = _turning_recording(0.9047)
    assert D.static_clock_offset(rec2, "ft_wrist") == pytest.approx(0.9047, abs=0.01)  # type: ignore[arg-type]


def test_a_zero_noise_setting_means_unknown_for_force_and_torque_alike() -> None:
    m1 = SensorMount("a", 1, R_S, P_S)
    np.testing.assert_array_equal(channel_sigma([m1], 0.2, 0.0), [0.2] * 3 + [1.0] * 3)
    np.testing.assert_array_equal(channel_sigma([m1], 0.0, 0.01), [1.0] * 3 + [0.01] * 3)


def test_the_free_mounting_fit_uses_the_configured_sensor_noise() -> None:
    # the 40° mounting of the paper's robot sensor with a noise of 0.3 N / 0.016 N m
    # configured: the suggestion's ratio is that of a rotation-free fit with that noise
    data = PAPER.to_dict()
    data["sensors"].update({"force_sigma_n": 0.3, "torque_sigma_nm": 0.016})
    cfg = TrialConfig.from_mapping(data)
    Q = np.array(_random_q(40.0))
    h, _fit, mounts = _paper_robot_holds(R_r_s=Q)
    fit = fit_static(h, mounts, config=cfg)  # type: ignore[arg-type]
    d = diagnose_static(h, fit, mounts, cfg)  # type: ignore[arg-type]
    top = d.suggestions[0]
    assert top.kind == "rotation"
    want = fit_static(h, mounts, config=cfg, estimate_rotation=True)  # type: ignore[arg-type]
    assert top.residual_ratio == pytest.approx(want.residual_ratio, rel=1e-6)
    assert top.mass_kg == pytest.approx(want.mass_kg, rel=1e-6)


# --------------------------------------------------------------------------- phase C
# Written after the held-out sample of tools/mutation_2026-12-25_diagnosis.md was run, for
# its four survivors: the sample's figure after them is biased (labelled so there).


def test_exactly_six_jumps_show_five_and_one_more() -> None:
    jumps = [PoseJump(float(i), 0.012, 1.0) for i in range(6)]
    text = D._jump_text(jumps)
    assert text.startswith("the pose jumps 6 time(s), faster than a robot moves: at ")
    assert text.endswith("4.000 s (1.2 cm, 1.0°) and 1 more")
    assert "5.000 s" not in text


def test_the_com_in_the_problem_text_is_h_over_m_only() -> None:
    st = DiagnosisSettings(max_com_m=0.5)
    # h / m = (0.6, 0.8, 0): 1000 mm; the inertia entries play no part
    theta = np.array([2.0, 1.2, 1.6, 0.0, 0.5, 0.01, 0.02, 0.4, 0.03, 0.3])
    assert D._physical_theta(theta, st) == [
        "the CoM lies 1000 mm from r's origin, beyond [diagnosis] max_com_m = 0.5 m"
    ]


def test_a_light_payload_tared_while_loaded_is_noted() -> None:
    # 0.4 kg tared in hold 3: the tare note needs a positive mass, not a heavy one
    cfg = _cfg()
    R = _orientations(9, 1)
    g_s3 = R_S.T @ R[3].T @ [0, 0, -9.81]
    b = BIAS.copy()
    b[:3] = 0.4 * g_s3
    h = _holds(_noisy(R, bias=b, m=0.4), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    assert fit.mass_kg == pytest.approx(0.4, rel=1e-2)
    d = diagnose_static(h, fit, [_mount()], cfg)
    (s,) = d.suggestions
    assert s.kind == "tared"
    assert "nearest pose: hold 3" in s.text


def test_a_world_tilted_four_degrees_is_the_fitted_gravity_direction() -> None:
    import tomllib

    # gravity 4° off the configured -z: beyond the 3° snap to an axis and beyond the
    # 1.5° within which the fitted direction is taken for the configured one, so the
    # fitted direction itself is offered
    cfg = _cfg()
    R = _orientations(9, 1)
    tilt = np.radians(4.0)
    u = np.array([np.sin(tilt), 0.0, -np.cos(tilt)])
    h = _holds(_noisy(R, g_w=9.81 * u), R, n=100)
    fit = fit_static(h, [_mount()], config=cfg)
    d = diagnose_static(h, fit, [_mount()], cfg)
    assert not d.trusted
    top = d.suggestions[0]
    assert (top.kind, top.sensor) == ("gravity", None)
    got = np.array(tomllib.loads(top.snippet)["static"]["gravity_w"])
    assert np.degrees(np.arccos(np.clip(got @ u / np.linalg.norm(got), -1, 1))) < 0.1
    assert top.mass_kg == pytest.approx(M, rel=1e-3)
