"""What a model directory holds: its file names, the shape of its JSON files, and reading them.

``<root>/<name>/<model-id>/`` holds ``model.safetensors`` (the weights), ``config.json``
(:class:`ModelConfigJSON`: architecture, window spec, feature names, normalisation statistics,
drive analysis), ``training.json`` (:class:`TrainingJSON`: lineage and final metrics),
``metrics.parquet`` (per epoch) and ``README.md`` (a Hugging Face model card). The same files are
the Hugging Face model-repo layout.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TypedDict, cast

from ..errors import FormatError
from ..windows import DatasetRef, NormStats, WindowStore
from .config import Recipe, RecipeDict
from .vae import ModelDims, ModelDimsDict

#: Format tag of ``config.json``.
CONFIG_FORMAT = "oscdata-model-v1"

WEIGHTS = "model.safetensors"
CONFIG = "config.json"
TRAINING = "training.json"
METRICS = "metrics.parquet"
CARD = "README.md"
#: Files of a model directory, in the order they are listed and uploaded.
MODEL_FILES = (CARD, CONFIG, WEIGHTS, TRAINING, METRICS)
#: Where an unfinished run keeps its checkpoint, inside its ``.<model-id>.partial`` directory.
CHECKPOINT_DIR = "checkpoint"


class FeatureNames(TypedDict):
    """Per-column names of what the network reads and predicts."""

    input: list[str]
    target: list[str]
    action: list[str]
    contact: list[str]


class DriveSlot(TypedDict, total=False):
    """The drive analysis stored with a model (written by :mod:`oscdata.drive`; the card schema
    requires ``dim`` or ``dims``)."""

    dim: int
    dims: list[int]
    frequency_hz: float
    period_s: float
    amplitude: float
    center: float
    secondary_dim: int
    secondary_lag_deg: float
    secondary_sign: int
    power_at_gait: list[float]
    sample_rate_hz: float


class ModelConfigJSON(TypedDict):
    """``config.json``: everything needed to rebuild and feed the network."""

    format: str
    model_id: str
    name: str
    robot: str
    recipe: RecipeDict
    dims: ModelDimsDict
    features: FeatureNames
    stats: NormStats
    #: input feature names with zero variance in the training split (not rescaled)
    constant_columns: list[str]
    #: ``None`` until the drive analysis has been run
    drive: DriveSlot | None


class TrainingJSON(TypedDict):
    """``training.json``: where a model came from, how training went, and its held-out metrics."""

    model_id: str
    name: str
    dataset: DatasetRef
    seed: int
    epochs_run: int
    epochs_max: int
    best_epoch: int | None
    stopped_early: bool
    steps: int
    #: ``None`` for a metric that was not finite
    final_metrics: dict[str, float | None]
    package_version: str
    torch_version: str
    threads: int
    wall_time_s: float
    sessions: int
    #: UTC, ISO 8601, to the second
    finished: str


def config_record(model_id: str, name: str, recipe: Recipe, dims: ModelDims, store: WindowStore) -> ModelConfigJSON:
    """The ``config.json`` of a model trained under ``recipe`` on ``store`` (drive slot empty)."""
    layout = recipe.window.layout
    info = store.info
    return {
        "format": CONFIG_FORMAT,
        "model_id": model_id,
        "name": name,
        "robot": recipe.window.robot,
        "recipe": recipe.to_dict(),
        "dims": dims.to_dict(),
        "features": {
            "input": list(info["input_features"]),
            "target": list(info["target_features"]),
            "action": layout.element_names([recipe.window.action]),
            "contact": layout.element_names([recipe.window.contact]) if recipe.window.contact else [],
        },
        "stats": {
            "x_mean": store.x_mean.astype(float).tolist(), "x_std": store.x_std.astype(float).tolist(),
            "y_mean": store.y_mean.astype(float).tolist(), "y_std": store.y_std.astype(float).tolist(),
            "a_mean": store.a_mean.astype(float).tolist(), "a_std": store.a_std.astype(float).tolist(),
        },
        "constant_columns": list(info["stats"]["constant_columns"]),
        "drive": None,
    }


def _read(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except FileNotFoundError:
        raise FormatError(f"{path.parent}: not a model directory (no {path.name})") from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None


def read_config(directory: Path) -> ModelConfigJSON:
    """The ``config.json`` of a model directory."""
    return cast(ModelConfigJSON, _read(directory / CONFIG))


def read_training(directory: Path) -> TrainingJSON:
    """The ``training.json`` of a model directory (or of a finished run's partial directory)."""
    return cast(TrainingJSON, _read(directory / TRAINING))


def is_model_dir(path: Path) -> bool:
    """Whether ``path`` is a finished model directory."""
    return path.is_dir() and all((path / f).is_file() for f in (CONFIG, WEIGHTS, TRAINING))
