"""Study manifests: CSV and TOML, structural errors, design problems."""

from __future__ import annotations

from pathlib import Path

import pytest

from phri_analysis.errors import StudyError
from phri_analysis.study.manifest import check_design, find_manifest, read_manifest

HEADER = "subject,condition,trial,path\n"


def _study(tmp_path: Path, body: str, *, header: str = HEADER, touch: bool = True) -> Path:
    (tmp_path / "study.csv").write_text(header + body)
    if touch:
        for line in body.splitlines():
            parts = line.split(",")
            if len(parts) >= 4 and parts[3]:
                f = tmp_path / parts[3]
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_bytes(b"x")
    return tmp_path


def test_csv_rows_resolve_relative_to_the_manifest(tmp_path: Path) -> None:
    _study(tmp_path, "S1,reference,1,S1/r1.mcap\nS1,naive,1,S1/n1.mcap\nS1,reference,2,r2.mcap\n")
    m = read_manifest(tmp_path)
    assert m.path == tmp_path / "study.csv"
    assert [r.path for r in m.rows] == [
        (tmp_path / "S1/r1.mcap").resolve(),
        (tmp_path / "S1/n1.mcap").resolve(),
        (tmp_path / "r2.mcap").resolve(),
    ]
    assert [r.line for r in m.rows] == [2, 3, 4]
    assert m.counts() == {"S1": {"reference": 2, "naive": 1}}
    assert m.conditions == ("reference", "naive")
    # the paper's design has a third condition, which this study lacks: said, not fatal
    assert [
        (p.scope, "'proposed' of the design has no trials" in p.message) for p in check_design(m)
    ] == [("condition", True)]


def test_toml_manifest(tmp_path: Path) -> None:
    (tmp_path / "a.mcap").write_bytes(b"x")
    (tmp_path / "setup.toml").write_text("")
    (tmp_path / "study.toml").write_text(
        '[study]\nname = "pilot"\nconfig = "setup.toml"\n'
        '[[trial]]\nsubject = "S1"\ncondition = "reference"\ntrial = 1\npath = "a.mcap"\n'
        '[[trial]]\nsubject = "S1"\ncondition = "proposed"\ntrial = 2\npath = "a.mcap"\n'
    )
    m = read_manifest(tmp_path / "study.toml")
    assert m.name == "pilot"
    assert m.config == (tmp_path / "setup.toml").resolve()
    assert [r.trial for r in m.rows] == ["1", "2"]
    (tmp_path / "bad.toml").write_text("[trials]\n")
    with pytest.raises(StudyError, match="unknown table"):
        read_manifest(tmp_path / "bad.toml")


@pytest.mark.parametrize(
    ("header", "body", "match"),
    [
        (
            "subject,condition,trial,path,colour\n",
            "S1,reference,1,a,red\n",
            r"line 1: unknown column\(s\) colour; known: subject",
        ),
        ("subject,condition,path\n", "S1,reference,a\n", r"line 1: missing column\(s\) trial"),
        (
            HEADER,
            "S1,reference,1,a\nS1,naive,1,b\nS1,reference,1,c\n",
            r"line 4: duplicate trial subject='S1' condition='reference' trial='1' "
            r"\(first at line 2\)",
        ),
        (HEADER, "S1,,1,a\n", r"study.csv line 2: empty 'condition'"),
        (HEADER, "", "lists no trials"),
        (HEADER, "S1,reference,1,a,extra\n", "line 2: more cells than the header"),
    ],
)
def test_structural_errors_name_file_and_line(tmp_path: Path, header, body, match) -> None:
    _study(tmp_path, body, header=header, touch=False)
    with pytest.raises(StudyError, match=match):
        read_manifest(tmp_path)


def test_design_problems(tmp_path: Path) -> None:
    _study(
        tmp_path,
        "S1,reference,1,a.mcap\nS1,reference,2,b.mcap\nS1,naive,1,c.mcap\n"
        "S2,naive,1,d.mcap\nS2,proposed,1,e.mcap\n"
        "S3,reference,1,f.mcap\nS3,reference,2,g.mcap\n"
        "S4,reference,1,h.mcap\nS4,naive,1,i.mcap\n",
    )
    (tmp_path / "c.mcap").unlink()
    problems = check_design(read_manifest(tmp_path))
    text = [p.message for p in problems]
    assert any("line 4: recording" in t and "c.mcap" in t and "S1/naive/1" in t for t in text)
    assert any("subject 'S2' has no reference trials (lines 5, 6)" in t for t in text)
    assert any(
        "subject 'S3' appears in one condition only (reference, lines 7, 8)" in t for t in text
    )
    assert any("subject 'S4' has 1 reference trial" in t for t in text)
    scopes = {p.message.split(":")[1].strip()[:12]: p.scope for p in problems}
    assert "trial" in scopes.values()
    assert "subject" in scopes.values()


def test_find_manifest_errors(tmp_path: Path) -> None:
    with pytest.raises(StudyError, match="no study manifest found"):
        find_manifest(tmp_path)
    with pytest.raises(StudyError, match="not found"):
        find_manifest(tmp_path / "nope.csv")
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(StudyError, match=r"must be a \.csv or \.toml"):
        find_manifest(tmp_path / "x.txt")
