"""One demo-like report (synthetic study + identification run), built once for tests/report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from phri_analysis.report.html import IdentificationRun, Report, build_report, write_report
from phri_analysis.report.provenance import collect_provenance
from phri_analysis.study.pipeline import StudyAnalysis, StudyOptions, summarise
from tests.study.synthetic import L, synthetic_results

#: The figures a study report with an identification run must carry.
REPORT_FIGURES = frozenset(
    {
        "fig3_estimates",
        "fig4_mean_force",
        "fig5_interaction_error",
        "excitation",
        "subjects",
        "tradeoff",
    }
)


def _with_traces(results: list, rng: np.random.Generator) -> list:
    """Each trial gets page data shaped like study/traces.py's (no recordings needed)."""
    from dataclasses import replace

    t = np.linspace(0, 10, 200)
    t_est = np.linspace(0, 10, 60)
    out = []
    for r in results:
        f = np.stack([np.sin(t + k) for k in range(3)], axis=1) * 5
        traces = {
            "t_s": t,
            "f_raw_s": f + rng.normal(0, 0.3, f.shape),
            "f_filt_s": f,
            "f_world": f[:, ::-1],
            "p_w_r": np.stack([0.1 * t, 0 * t, 1 + 0 * t], axis=1),
            "t_est_s": t_est,
            "mass_kg": 3 + np.exp(-t_est),
            "com_m": np.tile([0.3, 0.0, 0.0], (60, 1)),
        }
        out.append(replace(r, traces={k: np.asarray(v, np.float32) for k, v in traces.items()}))
    return out


@pytest.fixture(scope="session")
def analysis() -> StudyAnalysis:
    results = _with_traces(synthetic_results(np.random.default_rng(5)), np.random.default_rng(6))
    return summarise(results, options=StudyOptions(length=L))


@pytest.fixture(scope="session")
def report(analysis: StudyAnalysis, tmp_path_factory: pytest.TempPathFactory) -> Report:
    data = tmp_path_factory.mktemp("in") / "in.bin"
    data.write_bytes(b"abc")
    prov = collect_provenance(inputs=[data], command=["phri", "study", "run", "x"], seed=7)
    rng = np.random.default_rng(9)
    t = np.linspace(0, 30, 600)
    theta = np.ones((600, 10)) + np.exp(-t / 3)[:, None] * rng.normal(size=(1, 10))
    run = IdentificationRun(
        t_s=t,
        theta=theta,
        truth=np.ones(10),
        excitation_t_s=t,
        min_eig=1 + np.sin(t) ** 2,
        condition_number=10 + np.cos(t),
    )
    return build_report(analysis=analysis, provenance=prov, identification=run)


@pytest.fixture(scope="session")
def report_dir(report: Report, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "report"
    write_report(out, report)
    return out
