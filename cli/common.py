"""Shared CLI plumbing: one-line errors, rich console and progress bars."""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text

from oscdata.errors import OscError
from oscdata.progress import Progress as ProgressFn

console = Console()
err_console = Console(stderr=True)

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 1) -> None:
    """Print ``error: message`` on stderr and exit with ``code``."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def handle_errors(fn: F) -> F:
    """Turn library errors into one line on stderr and a non-zero exit, never a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except OscError as exc:
            fail(str(exc))
        except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as exc:
            fail(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
        except KeyboardInterrupt:
            err_console.print("interrupted; run the same command again to resume", highlight=False)
            sys.exit(130)

    return wrapper  # type: ignore[return-value]


class RateColumn(ProgressColumn):
    """Simulated seconds done and the real-time factor, for simulation progress bars."""

    def __init__(self, rate_hz: float) -> None:
        super().__init__()
        self.rate_hz = rate_hz

    def render(self, task: Task) -> Text:
        if not task.fields.get("sim"):
            return Text("")
        sim_s = task.completed / self.rate_hz
        elapsed = task.elapsed or 0.0
        rtf = sim_s / elapsed if elapsed > 0 else 0.0
        return Text(f"sim {sim_s:,.1f} s  {rtf:,.1f}× real time", style="cyan")


@contextmanager
def progress_bar(description: str, total: int | None, *, unit: str = "frames",
                 sim_rate_hz: float | None = None) -> Iterator[ProgressFn]:
    """A rich progress bar; yields ``advance(n)``. With ``sim_rate_hz`` it also shows simulated time."""
    columns: list[ProgressColumn] = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn(unit), TaskProgressColumn()]
    if sim_rate_hz:
        columns.append(RateColumn(sim_rate_hz))
    columns += [TimeElapsedColumn(), TimeRemainingColumn()]
    with Progress(*columns, console=err_console, transient=False) as prog:
        task = None
        started = time.perf_counter()

        def advance(n: int) -> None:
            nonlocal task
            if task is None:  # appear with the first unit of work, not before an input error
                task = prog.add_task(description, total=total, sim=bool(sim_rate_hz))
            prog.advance(task, n)

        yield advance
        if task is not None:
            prog.update(task, description=f"{description} ({time.perf_counter() - started:.1f} s)")
