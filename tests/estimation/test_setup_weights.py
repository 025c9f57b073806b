"""``weights = "sensors"``: the covariance of y sums every sensor of the setup."""

from __future__ import annotations

import numpy as np

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.estimation.estimate import _sensor_weights


def _cov_one(p: list[float], sf: float, st: float) -> np.ndarray:
    """Σ of one sensor's isotropic noise moved to r: [f; τ + p × f], written out."""
    S = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    M = np.block([[np.eye(3), np.zeros((3, 3))], [S, np.eye(3)]])
    D = np.diag([sf**2] * 3 + [st**2] * 3)
    return M @ D @ M.T


def test_paper_weights_are_the_two_sensors() -> None:
    cfg = paper_setup()
    s = cfg.sensors
    C = _cov_one([0.0, 0.0, 0.0], s.force_sigma_n, s.torque_sigma_nm) + _cov_one(
        [0.775, 0.0, 0.0], s.force_sigma_n, s.torque_sigma_nm
    )
    np.testing.assert_allclose(_sensor_weights(cfg), np.linalg.inv(C), rtol=1e-12)


def test_wrist_weights_are_one_sensor_at_its_mounting() -> None:
    cfg = TrialConfig.from_mapping(
        {"ft_sensors": {"ft_wrist": {"topic": "/w", "p_r_s_m": [0.02, -0.01, 0.04]}}}
    )
    s = cfg.sensors
    C = _cov_one([0.02, -0.01, 0.04], s.force_sigma_n, s.torque_sigma_nm)
    np.testing.assert_allclose(_sensor_weights(cfg), np.linalg.inv(C), rtol=1e-12)
