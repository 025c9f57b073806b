from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from phri_analysis.dynamics import (
    InertialParameters,
    check_consistency,
    dot_matrix,
    inertia_from_vector,
    inertial_from_theta,
    predict_wrench,
    pseudo_inertia,
    regressor,
    theta_from_inertial,
    theta_from_pseudo_inertia,
)
from phri_analysis.errors import FrameError
from tests.conftest import random_body

G_W = np.array([0.0, 0.0, -9.81])


def newton_euler_in_world(mass, com_r, J_c_r, R_w_r, a_w, omega_w, omega_dot_w):
    """Total wrench on the body about r's origin, computed in the world frame.

    Independent of the regressor: Newton at the CoM, Euler about the CoM with
    the world-frame inertia, then the torque moved to r's origin.
    """
    c_w = R_w_r @ com_r
    I_w = R_w_r @ J_c_r @ R_w_r.T
    a_com = a_w + np.cross(omega_dot_w, c_w) + np.cross(omega_w, np.cross(omega_w, c_w))
    f_w = mass * (a_com - G_W)
    tau_com_w = I_w @ omega_dot_w + np.cross(omega_w, I_w @ omega_w)
    tau_r_w = tau_com_w + np.cross(c_w, f_w)
    return np.concatenate([R_w_r.T @ f_w, R_w_r.T @ tau_r_w])


def test_regressor_matches_newton_euler(rng: np.random.Generator) -> None:
    worst = 0.0
    for _ in range(200):
        mass, com, J_c = random_body(rng)
        theta = InertialParameters.from_com_inertia(mass, com, J_c).theta
        R_w_r = Rotation.random(random_state=rng).as_matrix()
        a_w, omega_w, omega_dot_w = rng.normal(scale=[2.0, 1.5, 5.0], size=(3, 3)).T.T
        expected = newton_euler_in_world(mass, com, J_c, R_w_r, a_w, omega_w, omega_dot_w)
        Phi = regressor(R_w_r.T @ a_w, R_w_r.T @ G_W, R_w_r.T @ omega_w, R_w_r.T @ omega_dot_w)
        assert Phi.shape == (6, 10)
        worst = max(worst, float(np.max(np.abs(Phi @ theta - expected))))
    assert worst < 1e-12 * 100  # wrenches of order 100 N


def test_regressor_vectorised_equals_single(rng: np.random.Generator) -> None:
    a, g, w, wd = rng.normal(size=(4, 7, 3))
    Phi = regressor(a, g, w, wd)
    assert Phi.shape == (7, 6, 10)
    for k in range(7):
        np.testing.assert_array_equal(Phi[k], regressor(a[k], g[k], w[k], wd[k]))
    theta = rng.normal(size=10)
    np.testing.assert_allclose(predict_wrench(theta, Phi), Phi @ theta)


def test_static_check_of_math_md() -> None:
    # Held still: y = [-m g; (m c) × (-g)].
    params = InertialParameters.from_com_inertia(3.16, [0.324, 0.0, 0.004], np.eye(3) * 0.1)
    z = np.zeros(3)
    y = regressor(z, G_W, z, z) @ params.theta
    mc = params.mass_kg * params.com_m
    np.testing.assert_allclose(y, np.concatenate([-params.mass_kg * G_W, np.cross(mc, -G_W)]))


def test_dot_matrix_gives_J_times_a(rng: np.random.Generator) -> None:
    J_vec, a = rng.normal(size=6), rng.normal(size=3)
    np.testing.assert_allclose(dot_matrix(a) @ J_vec, inertia_from_vector(J_vec) @ a)


@settings(max_examples=50)
@given(st.integers(0, 2**32 - 1))
def test_theta_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mass, com, J_c = random_body(rng)
    params = InertialParameters.from_com_inertia(mass, com, J_c)
    back = inertial_from_theta(theta_from_inertial(params))
    assert back.mass_kg == pytest.approx(mass)
    np.testing.assert_allclose(back.com_m, com, atol=1e-14)
    np.testing.assert_allclose(back.inertia_com_kg_m2, J_c, atol=1e-12)
    np.testing.assert_allclose(
        theta_from_pseudo_inertia(pseudo_inertia(params.theta)), params.theta
    )


def test_parallel_axis_for_a_point_mass() -> None:
    # A point mass m at c: J about r is m (|c|² I - c cᵀ).
    c = np.array([0.3, -0.2, 0.1])
    params = InertialParameters.from_com_inertia(2.0, c, np.zeros((3, 3)))
    np.testing.assert_allclose(params.inertia_kg_m2, 2.0 * (c @ c * np.eye(3) - np.outer(c, c)))


def test_consistency_accepts_real_bodies(rng: np.random.Generator) -> None:
    for _ in range(50):
        report = check_consistency(InertialParameters.from_com_inertia(*random_body(rng)).theta)
        assert report.consistent, report.failures


def test_consistency_rejects_non_positive_mass() -> None:
    theta = InertialParameters.from_com_inertia(1.0, [0.1, 0, 0], np.eye(3) * 0.01).theta
    theta = theta.copy()
    theta[0] = -0.5
    report = check_consistency(theta)
    assert not report
    assert any("mass" in f for f in report.failures)


def test_consistency_rejects_triangle_inequality_with_positive_definite_J_c() -> None:
    J_c = np.diag([0.01, 0.01, 0.05])  # positive definite, but 0.01 + 0.01 < 0.05
    assert np.all(np.linalg.eigvalsh(J_c) > 0)
    report = check_consistency(InertialParameters.from_com_inertia(1.0, [0.2, 0, 0], J_c).theta)
    assert not report.consistent
    assert any("triangle" in f for f in report.failures)
    assert report.min_eigenvalue < 0


def test_consistency_rejects_nan() -> None:
    assert not check_consistency(np.full(10, np.nan)).consistent


def test_zero_mass_has_no_com() -> None:
    with pytest.raises(FrameError, match="mass is zero"):
        inertial_from_theta(np.zeros(10))
