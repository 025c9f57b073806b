"""Persistence of excitation (22): the paper's cases (i)-(iii) and the sliding window."""

from __future__ import annotations

import numpy as np
import pytest

from phri_analysis.dynamics import regressor
from phri_analysis.errors import EstimationError
from phri_analysis.estimation import excitation_from_regressor, excitation_summary
from tests.estimation.synth import kinematics

INERTIA = {"J_xx", "J_xy", "J_xz", "J_yy", "J_yz", "J_zz"}


def _phi(rng: np.random.Generator, case: str, n: int = 2000) -> np.ndarray:
    k = kinematics(rng, n, case=case)
    return regressor(k["a"], k["g"], k["omega"], k["omega_dot"])


def test_case_i_static_hold(rng: np.random.Generator) -> None:
    s = excitation_summary(_phi(rng, "static"), 1e-3)
    assert set(s.unidentifiable) == {"c_z"} | INERTIA
    assert set(s.identifiable) == {"m", "c_x", "c_y"}
    assert s.condition_number > 1e10
    assert "c_z" in s.verdict


def test_case_i_with_gravity_along_another_axis(rng: np.random.Generator) -> None:
    """Held still with gravity along x of r: c_x is the one that cannot be seen."""
    n = 500
    z = np.zeros((n, 3))
    g = np.tile([-9.81, 0.0, 0.0], (n, 1))
    s = excitation_summary(regressor(z, g, z, z), 1e-3)
    assert set(s.unidentifiable) == {"c_x"} | INERTIA


@pytest.mark.parametrize("g_r", [[0.0, 0.0, -9.81], [0.0, 6.0, -7.7615]])
def test_static_hold_information_is_in_units_of_gravity(g_r: list[float]) -> None:
    """The scaled parameters are wrenches: m and m c times a reference gravity of
    9.81 m/s² (docs/MATH.md, persistence of excitation).  Held still for T seconds
    under |g| = 9.81 m/s², m g₀ and the two first moments across gravity each carry
    exactly T s of information (N² s per N²), the other seven none."""
    n, dt = 800, 2e-3
    z = np.zeros((n, 3))
    g = np.tile(g_r, (n, 1))
    assert np.linalg.norm(g_r) == pytest.approx(9.81, rel=1e-4)
    s = excitation_summary(regressor(z, g, z, z), dt)
    T = n * dt
    np.testing.assert_allclose(s.eigenvalues[-3:], T, rtol=2e-4)
    np.testing.assert_allclose(s.eigenvalues[:7], 0.0, atol=1e-12 * T)


def test_case_ii_linear_acceleration_adds_c_z(rng: np.random.Generator) -> None:
    s = excitation_summary(_phi(rng, "linear"), 1e-3)
    assert set(s.unidentifiable) == INERTIA


def test_rotation_about_one_axis_identifies_that_axis_only(rng: np.random.Generator) -> None:
    s = excitation_summary(_phi(rng, "axis_x"), 1e-3)
    assert set(s.unidentifiable) == {"J_yy", "J_yz", "J_zz"}


def test_case_iii_non_collinear_rotation_identifies_all(rng: np.random.Generator) -> None:
    s = excitation_summary(_phi(rng, "full"), 1e-3)
    assert s.unidentifiable == ()
    assert s.verdict == "all parameters identifiable"
    assert np.isfinite(s.condition_number)
    d = s.to_dict()
    assert d["unidentifiable"] == []
    assert d["condition_number"] == pytest.approx(s.condition_number)


def test_offsets_extend_the_analysis(rng: np.random.Generator) -> None:
    s = excitation_summary(_phi(rng, "static"), 1e-3, offsets=True)
    assert s.eigenvalues.shape == (16,)
    # gravity fixed along z of r: m g₀ is b_fz, m c_x and m c_y are b_ty and b_tx
    assert set(s.unidentifiable) == {"m", "c_x", "c_y", "c_z", "b_fz", "b_tx", "b_ty"} | INERTIA


def test_sliding_window_sees_when_excitation_starts(rng: np.random.Generator) -> None:
    n = 4000
    still = kinematics(rng, n // 2, case="static")
    moving = kinematics(rng, n // 2, case="full")
    kin = {k: np.concatenate([still[k], moving[k]]) for k in ("a", "g", "omega", "omega_dot")}
    Phi = regressor(kin["a"], kin["g"], kin["omega"], kin["omega_dot"])
    t = np.arange(n) * 1e-3
    rep = excitation_from_regressor(Phi, t, window_s=0.5, step_s=0.05)
    assert rep.window_s == pytest.approx(0.5)
    assert rep.time_to_full_s is not None
    assert 2.0 < rep.time_to_full_s < 2.6
    early = rep.t_s < 1.9
    assert np.all(rep.n_unidentifiable[early] == 7)
    assert np.all(rep.n_unidentifiable[rep.t_s > 2.6] == 0)
    assert rep.min_eigenvalue[-1] > 1e6 * rep.min_eigenvalue[0]
    # the window integral (22) is a sum of Φᵀ Φ Δt: check one window independently
    from phri_analysis.estimation import column_scale

    Ps = Phi[-500:] * column_scale(10)
    M = np.einsum("nji,njk->ik", Ps, Ps) * 1e-3
    assert rep.min_eigenvalue[-1] == pytest.approx(np.linalg.eigvalsh(M)[0], rel=1e-9)
    assert rep.summary.unidentifiable == ()
    assert set(rep.to_dict()) >= {"window_s", "summary", "windows", "time_to_full_s"}


def test_bad_input() -> None:
    with pytest.raises(EstimationError, match="expected Phi"):
        excitation_from_regressor(np.zeros((10, 6, 9)), np.arange(10.0))
    with pytest.raises(EstimationError, match="at least 2 samples"):
        excitation_from_regressor(np.zeros((1, 6, 10)), np.zeros(1))
    with pytest.raises(EstimationError, match="window must be positive"):
        excitation_from_regressor(np.ones((10, 6, 10)), np.arange(10.0), window_s=0.0)
