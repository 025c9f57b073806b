"""CLI: ``phri split SESSION OUT_DIR`` — a long recording cut into trials."""

from __future__ import annotations

from pathlib import Path

import typer

from cli._common import fail, handle_errors


def register(app: typer.Typer) -> None:
    """Add ``split`` to ``app``."""

    @app.command("split")
    @handle_errors
    def split_cmd(
        session: Path = typer.Argument(..., help="Session recording (file or folder)."),
        out_dir: Path = typer.Argument(..., help="Folder to create: trial_NN.parquet, study.csv."),
        at: str | None = typer.Option(
            None,
            "--at",
            help="rest | markers | times (default: markers with --markers, times with --times, "
            "else rest).",
        ),
        markers: str | None = typer.Option(
            None,
            "--markers",
            help=(
                "Marker stream or topic (with --at markers), e.g. events/trial: "
                "std_msgs Int*/UInt*/Bool (>0 start, <=0 stop), String (start/stop), "
                "Empty or Header (alternating)."
            ),
        ),
        times: Path | None = typer.Option(
            None, "--times", help="CSV of start_s,stop_s (with --at times)."
        ),
        min_rest: float = typer.Option(1.0, "--min-rest", help="Shortest rest (s), --at rest."),
        pad: float = typer.Option(0.5, "--pad", help="Rest kept either side of a trial (s)."),
        subject: str = typer.Option("S1", "--subject", help="Subject in study.csv."),
        condition: str = typer.Option(
            "reference", "--condition", help="Condition in study.csv (edit it per trial)."
        ),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        force: bool = typer.Option(False, "--force", help="Replace an existing folder."),
    ) -> None:
        """Cut a session into one recording per trial and a study.csv skeleton."""
        from phri_analysis.config import load_config
        from phri_analysis.fsutil import check_output
        from phri_analysis.study.split import split_recording_file

        method = _method(at, markers, times)
        check_output(out_dir, force=force)
        result = split_recording_file(
            session,
            out_dir,
            config=load_config(config),
            method=method,
            markers=markers,
            times=times,
            min_rest_s=min_rest,
            pad_s=pad,
            subject=subject,
            condition=condition,
            force=force,
        )
        for sp, path in zip(result.spans, result.paths, strict=True):
            typer.echo(
                f"{path.name}: {sp.start_s:9.3f} - {sp.stop_s:9.3f} s ({sp.duration_s:.2f} s)"
            )
        typer.echo(f"wrote {len(result.paths)} trials and {result.manifest}")


def _method(at: str | None, markers: str | None, times: Path | None) -> str:
    """``--at``, or what ``--markers`` / ``--times`` imply; a contradiction is an error."""
    implied = [m for m, given in (("markers", markers), ("times", times)) if given is not None]
    if len(implied) > 1:
        raise fail("give either --markers or --times, not both")
    if at is None:
        return implied[0] if implied else "rest"
    if implied and implied[0] != at:
        raise fail(f"--{implied[0]} goes with --at {implied[0]}, not --at {at}")
    return at
