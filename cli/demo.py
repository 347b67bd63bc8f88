"""``osc demo``: the whole toolkit on small defaults, in a few minutes."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from oscdata.control.reaching import deploy_reach
from oscdata.control.walking import deploy_trot, walking_config
from oscdata.io.validate import validate_dataset
from oscdata.model import load
from oscdata.model.config import preset
from oscdata.model.data import train_dataset
from oscdata.sim.generate import generate_reach_dataset, generate_trot_dataset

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
    trot_dir, reach_dir, models = out / f"trot-{minutes:g}min", out / f"reach-{trajectories}", out / "models"
    ticks = round(minutes * 60 * 400)
    console.rule("1/6  trot dataset (A1, pybullet, 400 Hz)")
    with generation_progress("simulating", ticks, "ticks", ticks, 400) as advance:
        generate_trot_dataset(trot_dir, minutes=minutes, seed=seed, workers=workers, overwrite=True,
                              progress=advance)
    print_summary(trot_dir)
    console.rule("2/6  reach dataset (Panda, robosuite, 20 Hz)")
    with generation_progress("simulating", trajectories, "trajectories", None, None) as advance:
        generate_reach_dataset(reach_dir, trajectories=trajectories, seed=seed, workers=workers, overwrite=True,
                               progress=advance)
    print_summary(reach_dir)
    console.rule("3/6  validate (manifest + hash, MCAP CRCs, LeRobot invariants)")
    for d in (trot_dir, reach_dir):
        problems = validate_dataset(d)
        console.print(f"{d}: " + ("[green]valid[/]" if not problems else f"[red]{len(problems)} problem(s)[/]"))
        if problems:
            raise typer.Exit(1)
    console.rule("4/6  train small β-VAEs")
    with console.status("training the trot model"):
        trot = train_dataset(trot_dir, preset("trot").with_overrides(epochs=16, samples_per_epoch=20_000), seed,
                             root=models, fresh=True)
    with console.status("training the reach model"):
        reach = train_dataset(reach_dir, preset("reach").with_overrides(epochs=40), seed, root=models, fresh=True)
    table = Table("model", "id", "held-out metrics")
    for name, res in (("trot", trot), ("reach", reach)):
        table.add_row(name, res.model_id, ", ".join(f"{k}={v:.4g}" for k, v in sorted(res.metrics.items())
                                                    if k in ("joint_angle_nmse", "contact_accuracy",
                                                             "goal_error_median_m", "val_loss")))
    console.print(table)
    console.rule("5/6  walk by injecting the drive into the trot latent (4 s at 0.3 m/s)")
    with console.status("walking"):
        run, path = deploy_trot(trot.path, out / "runs" / "trot", walking_config(seconds=4.0, seed=seed),
                                dataset=trot_dir)
    m = run.metrics
    console.print(f"run log {path}: fell={m.get('fell')}, mean forward speed "
                  f"{m.get('mean_forward_speed_mps', float('nan')):.3f} m/s", highlight=False)
    console.rule("6/6  reach 3 goals with the Eq. 9 latent rotation")
    with console.status("reaching"):
        summary = deploy_reach(load(reach.path), n_goals=3, seed=seed, out=out / "runs" / "reach")
    console.print(f"reach: success {summary['success_rate']:.0%} within {summary['success_radius_m'] * 100:.0f} cm, "
                  f"median final error {summary['final_error_m']['median'] * 100:.1f} cm", highlight=False)
    console.print(f"\nNext: [bold]osc dataset info {trot_dir}[/], [bold]osc models list --root {models}[/], "
                  f"[bold]osc replay {path} --model {trot.path}[/]")
