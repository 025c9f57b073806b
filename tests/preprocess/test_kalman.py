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


def _filterpy(z: np.ndarray, m, x0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    kf = KalmanFilter(dim_x=m.dim_x, dim_z=1)
    kf.F, kf.H, kf.Q, kf.R = m.F, m.H, m.Q, np.array([[m.R]])
    kf.x = np.zeros((m.dim_x, 1)) if x0 is None else np.asarray(x0, float).reshape(-1, 1)
    kf.P = m.P0.copy()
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


def test_prior_mean_x0_as_filterpy() -> None:
    """A given prior mean x0 (n,) enters the filter and the smoother as in filterpy."""
    m = integrator_model(dt_s=1e-3, q=1.0, r=1e-2, P0=np.eye(3) * 1e-4)
    t = np.arange(300) * 1e-3
    z = 2.0 + 0.5 * t
    x0 = np.array([2.0, 0.5, 0.0])
    ref_f, ref_s = _filterpy(z, m, x0)
    np.testing.assert_allclose(kalman_filter(z, m, x0=x0), ref_f, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rts_smoother(z, m, x0=x0), ref_s, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(kalman_filter(z, m)[:50, 0] - ref_f[:50, 0])) > 0.1  # x0 matters


@pytest.mark.parametrize("name", ["ca", "cj"])
def test_cutoff_is_where_the_smoother_halves_a_sine(name: str) -> None:
    """W(ω) = 1 / (1 + (ω/ω_c)^(2n)): the steady-state smoother passes a sine at the
    cutoff with amplitude 1/2, one at a quarter of it whole, one at 4x hardly at all."""
    dt, r, f_c = 1e-3, 1e-6, 10.0
    q = q_from_cutoff(f_c, r=r, dt_s=dt, model=name)
    n = {"ca": 3, "cj": 4}[name]
    assert q == pytest.approx(r * dt * (2 * np.pi * f_c) ** (2 * n), rel=1e-12)
    m = integrator_model(dt_s=dt, q=q, r=r, model=name)
    assert m.cutoff_hz() == pytest.approx(f_c, rel=1e-12)
    t = np.arange(20000) * dt
    core = slice(5000, 15000)
    for f, gain in ((f_c, 0.5), (f_c / 4, 1 / (1 + 0.25 ** (2 * n))), (4 * f_c, 4.0 ** (-2 * n))):
        z = np.sin(2 * np.pi * f * t)
        xs = rts_smoother(z, m)[:, 0]
        measured = np.sqrt(2 * np.mean(xs[core] ** 2))
        assert measured == pytest.approx(gain, abs=0.02), (f, measured, gain)


@pytest.mark.parametrize(
    ("cutoff", "r", "dt"), [(0.0, 1.0, 1.0), (1.0, 0.0, 1.0), (1.0, 1.0, 0.0)]
)
def test_q_from_cutoff_needs_positive_arguments(cutoff: float, r: float, dt: float) -> None:
    with pytest.raises(PreprocessError, match="cutoff_hz, r and dt_s must be positive"):
        q_from_cutoff(cutoff, r=r, dt_s=dt)


def test_fallback_recursion_gives_the_same_states(
    rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where the modal (eigen-basis) recursion is refused, the per-sample loop runs: same
    filtered and smoothed states."""
    from phri_analysis.preprocess import kalman as kal

    m = integrator_model(dt_s=1e-3, q=q_from_cutoff(12.0, r=1e-6, dt_s=1e-3), r=1e-6)
    z = np.cumsum(rng.standard_normal((2000, 2)), axis=0) * 1e-3
    assert gain_schedule(m, len(z)).n_transient < len(z)
    modal_f, modal_s = kalman_filter(z, m), rts_smoother(z, m)
    monkeypatch.setattr(kal, "_modal_recursion", lambda *a, **k: None)
    np.testing.assert_allclose(kalman_filter(z, m), modal_f, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(rts_smoother(z, m), modal_s, rtol=1e-7, atol=1e-10)
