"""``osc train``: train a β-VAE on a dataset into the model registry (deterministic, resumable)."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from typing import Any

import typer
from rich.table import Table

from oscdata.errors import OscError
from oscdata.io.dataset import Dataset
from oscdata.model import Trainer, TrainingInterrupted
from oscdata.model import preset as model_preset
from oscdata.model.data import store_key, window_store_for
from oscdata.model.evaluate import ForwardKinematics

from .common import console, err_console, handle_errors, progress_bar

DEFAULT_PRESET = {"a1": "trot", "panda": "reach"}

app = typer.Typer(help="Train a beta-VAE on a dataset.", add_completion=False)


def _fk(robot: str) -> ForwardKinematics | None:
    """The arm's forward kinematics for the reach goal-state metric, when the simulator stack is present."""
    if robot != "panda":
        return None
    try:
        from oscdata.sim.arm_ik import forward_kinematics
    except ImportError as exc:
        err_console.print(f"note: no arm kinematics ({exc}); the goal-state error is not evaluated", highlight=False)
        return None
    return forward_kinematics


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return str(int(v)) if v.is_integer() else f"{v:.4g}"
    return str(v)


class _Display:
    """Renders training events: a progress bar over the steps and one line per epoch."""

    def __init__(self, stack: ExitStack) -> None:
        self.stack = stack
        self.advance: Any = None

    def __call__(self, kind: str, info: dict[str, Any]) -> None:
        if kind == "start":
            verb = "resuming" if info["resumed"] else "training"
            err_console.print(f"{verb} {info['model_id']}: {info['train_windows']:,} training / "
                              f"{info['val_windows']:,} validation windows, {info['steps_per_epoch']:,} steps per "
                              f"epoch, up to {info['epochs']} epochs", highlight=False)
            self.advance = self.stack.enter_context(
                progress_bar("training", info["total_steps"] - info["done_steps"], unit="steps"))
        elif kind == "step" and self.advance is not None:
            self.advance(1)
        elif kind == "epoch":
            parts = [f"epoch {info['epoch']}/{info['epochs']}", f"train {info['train_loss']:.4f}",
                     f"val {info['val_loss']:.4f}", f"recon {info['val_recon']:.4f}", f"kl {info['val_kl']:.3f}"]
            if info.get("val_bce") is not None:
                parts.append(f"bce {info['val_bce']:.4f}")
            parts.append(f"β {info['beta']:.2g}")
            if info["improved"]:
                parts.append("best")
            if info["stopped"]:
                parts.append("early stop")
            err_console.print("  ".join(parts), highlight=False)
        elif kind == "evaluate":
            self.stack.close()
            self.advance = None
            err_console.print("evaluating on the validation episodes", highlight=False)


@app.command()
@handle_errors
def train(
    dataset: Path = typer.Argument(..., help="dataset directory"),
    preset: str | None = typer.Option(None, "--preset", help="trot or reach (default: from the dataset's robot)"),
    seed: int = typer.Option(0, "--seed", help="seed of weights, sampling noise and shuffling"),
    epochs: int | None = typer.Option(None, "--epochs", help="maximum epochs (default: the preset's)"),
    latent_dim: int | None = typer.Option(None, "--latent-dim", help="latent dimensions (trot 8, reach 4)"),
    beta: float | None = typer.Option(None, "--beta", help="weight of the KL term (default: the preset's)"),
    out: Path = typer.Option(Path("models"), "--out", help="model registry root"),
    name: str | None = typer.Option(None, "--name", help="model name (default: the preset)"),
    resume: bool = typer.Option(False, "--resume", help="continue an interrupted run of this model"),
    fresh: bool = typer.Option(False, "--fresh", help="discard an interrupted run of this model and start over"),
    batch_size: int | None = typer.Option(None, "--batch-size", help="windows per step"),
    samples_per_epoch: int | None = typer.Option(None, "--samples-per-epoch", help="training windows per epoch"),
    threads: int | None = typer.Option(None, "--threads", help="torch threads (part of the model's identity)"),
    windows_cache: Path | None = typer.Option(None, "--windows-cache",
                                              help="where window stores are cached (default: OUT/.windows)"),
) -> None:
    """Train a beta-VAE (+ contact predictor for trot) and register it as OUT/NAME/MODEL-ID."""
    ds = Dataset(dataset)
    robot = ds.layout.robot
    chosen = preset or DEFAULT_PRESET.get(robot)
    if chosen is None:
        raise OscError(f"no default preset for robot {robot}; pass --preset")
    recipe = model_preset(chosen).with_overrides(epochs=epochs, latent_dim=latent_dim, batch_size=batch_size,
                                                 beta=beta, samples_per_epoch=samples_per_epoch, threads=threads)
    if recipe.window.robot != robot:
        raise OscError(f"preset {chosen} is for the {recipe.window.robot} robot, but {dataset} holds {robot} data")
    cache = windows_cache or out / ".windows"
    if (cache / store_key(ds.content_hash, recipe.window) / "windows.json").is_file():
        store = window_store_for(ds, recipe.window, cache)
    else:
        with progress_bar("building windows", ds.num_frames) as advance:
            store = window_store_for(ds, recipe.window, cache, advance)
    trainer = Trainer(store, recipe, seed, root=out, name=name, fk=_fk(robot))
    with ExitStack() as stack:
        try:
            result = trainer.run(resume=resume, fresh=fresh, on_event=_Display(stack))
        except TrainingInterrupted as exc:
            stack.close()
            err_console.print(str(exc), highlight=False, soft_wrap=True)
            raise typer.Exit(130) from None
    if result.already_trained:
        console.print(f"model {result.model_id} is already trained: {result.path}", highlight=False)
    else:
        console.print(f"[green]trained[/] {result.path} ({result.epochs_run} epochs)", highlight=False)
    t = Table(show_header=False, title="held-out metrics", title_justify="left")
    t.add_column(style="bold")
    t.add_column()
    for k, v in sorted(result.metrics.items()):
        if not k.startswith("nmse."):
            t.add_row(k, _fmt(v))
    console.print(t)


if __name__ == "__main__":
    app()
