"""Benchmark: inertial parameters of tool-like objects with and without a shape prior.

Objects: ``simulate.tools.tool_set`` (composite primitives, 8 g to 2 kg, a hidden insert
each), both wrist motions (``stop_and_go``, ``paper``; 20 s at 250 Hz), wrench noise
at three levels (``NOISE_LEVELS``: low 0.05 N / 0.0025 N m, moderate 0.2 N / 0.01 N m,
high 0.8 N / 0.04 N m); kinematics exact, noise on the wrench only.  ``--noise paper``:
the σ of Nadeau, Giamou & Kelly's RunExperiments.py (ICRA 2023) instead, wrench AND
accelerations (``PAPER_NOISE``); ``--preprocess``: the recordings (sensor-frame wrench,
noisy sampled poses) through phri's preprocessing, the user's estimate + ``apply_prior``.

Methods, every one on the same data:

* ``OLS``     — unweighted least squares (the paper's baseline);
* ``GEO``     — Lee & Park (2019) as the paper's GEO.py runs it: unit-variance rows +
                γ × the entropic divergence to the homogeneous whole shape at the TRUE
                mass, γ = 1e-5 tr(AᵀA);
* ``GEO-ols`` — the same at the OLS mass, γ = 1/0.1² on the whitened data (this bench's
                former GEO);
* ``HPS``     — Nadeau et al. (2023) as their HPS.py runs it: θ = Σ m_k θ_k(mesh), part
                masses m_k >= 0, the gravity-only model on the slow samples (‖a‖ < 1
                m/s², ‖ω̇‖ < 1 rad/s²); ``HPS-all``: the full model on every sample,
                whitened (the same segmentation phri gets);
* ``wls``, ``consistent`` — phri without a prior;
* ``prior``   — phri with the shape prior (``fit_with_prior``: support, part densities,
                entropic divergence weighted by the data's information).

Scores, first the paper's size-based metric (their ``Estimator.evaluate``): mass % =
|Δm|/m; CoM % = the mean over the axes of |Δc_i| / bbox extent_i; inertia % = the mean
over the 6 entries of |ΔJ_ij| / the bbox's homogeneous J_ij (J about r); then this
bench's former metric (CoM % of the bbox diagonal, ‖ΔJ_c‖_F / ‖J_c‖_F about the true
CoM); both also in plain units (g, mm, g·cm²).  Means over objects × motions, the worst
object of ``prior`` named.  Per cell of the paper's metric: the paired difference prior −
best baseline over the same draws with its standard error, and the floor √(2/π)·sd of an
efficient unbiased estimator from the data's information (the homogeneous-parts model,
and the data alone).  ``--objects N`` (default 24), ``--quick`` (8 objects, one motion).
Prints the target (prior below the best of OLS/GEO/GEO-ols/HPS/HPS-all in each cell) met
or missed; exit 0 either way (the figures are the result).

Measured 2026-12-25 (default seed 25, 24 tools 11 g-1.8 kg, 2 motions, 144 fits, loaded
machine; ``nice python benchmarks/bench_priors.py``), the paper's metric, prior vs the
best baseline (HPS-all unless named):

=========  =====================  ======================  ===================
noise      mass %                 CoM %                   inertia %
=========  =====================  ======================  ===================
low        0.0706 vs 0.0738 OLS   0.0175 vs 0.0198        4.92 vs 5.98
moderate   0.376 vs 0.382         0.0908 vs 0.0919        7.20 vs 7.81
high       1.032 vs 1.035         0.2469 vs 0.2473        14.08 vs 14.29
=========  =====================  ======================  ===================

9 of 9 cells, since the per-axis departures of the mass and first moments are kept only
when the boundary likelihood-ratio test finds them (5 %; ``priors._evidence_rel_sd``).
Before it (7 of 9): low-noise CoM 0.0210 % (paired +0.0012 ± 0.0014 %, now -0.0023 ±
0.0013 %), moderate 0.0898 %, high 0.2475 % (+0.00018 ± 0.00094 %, now -0.00043 ±
0.00089 %: still a tie within its standard error).  The low-noise miss was one fit:
clamp-04/stop_and_go (1.26 kg, 1.7 mm thin extent in r) gave +0.00115 of the +0.0012:
the data's departure across its thin axis, 1.3 of its standard errors (the model is
exact there: the tools' inserts sit on their symmetry axis), made the plain maximum of
that axis's evidence leave the floor (0.19 % instead of 0.03 %) and the fit follow
about 60 % of the noise.  Worst object (inertia): clamp-12 (126 g), 47 / 58 / 88 %.  0
of 144 true priors flagged; one mesh-prior fit (2 STL parts read, solve) 0.76 s best of
3 (loaded machine), target <= 5 s.  The weights' grid was chosen on seed 7 (8 tools),
the test's level is the conventional 5 %, checked on seeds 7 and 101 (24 tools, both
motions, three levels, exact kinematics: low-noise CoM better in 45 / 39 of 48 fits).

``--noise paper`` (the same tools and draws; wrench and acceleration σ of the paper's
RunExperiments.py), phri's prior told the accelerations' σ (``data_term(accel_sigma=)``),
the baselines as their code runs them: 9 of 9 cells — mass 0.0717 / 0.192 / 0.261 %
vs 0.0745 OLS / 0.197 / 0.295 %, CoM 0.0225 / 0.0509 / 0.0653 % vs 0.0293 / 0.0775 /
0.156 % (HPS-all), inertia 5.08 / 5.61 / 11.1 % vs 10.2 / 21.1 (HPS-all) / 26.6 % (HPS)
(Low / Mod / High); 19 of 144 true priors flagged (the residual's state-dependent
variance; without the correction 91 of 144 and 1 of 9 cells: the attenuated inertia of
errors in variables contradicted the true shape).  ``--preprocess``: phri's prior as
``fit_trial`` applies it (``prior_of_fit``: the fit corrected for the σ the pose noise
leaves on a and ω̇ through the filter, 0.0047 m/s² and 0.047 rad/s² here); measured
2026-12-25: ``--quick`` (8 tools, stop_and_go) 6 of 9 cells (CoM missed at low and
moderate noise, inertia at high: 10.08 vs 8.94 % HPS-all, paired +1.1 ± 2.7 %, one
tool, clamp-04, 28.6 -> 39.6 %), 0 of 24 flagged; without the correction 7 of 9
(inertia 3.62 / 4.23 / 8.71 %, with it 3.43 / 4.59 / 10.08 %).  The whole set (144
fits): 5 of 9 with and without (mass 0.0469 / 0.333 / 1.147 %, CoM 0.0213 / 0.109 /
0.310 %, inertia 5.17 / 8.07 / 14.71 %; without 4.82 / 7.96 / 14.99 % inertia; CoM
missed at low and moderate noise, mass at moderate and high, all within 1.5 standard
errors), 2 of 144 flagged (3 without).  These ``--noise paper`` and ``--preprocess``
figures were measured before the per-axis test; re-measured after it: ``--preprocess
--quick`` 6 of 9 as before (low-noise CoM 0.0479 vs 0.0263 % HPS-all, before 0.0491 %).
Its miss is again clamp-04 (1.26 kg, 1.7 mm thin extent): the preprocessed data put its
CoM 12.5 µm off across the thin axis (the model and the truth: 0), 2.9 times the fit's
own standard error there (4.3 µm), so the test finds a departure and loosens that axis
to 0.3 %, and the prior follows 10 µm of it; HPS-all, with no freedom across that axis,
errs by 0.  A bias of the preprocessed data, not of the prior's statistics.  Without the
acceleration-noise correction: 0.0460 %, the same miss.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from phri_analysis.dynamics import inertia_from_vector, pseudo_inertia, regressor
from phri_analysis.estimation.batch import fit_consistent, fit_wls
from phri_analysis.estimation.priors import (
    ObjectPrior,
    PartShape,
    data_term,
    fit_with_prior,
    homogeneous_fit,
    mesh_moments,
    part_basis,
)
from phri_analysis.simulate.tools import (
    NOISE_LEVELS,
    Tool,
    ToolMotion,
    tool_motion,
    tool_set,
    tool_wrench,
)

METHODS = ("OLS", "GEO", "GEO-ols", "HPS", "HPS-all", "wls", "consistent", "prior")
#: Every baseline counts: the paper's three as its code runs them, and the variants of
#: them this bench used before (GEO at the OLS mass, HPS on every sample).
BASELINES = ("OLS", "GEO", "GEO-ols", "HPS", "HPS-all")

#: The noise of Nadeau, Giamou & Kelly's RunExperiments.py (σ per channel): wrench
#: (force N, torque N m) and acceleration (linear m/s², angular rad/s²); velocity 0.
PAPER_NOISE: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "Low": ((0.05, 0.0025), (0.025, 0.25)),
    "Mod": ((0.1, 0.005), (0.05, 0.5)),
    "High": ((0.2, 0.01), (0.1, 1.0)),
}


def _geo(
    Phi: np.ndarray,
    y: np.ndarray,
    parts: tuple[PartShape, ...],
    w: float | None,
    mass_kg: float | None = None,
) -> np.ndarray:
    """Lee & Park: LS + γ·D(P ‖ P_homogeneous), P ≻ 0 (cvxpy, Clarabel).

    ``w`` None: the paper's GEO.py — unit-variance rows, γ = α tr(AᵀA), α = 1e-5, the
    prior at ``mass_kg`` (the paper gives GEO the TRUE mass) on the homogeneous whole
    shape; else γ = ``w`` on the whitened data at the OLS mass (this bench's former GEO).
    """
    import cvxpy as cp

    A = Phi.reshape(-1, 10)
    ols = np.linalg.lstsq(A, y.ravel(), rcond=None)[0]
    vol = sum(mesh_moments(p.vertices, p.faces).volume_m3 for p in parts)
    m_prior = mass_kg if mass_kg is not None else max(ols[0], 1e-4)
    th0 = sum(mesh_moments(p.vertices, p.faces).theta(m_prior / vol) for p in parts)
    if w is None:
        term = data_term(Phi, y, sigma=np.ones(6))
        w = 1e-5 * float(np.einsum("nij,nij->", Phi, Phi))
    else:
        term = data_term(Phi, y)
    # the same scaled problem as phri's, without parts or support
    m0 = float(th0[0])
    L = float(np.ptp(np.vstack([p.vertices for p in parts]), axis=0).max())
    D = np.array([m0] + [m0 * L] * 3 + [m0 * L * L] * 6)
    F = D[:, None] * term.information * D[None, :]
    g = D * term.g
    P0 = pseudo_inertia(th0 / D)
    ev, V = np.linalg.eigh(F)
    Lt = (V * np.sqrt(np.clip(ev, 0, None))).T
    c = float(ev.max())
    u = cp.Variable(10)
    X = cp.Variable((4, 4), symmetric=True)
    E = np.stack([pseudo_inertia(np.eye(10)[i]) for i in range(10)]).reshape(10, 16).T
    obj = 0.5 * cp.sum_squares(Lt @ u) / c - (g / c) @ u
    # γ·D with D in the unscaled P: log det scales by a constant, tr(P0⁻¹P) is invariant
    obj += (w / c) * (-cp.log_det(X) + cp.trace(np.linalg.inv(P0) @ X))
    cp.Problem(cp.Minimize(obj), [cp.vec(X, order="C") == E @ u]).solve(solver=cp.CLARABEL)
    return np.asarray(u.value) * D


def _hps_paper(
    Phi_g: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    omega_dot: np.ndarray,
    B: np.ndarray,
) -> np.ndarray:
    """The paper's HPS.py: the gravity-only model (f = m g, τ = c × m g per part) on the
    samples with ‖a‖ < 1 m/s² and ‖ω̇‖ < 1 rad/s² (as measured, noise included),
    unweighted least squares, part masses >= 0.  ``Phi_g`` (N, 6, 10) is the regressor
    with a = ω = ω̇ = 0 (gravity only)."""
    keep = (np.linalg.norm(a, axis=1) < 1.0) & (np.linalg.norm(omega_dot, axis=1) < 1.0)
    if keep.sum() < 3:
        keep[:] = True
    term = data_term(Phi_g[keep], y[keep], sigma=np.ones(6))
    return np.asarray(B @ homogeneous_fit(term, B))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _scores_paper(th: np.ndarray, true: np.ndarray, ext_m: np.ndarray) -> tuple[float, ...]:
    """Nadeau, Giamou & Kelly's size-based metric (their Estimator.evaluate):

    mass % = 100 |Δm| / m;  CoM % = mean over the 3 axes of 100 |Δc_i| / |a_i|;
    inertia % = mean over the 6 distinct entries of 100 |ΔJ_ij| / |(m/12)(δ_ij Σa² − a_i a_j)|,
    J about the sensor frame's origin (r here) — the estimate's own J, so a CoM error
    also counts through the parallel axes — and a the bounding-box extents.  Their code
    stores the CoM errors in an integer array (truncating each axis's % to an integer);
    this is not copied.  Then the same in plain units (g, mm, g·cm², the mean |Δ|).
    """
    m = true[0]
    me = th[0]
    c = true[1:4] / m
    ce = th[1:4] / me if abs(me) > 1e-12 else np.full(3, np.inf)
    J = inertia_from_vector(true[4:])
    Je = inertia_from_vector(th[4:])
    a = np.abs(ext_m)
    den = (m / 12.0) * (np.eye(3) * np.sum(a**2) - np.outer(a, a))
    iu = np.triu_indices(3)
    dJ = np.abs(Je - J)[iu]
    return (
        100 * abs(me - m) / m,
        float(np.mean(100 * np.abs(ce - c) / a)),
        float(np.mean(100 * dJ / np.abs(den[iu]))),
        1e3 * abs(me - m),
        1e3 * float(np.mean(np.abs(ce - c))),
        1e7 * float(np.mean(dJ)),
    )


def _floor_paper(
    F: np.ndarray, B: np.ndarray | None, true: np.ndarray, ext_m: np.ndarray
) -> tuple[float, ...]:
    """The expected error of an efficient unbiased estimator, in the paper's metric:
    ``E|Δ| = √(2/π) sd`` per quantity, the sd from the data's information ``F`` — with
    the homogeneous-parts model θ = B m (``B`` (10, K), K part masses: Cov θ =
    B (BᵀFB)⁻¹ Bᵀ) or, ``B`` None, from the data alone (Cov θ = F⁻¹).  The CoM's by the
    delta method (dc = (dh − c dm)/m).  No estimator that only knows the segmentation
    beats the first on average, up to the shrinkage a bias can buy."""
    if B is None:
        C = np.linalg.pinv(F, hermitian=True)
    else:
        C = B @ np.linalg.pinv(B.T @ F @ B, hermitian=True) @ B.T
    k = np.sqrt(2.0 / np.pi)
    m = true[0]
    c = true[1:4] / m
    Jc = np.zeros((3, 10))
    Jc[:, 0] = -c / m
    Jc[:, 1:4] = np.eye(3) / m
    sd_m = float(np.sqrt(max(C[0, 0], 0.0)))
    sd_c = np.sqrt(np.clip(np.diag(Jc @ C @ Jc.T), 0.0, None))
    sd_J = np.sqrt(np.clip(np.diag(C)[4:], 0.0, None))  # xx, xy, xz, yy, yz, zz
    a = np.abs(ext_m)
    den = (m / 12.0) * (np.eye(3) * np.sum(a**2) - np.outer(a, a))
    iu = np.triu_indices(3)
    return (
        100 * k * sd_m / m,
        float(np.mean(100 * k * sd_c / a)),
        float(np.mean(100 * k * sd_J / np.abs(den[iu]))),
        1e3 * k * sd_m,
        1e3 * k * float(np.mean(sd_c)),
        1e7 * k * float(np.mean(sd_J)),
    )


def _scores(th: np.ndarray, true: np.ndarray, diag_m: float) -> tuple[float, ...]:
    """This bench's former metric: mass % = |Δm|/m; CoM % = ‖Δc‖ / ‖bbox diagonal‖;
    inertia % = ‖ΔJ_c‖_F / ‖J_c‖_F about the TRUE CoM (r axes); plain g, mm, g·cm²."""
    m, c = true[0], true[1:4] / true[0]
    me = th[0]
    ce = th[1:4] / me if abs(me) > 1e-12 else np.full(3, np.inf)
    S = _skew
    Jc = inertia_from_vector(true[4:]) + m * S(c) @ S(c)
    Jc_e = (
        inertia_from_vector(th[4:]) + me * S(c) @ S(c) if np.all(np.isfinite(ce)) else Jc * np.inf
    )
    dm = abs(me - m)
    dc = float(np.linalg.norm(ce - c))
    dJ = float(np.linalg.norm(Jc_e - Jc))
    return (
        100 * dm / m,
        100 * dc / diag_m,
        100 * dJ / float(np.linalg.norm(Jc)),
        1e3 * dm,
        1e3 * dc,
        1e7 * dJ,
    )


def _exact(
    tool: Tool,
    motion: ToolMotion,
    wrench_sd: tuple[float, float],
    acc_sd: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[np.ndarray, ...]:
    """Exact kinematics, white wrench noise (and, the paper's way, white noise on the
    accelerations the regressor is built from).  Returns Φ, y, a, ω̇, Φ_gravity."""
    sf, st = wrench_sd
    Phi_true = motion.regressor()
    y = Phi_true @ tool.theta + rng.normal(size=(len(motion.t_s), 6)) * np.array(
        [sf] * 3 + [st] * 3
    )
    a, wd = motion.a, motion.omega_dot
    if acc_sd[0] > 0 or acc_sd[1] > 0:
        a = a + rng.normal(size=a.shape) * acc_sd[0]
        wd = wd + rng.normal(size=wd.shape) * acc_sd[1]
    Phi = regressor(a, motion.g, motion.omega, wd)
    z = np.zeros_like(a)
    return Phi, y, a, wd, regressor(z, motion.g, z, z)


def _preprocessed(
    tool: Tool,
    motion: ToolMotion,
    wrench_sd: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[np.ndarray, ...]:
    """A user's recording: the wrist setup's sensor (4 cm out, turned 45°) samples the
    wrench in its own frame with white noise, the robot pose is sampled with the
    encoders' noise (SensorNoise: 10 µm, 0.1 mrad), both at the motion's rate; phri's
    own preprocessing (``phri_analysis.preprocess.preprocess``, smoothed mode) filters
    and differentiates them into Φ and y.  One clock, so the offset is given
    (``[clock] pose_minus_ft_s = 0``): the alignment search rightly refuses the lightest
    tools (a 23 g screwdriver's residual varies by 1 % over ±50 ms)."""
    from scipy.spatial.transform import Rotation

    from phri_analysis.config import TrialConfig
    from phri_analysis.frames import continuous_q_xyzw
    from phri_analysis.preprocess import preprocess
    from phri_analysis.recording import POSE_COLUMNS, WRENCH_COLUMNS, Recording, Stream
    from phri_analysis.simulate.setups import WRIST_MAPPING
    from phri_analysis.simulate.truth import SensorNoise

    assert motion.p_w_r is not None
    assert motion.R_w_r is not None
    rate = 1.0 / float(motion.t_s[1] - motion.t_s[0])
    sf, st = wrench_sd
    cfg = TrialConfig.from_mapping(
        {
            **WRIST_MAPPING,
            "sensors": {"ft_rate_hz": rate, "force_sigma_n": sf, "torque_sigma_nm": st},
            "clock": {"pose_minus_ft_s": 0.0},
        },
        source="bench_priors wrist",
    )
    sensor = cfg.wrench_sensors()[0]
    R_r_s = Rotation.from_quat(sensor.q_r_s_xyzw).as_matrix()
    p_r_s = np.asarray(sensor.p_r_s_m, dtype=np.float64)
    u_r = motion.regressor() @ tool.theta  # the wrench on the object about r, in r
    f_s = u_r[:, :3] @ R_r_s
    tau_s = (u_r[:, 3:] - np.cross(p_r_s, u_r[:, :3])) @ R_r_s
    u_s = np.hstack([f_s, tau_s]) + rng.normal(size=u_r.shape) * np.array([sf] * 3 + [st] * 3)
    stamp = (np.round(motion.t_s * 1e9)).astype(np.int64) + 10**18
    pn = SensorNoise()
    pos = motion.p_w_r + rng.normal(size=motion.p_w_r.shape) * pn.pose_position_sigma_m
    rot = Rotation.from_rotvec(
        rng.normal(size=motion.p_w_r.shape) * pn.pose_rotation_sigma_rad
    ) * Rotation.from_matrix(motion.R_w_r)
    q = continuous_q_xyzw(rot.as_quat())
    rec = Recording(
        {
            sensor.name: Stream(stamp, u_s, kind="wrench", columns=WRENCH_COLUMNS, frame="s"),
            "robot_pose": Stream(
                stamp, np.hstack([pos, q]), kind="pose", columns=POSE_COLUMNS, frame="w"
            ),
        },
        {"source_path": f"bench_priors:{tool.name}"},
    )
    sig = preprocess(rec, cfg)
    Phi = sig.regressor()
    z = np.zeros_like(sig.a)
    return Phi, np.asarray(sig.y), sig.a, sig.omega_dot, regressor(z, sig.g, z, z), sig, cfg


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=24)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=25)
    ap.add_argument(
        "--noise",
        choices=("ours", "paper"),
        default="ours",
        help="ours: NOISE_LEVELS (wrench only); paper: the paper's wrench AND acceleration σ",
    )
    ap.add_argument(
        "--preprocess",
        action="store_true",
        help="the recordings through phri's preprocessing from noisy sampled poses",
    )
    ap.add_argument(
        "--rel-sd", type=float, default=None, help="the prior's rel_sd (default: ObjectPrior's)"
    )
    args = ap.parse_args()
    if args.preprocess and args.noise == "paper":
        ap.error("--preprocess differentiates the poses: no acceleration noise to add")
    n_obj = 8 if args.quick else args.objects
    motions = ("stop_and_go",) if args.quick else ("stop_and_go", "paper")
    rng = np.random.default_rng(args.seed)
    tools = tool_set(n_obj, rng)
    levels: dict[str, tuple[tuple[float, float], tuple[float, float]]] = (
        dict(PAPER_NOISE)
        if args.noise == "paper"
        else {k: (v, (0.0, 0.0)) for k, v in NOISE_LEVELS.items()}
    )
    kin = (
        "phri's preprocessing of noisy sampled poses and wrench"
        if args.preprocess
        else "exact kinematics"
    )
    print(
        f"bench_priors: {n_obj} tools ({min(t.mass_kg for t in tools) * 1e3:.1f} g to "
        f"{max(t.mass_kg for t in tools) * 1e3:.0f} g), motions {', '.join(motions)}, "
        f"20 s at 250 Hz, noise {args.noise}, {kin}"
    )
    # res[metric][level][method] -> list of scores
    res: dict[str, dict[str, dict[str, list[tuple[float, ...]]]]] = {"paper": {}, "former": {}}
    names: dict[str, list[str]] = {}
    # floors[level][model] -> list of expected-error tuples (_floor_paper)
    floors: dict[str, dict[str, list[tuple[float, ...]]]] = {}
    t_prior: list[float] = []
    conflicts = 0
    rel = {} if args.rel_sd is None else {"rel_sd": args.rel_sd}
    for level, (wsd, asd) in levels.items():
        for k in res:
            res[k][level] = {m: [] for m in METHODS}
        names[level] = []
        floors[level] = {"parts": [], "data": []}
        for tool in tools:
            for mo in motions:
                motion = tool_motion(mo, np.random.default_rng(rng.integers(1 << 32)))
                noise_rng = np.random.default_rng(rng.integers(1 << 32))
                user = None
                if args.preprocess:
                    Phi, y, a, wd, Phi_g, sig, cfg = _preprocessed(tool, motion, wsd, noise_rng)
                    user = (sig, cfg)
                else:
                    Phi, y, a, wd, Phi_g = _exact(tool, motion, wsd, asd, noise_rng)
                true = tool.theta
                diag = float(np.linalg.norm(np.ptp(tool.bbox_m(), axis=0)))
                ext = tool.extents_r_m()
                parts = tool.shapes()
                est = {}
                est["OLS"] = np.linalg.lstsq(Phi.reshape(-1, 10), y.ravel(), rcond=None)[0]
                est["GEO"] = _geo(Phi, y, parts, None, mass_kg=tool.mass_kg)
                est["GEO-ols"] = _geo(Phi, y, parts, 1.0 / 0.1**2)
                term = data_term(Phi, y)
                prior = ObjectPrior(parts=parts, source=tool.name, **rel)
                B = part_basis(prior)
                est["HPS"] = _hps_paper(Phi_g, y, a, wd, B)
                est["HPS-all"] = B @ homogeneous_fit(term, B)
                t0 = time.perf_counter()
                if user is None:
                    est["wls"] = fit_wls(Phi, y).theta
                    est["consistent"] = fit_consistent(Phi, y).theta
                    t0 = time.perf_counter()
                    # phri is told the accelerations' σ (a sensor's datasheet): its
                    # data term corrected for the regressor's noise; the baselines not
                    term_p = data_term(Phi, y, accel_sigma=asd) if any(asd) else term
                    pf = fit_with_prior(term_p, prior)
                else:
                    # the user's path: phri's estimate (its covariance with the
                    # correlated-residual correction), the prior applied to it
                    from phri_analysis.estimation.estimate import estimate
                    from phri_analysis.pipelines.prior import prior_of_fit

                    sig_u, cfg_u = user
                    est["consistent"] = estimate(sig_u, method="consistent", config=cfg_u).theta
                    fit = estimate(sig_u, config=cfg_u)
                    est["wls"] = fit.theta
                    t0 = time.perf_counter()
                    # as fit_trial: corrected for the pose noise's σ on a and ω̇
                    pf = prior_of_fit(fit, sig_u, cfg_u, prior)
                t_prior.append(time.perf_counter() - t0)
                conflicts += pf.conflict
                est["prior"] = pf.theta
                floors[level]["parts"].append(_floor_paper(term.information, B, true, ext))
                floors[level]["data"].append(_floor_paper(term.information, None, true, ext))
                for m in METHODS:
                    res["paper"][level][m].append(_scores_paper(est[m], true, ext))
                    res["former"][level][m].append(_scores(est[m], true, diag))
                names[level].append(f"{tool.name}/{mo} ({tool.mass_kg * 1e3:.0f} g)")
    q_names = ("mass", "CoM", "inertia")
    units = ("g", "mm", "g cm²")
    met, cells = 0, 0
    for metric, title in (
        ("paper", "the paper's size-based metric (Estimator.evaluate)"),
        ("former", "this bench's former metric (CoM % of the diagonal, J about the true CoM)"),
    ):
        print(f"\n== {title}: mean over objects × motions, % (plain units, mean |Δ|)")
        print("   * = below the best baseline (" + ", ".join(BASELINES) + ")")
        for level, (wsd, asd) in levels.items():
            acc = f", acceleration {asd[0]} m/s², {asd[1]} rad/s²" if any(asd) else ""
            print(f"\nnoise {level} (wrench σ {wsd[0]} N, {wsd[1]} N m{acc})")
            print(f"  {'quantity':14s}" + "".join(f"{m:>19s}" for m in METHODS))
            for qi, q in enumerate(q_names):
                rows = res[metric][level]
                mean = {m: np.mean([r[qi] for r in rows[m]]) for m in METHODS}
                plain = {m: np.mean([r[qi + 3] for r in rows[m]]) for m in METHODS}
                best = min(mean[b] for b in BASELINES)
                ok = mean["prior"] < best
                if metric == "paper":
                    met += ok
                    cells += 1
                row = "".join(
                    f"{mean[m]:>8.3g}%({plain[m]:>7.3g})" + ("*" if m == "prior" and ok else " ")
                    for m in METHODS
                )
                print(f"  {q + ' [' + units[qi] + ']':14s}{row}")
                if metric == "paper":
                    b_name = min(BASELINES, key=lambda b: mean[b])
                    # paired over the same draws: prior − best baseline, its standard error
                    dif = np.array(
                        [p[qi] - b[qi] for p, b in zip(rows["prior"], rows[b_name], strict=True)]
                    )
                    se = float(dif.std(ddof=1) / np.sqrt(len(dif))) if len(dif) > 1 else np.nan
                    fl = {k: np.mean([r[qi] for r in v]) for k, v in floors[level].items()}
                    print(
                        f"  {'':14s}prior {mean['prior']:.4g} % vs best {b_name} "
                        f"{best:.4g} % ({100 * (mean['prior'] / best - 1):+.1f} %; paired "
                        f"difference {dif.mean():+.3g} ± {se:.2g} %); floor (√(2/π) sd): "
                        f"parts model {fl['parts']:.4g} %, data alone {fl['data']:.4g} %"
                    )
            worst = int(np.argmax([r[2] for r in res[metric][level]["prior"]]))
            r = res[metric][level]["prior"][worst]
            print(
                f"  worst object for prior: {names[level][worst]}: mass {r[0]:.3g} %, CoM "
                f"{r[1]:.3g} %, inertia {r[2]:.3g} %"
            )
    print(f"\ntarget (paper's metric): prior below the best baseline in {met} of {cells} cells")
    print(
        f"prior fits flagged as conflicts (the true segmentation; should be few): {conflicts} "
        f"of {len(t_prior)}"
    )
    # one fit with a mesh prior, read from an STL, best of 3 (and the first, with imports)
    import tempfile
    from pathlib import Path

    from phri_analysis.io.shapes import read_shape

    tool = tools[0]
    with tempfile.TemporaryDirectory() as tmp:
        from phri_analysis.simulate.tools import write_tool_meshes

        write_tool_meshes(tool, tmp)
        motion = tool_motion("stop_and_go", np.random.default_rng(1))
        Phi, y = tool_wrench(tool, motion, "moderate", np.random.default_rng(2))
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            shapes = [read_shape(Path(tmp) / f"{tool.name}_{p.name}.stl") for p in tool.parts]
            pr = ObjectPrior(parts=tuple(PartShape(s.source, s.vertices, s.faces) for s in shapes))
            fit_with_prior(data_term(Phi, y), pr)
            times.append(time.perf_counter() - t0)
    print(
        f"one fit with a mesh prior (read {len(tool.parts)} STL parts, data term of "
        f"{Phi.shape[0]} samples, solve): best of 3 {min(times):.3f} s (target <= 5 s); "
        f"median per fit in the run {np.median(t_prior):.3f} s, max {max(t_prior):.3f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
