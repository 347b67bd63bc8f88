"""``osc dataset``: inspect, validate and convert dataset directories."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from oscdata.errors import OscError
from oscdata.io.convert import convert_dataset
from oscdata.io.dataset import Dataset
from oscdata.io.runlog import is_run_dir, sub_runs, summarise_run, summarise_runs
from oscdata.io.validate import validate_dataset

from .common import console, err_console, handle_errors, progress_bar

app = typer.Typer(help="Inspect, validate and convert datasets.", no_args_is_help=True)


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


@app.command()
@handle_errors
def info(path: Path = typer.Argument(..., help="dataset directory, or a deployment's run directory")) -> None:
    """Show a dataset's robot, size, rates, topics, features, content hash and quality metrics
    (for a run directory: its controller, model, topics and metrics)."""
    if is_run_dir(path):
        _run_info(path)
        return
    if sub_runs(path):
        _run_set_info(path)
        return
    ds = Dataset(path)
    m = ds.manifest
    t = Table(title=f"{m['name']} v{m['version']}", show_header=False, title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    t.add_row("robot", f"{m['robot']} ({m['robot_type']})")
    t.add_row("task", m.get("task", ""))
    t.add_row("episodes", str(m["counts"]["episodes"]))
    t.add_row("frames", f"{m['counts']['frames']:,}")
    d = m["durations"]
    t.add_row("duration", f"{d['total_s']:,.1f} s (episodes {d['min_episode_s']:.2f}–{d['max_episode_s']:.2f} s)")
    t.add_row("rate", f"{m['rate_hz']} Hz")
    t.add_row("formats", ", ".join(m["formats"]))
    t.add_row("content hash", m["content_hash"])
    t.add_row("generator", f"{m['generator']['name']} (oscdata {m['generator']['package_version']})")
    t.add_row("seeds", _fmt(m["seeds"]))
    t.add_row("robot model", f"{m['robot_model']['file']}")
    for topic in m.get("topics", []):
        t.add_row("topic", f"{topic['topic']}  [dim]{topic['type']}[/]")
    for f in m["layout"]:
        roles = ", ".join(r for r in ("vae_input", "target", "action", "environment") if f.get(r))
        t.add_row("feature", f"{f['name']} {f['shape']} {f['dtype']} [{f['unit']}, {f['frame']}]"
                  + (f"  [dim]{roles}[/]" if roles else ""))
    for k, v in sorted(m["quality"].items()):
        t.add_row("quality", f"{k} = {_fmt(v)}")
    console.print(t)


def _scalars(metrics: dict[str, object]) -> list[tuple[str, object]]:
    return [(k, v) for k, v in sorted(metrics.items()) if not isinstance(v, (dict, list))]


def _run_set_info(path: Path) -> None:
    summary, runs = summarise_runs(path)
    t = Table(title=f"runs {path} ({len(runs)})", show_header=False, title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    for k, v in _scalars(summary):
        t.add_row("metric", f"{k} = {_fmt(v)}")
    keys = ("fell", "success", "final_error_m", "mean_forward_speed_mps")
    for r in runs:
        shown = ", ".join(f"{k}={_fmt(r.metrics[k])}" for k in keys if k in r.metrics)
        t.add_row("run", f"{r.path.name}: {r.duration_s:.2f} s, {len(r.topics)} topics  {shown}")
    console.print(t)


def _run_info(path: Path) -> None:
    r = summarise_run(path)
    i = r.info
    t = Table(title=f"run {path}", show_header=False, title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    model_id, model_path = r.model
    t.add_row("controller", r.controller)
    t.add_row("model", f"{model_id}  [dim]{model_path}[/]")
    t.add_row("log span", f"{r.duration_s:,.2f} s")
    for key in ("ticks", "latent_start_tick", "real_time_factor", "wall_s"):
        if i.get(key) is not None:
            t.add_row(key.replace("_", " "), _fmt(i[key]))
    for topic, msgtype, count in r.topics:
        t.add_row("topic", f"{topic}  [dim]{msgtype}[/]  {count:,} messages")
    for k, v in _scalars(r.metrics):
        t.add_row("metric", f"{k} = {_fmt(v)}")
    console.print(t)


@app.command()
@handle_errors
def validate(path: Path = typer.Argument(..., help="dataset directory")) -> None:
    """Check manifest and content hash, MCAP integrity (CRCs, indexes) and LeRobot invariants."""
    try:
        ds = Dataset(path)
        total = ds.num_frames * len(ds.formats)
    except OscError:  # validate_dataset reports the problem itself
        total = None
    with progress_bar("validating", total) as advance:
        problems = validate_dataset(path, progress=advance)
    if problems:
        for p in problems:
            err_console.print(f"[red]problem:[/] {p}", highlight=False, soft_wrap=True)
        raise typer.Exit(1)
    console.print(f"[green]ok[/] {path}: valid")


@app.command()
@handle_errors
def convert(
    path: Path = typer.Argument(..., help="dataset directory"),
    to: str = typer.Option(..., "--to", help="format to write: lerobot or mcap"),
    out: Path | None = typer.Option(None, "--out", help="write a new dataset with only this format here"),
) -> None:
    """Write the dataset's LeRobot or MCAP copy (in place, or as a new dataset with --out)."""
    ds = Dataset(path)
    with progress_bar(f"converting to {to}", ds.num_frames) as advance:
        result = convert_dataset(path, to, out=out, progress=advance)
    console.print(f"[green]wrote[/] {to} copy: {result}")
