"""Straightforward per-sample reference implementations (the tests' ground truth)."""

from __future__ import annotations

import numpy as np


def rls_per_sample(
    Phi: np.ndarray, y: np.ndarray, delta: np.ndarray, *, theta0=None, P0: float = 100.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """docs/MATH.md (21) one sample at a time: theta (N, 10), diag P (N, 10), P (N, 10, 10)."""
    n = Phi.shape[0]
    theta = np.ones(10) if theta0 is None else np.array(theta0, dtype=float)
    P = P0 * np.eye(10)
    I6, I10 = np.eye(6), np.eye(10)
    out_t = np.empty((n, 10))
    out_P = np.empty((n, 10, 10))
    for k in range(n):
        phi, d = Phi[k], delta[k]
        K = P @ phi.T @ np.linalg.inv(d * I6 + phi @ P @ phi.T)
        theta = theta + K @ (y[k] - phi @ theta)
        P = (I10 - K @ phi) @ P / d
        out_t[k] = theta
        out_P[k] = P
    return out_t, np.diagonal(out_P, axis1=1, axis2=2).copy(), out_P


def rls_information_per_sample(
    Phi: np.ndarray, y: np.ndarray, delta: np.ndarray, *, p_max: float, P0: float = 100.0
) -> tuple[np.ndarray, np.ndarray]:
    """Information form with the windup guard, one sample at a time."""
    n = Phi.shape[0]
    A = np.eye(10) / P0
    b = A @ np.ones(10)
    th = np.empty((n, 10))
    pd = np.empty((n, 10))
    for k in range(n):
        d = delta[k]
        A = d * A + Phi[k].T @ Phi[k] + (1 - d) / p_max * np.eye(10)
        b = d * b + Phi[k].T @ y[k] + (1 - d) / p_max * np.ones(10)
        th[k] = np.linalg.solve(A, b)
        pd[k] = np.diag(np.linalg.inv(A))
    return th, pd
