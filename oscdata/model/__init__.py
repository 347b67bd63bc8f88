"""β-VAE and performance predictor (Eq. 1–5), deterministic training, checkpoints and the model registry."""

from __future__ import annotations

from .config import PRESETS, ModelConfig, Recipe, TrainConfig, model_id, preset
from .data import train_dataset
from .loaded import LoadedModel, Normaliser, PlanStep, load
from .registry import ModelEntry, list_models, resolve, set_drive
from .train import Trainer, TrainingInterrupted, TrainResult
from .vae import BetaVAE, ModelDims, VAEOutput, kl_divergence, vae_loss

__all__ = [
    "PRESETS", "BetaVAE", "LoadedModel", "ModelConfig", "ModelDims", "ModelEntry", "Normaliser", "PlanStep",
    "Recipe", "TrainConfig", "TrainResult", "Trainer", "TrainingInterrupted", "VAEOutput", "kl_divergence",
    "list_models", "load", "model_id", "preset", "resolve", "set_drive", "train_dataset", "vae_loss",
]
