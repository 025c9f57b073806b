"""so3: the numpy quaternion algebra against scipy's Rotation / Slerp and analytic motion."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from phri_analysis.errors import PreprocessError
from phri_analysis.frames import R_from_q_xyzw, continuous_q_xyzw
from phri_analysis.preprocess.so3 import (
    body_rates,
    q_conj_xyzw,
    q_mul_xyzw,
    q_xyzw_from_rotvec,
    rotvec_from_q_xyzw,
    slerp_q_xyzw,
)
from tests.preprocess._synth import _omega_body, _rot


def _axes(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _q_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return np.hstack([axis * np.sin(0.5 * angle)[:, None], np.cos(0.5 * angle)[:, None]])


def _angles() -> np.ndarray:
    """Tiny, around both series thresholds, ordinary, and close to π (rad)."""
    return np.concatenate(
        [
            [0.0, 1e-300],
            np.logspace(-200, -2, 60),
            np.linspace(1.5e-4, 2.5e-4, 20),  # the log map's series threshold (|v| / w = 1e-4)
            np.linspace(0.9e-3, 1.1e-3, 20),  # the exp map's (1e-3 rad)
            np.linspace(0.01, 3.1, 60),
            np.pi - np.logspace(-15, -2, 30),
        ]
    )


def _sign_aligned(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return q * np.where(np.sum(q * ref, axis=-1) < 0, -1.0, 1.0)[..., None]


def test_product_and_conjugate(rng: np.random.Generator) -> None:
    p, q = Rotation.random(500, random_state=1), Rotation.random(500, random_state=2)
    pq = q_mul_xyzw(p.as_quat(), q.as_quat())
    np.testing.assert_allclose(pq, (p * q).as_quat(), rtol=0, atol=1e-15)
    # independent of scipy's product: R(p ⊗ q) = R_p R_q
    np.testing.assert_allclose(R_from_q_xyzw(pq), p.as_matrix() @ q.as_matrix(), atol=1e-14)
    # broadcast of one quaternion against a stack
    np.testing.assert_allclose(
        q_mul_xyzw(p.as_quat()[0], q.as_quat()), (p[0] * q).as_quat(), atol=1e-15
    )
    qq = q.as_quat()
    np.testing.assert_allclose(q_conj_xyzw(qq), q.inv().as_quat(), atol=0)
    ident = q_mul_xyzw(qq, q_conj_xyzw(qq))
    np.testing.assert_allclose(ident, np.tile([0.0, 0.0, 0.0, 1.0], (500, 1)), atol=1e-15)
    q_conj_xyzw(qq)
    np.testing.assert_array_equal(qq, q.as_quat())  # the input is not modified


def test_log_map_accuracy_and_scipy(rng: np.random.Generator) -> None:
    ang = _angles()
    axis = _axes(rng, len(ang))
    q = _q_axis_angle(axis, ang)
    q[::2] *= -1.0  # either sign: the log is the short rotation vector
    phi = rotvec_from_q_xyzw(q)
    np.testing.assert_allclose(phi, Rotation.from_quat(q).as_rotvec(), rtol=0, atol=1e-12)
    # full relative accuracy at every angle, tiny ones included
    ref = axis * ang[:, None]
    nz = ang > 0
    rel = np.abs(phi[nz] - ref[nz]) / ang[nz, None]
    assert rel.max() < 2e-15
    np.testing.assert_array_equal(phi[~nz], 0.0)
    # shape (4,) -> (3,), and (K, L, 4) -> (K, L, 3)
    assert rotvec_from_q_xyzw(q[3]).shape == (3,)
    np.testing.assert_array_equal(
        rotvec_from_q_xyzw(q[:12].reshape(3, 4, 4)).reshape(12, 3), phi[:12]
    )


def test_log_map_at_exactly_pi_follows_scipy_sign() -> None:
    q = np.array(
        [
            [-1.0, 0, 0, 0],
            [0, -1.0, 0, 0],
            [0, 0, -1.0, 0],
            [0, -0.6, 0.8, 0],
            [-0.6, 0.8, 0, -0.0],
        ]
    )
    np.testing.assert_allclose(
        rotvec_from_q_xyzw(q), Rotation.from_quat(q).as_rotvec(), atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.norm(rotvec_from_q_xyzw(q), axis=1), np.pi, rtol=1e-15)


def test_exp_map_accuracy_and_scipy(rng: np.random.Generator) -> None:
    ang = _angles()
    axis = _axes(rng, len(ang))
    phi = axis * ang[:, None]
    q = q_xyzw_from_rotvec(phi)
    np.testing.assert_allclose(q, Rotation.from_rotvec(phi).as_quat(), rtol=0, atol=1e-15)
    # sin(θ/2)/θ in extended precision as the reference (x86: 64-bit mantissa)
    th = ang.astype(np.longdouble)
    scale = np.where(th > 0, np.sin(th / 2) / np.where(th > 0, th, 1), 0.5)
    nz = ang > 0
    want = (scale[:, None] * phi.astype(np.longdouble)).astype(np.float64)
    np.testing.assert_allclose(q[nz, :3], want[nz], rtol=4e-16, atol=0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, rtol=0, atol=5e-16)
    assert q_xyzw_from_rotvec(phi[0]).shape == (4,)


@given(
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.floats(0.0, np.pi - 1e-9),
)
def test_exp_then_log_round_trip(direction: list[float], angle: float) -> None:
    d = np.asarray(direction)
    n = np.linalg.norm(d)
    phi = (d / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])) * angle
    np.testing.assert_allclose(
        rotvec_from_q_xyzw(q_xyzw_from_rotvec(phi)), phi, rtol=0, atol=5e-15
    )


def _walk(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    steps = rng.normal(scale=scale, size=(n - 1, 3))
    rots = [Rotation.random(random_state=3)]
    for s in Rotation.from_rotvec(steps):
        rots.append(rots[-1] * s)
    return Rotation.concatenate(rots).as_quat()


def _steps_kinds(rng: np.random.Generator) -> np.ndarray:
    """Knots whose relative steps are near identity, ordinary, and near π."""
    n = 60
    ang = np.concatenate([np.logspace(-12, -5, 20), rng.uniform(0.01, 3.0, 20)])
    ang = np.concatenate([ang, np.pi - np.logspace(-8, -3, n - 1 - len(ang))])
    rng.shuffle(ang)
    steps = Rotation.from_rotvec(_axes(rng, n - 1) * ang[:, None])
    rots = [Rotation.random(random_state=4)]
    for s in steps:
        rots.append(rots[-1] * s)
    q = Rotation.concatenate(rots).as_quat()
    return q * rng.choice([-1.0, 1.0], size=(n, 1)) * rng.uniform(0.5, 2.0, size=(n, 1))


def test_body_rates_match_scipy(rng: np.random.Generator) -> None:
    for q in (_walk(rng, 400, 0.02), _steps_kinds(rng)):
        dt = 1e-3
        rot = Rotation.from_quat(q)
        w_half = (rot[:-1].inv() * rot[1:]).as_rotvec() / dt
        omega, omega_dot = body_rates(q, dt)
        np.testing.assert_allclose(omega[1:-1], 0.5 * (w_half[:-1] + w_half[1:]), atol=1e-9)
        np.testing.assert_allclose(omega[[0, -1]], w_half[[0, -1]], atol=1e-9)
        np.testing.assert_allclose(omega_dot[1:-1], np.diff(w_half, axis=0) / dt, atol=1e-6)
        np.testing.assert_array_equal(omega_dot[[0, -1]], omega_dot[[1, -2]])


def test_body_rates_of_a_constant_body_rate() -> None:
    # R_k = R_0 exp(k dt [ω]x): ω in the body frame exactly, ω̇ = 0 (not the spatial rate R ω)
    w = np.array([0.7, -1.3, 2.1])
    dt = 1e-3
    k = np.arange(500)[:, None]
    q = q_mul_xyzw(Rotation.random(random_state=5).as_quat(), q_xyzw_from_rotvec(k * dt * w))
    omega, omega_dot = body_rates(q, dt)
    np.testing.assert_allclose(omega, np.tile(w, (500, 1)), rtol=0, atol=1e-10)
    np.testing.assert_allclose(omega_dot, 0.0, atol=1e-7)


def test_body_rates_of_the_analytic_motion() -> None:
    dt = 1e-3
    t = np.arange(3000) * dt
    q = continuous_q_xyzw(_rot(t).as_quat())
    omega, omega_dot = body_rates(q, dt)
    true = _omega_body(t)
    # centred average of half-sample rates: error O(dt²) (|ω̈| ≲ 30 rad/s³ here)
    np.testing.assert_allclose(omega[1:-1], true[1:-1], rtol=0, atol=2e-5)
    h = 1e-5
    true_dot = (_omega_body(t + h) - _omega_body(t - h)) / (2 * h)
    np.testing.assert_allclose(omega_dot[1:-1], true_dot[1:-1], rtol=0, atol=2e-4)


def test_slerp_matches_scipy_at_knots_and_between(rng: np.random.Generator) -> None:
    q = _steps_kinds(rng)
    t = np.cumsum(rng.uniform(0.5, 2.0, size=len(q)))
    between = rng.uniform(t[0], t[-1], size=300)
    t_new = np.concatenate([[t[0], t[-1]], t, between, [t[0] - 1.0, t[-1] + 1.0]])
    out = slerp_q_xyzw(t, q, t_new)
    ref = Slerp(t, Rotation.from_quat(q))(np.clip(t_new, t[0], t[-1])).as_quat()
    np.testing.assert_allclose(_sign_aligned(out, ref), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(R_from_q_xyzw(out), R_from_q_xyzw(ref), rtol=0, atol=1e-12)
    # at the knots, the knot itself (first and last included; outside is clamped)
    unit = q / np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(_sign_aligned(out[2 : 2 + len(t)], unit), unit, atol=1e-15)
    np.testing.assert_allclose(_sign_aligned(out[[0, -2]], unit[[0, 0]]), unit[[0, 0]], atol=1e-15)
    np.testing.assert_allclose(
        _sign_aligned(out[[1, -1]], unit[[-1, -1]]), unit[[-1, -1]], atol=1e-15
    )
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-15)


def test_slerp_sign_continuous_and_geodesic(rng: np.random.Generator) -> None:
    q = _walk(rng, 50, 0.3) * rng.choice([-1.0, 1.0], size=(50, 1))
    t = np.arange(50) * 0.01
    t_new = np.linspace(t[0], t[-1], 1001)
    out = slerp_q_xyzw(t, q, t_new)
    assert np.all(np.sum(out[1:] * out[:-1], axis=1) > 0)
    # constant angular speed within an interval: equal angles for equal time steps
    seg = out[(t_new >= t[3]) & (t_new <= t[4])]
    d = np.linalg.norm(rotvec_from_q_xyzw(q_mul_xyzw(q_conj_xyzw(seg[:-1]), seg[1:])), axis=1)
    np.testing.assert_allclose(d, d[0], rtol=1e-9)


@given(st.floats(0.0, 1.0), st.integers(0, 2**32 - 1))
def test_slerp_two_knots(frac: float, seed: int) -> None:
    rots = Rotation.random(2, random_state=seed)
    t = np.array([0.25, 1.75])
    x = np.array([t[0] + frac * (t[1] - t[0])])
    out = slerp_q_xyzw(t, rots.as_quat(), x)
    ref = Slerp(t, rots)(x).as_quat()
    np.testing.assert_allclose(_sign_aligned(out, ref), ref, rtol=0, atol=1e-12)


def test_errors_are_typed() -> None:
    q = Rotation.random(4, random_state=6).as_quat()
    with pytest.raises(PreprocessError, match="at least two orientation samples"):
        slerp_q_xyzw([0.0], q[:1], [0.0])
    with pytest.raises(PreprocessError, match="strictly increasing"):
        slerp_q_xyzw([0.0, 1.0, 1.0, 2.0], q, [0.5])
    with pytest.raises(PreprocessError, match=r"expected \(4, 4\) quaternions"):
        slerp_q_xyzw([0.0, 1.0, 2.0, 3.0], q[:3], [0.5])
    with pytest.raises(PreprocessError, match="finite"):
        slerp_q_xyzw([0.0, 1.0, 2.0, 3.0], q, [np.nan])
    zero = q.copy()
    zero[2] = 0.0
    with pytest.raises(PreprocessError, match="non-zero"):
        slerp_q_xyzw([0.0, 1.0, 2.0, 3.0], zero, [0.5])
    with pytest.raises(PreprocessError, match="non-zero"):
        body_rates(zero, 1e-3)
    with pytest.raises(PreprocessError, match=r"expected \(N >= 3, 4\) quaternions"):
        body_rates(q[:2], 1e-3)
