"""Deterministic, resumable β-VAE training on a window store.

Determinism on CPU: a fixed torch thread count (recorded in the recipe),
``torch.use_deterministic_algorithms(True)``, weights initialised from ``torch.manual_seed(seed)``
in a forked RNG, sampling noise ε from an explicit ``torch.Generator`` (its state checkpointed),
and the training windows of epoch e shuffled by ``numpy.random.default_rng([seed, e])``. A run
checkpoints after every epoch (and, on SIGINT/SIGTERM, after the current step), so a run that is
killed and resumed performs exactly the same sequence of updates as one that was not.

A run lives in ``<root>/<name>/.<model-id>.partial/`` until it finishes; then the model files are
written there and the directory is renamed to ``<root>/<name>/<model-id>/``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from .. import __version__
from ..errors import OscError
from ..io.atomic import atomic_file, write_json_atomic, write_text_atomic
from ..io.dataset import Dataset
from ..windows import WindowSpec, WindowStore, build_store
from .checkpoint import (
    load_checkpoint,
    optimizer_tensors,
    restore_optimizer,
    save_checkpoint,
    save_tensors_atomic,
)
from .config import CONFIG_FORMAT, Recipe, canonical_json, model_id
from .evaluate import ForwardKinematics, evaluate, reach_goal_error
from .vae import BetaVAE, ModelDims, kl_divergence, vae_loss

CHECKPOINT_DIR = "checkpoint"
METRICS = "metrics.parquet"
WEIGHTS = "model.safetensors"
CONFIG = "config.json"
TRAINING = "training.json"
CARD = "README.md"

#: one event: (kind, details); kinds are ``start``, ``step``, ``epoch``, ``evaluate`` and ``done``
EventHook = Callable[[str, dict[str, Any]], None]

METRIC_COLUMNS = ("train_loss", "train_recon", "train_kl", "train_bce", "val_loss", "val_recon", "val_kl",
                  "val_bce", "beta", "lr", "wall_s")


class TrainingInterrupted(OscError):
    """Training stopped by SIGINT/SIGTERM after saving a checkpoint; resume with ``resume=True``."""


@dataclass
class TrainResult:
    """What :meth:`Trainer.run` produced."""

    model_id: str
    path: Path
    metrics: dict[str, float]
    epochs_run: int
    already_trained: bool = False
    resumed: bool = False


@contextmanager
def deterministic(threads: int) -> Iterator[None]:
    """Fixed thread count and deterministic algorithms for the duration of the block."""
    prev_threads, prev_det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.set_num_threads(prev_threads)
        torch.use_deterministic_algorithms(prev_det)


def store_key(dataset_hash: str, spec: WindowSpec) -> str:
    """Cache key of the window store of ``dataset_hash`` under ``spec``."""
    text = canonical_json({"dataset": dataset_hash, "spec": spec.to_dict(), "format": "oscdata-windows-v1"})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def window_store_for(dataset: Dataset, spec: WindowSpec, cache_root: str | Path,
                     progress: Callable[[int], None] | None = None) -> WindowStore:
    """The window store of ``dataset`` under ``spec``, built once into ``cache_root`` and reused after."""
    if spec.robot != dataset.layout.robot:
        raise OscError(f"window spec is for robot {spec.robot}, but dataset {dataset.root} holds "
                       f"{dataset.layout.robot} data")
    path = Path(cache_root) / store_key(dataset.content_hash, spec)
    if (path / "windows.json").is_file():
        return WindowStore.open(path)
    lengths = [int(e["length"]) for e in dataset.manifest["episodes"]]
    return build_store(dataset.episodes(), lengths, spec, path, progress=progress,
                       dataset={"name": dataset.name, "content_hash": dataset.content_hash,
                                "path": str(dataset.root)})


def epoch_order(train: np.ndarray, seed: int, epoch: int, samples: int | None) -> np.ndarray:
    """The training anchors of ``epoch`` in the order they are used (a seeded subsample when ``samples``)."""
    rng = np.random.default_rng([seed, epoch])
    if samples is not None and samples < len(train):
        return rng.choice(train, size=samples, replace=False)
    return rng.permutation(train)


@contextmanager
def _exclusive(path: Path, what: str) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (another process training the same model is an error)."""
    with path.open("a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OscError(f"model {what} is being trained by another process") from None
        try:
            yield
        finally:
            path.unlink(missing_ok=True)
            fcntl.flock(fh, fcntl.LOCK_UN)


def _noise_seed(seed: int) -> int:
    return int.from_bytes(hashlib.sha256(f"oscdata-noise-{seed}".encode()).digest()[:8], "little") >> 1


@dataclass
class _State:
    epoch: int = 0
    step: int = 0
    global_step: int = 0
    best_val: float | None = None
    best_epoch: int | None = None
    bad_epochs: int = 0
    stopped: bool = False
    wall_s: float = 0.0
    sessions: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    partial: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def build_model(recipe: Recipe, seed: int) -> tuple[BetaVAE, torch.optim.Optimizer]:
    """The network, initialised from ``torch.manual_seed(seed)`` (without touching the global RNG), and AdamW."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = BetaVAE(recipe.model, ModelDims.from_spec(recipe.window))
    t = recipe.train
    return model, torch.optim.AdamW(model.parameters(), lr=t.lr, weight_decay=t.weight_decay)


def train_step(model: BetaVAE, opt: torch.optim.Optimizer, params: list[torch.nn.Parameter], x: torch.Tensor,
               a: torch.Tensor, y: torch.Tensor, contact: torch.Tensor | None, *, beta: float, gamma: float,
               grad_clip: float | None, generator: torch.Generator) -> dict[str, float]:
    """One optimiser step on a normalised batch; returns the loss terms."""
    out = model(x, a, generator=generator)
    terms = vae_loss(out, y, contact, beta=beta, gamma=gamma)
    opt.zero_grad(set_to_none=True)
    terms["loss"].backward()
    if grad_clip:
        torch.nn.utils.clip_grad_norm_(params, grad_clip)
    opt.step()
    return {k: float(v.detach()) for k, v in terms.items()}


class Trainer:
    """Trains one model (one recipe, one seed) on a window store into the model registry layout."""

    def __init__(self, store: WindowStore, recipe: Recipe, seed: int, *, root: str | Path = "models",
                 name: str | None = None, fk: ForwardKinematics | None = None) -> None:
        recipe.validate()
        if store.spec != recipe.window:
            raise OscError("the window store was built with a different window spec than the recipe's")
        self.store, self.recipe, self.seed, self.fk = store, recipe, int(seed), fk
        self.dataset = dict(store.info["dataset"])
        self.model_id = model_id(self.dataset["content_hash"], recipe, self.seed)
        self.name = name or recipe.preset
        if not self.name or "/" in self.name or self.name.startswith("."):
            raise OscError(f"model name {self.name!r} must be a plain directory name")
        self.final_dir = Path(root) / self.name / self.model_id
        self.work_dir = Path(root) / self.name / f".{self.model_id}.partial"
        self.dims = ModelDims.from_spec(recipe.window)
        self._interrupted = False

    # -- set-up ------------------------------------------------------------------------------
    def _splits(self) -> tuple[np.ndarray, np.ndarray]:
        train, val = self.store.split("train"), self.store.split("val")
        if len(val) == 0:
            raise OscError("no validation windows: the dataset needs at least two episodes long enough for a "
                           "window (one is held out)")
        cap = self.recipe.train.val_max_windows
        if cap is not None and len(val) > cap:
            val = val[np.unique(np.linspace(0, len(val) - 1, cap).round().astype(np.int64))]
        return train, val

    def steps_per_epoch(self, n_train: int) -> int:
        """Optimiser steps in one epoch."""
        t = self.recipe.train
        n = min(n_train, t.samples_per_epoch) if t.samples_per_epoch else n_train
        return math.ceil(n / t.batch_size)

    def _lr(self, global_step: int, total: int) -> float:
        t = self.recipe.train
        frac = min(global_step / max(total, 1), 1.0)
        return t.lr * (t.lr_floor + (1.0 - t.lr_floor) * 0.5 * (1.0 + math.cos(math.pi * frac)))

    def _beta(self, epoch: int, step: int, steps: int) -> float:
        t = self.recipe.train
        if t.kl_warmup_epochs <= 0:
            return t.beta
        return t.beta * min(1.0, (epoch + step / steps) / t.kl_warmup_epochs)

    # -- checkpoints ---------------------------------------------------------------------------
    def _save(self, model: BetaVAE, opt: torch.optim.Optimizer, noise: torch.Generator,
              best: dict[str, torch.Tensor] | None, state: _State) -> None:
        opt_tensors, opt_rest = optimizer_tensors(opt)
        tensors = {f"model.{k}": v.clone() for k, v in model.state_dict().items()}
        tensors |= {f"optim.{k}": v for k, v in opt_tensors.items()}
        if best is not None:
            tensors |= {f"best.{k}": v for k, v in best.items()}
        tensors["rng.noise"] = noise.get_state()
        save_checkpoint(self.work_dir / CHECKPOINT_DIR, tensors,
                        {"model_id": self.model_id, "state": state.to_dict(), "optimizer": opt_rest})

    def _restore(self, model: BetaVAE, opt: torch.optim.Optimizer,
                 noise: torch.Generator) -> tuple[_State, dict[str, torch.Tensor] | None] | None:
        ck = load_checkpoint(self.work_dir / CHECKPOINT_DIR)
        if ck is None:
            return None
        if ck.scalars.get("model_id") != self.model_id:
            raise OscError(f"{self.work_dir}: checkpoint belongs to another model")
        model.load_state_dict(ck.group("model"))
        restore_optimizer(opt, ck.group("optim"), ck.scalars["optimizer"])
        noise.set_state(ck.tensors["rng.noise"])
        best = ck.group("best") or None
        return _State(**ck.scalars["state"]), best

    # -- the loop ------------------------------------------------------------------------------
    @torch.inference_mode()
    def _validate(self, model: BetaVAE, val: np.ndarray) -> dict[str, float]:
        model.eval()
        t = self.recipe.train
        sums: dict[str, float] = {}
        for i in range(0, len(val), 2048):
            b = self.store.gather(val[i:i + 2048])
            contact = torch.from_numpy(b.contact) if model.has_predictor else None
            out = model(torch.from_numpy(b.x), torch.from_numpy(b.action), sample=False)
            terms = vae_loss(out, torch.from_numpy(b.y), contact, beta=t.beta, gamma=t.gamma)
            terms["kl"] = kl_divergence(out.mu, out.logvar)
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + float(v) * len(b.anchors)
        return {k: v / len(val) for k, v in sums.items()}

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self._interrupted = True

    def run(self, *, resume: bool = False, fresh: bool = False, on_event: EventHook | None = None) -> TrainResult:
        """Train (or continue training) and write the finished model; see the module docstring.

        ``resume`` continues an interrupted run of the same model (same dataset, recipe and seed);
        without it an interrupted run is an error unless ``fresh`` discards it.
        """
        emit = on_event or (lambda kind, info: None)
        self.final_dir.parent.mkdir(parents=True, exist_ok=True)
        with _exclusive(self.final_dir.parent / f".{self.model_id}.lock", self.model_id):
            if (self.final_dir / TRAINING).is_file():
                return TrainResult(self.model_id, self.final_dir, _read_metrics(self.final_dir), 0,
                                   already_trained=True)
            if self.work_dir.exists() and not resume:
                if not fresh:
                    raise OscError(f"an interrupted run of model {self.model_id} exists in {self.work_dir}; "
                                   "pass --resume to continue it or --fresh to start over")
                shutil.rmtree(self.work_dir)
            if (self.work_dir / TRAINING).is_file() and not (self.work_dir / CHECKPOINT_DIR).exists():
                return self._publish_dir(emit, resumed=True)
            self.work_dir.mkdir(parents=True, exist_ok=True)
            handlers = self._install_signals()
            try:
                with deterministic(self.recipe.train.threads):
                    return self._run(emit)
            finally:
                for sig, prev in handlers.items():
                    signal.signal(sig, prev)

    def _install_signals(self) -> dict[int, Any]:
        if threading.current_thread() is not threading.main_thread():
            return {}
        handlers = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            handlers[sig] = signal.getsignal(sig)
            signal.signal(sig, self._on_signal)
        return handlers

    def _run(self, emit: EventHook) -> TrainResult:
        t = self.recipe.train
        model, opt = build_model(self.recipe, self.seed)
        noise = torch.Generator().manual_seed(_noise_seed(self.seed))
        restored = self._restore(model, opt, noise)
        state, best = restored if restored else (_State(), None)
        resumed = restored is not None
        state.sessions += 1
        session_start = time.perf_counter()
        wall_before = state.wall_s
        train, val = self._splits()
        steps = self.steps_per_epoch(len(train))
        total = steps * t.epochs
        emit("start", {"model_id": self.model_id, "epochs": t.epochs, "steps_per_epoch": steps, "total_steps": total,
                       "done_steps": state.global_step, "resumed": resumed, "epoch": state.epoch,
                       "train_windows": len(train), "val_windows": len(val), "path": str(self.work_dir)})
        params = list(model.parameters())
        while not state.stopped and state.epoch < t.epochs:
            epoch = state.epoch
            order = epoch_order(train, self.seed, epoch, t.samples_per_epoch)
            model.train()
            for step in range(state.step, steps):
                chunk = np.sort(order[step * t.batch_size:(step + 1) * t.batch_size])
                b = self.store.gather(chunk)
                contact = torch.from_numpy(b.contact) if model.has_predictor else None
                lr = self._lr(state.global_step, total)
                beta = self._beta(epoch, step, steps)
                for g in opt.param_groups:
                    g["lr"] = lr
                terms = train_step(model, opt, params, torch.from_numpy(b.x), torch.from_numpy(b.action),
                                   torch.from_numpy(b.y), contact, beta=beta, gamma=t.gamma, grad_clip=t.grad_clip,
                                   generator=noise)
                if not math.isfinite(terms["loss"]):
                    raise OscError(f"training diverged: the loss is {terms['loss']} in epoch {epoch + 1} at step "
                                   f"{step + 1}; lower the learning rate or beta")
                for k, v in terms.items():
                    state.partial[k] = state.partial.get(k, 0.0) + v * len(chunk)
                state.partial["n"] = state.partial.get("n", 0.0) + len(chunk)
                state.step, state.global_step = step + 1, state.global_step + 1
                emit("step", {"epoch": epoch, "step": step + 1, "loss": terms["loss"]})
                if self._interrupted and state.step < steps:
                    state.wall_s = wall_before + time.perf_counter() - session_start
                    self._save(model, opt, noise, best, state)
                    raise TrainingInterrupted(
                        f"interrupted in epoch {epoch + 1} at step {state.step}/{steps}; checkpoint saved in "
                        f"{self.work_dir} — run the same command with --resume to continue")
            val_terms = self._validate(model, val)
            n = state.partial.pop("n", 1.0)
            row: dict[str, Any] = {"epoch": epoch + 1, "beta": self._beta(epoch, steps, steps),
                                   "lr": self._lr(state.global_step, total)}
            for k in ("loss", "recon", "kl", "bce"):
                row[f"train_{k}"] = state.partial[k] / n if k in state.partial else None
                row[f"val_{k}"] = val_terms.get(k)
            improved = state.best_val is None or row["val_loss"] < state.best_val - t.min_delta * abs(state.best_val)
            if improved:
                state.best_val, state.best_epoch, state.bad_epochs = row["val_loss"], epoch + 1, 0
                best = {k: v.detach().clone() for k, v in model.state_dict().items()}
            else:
                state.bad_epochs += 1
                state.stopped = state.bad_epochs >= t.patience
            state.wall_s = wall_before + time.perf_counter() - session_start
            row["wall_s"] = state.wall_s
            state.history.append(row)
            state.epoch, state.step, state.partial = epoch + 1, 0, {}
            write_metrics(self.work_dir / METRICS, state.history)
            self._save(model, opt, noise, best, state)
            emit("epoch", dict(row, improved=improved, stopped=state.stopped, epochs=t.epochs))
            if self._interrupted and not state.stopped and state.epoch < t.epochs:
                raise TrainingInterrupted(
                    f"interrupted after epoch {state.epoch}; checkpoint saved in {self.work_dir} — run the same "
                    "command with --resume to continue")
        assert best is not None
        model.load_state_dict(best)
        emit("evaluate", {})
        metrics = self._final_metrics(model, state)
        state.wall_s = wall_before + time.perf_counter() - session_start
        self._write_model(model, state, metrics)
        shutil.rmtree(self.work_dir / CHECKPOINT_DIR)
        return self._publish_dir(emit, resumed=resumed)

    def _final_metrics(self, model: BetaVAE, state: _State) -> dict[str, float]:
        # the best epoch's validation terms were measured on exactly these weights: reuse them
        assert state.best_epoch is not None
        best_row = state.history[state.best_epoch - 1]
        metrics = {k: float(v) for k, v in best_row.items() if k.startswith("val_") and v is not None}
        held_out = evaluate(model, self.store)  # its recon_mse and kl repeat val_recon and val_kl
        metrics["val_windows"] = held_out.pop("windows")
        metrics |= {k: v for k, v in held_out.items() if k not in ("recon_mse", "kl")}
        if self.fk is not None:
            metrics |= reach_goal_error(model, self.store, self.fk)
        return metrics

    def _write_model(self, model: BetaVAE, state: _State, metrics: dict[str, float]) -> None:
        from .registry import render_model_card

        d = self.work_dir
        save_tensors_atomic(d / WEIGHTS, model.state_dict(), {"format": CONFIG_FORMAT, "model_id": self.model_id})
        config = model_config_dict(self.model_id, self.name, self.recipe, self.dims, self.store)
        write_json_atomic(d / CONFIG, config)
        training = {
            "model_id": self.model_id,
            "name": self.name,
            "dataset": self.dataset,
            "seed": self.seed,
            "epochs_run": state.epoch,
            "epochs_max": self.recipe.train.epochs,
            "best_epoch": state.best_epoch,
            "stopped_early": state.stopped,
            "steps": state.global_step,
            "final_metrics": {k: _finite(v) for k, v in metrics.items()},
            "package_version": __version__,
            "torch_version": torch.__version__,
            "threads": self.recipe.train.threads,
            "wall_time_s": state.wall_s,
            "sessions": state.sessions,
            "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        }
        write_json_atomic(d / TRAINING, training)
        write_metrics(d / METRICS, state.history)
        write_text_atomic(d / CARD, render_model_card(config, training))

    def _publish_dir(self, emit: EventHook, *, resumed: bool) -> TrainResult:
        if self.final_dir.exists():
            shutil.rmtree(self.final_dir)
        os.replace(self.work_dir, self.final_dir)
        metrics = _read_metrics(self.final_dir)
        result = TrainResult(self.model_id, self.final_dir, metrics, _read_epochs(self.final_dir), resumed=resumed)
        emit("done", {"model_id": self.model_id, "path": str(self.final_dir), "metrics": metrics})
        return result


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _read_json(path: Path) -> dict[str, Any]:
    return dict(json.loads(path.read_text()))


def _read_metrics(d: Path) -> dict[str, float]:
    return dict(_read_json(d / TRAINING)["final_metrics"])


def _read_epochs(d: Path) -> int:
    return int(_read_json(d / TRAINING)["epochs_run"])


def model_config_dict(mid: str, name: str, recipe: Recipe, dims: ModelDims, store: WindowStore) -> dict[str, Any]:
    """``config.json``: architecture, window spec, feature names, normalisation statistics, drive slot."""
    layout = recipe.window.layout
    return {
        "format": CONFIG_FORMAT,
        "model_id": mid,
        "name": name,
        "robot": recipe.window.robot,
        "recipe": recipe.to_dict(),
        "dims": dims.to_dict(),
        "features": {
            "input": list(store.info["input_features"]),
            "target": list(store.info["target_features"]),
            "action": layout.element_names([recipe.window.action]),
            "contact": layout.element_names([recipe.window.contact]) if recipe.window.contact else [],
        },
        "stats": {k: getattr(store, k).astype(float).tolist()
                  for k in ("x_mean", "x_std", "y_mean", "y_std", "a_mean", "a_std")},
        "constant_columns": list(store.info["stats"]["constant_columns"]),
        "drive": None,
    }


def write_metrics(path: Path, history: list[dict[str, Any]]) -> None:
    """Per-epoch metrics as parquet (written through a temporary file)."""
    columns: dict[str, pa.Array] = {"epoch": pa.array([int(r["epoch"]) for r in history], pa.int32())}
    for c in METRIC_COLUMNS:
        columns[c] = pa.array([r.get(c) for r in history], pa.float64())
    with atomic_file(path) as tmp:
        pq.write_table(pa.table(columns), tmp)


def train_dataset(dataset: str | Path, recipe: Recipe, seed: int, *, root: str | Path = "models",
                  name: str | None = None, resume: bool = False, fresh: bool = False,
                  cache_root: str | Path | None = None, fk: ForwardKinematics | None = None,
                  on_event: EventHook | None = None,
                  store_progress: Callable[[int], None] | None = None) -> TrainResult:
    """Open ``dataset``, build or reuse its window store and train.

    Window stores are cached under ``cache_root`` (default ``<root>/.windows``).
    """
    ds = Dataset(dataset)
    if recipe.window.robot != ds.layout.robot:
        raise OscError(f"preset {recipe.preset} is for the {recipe.window.robot} robot, but {dataset} holds "
                       f"{ds.layout.robot} data")
    store = window_store_for(ds, recipe.window, Path(cache_root) if cache_root else Path(root) / ".windows",
                             store_progress)
    return Trainer(store, recipe, seed, root=root, name=name, fk=fk).run(resume=resume, fresh=fresh,
                                                                          on_event=on_event)
