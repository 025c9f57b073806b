from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from phri_analysis.errors import FrameError
from phri_analysis.frames import (
    R_from_q_xyzw,
    continuous_q_xyzw,
    grasp_velocity_map,
    q_wxyz_from_q_xyzw,
    q_xyzw_from_q_wxyz,
    q_xyzw_from_R,
    skew,
    transform_wrench,
    unskew,
    velocity_at_point,
)

vec3 = arrays(np.float64, 3, elements=st.floats(-100, 100))


@given(vec3, vec3)
def test_skew_is_cross_product(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-9)
    np.testing.assert_array_equal(unskew(skew(a)), a)


def test_skew_vectorised(rng: np.random.Generator) -> None:
    a = rng.normal(size=(5, 3))
    S = skew(a)
    assert S.shape == (5, 3, 3)
    np.testing.assert_array_equal(S[2], skew(a[2]))


def test_quaternion_round_trip(rng: np.random.Generator) -> None:
    R = Rotation.random(50, random_state=rng).as_matrix()
    np.testing.assert_allclose(R_from_q_xyzw(q_xyzw_from_R(R)), R, atol=1e-12)
    q = rng.normal(size=(4, 4))
    np.testing.assert_array_equal(q_xyzw_from_q_wxyz(q_wxyz_from_q_xyzw(q)), q)


def test_paper_q_r_h_is_180_about_z() -> None:
    # The paper's [eta, eps] = [0, 0, 0, 1] (scalar first) is q_xyzw = [0, 0, 1, 0].
    q_xyzw = q_xyzw_from_q_wxyz([0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(q_xyzw, [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(R_from_q_xyzw(q_xyzw), np.diag([-1.0, -1.0, 1.0]), atol=1e-15)


def test_continuous_quaternions_remove_sign_flips(rng: np.random.Generator) -> None:
    q = Rotation.from_rotvec(np.linspace(0, 3, 100)[:, None] * [0, 0, 1]).as_quat()
    flipped = q * rng.choice([-1.0, 1.0], size=(100, 1))
    out = continuous_q_xyzw(flipped)
    assert np.all(np.einsum("ij,ij->i", out[1:], out[:-1]) > 0)
    np.testing.assert_allclose(np.abs(out), np.abs(q))


def test_transform_wrench_matches_lever_arm(rng: np.random.Generator) -> None:
    R = Rotation.random(random_state=rng).as_matrix()
    p = rng.normal(size=3)
    f_s, tau_s = rng.normal(size=3), rng.normal(size=3)
    f_r, tau_r = transform_wrench(f_s, tau_s, R, p)
    # Independent: a force f at point p plus a couple tau, summed about r's origin.
    np.testing.assert_allclose(f_r, R @ f_s)
    np.testing.assert_allclose(tau_r, R @ tau_s + np.cross(p, R @ f_s))


def test_grasp_velocity_map_is_rigid_body_velocity(rng: np.random.Generator) -> None:
    v, w, p = rng.normal(size=(3, 3))
    twist_b = grasp_velocity_map(p) @ np.concatenate([v, w])
    np.testing.assert_allclose(twist_b[:3], velocity_at_point(v, w, p))
    np.testing.assert_allclose(twist_b[3:], w)


def test_bad_shapes_raise_frame_error() -> None:
    with pytest.raises(FrameError, match=r"expected shape \(\.\.\., 3\)"):
        skew([1.0, 2.0])
    with pytest.raises(FrameError, match="non-zero"):
        R_from_q_xyzw([0.0, 0.0, 0.0, 0.0])


def test_shape_errors_name_the_argument() -> None:
    from phri_analysis import frames as fr

    z3, z4 = np.zeros(3), np.zeros(4)
    R = np.eye(3)
    cases = [
        (lambda: fr.as_vectors(z4), r"^vector: expected shape \(\.\.\., 3\), got \(4,\)"),
        (lambda: fr.skew(z4), r"^skew: expected shape \(\.\.\., 3\)"),
        (lambda: fr.unskew(np.zeros((3, 4))), r"^unskew: expected shape \(\.\.\., 3, 3\)"),
        (lambda: fr.R_from_q_xyzw(z3), r"^q_xyzw: expected shape \(\.\.\., 4\)"),
        (lambda: fr.q_xyzw_from_R(np.zeros((3, 4))), r"^R: expected shape \(\.\.\., 3, 3\)"),
        (lambda: fr.q_xyzw_from_q_wxyz(z3), r"^q_wxyz: expected shape"),
        (lambda: fr.q_wxyz_from_q_xyzw(z3), r"^q_xyzw: expected shape"),
        (lambda: fr.continuous_q_xyzw(z3), r"^q_xyzw: expected shape"),
        (lambda: fr.transform_wrench(z4, z3, R, z3), r"^f_s: expected"),
        (lambda: fr.transform_wrench(z3, z4, R, z3), r"^tau_s: expected"),
        (lambda: fr.transform_wrench(z3, z3, R, z4), r"^p_r_s: expected"),
        (lambda: fr.velocity_at_point(z4, z3, z3), r"^v_a: expected"),
        (lambda: fr.velocity_at_point(z3, z4, z3), r"^omega: expected"),
        (lambda: fr.velocity_at_point(z3, z3, z4), r"^p_a_b: expected"),
        (lambda: fr.grasp_velocity_map(z4), r"^p_a_b: expected shape \(\.\.\., 3\)"),
        (lambda: fr.grasp_velocity_map(np.zeros((2, 3))), r"^p_a_b: expected shape \(3,\)"),
        (lambda: fr.R_from_q_xyzw([0.0, 0, 0, 0]), r"^q_xyzw: quaternions must be finite"),
    ]
    for call, pattern in cases:
        with pytest.raises(FrameError, match=pattern):
            call()


def test_batched_and_single_shapes(rng: np.random.Generator) -> None:
    from phri_analysis.frames import skew, unskew

    w = rng.normal(size=(5, 3))
    np.testing.assert_array_equal(unskew(skew(w)), w)  # (5, 3, 3) -> (5, 3)
    R = Rotation.random(random_state=rng).as_matrix()
    assert q_xyzw_from_R(R).shape == (4,)
    q = np.array([0.1, 0.2, 0.3, 0.9])
    np.testing.assert_array_equal(q_wxyz_from_q_xyzw(q), [0.9, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(q_xyzw_from_q_wxyz([0.9, 0.1, 0.2, 0.3]), q)
    # one zero quaternion in a batch is an error, not hidden by the others' norm
    with pytest.raises(FrameError, match="finite and non-zero"):
        R_from_q_xyzw([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])


def test_q_from_R_is_canonical() -> None:
    """w ≥ 0, and for a half turn (w = 0) the first non-zero component positive."""
    half_x = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(q_xyzw_from_R(half_x), [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    Rs = Rotation.from_rotvec(np.array([[0, 0, 3.0], [0, 0, -3.0], [2.0, -1, 0]])).as_matrix()
    assert np.all(q_xyzw_from_R(Rs)[:, 3] >= 0)


def test_continuous_q_keeps_the_first_sample() -> None:
    from phri_analysis.frames import continuous_q_xyzw

    q = np.array([[0.0, 0.0, 0.6, 0.8], [0.0, 0.0, -0.62, -0.78], [0.0, 0.0, 0.64, 0.77]])
    out = continuous_q_xyzw(q)
    np.testing.assert_array_equal(out[0], q[0])
    np.testing.assert_array_equal(out[1], -q[1])
    np.testing.assert_array_equal(out[2], q[2])
    np.testing.assert_array_equal(continuous_q_xyzw(q[:1]), q[:1])
    assert continuous_q_xyzw(np.zeros((0, 4))).shape == (0, 4)
    np.testing.assert_array_equal(continuous_q_xyzw(q[0]), q[0])  # one sample, (4,)


def test_as_vectors_returns_float64() -> None:
    from phri_analysis.frames import as_vectors

    out = as_vectors([1, 2, 3])
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [1.0, 2.0, 3.0])
