"""CLI: ``phri estimate RECORDING`` and ``phri excitation RECORDING``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import typer

from cli._common import emit_json, handle_errors

_METHODS = ("rls", "ols", "wls", "tls", "consistent")
_AX = ("x", "y", "z")


def _num(v: float, std: float | None = None, *, fmt: str = "{:+.5f}") -> str:
    s = fmt.format(v)
    if std is None:
        return s
    if not math.isfinite(std):
        return f"{s} ± (not identifiable)"
    return f"{s} ± {std:.2g}"


def _print_estimate(est: Any, source: str) -> None:
    from phri_analysis.dynamics import PARAMETER_NAMES

    typer.echo(
        f"{source}: {est.method}, {est.samples} samples over {est.duration_s:.2f} s"
        + (
            f", clock offset {1000 * est.clock_offset_s:.2f} ms"
            if est.clock_offset_s is not None
            else ""
        )
    )
    typer.echo(f"  mass        {_num(est.mass_kg, est.mass_std_kg, fmt='{:.4f}')} kg")
    c, cs = est.com_m, est.com_std_m
    for k in range(3):
        typer.echo(f"  c_{_AX[k]}         {_num(1000 * c[k], 1000 * cs[k], fmt='{:+.2f}')} mm")
    J, Js = est.inertia_kg_m2, est.inertia_std_kg_m2
    Jc, Jcs = est.inertia_com_kg_m2, est.inertia_com_std_kg_m2
    typer.echo("  inertia about r (kg m²)             inertia about the CoM (kg m²)")
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        name = f"J_{_AX[i]}{_AX[j]}"
        left = _num(J[i, j], Js[i, j])
        right = _num(Jc[i, j], Jcs[i, j])
        typer.echo(f"  {name}  {left:34s} {right}")
    if est.offsets is not None:
        names = ("f_x", "f_y", "f_z", "t_x", "t_y", "t_z")
        parts = [
            f"{n} {_num(v, s, fmt='{:+.3f}')}"
            for n, v, s in zip(names, est.offsets, est.offsets_std, strict=True)
        ]
        typer.echo("  offsets in r (N, N m): " + ", ".join(parts))
    rms = ", ".join(f"{v:.3g}" for v in est.residual_rms)
    typer.echo(f"  residual RMS (N, N m): {rms}")
    verdict = "physically consistent" if est.physically_consistent else "NOT physically consistent"
    typer.echo(
        f"  {verdict}"
        + (f": {'; '.join(est.consistency.failures)}" if not est.physically_consistent else "")
    )
    exc = est.excitation
    typer.echo(
        f"  excitation: {exc.verdict} (λ_min {exc.min_eigenvalue:.3g}, "
        f"condition number {exc.condition_number:.3g})"
    )
    if exc.unidentifiable:
        ok = [n for n in PARAMETER_NAMES if n not in exc.unidentifiable]
        typer.echo(f"  identifiable from this recording: {', '.join(ok)}")
    for w in est.warnings:
        typer.echo(f"warning: {w}", err=True)


def _write_plot(path: Path, est: Any, signals: Any, *, force: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from phri_analysis.errors import EstimationError
    from phri_analysis.estimation import estimate
    from phri_analysis.fsutil import write_bytes_atomic, write_text_atomic
    from phri_analysis.report.figures import fig_estimates, render

    traj = (
        est.trajectory
        if est.trajectory is not None
        else estimate(signals, method="rls").trajectory
    )
    if traj is None:  # estimate(method="rls") always returns its trajectory
        raise EstimationError(f"{path}: the RLS run returned no trajectory to plot")
    step = max(1, len(traj.t_s) // 3000)
    fig = fig_estimates(
        traj.t_s[::step],
        traj.theta[::step],
        title=f"RLS estimates over time (21): {path.stem}",
    )
    rendered = render(fig, name=path.stem)
    if path.suffix.lower() == ".svg":
        write_text_atomic(path, rendered.svg, force=force)
    else:
        write_bytes_atomic(path, rendered.png, force=force)


def register(app: typer.Typer) -> None:
    """Add ``estimate`` and ``excitation`` to ``app``."""

    @app.command("estimate")
    @handle_errors
    def estimate_cmd(
        recording: Path = typer.Argument(..., help="Recording file or folder."),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        method: str | None = typer.Option(
            None,
            "--method",
            help="rls | ols | wls | tls | consistent (default: wls, or the config's).",
        ),
        offsets: bool = typer.Option(False, "--offsets", help="Also estimate sensor offsets."),
        causal: bool = typer.Option(
            False, "--causal", help="Forward filter only (as online), not the zero-phase smoother."
        ),
        require: str | None = typer.Option(
            None,
            "--require",
            help="Fail unless these are identifiable: mass, com, inertia, all or names (c_z,...).",
        ),
        json_out: str | None = typer.Option(
            None, "--json", help="Write the estimate as JSON to FILE, or '-' for stdout."
        ),
        plot: Path | None = typer.Option(
            None, "--plot", help="Write the RLS trajectory figure (.png or .svg)."
        ),
        force: bool = typer.Option(False, "--force", help="Replace existing outputs."),
    ) -> None:
        """Mass, centre of mass and inertia of the carried object, with standard errors."""
        from phri_analysis.config import load_config
        from phri_analysis.errors import EstimationError
        from phri_analysis.estimation import estimate
        from phri_analysis.fsutil import check_output
        from phri_analysis.preprocess import preprocess
        from phri_analysis.sources import read_trial

        if method is not None and method not in _METHODS:
            msg = f"--method: expected one of {', '.join(_METHODS)}, got {method!r}"
            raise EstimationError(msg)
        for out in (json_out, plot):  # fail before the work, not after
            if out is not None and str(out) != "-":
                check_output(out, force=force)
        cfg = load_config(config)
        rec = read_trial(recording, cfg, method=method)
        signals = preprocess(rec, cfg, mode="causal" if causal else "smoothed")
        est = estimate(signals, method=method, offsets=offsets, config=cfg, require=require)
        if json_out != "-":
            _print_estimate(est, str(recording))
        emit_json(
            {"recording": str(recording), "mode": signals.log.mode, **est.to_dict()},
            json_out,
            force=force,
        )
        if plot is not None:
            _write_plot(plot, est, signals, force=force)
            if json_out != "-":
                typer.echo(f"wrote {plot}")

    @app.command("excitation")
    @handle_errors
    def excitation_cmd(
        recording: Path = typer.Argument(..., help="Recording file or folder."),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        window: float = typer.Option(2.0, "--window", help="Window T of the PE integral (s)."),
        json_out: str | None = typer.Option(
            None, "--json", help="Write the analysis as JSON to FILE, or '-' for stdout."
        ),
        force: bool = typer.Option(False, "--force", help="Replace an existing output."),
    ) -> None:
        """Persistence of excitation (22): what this recording can identify, and when."""
        from phri_analysis.config import load_config
        from phri_analysis.estimation import excitation_analysis
        from phri_analysis.fsutil import check_output
        from phri_analysis.preprocess import preprocess
        from phri_analysis.sources import read_trial

        if json_out is not None and json_out != "-":
            check_output(json_out, force=force)
        cfg = load_config(config)
        signals = preprocess(read_trial(recording, cfg, command="excitation", method=""), cfg)
        rep = excitation_analysis(signals, window_s=window)
        if json_out != "-":
            s = rep.summary
            typer.echo(f"{recording}: {len(signals)} samples over {signals.duration_s:.2f} s")
            typer.echo(
                f"  whole recording: {s.verdict} (λ_min {s.min_eigenvalue:.3g}, "
                f"condition number {s.condition_number:.3g})"
            )
            lam = rep.min_eigenvalue
            typer.echo(
                f"  {rep.window_s:g} s windows: λ_min from {lam.min():.3g} to {lam.max():.3g}; "
                + (
                    f"all ten identifiable from t = {rep.time_to_full_s:.2f} s"
                    if rep.time_to_full_s is not None
                    else "no window identifies all ten parameters"
                )
            )
            if s.unidentifiable:
                typer.echo(
                    "  to identify c_z and the inertia the object must rotate about "
                    "non-collinear axes (docs/MATH.md, persistence of excitation)"
                )
        emit_json({"recording": str(recording), **rep.to_dict()}, json_out, force=force)
