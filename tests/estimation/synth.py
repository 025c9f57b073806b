"""Synthetic excitation kinematics for the estimation tests (no files, no simulator)."""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from phri_analysis.dynamics import InertialParameters, regressor
from tests.conftest import random_body

G_W = np.array([0.0, 0.0, -9.81])


def smooth_noise(
    rng: np.random.Generator, n: int, k: int, *, cutoff: float, dt: float
) -> np.ndarray:
    """Zero-phase low-pass filtered white noise (n, k), unit RMS per column."""
    sos = butter(2, cutoff, fs=1.0 / dt, output="sos")
    x = sosfiltfilt(sos, rng.standard_normal((n, k)), axis=0)
    return x / np.sqrt(np.mean(x**2, axis=0))


def kinematics(
    rng: np.random.Generator,
    n: int,
    *,
    dt: float = 1e-3,
    case: str = "full",
) -> dict[str, np.ndarray]:
    """Body-frame a, g, omega, omega_dot (n, 3) for the paper's cases.

    case: ``static`` (i), ``linear`` (ii, acceleration without rotation),
    ``axis_x`` (rotation about x only), ``full`` (iii, non-collinear rotation).
    """
    t = np.arange(n) * dt
    z = np.zeros((n, 3))
    g = np.tile(G_W, (n, 1))
    if case == "static":
        return {"a": z, "g": g, "omega": z, "omega_dot": z, "t_s": t}
    if case == "linear":
        a = 2.0 * smooth_noise(rng, n, 3, cutoff=2.0, dt=dt)
        return {"a": a, "g": g, "omega": z, "omega_dot": z, "t_s": t}
    w = 0.5 * smooth_noise(rng, n, 3, cutoff=2.0, dt=dt)
    if case == "axis_x":
        w[:, 1:] = 0.0
    wd = np.gradient(w, dt, axis=0)
    rotvec = np.cumsum(w, axis=0) * dt
    R_w_r = Rotation.from_rotvec(rotvec * 0.5)  # any smooth orientation will do
    g = R_w_r.inv().apply(G_W)
    if case == "axis_x":
        g = Rotation.from_rotvec(rotvec[:, :1] * np.array([[1.0, 0.0, 0.0]])).inv().apply(G_W)
    a = 1.0 * smooth_noise(rng, n, 3, cutoff=2.0, dt=dt)
    return {"a": a, "g": g, "omega": w, "omega_dot": wd, "t_s": t}


def body_theta(rng: np.random.Generator) -> np.ndarray:
    m, c, Jc = random_body(rng)
    return InertialParameters.from_com_inertia(m, c, Jc).theta


def problem(
    rng: np.random.Generator,
    n: int,
    *,
    case: str = "full",
    sigma: tuple[float, float] = (0.0, 0.0),
    theta: np.ndarray | None = None,
    offsets: np.ndarray | None = None,
    dt: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(Phi, y, theta, kinematics) with white noise of std sigma=(force, torque)."""
    kin = kinematics(rng, n, case=case, dt=dt)
    Phi = regressor(kin["a"], kin["g"], kin["omega"], kin["omega_dot"])
    th = body_theta(rng) if theta is None else theta
    y = Phi @ th
    if offsets is not None:
        y = y + offsets
    sd = np.array([sigma[0]] * 3 + [sigma[1]] * 3)
    y = y + rng.standard_normal((n, 6)) * sd
    return Phi, y, th, kin
