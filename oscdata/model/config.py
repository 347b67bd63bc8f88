"""Model and training configurations, the ``trot`` and ``reach`` presets, and the model id."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from enum import Enum, StrEnum
from typing import Any, TypedDict, cast

from ..errors import OscError
from ..windows import WindowSpec, WindowSpecDict
from ..windows import preset as window_preset

#: Length of a model id in hex digits.
ID_LENGTH = 12


class Activation(StrEnum):
    """The nonlinearity between the layers of the encoder, decoder and predictor MLPs."""

    ELU = "elu"
    RELU = "relu"
    TANH = "tanh"
    SILU = "silu"


ACTIVATIONS = tuple(a.value for a in Activation)


class ModelConfigDict(TypedDict):
    """A :class:`ModelConfig` as plain data."""

    latent_dim: int
    encoder_hidden: list[int]
    decoder_hidden: list[int]
    predictor_hidden: list[int] | None
    activation: str


class TrainConfigDict(TypedDict):
    """A :class:`TrainConfig` as plain data."""

    epochs: int
    batch_size: int
    lr: float
    weight_decay: float
    beta: float
    gamma: float
    kl_warmup_epochs: int
    lr_floor: float
    grad_clip: float | None
    samples_per_epoch: int | None
    val_max_windows: int | None
    patience: int
    min_delta: float
    threads: int


class RecipeDict(TypedDict):
    """A :class:`Recipe` as plain data: the ``recipe`` of ``config.json``, and what a model id hashes."""

    preset: str
    window: WindowSpecDict
    model: ModelConfigDict
    train: TrainConfigDict
    extras: dict[str, Any]


@dataclass(frozen=True)
class ModelConfig:
    """β-VAE architecture: MLP encoder → (μ, log σ²), decoder on [z ⊕ a_k], optional contact predictor."""

    latent_dim: int
    encoder_hidden: tuple[int, ...]
    decoder_hidden: tuple[int, ...]
    #: hidden sizes of the performance predictor g_pp(z); ``None`` trains without one
    predictor_hidden: tuple[int, ...] | None
    activation: Activation = Activation.ELU

    def validate(self) -> None:
        """A clear error for impossible sizes."""
        if not isinstance(self.latent_dim, int) or self.latent_dim < 1:
            raise OscError(f"model: latent dimension must be a positive integer, got {self.latent_dim!r}")
        for name in ("encoder_hidden", "decoder_hidden", "predictor_hidden"):
            sizes = getattr(self, name)
            if sizes is not None and any(not isinstance(h, int) or h < 1 for h in sizes):
                raise OscError(f"model: {name} must be positive integers, got {list(sizes)}")
        if self.activation not in ACTIVATIONS:
            raise OscError(f"model: unknown activation {self.activation!r}; choose {', '.join(ACTIVATIONS)}")


@dataclass(frozen=True)
class TrainConfig:
    """Optimiser, loss weights (Eq. 3 β, Eq. 5 γ), schedule, early stopping and determinism settings."""

    epochs: int
    batch_size: int
    lr: float
    weight_decay: float
    beta: float
    gamma: float
    #: epochs over which β rises linearly from 0 (0: no warm-up)
    kl_warmup_epochs: int = 0
    #: final learning rate as a fraction of ``lr`` (cosine decay over all steps)
    lr_floor: float = 0.05
    grad_clip: float | None = 5.0
    #: training windows drawn (without replacement) per epoch; ``None``: all of them
    samples_per_epoch: int | None = None
    #: validation windows evaluated each epoch (an even subsample of the split); ``None``: all
    val_max_windows: int | None = 20_000
    #: epochs without a relative improvement of ``min_delta`` in validation loss before stopping
    patience: int = 8
    min_delta: float = 1e-3
    #: torch intra-op threads; fixed, because float sums (and so the weights) depend on it
    threads: int = 2

    def validate(self) -> None:
        """A clear error for impossible values."""
        for name in ("epochs", "batch_size", "patience", "threads"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise OscError(f"training: {name} must be a positive integer, got {v!r}")
        for name in ("lr", "beta", "gamma", "weight_decay", "lr_floor", "min_delta"):
            if getattr(self, name) < 0:
                raise OscError(f"training: {name} must not be negative")
        if self.samples_per_epoch is not None and self.samples_per_epoch < 1:
            raise OscError("training: samples_per_epoch must be positive")


@dataclass(frozen=True)
class Recipe:
    """Everything that determines a trained model besides the data and the seed."""

    preset: str
    window: WindowSpec
    model: ModelConfig
    train: TrainConfig
    extras: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        """Check the window spec, the architecture and the training settings."""
        self.window.validate()
        self.model.validate()
        self.train.validate()
        if self.model.predictor_hidden is not None and not self.window.contact_horizon:
            raise OscError("model: a performance predictor needs contact targets (window contact horizon J > 0)")

    def to_dict(self) -> RecipeDict:
        """Plain data for ``config.json`` (lists for tuples)."""
        return {"preset": self.preset, "window": self.window.to_dict(),
                "model": cast(ModelConfigDict, _plain(asdict(self.model))),
                "train": cast(TrainConfigDict, _plain(asdict(self.train))), "extras": _plain(self.extras)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Recipe:
        """Inverse of :meth:`to_dict`."""
        try:
            model = dict(d["model"])
            for k in ("encoder_hidden", "decoder_hidden", "predictor_hidden"):
                if model.get(k) is not None:
                    model[k] = tuple(model[k])
            if model.get("activation") in ACTIVATIONS:  # anything else is reported by validate()
                model["activation"] = Activation(model["activation"])
            recipe = cls(preset=d["preset"], window=WindowSpec.from_dict(d["window"]),
                         model=ModelConfig(**_known(ModelConfig, model)),
                         train=TrainConfig(**_known(TrainConfig, d["train"])), extras=dict(d.get("extras", {})))
        except (KeyError, TypeError) as exc:
            raise OscError(f"model config: missing or bad entry ({exc})") from None
        recipe.validate()
        return recipe

    def with_overrides(self, *, epochs: int | None = None, latent_dim: int | None = None,
                       batch_size: int | None = None, lr: float | None = None, beta: float | None = None,
                       samples_per_epoch: int | None = None, threads: int | None = None) -> Recipe:
        """A copy with the given command-line overrides applied (``None`` keeps the preset's value)."""
        train = {k: v for k, v in (("epochs", epochs), ("batch_size", batch_size), ("lr", lr), ("beta", beta),
                                   ("samples_per_epoch", samples_per_epoch), ("threads", threads)) if v is not None}
        model = replace(self.model, latent_dim=latent_dim) if latent_dim is not None else self.model
        out = replace(self, model=model, train=replace(self.train, **train))
        out.validate()
        return out


def _known(cls: type, d: Mapping[str, Any]) -> Mapping[str, Any]:
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise OscError(f"model config: unknown key(s) {', '.join(unknown)} for {cls.__name__}")
    return d


def _plain(v: Any) -> Any:
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


PRESETS = ("trot", "reach")


def preset(name: str) -> Recipe:
    """The named training preset.

    ``trot``: the trot window preset (N 50, r 4, M 10, J 11), latent 8, contact predictor; sized to
    reach held-out joint-angle nMSE ≤ 0.05 within 30 minutes on 2 CPU cores on a 30-minute
    dataset (200,000 windows per epoch, batch 256). ``reach``: the reach window preset (N 1, M 0),
    latent 4, no predictor.
    """
    if name == "trot":
        recipe = Recipe(
            preset="trot", window=window_preset("trot"),
            model=ModelConfig(latent_dim=8, encoder_hidden=(256, 256), decoder_hidden=(256, 256),
                              predictor_hidden=(64,)),
            train=TrainConfig(epochs=40, batch_size=256, lr=1e-3, weight_decay=1e-4, beta=1e-3, gamma=0.5,
                              kl_warmup_epochs=3, samples_per_epoch=200_000, patience=8))
    elif name == "reach":
        recipe = Recipe(
            preset="reach", window=window_preset("reach"),
            model=ModelConfig(latent_dim=4, encoder_hidden=(128, 128), decoder_hidden=(128, 128),
                              predictor_hidden=None),
            train=TrainConfig(epochs=60, batch_size=256, lr=1e-3, weight_decay=1e-4, beta=1e-3, gamma=0.0,
                              kl_warmup_epochs=3, samples_per_epoch=None, patience=10))
    else:
        raise OscError(f"unknown model preset {name!r}; choose {' or '.join(PRESETS)}")
    recipe.validate()
    return recipe


def canonical_json(obj: object) -> str:
    """Sorted, compact JSON: the text content hashes are taken of."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def model_id(dataset_hash: str, recipe: Recipe, seed: int) -> str:
    """Short content hash of (dataset content hash, recipe, seed): the model's id."""
    text = canonical_json({"dataset": dataset_hash, "recipe": recipe.to_dict(), "seed": int(seed)})
    return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]
