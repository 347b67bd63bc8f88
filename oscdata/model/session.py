"""One training session: build (or restore) the network, run the remaining epochs with a checkpoint
after each, stop early or on request, and evaluate the best epoch's weights.

Everything runs under :func:`.optimise.deterministic`, so a session continued from a checkpoint
performs exactly the updates the uninterrupted run would have. Where the run directory lives and
what becomes of it is :class:`.train.Trainer`'s business.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import OscError
from ..windows import Split, WindowStore
from .checkpoint import TrainingState, restore_run, save_run
from .config import Recipe
from .evaluate import ForwardKinematics, final_metrics, validation_losses
from .optimise import (
    build_model,
    deterministic,
    epoch_order,
    kl_weight,
    learning_rate,
    noise_generator,
    steps_per_epoch,
    train_step,
)
from .outputs import write_metrics


class EventKind(StrEnum):
    """What a training event reports."""

    #: the session starts (or resumes): sizes of the run
    START = "start"
    #: one optimiser step finished
    STEP = "step"
    #: one epoch finished: its metrics row
    EPOCH = "epoch"
    #: training is over; the best weights are being evaluated
    EVALUATE = "evaluate"
    #: the model is in its final directory
    DONE = "done"


#: one event: (kind, details)
EventHook = Callable[[EventKind, dict[str, Any]], None]


class TrainingInterrupted(OscError):
    """Training stopped by SIGINT/SIGTERM after saving a checkpoint; resume with ``resume=True``."""


def training_splits(store: WindowStore, val_max_windows: int | None) -> tuple[np.ndarray, np.ndarray]:
    """The training anchors and (an even subsample of at most ``val_max_windows`` of) the validation anchors."""
    train, val = store.split(Split.TRAIN), store.split(Split.VAL)
    if len(val) == 0:
        raise OscError("no validation windows: the dataset needs at least two episodes long enough for a "
                       "window (one is held out)")
    if val_max_windows is not None and len(val) > val_max_windows:
        val = val[np.unique(np.linspace(0, len(val) - 1, val_max_windows).round().astype(np.int64))]
    return train, val


class TrainingSession:
    """Trains the model ``model_id`` (``recipe``, ``seed``) on ``store`` in the run directory ``run_dir``,
    checkpointing into ``checkpoint_dir``; ``interrupted`` says when to stop at the next step."""

    def __init__(self, store: WindowStore, recipe: Recipe, seed: int, model_id: str, *, run_dir: Path,
                 checkpoint_dir: Path, emit: EventHook, interrupted: Callable[[], bool],
                 fk: ForwardKinematics | None = None) -> None:
        self.store, self.recipe, self.seed, self.model_id = store, recipe, seed, model_id
        self.run_dir, self.checkpoint_dir, self.emit, self.interrupted, self.fk = (
            run_dir, checkpoint_dir, emit, interrupted, fk)
        self.state = TrainingState()
        self.resumed = False

    def run(self) -> dict[str, float]:
        """Train to the end (or raise :class:`TrainingInterrupted`), leaving the best epoch's weights in
        :attr:`model`; returns their held-out metrics."""
        t = self.recipe.train
        with deterministic(t.threads):
            self.model, self.opt = build_model(self.recipe, self.seed)
            self.noise = noise_generator(self.seed)
            restored = restore_run(self.checkpoint_dir, self.model_id, self.model, self.opt, self.noise)
            state, self.best = restored if restored else (TrainingState(), None)
            self.state, self.resumed = state, restored is not None
            state.sessions += 1
            self._session_start, self._wall_before = time.perf_counter(), state.wall_s
            train, val = training_splits(self.store, t.val_max_windows)
            steps = steps_per_epoch(t, len(train))
            total = steps * t.epochs
            self.emit(EventKind.START, {
                "model_id": self.model_id, "epochs": t.epochs, "steps_per_epoch": steps, "total_steps": total,
                "done_steps": state.global_step, "resumed": self.resumed, "epoch": state.epoch,
                "train_windows": len(train), "val_windows": len(val), "path": str(self.run_dir)})
            params = list(self.model.parameters())
            while not state.stopped and state.epoch < t.epochs:
                self._steps(params, train, steps, total)
                self._end_epoch(val, steps, total)
            assert self.best is not None and state.best_epoch is not None
            self.model.load_state_dict(self.best)
            self.emit(EventKind.EVALUATE, {})
            metrics = final_metrics(self.model, self.store, state.history[state.best_epoch - 1], self.fk)
            self._clock()
        return metrics

    def _clock(self) -> None:
        """Record the wall time of the run so far (all sessions)."""
        self.state.wall_s = self._wall_before + time.perf_counter() - self._session_start

    def _steps(self, params: list[torch.nn.Parameter], train: np.ndarray, steps: int, total: int) -> None:
        """The remaining optimiser steps of the current epoch (checkpointing and raising when interrupted)."""
        t, state, model, opt = self.recipe.train, self.state, self.model, self.opt
        epoch = state.epoch
        order = epoch_order(train, self.seed, epoch, t.samples_per_epoch)
        model.train()
        for step in range(state.step, steps):
            chunk = np.sort(order[step * t.batch_size:(step + 1) * t.batch_size])
            b = self.store.gather(chunk)
            contact = torch.from_numpy(b.contact) if model.has_predictor else None
            lr = learning_rate(t, state.global_step, total)
            beta = kl_weight(t, epoch, step, steps)
            for g in opt.param_groups:
                g["lr"] = lr
            terms = train_step(model, opt, params, torch.from_numpy(b.x), torch.from_numpy(b.action),
                               torch.from_numpy(b.y), contact, beta=beta, gamma=t.gamma, grad_clip=t.grad_clip,
                               generator=self.noise)
            if not math.isfinite(terms["loss"]):
                raise OscError(f"training diverged: the loss is {terms['loss']} in epoch {epoch + 1} at step "
                               f"{step + 1}; lower the learning rate or beta")
            for k, v in terms.items():
                state.partial[k] = state.partial.get(k, 0.0) + v * len(chunk)
            state.partial["n"] = state.partial.get("n", 0.0) + len(chunk)
            state.step, state.global_step = step + 1, state.global_step + 1
            self.emit(EventKind.STEP, {"epoch": epoch, "step": step + 1, "loss": terms["loss"]})
            if self.interrupted() and state.step < steps:
                self._clock()
                self._save()
                raise TrainingInterrupted(
                    f"interrupted in epoch {epoch + 1} at step {state.step}/{steps}; checkpoint saved in "
                    f"{self.run_dir} — run the same command with --resume to continue")

    def _end_epoch(self, val: np.ndarray, steps: int, total: int) -> None:
        """Validate, keep the best weights, decide on early stopping, write the metrics and checkpoint."""
        t, state, model = self.recipe.train, self.state, self.model
        epoch = state.epoch
        val_terms = validation_losses(model, self.store, val, beta=t.beta, gamma=t.gamma)
        n = state.partial.pop("n", 1.0)
        row: dict[str, Any] = {"epoch": epoch + 1, "beta": kl_weight(t, epoch, steps, steps),
                               "lr": learning_rate(t, state.global_step, total)}
        for k in ("loss", "recon", "kl", "bce"):
            row[f"train_{k}"] = state.partial[k] / n if k in state.partial else None
            row[f"val_{k}"] = val_terms.get(k)
        improved = state.best_val is None or row["val_loss"] < state.best_val - t.min_delta * abs(state.best_val)
        if improved:
            state.best_val, state.best_epoch, state.bad_epochs = row["val_loss"], epoch + 1, 0
            self.best = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            state.bad_epochs += 1
            state.stopped = state.bad_epochs >= t.patience
        self._clock()
        row["wall_s"] = state.wall_s
        state.history.append(row)
        state.epoch, state.step, state.partial = epoch + 1, 0, {}
        write_metrics(self.run_dir, state.history)
        self._save()
        self.emit(EventKind.EPOCH, dict(row, improved=improved, stopped=state.stopped, epochs=t.epochs))
        if self.interrupted() and not state.stopped and state.epoch < t.epochs:
            raise TrainingInterrupted(
                f"interrupted after epoch {state.epoch}; checkpoint saved in {self.run_dir} — run the same "
                "command with --resume to continue")

    def _save(self) -> None:
        save_run(self.checkpoint_dir, self.model_id, self.model, self.opt, self.noise, self.best, self.state)
