"""A walking model's drive analysis: found on its training data and stored with the model, once."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..control.encoding import encode_episodes
from ..drive import DriveAnalysis, analyse_drive
from ..errors import ConfigError, OscError
from ..io.dataset import Dataset
from ..layout import QUADRUPED
from ..model import LoadedModel, load, set_drive
from ..progress import Progress
from ..windows.index import split_episodes


def analyse_model_drive(loaded: LoadedModel, dataset: str | Path, *, minutes: float = 8.0,
                        progress: Progress | None = None) -> DriveAnalysis:
    """Find the drive dimension of a trained walking model from its training data.

    Encodes (μ, at the encoder rate) the windows of the dataset's training-split episodes, up to
    ``minutes`` of data, and runs :func:`~oscdata.drive.analyse_drive` on the latent trajectories.
    """
    spec = loaded.spec
    ds = Dataset(dataset)
    if ds.layout.robot != spec.robot:
        raise OscError(f"{dataset} holds {ds.layout.robot} data, the model is for the {spec.robot}")
    if not minutes > 0:
        raise ConfigError("drive analysis data", f"{minutes} min", "a positive amount")
    train, _ = split_episodes(ds.num_episodes, spec.val_fraction, spec.split_seed)
    budget = round(minutes * 60 * ds.layout.rate_hz)
    latents: list[np.ndarray] = []
    used = 0
    for i in train:
        if used >= budget:
            break
        ep = ds.episode(int(i))
        if len(ep) < spec.past_ticks + 1:
            continue
        ep = ep.slice(0, min(len(ep), budget - used + spec.past_ticks))
        used += len(ep)
        latents += encode_episodes(loaded, [ep])[0]
        if progress is not None:
            progress(len(ep))
    if not latents:
        raise OscError(f"{dataset}: no training episode is long enough for one window ({spec.past_ticks + 1} ticks)")
    return analyse_drive(latents, ds.layout.rate_hz / spec.stride)


def training_dataset(loaded: LoadedModel) -> Path | None:
    """The dataset a model was trained on, if its recorded path still exists."""
    path = loaded.training["dataset"].get("path")
    if path and (Path(path) / "manifest.json").is_file():
        return Path(path)
    return None


def ensure_drive(model: str | Path, *, root: str | Path = "models", dataset: str | Path | None = None,
                 minutes: float = 8.0, progress: Progress | None = None) -> tuple[LoadedModel, DriveAnalysis, bool]:
    """The model and its drive analysis, running and storing the analysis first if the model has none.

    Returns ``(model, analysis, analysed_now)``; ``dataset`` defaults to the model's training dataset.
    """
    loaded = load(model, root)
    if loaded.spec.robot != QUADRUPED.robot:
        raise ConfigError("walking model", f"model {loaded.model_id} for the {loaded.spec.robot}",
                          f"a model for the {QUADRUPED.robot}")
    if loaded.drive:
        return loaded, DriveAnalysis.from_dict(dict(loaded.drive)), False
    source = Path(dataset) if dataset is not None else training_dataset(loaded)
    if source is None:
        raise OscError(f"model {loaded.model_id} has no drive analysis and its training dataset is not found; "
                       "pass the dataset to analyse it on")
    analysis = analyse_model_drive(loaded, source, minutes=minutes, progress=progress)
    set_drive(loaded.path, analysis.to_dict())
    return load(loaded.path), analysis, True
