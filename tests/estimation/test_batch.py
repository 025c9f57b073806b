"""Batch estimators: exact recovery, unexcited directions, consistency, offsets, honest errors."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.dynamics import check_consistency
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
from phri_analysis.estimation.batch import correlation_window
from tests.estimation.synth import body_theta, problem, smooth_noise

METHODS = ["ols", "wls", "tls", "consistent"]
#: Held still with gravity along z of r, with offsets: nothing inertial is separable.
STATIC_WITH_OFFSETS = {
    "m", "c_x", "c_y", "c_z", "J_xx", "J_xy", "J_xz", "J_yy", "J_yz", "J_zz",
    "b_fz", "b_tx", "b_ty",
}  # fmt: skip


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
    # gravity fixed along z of r: m g₀ and b_fz, m c_x, m c_y and b_ty, b_tx are confounded
    assert set(fit.ident.unidentifiable) == STATIC_WITH_OFFSETS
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


def _pseudo_inertia(th: np.ndarray) -> np.ndarray:
    """4×4 pseudo-inertia [[½ tr(J) I - J, h], [hᵀ, m]] (Wensing et al. 2017), written out."""
    J = np.array([[th[4], th[5], th[6]], [th[5], th[7], th[8]], [th[6], th[8], th[9]]])
    P = np.zeros((4, 4))
    P[:3, :3] = 0.5 * np.trace(J) * np.eye(3) - J
    P[:3, 3] = P[3, :3] = th[1:4]
    P[3, 3] = th[0]
    return P


def _theta_of_pseudo(P: np.ndarray) -> np.ndarray:
    J = np.trace(P[:3, :3]) * np.eye(3) - P[:3, :3]
    return np.r_[P[3, 3], P[:3, 3], J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]]


@pytest.mark.parametrize("seed", [1, 2, 5, 6])
def test_consistent_fit_improves_on_its_projected_start(seed: int) -> None:
    """A thin plate whose WLS estimate is not realisable.  The consistent fit starts from
    the WLS estimate projected onto the realisable set (negative pseudo-inertia
    eigenvalues clipped); its own WLS cost must be well below that start's and not
    below the unconstrained minimum, and its result realisable."""
    from phri_analysis.dynamics import InertialParameters

    r = np.random.default_rng(seed)
    Jc = np.diag([0.004, 0.02, 0.024])  # J_zz ≈ J_xx + J_yy: on the boundary
    theta = InertialParameters.from_com_inertia(2.0, [0.2, 0.01, 0.0], Jc).theta
    Phi, y, _, _ = problem(r, 400, case="full", sigma=(0.5, 0.1), theta=theta)
    wls = fit_wls(Phi, y)
    cons = fit_consistent(Phi, y)
    lam, V = np.linalg.eigh(_pseudo_inertia(wls.theta))
    assert lam[0] < 0  # the situation the consistent fit is for
    start = _theta_of_pseudo((V * np.maximum(lam, 0.0)) @ V.T)
    W = cons.weights
    s = np.ones(len(y)) if cons.sample_weight is None else cons.sample_weight

    def cost(th: np.ndarray) -> float:
        e = y - Phi @ th
        return float(np.einsum("n,ni,ij,nj->", s, e, W, e))

    c_min, c_start, c_cons = cost(wls.theta), cost(start), cost(cons.theta)
    assert c_start > c_min * (1 + 1e-4)
    assert c_cons >= c_min * (1 - 1e-12)
    assert c_cons < c_min + 0.5 * (c_start - c_min), (c_min, c_start, c_cons)
    scale = float(np.max(np.abs(_pseudo_inertia(cons.theta))))
    assert np.linalg.eigvalsh(_pseudo_inertia(cons.theta))[0] >= -1e-12 * scale
    assert check_consistency(cons.theta).consistent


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


@pytest.mark.parametrize("rho", [0.8, 0.9])
def test_correlation_window_is_three_autocorrelation_times(rho: float) -> None:
    """AR(1) residuals, autocorrelation ρᵏ: the batch length is 3 integrated
    autocorrelation times, τ = 1 + 2 Σ ρᵏ summed up to the first lag where ρᵏ < 0.05
    (the truncation of the docstring), computed here from the known ρᵏ."""
    from scipy.signal import lfilter

    r = np.random.default_rng(77)
    e = lfilter([1.0], [1.0, -rho], r.standard_normal((200_000, 3)), axis=0)
    k_stop = int(np.ceil(np.log(0.05) / np.log(rho)))  # first k with ρᵏ < 0.05
    tau = 1.0 + 2.0 * sum(rho**k for k in range(1, k_stop))
    L = correlation_window(e)
    assert abs(L - 3.0 * tau) <= 0.05 * 3.0 * tau + 1, (L, tau)
    assert correlation_window(r.standard_normal((5000, 6))) == 1  # white: no batching


def test_huber_weights_are_three_median_residuals() -> None:
    """Gross errors on 1 % of the samples: each gets the weight min(1, 3 r̃ / r) of its
    whitened residual norm r over the median r̃ (computed here from the known errors);
    every clean Gaussian sample keeps weight one."""
    r = np.random.default_rng(3)
    sd = np.array([0.1] * 3 + [0.01] * 3)
    Phi, y, theta, _ = problem(r, 3000, case="full")
    E = r.standard_normal((3000, 6)) * sd
    bad = r.choice(3000, 30, replace=False)
    E[bad] += r.uniform(5, 20, (30, 1)) * r.choice([-1.0, 1.0], (30, 6)) * sd
    fit = fit_wls(Phi, y + E, weights=1 / sd**2)
    norm = np.sqrt(np.mean((E / sd) ** 2, axis=1))
    expected = np.minimum(1.0, 3.0 * np.median(norm) / norm)
    assert fit.sample_weight is not None
    np.testing.assert_allclose(fit.sample_weight[bad], expected[bad], rtol=0.02)
    clean = np.setdiff1d(np.arange(3000), bad)
    assert np.all(fit.sample_weight[clean] == 1.0)
    assert fit.downweighted_fraction == pytest.approx(np.mean(expected < 0.5))
    np.testing.assert_allclose(fit.theta, theta, rtol=0.05, atol=0.05 * np.abs(theta).max())


def test_sensor_weights_change_the_fit_but_not_the_noise_free_answer(
    rng: np.random.Generator,
) -> None:
    Phi, y, theta, _ = problem(rng, 800, case="full")
    w = np.array([1 / 0.15**2] * 3 + [1 / 0.01**2] * 3)
    fit = fit_wls(Phi, y, weights=w)
    np.testing.assert_allclose(fit.weights, np.diag(w))
    np.testing.assert_allclose(fit.theta, theta, rtol=1e-6, atol=1e-9)


def test_tls_beats_ols_when_the_regressor_is_noisy() -> None:
    """Errors in variables: every column of Φ carries noise in proportion to its size
    (30 %), as does y.  OLS is biased (attenuated) by the noise in Φ and so is WLS,
    whose weights only see y; TLS (Kubus et al. 2008), which models errors in Φ, is not.
    Error measured in wrench units (each parameter times its column's RMS)."""
    ratios = []
    for seed in range(6):
        r = np.random.default_rng(500 + seed)
        Phi, y, theta, _ = problem(r, 3000, case="full")
        col = np.sqrt(np.mean(Phi**2, axis=(0, 1)))  # (10,) RMS of each column
        Phi_noisy = Phi + 0.3 * col * r.standard_normal(Phi.shape)
        y_noisy = y + 0.3 * np.sqrt(np.mean(y**2)) * r.standard_normal(y.shape)
        err = {
            m: np.linalg.norm((fit_batch(Phi_noisy, y_noisy, method=m).theta - theta) * col)
            for m in ("ols", "wls", "tls")
        }
        assert err["tls"] < err["ols"], (seed, err)
        assert err["tls"] < err["wls"], (seed, err)
        ratios.append(err["tls"] / err["ols"])
    assert np.mean(ratios) < 0.6, ratios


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
