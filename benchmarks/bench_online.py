"""Benchmark: online estimators on the paper's plate and 10 random carried objects.

simulate_identification (30 s, the paper's square-wave excitation and sensor noise)
-> causal preprocessing (the setup's clock offset known, as on a robot) -> every
online estimator of ``phri online compare``, scored against the truth, beside the
paper's RLS on the same recordings.

Target (issue 15): at least one estimator with mass < 1 %, CoM < 1 cm, inertia
< 10 % of J_max within 2 s and staying there, realisable at every instant, a
calibrated standard error (RMS of error/std after 1 s within 0.5-2), at <= 20 µs per
sample (best of 3 replays on the plate, all estimators timed side by side in the
same run) -- on every one of the 11 recordings.

``--objects N`` (default 10), ``--quick`` (plate + 3 objects).  Exit 1 on a miss.

The spread (issue 21, ``--spread N``, default 30; ``--spread-only``): N random objects
wider than the project's own (mass log-uniform 0.2-10 kg, J_max log-uniform 0.01-1
kg m² with a radius of gyration of at most 0.5 m, CoM up to 0.4 m from r, a box of
random proportions and orientation), each with the paper's excitation and a weaker one
(half its amplitude), 30 s: per method the fraction of the 2N recordings that
converge within 2 s and stay (mass 1 %, CoM 1 cm, inertia 10 % of J_max), are
realisable throughout and have rms z in 0.5-2 ("all"), the fraction that is right or
honestly not determined (from 2 s on, every group within its tolerance or flagged not
determined by the estimator's own standard error; realisable; z in 0.5-2), and the
first failing object.  The projected estimator (``consistent``) runs with its defaults
and, beside it, with the other candidates of :data:`CONSISTENT_CANDIDATES` (the
evidence for its defaults).  ``--quick``: the spread over its first 5 objects.

Measured (``--spread-only --spread 30``, 667 s on the shared 2-core machine): the
strict target is MISSED, the honest one met.  The batch fit of the first 2 s
determines 6/60 recordings (30 s: 34/60), so "within 2 s on every object" is not
physically reachable.  ``consistent`` (defaults δ = 1 with the errors-in-variables
correction): all three targets on 22/60 (37 %; every one of the 6 the data determine
within 2 s; converged at some time on all 34 the data determine within 30 s),
realisable 100 %, z in 0.5-2 100 %, right or honestly not determined 60/60 (100 %).
Candidates: δ = 0.9998 28 % / 97 %, 0.9995 20 % / 98 %, 0.999 17 % / 98 % (all /
right-or-not-determined); without the correction δ = 1 12 % / 45 %, δ = 0.999 (the
former default) 12 % / 78 %.  Every other method 0 % on both (none is realisable
throughout; ekf_logchol is, but its z is in range on 15 %).  First failing recording
(all): #0 paper, 0.25 kg, J_max 0.019 kg m², CoM 32 cm (the data do not determine its
inertia even over 30 s; consistent flags it).  On the project's own objects (the
first part) consistent converges within 0.72 s on 11/11, realisable, but its z
reaches 2.04 on object 7 (z range 0.64-2.04): a bias the causal preprocessing leaves
in mass and CoM, which the standard error of a 30 s memory no longer covers (δ =
0.9998: 0.99 on that object).

The clock offset (issue 21.4; ``--planted-offset-ms MS --offsets whole,causal``: the
spread simulated with that pose-minus-F/T offset, its causal signals with the offset of
``phri online compare --clock-offset whole`` and ``causal`` side by side, rows
``method [mode]``; ``truth``: known, and only then the candidates of ``consistent``;
the table is printed every 5 objects as the run goes).  Measured with 7 ms, 30
objects (2112 s): |error| of the offset median 0.068 / 0.085 ms, max 1.50 / 1.55 ms
(whole / causal; the causal one first applied at 1 s, on 60/60); ``consistent`` all
targets 37 % / 28 %, within 2 s 37 % / 28 %, realisable 100 % / 100 %, z in 0.5-2
95 % / 97 %, right or not determined 95 % / 97 %, converged at some time 85 % / 82 %
(median 3.30 / 4.24 s).  The causal loss is the start: offset 0 for the first second,
then the 1 s search (28 and 40 ms on the 0.28 kg object #4, which fails z causally).

``--long N --durations 30,60,120``: rms z of ``consistent`` (δ = 1 and δ = 0.9998) on
the first N objects of the spread, both excitations, the offset known.  Measured (5
objects): δ = 1 median 1.04 / 1.00 / 0.97 at 30 / 60 / 120 s, max 1.19 / 1.39 / 1.36,
in 0.5-2 on 10/10 at each; 240 s (3 objects): median 1.08, max 1.25, 6/6.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

WITHIN_S, US_MAX, Z_LO, Z_HI = 2.0, 20.0, 0.5, 2.0
#: A group flagged determined while its error exceeds the tolerance: at most this often.
CONFIDENT_WRONG_MAX = 0.05
#: Objects of the spread with ``--quick``.
QUICK_SPREAD = 5


def _recordings(n_objects: int) -> list[tuple[str, object, np.ndarray]]:
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import paper_plate, random_carried_object, simulate_identification

    out = []
    bodies = [("plate", paper_plate(), 2026)]
    for seed in range(n_objects):
        bodies.append((f"object {seed}", random_carried_object(np.random.default_rng(seed)), seed))
    for name, body, seed in bodies:
        sim = simulate_identification(rng=np.random.default_rng(1000 + seed), body=body)
        sig = preprocess(
            sim.recording, mode="causal", clock_offset_s=sim.truth.clock_offset_s, align=False
        )
        out.append((name, sig, np.asarray(sim.truth.theta)))
    return out


def _timing(sig: object, methods: tuple[str, ...], reps: int = 3) -> dict[str, float]:
    """Best-of-``reps`` µs per sample, every method once per round (side by side)."""
    from phri_analysis.estimation.online import online_problem, replay_online

    pr = online_problem(sig.regressor(), sig.y, sig.t_s)  # type: ignore[attr-defined]
    best = dict.fromkeys(methods, np.inf)
    for _ in range(reps):
        for m in methods:
            tr = replay_online(pr, m)
            best[m] = min(best[m], tr.us_per_sample)
    return best


def spread_body(rng: np.random.Generator):
    """A random object of the spread (see the module docstring)."""
    from scipy.spatial.transform import Rotation

    from phri_analysis.dynamics import InertialParameters

    m = float(np.exp(rng.uniform(np.log(0.2), np.log(10.0))))
    j_hi = min(1.0, 0.25 * m)  # radius of gyration <= 0.5 m
    j_max = float(np.exp(rng.uniform(np.log(0.01), np.log(max(j_hi, 0.0101)))))
    shape = rng.uniform(0.1, 1.0, size=3)
    shape[rng.integers(3)] = 1.0
    moments = np.array([shape[1] ** 2 + shape[2] ** 2, shape[0] ** 2 + shape[2] ** 2])
    moments = np.r_[moments, shape[0] ** 2 + shape[1] ** 2]
    J_c = np.diag(moments / moments.max() * j_max)
    R = Rotation.random(random_state=rng).as_matrix()
    d = rng.normal(size=3)
    com = d / np.linalg.norm(d) * rng.uniform(0.0, 0.4)
    return InertialParameters.from_com_inertia(m, com, R @ J_c @ R.T), j_max


def determinable(sig: object, theta: np.ndarray, within_s: float = WITHIN_S) -> tuple[bool, bool]:
    """What the data can determine: (within ``within_s``, within the whole record).

    The batch weighted least-squares fit of the first ``within_s`` and of the whole
    record (the online estimators' own scaled, whitened problem, corrected for the
    noise of ω̇ as ``consistent`` is: information ``A - n N₁``, capped), with its
    standard errors (the sandwich ``A_c⁻¹ A A_c⁻¹``) from the residual's power and
    autocorrelation (the noise scale s² κ of ``estimation.online._common``, 50 lags,
    over the fitted span), scored as
    ``compare_online`` scores: mass % of m, CoM mm (largest axis, first-order
    ``c = h / m``), inertia entries % of J_max.  Determined when, for all three,
    both twice the standard error and the fit's actual error are below the
    tolerance; within 2 s needs the whole record too (converging means staying).
    No causal estimator can be expected to do better than the batch fit of the same
    samples; the constraint of physical consistency can add a little.
    """
    from phri_analysis.dynamics import inertial_from_theta
    from phri_analysis.estimation.online import CONVERGED, errors_over_time
    from phri_analysis.estimation.online._common import as_online_problem
    from phri_analysis.estimation.online.consistent import _corrected

    pr = as_online_problem(sig)
    jmax = float(np.max(np.linalg.eigvalsh(inertial_from_theta(theta).inertia_com_kg_m2)))
    tol = np.array([CONVERGED[k] for k in ("mass_pct", "com_mm", "inertia_pct")])
    m, h = theta[0], theta[1:4]

    def ok(n: int) -> bool:
        X = pr.Phi_w[:n].reshape(-1, 10)
        A = X.T @ X
        Ac = _corrected(A[None], n * pr.N1[None])[0]
        th_s = np.linalg.solve(Ac, X.T @ pr.y_w[:n].reshape(-1))
        E = pr.y_w[:n] - np.einsum("nij,j->ni", pr.Phi_w[:n], th_s)
        s2 = float(np.mean(np.sum(E * E, axis=1))) / 6.0
        L = 50
        kappa = 1.0 + sum(
            2.0 * (1.0 - lag / (L + 1)) * float(np.mean(np.sum(E[lag:] * E[:-lag], axis=1)))
            for lag in range(1, L + 1)
        ) / (6.0 * s2)
        Ai = np.linalg.inv(Ac)
        C = Ai @ A @ Ai * s2 * max(kappa, 0.25) * np.outer(pr.c, pr.c)
        G = np.zeros((3, 10))
        G[:, 1:4] = np.eye(3) / m
        G[:, 0] = -h / m**2
        two_sigma = 2.0 * np.array(
            [
                100.0 * np.sqrt(C[0, 0]) / m,
                1000.0 * np.sqrt(np.max(np.diag(G @ C @ G.T))),
                100.0 * np.sqrt(np.max(np.diag(C)[4:])) / jmax,
            ]
        )
        err = errors_over_time(th_s * pr.c, theta)[0]
        return bool(np.all(np.maximum(two_sigma, err) < tol))

    n_w = int(np.searchsorted(pr.t_s - pr.t_s[0], within_s, side="right"))
    whole = ok(len(pr))
    return whole and ok(n_w), whole


#: The candidates for the projected estimator's defaults, measured on the spread:
#: (label, ``[online.consistent]`` options); the first is the shipped default.
CONSISTENT_CANDIDATES: tuple[tuple[str, dict[str, object]], ...] = (
    ("consistent", {}),
    ("δ=0.9998", {"delta": 0.9998}),
    ("δ=0.9995", {"delta": 0.9995}),
    ("δ=0.999", {"delta": 0.999}),
    ("δ=1 no eiv", {"delta": 1.0, "correct_eiv": False}),
    ("δ=0.999 no eiv", {"delta": 0.999, "correct_eiv": False}),
)
_COLS = ("all", "fast", "realisable", "z", "honest", "late", "right_or_nd")


def _flags(sc: object) -> dict[str, bool]:
    """The spread's per-recording verdicts of one score (module docstring)."""
    from phri_analysis.estimation.online import CONVERGED

    lim = np.array([CONVERGED[k] for k in ("mass_pct", "com_mm", "inertia_pct")])
    t_conv = sc.t_converge_s  # type: ignore[attr-defined]
    fast = t_conv is not None and t_conv <= WITHIN_S
    real = bool(sc.realisable)  # type: ignore[attr-defined]
    zok = bool(Z_LO <= sc.z_rms <= Z_HI)  # type: ignore[attr-defined]
    tr = sc.trajectory  # type: ignore[attr-defined]
    after = (tr.t_s - tr.t_s[0]) > WITHIN_S
    wrong = sc.determined & ~(sc.errors < lim)  # type: ignore[attr-defined]
    cw2 = float(np.mean(np.any(wrong[after], axis=1))) if after.any() else 0.0
    return {
        "all": fast and real and zok,
        "fast": fast,
        "realisable": real,
        "z": zok,
        "honest": sc.confident_wrong_fraction <= CONFIDENT_WRONG_MAX,  # type: ignore[attr-defined]
        "late": t_conv is not None and real and zok,
        # from 2 s on, each group right or flagged 'not determined' (a determined group
        # with an error above its tolerance on <= 5 % of the samples), realisable, z ok
        "right_or_nd": real and zok and cw2 <= CONFIDENT_WRONG_MAX,
    }


#: Where the spread's causal signals get the clock offset (``--offsets``): the truth
#: (known, as on a calibrated robot), the whole-record search (``phri online compare
#: --clock-offset whole``) or the causal one (its default).
OFFSET_MODES = ("truth", "whole", "causal")
_FAILED = dict.fromkeys(_COLS, False)


def _spread_signals(recording: object, truth_s: float, modes: tuple[str, ...]) -> dict:
    """Causal signals per offset mode (None: the whole-record search failed), and the
    offsets found (s), as ``{mode: (signals or None, offset_s or the error)}``."""
    from phri_analysis.errors import PreprocessError
    from phri_analysis.preprocess import preprocess
    from phri_analysis.preprocess.causal_clock import preprocess_causal_clock

    out: dict[str, tuple[object, object]] = {}
    for mode in modes:
        if mode == "truth":
            sig = preprocess(recording, mode="causal", clock_offset_s=truth_s, align=False)  # type: ignore[arg-type]
        elif mode == "whole":
            try:
                sig = preprocess(recording, mode="causal")  # type: ignore[arg-type]
            except PreprocessError as err:
                out[mode] = (None, str(err))
                continue
        else:
            sig = preprocess_causal_clock(recording)  # type: ignore[arg-type]
        out[mode] = (sig, sig.log.clock_offset_s)
    return out


def spread(
    n_objects: int, *, planted_s: float = 0.0, offsets: tuple[str, ...] = ("truth",)
) -> bool:
    """The spread table; True when the best method meets everything on every recording
    the data determine within 2 s (see :func:`determinable`).

    ``planted_s``: the pose-minus-F/T clock offset simulated; ``offsets``: the modes of
    :data:`OFFSET_MODES` run side by side (the candidates of ``consistent`` only with
    ``truth``); with more than the truth, each row is ``method [mode]``.
    """
    from phri_analysis.config import TrialConfig
    from phri_analysis.estimation.online import ONLINE_METHODS, compare_online
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import simulate_identification
    from phri_analysis.simulate.trial import PAPER_ID_AMPLITUDE

    t0 = time.perf_counter()
    variants = [
        (tag, TrialConfig.from_mapping({"online": {"consistent": opts}}))
        for tag, opts in CONSISTENT_CANDIDATES[1:]
    ]
    plain = offsets == ("truth",)
    rows: dict[str, list[dict[str, bool]]] = {}
    conv: dict[str, list[float | None]] = {}
    found: dict[str, list[float | None]] = {m: [] for m in offsets if m != "truth"}
    first_applied: list[float | None] = []
    names: list[str] = []
    feas: list[tuple[bool, bool]] = []

    def _report(k_obj: int) -> bool:
        """The table over the first ``k_obj`` objects (printed as the run goes)."""
        partial = "" if k_obj == n_objects else " (so far)"
        n = 2 * k_obj
        i2 = [k for k, f in enumerate(feas) if f[0]]
        i30 = [k for k, f in enumerate(feas) if f[1]]
        print(
            f"\nspread{partial}: {k_obj} random objects x (paper, weak excitation) = {n} "
            "recordings, "
            f"30 s, causal preprocessing ({time.perf_counter() - t0:.0f} s); planted clock "
            f"offset {1e3 * planted_s:g} ms; offset from: {', '.join(offsets)}"
        )
        for mode, vals in found.items():
            ok = [v for v in vals if v is not None]
            err = np.abs(np.asarray(ok) - planted_s) * 1e3 if ok else np.array([np.nan])
            print(
                f"  {mode} offset: found on {len(ok)}/{len(vals)}; |error| vs planted median "
                f"{np.median(err):.3f} ms, 90th pct {np.percentile(err, 90):.3f} ms, max "
                f"{np.max(err):.3f} ms"
            )
        if first_applied:
            fa = [t for t in first_applied if t is not None]
            print(
                f"  causal offset first applied at {np.median(fa) if fa else np.nan:.2f} s "
                f"(median; latest {max(fa) if fa else np.nan:.2f} s); never on "
                f"{sum(t is None for t in first_applied)}/{len(first_applied)}"
            )
        print(
            f"  the data determine it (batch fit: 2σ and error within the tolerances) within 2 s "
            f"on {len(i2)}/{n}, within 30 s on {len(i30)}/{n}"
        )
        width = max(16, *(len(m) for m in rows))
        print(
            f"  {'method':{width}s} {'all':>5s} {'2 s+stay':>8s} {'realis.':>7s} {'z 0.5-2':>7s} "
            f"{'honest':>6s} {'right/nd':>8s} | {'det. 2 s':>8s} | {'det. 30 s':>9s} | "
            f"{'conv.':>5s} {'t med':>5s} {'t max':>5s}  first miss (all) | first miss (right/nd)"
        )
        best = best_h = 0.0
        for m, rs in rows.items():
            frac = {c: sum(r[c] for r in rs) / len(rs) for c in _COLS}
            f2 = sum(rs[k]["all"] for k in i2) / len(i2) if i2 else float("nan")
            f30 = sum(rs[k]["late"] for k in i30) / len(i30) if i30 else float("nan")
            best = max(best, frac["all"])
            best_h = max(best_h, frac["right_or_nd"])
            bad = next((names[k] for k, r in enumerate(rs) if not r["all"]), "-")
            bad_h = next((names[k] for k, r in enumerate(rs) if not r["right_or_nd"]), "-")
            tc = [t for t in conv[m] if t is not None]
            print(
                f"  {m:{width}s} {frac['all']:5.0%} {frac['fast']:8.0%} {frac['realisable']:7.0%} "
                f"{frac['z']:7.0%} {frac['honest']:6.0%} {frac['right_or_nd']:8.0%} | {f2:8.0%} | "
                f"{f30:9.0%} | {len(tc) / len(conv[m]):5.0%} "
                f"{np.median(tc) if tc else np.nan:5.2f} {max(tc) if tc else np.nan:5.2f}  "
                f"{bad} | {bad_h}"
            )
        print(
            "  (all: within 2 s and staying, realisable, z in 0.5-2; honest: a group flagged "
            f"determined with an error above its tolerance on <= {CONFIDENT_WRONG_MAX:.0%} of "
            "the samples after 1 s; right/nd: realisable, z in 0.5-2 and from 2 s on every "
            "group right or flagged not determined (honest after 2 s); det. 2 s: 'all' among "
            "the recordings the data determine within 2 s; det. 30 s: converged at any time, "
            "realisable, z in 0.5-2, among those determined within 30 s; the consistent rows "
            "below the methods are candidates for its defaults, the shipped one first; conv.: "
            "converged at some time (and staying), t med / t max: its time, s, median / latest)"
        )
        print(f"  best method: all targets on {best:.0%} of the recordings (target 100 %)")
        print(f"  best method: right or honestly not determined on {best_h:.0%} (target 100 %)")
        return best == 1.0

    for i in range(n_objects):
        body, j_max = spread_body(np.random.default_rng(5000 + i))
        for exc, amp in (("paper", 1.0), ("weak", 0.5)):
            sim = simulate_identification(
                rng=np.random.default_rng(6000 + i),
                body=body,
                amplitude=np.asarray(PAPER_ID_AMPLITUDE) * amp,
                clock_offset_s=planted_s,
            )
            truth_sig = preprocess(
                sim.recording, mode="causal", clock_offset_s=sim.truth.clock_offset_s, align=False
            )
            name = (
                f"#{i} {exc}: m {body.mass_kg:.2f} kg, J_max {j_max:.3f}, "
                f"|c| {100 * np.linalg.norm(body.com_m):.0f} cm"
            )
            th = np.asarray(sim.truth.theta)
            f2, f30 = determinable(truth_sig, th)
            names.append(name)
            feas.append((f2, f30))
            sigs = _spread_signals(sim.recording, sim.truth.clock_offset_s, offsets)
            passed, honest, said = [], [], []
            nd: tuple[str, ...] = ()
            for mode, (sig, off) in sigs.items():
                suffix = "" if plain else f" [{mode}]"
                if mode != "truth":
                    found[mode].append(off if sig is not None else None)  # type: ignore[arg-type]
                    said.append(
                        f"{mode} {1e3 * off:+.2f} ms"  # type: ignore[operator]
                        if sig is not None
                        else f"{mode} failed ({off})"
                    )
                if mode == "causal" and sig is not None:
                    sch = sig.log.clock_offset_schedule  # type: ignore[attr-defined]
                    first_applied.append(sch[1][0] if len(sch) > 1 else None)
                if sig is None:
                    for m in ONLINE_METHODS:
                        rows.setdefault(m + suffix, []).append(_FAILED)
                        conv.setdefault(m + suffix, []).append(None)
                    continue
                cmp = compare_online(sig, th, methods=ONLINE_METHODS, source=name)  # type: ignore[arg-type]
                scored = [(sc.method + suffix, sc) for sc in cmp.scores]
                if mode == "truth":
                    nd = cmp.score("consistent").not_determined
                    for tag, cfg in variants:
                        sc = compare_online(sig, th, methods=("consistent",), config=cfg)  # type: ignore[arg-type]
                        scored.append((tag + suffix, sc.scores[0]))
                for tag, sc in scored:
                    fl = _flags(sc)
                    rows.setdefault(tag, []).append(fl)
                    conv.setdefault(tag, []).append(sc.t_converge_s)
                    if fl["all"]:
                        passed.append(tag)
                    if fl["right_or_nd"]:
                        honest.append(tag)
            print(
                f"  {name}: data determine it within 2 s {'yes' if f2 else 'no'}, "
                f"30 s {'yes' if f30 else 'no'}; all targets met by {', '.join(passed) or 'none'}"
                f"; right or not determined: {', '.join(honest) or 'none'}"
                + (
                    f"; consistent says not determined at 30 s: {', '.join(nd) or '-'}"
                    if "truth" in offsets
                    else ""
                )
                + (f"; clock offset {', '.join(said)}" if said else ""),
                flush=True,
            )
        if (i + 1) % 5 == 0 and i + 1 < n_objects:
            _report(i + 1)

    return _report(n_objects)


#: The ``consistent`` settings measured on long recordings (``--long``): the default and
#: the closest candidate with forgetting.
LONG_CANDIDATES: tuple[tuple[str, dict[str, object]], ...] = (
    ("consistent", {}),
    ("δ=0.9998", {"delta": 0.9998}),
)


def long_z(n_objects: int, durations: tuple[float, ...]) -> None:
    """rms z of ``consistent`` on longer recordings of the spread's first objects.

    With no forgetting (δ = 1) the standard error keeps shrinking as the record grows,
    while a bias the causal preprocessing leaves does not: z may grow with the length.
    Per object, excitation and duration: the rms z after 1 s (as the spread scores it),
    over the last 10 s, and the largest per-parameter rms z; the clock offset known.
    """
    from phri_analysis.config import TrialConfig
    from phri_analysis.estimation.online import compare_online
    from phri_analysis.preprocess import preprocess
    from phri_analysis.simulate import simulate_identification
    from phri_analysis.simulate.trial import PAPER_ID_AMPLITUDE

    t0 = time.perf_counter()
    cfgs = [
        (tag, TrialConfig.from_mapping({"online": {"consistent": o}}))
        for tag, o in LONG_CANDIDATES
    ]
    zs: dict[tuple[str, float], list[float]] = {}
    print(
        f"{'object':44s} {'dur s':>5s} {'method':10s} {'z rms':>6s} {'z last 10 s':>11s} "
        f"{'z max par':>9s} {'converged':>9s}"
    )
    for i in range(n_objects):
        body, j_max = spread_body(np.random.default_rng(5000 + i))
        for exc, amp in (("paper", 1.0), ("weak", 0.5)):
            name = (
                f"#{i} {exc}: m {body.mass_kg:.2f} kg, J_max {j_max:.3f}, "
                f"|c| {100 * np.linalg.norm(body.com_m):.0f} cm"
            )
            for dur in durations:
                sim = simulate_identification(
                    rng=np.random.default_rng(6000 + i),
                    body=body,
                    amplitude=np.asarray(PAPER_ID_AMPLITUDE) * amp,
                    duration_s=dur,
                )
                sig = preprocess(
                    sim.recording,
                    mode="causal",
                    clock_offset_s=sim.truth.clock_offset_s,
                    align=False,
                )
                th = np.asarray(sim.truth.theta)
                for tag, cfg in cfgs:
                    sc = compare_online(sig, th, methods=("consistent",), config=cfg).scores[0]
                    tr = sc.trajectory
                    t = tr.t_s - tr.t_s[0]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        z = ((tr.theta - th) / tr.theta_std)[t > t[-1] - 10.0]
                    z_last = float(np.sqrt(np.mean(z[np.isfinite(z)] ** 2)))
                    zs.setdefault((tag, dur), []).append(sc.z_rms)
                    conv = "never" if sc.t_converge_s is None else f"{sc.t_converge_s:.2f} s"
                    print(
                        f"{name:44s} {dur:5.0f} {tag:10s} {sc.z_rms:6.2f} {z_last:11.2f} "
                        f"{np.nanmax(sc.z_rms_per_param):9.2f} {conv:>9s}",
                        flush=True,
                    )
    print(f"\nlong recordings ({time.perf_counter() - t0:.0f} s): rms z per duration")
    for (tag, dur), v in zs.items():
        a = np.asarray(v)
        inside = np.mean((a >= Z_LO) & (a <= Z_HI))
        print(
            f"  {tag:10s} {dur:5.0f} s: z rms median {np.median(a):.2f}, max {a.max():.2f}, "
            f"min {a.min():.2f}; in {Z_LO}-{Z_HI} on {inside:.0%} of {len(a)}"
        )


def main() -> int:
    from phri_analysis.estimation.online import ONLINE_METHODS, compare_online

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=10)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--spread", type=int, default=30, help="objects of the spread (0: none)")
    ap.add_argument("--spread-only", action="store_true")
    ap.add_argument(
        "--planted-offset-ms",
        type=float,
        default=0.0,
        help="the spread's simulated pose-minus-F/T clock offset, ms (default 0)",
    )
    ap.add_argument(
        "--offsets",
        default="truth",
        help="comma-separated offset modes of the spread, side by side: truth (known), "
        "whole (the whole-record search), causal (phri online compare's default)",
    )
    ap.add_argument(
        "--long",
        type=int,
        default=0,
        help="only rms z of consistent on this many spread objects at --durations",
    )
    ap.add_argument("--durations", default="30,60,120", help="seconds, for --long")
    args = ap.parse_args()
    if args.long:
        long_z(args.long, tuple(float(d) for d in args.durations.split(",")))
        return 0
    offsets = tuple(m.strip() for m in args.offsets.split(",") if m.strip())
    if not offsets or any(m not in OFFSET_MODES for m in offsets):
        ap.error(f"--offsets: expected some of {', '.join(OFFSET_MODES)}, got {args.offsets!r}")
    kw = {"planted_s": 1e-3 * args.planted_offset_ms, "offsets": offsets}
    n_spread = min(args.spread, QUICK_SPREAD) if args.quick else args.spread
    if args.spread_only:
        return 0 if spread(max(1, n_spread), **kw) else 1
    n_obj = 3 if args.quick else max(0, args.objects)
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    recs = _recordings(n_obj)
    methods = ONLINE_METHODS
    print(
        f"{len(recs)} recordings (paper plate + {n_obj} random carried objects), 30 s paper "
        f"excitation and noise, causal preprocessing; load average {load:.1f} on "
        f"{os.cpu_count()} cores"
    )
    results: dict[str, list] = {m: [] for m in methods}
    for name, sig, theta in recs:
        cmp = compare_online(sig, theta, methods=methods, source=name)  # type: ignore[arg-type]
        print(f"\n{name}: m = {theta[0]:.2f} kg")
        for line in cmp.table():
            print("  " + line)
        for s in cmp.scores:
            results[s.method].append(s)
    speed = _timing(recs[0][1], methods)
    print(
        "\nacross the recordings (worst case; z pooled RMS; µs best of 3 on the plate, all "
        "estimators timed side by side in one run):"
    )
    print(
        f"  {'method':12s} {'converged (worst)':>17s} {'within 2 s':>10s} "
        f"{'err @ 2 s (worst)':>22s} {'z rms':>6s} {'z range':>11s} {'realisable':>10s} "
        f"{'µs/sample':>9s}  target"
    )
    winners = []
    for m in methods:
        ss = results[m]
        tc = [s.t_converge_s for s in ss]
        worst = "never" if any(t is None for t in tc) else f"{max(tc):.2f} s"
        n_fast = sum(t is not None and t <= WITHIN_S for t in tc)
        e2 = [s.errors_at.get(2.0) for s in ss]
        em = max(e["mass_pct"] for e in e2 if e)
        ec = max(e["com_mm"] for e in e2 if e)
        ej = max(e["inertia_pct"] for e in e2 if e)
        zs = np.array([s.z_rms for s in ss])
        z_pool = float(np.sqrt(np.mean(zs**2)))
        real = sum(s.realisable for s in ss)
        ok = (
            n_fast == len(ss)
            and real == len(ss)
            and bool(np.all((zs >= Z_LO) & (zs <= Z_HI)))
            and speed[m] <= US_MAX
        )
        if ok:
            winners.append(m)
        print(
            f"  {m:12s} {worst:>17s} {n_fast:>5d}/{len(ss):<4d} "
            f"{em:6.3f} % {ec:5.2f} mm {ej:5.1f} % {z_pool:6.2f} {zs.min():5.2f}-{zs.max():<5.2f}"
            f" {real:>5d}/{len(ss):<4d} {speed[m]:9.1f}  {'MET' if ok else '-'}"
        )
    paper = results["rls_paper"]
    tp = [s.t_converge_s for s in paper]
    n2 = sum(t is not None and t <= WITHIN_S for t in tp)
    tmax = max((t for t in tp if t is not None), default=float("nan"))
    print(
        f"\npaper's RLS beside them: converged within 2 s on {n2}/{len(tp)} recordings "
        f"(latest {tmax:.1f} s), never on {sum(t is None for t in tp)}"
    )
    spread_ok = spread(n_spread, **kw) if n_spread > 0 else True
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s)")
    if not spread_ok:
        print("SPREAD TARGET MISSED: no method met everything on every spread recording")
    if winners:
        print(f"target met by: {', '.join(winners)}")
        return 0
    print(
        "TARGET MISSED: no estimator converged within 2 s, stayed realisable, calibrated "
        "and <= 20 µs/sample on every recording"
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
