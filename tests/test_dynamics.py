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
    with pytest.raises(
        FrameError, match=r"^theta: mass is zero, the centre of mass is undefined$"
    ):
        inertial_from_theta(np.zeros(10))


@pytest.mark.parametrize("bad", ["a", "g", "omega", "omega_dot"])
def test_regressor_error_names_the_bad_input(bad: str) -> None:
    args = {n: np.zeros(3) for n in ("a", "g", "omega", "omega_dot")}
    args[bad] = np.zeros(4)
    with pytest.raises(FrameError, match=rf"^{bad}: expected shape \(\.\.\., 3\), got \(4,\)"):
        regressor(**args)


def test_shape_errors_name_the_quantity() -> None:
    from phri_analysis.dynamics import vector_from_inertia

    cases = [
        (lambda: vector_from_inertia(np.zeros((3, 4))), r"^inertia: expected shape"),
        (lambda: inertia_from_vector(np.zeros(5)), r"^J': expected shape \(\.\.\., 6\)"),
        (lambda: theta_from_pseudo_inertia(np.zeros((3, 3))), r"^pseudo-inertia: expected"),
        (lambda: predict_wrench(np.zeros(9), np.zeros((6, 10))), r"^theta: expected"),
        (lambda: pseudo_inertia(np.zeros(9)), r"^theta: expected"),
        (lambda: check_consistency(np.zeros(9)), r"^theta: expected"),
        (lambda: inertial_from_theta(np.zeros(9)), r"^theta: expected"),
        (lambda: dot_matrix(np.zeros(2)), r"^\[\.a\]: expected"),
        (lambda: InertialParameters.from_com_inertia(1.0, [0, 0], np.eye(3)), r"^com_m: "),
    ]
    for call, pattern in cases:
        with pytest.raises(FrameError, match=pattern):
            call()


def test_inertia_vector_layout_batched_and_float(rng: np.random.Generator) -> None:
    """J' = [J_xx, J_xy, J_xz, J_yy, J_yz, J_zz] over a batch (N, 3, 3) <-> (N, 6)."""
    from phri_analysis.dynamics import vector_from_inertia

    J = np.stack([random_body(rng)[2] for _ in range(4)])
    J = 0.5 * (J + J.transpose(0, 2, 1))  # exactly symmetric
    v = vector_from_inertia(J)
    assert v.shape == (4, 6)
    np.testing.assert_array_equal(v[:, 0], J[:, 0, 0])
    np.testing.assert_array_equal(v[:, 1], J[:, 0, 1])
    np.testing.assert_array_equal(v[:, 4], J[:, 1, 2])
    np.testing.assert_array_equal(inertia_from_vector(v), J)
    assert vector_from_inertia(np.eye(3, dtype=int)).dtype == np.float64


def test_row_shaped_inputs_give_one_body() -> None:
    """A CoM (1, 3) or θ (1, 10), e.g. one row of a table, is one body."""
    p = InertialParameters.from_com_inertia(2.0, [[0.1, -0.2, 0.3]], np.eye(3) * 0.01)
    assert p.com_m.shape == (3,)
    assert p.inertia_kg_m2.shape == (3, 3)
    q = inertial_from_theta(p.theta[None, :])
    assert q.com_m.shape == (3,)
    np.testing.assert_allclose(q.com_m, [0.1, -0.2, 0.3])
    np.testing.assert_allclose(pseudo_inertia(p.theta[None, :]), pseudo_inertia(p.theta))
    assert check_consistency(p.theta[None, :]).consistent


def test_nan_report_says_why() -> None:
    report = check_consistency(np.full(10, np.nan))
    assert report.consistent is False
    assert report.failures == ("theta contains NaN or inf",)
    assert np.isnan(report.min_eigenvalue)
    assert report.principal_moments_kg_m2.shape == (3,)
    assert np.all(np.isnan(report.principal_moments_kg_m2))


def test_inertial_parameters_equality() -> None:
    a = InertialParameters.from_com_inertia(1.0, [0.1, 0.0, 0.0], np.eye(3) * 0.01)
    same = InertialParameters.from_com_inertia(1.0, [0.1, 0.0, 0.0], np.eye(3) * 0.01)
    assert a == same
    assert a != InertialParameters(2.0, a.com_m, a.inertia_kg_m2)
    assert a != InertialParameters(1.0, a.com_m + 0.1, a.inertia_kg_m2)
    assert a != InertialParameters(1.0, a.com_m, a.inertia_kg_m2 * 2)
    assert a != "a body"
    assert a.__eq__(object()) is NotImplemented


def _theta(m: float, Jc_diag: list[float]) -> np.ndarray:
    return InertialParameters.from_com_inertia(m, [0.0, 0.0, 0.0], np.diag(Jc_diag)).theta


def test_consistency_reports_each_failure_exactly() -> None:
    """Exact binary fractions, so each boundary is hit exactly."""
    good = check_consistency(_theta(1.0, [0.25, 0.5, 0.625]))
    assert good.consistent
    np.testing.assert_array_equal(good.principal_moments_kg_m2, [0.25, 0.5, 0.625])
    # zero mass: a failure, not an exception; no principal moments
    zero = check_consistency(np.r_[0.0, np.zeros(3), 0.25, 0, 0, 0.5, 0, 0.625])
    assert zero.failures[0] == "mass 0 kg is not positive"
    assert zero.principal_moments_kg_m2.shape == (3,)
    assert np.all(np.isnan(zero.principal_moments_kg_m2))
    # a negative principal moment about the CoM, printed to 4 significant digits
    neg = check_consistency(_theta(1.0, [-0.012345, 0.5, 0.625]))
    assert neg.failures[0] == (
        "inertia about the CoM is not positive definite "
        "(principal moments [-0.0123  0.5     0.625 ] kg m²)"
    )
    # a zero principal moment is not positive either
    flat = check_consistency(_theta(1.0, [0.0, 0.5, 0.5]))
    assert flat.failures[0].startswith("inertia about the CoM is not positive definite")
    # J3 = J1 + J2 exactly: the triangle holds (with equality), the pseudo-inertia is
    # singular, λ_min = 0
    edge = check_consistency(_theta(1.0, [0.25, 0.5, 0.75]))
    assert edge.failures == ("pseudo-inertia is not positive definite (λ_min = 0)",)
    # within tol of the triangle, but the pseudo-inertia is indefinite
    near = check_consistency(_theta(1.0, [0.25, 0.5, 0.765625]), tol=0.03125)
    assert near.failures == ("pseudo-inertia is not positive definite (λ_min = -0.00781)",)
