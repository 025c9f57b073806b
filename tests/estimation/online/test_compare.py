"""compare_online: the scores against independent computations."""

from __future__ import annotations

import json

import numpy as np
import pytest

from phri_analysis.dynamics import InertialParameters
from phri_analysis.errors import EstimationError
from phri_analysis.estimation.online import OnlineTrajectory
from phri_analysis.estimation.online.compare import _score, errors_over_time


def _body() -> np.ndarray:
    return InertialParameters.from_com_inertia(
        2.0, np.array([0.3, 0.0, 0.01]), np.diag([0.02, 0.1, 0.11])
    ).theta


def test_errors_over_time_by_hand() -> None:
    ref = _body()
    est = ref.copy()
    est[0] *= 1.02  # mass +2 %: the CoM m c / m shifts by -2 %
    est[4] += 0.011  # J_xx + 0.011 kg m² = 10 % of J_max = 0.11
    err = errors_over_time(est[None], ref)[0]
    assert err[0] == pytest.approx(2.0)
    assert err[1] == pytest.approx(1000 * 0.3 * (1 - 1 / 1.02))
    assert err[2] == pytest.approx(10.0)


def _traj(theta: np.ndarray, std: np.ndarray) -> OnlineTrajectory:
    n = theta.shape[0]
    return OnlineTrajectory(
        method="x",
        t_s=np.arange(n) * 1e-3 + 0.15,
        theta=theta,
        theta_std=std,
        realisable=np.ones(n, dtype=bool),
        seconds=n * 2e-6,
    )


def test_converged_means_staying_there() -> None:
    ref = _body()
    n = 3000
    theta = np.tile(ref, (n, 1))
    theta[:500, 0] *= 1.5  # mass wrong until 0.5 s
    theta[1200, 4] += 0.5  # one excursion of the inertia at 1.2 s
    std = np.full((n, 10), 0.01)
    s = _score(_traj(theta, std), ref)
    assert s.t_converge_s == pytest.approx(1.201)
    assert s.errors_at[1.0]["mass_pct"] == 0.0
    assert s.us_per_sample == pytest.approx(2.0)
    theta[-1, 0] *= 2.0
    assert _score(_traj(theta, std), ref).t_converge_s is None


def test_calibration_is_the_rms_of_error_over_std() -> None:
    ref = _body()
    rng = np.random.default_rng(0)
    n = 4000
    std = np.full((n, 10), 1e-3)
    theta = ref + rng.normal(size=(n, 10)) * 2e-3  # errors twice the std
    s = _score(_traj(theta, std), ref)
    assert s.z_rms == pytest.approx(2.0, rel=0.05)
    assert s.meets(10.0) is False  # z 2.0 is on the edge; CoM etc. fine
    d = s.to_dict()
    json.dumps(d)
    assert d["method"] == "x"


def test_reference_must_be_a_body() -> None:
    with pytest.raises(EstimationError, match="not a body"):
        errors_over_time(np.zeros((1, 10)), np.zeros(10))
