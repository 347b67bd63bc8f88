"""A model's training data: the window store of a dataset (built once per dataset content and window
spec, then reused), and training straight from a dataset directory."""

from __future__ import annotations

import hashlib
from pathlib import Path

from ..errors import OscError
from ..io.dataset import Dataset
from ..progress import Progress
from ..windows import WindowSpec, WindowStore, build_store
from ..windows.store import INFO, STORE_FORMAT
from .config import Recipe, canonical_json
from .evaluate import ForwardKinematics
from .train import EventHook, Trainer, TrainResult


def store_key(dataset_hash: str, spec: WindowSpec) -> str:
    """Cache key of the window store of ``dataset_hash`` under ``spec``."""
    text = canonical_json({"dataset": dataset_hash, "spec": spec.to_dict(), "format": STORE_FORMAT})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def window_store_for(dataset: Dataset, spec: WindowSpec, cache_root: str | Path,
                     progress: Progress | None = None) -> WindowStore:
    """The window store of ``dataset`` under ``spec``, built once into ``cache_root`` and reused after.

    The build is atomic: if it fails or is interrupted, nothing is left in ``cache_root``.
    """
    if spec.robot != dataset.layout.robot:
        raise OscError(f"window spec is for robot {spec.robot}, but dataset {dataset.root} holds "
                       f"{dataset.layout.robot} data")
    path = Path(cache_root) / store_key(dataset.content_hash, spec)
    if (path / INFO).is_file():
        return WindowStore.open(path)
    lengths = [int(e["length"]) for e in dataset.manifest["episodes"]]
    return build_store(dataset.episodes(), lengths, spec, path, progress=progress,
                       dataset={"name": dataset.name, "content_hash": dataset.content_hash,
                                "path": str(dataset.root)})


def train_dataset(dataset: str | Path, recipe: Recipe, seed: int, *, root: str | Path = "models",
                  name: str | None = None, resume: bool = False, fresh: bool = False,
                  cache_root: str | Path | None = None, fk: ForwardKinematics | None = None,
                  on_event: EventHook | None = None, store_progress: Progress | None = None) -> TrainResult:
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
