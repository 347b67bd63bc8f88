"""``osc demo``: the whole toolkit on small defaults, in a few minutes."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from oscdata.io.validate import validate_dataset
from oscdata.jobs import demo as stages
from oscdata.jobs.generate import generate_reach_dataset, generate_trot_dataset

from .common import console, handle_errors
from .generate import generation_progress, print_summary


@handle_errors
def demo(
    out: Path = typer.Option(Path("datasets/demo"), "--out", help="directory for the demo's outputs"),
    minutes: float = typer.Option(2.0, "--minutes", help="simulated minutes of trotting"),
    trajectories: int = typer.Option(60, "--trajectories", help="reaching trajectories"),
    workers: int = typer.Option(2, "--workers", help="parallel simulation processes"),
    seed: int = typer.Option(0, "--seed", help="seed of every step"),
) -> None:
    """Generate, validate, train and deploy, all small: datasets → β-VAEs → latent drives.

    The models are trained for a few epochs on little data, so they show the pipeline working end
    to end, not the paper-scale results (see the README for those commands).
    """
    out.mkdir(parents=True, exist_ok=True)
    paths = stages.DemoPaths(out, minutes, trajectories)
    ticks = round(minutes * 60 * 400)
    console.rule("1/6  trot dataset (A1, pybullet, 400 Hz)")
    with generation_progress("simulating", ticks, "ticks", ticks, 400) as (simulated, written):
        generate_trot_dataset(paths.trot, minutes=minutes, seed=seed, workers=workers, overwrite=True,
                              progress=simulated, write_progress=written)
    print_summary(paths.trot)
    console.rule("2/6  reach dataset (Panda, robosuite, 20 Hz)")
    with generation_progress("simulating", trajectories, "trajectories", None, None) as (simulated, written):
        generate_reach_dataset(paths.reach, trajectories=trajectories, seed=seed, workers=workers, overwrite=True,
                               progress=simulated, write_progress=written)
    print_summary(paths.reach)
    console.rule("3/6  validate (manifest + hash, MCAP CRCs, LeRobot invariants)")
    for d in (paths.trot, paths.reach):
        problems = validate_dataset(d)
        console.print(f"{d}: " + ("[green]valid[/]" if not problems else f"[red]{len(problems)} problem(s)[/]"))
        if problems:
            raise typer.Exit(1)
    console.rule("4/6  train small β-VAEs")
    with console.status("training the trot model"):
        trot = stages.train_trot(paths, seed)
    with console.status("training the reach model"):
        reach = stages.train_reach(paths, seed)
    table = Table("model", "id", "held-out metrics")
    for name, res in (("trot", trot), ("reach", reach)):
        table.add_row(name, res.model_id, ", ".join(f"{k}={v:.4g}" for k, v in sorted(res.metrics.items())
                                                    if k in ("joint_angle_nmse", "contact_accuracy",
                                                             "goal_error_median_m", "val_loss")))
    console.print(table)
    console.rule(f"5/6  walk by injecting the drive into the trot latent ({stages.WALK_S:g} s at 0.3 m/s)")
    with console.status("walking"):
        run, path = stages.walk(paths, trot.path, seed)
    m = run.metrics
    console.print(f"run log {path}: fell={m.get('fell')}, mean forward speed "
                  f"{m.get('mean_forward_speed_mps', float('nan')):.3f} m/s", highlight=False)
    console.rule(f"6/6  reach {stages.REACH_GOALS} goals with the Eq. 9 latent rotation")
    with console.status("reaching"):
        summary = stages.reach(paths, reach.path, seed)
    console.print(f"reach: success {summary['success_rate']:.0%} within {summary['success_radius_m'] * 100:.0f} cm, "
                  f"median final error {summary['final_error_m']['median'] * 100:.1f} cm", highlight=False)
    console.print(f"\nNext: [bold]osc dataset info {paths.trot}[/], [bold]osc models list --root {paths.models}[/], "
                  f"[bold]osc replay {path} --model {trot.path}[/]")
