"""``osc demo``: the whole toolkit on small defaults, in a few minutes."""

from __future__ import annotations

from pathlib import Path

import typer

from oscdata.io.validate import validate_dataset
from oscdata.sim.generate import generate_reach_dataset, generate_trot_dataset

from .common import console, handle_errors
from .generate import generation_progress, print_summary


@handle_errors
def demo(
    out: Path = typer.Option(Path("datasets/demo"), "--out", help="directory for the demo's outputs"),
    minutes: float = typer.Option(1.0, "--minutes", help="simulated minutes of trotting"),
    trajectories: int = typer.Option(40, "--trajectories", help="reaching trajectories"),
    workers: int = typer.Option(2, "--workers", help="parallel simulation processes"),
    seed: int = typer.Option(0, "--seed", help="seed of every step"),
) -> None:
    """Generate a small trot and a small reach dataset, validate them and show what was made."""
    out.mkdir(parents=True, exist_ok=True)
    trot_dir, reach_dir = out / f"trot-{minutes:g}min", out / f"reach-{trajectories}"
    ticks = round(minutes * 60 * 400)
    console.rule("1/2  trot dataset (A1, pybullet, 400 Hz)")
    with generation_progress("simulating", ticks, "ticks", ticks, 400) as advance:
        generate_trot_dataset(trot_dir, minutes=minutes, seed=seed, workers=workers, overwrite=True,
                              progress=advance)
    print_summary(trot_dir)
    console.rule("2/2  reach dataset (Panda, robosuite, 20 Hz)")
    with generation_progress("simulating", trajectories, "trajectories", None, None) as advance:
        generate_reach_dataset(reach_dir, trajectories=trajectories, seed=seed, workers=workers, overwrite=True,
                               progress=advance)
    print_summary(reach_dir)
    for d in (trot_dir, reach_dir):
        problems = validate_dataset(d)
        console.print(f"validate {d}: " + ("[green]ok[/]" if not problems else f"[red]{len(problems)} problem(s)[/]"))
        if problems:
            raise typer.Exit(1)
    console.print(f"\nNext: [bold]osc dataset info {trot_dir}[/]")
