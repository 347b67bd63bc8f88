"""``osc deploy``: closed-loop deployments of trained models in simulation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from oscdata.control.injection import Injection
from oscdata.control.schedules import parse_push
from oscdata.control.tracking import TrackingMode
from oscdata.jobs.walk import deploy_trot, walking_config, with_tracking
from oscdata.model import resolve

from .common import console, err_console, handle_errors, progress_bar

app = typer.Typer(help="Deploy trained models in closed loop in simulation.", no_args_is_help=True)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "—" if v is None else str(v)


@app.command()
@handle_errors
def trot(
    model: str = typer.Argument(..., help="trot model id (or unique prefix) or model directory"),
    root: Path = typer.Option(Path("models"), "--root", help="model registry root"),
    seconds: float = typer.Option(20.0, "--seconds", help="simulated seconds under latent control"),
    command: str = typer.Option("0.3,0,0", "--command",
                                help="commanded twist vx,vy,wz (m/s, rad/s); 'a:b' ramps from a to b over the run"),
    amplitude: str = typer.Option("1.0", "--amplitude", help="drive amplitude in units of the natural amplitude; "
                                                           "'1.0:0.0' ramps it to zero"),
    period: str | None = typer.Option(None, "--period", help="drive period in seconds (default: the natural one); "
                                                            "ramps like --amplitude"),
    stance_ticks: str = typer.Option("0", "--stance-ticks",
                                     help="ticks the drive phase holds at multiples of pi (Eq. 7-8)"),
    push: list[str] = typer.Option([], "--push", help="FORCE_N@TIME_S:DURATION_S, e.g. 60@5:0.1 (repeatable; "
                                                      "time from the start of latent control)"),
    push_direction: str = typer.Option("y", "--push-direction",
                                       help="x, -x, y (the robot's left), -y or degrees from the heading"),
    injection: Injection = typer.Option(Injection.LOCK, "--injection",
                                        help="lock: drive dimension plus the gait component of the others locked "
                                             "to the drive's phase; dim: the drive dimension only"),
    tracking: TrackingMode = typer.Option(TrackingMode.WBC, "--tracking",
                                          help="wbc: stance force QP + swing joint PD; joint: joint PD with decoded "
                                               "torques as feed-forward"),
    heading_kp: float = typer.Option(0.0, "--heading-kp", help="wbc heading hold towards the commanded heading "
                                                             "(1/s², bounded; 0: follow the decoded yaw rate only)"),
    warmup: float = typer.Option(2.0, "--warmup", help="seconds of expert trotting before latent control"),
    seed: int = typer.Option(0, "--seed", help="seed of the initial heading"),
    dataset: Path | None = typer.Option(None, "--dataset", help="dataset for the drive analysis when the model has "
                                                                "none yet (default: its training dataset)"),
    out: Path | None = typer.Option(None, "--out", help="run directory (default runs/trot-MODEL-ID-seedSEED)"),
) -> None:
    """Walk the A1 by injecting an oscillating drive into a trot model's latent space (pybullet, 400 Hz)."""
    pushes = tuple(parse_push(p, push_direction) for p in push)
    cfg = with_tracking(walking_config(seconds=seconds, command=command, amplitude=amplitude, period=period,
                                       stance_ticks=stance_ticks, pushes=pushes, seed=seed, injection=injection,
                                       warmup_s=warmup), mode=tracking, heading_kp=heading_kp)
    entry = resolve(model, root)
    rundir = out or Path("runs") / f"trot-{entry.model_id}-seed{seed}"
    if not entry.config.get("drive"):
        err_console.print(f"model {entry.model_id} has no drive analysis yet: encoding its training data",
                          highlight=False)
    total = round((seconds + warmup) * 400)
    with progress_bar("walking", total, unit="ticks", sim_rate_hz=400) as advance:
        run, path = deploy_trot(entry.path, rundir, cfg, root=root, dataset=dataset, progress=advance)
    m = run.metrics
    status = f"[red]fell[/] after {m['fall_time_s']:.2f} s ({m['fall_reason']})" if m["fell"] else "[green]no fall[/]"
    console.print(f"wrote {path}: {status}", highlight=False)
    t = Table(show_header=False, title="metrics", title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    for k, v in m.items():
        if k not in ("fell", "fall_reason", "lag_deg_per_dim"):
            t.add_row(k, _fmt(v))
    console.print(t)
