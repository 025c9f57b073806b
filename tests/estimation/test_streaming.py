"""The chunked estimators against the whole-array ones (1e-9), on a preprocessed trial."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from phri_analysis.dynamics import regressor
from phri_analysis.estimation import estimate
from phri_analysis.estimation.streaming import FEATURE_BASIS, regressor_features
from phri_analysis.preprocess import TrialSignals, preprocess
from phri_analysis.simulate import simulate_identification

TOL = 1e-9


@pytest.fixture(scope="module")
def signals() -> TrialSignals:
    sim = simulate_identification(rng=np.random.default_rng(21), duration_s=8.0)
    return preprocess(sim.recording)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    fa, fb = np.asarray(a, float), np.asarray(b, float)
    fin = np.isfinite(fa)
    assert np.array_equal(fin, np.isfinite(fb))  # the same unidentifiable entries
    return float(np.max(np.abs(fa[fin] - fb[fin])) / np.max(np.abs(fa[fin])))


def test_features_reproduce_the_regressor(rng: np.random.Generator) -> None:
    k = rng.standard_normal((50, 4, 3))
    F = regressor_features(k[:, 0], k[:, 1], k[:, 2], k[:, 3])
    Phi = regressor(k[:, 0], k[:, 1], k[:, 2], k[:, 3])
    np.testing.assert_allclose(np.einsum("nm,mij->nij", F, FEATURE_BASIS), Phi, atol=1e-12)


# none divides the trial's length; 53 is shorter than the correlation window
@pytest.mark.parametrize("chunk", [777, 1001, 53])
@pytest.mark.parametrize(
    ("method", "offsets"), [("ols", False), ("wls", False), ("wls", True), ("consistent", False)]
)
def test_chunked_equals_whole(
    signals: TrialSignals, chunk: int, method: str, offsets: bool
) -> None:
    assert len(signals) % chunk != 0
    whole = estimate(signals, method=method, offsets=offsets, chunk_samples=0)
    part = estimate(signals, method=method, offsets=offsets, chunk_samples=chunk)
    assert _rel(whole.theta, part.theta) < TOL
    tol_cov = TOL
    if method == "consistent":
        # its standard errors are ill-conditioned in the whole-array path itself: a
        # 1e-15 change of y moves them by ~1e-6; the chunked path must be as close
        # to the whole one as the whole one is to itself
        nudged = replace(signals, y=signals.y * (1 + 1e-15))
        again = estimate(nudged, method=method, offsets=offsets, chunk_samples=0)
        tol_cov = max(
            TOL, 10 * _rel(whole.cov, again.cov), 10 * _rel(whole.theta_std, again.theta_std)
        )
    assert _rel(whole.theta_std, part.theta_std) < tol_cov
    assert _rel(whole.cov, part.cov) < tol_cov
    assert _rel(whole.residual_rms, part.residual_rms) < TOL
    assert whole.window == part.window
    assert whole.excitation.unidentifiable == part.excitation.unidentifiable
    assert _rel(whole.excitation.eigenvalues, part.excitation.eigenvalues) < TOL
    assert whole.warnings == part.warnings
    if offsets:
        assert _rel(whole.offsets, part.offsets) < TOL


def test_long_recordings_default_to_chunks(signals: TrialSignals) -> None:
    # longer than one default chunk: the default path is the chunked one, same result
    from phri_analysis.estimation import streaming

    assert len(signals) < streaming.DEFAULT_CHUNK_SAMPLES
    whole = estimate(signals, chunk_samples=0)
    default = estimate(signals)
    np.testing.assert_array_equal(whole.theta, default.theta)


def test_unsupported_method_falls_back(signals: TrialSignals) -> None:
    # tls and rls have no chunked form: chunk_samples is ignored, the whole arrays used
    a = estimate(signals, method="tls", chunk_samples=500)
    b = estimate(signals, method="tls", chunk_samples=0)
    np.testing.assert_array_equal(a.theta, b.theta)
