"""``osc generate``: simulate datasets."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from oscdata.io.dataset import Dataset
from oscdata.jobs.generate import generate_reach_dataset, generate_trot_dataset
from oscdata.progress import Progress as ProgressFn

from .common import RateColumn, console, err_console, handle_errors

app = typer.Typer(help="Simulate robot datasets.", no_args_is_help=True)


@contextmanager
def generation_progress(label: str, total: int, unit: str, frames_total: int | None,
                         sim_rate_hz: float | None) -> Iterator[tuple[ProgressFn, ProgressFn]]:
    """Two bars, one callback each: simulation (episodes or ticks, with real-time factor) and the final write."""
    cols = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[unit]}"), TaskProgressColumn()]
    if sim_rate_hz:
        cols.append(RateColumn(sim_rate_hz))
    cols += [TimeElapsedColumn(), TimeRemainingColumn()]
    with Progress(*cols, console=err_console) as prog:
        # bars appear with the first unit of work, so an input error is not preceded by an empty bar
        sim = commit = None

        def simulated(n: int) -> None:
            nonlocal sim
            if sim is None:
                sim = prog.add_task(label, total=total, unit=unit, sim=True)
            prog.advance(sim, n)

        def written(n: int) -> None:
            nonlocal commit
            if commit is None:
                commit = prog.add_task("writing mcap + lerobot", total=frames_total, unit="frames")
            prog.advance(commit, n)

        yield simulated, written


def print_summary(path: Path) -> None:
    ds = Dataset(path)
    q = ds.manifest["quality"]
    console.print(f"[green]wrote[/] {path}: {ds.num_episodes} episodes, {ds.num_frames:,} frames, "
                  f"{ds.content_hash[:19]}…")
    shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in q.items()
                      if not isinstance(v, dict | list))
    console.print(f"quality: {shown}", highlight=False)


FORMAT_HELP = "comma-separated formats: mcap, lerobot"


@app.command()
@handle_errors
def trot(
    minutes: float = typer.Option(30.0, "--minutes", help="simulated minutes of trotting (400 Hz)"),
    seed: int = typer.Option(0, "--seed", help="dataset seed"),
    workers: int = typer.Option(2, "--workers", help="parallel simulation processes"),
    out: Path | None = typer.Option(None, "--out", help="dataset directory [default: datasets/trot-<minutes>min]"),
    formats: str = typer.Option("mcap,lerobot", "--format", help=FORMAT_HELP),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing dataset"),
) -> None:
    """A1 trotting in pybullet under random base-twist commands; interrupted runs resume."""
    out = out or Path("datasets") / f"trot-{minutes:g}min"
    ticks = round(minutes * 60 * 400)
    with generation_progress("simulating", ticks, "ticks", ticks, 400) as (simulated, written):
        path = generate_trot_dataset(out, minutes=minutes, seed=seed, workers=workers, formats=formats,
                                     overwrite=overwrite, progress=simulated, write_progress=written)
    print_summary(path)


@app.command()
@handle_errors
def reach(
    trajectories: int = typer.Option(2000, "--trajectories", help="number of reaching trajectories"),
    seed: int = typer.Option(0, "--seed", help="dataset seed"),
    workers: int = typer.Option(2, "--workers", help="parallel simulation processes"),
    out: Path | None = typer.Option(None, "--out", help="dataset directory [default: datasets/reach-<n>]"),
    formats: str = typer.Option("mcap,lerobot", "--format", help=FORMAT_HELP),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing dataset"),
) -> None:
    """Franka Panda expert reaches to table-top goals in robosuite at 20 Hz; interrupted runs resume."""
    out = out or Path("datasets") / f"reach-{trajectories}"
    with generation_progress("simulating", trajectories, "trajectories", None, None) as (simulated, written):
        path = generate_reach_dataset(out, trajectories=trajectories, seed=seed, workers=workers, formats=formats,
                                      overwrite=overwrite, progress=simulated, write_progress=written)
    print_summary(path)
