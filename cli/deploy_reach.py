"""``osc deploy reach``: open-loop Panda reaching driven by the Eq. 9 rotation in a model's latent space."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from oscdata.errors import OscError

from .common import console, handle_errors, progress_bar

# typer's rich help keeps single line breaks, so each paragraph is one string
REACH_HELP = "\n\n".join([
    "Reach table-top goals open loop with the Eq. 9 latent rotation (robosuite Panda, 20 Hz).",
    "The start state (measured joint angles, end-effector position, goal) and the goal state (IK goal joint "
    "angles, their FK position, goal) are encoded, and R(0..T) rotates from z_start to z_goal. With a latent "
    "larger than 2, Eq. 9 drives dimensions 0 and 1 and the others move linearly from start to goal.",
    "Each R(k) is decoded to joint angles; the offset between the measured and the decoded start is blended out "
    "over the trajectory (no jump at the first step; the final pose is the decoder's, nothing corrects it). "
    "robosuite's JOINT_POSITION controller tracks the targets, then holds the last one for --settle ticks. The "
    "horizon is lengthened when a step would exceed half the joint velocity limits. The decoder action is the "
    "expert's at-rest action (raw 0) unless --action mean.",
    "Writes RUNDIR/run.mcap (arm topics + /latent), metrics.json (final error measured in the simulator, success "
    "within 3 cm, joint position and velocity limit checks) and run.json; with several goals one such directory "
    "per goal as RUNDIR/goal_NNN and the summary in RUNDIR/metrics.json.",
])


def _parse_goal(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise OscError(f"--goal wants x,y,z in metres (robot base frame), got {text!r}") from None
    if len(values) != 3:
        raise OscError(f"--goal wants three comma-separated numbers x,y,z, got {text!r}")
    return values


@handle_errors
def reach(
    model: str = typer.Argument(..., help="model directory or (prefix of a) model id in the registry"),
    goals: int | None = typer.Option(None, "--goals", help="number of random goals from the env's goal region "
                                                           "[default: 10]"),
    goal: str | None = typer.Option(None, "--goal", help="one goal x,y,z (m, robot base frame)"),
    horizon: int = typer.Option(40, "--horizon", help="horizon T in 20 Hz ticks (lengthened for velocity limits)"),
    settle: int = typer.Option(20, "--settle", help="ticks the final target is held before measuring"),
    seed: int = typer.Option(0, "--seed", help="seed of the start configurations and random goals"),
    out: Path | None = typer.Option(None, "--out", help="run directory [default: runs/reach-<model id>]"),
    root: Path = typer.Option(Path("models"), "--root", help="model registry root"),
    action: str = typer.Option("rest", "--action", help="decoder action: rest (raw 0) or mean (training mean)"),
    kp: float = typer.Option(300.0, "--kp", help="joint position controller stiffness"),
) -> None:
    # robosuite and torch load here, not at import, so the rest of the CLI starts fast
    from oscdata.control.reaching import ReachDeployConfig
    from oscdata.jobs.reach import deploy_reach
    from oscdata.model import load
    from oscdata.sim.arm_config import JointReachConfig

    if goals is not None and goal is not None:
        raise OscError("give either --goals N or --goal x,y,z, not both")
    if goals is not None and goals < 1:
        raise OscError(f"--goals must be at least 1, got {goals}")
    target = _parse_goal(goal) if goal is not None else None
    n = 1 if target is not None else (goals or 10)
    config = ReachDeployConfig(horizon=horizon, settle_ticks=settle, action=action)
    env_config = JointReachConfig(joint_kp=kp)
    loaded = load(model, root=root)
    out = out or Path("runs") / f"reach-{loaded.model_id}"
    with progress_bar("reaching", n, unit="goals") as advance:
        summary = deploy_reach(loaded, n_goals=n, goal=target, seed=seed, out=out, config=config,
                               env_config=env_config, progress=advance)
    err, dec = summary["final_error_m"], summary["decoded_goal_error_m"]
    t = Table(show_header=False, title=f"reach with {loaded.model_id} (latent {summary['latent_dim']})",
              title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    rows = [
        ("goals", str(summary["goals_total"])),
        (f"success (< {summary['success_radius_m'] * 100:g} cm)", f"{summary['success_rate']:.0%}"),
        ("final error median / p90 / max", f"{err['median'] * 100:.2f} / {err['p90'] * 100:.2f} / "
                                            f"{err['max'] * 100:.2f} cm"),
        ("decoded goal error median", f"{dec['median'] * 100:.2f} cm"),
        ("joint limits respected", str(summary["joint_limits_respected"])),
        ("velocity limits respected", f"{summary['velocity_limits_respected']} (peak "
                                      f"{summary['peak_speed_ratio']:.0%} of the limit)"),
        ("first-step jump", f"{summary['first_target_jump_rad']:.3g} rad"),
        ("horizon", f"{summary['horizon']['min']}–{summary['horizon']['max']} ticks"),
        ("table contacts", str(summary["table_contacts"])),
    ]
    for k, v in rows:
        t.add_row(k, v)
    console.print(t)
    console.print(f"[green]wrote[/] {out}", highlight=False)


reach.__doc__ = REACH_HELP
