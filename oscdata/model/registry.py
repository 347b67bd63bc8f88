"""The model registry: ``<root>/<name>/<model-id>/`` directories — listing, lookup by id, the drive
slot, and diffs.

What a model directory holds is described in :mod:`.files`; cards are rendered by :mod:`.card`
and published by :mod:`.publish`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, cast

from ..errors import OscError
from ..io.atomic import write_json_atomic, write_text_atomic
from .card import render_model_card
from .config import ID_LENGTH
from .files import (
    CARD,
    CONFIG,
    TRAINING,
    WEIGHTS,
    DriveSlot,
    ModelConfigJSON,
    TrainingJSON,
    is_model_dir,
    read_config,
    read_training,
)

MIN_PREFIX = 4


@dataclass
class ModelEntry:
    """One model directory of the registry."""

    path: Path

    @property
    def model_id(self) -> str:
        """The model's id (in the registry also its directory name)."""
        return str(self.config.get("model_id", self.path.name))

    @property
    def name(self) -> str:
        """The model's name (in the registry also its parent directory's)."""
        return str(self.config.get("name", self.path.parent.name))

    @cached_property
    def config(self) -> ModelConfigJSON:
        """``config.json``."""
        return read_config(self.path)

    @cached_property
    def training(self) -> TrainingJSON:
        """``training.json``."""
        return read_training(self.path)


def list_models(root: str | Path = "models") -> list[ModelEntry]:
    """Every finished model under ``root``, sorted by name, then finishing time."""
    root = Path(root)
    if not root.is_dir():
        return []
    found = [ModelEntry(p) for n in root.iterdir() if n.is_dir() and not n.name.startswith(".")
             for p in n.iterdir() if not p.name.startswith(".") and is_model_dir(p)]
    return sorted(found, key=lambda e: (e.name, str(e.training.get("finished", "")), e.model_id))


def resolve(path_or_id: str | Path, root: str | Path = "models") -> ModelEntry:
    """The model at a directory path, or with an id (or unique id prefix of ≥ 4 hex digits) under ``root``."""
    p = Path(path_or_id)
    if is_model_dir(p):
        return ModelEntry(p)
    text = str(path_or_id)
    if p.exists():
        raise OscError(f"{p}: not a model directory (needs {CONFIG}, {WEIGHTS} and {TRAINING})")
    if len(text) < MIN_PREFIX or len(text) > ID_LENGTH or any(c not in "0123456789abcdef" for c in text):
        raise OscError(f"unknown model {text!r}: neither a model directory nor a model id")
    matches = [e for e in list_models(root) if e.model_id.startswith(text)]
    if not matches:
        raise OscError(f"unknown model id {text!r} under {root} (`osc models list` shows the ids)")
    if len(matches) > 1:
        raise OscError(f"model id prefix {text!r} is ambiguous: {', '.join(e.model_id for e in matches)}")
    return matches[0]


def set_drive(path_or_id: str | Path, drive: Mapping[str, object] | None, root: str | Path = "models") -> ModelEntry:
    """Fill (or clear) a model's ``drive`` slot in ``config.json`` and re-render its card.

    ``drive`` is plain data with :class:`.files.DriveSlot`'s keys (e.g. ``DriveAnalysis.to_dict()``);
    the card schema checks it before anything is written.
    """
    entry = resolve(path_or_id, root)
    config: ModelConfigJSON = {**entry.config, "drive": None if drive is None else cast(DriveSlot, dict(drive))}
    card = render_model_card(config, entry.training)
    write_json_atomic(entry.path / CONFIG, config)
    write_text_atomic(entry.path / CARD, card)
    return ModelEntry(entry.path)


# -- comparing ------------------------------------------------------------------------------------

def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as ``a.b.c`` keys; lists are kept as values."""
    if not isinstance(d, dict):
        return {prefix: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out |= flatten(v, f"{prefix}.{k}" if prefix else str(k))
    return out


def diff_models(a: ModelEntry, b: ModelEntry) -> list[tuple[str, Any, Any]]:
    """(key, value in a, value in b) for every configuration, lineage and metric entry that differs."""
    skip = ("stats.", "features.")

    def view(e: ModelEntry) -> dict[str, Any]:
        t = {k: v for k, v in e.training.items() if k not in ("finished",)}
        return flatten({"config": {k: v for k, v in e.config.items()}, "training": t})

    va, vb = view(a), view(b)
    keys = sorted(set(va) | set(vb))
    return [(k, va.get(k), vb.get(k)) for k in keys
            if va.get(k) != vb.get(k) and not any(k.startswith("config." + s) for s in skip)]
