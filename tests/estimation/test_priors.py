"""The object prior: mesh integrals, support LMI, prior-aware fit, conflicts (issue 25)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from phri_analysis.dynamics import pseudo_inertia, regressor
from phri_analysis.errors import ConfigError, EstimationError
from phri_analysis.estimation.priors import (
    ObjectPrior,
    PartShape,
    accel_noise_information,
    bounding_ellipsoid,
    box_mesh,
    corrected_for_accel_noise,
    data_term,
    data_term_from_estimate,
    fit_with_prior,
    homogeneous_fit,
    mesh_moments,
    part_basis,
)

RHO_WOOD, RHO_STEEL = 700.0, 7850.0


def _box_theta(rho: float, lo: np.ndarray, hi: np.ndarray, R: np.ndarray, p: np.ndarray):
    """θ of a homogeneous box, rotated by R and moved by p: the textbook formulas."""
    d = hi - lo
    m = rho * float(np.prod(d))
    c = R @ (0.5 * (lo + hi)) + p
    Jc = (
        R
        @ (
            m
            / 12.0
            * np.diag([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])
        )
        @ R.T
    )
    J = Jc + m * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axis
    return np.array([m, *(m * c), J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]])


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.01, 0.5), min_size=3, max_size=3),
    st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
    st.integers(0, 2**31 - 1),
)
def test_mesh_moments_match_the_box_formulas(size, offset, seed):
    R = Rotation.random(random_state=seed).as_matrix()
    lo = -0.3 * np.asarray(size)
    hi = 0.7 * np.asarray(size)
    v, f = box_mesh(lo, hi)
    th = mesh_moments(v @ R.T + offset, f).theta(RHO_WOOD)
    ref = _box_theta(RHO_WOOD, lo, hi, R, np.asarray(offset))
    scale = np.abs(ref).max()
    np.testing.assert_allclose(th, ref, atol=1e-12 * scale, rtol=1e-10)


def test_inward_faces_give_a_negative_volume_and_parts_add_up():
    v, f = box_mesh([0, 0, 0], [0.2, 0.1, 0.05])
    assert mesh_moments(v, f[:, ::-1]).volume_m3 == pytest.approx(-0.2 * 0.1 * 0.05)
    a = mesh_moments(*box_mesh([0, 0, 0], [0.1, 0.1, 0.05])).theta(3.0)
    b = mesh_moments(*box_mesh([0.1, 0, 0], [0.2, 0.1, 0.05])).theta(3.0)
    np.testing.assert_allclose(a + b, mesh_moments(v, f).theta(3.0), rtol=1e-12, atol=1e-18)


def test_bounding_ellipsoid_of_a_box_is_sqrt3_times_its_half_sides():
    v, _ = box_mesh([-0.1, -0.02, -0.01], [0.3, 0.02, 0.01])
    ell = bounding_ellipsoid(v)
    np.testing.assert_allclose(ell.centre, [0.1, 0, 0], atol=1e-5)
    semi = 1 / np.sqrt(np.linalg.eigvalsh(ell.A))
    np.testing.assert_allclose(np.sort(semi), np.sqrt(3) * np.array([0.01, 0.02, 0.2]), rtol=1e-4)


def test_support_lmi_holds_inside_and_fails_outside():
    v, f = box_mesh([0, -0.02, -0.01], [0.3, 0.02, 0.01])
    Q = bounding_ellipsoid(v).Q
    inside = mesh_moments(v, f).theta(RHO_WOOD)
    assert np.trace(pseudo_inertia(inside) @ Q) > 0
    point_out = np.array([1.0, 0.5, 0, 0, 0.25, 0, 0, 0.25, 0, 0.5])  # 1 kg at x = 0.5 m
    point_out[4:] = [0, 0, 0, 0.25, 0, 0.25]
    assert np.trace(pseudo_inertia(point_out) @ Q) < 0


def test_bounding_ellipsoid_rejects_a_flat_cloud():
    with pytest.raises(EstimationError, match="span no volume"):
        bounding_ellipsoid(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]]))


# --------------------------------------------------------------------------- fits


def _hammer(scale: float = 1.0) -> tuple[PartShape, ...]:
    hv, hf = box_mesh([0, -0.01, -0.01], [0.25, 0.01, 0.01])
    kv, kf = box_mesh([0.25, -0.05, -0.012], [0.28, 0.05, 0.012])
    return (PartShape("handle", hv * scale, hf), PartShape("head", kv * scale, kf))


def _true_hammer() -> np.ndarray:
    h, k = _hammer()
    return mesh_moments(h.vertices, h.faces).theta(RHO_WOOD) + mesh_moments(
        k.vertices, k.faces
    ).theta(RHO_STEEL)


@cache
def _data(seed: int = 0, n: int = 2000, sf: float = 0.2, st_: float = 0.01):
    """Slow rotations of the hammer at the wrist, white wrench noise (sf N, st_ N m)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 100.0
    w = 0.5 * np.stack([np.sin(t), 0.5 * np.cos(0.7 * t), 0.3 * np.sin(1.3 * t)], 1)
    wd = 0.5 * np.stack([np.cos(t), -0.35 * np.sin(0.7 * t), 0.39 * np.cos(1.3 * t)], 1)
    rots = Rotation.from_rotvec(np.stack([np.sin(0.3 * t), np.cos(0.2 * t), 0 * t], 1))
    g = rots.inv().apply([0, 0, -9.81])
    Phi = regressor(np.zeros((n, 3)), g, w, wd)
    y = Phi @ _true_hammer() + rng.normal(size=(n, 6)) * np.array([sf] * 3 + [st_] * 3)
    return Phi, y


def _inertia_err(th: np.ndarray) -> float:
    return float(np.linalg.norm(th[4:] - _true_hammer()[4:]) / np.linalg.norm(_true_hammer()[4:]))


def test_true_segmentation_gives_no_conflict_and_beats_least_squares_on_inertia():
    Phi, y = _data()
    term = data_term(Phi, y)
    fit = fit_with_prior(term, ObjectPrior(parts=_hammer()))
    ols = np.linalg.lstsq(Phi.reshape(-1, 10), y.ravel(), rcond=None)[0]
    assert not fit.conflict, fit.conflicts
    assert fit.p_value > 1e-3
    assert _inertia_err(fit.theta) < 0.2 * _inertia_err(ols)
    # mass and CoM along the handle are the data's (the part masses are fitted); the
    # inertia is the prior's, for this slow motion
    assert fit.determined_by[:2] == ("data", "data")
    assert "prior" in fit.determined_by[4:]
    # the standard errors include the prior: below the data-only ones where the prior decides
    C_ols = np.linalg.inv(term.information)
    assert np.all(fit.theta_std[4:] < np.sqrt(np.diag(C_ols))[4:])
    assert fit.theta_std[0] == pytest.approx(np.sqrt(C_ols[0, 0]), rel=0.05)


def test_errors_are_calibrated_over_seeds():
    """|error| / std of the prior-aware fit over seeds: near 1 (not 1/√2 or √2 off)."""
    z = []
    for seed in range(6):
        Phi, y = _data(seed + 10, n=1000)
        fit = fit_with_prior(data_term(Phi, y), ObjectPrior(parts=_hammer()))
        z.append((fit.theta[:4] - _true_hammer()[:4]) / fit.theta_std[:4])
    rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.6 < rms < 1.45


def test_homogeneous_fit_recovers_the_part_masses():
    Phi, y = _data(3, sf=0.02, st_=0.001)
    prior = ObjectPrior(parts=_hammer())
    m = homogeneous_fit(data_term(Phi, y), part_basis(prior))
    h, _ = _hammer()
    ref = [RHO_WOOD * mesh_moments(h.vertices, h.faces).volume_m3, RHO_STEEL * 0.03 * 0.1 * 0.024]
    np.testing.assert_allclose(m, ref, rtol=2e-3)


def test_given_density_split_is_one_column_at_the_ratio():
    prior = ObjectPrior(parts=_hammer(), densities=(RHO_WOOD, RHO_STEEL))
    B = part_basis(prior)
    assert B.shape == (10, 1)
    th = _true_hammer()
    np.testing.assert_allclose(B[:, 0] * th[0], th, rtol=1e-10, atol=1e-15)


def test_shape_twice_too_large_is_a_conflict():
    Phi, y = _data()
    fit = fit_with_prior(data_term(Phi, y), ObjectPrior(parts=_hammer(2.0)))
    assert fit.conflict
    assert "shape/density prior does not fit" in fit.conflicts[0]


def test_wrong_density_split_is_a_conflict():
    Phi, y = _data()
    fit = fit_with_prior(
        data_term(Phi, y), ObjectPrior(parts=_hammer(), densities=(RHO_STEEL, RHO_WOOD))
    )
    assert fit.conflict
    right = fit_with_prior(
        data_term(Phi, y), ObjectPrior(parts=_hammer(), densities=(RHO_WOOD, RHO_STEEL))
    )
    assert not right.conflict, right.conflicts


def test_wrong_mass_is_a_conflict():
    Phi, y = _data()
    m = float(_true_hammer()[0])
    wrong = fit_with_prior(data_term(Phi, y), ObjectPrior(parts=_hammer(), mass_kg=1.3 * m))
    assert any("given mass" in c for c in wrong.conflicts)
    right = fit_with_prior(data_term(Phi, y), ObjectPrior(parts=_hammer(), mass_kg=m))
    assert not right.conflict, right.conflicts


def test_bbox_support_and_a_box_that_misses_the_com():
    Phi, y = _data()
    term = data_term(Phi, y)
    ok = fit_with_prior(
        term, ObjectPrior(bbox_m=np.array([[0, -0.05, -0.012], [0.28, 0.05, 0.012]]))
    )
    assert not ok.conflict
    assert (
        np.trace(
            pseudo_inertia(ok.theta)
            @ ObjectPrior(bbox_m=np.array([[0, -0.05, -0.012], [0.28, 0.05, 0.012]])).support().Q
        )
        >= -1e-9
    )
    short = fit_with_prior(
        term, ObjectPrior(bbox_m=np.array([[0, -0.05, -0.012], [0.1, 0.05, 0.012]]))
    )
    assert any("outside the box" in c for c in short.conflicts)


def test_data_term_from_estimate_equals_the_regressor_stack():
    Phi, y = _data()
    sigma = np.array([0.2] * 3 + [0.01] * 3)
    a = data_term(Phi, y, sigma=sigma)
    th = np.linalg.solve(a.information, a.g)
    b = data_term_from_estimate(th, np.linalg.inv(a.information))
    np.testing.assert_allclose(
        b.information, a.information, rtol=1e-6, atol=1e-9 * np.abs(a.information).max()
    )
    np.testing.assert_allclose(b.g, a.g, rtol=1e-6, atol=1e-9 * np.abs(a.g).max())
    assert a.rank == b.rank == 10


def test_bad_priors_are_config_errors():
    with pytest.raises(ConfigError, match="needs a shape"):
        ObjectPrior()
    with pytest.raises(ConfigError, match="lo < hi"):
        ObjectPrior(bbox_m=np.array([[0, 0, 0], [0, 1, 1.0]]))
    with pytest.raises(ConfigError, match="one positive number per part"):
        ObjectPrior(parts=_hammer(), densities=(1.0,))
    with pytest.raises(ConfigError, match="mass_kg"):
        ObjectPrior(parts=_hammer(), mass_kg=-1.0)


def test_first_moment_precision_per_axis_reduces_to_the_common_one_and_tightens_one_axis():
    from phri_analysis.estimation.priors import (
        _first_moment_axes,
        _metric,
        _prior_precision,
    )

    R = Rotation.from_euler("xyz", [0.3, -0.2, 0.5]).as_matrix()
    u = _box_theta(
        1.0, np.array([-0.5, -0.1, -0.02]), np.array([0.5, 0.1, 0.02]), R, np.r_[0.1, 0, 0]
    )
    u = u / u[0]
    H0 = _metric(pseudo_inertia(u))
    T = _first_moment_axes(u)
    rj, rh = 0.1, 0.01
    Pi = _prior_precision(H0, rj, np.full(4, rh), T)
    old = H0 / rj**2
    old[:4, :4] += (1 / rh**2 - 1 / rj**2) * H0[:4, :4]
    np.testing.assert_allclose(Pi, old, rtol=1e-10, atol=1e-10 * np.abs(old).max())
    # T's rows: the mass, then the first moment along the box's principal axes, from the
    # thinnest (its z, 4 cm) to the longest (its x, 1 m)
    np.testing.assert_allclose(np.abs(T[1:, 1:] @ R), np.eye(3)[::-1], atol=1e-9)
    # tightening one axis only: the prior variance shrinks along that row of T and no other
    rk = np.array([rh, rh, rh, rh / 10])
    C_common = np.linalg.inv(Pi)
    C_axis = np.linalg.inv(_prior_precision(H0, rj, rk, T))
    v_common = np.einsum("ki,ij,kj->k", T, C_common[:4, :4], T)
    v_axis = np.einsum("ki,ij,kj->k", T, C_axis[:4, :4], T)
    assert v_axis[3] < 0.02 * v_common[3]
    np.testing.assert_allclose(v_axis[:3], v_common[:3], rtol=1e-2)


def test_accel_sigma_removes_the_errors_in_variables_attenuation_of_the_inertia():
    rng = np.random.default_rng(3)
    n = 20000
    t = np.arange(n) / 100.0
    w = 0.5 * np.stack([np.sin(t), 0.5 * np.cos(0.7 * t), 0.3 * np.sin(1.3 * t)], 1)
    wd = 2.0 * np.stack([np.cos(t), -np.sin(0.7 * t), np.cos(1.3 * t)], 1)
    g = np.tile([0.0, 0.0, -9.81], (n, 1))
    a = 0.5 * np.stack([np.sin(0.9 * t), np.cos(1.1 * t), np.sin(0.5 * t)], 1)
    R = Rotation.from_euler("z", 0.3).as_matrix()
    true = _box_theta(RHO_STEEL, np.array([0.0, -0.05, -0.05]), np.array([0.3, 0.05, 0.05]), R, 0)
    sig = np.array([0.05] * 3 + [0.0025] * 3)
    y = regressor(a, g, w, wd) @ true + rng.normal(size=(n, 6)) * sig
    sa, sw = 0.3, 2.0  # the accelerations Φ is built from, noisy
    Phi = regressor(a + sa * rng.normal(size=a.shape), g, w, wd + sw * rng.normal(size=a.shape))
    naive = data_term(Phi, y, sigma=sig)
    fixed = data_term(Phi, y, sigma=sig, accel_sigma=(sa, sw))
    th_n = np.linalg.solve(naive.information, naive.g)
    th_f = np.linalg.solve(fixed.information, fixed.g)
    J = np.array([true[4], true[7], true[9]])  # xx, yy, zz

    def rel(th):
        return np.abs(np.array([th[4], th[7], th[9]]) - J) / J

    assert rel(th_n).max() > 0.2  # attenuated toward zero
    assert rel(th_f).max() < 0.05
    np.testing.assert_allclose(th_f[0], true[0], rtol=0.01)
    assert fixed.rank == 10
    # the same correction carried on a fit's θ and covariance (the user's path)
    wts = 1.0 / sig**2
    M = np.einsum("nij,i,nik->jk", Phi, wts, Phi)
    th_wls = np.linalg.solve(M, naive.g)
    th_c, cov_c = corrected_for_accel_noise(
        th_wls, np.linalg.inv(M), M, accel_noise_information(n, wts, (sa, sw))
    )
    np.testing.assert_allclose(th_c, th_f, rtol=1e-6, atol=1e-9)
    assert np.all(np.diag(cov_c) > 0)


def _scaled_axis_problem(term, prior, radius_m):
    """fit_with_prior's scaled problem for _evidence_rel_sd: F, g, u_p, H0, T (and D)."""
    from phri_analysis.estimation.priors import _first_moment_axes, _metric, _scales

    B = part_basis(prior)
    u = B @ homogeneous_fit(term, B)
    D = _scales(float(u[0]), radius_m)
    u_p = u / D
    return (
        D[:, None] * term.information * D[None, :],
        D * term.g,
        u_p,
        _metric(pseudo_inertia(u_p)),
        _first_moment_axes(u_p),
        D,
    )


def test_an_axis_the_model_gets_right_stays_held_unless_the_data_show_a_departure(monkeypatch):
    """The thin axis of a tool whose hidden insert sits on its symmetry axis: the model's
    first moment there is exact.  Under that null twice the log-evidence gain of the best
    departure is ½χ²₀ + ½χ²₁ (a variance component at its boundary), so the 5 % test
    keeps the floor in about 95 % of the draws; the plain maximum (critical value 0)
    leaves it whenever the data's departure exceeds its standard error, about a third."""
    import phri_analysis.estimation.priors as pr
    from phri_analysis.simulate.tools import NOISE_LEVELS, tool_motion, tool_set

    tool = tool_set(1, np.random.default_rng(11))[0]  # a hammer, insert on its axis
    assert tool.kind == "hammer"
    motion = tool_motion("stop_and_go", np.random.default_rng(12))
    Phi = motion.regressor()
    sd = np.repeat(NOISE_LEVELS["low"], 3) / 10  # the data see the thin axis
    prior = ObjectPrior(parts=tool.shapes())
    L = prior.support().radius_m
    rng = np.random.default_rng(13)
    exact = data_term(Phi, Phi @ tool.theta, sigma=sd)
    WPhi = Phi / sd[None, :, None] ** 2

    def thin_held(crit: float, n: int) -> float:
        monkeypatch.setattr(pr, "_AXIS_LRT_CRIT", crit)
        held = 0
        for _ in range(n):
            e = rng.normal(size=(Phi.shape[0], 6)) * sd  # g of y = Φθ + e, F the same
            term = pr.DataTerm(exact.information, exact.g + np.einsum("nij,ni->j", WPhi, e), 10)
            F, g, u_p, H0, T, D = _scaled_axis_problem(term, prior, L)
            # T's row 1: the thinnest principal axis, across which all parts are centred
            u_true = tool.theta / D
            c_gap = u_true[1:4] / u_true[0] - u_p[1:4] / u_p[0]
            assert abs(T[1, 1:] @ c_gap) < 1e-9 * np.abs(c_gap).max() + 1e-15
            _, rk = pr._evidence_rel_sd(F, g, u_p, H0, 0.1, T)
            held += bool(rk[1] == pr._AXIS_FLOOR)
        return held / n

    # measured: 0.975 with the test, 0.45 with the plain maximum
    assert thin_held(2.705543454095404, 80) >= 0.88
    assert thin_held(0.0, 80) <= 0.8  # the plain maximum: the former choice


def test_a_significant_departure_along_a_thin_axis_is_followed():
    """A first moment planted 8 data standard errors off the model across the thin axis
    (an insert off the symmetry axis): the test keeps the departure and the fit follows
    the data there, not the model."""
    import phri_analysis.estimation.priors as pr
    from phri_analysis.simulate.tools import NOISE_LEVELS, tool_motion, tool_set

    tool = tool_set(1, np.random.default_rng(11))[0]
    motion = tool_motion("stop_and_go", np.random.default_rng(12))
    Phi = motion.regressor()
    sd = np.repeat(NOISE_LEVELS["low"], 3)
    prior = ObjectPrior(parts=tool.shapes())
    L = prior.support().radius_m
    exact = data_term(Phi, Phi @ tool.theta, sigma=sd)
    F, g, u_p, H0, T, D = _scaled_axis_problem(exact, prior, L)
    row = np.zeros(10)
    row[:4] = T[1]  # the thin axis's first-moment departure (scaled)
    sd_row = float(np.sqrt(row @ np.linalg.pinv(F, hermitian=True) @ row))
    planted = tool.theta + 8.0 * sd_row * D * row / (row @ row)
    y = Phi @ planted + np.random.default_rng(14).normal(size=(Phi.shape[0], 6)) * sd
    term = data_term(Phi, y, sigma=sd)
    F, g, u_p, H0, T, D = _scaled_axis_problem(term, prior, L)
    _, rk = pr._evidence_rel_sd(F, g, u_p, H0, 0.1, T)
    assert rk[1] > pr._AXIS_FLOOR
    pf = fit_with_prior(term, prior)
    dep_fit = row @ (pf.theta / D - u_p)
    dep_true = row @ (planted / D - u_p)
    assert abs(dep_fit - dep_true) < 0.3 * abs(dep_true)
