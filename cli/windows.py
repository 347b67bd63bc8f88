"""``osc windows``: build and inspect Eq. 1 window stores."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from oscdata.errors import OscError
from oscdata.io.dataset import Dataset
from oscdata.windows import WindowStore, build_store, load_spec

from .common import console, handle_errors, progress_bar

app = typer.Typer(help="Build and inspect history-window stores (base arrays, index, statistics).",
                  no_args_is_help=True)


@app.command()
@handle_errors
def build(
    dataset: Path = typer.Argument(..., help="dataset directory"),
    spec: str = typer.Option(..., "--spec", help="trot, reach or a window-spec .toml file"),
    out: Path = typer.Option(..., "--out", help="directory to write the store to"),
) -> None:
    """Write the base arrays (memory-mappable), the window index and the normalisation statistics."""
    ds = Dataset(dataset)
    ws = load_spec(spec)
    if ws.robot != ds.layout.robot:
        raise OscError(f"spec is for robot {ws.robot}, dataset {dataset} is {ds.layout.robot}")
    lengths = [e["length"] for e in ds.manifest["episodes"]]
    with progress_bar("reading episodes", ds.num_frames) as advance:
        store = build_store(ds.episodes(), lengths, ws, out,
                            dataset={"name": ds.name, "content_hash": ds.content_hash, "path": str(dataset)},
                            progress=advance)
    d = store.describe()
    console.print(f"[green]wrote[/] {out}: {d['windows']:,} windows ({d['train_windows']:,} train, "
                  f"{d['val_windows']:,} val) over {d['ticks']:,} ticks")


@app.command()
@handle_errors
def info(store: Path = typer.Argument(..., help="window store directory")) -> None:
    """Show a window store's spec, sizes and statistics summary."""
    d = WindowStore.open(store).describe()
    t = Table(show_header=False, title=str(store), title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    t.add_row("dataset", f"{d['dataset']['name']}  {d['dataset']['content_hash']}")
    s = d["spec"]
    t.add_row("window", f"N={s['history']} r={s['stride']} M={s['horizon']} J={s['contact_horizon']} "
              f"control_frame={s['control_frame']}")
    t.add_row("inputs", ", ".join(s["inputs"]))
    t.add_row("targets", ", ".join(s["targets"]))
    t.add_row("action / contact", f"{s['action']} / {s['contact']}")
    t.add_row("episodes / ticks", f"{d['episodes']:,} / {d['ticks']:,}")
    t.add_row("windows", f"{d['windows']:,} ({d['train_windows']:,} train, {d['val_windows']:,} val)")
    t.add_row("X_k shape", str(d["x_shape"]))
    t.add_row("X_k^+ shape", str(d["y_shape"]))
    t.add_row("constant columns", ", ".join(d["constant_columns"]) or "none")
    t.add_row("base arrays", f"{d['base_bytes'] / 2**20:,.1f} MiB (memory-mapped)")
    console.print(t)
