"""Loading a registry model for use: the network in eval mode (weights without pickle), its config,
recipe and normalisation statistics, and a batch-1 planning step."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file

from ..errors import FormatError
from ..windows import WindowSpec
from .config import Recipe
from .files import CONFIG_FORMAT, WEIGHTS, DriveSlot, ModelConfigJSON, NormStats, TrainingJSON, read_training
from .registry import resolve
from .vae import BetaVAE, ModelDims


@dataclass
class Normaliser:
    """The training-split statistics a model was trained with (float32 numpy arrays)."""

    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray
    a_mean: np.ndarray
    a_std: np.ndarray

    @classmethod
    def from_config(cls, stats: NormStats) -> Normaliser:
        """From ``config.json``'s ``stats``."""
        return cls(**{k: np.asarray(stats[k], dtype=np.float32) for k in
                      ("x_mean", "x_std", "y_mean", "y_std", "a_mean", "a_std")})

    def x(self, x: np.ndarray) -> np.ndarray:
        """Normalise encoder windows ``(…, N, Fin)``."""
        return (np.asarray(x, dtype=np.float32) - self.x_mean) / self.x_std

    def a(self, a: np.ndarray) -> np.ndarray:
        """Normalise actions ``(…, A)``."""
        return (np.asarray(a, dtype=np.float32) - self.a_mean) / self.a_std

    def y_inverse(self, y: np.ndarray) -> np.ndarray:
        """Denormalise decoder outputs ``(…, M+1, Ftgt)``."""
        return np.asarray(y, dtype=np.float32) * self.y_std + self.y_mean


@dataclass
class LoadedModel:
    """A registry model ready to use: the network in eval mode, its config and statistics."""

    model: BetaVAE
    config: ModelConfigJSON
    recipe: Recipe
    stats: Normaliser
    path: Path
    model_id: str

    @property
    def spec(self) -> WindowSpec:
        """The window spec the model reads."""
        return self.recipe.window

    @property
    def drive(self) -> DriveSlot | None:
        """The drive-dimension analysis stored with the model, if any."""
        return self.config.get("drive")

    @property
    def training(self) -> TrainingJSON:
        """The model's ``training.json``: its dataset, seed, epochs and final metrics."""
        return read_training(self.path)

    def planner(self) -> PlanStep:
        """A batch-1 closed-loop step function (see :class:`PlanStep`)."""
        return PlanStep(self)


class PlanStep:
    """One closed-loop planning step at batch 1: normalise, encode, overwrite drive dims, decode, denormalise.

    Statistics are held as tensors so a call allocates little; inputs are a raw Eq. 1 window
    ``(N, Fin)`` (already in the control frame) and a raw action ``(A,)``.
    """

    def __init__(self, loaded: LoadedModel) -> None:
        s = loaded.stats
        self.model = loaded.model
        t = {k: torch.from_numpy(getattr(s, k)) for k in ("x_mean", "x_std", "y_mean", "y_std", "a_mean", "a_std")}
        self.x_mean, self.x_inv = t["x_mean"], 1.0 / t["x_std"]
        self.a_mean, self.a_inv = t["a_mean"], 1.0 / t["a_std"]
        self.y_mean, self.y_std = t["y_mean"], t["y_std"]

    @torch.inference_mode()
    def __call__(self, window: np.ndarray, action: np.ndarray,
                 drive: dict[int, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(denormalised X̂_k^+ ``(M+1, Ftgt)``, z as decoded ``(latent,)``)."""
        x = (torch.from_numpy(window) - self.x_mean) * self.x_inv
        a = (torch.from_numpy(action) - self.a_mean) * self.a_inv
        mu, _ = self.model.encode(x.reshape(1, -1))
        if drive:
            for d, v in drive.items():
                mu[0, d] = v
        y = self.model.decode(mu, a.reshape(1, -1))[0] * self.y_std + self.y_mean
        return y.numpy(), mu[0].numpy()


def load(path_or_id: str | Path, root: str | Path = "models") -> LoadedModel:
    """Load a model by directory path or (prefix of) model id under ``root``, without pickle, in eval mode."""
    entry = resolve(path_or_id, root)
    config = entry.config
    if config.get("format") != CONFIG_FORMAT:
        raise FormatError(f"{entry.path}: unknown model format {config.get('format')!r}")
    recipe = Recipe.from_dict(config["recipe"])
    dims = ModelDims(**config["dims"])
    model = BetaVAE(recipe.model, dims)
    state = load_file(str(entry.path / WEIGHTS))
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise FormatError(f"{entry.path}: weights do not match the architecture ({str(exc).splitlines()[0]})") from None
    model.eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return LoadedModel(model, config, recipe, Normaliser.from_config(config["stats"]), entry.path, entry.model_id)

