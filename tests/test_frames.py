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
