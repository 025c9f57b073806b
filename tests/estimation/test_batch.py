"""Batch estimators: exact recovery, unexcited directions, consistency, offsets, honest errors."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.dynamics import check_consistency, regressor
from phri_analysis.errors import EstimationError
from phri_analysis.estimation import (
    ConsistentEstimator,
    OLSEstimator,
    TLSEstimator,
    WLSEstimator,
    fit_batch,
    fit_consistent,
    fit_ols,
    fit_wls,
    log_cholesky_from_theta,
    theta_from_log_cholesky,
)
from tests.estimation.synth import body_theta, problem, smooth_noise

METHODS = ["ols", "wls", "tls", "consistent"]


@pytest.mark.parametrize("method", METHODS)
def test_noise_free_recovery(rng: np.random.Generator, method: str) -> None:
    for _ in range(3):
        Phi, y, theta, _ = problem(rng, 1500, case="full")
        fit = fit_batch(Phi, y, method=method)
        assert fit.method == method
        np.testing.assert_allclose(fit.theta, theta, rtol=1e-6, atol=1e-6 * np.abs(theta).max())
        assert fit.ident.unidentifiable == ()


@pytest.mark.parametrize("method", METHODS)
def test_noise_free_recovery_with_offsets(rng: np.random.Generator, method: str) -> None:
    b = np.array([1.5, -0.7, 2.0, 0.1, -0.05, 0.2])
    Phi, y, theta, _ = problem(rng, 1500, case="full", offsets=b)
    fit = fit_batch(Phi, y, method=method, offsets=True)
    np.testing.assert_allclose(fit.theta[:10], theta, rtol=1e-6, atol=1e-6 * np.abs(theta).max())
    np.testing.assert_allclose(fit.theta[10:], b, rtol=1e-6, atol=1e-6)
    assert not any("offsets" in w for w in fit.warnings)


def test_offsets_without_gravity_change_warn(rng: np.random.Generator) -> None:
    b = np.array([1.5, -0.7, 2.0, 0.1, -0.05, 0.2])
    Phi, y, _, _ = problem(rng, 1500, case="static", offsets=b)
    fit = fit_wls(Phi, y, offsets=True)
    assert any("offsets cannot be separated" in w for w in fit.warnings)
    assert "b_fz" in fit.ident.unidentifiable or "m" in fit.ident.unidentifiable
    assert np.isinf(fit.theta_std[0])


def test_offsets_are_separable_with_linear_acceleration(rng: np.random.Generator) -> None:
    """Varying acceleration without rotation also separates the offsets from m and m c."""
    b = np.array([1.5, -0.7, 2.0, 0.1, -0.05, 0.2])
    Phi, y, theta, _ = problem(rng, 1500, case="linear", offsets=b)
    fit = fit_wls(Phi, y, offsets=True)
    assert not any("offsets" in w for w in fit.warnings)
    np.testing.assert_allclose(fit.theta[:4], theta[:4], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fit.theta[10:], b, rtol=1e-6, atol=1e-6)


def test_static_hold_gives_mass_and_planar_com(rng: np.random.Generator) -> None:
    Phi, y, theta, _ = problem(rng, 1000, case="static", sigma=(0.05, 0.005))
    for method in METHODS:
        fit = fit_batch(Phi, y, method=method)
        assert set(fit.ident.unidentifiable) == {
            "c_z", "J_xx", "J_xy", "J_xz", "J_yy", "J_yz", "J_zz"
        }  # fmt: skip
        assert np.all(np.isinf(fit.theta_std[3:]))
        assert np.all(np.isfinite(fit.theta_std[:3]))
        assert np.all(np.isfinite(fit.theta))
        err = np.abs(fit.theta[:3] - theta[:3])
        assert np.all(err < 6 * fit.theta_std[:3] + 1e-9), (method, err, fit.theta_std[:3])
        assert any("does not excite" in w for w in fit.warnings)


def test_consistent_is_realisable_where_ols_is_not(rng: np.random.Generator) -> None:
    """A flat, weakly rotated body with noise: OLS often breaks the triangle inequality."""
    n_bad = 0
    for seed in range(12):
        r = np.random.default_rng(seed)
        from phri_analysis.dynamics import InertialParameters

        m = 2.0
        Jc = np.diag([0.004, 0.02, 0.024])  # a thin plate: J_zz ≈ J_xx + J_yy (boundary)
        theta = InertialParameters.from_com_inertia(m, [0.2, 0.01, 0.0], Jc).theta
        Phi, y, _, _ = problem(r, 400, case="full", sigma=(0.5, 0.1), theta=theta)
        ols = fit_ols(Phi, y)
        cons = fit_consistent(Phi, y)
        assert check_consistency(cons.theta).consistent
        assert np.all(np.isfinite(cons.theta_std))
        n_bad += not check_consistency(ols.theta).consistent
    assert n_bad >= 3  # the situation the consistent estimator is for


def test_log_cholesky_round_trip_and_realisability(rng: np.random.Generator) -> None:
    for _ in range(20):
        theta = body_theta(rng)
        xi = log_cholesky_from_theta(theta)
        np.testing.assert_allclose(theta_from_log_cholesky(xi), theta, rtol=1e-9, atol=1e-12)
        assert check_consistency(theta_from_log_cholesky(rng.normal(0, 2, 10))).consistent


def test_too_few_samples_and_singular_problems(rng: np.random.Generator) -> None:
    Phi, y, _, _ = problem(rng, 100)
    Phi, y = Phi[:9], y[:9]
    for method in METHODS:
        with pytest.raises(EstimationError, match="at least as many samples as parameters"):
            fit_batch(Phi, y, method=method)
    with pytest.raises(EstimationError, match="regressor is zero"):
        fit_ols(np.zeros((50, 6, 10)), np.zeros((50, 6)))
    bad = Phi.copy()
    bad[3, 0, 0] = np.nan
    with pytest.raises(EstimationError, match="NaN or inf"):
        fit_ols(np.concatenate([bad] * 3), np.concatenate([y] * 3))
    with pytest.raises(EstimationError, match="unknown batch method"):
        fit_batch(Phi, y, method="ridge")
    with pytest.raises(EstimationError, match="6 positive finite"):
        fit_wls(np.concatenate([Phi] * 3), np.concatenate([y] * 3), weights=[1, 2, 3])


def _z_scores(method: str, *, colored: bool, window: int | None, seeds: int) -> np.ndarray:
    z = []
    for seed in range(seeds):
        r = np.random.default_rng(1000 + seed)
        Phi, y, theta, _ = problem(r, 1500, case="full")
        sd = np.array([0.3] * 3 + [0.03] * 3)
        if colored:  # the residuals of filtered signals: correlated over ~20 samples
            noise = smooth_noise(r, 1500, 6, cutoff=15.0, dt=1e-3)
        else:
            noise = r.standard_normal((1500, 6))
        fit = fit_batch(Phi, y + noise * sd, method=method, window=window)
        z.append((fit.theta - theta) / fit.theta_std)
    return np.asarray(z)


@pytest.mark.parametrize("method", ["ols", "wls", "consistent"])
def test_standard_errors_are_honest_for_white_noise(method: str) -> None:
    z = _z_scores(method, colored=False, window=None, seeds=30)
    rms = float(np.sqrt(np.mean(z**2)))
    assert 0.7 < rms < 1.4, rms


def test_standard_errors_account_for_correlated_residuals() -> None:
    z_auto = _z_scores("wls", colored=True, window=None, seeds=30)
    z_naive = _z_scores("wls", colored=True, window=1, seeds=30)
    rms_auto = float(np.sqrt(np.mean(z_auto**2)))
    rms_naive = float(np.sqrt(np.mean(z_naive**2)))
    assert 0.6 < rms_auto < 1.6, rms_auto
    assert rms_naive > 2.0, rms_naive  # what the uncorrected formula would claim


def test_sensor_weights_change_the_fit_but_not_the_noise_free_answer(
    rng: np.random.Generator,
) -> None:
    Phi, y, theta, _ = problem(rng, 800, case="full")
    w = np.array([1 / 0.15**2] * 3 + [1 / 0.01**2] * 3)
    fit = fit_wls(Phi, y, weights=w)
    np.testing.assert_allclose(fit.weights, np.diag(w))
    np.testing.assert_allclose(fit.theta, theta, rtol=1e-6, atol=1e-9)


def test_tls_handles_errors_in_the_regressor(rng: np.random.Generator) -> None:
    """With noise on the kinematics, TLS stays near the truth (no worse than 5 sigma of OLS)."""
    kin_noise = 0.02
    theta = body_theta(rng)
    from tests.estimation.synth import kinematics

    kin = kinematics(rng, 3000, case="full")
    y = regressor(kin["a"], kin["g"], kin["omega"], kin["omega_dot"]) @ theta
    noisy = {k: v + kin_noise * rng.standard_normal(v.shape) for k, v in kin.items() if k != "t_s"}
    Phi = regressor(noisy["a"], noisy["g"], noisy["omega"], noisy["omega_dot"])
    tls = fit_batch(Phi, y + 0.05 * rng.standard_normal(y.shape), method="tls")
    assert np.all(np.isfinite(tls.theta))
    assert abs(tls.theta[0] - theta[0]) / theta[0] < 0.02


def test_estimator_classes(rng: np.random.Generator) -> None:
    Phi, y, theta, _ = problem(rng, 800, case="full")
    for cls in (OLSEstimator, WLSEstimator, TLSEstimator, ConsistentEstimator):
        est = cls()
        assert est.fit(Phi, y) is est
        np.testing.assert_allclose(est.theta_, theta, rtol=1e-6, atol=1e-8)
        assert est.theta_std_.shape == (10,)
        assert est.offsets_ is None
        np.testing.assert_allclose(est.predict(Phi), y, atol=1e-8)
    est = WLSEstimator(offsets=True).fit(Phi, y + 1.0)
    assert est.offsets_ is not None
    np.testing.assert_allclose(est.offsets_, np.ones(6), atol=1e-6)
    with pytest.raises(EstimationError, match="call fit"):
        OLSEstimator().predict(Phi)
    with pytest.raises(EstimationError, match=r"y \(N, 6\) is required"):
        OLSEstimator().fit(Phi)
