"""Training checkpoints without pickle: tensors (weights, optimiser moments, RNG state) in safetensors, scalars in JSON.

A checkpoint directory holds ``state.json`` and the ``tensors-<n>.safetensors`` file it names.
Saving writes the new tensor file, then replaces ``state.json`` atomically, then removes the old
tensor file, so a process killed at any point leaves a complete checkpoint behind.
:func:`save_run` and :func:`restore_run` checkpoint a whole training run: network, optimiser,
noise generator, best weights so far and :class:`TrainingState`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from ..errors import FormatError, OscError
from ..io.atomic import atomic_file, write_json_atomic

STATE = "state.json"
FORMAT = "oscdata-checkpoint-v1"


@dataclass
class Checkpoint:
    """A loaded checkpoint: named tensors and the JSON scalars saved with them."""

    tensors: dict[str, torch.Tensor]
    scalars: dict[str, Any]

    def group(self, prefix: str) -> dict[str, torch.Tensor]:
        """The tensors saved under ``prefix.`` with the prefix removed."""
        p = prefix + "."
        return {k[len(p):]: v for k, v in self.tensors.items() if k.startswith(p)}


def save_tensors_atomic(path: Path, tensors: dict[str, torch.Tensor], metadata: dict[str, Any] | None = None) -> None:
    """Write a safetensors file through a temporary file and a rename.

    ``metadata`` is stored as one canonical JSON string under the key ``oscdata``: safetensors
    writes several metadata keys in hash-map order, which would make identical weights differ
    byte for byte.
    """
    meta = {"oscdata": json.dumps(metadata, sort_keys=True, separators=(",", ":"))} if metadata else None
    with atomic_file(path) as tmp:
        save_file({k: v.detach().contiguous() for k, v in tensors.items()}, str(tmp), metadata=meta)


def optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """An optimiser's state split into tensors (``state.<param>.<key>``) and JSON-able rest."""
    sd = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    plain: dict[str, dict[str, Any]] = {}
    for index, entry in sd["state"].items():
        for key, value in entry.items():
            if isinstance(value, torch.Tensor):
                tensors[f"state.{index}.{key}"] = value.clone()
            else:
                plain.setdefault(str(index), {})[key] = value
    groups = [{k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()} for g in sd["param_groups"]]
    return tensors, {"param_groups": groups, "state_scalars": plain}


def restore_optimizer(optimizer: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], rest: dict[str, Any]) -> None:
    """Inverse of :func:`optimizer_tensors`."""
    state: dict[int, dict[str, Any]] = {}
    for name, value in tensors.items():
        _, index, key = name.split(".", 2)
        state.setdefault(int(index), {})[key] = value
    for index, entries in rest["state_scalars"].items():
        state.setdefault(int(index), {}).update(entries)
    groups = [{k: (tuple(v) if k == "betas" else v) for k, v in g.items()} for g in rest["param_groups"]]
    optimizer.load_state_dict({"state": state, "param_groups": groups})


def save_checkpoint(directory: Path, tensors: dict[str, torch.Tensor], scalars: dict[str, Any]) -> None:
    """Save a checkpoint (see the module docstring); ``scalars`` must be JSON-serialisable."""
    directory.mkdir(parents=True, exist_ok=True)
    previous = load_state(directory)
    serial = int(previous["serial"]) + 1 if previous else 0
    name = f"tensors-{serial:06d}.safetensors"
    save_tensors_atomic(directory / name, tensors, {"format": FORMAT})
    write_json_atomic(directory / STATE, {**scalars, "format": FORMAT, "serial": serial, "tensors": name})
    for old in directory.glob("tensors-*.safetensors"):
        if old.name != name:
            old.unlink()


def load_state(directory: Path) -> dict[str, Any] | None:
    """The scalars of the checkpoint in ``directory``, or ``None`` when there is none."""
    path = directory / STATE
    if not path.is_file():
        return None
    try:
        state = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: damaged checkpoint ({exc})") from None
    if state.get("format") != FORMAT:
        raise FormatError(f"{path}: not an oscdata checkpoint")
    return state


def load_checkpoint(directory: Path) -> Checkpoint | None:
    """The checkpoint in ``directory``, or ``None`` when there is none."""
    state = load_state(directory)
    if state is None:
        return None
    path = directory / state["tensors"]
    if not path.is_file():
        raise FormatError(f"{directory}: checkpoint names {state['tensors']}, which is missing")
    return Checkpoint(load_file(str(path)), state)


@dataclass
class TrainingState:
    """Where a training run is, saved with every checkpoint (plain JSON data)."""

    #: epochs completed
    epoch: int = 0
    #: steps completed in the current epoch
    step: int = 0
    global_step: int = 0
    best_val: float | None = None
    best_epoch: int | None = None
    #: epochs since the validation loss last improved
    bad_epochs: int = 0
    #: early stopping triggered
    stopped: bool = False
    wall_s: float = 0.0
    #: processes that have worked on the run (1 + resumes)
    sessions: int = 0
    #: one row per completed epoch (the columns of ``metrics.parquet``)
    history: list[dict[str, Any]] = field(default_factory=list)
    #: loss sums over the current epoch's steps so far, and their window count ``n``
    partial: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain data."""
        return dict(self.__dict__)


def save_run(directory: Path, model_id: str, model: torch.nn.Module, opt: torch.optim.Optimizer,
             noise: torch.Generator, best: dict[str, torch.Tensor] | None, state: TrainingState) -> None:
    """Checkpoint a training run of ``model_id`` into ``directory``."""
    opt_tensors, opt_rest = optimizer_tensors(opt)
    tensors = {f"model.{k}": v.clone() for k, v in model.state_dict().items()}
    tensors |= {f"optim.{k}": v for k, v in opt_tensors.items()}
    if best is not None:
        tensors |= {f"best.{k}": v for k, v in best.items()}
    tensors["rng.noise"] = noise.get_state()
    save_checkpoint(directory, tensors, {"model_id": model_id, "state": state.to_dict(), "optimizer": opt_rest})


def restore_run(directory: Path, model_id: str, model: torch.nn.Module, opt: torch.optim.Optimizer,
                noise: torch.Generator) -> tuple[TrainingState, dict[str, torch.Tensor] | None] | None:
    """Load the checkpoint of a run of ``model_id`` from ``directory`` into ``model``, ``opt`` and
    ``noise``; returns its state and best weights, or ``None`` when there is no checkpoint."""
    ck = load_checkpoint(directory)
    if ck is None:
        return None
    if ck.scalars.get("model_id") != model_id:
        raise OscError(f"{directory.parent}: checkpoint belongs to another model")
    model.load_state_dict(ck.group("model"))
    restore_optimizer(opt, ck.group("optim"), ck.scalars["optimizer"])
    noise.set_state(ck.tensors["rng.noise"])
    best = ck.group("best") or None
    return TrainingState(**ck.scalars["state"]), best
