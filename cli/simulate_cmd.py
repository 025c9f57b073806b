"""CLI: ``phri simulate trial OUT`` and ``phri simulate study OUT_DIR``."""

from __future__ import annotations

from pathlib import Path

import typer

from cli._common import handle_errors, progress_bar

FORMAT_HELP = "Output format: mcap, rosbag2, db3, bag or csv."


def register(app: typer.Typer) -> None:
    """Add the ``simulate`` command group to ``app``."""
    sim = typer.Typer(
        name="simulate",
        help="Simulate the paper's experiment into recording files.",
        no_args_is_help=True,
    )

    @sim.command("trial")
    @handle_errors
    def trial(
        out: Path = typer.Argument(..., help="Recording to write (file or folder by format)."),
        scenario: str = typer.Option(
            "identification", "--scenario", help="identification (V-B) or study (V-C)."
        ),
        condition: str = typer.Option(
            "proposed", "--condition", help="Study condition: reference, proposed or naive."
        ),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        duration: float | None = typer.Option(
            None, "--duration", help="Seconds (default 30 identification, 10 study)."
        ),
        fmt: str = typer.Option("mcap", "--format", help=FORMAT_HELP),
        offsets: bool = typer.Option(False, "--offsets", help="Add random F/T offsets."),
        clock_offset_ms: float = typer.Option(
            0.0, "--clock-offset-ms", help="Pose stamps minus wrench stamps (ms)."
        ),
        motion: str = typer.Option("square", "--motion", help="square or smooth excitation."),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        force: bool = typer.Option(False, "--force", help="Replace existing outputs."),
    ) -> None:
        """Simulate one trial; its truth.json is written beside OUT."""
        import numpy as np

        from phri_analysis.config import load_config
        from phri_analysis.errors import ConfigError
        from phri_analysis.fsutil import check_output
        from phri_analysis.io import write_recording
        from phri_analysis.simulate import (
            SubjectModel,
            simulate_identification,
            simulate_study_trial,
            write_truth,
        )

        truth_path = out.parent / "truth.json"
        check_output(out, force=force)
        check_output(truth_path, force=force)
        cfg = load_config(config)
        rng = np.random.default_rng(seed)
        if scenario == "identification":
            sim_trial = simulate_identification(
                rng=rng,
                duration_s=30.0 if duration is None else duration,
                config=cfg,
                sensor_offsets=offsets,
                clock_offset_s=clock_offset_ms * 1e-3,
                motion=motion,
                seed=seed,
            )
        elif scenario == "study":
            subject = SubjectModel.random(np.random.default_rng(seed), "S1")
            sim_trial = simulate_study_trial(
                rng=rng,
                condition=condition,
                subject=subject,
                duration_s=10.0 if duration is None else duration,
                config=cfg,
                sensor_offsets=offsets,
                clock_offset_s=clock_offset_ms * 1e-3,
                motion=motion,
                seed=seed,
            )
        else:
            msg = f"--scenario: expected identification or study, got {scenario!r}"
            raise ConfigError(msg)
        path = write_recording(sim_trial.recording, out, fmt=fmt, config=cfg, force=force)
        write_truth(truth_path, sim_trial.truth, force=force)
        rec = sim_trial.recording
        span = rec.time_span_ns()
        typer.echo(
            f"wrote {path} ({fmt}, {len(rec.streams)} streams, {(span[1] - span[0]) * 1e-9:.2f} s)"
        )
        typer.echo(f"wrote {truth_path}")

    @sim.command("setup")
    @handle_errors
    def setup(
        name: str = typer.Argument(
            ..., help="paper, wrist, mocap_tsv, mocap_c3d (see docs/YOUR_LAB.md)."
        ),
        out_dir: Path = typer.Argument(..., help="Folder to create: trial, setup.toml, truth."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        duration: float = typer.Option(30.0, "--duration", help="Seconds."),
        fmt: str = typer.Option("mcap", "--format", help="mcap, rosbag2, db3 or bag."),
        force: bool = typer.Option(False, "--force", help="Replace an existing folder."),
    ) -> None:
        """Simulate the identification run on one sensor setup / pose source, with truth."""
        import numpy as np

        from phri_analysis.simulate.setups import simulate_setup

        written = simulate_setup(
            name,
            out_dir,
            rng=np.random.default_rng(seed),
            fmt=fmt,
            duration_s=duration,
            seed=seed,
            force=force,
        )
        files = ", ".join(sorted(p.name for p in written.folder.iterdir()))
        typer.echo(f"wrote {written.folder} ({files})")

    @sim.command("static")
    @handle_errors
    def static(
        out_dir: Path = typer.Argument(..., help="Folder to create: recording, holds.csv, ..."),
        holds: int = typer.Option(7, "--holds", help="Number of orientations held."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        fmt: str = typer.Option("mcap", "--format", help="mcap, rosbag2, db3 or bag."),
        force: bool = typer.Option(False, "--force", help="Replace an existing folder."),
    ) -> None:
        """Simulate a static calibration set on the wrist setup (a ≈1.1 kg payload, ATI noise)."""
        import numpy as np

        from phri_analysis.simulate.static import write_static_set

        path = write_static_set(
            out_dir,
            rng=np.random.default_rng(seed),
            n_holds=holds,
            fmt=fmt,
            seed=seed,
            force=force,
        )
        files = ", ".join(sorted(p.name for p in path.parent.iterdir()))
        typer.echo(f"wrote {path.parent} ({files})")

    @sim.command("study")
    @handle_errors
    def study(
        out_dir: Path = typer.Argument(..., help="Folder to create (study.csv at its root)."),
        subjects: int = typer.Option(5, "--subjects", help="Number of subjects."),
        trials: int = typer.Option(20, "--trials", help="Trials per subject and condition."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        fmt: str = typer.Option("mcap", "--format", help=FORMAT_HELP),
        duration: float = typer.Option(10.0, "--duration", help="Seconds per trial."),
        jobs: int = typer.Option(1, "--jobs", help="Worker processes."),
        truth_kinematics: bool = typer.Option(
            False, "--truth-kinematics", help="Store the truth time series in each truth.json."
        ),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        force: bool = typer.Option(False, "--force", help="Replace an existing folder."),
    ) -> None:
        """Simulate a whole study (subjects x conditions x trials, randomised order)."""
        from phri_analysis.config import load_config
        from phri_analysis.fsutil import check_output
        from phri_analysis.simulate import simulate_study

        check_output(out_dir, force=force)
        cfg = load_config(config) if config is not None else None
        total = subjects * trials * 3
        with progress_bar(total, "simulating trials", hide_off_terminal=False) as progress:
            manifest = simulate_study(
                out_dir,
                seed=seed,
                subjects=subjects,
                trials=trials,
                fmt=fmt,
                duration_s=duration,
                config=cfg,
                truth_kinematics=truth_kinematics,
                jobs=jobs,
                force=force,
                progress=progress,
            )
        typer.echo(f"wrote {manifest} ({total} trials)")

    @sim.command("session")
    @handle_errors
    def session(
        out: Path = typer.Argument(..., help="Session recording to write (file or folder)."),
        trials: int = typer.Option(10, "--trials", help="Trials in the session."),
        trial_s: float = typer.Option(20.0, "--trial-s", help="Seconds of motion per trial."),
        rest_s: float = typer.Option(5.0, "--rest-s", help="Seconds of rest between trials."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
        fmt: str = typer.Option(
            "mcap", "--format", help="mcap, rosbag2, db3, bag, parquet or csv (without markers)."
        ),
        config: Path | None = typer.Option(None, "--config", help="Trial config (TOML)."),
        force: bool = typer.Option(False, "--force", help="Replace existing outputs."),
    ) -> None:
        """Simulate identification trials separated by rest in one recording.

        Writes truth.json (the spans in its extra.moving_s) and times.csv
        (start_s,stop_s) beside OUT; every format but csv also keeps the marker
        stream events/trial (+1 start, -1 stop; a std_msgs/Int8 topic
        /events/trial in the ROS formats).
        """
        import numpy as np

        from phri_analysis.config import load_config
        from phri_analysis.fsutil import check_output
        from phri_analysis.simulate.session import (
            session_outputs,
            simulate_session,
            write_session,
        )

        for p in session_outputs(out):  # fail before the (possibly long) simulation
            check_output(p, force=force)
        cfg = load_config(config)
        ses = simulate_session(
            rng=np.random.default_rng(seed),
            n_trials=trials,
            trial_s=trial_s,
            rest_s=rest_s,
            config=cfg,
            seed=seed,
        )
        for p in write_session(ses, out, fmt=fmt, config=cfg, force=force):
            typer.echo(f"wrote {p}")

    app.add_typer(sim, name="simulate")
