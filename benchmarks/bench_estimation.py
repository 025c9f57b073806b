"""Benchmark: estimation accuracy, honesty and speed on simulated identification runs.

simulate_identification (30 s, the paper's square-wave excitation and sensor noise,
random carried objects) -> preprocess (in memory) -> estimate, over several seeds.
The objects come from ``simulate.random_carried_object``: boards and boxes that
reach from the robot's grasp to the human's 0.775 m away, with a coupling piece at
each grasp, like the paper's plate (a 5 cm cube cannot be held at both grasps, and
its inertia is below what the paper's excitation can resolve).

* default method (wls) and ``consistent``: mass error < 0.2 %, CoM error < 1 mm per
  axis, every inertia entry within 2 % of the largest principal moment, RMS of
  |error| / std in [0.5, 2];
* ``consistent`` always realisable, also on a weakly excited run where OLS is not;
* a 7 ms clock offset between wrench and pose streams: the same targets after
  preprocessing's alignment;
* the paper's RLS settings on the paper's plate: mass at 6 ms / 1 s / 10 s / 30 s,
  CoM convergence time, inertia oscillation under δ = 0.95 vs after 15 s;
* speed: the vectorised RLS replay of 30 s at 1 kHz against the per-sample loop
  (same output to 1e-8 relative, >= 10x), batch estimators well under a second.

Beside each accuracy figure the same estimator on the simulator's TRUE kinematics
and wrench plus white sensor noise (no preprocessing) is printed: the information
limit of the paper's excitation, to tell estimator, preprocessing and excitation apart.
``--seeds N`` (default 10), ``--quick`` (4 seeds, for a smoke run).  Exit 1 on a miss.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

MASS_PCT, COM_MM, INERTIA_PCT = 0.2, 1.0, 2.0
Z_LO, Z_HI = 0.5, 2.0
SPEEDUP, AGREE = 10.0, 1e-8
BATCH_S = 1.0


@dataclass
class Row:
    name: str
    value: str
    target: str
    ok: bool | None  # None: information only


def rls_per_sample(Phi: np.ndarray, y: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """docs/MATH.md (21) one sample at a time (the straightforward reference loop)."""
    theta = np.ones(10)
    P = 100.0 * np.eye(10)
    I6, I10 = np.eye(6), np.eye(10)
    out = np.empty((len(y), 10))
    for k in range(len(y)):
        phi, d = Phi[k], delta[k]
        K = P @ phi.T @ np.linalg.inv(d * I6 + phi @ P @ phi.T)
        theta = theta + K @ (y[k] - phi @ theta)
        P = (I10 - K @ phi) @ P / d
        out[k] = theta
    return out


def exact_rls(Phi: np.ndarray, y: np.ndarray, delta: np.ndarray, ks: list[int]) -> dict:
    """θ_k at ``ks`` from the information form in long double, solved exactly (rationals)."""
    A = np.eye(10, dtype=np.longdouble) / 100
    b = A @ np.ones(10, dtype=np.longdouble)
    Pl, yl, dl = (x.astype(np.longdouble) for x in (Phi, y, delta))
    out = {}
    want = set(ks)
    for k in range(max(ks) + 1):
        A = dl[k] * A + Pl[k].T @ Pl[k]
        b = dl[k] * b + Pl[k].T @ yl[k]
        if k in want:
            M = [
                [Fraction(*A[i, j].as_integer_ratio()) for j in range(10)]
                + [Fraction(*b[i].as_integer_ratio())]
                for i in range(10)
            ]
            for c in range(10):
                piv = max(range(c, 10), key=lambda r, c=c: abs(M[r][c]))
                M[c], M[piv] = M[piv], M[c]
                for r in range(10):
                    if r != c and M[r][c] != 0:
                        f = M[r][c] / M[c][c]
                        M[r] = [u - f * v for u, v in zip(M[r], M[c], strict=True)]
            out[k] = np.array([float(M[i][10] / M[i][i]) for i in range(10)])
    return out


def errors(est_theta: np.ndarray, std: np.ndarray, truth) -> dict:
    """Mass %, CoM mm (3), inertia % of the largest principal moment (6), z (10)."""
    th = truth.theta
    jmax = float(np.max(np.linalg.eigvalsh(truth.body.inertia_com_kg_m2)))
    return {
        "mass_pct": 100 * abs(est_theta[0] - th[0]) / th[0],
        "com_mm": 1000 * np.abs(est_theta[1:4] / est_theta[0] - truth.body.com_m),
        "inertia_pct": 100 * np.abs(est_theta[4:] - th[4:]) / jmax,
        "z": (est_theta - th) / std,
        "jmax": jmax,
    }


def raw_wrench_r(recording) -> np.ndarray:
    """The measured (unfiltered) total wrench in r (16) for the paper's frames, (N, 6)."""
    from scipy.spatial.transform import Rotation

    from phri_analysis.config import paper_setup

    fr = paper_setup().frames
    q = Rotation.from_quat(fr.q_r_h_xyzw)
    p = np.asarray(fr.p_r_h_m)
    u_r = np.array(recording["ft_robot"].values)
    u_h = np.array(recording["ft_human"].values)
    n = min(len(u_r), len(u_h))
    f_h = q.apply(u_h[:n, :3])
    f = u_r[:n, :3] + f_h
    tau = u_r[:n, 3:] + q.apply(u_h[:n, 3:]) + np.cross(p, f_h)
    return np.hstack([f, tau])


def ideal_fit(sim, method: str):
    """The same estimator on the simulator's true kinematics and the raw measured wrench
    (no filtering, no differentiation): what the excitation and the sensor noise allow."""
    from phri_analysis.dynamics import regressor
    from phri_analysis.estimation import fit_batch

    tr = sim.truth
    y = raw_wrench_r(sim.recording)
    n = min(len(y), len(tr.t_s))
    Phi = regressor(tr.a_r[:n], tr.g_r[:n], tr.omega_r[:n], tr.omega_dot_r[:n])
    return fit_batch(Phi, y[:n], method=method)


def accuracy(seeds: list[int], *, clock_offset_s: float, rows: list[Row], label: str) -> None:
    from phri_analysis.estimation import estimate
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import random_carried_object, simulate_identification

    res: dict[str, list[dict]] = {"wls": [], "consistent": [], "ideal_wls": []}
    realisable = []
    offsets = []
    print(f"\n{label}: {len(seeds)} seeds, random carried objects, 30 s paper excitation")
    print(
        f"  {'seed':>4s} {'m kg':>6s} {'Jmax':>7s}  {'method':10s} {'dm %':>7s} "
        f"{'max dc mm':>9s} {'max dJ %Jmax':>12s} {'z RMS':>6s} {'ideal dJ %':>10s}"
    )
    for seed in seeds:
        rng = np.random.default_rng(seed)
        body = random_carried_object(rng)
        sim = simulate_identification(rng=rng, body=body, clock_offset_s=clock_offset_s)
        sig = preprocess(sim.recording)
        offsets.append(sig.log.clock_offset_s)
        fit = ideal_fit(sim, "wls")
        ideal = errors(fit.theta, fit.theta_std, sim.truth)
        res["ideal_wls"].append(ideal)
        for method in ("wls", "consistent"):
            est = estimate(sig, method=method)
            e = errors(est.theta, est.theta_std, sim.truth)
            res[method].append(e)
            if method == "consistent":
                realisable.append(est.physically_consistent)
            print(
                f"  {seed:4d} {body.mass_kg:6.2f} {e['jmax']:7.4f}  {method:10s} "
                f"{e['mass_pct']:7.3f} {e['com_mm'].max():9.3f} {e['inertia_pct'].max():12.2f} "
                f"{np.sqrt(np.mean(e['z'] ** 2)):6.2f} {ideal['inertia_pct'].max():10.2f}"
            )
    if clock_offset_s:
        off = np.array([o if o is not None else np.nan for o in offsets])
        rows.append(
            Row(
                f"{label}: clock offset found (true {1000 * clock_offset_s:.1f} ms)",
                f"{1000 * np.nanmin(off):.2f} .. {1000 * np.nanmax(off):.2f} ms",
                "(preprocessing)",
                None,
            )
        )
    for method in ("wls", "consistent", "ideal_wls"):
        rs = res[method]
        tag = {"wls": "default wls", "consistent": "consistent", "ideal_wls": "ideal wls"}[method]
        info = method == "ideal_wls"
        m = max(r["mass_pct"] for r in rs)
        c = max(float(r["com_mm"].max()) for r in rs)
        j = max(float(r["inertia_pct"].max()) for r in rs)
        z = float(np.sqrt(np.mean(np.concatenate([r["z"] for r in rs]) ** 2)))
        n_j = sum(float(r["inertia_pct"].max()) < INERTIA_PCT for r in rs)
        pre = f"{label} {tag}"
        rows.append(
            Row(
                f"{pre}: worst mass error",
                f"{m:.3f} %",
                f"< {MASS_PCT} %",
                None if info else m < MASS_PCT,
            )
        )
        rows.append(
            Row(
                f"{pre}: worst CoM error",
                f"{c:.3f} mm",
                f"< {COM_MM} mm",
                None if info else c < COM_MM,
            )
        )
        rows.append(
            Row(
                f"{pre}: worst inertia error",
                f"{j:.2f} % of Jmax ({n_j}/{len(rs)} seeds < {INERTIA_PCT} %)",
                f"< {INERTIA_PCT} %",
                None if info else j < INERTIA_PCT,
            )
        )
        rows.append(
            Row(
                f"{pre}: RMS |error|/std",
                f"{z:.2f}",
                f"[{Z_LO}, {Z_HI}]",
                None if info else Z_LO <= z <= Z_HI,
            )
        )
    rows.append(
        Row(
            f"{label}: consistent realisable",
            f"{sum(realisable)}/{len(realisable)}",
            "all",
            all(realisable),
        )
    )


def weak_excitation(rows: list[Row]) -> None:
    from phri_analysis.estimation import estimate
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import paper_plate, simulate_identification

    n_ols_bad, n_cons_ok, n = 0, 0, 0
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        sim = simulate_identification(
            rng=rng, body=paper_plate(), duration_s=10.0, amplitude=(0.03, 0.015, 0.01)
        )
        sig = preprocess(sim.recording)
        ols = estimate(sig, method="ols")
        cons = estimate(sig, method="consistent")
        n += 1
        n_ols_bad += not ols.physically_consistent
        n_cons_ok += cons.physically_consistent
    rows.append(
        Row(
            "weak excitation (1/10 amplitude, paper plate): OLS not realisable",
            f"{n_ols_bad}/{n} runs",
            ">= 1 (the case to show)",
            n_ols_bad >= 1,
        )
    )
    rows.append(
        Row("weak excitation: consistent realisable", f"{n_cons_ok}/{n}", "all", n_cons_ok == n)
    )


def paper_rls(rows: list[Row]) -> tuple:
    from phri_analysis.estimation import estimate
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import paper_plate, simulate_identification

    sim = simulate_identification(rng=np.random.default_rng(2026), body=paper_plate())
    sig = preprocess(sim.recording)
    est = estimate(sig, method="rls")
    tr = est.trajectory
    th = sim.truth.theta
    t = tr.t_s - tr.t_s[0]
    m = tr.theta[:, 0]

    def at(ts: float) -> float:
        return float(m[min(np.searchsorted(t, ts), len(t) - 1)])

    print("\npaper's RLS (θ0 = ones, P0 = 100 I, δ = 0.95 until 15 s then 0.999), paper plate:")
    print(
        f"  mass: 6 ms {at(0.006):.3f}, 1 s {at(1.0):.3f}, 10 s {at(10.0):.3f}, "
        f"30 s {m[-1]:.3f} kg (true {th[0]:.3f}; paper: 3.00 at 6 ms, 3.06 at 10 s, 3.08 at 30 s)"
    )
    com = tr.theta[:, 1:4] / m[:, None]
    err = np.abs(com - th[1:4] / th[0]).max(axis=1)
    bad = np.flatnonzero(err > 0.01)
    t_conv = (
        float(t[bad[-1] + 1])
        if bad.size and bad[-1] + 1 < len(t)
        else (0.0 if not bad.size else float("inf"))
    )
    print(f"  CoM within 1 cm of the truth for good from t = {t_conv:.2f} s (paper: ~5 s)")
    phase = (t > 5.0) & (t < 15.0)
    per_axis = ", ".join(
        f"c_{ax} median {1000 * np.median(e):.1f} mm / p95 {1000 * np.percentile(e, 95):.1f} mm"
        for ax, e in zip("xyz", np.abs(com - th[1:4] / th[0])[phase].T, strict=True)
    )
    print(f"  CoM error during 5-15 s (δ = 0.95): {per_axis}")
    m_bad = np.flatnonzero(np.abs(m - th[0]) / th[0] > 0.02)
    t_mass = float(t[m_bad[-1] + 1]) if m_bad.size and m_bad[-1] + 1 < len(t) else 0.0
    early = (t > 1.0) & (t < 15.0)
    late = t > 16.0
    osc_early = float(np.max(np.std(tr.theta[early, 4:], axis=0)))
    osc_late = float(np.max(np.std(tr.theta[late, 4:], axis=0)))
    print(
        f"  inertia oscillation (largest std of an entry): δ = 0.95 phase {osc_early:.3f}, "
        f"after 15 s {osc_late:.3f} kg m² (paper: oscillating until ~12 s, then steady)"
    )
    rows.append(
        Row(
            "paper RLS: mass at 6 ms within 10 % of truth",
            f"{at(0.006):.3f} kg",
            "fast mass convergence",
            abs(at(0.006) - th[0]) / th[0] < 0.1,
        )
    )
    rows.append(
        Row(
            "paper RLS: CoM (1 cm) converges after mass (2 %)",
            f"CoM {t_conv:.2f} s, mass {t_mass:.3f} s",
            "slower CoM, converged by the end",
            t_mass < t_conv < float(t[-1]) - 1.0,
        )
    )
    rows.append(
        Row(
            "paper RLS: inertia std δ=0.95 / after 15 s",
            f"{osc_early:.3f} / {osc_late:.3f}",
            "oscillates, then settles",
            osc_early > 3 * osc_late,
        )
    )
    return sig, sim


def speed(sig, rows: list[Row]) -> None:
    from phri_analysis.estimation import PAPER_SCHEDULE, fit_batch, rls_replay

    Phi, y, t = sig.regressor(), sig.y, sig.t_s
    delta = PAPER_SCHEDULE.at(t - t[0])
    t0 = time.perf_counter()
    ref = rls_per_sample(Phi, y, delta)
    t_ref = time.perf_counter() - t0
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        traj = rls_replay(Phi, y, t)
        best = min(best, time.perf_counter() - t0)
    rel = np.abs(traj.theta - ref).max(axis=1) / np.abs(ref).max(axis=1)
    k_worst = int(np.argmax(rel))
    ks = sorted({k_worst, len(y) // 2, len(y) - 1})
    exact = exact_rls(Phi, y, delta, ks)
    print(f"\nRLS replay of {len(y)} samples: per-sample loop {t_ref:.3f} s, replay {best:.4f} s")
    for k in ks:
        e_fast = np.abs(traj.theta[k] - exact[k]).max() / np.abs(exact[k]).max()
        e_ref = np.abs(ref[k] - exact[k]).max() / np.abs(exact[k]).max()
        print(
            f"  sample {k:6d}: |replay - exact| {e_fast:.1e}, |loop - exact| {e_ref:.1e} "
            "(exact: long-double information form, rational solve)"
        )
    rows.append(
        Row(
            "RLS replay speed-up vs per-sample loop",
            f"{t_ref / best:.1f}x ({best * 1000:.0f} ms)",
            f">= {SPEEDUP:.0f}x",
            t_ref / best >= SPEEDUP,
        )
    )
    rows.append(
        Row(
            "RLS replay vs loop, max relative difference",
            f"{rel.max():.1e} (sample {k_worst})",
            f"<= {AGREE:g}",
            rel.max() <= AGREE,
        )
    )
    for method in ("ols", "wls", "tls", "consistent"):
        t0 = time.perf_counter()
        fit_batch(Phi, y, method=method)
        dt = time.perf_counter() - t0
        rows.append(
            Row(f"batch {method} on 30 s at 1 kHz", f"{dt:.3f} s", f"< {BATCH_S} s", dt < BATCH_S)
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n = 4 if args.quick else max(1, args.seeds)
    rows: list[Row] = []
    t0 = time.perf_counter()
    sig, _ = paper_rls(rows)
    speed(sig, rows)
    accuracy(list(range(n)), clock_offset_s=0.0, rows=rows, label="no offset")
    accuracy(list(range(50, 50 + n)), clock_offset_s=0.007, rows=rows, label="7 ms offset")
    weak_excitation(rows)
    width = max(len(r.name) for r in rows)
    print(f"\n{'figure':{width}s}  {'value':40s}  {'target':24s}  ok")
    for r in rows:
        ok = "-" if r.ok is None else ("yes" if r.ok else "MISSED")
        print(f"{r.name:{width}s}  {r.value:40s}  {r.target:24s}  {ok}")
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s)")
    missed = [r.name for r in rows if r.ok is False]
    if missed:
        print("TARGETS MISSED: " + "; ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
