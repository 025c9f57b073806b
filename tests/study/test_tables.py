"""Tidy exports: trials.csv read back with pandas reproduces metrics.json; sorted rows."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from phri_analysis.report.html import build_report, write_report
from phri_analysis.report.provenance import collect_provenance
from phri_analysis.study.tables import csv_tables, natural_key
from tests.study.synthetic import synthetic_analysis


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    subjects = ("S10", "S2", "S1", "S3")  # natural order S1, S2, S3, S10
    a = synthetic_analysis(np.random.default_rng(12), subjects=subjects, trials=3)
    prov = collect_provenance(inputs=[], command=["phri"], seed=1)
    out = tmp_path_factory.mktemp("tables") / "rep"
    write_report(out, build_report(analysis=a, provenance=prov, with_figures=False))
    return out


def test_trials_csv_reproduces_the_metrics(written: Path) -> None:
    metrics = json.loads((written / "metrics.json").read_text())
    trials = pd.read_csv(written / "trials.csv", dtype={"trial": str, "subject": str})
    assert set(trials["axis"]) == {"x", "y", "z"}
    counts = trials[trials["axis"] == "x"].groupby("condition").size().to_dict()
    assert counts == metrics["trials"]
    per = (
        trials.dropna(subset=["e_mean"]).groupby(["subject", "condition", "axis"])["e_mean"].mean()
    )
    for s, conds in metrics["per_subject"].items():
        for c, v in conds.items():
            np.testing.assert_allclose([per[(s, c, a)] for a in "xyz"], v["mean"], rtol=1e-9)
    across = per.groupby(["condition", "axis"]).mean()
    for c, v in metrics["interaction_error"].items():
        np.testing.assert_allclose([across[(c, a)] for a in "xyz"], v["mean"], rtol=1e-9)
    # the statistics' scores are the same numbers the tests used: paired t of naive − reference
    means = trials.groupby(["subject", "condition", "axis"])["score"].mean().unstack("condition")
    d = (means["naive"] - means["reference"]).xs("y", level="axis")
    t = next(
        t
        for t in metrics["tests"]
        if t["method"] == "paired_t" and t["contrast"] == "naive vs reference" and t["axis"] == "y"
    )
    assert t["estimate"] == pytest.approx(d.mean())
    assert t["effect_size"] == pytest.approx(d.mean() / d.std(ddof=1))


def test_tables_are_sorted_and_complete(written: Path) -> None:
    metrics = json.loads((written / "metrics.json").read_text())
    trials = pd.read_csv(written / "trials.csv", dtype=str)
    subj = list(dict.fromkeys(trials["subject"]))
    assert subj == ["S1", "S2", "S3", "S10"]
    first = trials[trials["subject"] == "S1"]
    assert list(dict.fromkeys(first["condition"])) == ["reference", "proposed", "naive"]
    assert list(first["axis"][:3]) == ["x", "y", "z"]
    stats = pd.read_csv(written / "stats.csv")
    assert len(stats) == len(metrics["tests"])
    np.testing.assert_allclose(stats["p"], [t["p"] for t in metrics["tests"]], rtol=1e-12)
    assert list(stats["method"][:3]) == ["paired_t", "wilcoxon", "mixedlm"]
    per = pd.read_csv(written / "per_subject.csv", dtype={"subject": str})
    assert list(dict.fromkeys(per["subject"])) == ["S1", "S2", "S3", "S10"]
    for r in per.itertuples():
        assert metrics["per_subject"][r.subject][r.condition]["max"]["xyz".index(r.axis)] == (
            pytest.approx(r.e_max)
        )
    sens = pd.read_csv(written / "sensitivity.csv")
    assert len(sens) == len(metrics["sensitivity"])


def test_natural_key() -> None:
    assert sorted(["S10", "S2", "S1", "a"], key=natural_key) == ["S1", "S2", "S10", "a"]


def test_csv_tables_are_plain_csv() -> None:
    a = synthetic_analysis(np.random.default_rng(1), subjects=("A", "B"), trials=3)
    text = csv_tables(a)
    assert set(text) == {"trials.csv", "stats.csv", "per_subject.csv", "sensitivity.csv"}
    df = pd.read_csv(io.StringIO(text["trials.csv"]))
    assert list(df.columns[:6]) == ["subject", "condition", "trial", "axis", "score", "e_mean"]
