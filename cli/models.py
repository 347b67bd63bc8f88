"""``osc models``: list, inspect, compare and publish trained models."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer
from rich import box
from rich.table import Table

from oscdata.model.publish import publish
from oscdata.model.registry import diff_models, list_models, resolve

from .common import console, handle_errors

app = typer.Typer(help="List, inspect, compare and publish trained models.", no_args_is_help=True)

ROOT_OPTION = typer.Option(Path("models"), "--root", help="model registry root")


def _short(v: float | None) -> str:
    return "—" if v is None else f"{v:.3g}"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return str(int(v)) if v.is_integer() else f"{v:.4g}"
    if isinstance(v, dict | list):
        return json.dumps(v, sort_keys=True)
    return "—" if v is None else str(v)


@app.command("list")
@handle_errors
def list_(root: Path = ROOT_OPTION) -> None:
    """Every model under the registry root, with its lineage and held-out metrics."""
    entries = list_models(root)
    if not entries:
        console.print(f"no models under {root}", highlight=False)
        return
    t = Table(title=f"models in {root}", title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False,
              collapse_padding=True)
    t.add_column("name", no_wrap=True)
    t.add_column("id", no_wrap=True, min_width=12)
    t.add_column("dataset", no_wrap=True, overflow="ellipsis")
    for c in ("seed", "z", "epochs", "nMSE", "contact", "goal cm"):
        t.add_column(c, no_wrap=True, justify="right")
    for e in entries:
        m, tr, rc = e.training["final_metrics"], e.training, e.config["recipe"]
        name = e.name if rc["preset"] == e.name else f"{e.name} ({rc['preset']})"
        goal = m.get("goal_error_median_m")
        t.add_row(name, e.model_id, tr["dataset"]["name"], str(tr["seed"]), str(rc["model"]["latent_dim"]),
                  str(tr["epochs_run"]), _short(m.get("joint_angle_nmse")), _short(m.get("contact_accuracy")),
                  _short(None if goal is None else 100 * goal))
    console.print(t)


@app.command()
@handle_errors
def show(model: str = typer.Argument(..., help="model id (or unique prefix) or model directory"),
         root: Path = ROOT_OPTION) -> None:
    """A model's architecture, window, training lineage, metrics and drive."""
    e = resolve(model, root)
    c, tr = e.config, e.training
    rc = c["recipe"]
    w, mc, tc = rc["window"], rc["model"], rc["train"]
    t = Table(show_header=False, title=f"{e.name}/{e.model_id}", title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    t.add_row("path", str(e.path))
    t.add_row("robot / preset", f"{c['robot']} / {rc['preset']}")
    t.add_row("dataset", f"{tr['dataset']['name']}  {tr['dataset']['content_hash']}")
    t.add_row("seed", str(tr["seed"]))
    t.add_row("window", f"N={w['history']} r={w['stride']} M={w['horizon']} J={w['contact_horizon']} "
              f"control_frame={w['control_frame']}")
    t.add_row("shapes", f"X_k ({c['dims']['history']}, {c['dims']['input_features']}) → z ({mc['latent_dim']}) ⊕ "
              f"a ({c['dims']['action_dim']}) → X_k^+ ({c['dims']['target_steps']}, {c['dims']['target_features']})")
    t.add_row("encoder / decoder", f"{mc['encoder_hidden']} / {mc['decoder_hidden']} ({mc['activation']})")
    t.add_row("predictor", str(mc["predictor_hidden"] or "none"))
    t.add_row("loss", f"beta={tc['beta']} gamma={tc['gamma']} warm-up={tc['kl_warmup_epochs']}")
    t.add_row("optimiser", f"AdamW lr={tc['lr']} wd={tc['weight_decay']} batch={tc['batch_size']} "
              f"threads={tc['threads']}")
    t.add_row("epochs", f"{tr['epochs_run']} of {tr['epochs_max']} (best {tr['best_epoch']}"
              + (", stopped early" if tr["stopped_early"] else "") + ")")
    t.add_row("wall time", f"{tr['wall_time_s']:.1f} s in {tr['sessions']} session(s)")
    t.add_row("versions", f"oscdata {tr['package_version']}, torch {tr['torch_version']}")
    for k, v in sorted(tr["final_metrics"].items()):
        if not k.startswith("nmse."):
            t.add_row(f"metric {k}", _fmt(v))
    t.add_row("drive", _fmt(c["drive"]) if c["drive"] else "not yet analysed")
    console.print(t)


@app.command()
@handle_errors
def diff(a: str = typer.Argument(..., help="first model"), b: str = typer.Argument(..., help="second model"),
         root: Path = ROOT_OPTION) -> None:
    """Configuration, lineage and metric differences between two models."""
    ea, eb = resolve(a, root), resolve(b, root)
    rows = diff_models(ea, eb)
    if not rows:
        console.print(f"{ea.model_id} and {eb.model_id} do not differ", highlight=False)
        return
    t = Table(title=f"{ea.name}/{ea.model_id} vs {eb.name}/{eb.model_id}", title_justify="left")
    t.add_column("key", style="bold", overflow="fold")
    t.add_column(ea.model_id, overflow="fold")
    t.add_column(eb.model_id, overflow="fold")
    for key, va, vb in rows:
        t.add_row(key, _fmt(va), _fmt(vb))
    console.print(t)


@app.command("publish")
@handle_errors
def publish_(
    model: str = typer.Argument(..., help="model id (or unique prefix) or model directory"),
    repo_id: str = typer.Option(..., "--repo-id", help="Hugging Face repo id, namespace/name"),
    to: Path | None = typer.Option(None, "--to", help="write the repo layout into this new directory instead"),
    dry_run: bool = typer.Option(False, "--dry-run", help="only list what would be written or uploaded"),
    private: bool = typer.Option(False, "--private", help="create the Hub repo as private"),
    token: str | None = typer.Option(None, "--token", help="Hub token (default: the logged-in one)"),
    root: Path = ROOT_OPTION,
) -> None:
    """Publish a model in the Hugging Face model-repo layout (to the Hub, or locally with --to)."""
    e = resolve(model, root)
    items, where = publish(e, repo_id, to=to, dry_run=dry_run, token=token, private=private)
    t = Table(title=f"{repo_id} ← {e.name}/{e.model_id}", title_justify="left")
    t.add_column("file")
    t.add_column("bytes", justify="right")
    for it in items:
        t.add_row(it.path_in_repo, f"{it.size:,}")
    console.print(t)
    console.print(where, highlight=False)
