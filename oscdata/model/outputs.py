"""Writing a trained model's files: weights, ``config.json``, ``training.json``, ``metrics.parquet``
and the model card, each through a temporary file and a rename."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..io.atomic import atomic_file, write_json_atomic, write_text_atomic
from .card import render_model_card
from .checkpoint import save_tensors_atomic
from .files import CARD, CONFIG, CONFIG_FORMAT, METRICS, TRAINING, WEIGHTS, ModelConfigJSON, TrainingJSON
from .vae import BetaVAE

#: per-epoch columns of ``metrics.parquet`` after ``epoch``
METRIC_COLUMNS = ("train_loss", "train_recon", "train_kl", "train_bce", "val_loss", "val_recon", "val_kl",
                  "val_bce", "beta", "lr", "wall_s")


def write_metrics(directory: Path, history: list[dict[str, Any]]) -> None:
    """Per-epoch metrics as ``directory/metrics.parquet`` (written through a temporary file)."""
    columns: dict[str, pa.Array] = {"epoch": pa.array([int(r["epoch"]) for r in history], pa.int32())}
    for c in METRIC_COLUMNS:
        columns[c] = pa.array([r.get(c) for r in history], pa.float64())
    with atomic_file(directory / METRICS) as tmp:
        pq.write_table(pa.table(columns), tmp)


def write_model(directory: Path, model: BetaVAE, config: ModelConfigJSON, training: TrainingJSON,
                history: list[dict[str, Any]]) -> None:
    """Write every file of a finished model into ``directory`` (the card is checked before it is written)."""
    save_tensors_atomic(directory / WEIGHTS, model.state_dict(),
                        {"format": CONFIG_FORMAT, "model_id": config["model_id"]})
    write_json_atomic(directory / CONFIG, config)
    write_json_atomic(directory / TRAINING, training)
    write_metrics(directory, history)
    write_text_atomic(directory / CARD, render_model_card(config, training))
