"""Tests that kill the surviving mutants of preprocess/kalman.py
(issue 24, tools/mutation_2026-12-24.md, tools/mutation_2026-12-25_kalman_replay.md)."""

from __future__ import annotations

import numpy as np

from phri_analysis.preprocess import kalman as kal


def _closed_loop(cutoff_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt, r = 1e-3, 1e-10
    m = kal.integrator_model(dt_s=dt, q=kal.q_from_cutoff(cutoff_hz, r=r, dt_s=dt), r=r)
    sch = kal.gain_schedule(m, 10_000)
    A = m.F - np.outer(sch.K_ss, m.H[0] @ m.F)
    B = np.zeros((m.dim_x, 1))
    B[1, 0] = -m.dt_s
    return A, B, np.eye(m.dim_x)[2]


def test_the_transfer_function_cache_returns_the_kept_terms() -> None:
    # _lti_terms__mutmut_11 (the look-up answers None: every call recomputes).  The
    # cache is what the docstring promises a blocked filter: the same model's terms
    # are computed once, and asked again (equal arrays, not the same objects) they
    # are the kept ones; a different tolerance is another entry.
    A, B, c = _closed_loop(7.0)
    kal._LTI_TERMS.clear()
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


def test_the_transfer_function_cache_is_bounded() -> None:
    # the cache keeps a few models' terms: past 64 entries it starts afresh
    A, B, c = _closed_loop(7.0)
    kal._LTI_TERMS.clear()
    tols = [10.0 ** -(6 + 0.1 * i) for i in range(70)]
    sizes = []
    for tol in tols:
        kal._lti_terms(A, B, c, tol)
        sizes.append(len(kal._LTI_TERMS))
    assert max(sizes) == 65
    assert sizes[:65] == list(range(1, 66))
    assert sizes[65] == 1  # cleared before the 66th was kept
    kal._LTI_TERMS.clear()
