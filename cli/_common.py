"""Shared CLI plumbing: error mapping, --debug, JSON output."""

from __future__ import annotations

import contextlib
import functools
import json
import os
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

import typer

from phri_analysis._jsonutil import json_default
from phri_analysis.errors import PhriError
from phri_analysis.fsutil import write_text_atomic

P = ParamSpec("P")
R = TypeVar("R")

#: Set by the ``--debug`` global option.
STATE: dict[str, bool] = {"debug": False}

EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1


def fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    """Print one ``error:`` line on stderr and return the Exit to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def handle_errors(fn: Callable[P, R]) -> Callable[P, R]:
    """Map PhriError to ``error: ...`` and exit 2; anything else to exit 1."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except PhriError as err:
            if STATE["debug"]:
                traceback.print_exc()
            raise fail(str(err)) from err
        except KeyboardInterrupt:
            raise fail("interrupted", 130) from None
        except BrokenPipeError:
            # the reader went away (`phri info x | head`): not an error of ours;
            # point stdout at devnull so the interpreter's final flush is quiet
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise typer.Exit(EXIT_INTERNAL) from None
        except Exception as err:
            if STATE["debug"]:
                traceback.print_exc()
            else:
                typer.echo("(run with --debug for the traceback)", err=True)
            raise fail(f"internal error: {type(err).__name__}: {err}", EXIT_INTERNAL) from err

    return wrapper


@contextmanager
def progress_bar(
    total: int, label: str, *, hide_off_terminal: bool = True
) -> Iterator[Callable[[int, int], None]]:
    """A rich progress bar on stderr; yields ``update(done, total)``.

    With ``hide_off_terminal`` (default) it is shown only on a terminal or with
    ``PHRI_PROGRESS=1``; without, rich always renders it.
    """
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    console = Console(stderr=True)
    bar = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=False,
        disable=hide_off_terminal
        and not console.is_terminal
        and os.environ.get("PHRI_PROGRESS") != "1",
    )
    with bar:
        task = bar.add_task(label, total=total)

        def update(done: int, n: int) -> None:
            bar.update(task, completed=done, total=n)

        yield update


def emit_json(data: Any, target: str | None, *, force: bool = False) -> None:
    """Write ``data`` as JSON to stdout (``-``) or atomically to a file."""
    if target is None:
        return
    text = json.dumps(data, indent=2, default=json_default) + "\n"
    if target == "-":
        sys.stdout.write(text)
    else:
        write_text_atomic(Path(target), text, force=force)
