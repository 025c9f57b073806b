"""Section IV: the null-space command (30), the naive command, identification motions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from phri_analysis import motion
from phri_analysis.errors import ConfigError, FrameError
from phri_analysis.frames import skew

P_R_H = np.array([0.775, 0.0, 0.0])


def _hand_twist(xdot_r: np.ndarray, p_r_h: np.ndarray) -> np.ndarray:
    """Independent rigid-body kinematics: v_h = v_r + ω × p_r_h (cross product by hand)."""
    v, w = xdot_r[..., :3], xdot_r[..., 3:]
    cross = np.stack(
        [
            w[..., 1] * p_r_h[..., 2] - w[..., 2] * p_r_h[..., 1],
            w[..., 2] * p_r_h[..., 0] - w[..., 0] * p_r_h[..., 2],
            w[..., 0] * p_r_h[..., 1] - w[..., 1] * p_r_h[..., 0],
        ],
        axis=-1,
    )
    return np.concatenate([v + cross, w], axis=-1)


def test_proposed_command_keeps_human_velocity_and_realises_id(rng: np.random.Generator) -> None:
    T = 200
    R = Rotation.random(T, random_state=rng).as_matrix()
    p_r_h = R @ P_R_H  # world lever, changes as the object rotates
    v_h = rng.normal(size=(T, 3)) * 0.3
    w_id = rng.normal(size=(T, 3)) * 0.2
    x_r = motion.proposed_command(p_r_h, v_h, w_id)
    hand = _hand_twist(x_r, p_r_h)
    np.testing.assert_allclose(hand[:, :3], v_h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x_r[:, 3:], w_id, rtol=0, atol=1e-12)  # N ẋ_r = x̄_id
    # the closed form equals the general (30) with the case (i) split
    split = motion.translation_case(p_r_h)
    x_30 = motion.null_space_command(split.G_bar_T, split.N, v_h, w_id)
    np.testing.assert_allclose(x_30, x_r, atol=1e-12)
    hand_30 = _hand_twist(x_30, p_r_h)
    np.testing.assert_allclose(hand_30[:, :3], v_h, rtol=0, atol=1e-12)


def test_naive_command_drags_the_hand(rng: np.random.Generator) -> None:
    v_h = np.array([0.0, -0.1, 0.0])
    w_id = np.array([0.1, 0.075, 0.05])
    x_id = np.concatenate([np.zeros(3), w_id])
    x_r = motion.naive_command(P_R_H, np.concatenate([v_h, np.zeros(3)]), x_id)
    hand = _hand_twist(x_r, P_R_H)
    drag = hand[:3] - v_h
    # ω_z drags along y, ω_y along -z at the 0.775 m lever; ω_x (along the lever) does not
    np.testing.assert_allclose(drag, [0.0, 0.05 * 0.775, -0.075 * 0.775], atol=1e-12)
    assert np.linalg.norm(drag) > 0.05


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(min_value=1, max_value=5))
def test_null_space_command_any_split(seed: int, n_h: int) -> None:
    gen = np.random.default_rng(seed)
    mask = np.zeros(6, dtype=bool)
    mask[gen.choice(6, size=n_h, replace=False)] = True
    p = gen.normal(size=3)
    split = motion.redundancy_split(p, mask)
    xh = gen.normal(size=n_h)
    xid = gen.normal(size=6 - n_h)
    x_r = motion.null_space_command(split.G_bar_T, split.N, xh, xid)
    np.testing.assert_allclose(split.G_bar_T @ x_r, xh, atol=1e-12)
    np.testing.assert_allclose(split.N @ x_r, xid, atol=1e-12)
    # rows of the split are the rows of the (15) map at h
    hand = _hand_twist(x_r, p)
    np.testing.assert_allclose(hand[mask], xh, atol=1e-12)


def test_rotation_case_sign_keeps_grasp_point_still(rng: np.random.Generator) -> None:
    p = Rotation.random(random_state=rng).apply(P_R_H)
    split = motion.rotation_case(p)
    np.testing.assert_allclose(split.G_bar_T, np.hstack([np.zeros((3, 3)), np.eye(3)]))
    expected_N = np.hstack([np.eye(3), -skew(p)])
    np.testing.assert_allclose(split.N, expected_N)
    w_h = rng.normal(size=3)
    x_r = motion.null_space_command(split.G_bar_T, split.N, w_h, np.zeros(3))
    hand = _hand_twist(x_r, p)
    np.testing.assert_allclose(hand[:3], 0.0, atol=1e-12)
    np.testing.assert_allclose(hand[3:], w_h, atol=1e-12)
    # the paper's printed "+[p]x" would drag the hand
    wrong_N = np.hstack([np.eye(3), skew(p)])
    x_bad = motion.null_space_command(split.G_bar_T, wrong_N, w_h, np.zeros(3))
    assert np.linalg.norm(_hand_twist(x_bad, p)[:3]) > 1e-3


def test_tracking_command_inverts_velocity_map(rng: np.random.Generator) -> None:
    p = rng.normal(size=(10, 3))
    x_h = rng.normal(size=(10, 6))
    x_r = motion.tracking_command(p, x_h)
    np.testing.assert_allclose(_hand_twist(x_r, p), x_h, atol=1e-12)
    G = motion.velocity_map(p)
    np.testing.assert_allclose(np.einsum("tij,tj->ti", G, x_r), x_h, atol=1e-12)


def test_partial_grasp_matrices() -> None:
    p = np.array([0.3, -0.2, 0.1])
    G = motion.partial_grasp_matrix(p)
    f = np.array([1.0, 2.0, 3.0])
    u_o = G @ np.concatenate([f, np.zeros(3)])
    np.testing.assert_allclose(u_o[3:], np.cross(p, f))
    S = motion.selection_matrix([True, True, True, False, False, False])
    assert S.shape == (3, 6)
    Gbar = motion.reduced_grasp_matrix(p, [True, True, True, False, False, False])
    np.testing.assert_allclose(Gbar @ f, u_o)
    with pytest.raises(FrameError, match="6 booleans"):
        motion.selection_matrix([True, False])
    with pytest.raises(FrameError, match="between 1 and 5"):
        motion.redundancy_split(p, [True] * 6)


def test_null_space_command_shape_errors() -> None:
    split = motion.translation_case(P_R_H)
    with pytest.raises(FrameError, match="xdot_h_R"):
        motion.null_space_command(split.G_bar_T, split.N, np.zeros(4), np.zeros(3))
    with pytest.raises(FrameError, match="G_bar_T"):
        motion.null_space_command(split.G_bar_T, split.N[:2], np.zeros(3), np.zeros(2))


def test_square_wave_shape() -> None:
    A = np.array([0.3, 0.15, 0.1])
    F = np.array([0.6, 1.5, 1.0])
    t = np.arange(0, 10, 1e-3)
    w = motion.square_wave(t, amplitude=A, frequency_hz=F)
    # two levels, ±A/2
    for k in range(3):
        assert set(np.round(np.unique(w[:, k]), 12)) == {round(A[k] / 2, 12), round(-A[k] / 2, 12)}
    np.testing.assert_allclose(w[0], A / 2)
    # switches at multiples of 1/(2F): count sign changes over 10 s
    changes = (np.diff(np.sign(w), axis=0) != 0).sum(axis=0)
    np.testing.assert_array_equal(changes, np.floor(10 * 2 * F - 1e-9).astype(int))
    # second half of the first period is -A/2
    i = int(0.75 / F[0] / 1e-3)
    assert w[i, 0] == pytest.approx(-A[0] / 2)
    # zero mean over whole periods
    np.testing.assert_allclose(w[: int(5 / 1e-3), 2].mean(), 0.0, atol=1e-12)


def test_smooth_wave_follows_square_with_bounded_slope() -> None:
    A = np.array(motion.STUDY_ID_AMPLITUDE)
    F = np.array(motion.STUDY_ID_FREQUENCY_HZ)
    t = np.arange(0, 8, 1e-4)
    sq = motion.square_wave(t, amplitude=A, frequency_hz=F)
    rise = 0.15
    sm = motion.smooth_square_wave(t, amplitude=A, frequency_hz=F, rise_s=rise)
    assert np.all(np.abs(sm) <= A / 2 + 1e-12)
    slope = np.abs(np.diff(sm, axis=0)) / 1e-4
    assert np.all(slope.max(axis=0) <= np.pi * A / (2 * rise) * 1.001)
    # away from the edges and the start it equals the square wave
    half = 1 / (2 * F)
    far = (np.abs(t[:, None] - np.rint(t[:, None] / half) * half) > rise / 2 + 1e-3) & (
        t[:, None] > rise
    )
    np.testing.assert_allclose(sm[far], sq[far], atol=1e-12)
    assert sm[0, 0] == 0.0
    with pytest.raises(ConfigError, match="rise_s"):
        motion.smooth_square_wave(t, amplitude=A, frequency_hz=F, rise_s=2.0)


def test_identification_twist_layout() -> None:
    t = np.linspace(0, 2, 50)
    x = motion.identification_twist(t, motion="smooth")
    assert x.shape == (50, 6)
    np.testing.assert_array_equal(x[:, :3], 0.0)
    with pytest.raises(ConfigError, match="motion"):
        motion.identification_twist(t, motion="sine")
    with pytest.raises(ConfigError, match="amplitude"):
        motion.square_wave(t, amplitude=[1, 2], frequency_hz=[1.0])


def test_minimum_jerk_endpoints_and_derivatives() -> None:
    t = np.arange(0, 6, 1e-3)
    mj = motion.minimum_jerk(t, start=[0, 0, 1], goal=[0, -0.5, 1], t0_s=0.5, duration_s=4.0)
    np.testing.assert_allclose(mj.p[0], [0, 0, 1])
    np.testing.assert_allclose(mj.p[-1], [0, -0.5, 1])
    np.testing.assert_allclose(np.gradient(mj.p[:, 1], t), mj.v[:, 1], atol=2e-6)
    np.testing.assert_allclose(np.gradient(mj.v[:, 1], t), mj.a[:, 1], atol=1e-3)
    # peak speed of a minimum-jerk motion: 1.875 d / T
    assert np.abs(mj.v[:, 1]).max() == pytest.approx(1.875 * 0.5 / 4.0, rel=1e-4)
    with pytest.raises(ConfigError, match="duration_s"):
        motion.minimum_jerk(t, start=[0, 0, 0], goal=[1, 0, 0], duration_s=0)
