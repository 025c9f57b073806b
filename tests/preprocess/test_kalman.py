"""The vectorised LTI Kalman filter / RTS smoother against filterpy, and its response."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter
from filterpy.kalman import rts_smoother as filterpy_rts

from phri_analysis.config import paper_setup
from phri_analysis.errors import PreprocessError
from phri_analysis.preprocess.filtering import make_signal_filter
from phri_analysis.preprocess.kalman import (
    gain_schedule,
    integrator_model,
    kalman_filter,
    q_from_cutoff,
    rts_smoother,
    second_derivative_state,
)
from phri_analysis.preprocess.settings import PreprocessSettings


def _filterpy(z: np.ndarray, m) -> tuple[np.ndarray, np.ndarray]:
    kf = KalmanFilter(dim_x=m.dim_x, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = m.F, m.H, m.Q, np.array([[m.R]])
    kf.x, kf.P = np.zeros((m.dim_x, 1)), m.P0.copy()
    mu, cov, _, _ = kf.batch_filter(z)
    xs, _, _, _ = filterpy_rts(mu, cov, [m.F] * len(z), [m.Q] * len(z))
    return mu[:, :, 0], xs[:, :, 0]


@pytest.mark.parametrize("name", ["ca", "cj"])
def test_agrees_with_filterpy(rng: np.random.Generator, name: str) -> None:
    dt, r = 1e-3, 1e-8
    m = integrator_model(dt_s=dt, q=q_from_cutoff(12.0, r=r, dt_s=dt, model=name), r=r, model=name)
    np.testing.assert_allclose(m.Q, Q_continuous_white_noise(m.dim_x, dt, m.q), rtol=1e-12)
    n = 1500  # longer than the transient, so the steady-state (IIR) path is exercised
    assert gain_schedule(m, n).n_transient < n
    t = np.arange(n) * dt
    z = np.stack(
        [0.2 * np.sin(2 * np.pi * 1.3 * t) + 1e-4 * rng.standard_normal(n), 0.1 * t**2 - 0.3],
        axis=1,
    )
    xf = kalman_filter(z, m)
    xs = rts_smoother(z, m)
    for c in range(z.shape[1]):
        ref_f, ref_s = _filterpy(z[:, c], m)
        for k in range(m.dim_x):
            scale_f = np.max(np.abs(ref_f[:, k]))
            scale_s = np.max(np.abs(ref_s[:, k]))
            assert np.max(np.abs(xf[:, k, c] - ref_f[:, k])) <= 1e-6 * scale_f
            assert np.max(np.abs(xs[:, k, c] - ref_s[:, k])) <= 1e-6 * scale_s


def test_short_signal_all_transient(rng: np.random.Generator) -> None:
    m = integrator_model(dt_s=1e-3, q=1.0, r=1e-6)
    z = rng.standard_normal(40)
    ref_f, ref_s = _filterpy(z, m)
    np.testing.assert_allclose(kalman_filter(z, m), ref_f, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rts_smoother(z, m), ref_s, rtol=1e-9, atol=1e-12)


def _shared_filter(mode: str, n: int):
    settings = PreprocessSettings(mode=mode, cutoff_hz=10.0)
    return make_signal_filter(settings, paper_setup().sensors, dt_s=1e-3, n_samples=n)


def test_smoothed_is_zero_phase_causal_lags() -> None:
    n = 6000
    t = np.arange(n) * 1e-3
    f_hz, delay = 2.0, 0.0123
    s = np.sin(2 * np.pi * f_hz * (t - delay))
    core = slice(1000, -1000)
    for mode in ("smoothed", "causal"):
        out = _shared_filter(mode, n)(s)
        # phase of the output relative to the input, by projection on sin/cos
        basis = np.stack(
            [np.sin(2 * np.pi * f_hz * (t - delay)), np.cos(2 * np.pi * f_hz * (t - delay))], 1
        )
        coef, *_ = np.linalg.lstsq(basis[core], out[core], rcond=None)
        lag_s = -np.arctan2(coef[1], coef[0]) / (2 * np.pi * f_hz)
        if mode == "smoothed":
            assert abs(lag_s) < 1e-5
            assert np.hypot(*coef) == pytest.approx(1.0, abs=1e-3)
        else:
            assert lag_s > 1e-3  # the online filter lags


@pytest.mark.parametrize("mode", ["smoothed", "causal"])
def test_constant_passes_exactly(mode: str) -> None:
    out = _shared_filter(mode, 2000)(np.full((2000, 2), [3.5, -9.81]))
    np.testing.assert_allclose(out, np.full((2000, 2), [3.5, -9.81]), atol=1e-6)


def test_filter_equals_kalman_acceleration_state(rng: np.random.Generator) -> None:
    """L[centred second difference of p] is the acceleration state of the same KF on p."""
    n = 4000
    dt = 1e-3
    t = np.arange(n) * dt
    p = 0.1 * np.sin(2 * np.pi * 0.7 * t) + 0.05 * np.cos(2 * np.pi * 1.9 * t)
    p = p + 1e-5 * rng.standard_normal(n)
    filt = _shared_filter("smoothed", n)
    pdd = np.empty(n)
    pdd[1:-1] = (p[2:] - 2 * p[1:-1] + p[:-2]) / dt**2
    pdd[0], pdd[-1] = pdd[1], pdd[-2]
    via_l = filt(pdd)
    m = filt.model
    direct = rts_smoother(p, m)[:, 2]
    core = slice(1500, -500)  # after the start-up transients of the two priors
    truth = -0.1 * (2 * np.pi * 0.7) ** 2 * np.sin(2 * np.pi * 0.7 * t) - 0.05 * (
        2 * np.pi * 1.9
    ) ** 2 * np.cos(2 * np.pi * 1.9 * t)
    assert np.max(np.abs(via_l[core] - direct[core])) < 0.01 * np.max(np.abs(truth))


def test_bad_measurements() -> None:
    m = integrator_model(dt_s=1e-3, q=1.0, r=1.0)
    with pytest.raises(PreprocessError, match="NaN"):
        rts_smoother(np.array([0.0, np.nan, 1.0]), m)
    with pytest.raises(PreprocessError, match="unknown Kalman model"):
        integrator_model(dt_s=1e-3, q=1.0, r=1.0, model="cv")


def _double_integral(s: np.ndarray, dt: float) -> np.ndarray:
    v = np.cumsum(s, axis=0) * dt
    z = np.zeros_like(s)
    z[1:] = np.cumsum(v[:-1], axis=0) * dt
    return z


@pytest.mark.parametrize("name", ["ca", "cj"])
@pytest.mark.parametrize("n", [30, 700, 5000])  # all transient, just past it, long
def test_second_derivative_state_is_the_filter_of_the_double_integral(
    rng: np.random.Generator, name: str, n: int
) -> None:
    """The error-state recursions equal the filter / smoother run on z = ∬ s itself."""
    dt, r = 1e-3, 1e-10
    m = integrator_model(dt_s=dt, q=q_from_cutoff(10.0, r=r, dt_s=dt, model=name), r=r, model=name)
    t = np.arange(n) * dt
    s = np.stack([3.0 * np.sin(2 * np.pi * 0.9 * t) + 0.1 * rng.standard_normal(n), 9.81 + t], 1)
    z = _double_integral(s, dt)
    sch = gain_schedule(m, n)
    for smoothed, ref in ((True, rts_smoother(z, m, schedule=sch)), (False, kalman_filter(z, m))):
        got = second_derivative_state(s, m, smoothed=smoothed, schedule=sch)
        want = ref[:, 2, :]
        # the reference filters z ~ t², which costs it digits: 1e-7 of the scale
        assert np.max(np.abs(got - want)) <= 1e-7 * np.max(np.abs(want))
    if name == "cj" and n == 5000:  # a line is tracked exactly by the constant-jerk model
        core = slice(2000, 4000)
        got = second_derivative_state(s, m, schedule=sch)
        assert np.max(np.abs(got[core, 1] - s[core, 1])) <= 1e-9 * np.max(s[:, 1])


@pytest.mark.parametrize("mode", ["smoothed", "causal"])
def test_filter_in_place_equals_a_new_array(rng: np.random.Generator, mode: str) -> None:
    s = np.cumsum(rng.standard_normal((3000, 8)), axis=0)  # more columns than one block
    filt = _shared_filter(mode, 3000)
    want = filt(s)
    got = s.copy()
    filt(got, out=got)
    np.testing.assert_array_equal(got, want)
