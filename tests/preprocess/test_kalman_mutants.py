"""Tests that kill the surviving mutants of preprocess/kalman.py
(issue 24, tools/mutation_2026-12-24.md, tools/mutation_2026-12-25_kalman_replay.md)."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.errors import PreprocessError
from phri_analysis.preprocess import kalman as kal


def _closed_loop(cutoff_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt, r = 1e-3, 1e-10
    m = kal.integrator_model(dt_s=dt, q=kal.q_from_cutoff(cutoff_hz, r=r, dt_s=dt), r=r)
    sch = kal.gain_schedule(m, 10_000)
    A = m.F - np.outer(sch.K_ss, m.H[0] @ m.F)
    B = np.zeros((m.dim_x, 1))
    B[1, 0] = -m.dt_s
    return A, B, np.eye(m.dim_x)[2]


@pytest.fixture
def empty_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    """An empty transfer-function cache for the test, the module's own put back after it
    (clearing the shared one would change which terms the next tests compute: under
    mutmut, a warm cache from the clean run hides a mutant that a cold one shows)."""
    monkeypatch.setattr(kal, "_LTI_TERMS", {})


@pytest.mark.usefixtures("empty_cache")
def test_the_transfer_function_cache_returns_the_kept_terms() -> None:
    # _lti_terms__mutmut_11 (the look-up answers None: every call recomputes).  The
    # cache is what the docstring promises a blocked filter: the same model's terms
    # are computed once, and asked again (equal arrays, not the same objects) they
    # are the kept ones; a different tolerance is another entry.
    A, B, c = _closed_loop(7.0)
    first = kal._lti_terms(A, B, c, 1e-18)
    assert len(kal._LTI_TERMS) == 1
    again = kal._lti_terms(A.copy(), B.copy(), c.copy(), 1e-18)
    assert again[0] is first[0]  # the kept lists and arrays themselves
    assert again[1] is first[1]
    assert len(kal._LTI_TERMS) == 1
    other = kal._lti_terms(A, B, c, 1e-12)
    assert other[1] is not first[1]
    assert len(kal._LTI_TERMS) == 2
    # fewer free-response rows for the looser tolerance, the same transfer functions
    assert len(other[1]) < len(first[1])
    np.testing.assert_array_equal(other[1], first[1][: len(other[1])])
    for (n1, d1), (n2, d2) in zip(first[0], other[0], strict=True):
        np.testing.assert_array_equal(n1, n2)
        np.testing.assert_array_equal(d1, d2)


@pytest.mark.usefixtures("empty_cache")
def test_the_transfer_function_cache_is_bounded() -> None:
    # the cache keeps a few models' terms: past 64 entries it starts afresh
    A, B, c = _closed_loop(7.0)
    tols = [10.0 ** -(6 + 0.1 * i) for i in range(70)]
    sizes = []
    for tol in tols:
        kal._lti_terms(A, B, c, tol)
        sizes.append(len(kal._LTI_TERMS))
    assert max(sizes) == 65
    assert sizes[:65] == list(range(1, 66))
    assert sizes[65] == 1  # cleared before the 66th was kept


@pytest.mark.parametrize("model", ["ca", "cj"])
def test_with_rtol_zero_the_schedule_stops_once_the_gain_repeats_exactly(model: str) -> None:
    # gain_schedule__mutmut_61 (`<=` -> `<` in the convergence test): with rtol = 0 the
    # gain converges when the Riccati recursion reaches its floating-point fixed point;
    # the schedule then ends 8 steps after the gain first repeats bit for bit
    dt, r = 1e-3, 1e-6
    m = kal.integrator_model(dt_s=dt, q=kal.q_from_cutoff(10.0, r=r, dt_s=dt), r=r, model=model)
    n = 20_000
    sch = kal.gain_schedule(m, n, rtol=0.0)
    assert sch.n_transient < n
    K = sch.K
    assert np.array_equal(K[-9:], np.broadcast_to(K[-1], (9, m.dim_x)))
    assert not np.array_equal(K[-10], K[-9])
    np.testing.assert_array_equal(sch.K_ss, K[-1])
    # the default tolerance stops earlier, at gains equal to 1e-15 relative
    loose = kal.gain_schedule(m, n)
    assert loose.n_transient < sch.n_transient
    np.testing.assert_allclose(loose.K_ss, sch.K_ss, rtol=1e-12)


def test_the_filters_compute_in_float64_whatever_the_inputs_dtype() -> None:
    # _as_channels__mutmut_5 (the measurements' dtype dropped: long double input was
    # filtered in long double), and the same for x0 and P0: every input is converted
    # to float64 first, so a copy in another dtype gives the float64 copy's bits
    rng = np.random.default_rng(25)
    dt, r = 1e-3, 1e-6
    m = kal.integrator_model(dt_s=dt, q=kal.q_from_cutoff(10.0, r=r, dt_s=dt), r=r)
    z = np.cumsum(rng.standard_normal((1000, 2)), axis=0)
    x0 = rng.standard_normal((3, 2))
    sch = kal.gain_schedule(m, len(z))  # computed once: the runs differ by their inputs
    runs = (
        lambda zz, xx: kal.kalman_filter(zz, m, x0=xx, schedule=sch),
        lambda zz, xx: kal.rts_smoother(zz, m, x0=xx, schedule=sch),
        lambda zz, _xx: kal.second_derivative_state(zz, m, schedule=sch),
        lambda zz, _xx: kal.second_derivative_state(zz, m, smoothed=False, schedule=sch),
    )
    for dtype in (np.longdouble, np.float32, np.int64):
        zd = z.astype(dtype)
        z64 = zd.astype(np.float64)
        for run in runs:
            got = run(zd, x0.astype(np.longdouble))
            assert got.dtype == np.float64
            np.testing.assert_array_equal(got, run(z64, x0))
    P0 = m.P0.astype(np.longdouble)
    m_ld = kal.integrator_model(dt_s=dt, q=m.q, r=r, P0=P0)
    m_64 = kal.integrator_model(dt_s=dt, q=m.q, r=r, P0=m.P0)
    assert m_ld.P0.dtype == np.float64
    np.testing.assert_array_equal(kal.rts_smoother(z, m_ld), kal.rts_smoother(z, m_64))


def test_a_model_without_an_acceleration_state_has_no_second_derivative() -> None:
    # second_derivative_state__mutmut_16, _17, _18 (the refusal's message): found by the
    # census of 57cd083.  LtiModel is public, so a two-state (constant-velocity) model
    # can be built by hand; it has no acceleration state to return
    dt = 1e-3
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = 1e-2 * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    m = kal.LtiModel(F, np.array([[1.0, 0.0]]), Q, 1e-6, np.eye(2), dt, "cv", 1e-2)
    with pytest.raises(
        PreprocessError,
        match=r"^second_derivative_state needs a model with an acceleration state$",
    ):
        kal.second_derivative_state(np.zeros((50, 2)), m)
