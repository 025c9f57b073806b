"""The study report: one self-contained HTML file, ``metrics.json`` and the figures.

:func:`build_report` renders the Jinja2 template (autoescaped: subject,
condition and file names from a manifest can hold anything) with the figures
inline as base64 PNG; :func:`write_report` writes ``index.html``,
``metrics.json`` and ``figures/*.svg|png`` atomically into one folder.
"""

from __future__ import annotations

import base64
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from phri_analysis._jsonutil import json_default
from phri_analysis.fsutil import atomic_dir
from phri_analysis.report import figures as F
from phri_analysis.report.figures import RenderedFigure
from phri_analysis.report.provenance import Provenance
from phri_analysis.study.pipeline import StudyAnalysis

__all__ = [
    "PAPER_INTERACTION_ERROR",
    "IdentificationRun",
    "Report",
    "build_report",
    "identification_figures",
    "representative_subject",
    "study_figures",
    "write_report",
    "write_report_files",
]

Array = NDArray[np.float64]

#: The paper's Section V-C numbers (time-mean and time-max of the across-subject mean).
PAPER_INTERACTION_ERROR: Mapping[str, Mapping[str, tuple[float, float, float]]] = {
    "proposed": {"mean": (1.3, 1.0, 1.0), "max": (2.4, 1.5, 1.2)},
    "naive": {"mean": (2.3, 3.8, 1.4), "max": (3.6, 6.0, 2.1)},
}
_THETA_NAMES = ("m", "m c_x", "m c_y", "m c_z", "J_xx", "J_xy", "J_xz", "J_yy", "J_yz", "J_zz")


@dataclass(frozen=True, eq=False)
class IdentificationRun:
    """An identification run for the report (the paper's V-B, Fig. 3).

    t_s : shape (T,), s; theta : shape (T, 10) — recursive estimate over time;
    truth : shape (10,) or None; estimates : method -> identification summary
    (see :func:`phri_analysis.study.pipeline.identification_summary`);
    excitation_t_s, min_eig, condition_number : shape (K,) or None.
    """

    t_s: Array
    theta: Array
    truth: Array | None = None
    estimates: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    excitation_t_s: Array | None = None
    min_eig: Array | None = None
    condition_number: Array | None = None
    threshold: float | None = None
    source: str = ""
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Report:
    """A rendered report: the HTML text, the metrics and the figures."""

    html: str
    metrics: Mapping[str, Any]
    figures: tuple[RenderedFigure, ...]


def representative_subject(analysis: StudyAnalysis) -> str:
    """The subject whose mean interaction error (all conditions, axes) is the median one."""
    ie = analysis.interaction
    scores = {
        s: float(np.mean([e.mean() for e in ie.per_subject[s].values()])) for s in ie.subjects
    }
    ranked = sorted(scores, key=lambda s: (scores[s], s))
    return ranked[(len(ranked) - 1) // 2]


def _identifiability(ident: Mapping[str, Any] | None) -> float | None:
    """log10 of the smallest excitation eigenvalue of a trial, when the estimate has one."""
    if not ident or "error" in ident:
        return None
    exc = ident.get("excitation") or {}
    me = exc.get("min_eig")
    if me is None or not isinstance(me, int | float) or not math.isfinite(me) or me <= 0:
        return None
    return math.log10(float(me))


def study_figures(analysis: StudyAnalysis, *, subject: str | None = None) -> list[RenderedFigure]:
    """Fig. 5, Fig. 4 (one subject), the per-subject overview and the trade-off."""
    ie = analysis.interaction
    out = []
    fig5 = F.fig_interaction_error(ie.tau, ie.across_mean, ie.across_std)
    out.append(
        F.render(
            fig5, name="fig5_interaction_error", title="Fig. 5 — interaction error across subjects"
        )
    )
    subj = subject or representative_subject(analysis)
    order = [c for c in ie.conditions if c in ie.mean_force[subj]]
    fig4 = F.fig_mean_force(
        ie.tau,
        {c: ie.mean_force[subj][c] for c in order},
        {c: ie.std_force[subj][c] for c in order},
        subject=subj,
    )
    out.append(
        F.render(
            fig4, name="fig4_mean_force", title=f"Fig. 4 — mean human force of subject {subj}"
        )
    )
    fig_o = F.fig_subject_overview(ie.per_subject_summary())
    out.append(F.render(fig_o, name="subjects", title="Interaction error per subject"))
    trials: dict[tuple[str, str, str], float] = {
        (s, c, t): float(np.mean(v)) for s, c, t, *v in ie.trial_scores
    }
    conds, dist, ident = [], [], []
    for r in analysis.results:
        k = (r.row.subject, r.row.condition, r.row.trial)
        q = _identifiability(r.identification)
        if k in trials and q is not None:
            conds.append(r.row.condition)
            dist.append(trials[k])
            ident.append(q)
    if ident:
        fig_t = F.fig_tradeoff(
            conds, dist, ident, identifiability_label="log10 λ_min of the excitation (22)"
        )
        out.append(F.render(fig_t, name="tradeoff", title="Identifiability against disturbance"))
    return out


def identification_figures(run: IdentificationRun) -> list[RenderedFigure]:
    """Fig. 3 and the excitation over time of an identification run."""
    out = [
        F.render(
            F.fig_estimates(run.t_s, run.theta, truth=run.truth),
            name="fig3_estimates",
            title="Fig. 3 — recursive estimates over time (truth dotted)",
        )
    ]
    if run.excitation_t_s is not None and run.min_eig is not None:
        out.append(
            F.render(
                F.fig_excitation(
                    run.excitation_t_s, run.min_eig, run.condition_number, threshold=run.threshold
                ),
                name="excitation",
                title="Excitation over time",
            )
        )
    return out


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(v):
        return "—"
    if v != 0 and (abs(v) < 10**-(digits) or abs(v) >= 1e5):
        return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}" if abs(v) >= 1 else f"{v:.{digits}f}".rstrip("0").rstrip(".")


def _fmt_p(p: Any) -> str:
    if p is None or not isinstance(p, int | float) or not math.isfinite(p):
        return "—"
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("phri_analysis.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["fmt"] = _fmt
    env.filters["fmt_p"] = _fmt_p
    env.filters["b64"] = lambda b: base64.b64encode(b).decode("ascii")
    return env


def _clean(obj: Any) -> Any:
    """NaN/inf to None so that metrics.json is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        return _clean(obj.item())
    return obj


def _findings(analysis: StudyAnalysis) -> list[str]:
    ie = analysis.interaction
    out = []
    for c in analysis.design.conditions:
        if c in ie.summary:
            m = ", ".join(_fmt(v, 2) for v in ie.summary[c]["mean"])
            mx = ", ".join(_fmt(v, 2) for v in ie.summary[c]["max"])
            out.append(f"{c}: interaction error mean [{m}], max [{mx}] (x, y, z)")
    sig = [
        t
        for t in analysis.tests
        if t.method == "mixedlm" and math.isfinite(t.p_holm) and t.p_holm < 0.05
    ]
    for t in sig:
        direction = "higher" if t.estimate > 0 else "lower"
        lo, hi = t.ci95 if t.ci95 is not None else (None, None)
        out.append(
            f"mixed model: {t.a} is {direction} than {t.b} on {t.axis} "
            f"(difference {_fmt(t.estimate, 2)}, 95 % CI [{_fmt(lo, 2)}, {_fmt(hi, 2)}], "
            f"Holm p {_fmt_p(t.p_holm)})"
        )
    if not sig and analysis.tests:
        out.append("mixed model: no contrast significant after Holm correction")
    return out


def build_report(
    *,
    analysis: StudyAnalysis | None,
    provenance: Provenance,
    identification: IdentificationRun | None = None,
    title: str = "phri study report",
    subject: str | None = None,
    with_figures: bool = True,
) -> Report:
    """Render the HTML report and assemble ``metrics.json`` (nothing is written).

    subject : the subject of Fig. 4 (default: :func:`representative_subject`);
    with_figures : False leaves the figures out (a quick text-only report).
    """
    figs: list[RenderedFigure] = []
    id_figs: list[RenderedFigure] = []
    metrics: dict[str, Any] = {}
    if analysis is not None:
        figs = study_figures(analysis, subject=subject) if with_figures else []
        metrics.update(analysis.metrics())
    if identification is not None:
        id_figs = identification_figures(identification) if with_figures else []
        metrics["identification_run"] = {
            "estimates": _clean(dict(identification.estimates)),
            "truth": None
            if identification.truth is None
            else list(map(float, identification.truth)),
            "source": identification.source,
        }
    metrics["provenance"] = provenance.to_dict()
    metrics = _clean(metrics)
    ctx: dict[str, Any] = {
        "title": title,
        "analysis": analysis,
        "provenance": provenance,
        "config_json": json.dumps(provenance.config, indent=2, sort_keys=True, default=str),
        "figures": figs,
        "id_figures": id_figs,
        "identification": identification,
        "theta_names": _THETA_NAMES,
        "paper": PAPER_INTERACTION_ERROR,
        "axes": ("x", "y", "z"),
    }
    if analysis is not None:
        ie = analysis.interaction
        counts = analysis.manifest.counts() if analysis.manifest is not None else {}
        ctx.update(
            findings=_findings(analysis),
            design_counts=counts,
            design_conditions=list(analysis.manifest.conditions)
            if analysis.manifest
            else list(ie.conditions),
            per_subject=ie.per_subject_summary(),
            trial_counts=analysis.trial_counts(),
            tests=[t for t in analysis.tests],
            id_rows=[
                (r, r.identification) for r in analysis.results if r.identification is not None
            ],
        )
    html = _env().get_template("report.html").render(**ctx)
    return Report(html=html, metrics=metrics, figures=tuple(figs + id_figs))


def write_report_files(folder: str | os.PathLike[str], report: Report) -> Path:
    """Write ``index.html``, ``metrics.json`` and ``figures/`` into an existing folder.

    Meant for a folder that is itself being written atomically
    (:func:`phri_analysis.fsutil.atomic_dir`); :func:`write_report` does both.
    """
    tmp = Path(folder)
    (tmp / "index.html").write_text(report.html, encoding="utf-8")
    (tmp / "metrics.json").write_text(
        json.dumps(report.metrics, indent=2, default=json_default, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    fig_dir = tmp / "figures"
    fig_dir.mkdir(exist_ok=True)
    for f in report.figures:
        (fig_dir / f"{f.name}.png").write_bytes(f.png)
        (fig_dir / f"{f.name}.svg").write_text(f.svg, encoding="utf-8")
    return tmp / "index.html"


def write_report(out_dir: str | os.PathLike[str], report: Report, *, force: bool = False) -> Path:
    """Write ``index.html``, ``metrics.json`` and ``figures/`` atomically; return index.html."""
    out = Path(out_dir)
    with atomic_dir(out, force=force) as tmp:
        write_report_files(tmp, report)
    return out / "index.html"
