"""Deterministic, resumable β-VAE training on a window store, into the model registry's layout.

Determinism on CPU: a fixed torch thread count (recorded in the recipe),
``torch.use_deterministic_algorithms(True)``, weights initialised from ``torch.manual_seed(seed)``
in a forked RNG, sampling noise ε from an explicit ``torch.Generator`` (its state checkpointed),
and the training windows of epoch e shuffled by ``numpy.random.default_rng([seed, e])``
(:mod:`.optimise`). A run checkpoints after every epoch (and, on SIGINT/SIGTERM, after the
current step), so a run that is killed and resumed performs exactly the same sequence of updates
as one that was not (:mod:`.session`).

A run lives in ``<root>/<name>/.<model-id>.partial/`` until it finishes; then the model files are
written there and the directory is renamed to ``<root>/<name>/<model-id>/``.
"""

from __future__ import annotations

import fcntl
import math
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType

import torch

from .. import __version__
from ..errors import OscError
from ..windows import DatasetRef, WindowStore
from .config import Recipe, model_id
from .evaluate import ForwardKinematics
from .files import CHECKPOINT_DIR, TRAINING, TrainingJSON, config_record, read_training
from .outputs import write_model
from .session import EventHook, EventKind, TrainingInterrupted, TrainingSession

__all__ = ["EventHook", "EventKind", "TrainResult", "Trainer", "TrainingInterrupted"]

#: the signals that stop a run after the current step, with a checkpoint
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class TrainResult:
    """What :meth:`Trainer.run` produced."""

    model_id: str
    path: Path
    metrics: dict[str, float | None]
    epochs_run: int
    already_trained: bool = False
    resumed: bool = False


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


class Trainer:
    """Trains one model (one recipe, one seed) on a window store into the model registry layout."""

    def __init__(self, store: WindowStore, recipe: Recipe, seed: int, *, root: str | Path = "models",
                 name: str | None = None, fk: ForwardKinematics | None = None) -> None:
        recipe.validate()
        if store.spec != recipe.window:
            raise OscError("the window store was built with a different window spec than the recipe's")
        self.store, self.recipe, self.seed, self.fk = store, recipe, int(seed), fk
        self.dataset: DatasetRef = {**store.info["dataset"]}
        self.model_id = model_id(self.dataset["content_hash"], recipe, self.seed)
        self.name = name or recipe.preset
        if not self.name or "/" in self.name or self.name.startswith("."):
            raise OscError(f"model name {self.name!r} must be a plain directory name")
        self.final_dir = Path(root) / self.name / self.model_id
        self.work_dir = Path(root) / self.name / f".{self.model_id}.partial"
        self._interrupted = False

    def run(self, *, resume: bool = False, fresh: bool = False, on_event: EventHook | None = None) -> TrainResult:
        """Train (or continue training) and write the finished model; see the module docstring.

        ``resume`` continues an interrupted run of the same model (same dataset, recipe and seed);
        without it an interrupted run is an error unless ``fresh`` discards it. Raises
        :class:`TrainingInterrupted` after SIGINT/SIGTERM; the signal handlers found are restored.
        """
        emit = on_event or (lambda kind, info: None)
        self.final_dir.parent.mkdir(parents=True, exist_ok=True)
        with _exclusive(self.final_dir.parent / f".{self.model_id}.lock", self.model_id):
            if (self.final_dir / TRAINING).is_file():
                return TrainResult(self.model_id, self.final_dir, read_training(self.final_dir)["final_metrics"], 0,
                                   already_trained=True)
            if self.work_dir.exists() and not resume:
                if not fresh:
                    raise OscError(f"an interrupted run of model {self.model_id} exists in {self.work_dir}; "
                                   "pass --resume to continue it or --fresh to start over")
                shutil.rmtree(self.work_dir)
            if (self.work_dir / TRAINING).is_file() and not (self.work_dir / CHECKPOINT_DIR).exists():
                return self._publish_dir(emit, resumed=True)  # written, killed before the rename
            self.work_dir.mkdir(parents=True, exist_ok=True)
            with self._stop_signals_caught():
                return self._train(emit)

    @contextmanager
    def _stop_signals_caught(self) -> Iterator[None]:
        """While training, SIGINT and SIGTERM only set a flag the session polls after every step; the
        handlers that were installed before (whatever they were) are put back afterwards."""
        if threading.current_thread() is not threading.main_thread():
            yield  # only the main thread may set handlers
            return
        previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS}
        try:
            for sig in STOP_SIGNALS:
                signal.signal(sig, self._on_signal)
            yield
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self._interrupted = True

    def _train(self, emit: EventHook) -> TrainResult:
        session = TrainingSession(self.store, self.recipe, self.seed, self.model_id, run_dir=self.work_dir,
                                  checkpoint_dir=self.work_dir / CHECKPOINT_DIR, emit=emit,
                                  interrupted=lambda: self._interrupted, fk=self.fk)
        metrics = session.run()
        config = config_record(self.model_id, self.name, self.recipe, session.model.dims, self.store)
        write_model(self.work_dir, session.model, config, self._training_record(session, metrics),
                    session.state.history)
        shutil.rmtree(self.work_dir / CHECKPOINT_DIR)
        return self._publish_dir(emit, resumed=session.resumed)

    def _training_record(self, session: TrainingSession, metrics: dict[str, float]) -> TrainingJSON:
        state = session.state
        return {
            "model_id": self.model_id,
            "name": self.name,
            "dataset": self.dataset,
            "seed": self.seed,
            "epochs_run": state.epoch,
            "epochs_max": self.recipe.train.epochs,
            "best_epoch": state.best_epoch,
            "stopped_early": state.stopped,
            "steps": state.global_step,
            "final_metrics": {k: (float(v) if math.isfinite(v) else None) for k, v in metrics.items()},
            "package_version": __version__,
            "torch_version": torch.__version__,
            "threads": self.recipe.train.threads,
            "wall_time_s": state.wall_s,
            "sessions": state.sessions,
            "finished": datetime.now(UTC).isoformat(timespec="seconds"),
        }

    def _publish_dir(self, emit: EventHook, *, resumed: bool) -> TrainResult:
        if self.final_dir.exists():
            shutil.rmtree(self.final_dir)
        os.replace(self.work_dir, self.final_dir)
        training = read_training(self.final_dir)
        metrics = training["final_metrics"]
        result = TrainResult(self.model_id, self.final_dir, metrics, int(training["epochs_run"]), resumed=resumed)
        emit(EventKind.DONE, {"model_id": self.model_id, "path": str(self.final_dir), "metrics": metrics})
        return result
