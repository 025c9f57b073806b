"""Mutation testing of the physics and statistics core (``make mutation``), with mutmut.

Each target is one module with the tests that cover it (the test map below): mutmut
is run in a staging directory ``build/mutation/<target>/`` whose own pyproject.toml
names that module as the only one to mutate and those test files as the only tests,
so a module's mutants never run the rest of the suite.  Within that selection mutmut
runs, for each mutant, only the tests that call the mutated function, fastest first,
stopping at the first failure.  Everything runs under ``nice -n 19`` (the machine is
shared); results are cached in the staging directory, so a rerun only runs mutants
whose code changed.

    python tools/mutation.py                 # every target, one after the other
    python tools/mutation.py dynamics frames # some of them
    python tools/mutation.py --list          # the test map

Prints, per target, killed / total, the score, the run time and every survivor
(``mutmut show <name>`` in the staging directory prints a survivor's diff).  Exit
status 1 if a target scores below ``--min-score`` (default 90 %).
"""

from __future__ import annotations

import argparse
import ast
import difflib
import os
import random
import re
import shutil
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAGE = ROOT / "build" / "mutation"


@dataclass(frozen=True)
class Target:
    """A module to mutate, the tests that cover it, and optionally which functions."""

    module: str  # path under the repository root
    tests: tuple[str, ...]
    #: only the mutants that change a line containing one of these (empty: all mutants)
    tokens: tuple[str, ...] = ()


_ONLINE_TESTS = (
    "tests/estimation/online/test_settings.py",
    "tests/estimation/online/test_replay.py",
    "tests/estimation/online/test_compare.py",
    "tests/estimation/online/test_online_mutants.py",
)

#: The test map: each module with the test files that check it.
TARGETS: dict[str, Target] = {
    "dynamics": Target("phri_analysis/dynamics.py", ("tests/test_dynamics.py",)),
    "frames": Target("phri_analysis/frames.py", ("tests/test_frames.py",)),
    "kalman": Target(
        "phri_analysis/preprocess/kalman.py",
        (
            "tests/preprocess/test_kalman.py",
            "tests/preprocess/test_kalman_model.py",
            "tests/preprocess/test_kalman_outer.py",
            "tests/preprocess/test_kalman_mutants.py",
        ),
    ),
    "preprocess-blocked": Target(
        "phri_analysis/preprocess/blocked.py",
        (
            "tests/preprocess/test_blocked.py",
            "tests/preprocess/test_blocked_edges.py",
            "tests/preprocess/test_blocked_mutants.py",
        ),
    ),
    "estimation-common": Target(
        "phri_analysis/estimation/_common.py",
        (
            "tests/estimation/test_common.py",
            "tests/estimation/test_excitation.py",
            "tests/estimation/test_batch.py",
        ),
    ),
    "estimation-rls": Target(
        "phri_analysis/estimation/rls.py",
        ("tests/estimation/test_rls.py", "tests/estimation/test_rls_edges.py"),
    ),
    "estimation-streaming": Target(
        "phri_analysis/estimation/streaming.py",
        (
            "tests/estimation/test_streaming.py",
            "tests/estimation/test_streaming_edges.py",
            "tests/estimation/test_streaming_mutants.py",
        ),
    ),
    "estimation-excitation": Target(
        "phri_analysis/estimation/excitation.py",
        (
            "tests/estimation/test_excitation.py",
            "tests/estimation/test_estimate.py",
            "tests/estimation/test_excitation_mutants.py",
        ),
    ),
    "estimation-batch": Target(
        "phri_analysis/estimation/batch.py", ("tests/estimation/test_batch.py",)
    ),
    "estimation-estimators": Target(
        "phri_analysis/estimation/estimators.py",
        ("tests/estimation/test_batch.py", "tests/estimation/test_rls.py"),
    ),
    "estimation-estimate": Target(
        "phri_analysis/estimation/estimate.py", ("tests/estimation/test_estimate.py",)
    ),
    "estimation-static": Target(
        "phri_analysis/estimation/static.py",
        (
            "tests/estimation/test_static.py",
            "tests/estimation/test_static_calibration.py",
            "tests/estimation/test_static_mutants.py",
        ),
    ),
    "estimation-diagnosis": Target(
        "phri_analysis/estimation/diagnosis.py",
        ("tests/estimation/test_diagnosis.py", "tests/estimation/test_diagnosis_mutants.py"),
    ),
    "online-common": Target("phri_analysis/estimation/online/_common.py", _ONLINE_TESTS),
    "online-consistent": Target("phri_analysis/estimation/online/consistent.py", _ONLINE_TESTS),
    "online-forgetting": Target("phri_analysis/estimation/online/forgetting.py", _ONLINE_TESTS),
    "online-kalman": Target("phri_analysis/estimation/online/kalman.py", _ONLINE_TESTS),
    "online-rtls": Target("phri_analysis/estimation/online/rtls.py", _ONLINE_TESTS),
    "online-replay": Target("phri_analysis/estimation/online/replay.py", _ONLINE_TESTS),
    "study-stats": Target(
        "phri_analysis/study/stats.py",
        (
            "tests/study/test_stats.py",
            "tests/study/test_small_samples.py",
            "tests/study/test_stats_mutants.py",
        ),
    ),
    "study-power": Target(
        "phri_analysis/study/power.py",
        ("tests/study/test_small_samples.py", "tests/study/test_power_mutants.py"),
    ),
    "study-interaction": Target(
        "phri_analysis/study/interaction.py",
        ("tests/study/test_interaction.py", "tests/study/test_interaction_edges.py"),
    ),
    # the reader's unit handling only: mm -> m, the metres-looking warning, m -> mm
    "qualisys-units": Target(
        "phri_analysis/io/qualisys.py",
        ("tests/io/test_qualisys.py",),
        tokens=("1e-3", "1e3", "_METRES_BALL_MM"),
    ),
}

#: Upper/lower-casing a string literal: in this code base that changes an error message's
#: case, an einsum subscript ("ij" -> "IJ", the same contraction) or float("nan") ->
#: float("NAN") (the same value): equivalent or cosmetic, so not generated.  Wrapping a
#: string in "XX" (which breaks a method name, a unit or a key) stays.
DISABLED = ("string.lower", "string.upper")

_STATUS = re.compile(r"^\s+(\S+__mutmut_\d+): (.+)$")


def _stage(name: str, target: Target) -> Path:
    """The staging directory: links to the sources and tests, its own pyproject.toml."""
    d = STAGE / name
    d.mkdir(parents=True, exist_ok=True)
    for sub in ("phri_analysis", "tests"):
        link = d / sub
        if not link.exists():
            link.symlink_to(ROOT / sub, target_is_directory=True)
    base = (ROOT / "pyproject.toml").read_text()
    tests = ", ".join(f'"{t}"' for t in target.tests)
    cfg = (
        f"{base}\n\n[tool.mutmut]\n"
        'source_paths = ["phri_analysis"]\n'
        f'only_mutate = ["{target.module}"]\n'
        f"pytest_add_cli_args_test_selection = [{tests}]\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider"]\n'
        f"disable_mutation_types = {list(DISABLED)!r}\n".replace("'", '"')
    )
    tomllib.loads(cfg)  # fail here, not inside mutmut, if the config is malformed
    cfg_path = d / "pyproject.toml"
    if not cfg_path.exists() or cfg_path.read_text() != cfg:
        cfg_path.write_text(cfg)
        shutil.rmtree(d / "mutants", ignore_errors=True)  # another test map: start afresh
    # mutmut copies the sources once; keep the copies of the modules it does not mutate
    # up to date with the tree (it re-derives the mutated module itself)
    copies = d / "mutants" / "phri_analysis"
    if copies.is_dir():
        for src in (ROOT / "phri_analysis").rglob("*.py"):
            rel = src.relative_to(ROOT)
            dst = d / "mutants" / rel
            if str(rel) != target.module and (
                not dst.exists() or dst.read_bytes() != src.read_bytes()
            ):
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)
    return d


def _mutmut(d: Path, *args: str) -> subprocess.CompletedProcess[str]:
    exe = str(Path(sys.executable).parent / "mutmut")
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "OMP_NUM_THREADS": "1"}
    env["OPENBLAS_NUM_THREADS"] = env["MKL_NUM_THREADS"] = "1"
    return subprocess.run(
        ["nice", "-n", "19", exe, *args], cwd=d, env=env, capture_output=True, text=True
    )


def _by_tokens(mutated: Path, prefix: str, tokens: tuple[str, ...]) -> list[str]:
    """Mutants in mutmut's generated module whose changed lines contain a token."""
    src = mutated.read_text()
    all_lines = src.splitlines()
    funcs = {
        n.name: all_lines[n.lineno - 1 : n.end_lineno]
        for n in ast.walk(ast.parse(src))
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and "__mutmut_" in n.name
    }
    out = []
    for fname, lines in funcs.items():
        base, _, num = fname.rpartition("__mutmut_")
        if not num.isdigit() or f"{base}__mutmut_orig" not in funcs:
            continue
        orig = funcs[f"{base}__mutmut_orig"]
        orig = [ln.replace(f"{base}__mutmut_orig", fname) for ln in orig]
        changed = [
            ln[1:]
            for ln in difflib.unified_diff(orig, lines, lineterm="", n=0)
            if ln[:1] in "+-" and not ln.startswith(("+++", "---"))
        ]
        if any(t in ln for ln in changed for t in tokens):
            out.append(f"{prefix}.{fname}")
    return sorted(out)


def _statuses(d: Path) -> dict[str, str]:
    """Every mutant's verdict as mutmut reports it ("killed", "survived", "not checked", ...)."""
    res = _mutmut(d, "results", "--all", "true")
    return {m.group(1): m.group(2) for m in map(_STATUS.match, res.stdout.splitlines()) if m}


def _run(
    name: str, target: Target, children: int, diffs: bool, sample: int, retest: bool
) -> tuple[int, int, list[str], float]:
    d = _stage(name, target)
    prefix = target.module.removesuffix(".py").replace("/", ".")
    t0 = time.monotonic()
    # no names: mutmut then keeps the cached verdicts and re-tests only the mutants whose
    # code or covering tests changed (given names, it re-runs every matching mutant);
    # only_mutate already restricts the mutants to this module
    names: list[str] = []
    if target.tokens or sample:
        # generate the mutants and collect the test map (no name matches); also when the
        # staging directory exists: mutmut regenerates (and renumbers) the mutants of a
        # changed source at the start of a run, so a sample drawn from the old list would
        # name other mutants than the ones it reports
        _mutmut(d, "run", "--max-children", str(children), f"{prefix}.x__none__")
        if target.tokens:
            names = _by_tokens(d / "mutants" / target.module, prefix, target.tokens)
        else:
            names = sorted(k for k in _statuses(d) if k.startswith(f"{prefix}."))
        if sample and sample < len(names):
            # a seeded simple random sample: its score estimates the module's
            names = sorted(random.Random(f"{name}/{sample}").sample(names, sample))
        before = _statuses(d)
        redo = ("not checked", "survived", "no tests") if retest else ("not checked",)
        todo = [k for k in names if before.get(k, "not checked") in redo]
        run = _mutmut(d, "run", "--max-children", str(children), *todo) if todo else None
        # new or changed tests make mutmut drop the verdicts of the mutants they cover
        # (they are "not checked" again after the run above): test those too
        now = _statuses(d)
        again = [k for k in names if now.get(k, "not checked") == "not checked"]
        if again and (run is None or run.returncode == 0):
            run = _mutmut(d, "run", "--max-children", str(children), *again)
    else:
        run = _mutmut(d, "run", "--max-children", str(children))
    elapsed = time.monotonic() - t0
    if run is not None and run.returncode != 0:
        sys.stdout.write(run.stdout[-3000:] + run.stderr[-3000:])
        msg = f"mutmut run failed for {name} (exit {run.returncode})"
        raise SystemExit(msg)
    status = _statuses(d)
    wanted = [k for k in status if k.startswith(f"{prefix}.") and (not names or k in set(names))]
    # a timeout (15x the clean run) is detected: the tests did not pass
    killed = [k for k in wanted if status[k] in ("killed", "timeout")]
    survivors = sorted(f"{k}: {status[k]}" for k in wanted if k not in set(killed))
    n_timeout = sum(status[k] == "timeout" for k in wanted)
    if n_timeout:
        survivors.insert(0, f"({n_timeout} of the killed are timeouts)")
    if diffs:
        survivors = [s + _diff(d, s.split(":")[0]) for s in survivors]
    return len(killed), len(wanted), survivors, elapsed


def _diff(d: Path, name: str) -> str:
    out = _mutmut(d, "show", name).stdout.splitlines()
    body = [ln for ln in out if ln[:1] in "+-" and not ln.startswith(("+++", "---"))]
    return "".join(f"\n        {ln}" for ln in body)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="*", help=f"some of: {', '.join(TARGETS)}")
    ap.add_argument("--list", action="store_true", help="print the test map and stop")
    ap.add_argument("--children", type=int, default=2, help="parallel mutants (default 2)")
    ap.add_argument("--min-score", type=float, default=90.0)
    ap.add_argument("--diffs", action="store_true", help="print each survivor's diff")
    ap.add_argument(
        "--sample",
        type=int,
        default=0,
        help="test a seeded random sample of this many mutants per target (0: all)",
    )
    ap.add_argument(
        "--retest",
        action="store_true",
        help="with --sample or tokens: re-test the sample's survivors (after new tests)",
    )
    args = ap.parse_args(argv)
    names = args.targets or list(TARGETS)
    unknown = [n for n in names if n not in TARGETS]
    if unknown:
        ap.error(f"unknown target(s) {', '.join(unknown)}; known: {', '.join(TARGETS)}")
    if args.list:
        for n in names:
            t = TARGETS[n]
            only = f" [lines with {', '.join(t.tokens)}]" if t.tokens else ""
            print(f"{n}: {t.module}{only} <- {' '.join(t.tests)}")
        return 0
    total_k = total_n = 0
    low: list[str] = []
    for n in names:
        k, total, survivors, secs = _run(
            n, TARGETS[n], args.children, args.diffs, args.sample, args.retest
        )
        score = 100.0 * k / total if total else 100.0
        total_k, total_n = total_k + k, total_n + total
        ci = ""
        if args.sample and total:  # Wilson's 95 % interval of a binomial proportion
            z, ph = 1.96, k / total
            mid = (ph + z * z / (2 * total)) / (1 + z * z / total)
            half = z * ((ph * (1 - ph) + z * z / (4 * total)) / total) ** 0.5 / (1 + z * z / total)
            ci = f", a random sample: 95 % CI {100 * (mid - half):.1f}-{100 * (mid + half):.1f} %"
        print(f"{n}: {k}/{total} killed ({score:.1f} %{ci}), mutmut run {secs:.0f} s")
        for s in survivors:
            print(f"    survived  {s}")
        if score < args.min_score:
            low.append(n)
        sys.stdout.flush()
    if len(names) > 1 and total_n:
        print(f"all: {total_k}/{total_n} killed ({100.0 * total_k / total_n:.1f} %)")
    if low:
        print(f"below {args.min_score:g} %: {', '.join(low)}")
    return 1 if low else 0


if __name__ == "__main__":
    raise SystemExit(main())
