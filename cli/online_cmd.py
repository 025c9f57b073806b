"""CLI: ``phri online compare RECORDING``: which online estimator to put on the robot."""

from __future__ import annotations

from pathlib import Path

import typer

from cli._common import emit_json, handle_errors

online_app = typer.Typer(
    name="online",
    help="Online (causal) estimators replayed over recordings.",
    no_args_is_help=True,
)


@online_app.command("compare")
@handle_errors
def compare_cmd(
    recording: Path = typer.Argument(..., help="Recording file or folder."),
    config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
    methods: str | None = typer.Option(
        None,
        "--methods",
        help="Comma-separated estimators (default: all): rls_paper, rls_efra, kalman, rtls, "
        "ekf_logchol, consistent, tagk, window.",
    ),
    json_out: str | None = typer.Option(
        None, "--json", help="Write the comparison as JSON to FILE, or '-' for stdout."
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="Write the errors-over-time figure (.png or .svg)."
    ),
    clock_offset: str = typer.Option(
        "whole",
        "--clock-offset",
        help="When [clock] pose_minus_ft_s is not set: 'whole' (default) estimates the "
        "pose-vs-F/T clock offset from the whole record (future samples included), "
        "'causal' from the data up to each time (strictly causal).",
    ),
    force: bool = typer.Option(False, "--force", help="Replace existing outputs."),
) -> None:
    """Time to converge, errors at 1/2/5/10 s, std calibration, realisability and cost."""
    from phri_analysis.config import load_config
    from phri_analysis.estimation.online import ONLINE_METHODS
    from phri_analysis.fsutil import check_output
    from phri_analysis.pipelines import compare_recording

    chosen = (
        tuple(m.strip() for m in methods.split(",") if m.strip())
        if methods is not None
        else ONLINE_METHODS
    )
    for out in (json_out, plot):  # fail before the work, not after
        if out is not None and str(out) != "-":
            check_output(out, force=force)
    cmp = compare_recording(
        recording, config=load_config(config), methods=chosen, clock_offset=clock_offset
    )
    if json_out != "-":
        typer.echo(
            f"{recording}: {cmp.samples} samples over {cmp.duration_s:.2f} s, causal replay "
            f"against the {cmp.reference}"
        )
        for line in cmp.table():
            typer.echo("  " + line)
        for note in cmp.notes:  # how the signals were obtained (the clock offset's source)
            typer.echo(f"  note: {note}")
    emit_json(cmp.to_dict(), json_out, force=force)
    if plot is not None:
        _write_plot(plot, cmp, force=force)
        if json_out != "-":
            typer.echo(f"wrote {plot}")


def _write_plot(path: Path, cmp: object, *, force: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from phri_analysis.fsutil import write_bytes_atomic, write_text_atomic
    from phri_analysis.report.figures import render
    from phri_analysis.report.online import fig_online

    rendered = render(fig_online(cmp), name=path.stem)  # type: ignore[arg-type]
    if path.suffix.lower() == ".svg":
        write_text_atomic(path, rendered.svg, force=force)
    else:
        write_bytes_atomic(path, rendered.png, force=force)


def register(app: typer.Typer) -> None:
    """Add ``online`` to ``app``."""
    app.add_typer(online_app, name="online")
