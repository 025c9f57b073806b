"""Derivatives of orientation on SO(3) from relative rotations (never Euler angles).

On a uniform grid with period ``dt`` the relative rotation between
neighbours, ``log(R_kᵀ R_{k+1}) / dt``, is the body-frame angular velocity at
the half sample ``k + ½`` (to O(dt²)); its rotation axis is the same in frame
``k`` and ``k+1``, so it is a body-frame vector.  Centred averages and
differences of these give ``ω`` and ``ω̇`` at the samples, both in ``r``
(docs/MATH.md "Kinematic inputs").  These raw, noisy derivatives are then filtered
with the shared Kalman operator (:mod:`phri_analysis.preprocess.filtering`),
which is the same as taking the derivative states of that Kalman filter.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from phri_analysis.errors import PreprocessError
from phri_analysis.frames import continuous_q_xyzw

__all__ = ["body_rates", "second_difference", "slerp_q_xyzw"]

Array = NDArray[np.float64]


def slerp_q_xyzw(t_s: ArrayLike, q_xyzw: ArrayLike, t_new_s: ArrayLike) -> Array:
    """Spherical-linear interpolation of orientations; sign of the input irrelevant.

    t_s : (M,) increasing; q_xyzw : (M, 4); t_new_s : (N,) within ``t_s``.
    Returns (N, 4) unit quaternions, sign-continuous.
    """
    t = np.asarray(t_s, dtype=np.float64)
    tn = np.asarray(t_new_s, dtype=np.float64)
    if len(t) < 2:
        msg = "slerp: need at least two orientation samples"
        raise PreprocessError(msg)
    rot = Rotation.from_quat(np.asarray(q_xyzw, dtype=np.float64))
    out = Slerp(t, rot)(np.clip(tn, t[0], t[-1])).as_quat()
    return continuous_q_xyzw(out)


def second_difference(x: ArrayLike, dt_s: float) -> Array:
    """Centred second difference along axis 0, edges copied from their neighbours."""
    arr = np.asarray(x, dtype=np.float64)
    out = np.empty_like(arr)
    if len(arr) < 3:
        out[:] = 0.0
        return out
    out[1:-1] = (arr[2:] - 2.0 * arr[1:-1] + arr[:-2]) / dt_s**2
    out[0], out[-1] = out[1], out[-2]
    return out


def body_rates(q_w_r_xyzw: ArrayLike, dt_s: float) -> tuple[Array, Array]:
    """Raw body-frame angular velocity and acceleration on a uniform grid.

    q_w_r_xyzw : (N, 4), N ≥ 3; dt_s : grid period (s).
    Returns ``(omega, omega_dot)``, each (N, 3), in r (rad/s, rad/s²).
    """
    q = np.asarray(q_w_r_xyzw, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4 or len(q) < 3:
        msg = f"body_rates: expected (N >= 3, 4) quaternions, got {q.shape}"
        raise PreprocessError(msg)
    rot = Rotation.from_quat(q)
    # ω at k + ½ in body coordinates (relative rotation R_kᵀ R_{k+1})
    w_half = (rot[:-1].inv() * rot[1:]).as_rotvec() / dt_s
    omega = np.empty((len(q), 3))
    omega[1:-1] = 0.5 * (w_half[:-1] + w_half[1:])
    omega[0], omega[-1] = w_half[0], w_half[-1]
    omega_dot = np.empty((len(q), 3))
    omega_dot[1:-1] = (w_half[1:] - w_half[:-1]) / dt_s
    omega_dot[0], omega_dot[-1] = omega_dot[1], omega_dot[-2]
    return omega, omega_dot
