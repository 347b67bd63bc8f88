"""``osc import``: bring recorded logs into datasets."""

from __future__ import annotations

from pathlib import Path

import typer

from oscdata import __version__
from oscdata.io.dataset import parse_formats, write_dataset
from oscdata.io.rosbag_import import import_rosbag, load_mapping

from .common import console, err_console, handle_errors

app = typer.Typer(help="Import recorded logs.", no_args_is_help=True)


@app.command()
@handle_errors
def rosbag(
    paths: list[Path] = typer.Argument(..., help="rosbag2 directories, ROS 1 .bag files or ros2 .mcap files; "
                                                 "each becomes one episode"),
    mapping: Path = typer.Option(..., "--mapping", help="TOML file mapping topics/fields to layout fields"),
    out: Path = typer.Option(..., "--out", help="dataset directory to write"),
    formats: str = typer.Option("mcap,lerobot", "--format", help="formats to write"),
    overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing dataset"),
) -> None:
    """Import recordings via a topic mapping, resampled to the layout's control rate."""
    mp = load_mapping(mapping)
    episodes = []
    for p in paths:
        with err_console.status(f"reading {p}"):
            episodes.append(import_rosbag([p], mp))
    write_dataset(out, mp.layout, episodes, name=out.name,
                  generator={"name": "osc import rosbag", "config": {"mapping": mapping.read_text()},
                             "package_version": __version__},
                  seeds={"dataset": None}, robot_model={"file": "recorded", "sha256": None},
                  formats=parse_formats(formats), overwrite=overwrite,
                  source={"files": [str(p) for p in paths]})
    console.print(f"[green]wrote[/] {out}: {len(episodes)} episode(s), "
                  f"{sum(len(e) for e in episodes):,} frames at {mp.layout.rate_hz} Hz")
