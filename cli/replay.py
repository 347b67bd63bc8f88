"""``osc replay``: encode a logged run into latent trajectories."""

from __future__ import annotations

from pathlib import Path

import typer

from oscdata.io.runlog import LATENT_TABLE, REPLAY_MCAP
from oscdata.jobs.replay import replay as replay_log

from .common import console, handle_errors, progress_bar


@handle_errors
def replay(
    log: Path = typer.Argument(..., help="run directory, run.mcap or episode MCAP; with --mapping any rosbag2 "
                                         "directory, ROS 1 bag or ros2 MCAP"),
    model: str = typer.Option(..., "--model", help="model id (or unique prefix) or model directory"),
    out: Path = typer.Option(..., "--out", help="directory for replay.mcap, latent.parquet and replay.json"),
    root: Path = typer.Option(Path("models"), "--root", help="model registry root"),
    mapping: Path | None = typer.Option(None, "--mapping", help="import mapping TOML for recordings that are not "
                                                               "oscdata logs"),
) -> None:
    """Encode every full history window of a log (mu, log sigma^2) and write it beside the log's topics."""
    with progress_bar("encoding", None, unit="windows") as advance:
        result, path = replay_log(log, model, out, root=root, mapping=mapping, progress=advance)
    console.print(f"wrote {path / REPLAY_MCAP} and {path / LATENT_TABLE}: {len(result.ticks):,} windows "
                  f"(anchor ticks {int(result.ticks[0])}–{int(result.ticks[-1])}), latent dim {result.mu.shape[1]}",
                  highlight=False)
    c = result.comparison
    if c is not None and c["compared"]:
        console.print(f"logged /latent: {c['compared']:,} compared, max |Δμ| {c['max_abs_mu']:.3g}, "
                      f"max |Δlog σ²| {c['max_abs_log_var']:.3g}", highlight=False)
