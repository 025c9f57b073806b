"""Statistics of a study: contrasts between conditions on trial-level scores.

Per contrast (``proposed`` vs ``reference``, ``naive`` vs ``reference``,
``proposed`` vs ``naive``) and axis, three tests of the same difference A − B:

* ``mixedlm``: a linear mixed model ``score ~ condition`` with a random
  intercept per subject (statsmodels ``MixedLM``, REML) on every trial of the
  two conditions — uses all trials and the subject structure;
* ``paired_t``: a paired t-test on the subjects' mean scores (scipy);
* ``wilcoxon``: the exact Wilcoxon signed-rank test on the same subject means,
  flagged when the number of subjects makes p < 0.05 impossible (n = 5: the
  smallest two-sided p is 2 / 2⁵ = 0.0625, docs/MATH.md).

Holm's step-down correction is applied per method across the family of
contrasts × axes.  Convergence problems of the mixed model are caught and
recorded in the result, never printed.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis.errors import StudyError

__all__ = [
    "DEFAULT_CONTRASTS",
    "ContrastTest",
    "contrast_tests",
    "holm",
    "min_wilcoxon_p",
]

Array = NDArray[np.float64]
Row = tuple[str, str, str, float, float, float]

DEFAULT_CONTRASTS: tuple[tuple[str, str], ...] = (
    ("proposed", "reference"),
    ("naive", "reference"),
    ("proposed", "naive"),
)
_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class ContrastTest:
    """One test of condition ``a`` minus condition ``b`` on one axis.

    estimate : the difference (mixed model: fixed effect; t-test: mean of subject
        differences; Wilcoxon: median of subject differences), in score units
    ci95 : 95 % confidence interval of ``estimate`` or None
    p, p_holm : two-sided p-value, and Holm-adjusted within the method's family
    effect_size, effect_size_name : d_z (paired), standardised difference
        (mixed model: estimate / sqrt(subject variance + residual variance)),
        matched-pairs rank-biserial r (Wilcoxon)
    n_subjects, n_trials : what went in
    flags : e.g. ``p<0.05 impossible (n=5, min p=0.0625)``, convergence warnings
    """

    contrast: str
    a: str
    b: str
    axis: str
    method: str
    estimate: float
    ci95: tuple[float, float] | None
    p: float
    p_holm: float
    effect_size: float
    effect_size_name: str
    n_subjects: int
    n_trials: int
    flags: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "contrast": self.contrast,
            "a": self.a,
            "b": self.b,
            "axis": self.axis,
            "method": self.method,
            "estimate": _num(self.estimate),
            "ci95": None if self.ci95 is None else [_num(v) for v in self.ci95],
            "p": _num(self.p),
            "p_holm": _num(self.p_holm),
            "effect_size": _num(self.effect_size),
            "effect_size_name": self.effect_size_name,
            "n_subjects": self.n_subjects,
            "n_trials": self.n_trials,
            "flags": list(self.flags),
        }


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def holm(p: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (NaN entries are left NaN and not counted)."""
    arr = np.asarray(p, dtype=np.float64)
    out = np.full(arr.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(arr))
    m = len(idx)
    order = idx[np.argsort(arr[idx], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(arr[i])))
        out[i] = running
    return [float(v) for v in out]


def min_wilcoxon_p(n: int) -> float:
    """Smallest two-sided p of the exact signed-rank test with ``n`` non-zero pairs."""
    return min(1.0, 2.0 / 2.0**n) if n > 0 else 1.0


def _subject_means(rows: Sequence[Row], cond: str, k: int) -> dict[str, float]:
    acc: dict[str, list[float]] = {}
    for s, c, _t, *vals in rows:
        if c == cond:
            acc.setdefault(s, []).append(float(vals[k]))
    return {s: float(np.mean(v)) for s, v in acc.items()}


def _paired(
    diffs: Array, contrast: str, a: str, b: str, axis: str, n_trials: int
) -> list[ContrastTest]:
    from scipy import stats

    n = len(diffs)
    out: list[ContrastTest] = []
    mean = float(np.mean(diffs)) if n else float("nan")
    sd = float(np.std(diffs, ddof=1)) if n > 1 else float("nan")
    if n >= 2 and sd > 0:
        res = stats.ttest_1samp(diffs, 0.0)
        se = sd / math.sqrt(n)
        q = float(stats.t.ppf(0.975, n - 1))
        p_t, ci, dz = float(res.pvalue), (mean - q * se, mean + q * se), mean / sd
        flags_t: tuple[str, ...] = ()
    else:
        p_t, ci, dz = float("nan"), None, float("nan")
        flags_t = (f"not computable with n={n} subjects and sd={sd:.3g}",)
    out.append(
        ContrastTest(
            contrast,
            a,
            b,
            axis,
            "paired_t",
            mean,
            ci,
            p_t,
            float("nan"),
            dz,
            "d_z",
            n,
            n_trials,
            flags_t,
        )
    )
    nz = diffs[diffs != 0]
    flags_w: list[str] = []
    if len(nz) >= 1:
        res_w = stats.wilcoxon(nz, method="exact", alternative="two-sided")
        p_w = float(res_w.pvalue)
        ranks = stats.rankdata(np.abs(nz))
        r_plus, r_minus = float(ranks[nz > 0].sum()), float(ranks[nz < 0].sum())
        rb = (r_plus - r_minus) / (r_plus + r_minus)
    else:
        p_w, rb = float("nan"), float("nan")
    floor = min_wilcoxon_p(len(nz))
    if floor >= 0.05:
        flags_w.append(f"p<0.05 impossible (n={len(nz)}, min p={floor:.4g})")
    out.append(
        ContrastTest(
            contrast,
            a,
            b,
            axis,
            "wilcoxon",
            float(np.median(diffs)) if n else float("nan"),
            None,
            p_w,
            float("nan"),
            rb,
            "rank_biserial",
            n,
            n_trials,
            tuple(flags_w),
        )
    )
    return out


def _mixed(rows: Sequence[Row], contrast: str, a: str, b: str, axis: str, k: int) -> ContrastTest:
    import pandas as pd
    import statsmodels.formula.api as smf

    data = pd.DataFrame(
        [(s, 1.0 if c == a else 0.0, float(v[k])) for s, c, _t, *v in rows if c in (a, b)],
        columns=["subject", "is_a", "score"],
    )
    n_sub = int(data["subject"].nunique())
    nan = float("nan")

    def no_fit(why: tuple[str, ...]) -> ContrastTest:
        return ContrastTest(
            contrast,
            a,
            b,
            axis,
            "mixedlm",
            nan,
            None,
            nan,
            nan,
            nan,
            "standardised",
            n_sub,
            len(data),
            why,
        )

    if n_sub < 2 or len(data) < 4 or data["is_a"].nunique() < 2:
        return no_fit(("too few data for a mixed model",))
    flags: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # Standardised scores and Powell first: with a subject variance near
            # zero (the boundary) the gradient optimisers of statsmodels fail often.
            sd = float(data["score"].std()) or 1.0
            data["z"] = (data["score"] - data["score"].mean()) / sd
            fit = smf.mixedlm("z ~ is_a", data, groups=data["subject"]).fit(
                reml=True, method=["powell", "lbfgs", "bfgs"]
            )
        except (np.linalg.LinAlgError, ValueError) as err:
            return no_fit((f"failed: {err}",))
    for w in caught:
        text = f"{w.category.__name__}: {str(w.message).splitlines()[0]}"
        if text not in flags:
            flags.append(text)
    est = sd * float(fit.fe_params["is_a"])
    p = float(fit.pvalues["is_a"])
    lo, hi = (sd * float(v) for v in np.asarray(fit.conf_int().loc["is_a"]))
    group_var = float(np.asarray(fit.cov_re)[0, 0]) if np.size(fit.cov_re) else 0.0
    total_sd = sd * math.sqrt(max(group_var, 0.0) + float(fit.scale))
    d = est / total_sd if total_sd > 0 else nan
    if not bool(getattr(fit, "converged", True)):
        flags.append("mixed model did not converge")
    return ContrastTest(
        contrast,
        a,
        b,
        axis,
        "mixedlm",
        est,
        (lo, hi),
        p,
        nan,
        d,
        "standardised",
        n_sub,
        len(data),
        tuple(flags),
    )


def contrast_tests(
    rows: Sequence[Row],
    *,
    contrasts: Sequence[tuple[str, str]] = DEFAULT_CONTRASTS,
    methods: Sequence[str] = ("mixedlm", "paired_t", "wilcoxon"),
) -> list[ContrastTest]:
    """Every test of every contrast on every axis, Holm-corrected per method.

    rows : (subject, condition, trial, score_x, score_y, score_z) per trial, e.g.
        :attr:`InteractionError.trial_scores`.  Contrasts whose conditions are not
        both present are skipped; paired tests use the subjects that have both.
    """
    unknown = sorted(set(methods) - {"mixedlm", "paired_t", "wilcoxon"})
    if unknown:
        msg = f"unknown test method(s) {', '.join(unknown)}; known: mixedlm, paired_t, wilcoxon"
        raise StudyError(msg)
    present = {r[1] for r in rows}
    results: list[ContrastTest] = []
    for a, b in contrasts:
        if a not in present or b not in present:
            continue
        name = f"{a} vs {b}"
        for k, axis in enumerate(_AXES):
            ma, mb = _subject_means(rows, a, k), _subject_means(rows, b, k)
            both = sorted(set(ma) & set(mb))
            diffs = np.array([ma[s] - mb[s] for s in both])
            n_trials = sum(1 for r in rows if r[1] in (a, b) and r[0] in both)
            if "mixedlm" in methods:
                results.append(_mixed(rows, name, a, b, axis, k))
            if {"paired_t", "wilcoxon"} & set(methods):
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    paired = _paired(diffs, name, a, b, axis, n_trials)
                notes = tuple(
                    dict.fromkeys(
                        f"{w.category.__name__}: {str(w.message).splitlines()[0]}" for w in caught
                    )
                )
                results.extend(
                    ContrastTest(**{**t.__dict__, "flags": t.flags + notes})
                    for t in paired
                    if t.method in methods
                )
    by_method: dict[str, list[int]] = {}
    for i, r in enumerate(results):
        by_method.setdefault(r.method, []).append(i)
    final = list(results)
    for idx in by_method.values():
        adj = holm([results[i].p for i in idx])
        for i, pa in zip(idx, adj, strict=True):
            r = results[i]
            final[i] = ContrastTest(**{**r.__dict__, "p_holm": pa})
    return final
