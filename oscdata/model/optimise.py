"""The deterministic pieces of a training run: torch settings, initial weights, sampling noise, the
order of the training windows, the learning-rate and β schedules, and one optimiser step.

Each is a pure function of the recipe, the seed and the position in the run (epoch, step), so a
run that is resumed from a checkpoint repeats exactly the updates of one that was not stopped.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch

from .config import Recipe, TrainConfig
from .vae import BetaVAE, ModelDims, vae_loss


@contextmanager
def deterministic(threads: int) -> Iterator[None]:
    """Fixed thread count and deterministic algorithms for the duration of the block."""
    prev_threads, prev_det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.set_num_threads(prev_threads)
        torch.use_deterministic_algorithms(prev_det)


def build_model(recipe: Recipe, seed: int) -> tuple[BetaVAE, torch.optim.Optimizer]:
    """The network, initialised from ``torch.manual_seed(seed)`` (without touching the global RNG), and AdamW."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = BetaVAE(recipe.model, ModelDims.from_spec(recipe.window))
    t = recipe.train
    return model, torch.optim.AdamW(model.parameters(), lr=t.lr, weight_decay=t.weight_decay)


def noise_generator(seed: int) -> torch.Generator:
    """The generator the sampling noise ε is drawn from (its state is checkpointed with the run)."""
    derived = int.from_bytes(hashlib.sha256(f"oscdata-noise-{seed}".encode()).digest()[:8], "little") >> 1
    return torch.Generator().manual_seed(derived)


def epoch_order(train: np.ndarray, seed: int, epoch: int, samples: int | None) -> np.ndarray:
    """The training anchors of ``epoch`` in the order they are used (a seeded subsample when ``samples``)."""
    rng = np.random.default_rng([seed, epoch])
    if samples is not None and samples < len(train):
        return rng.choice(train, size=samples, replace=False)
    return rng.permutation(train)


def steps_per_epoch(train: TrainConfig, n_train: int) -> int:
    """Optimiser steps in one epoch over ``n_train`` training windows."""
    n = min(n_train, train.samples_per_epoch) if train.samples_per_epoch else n_train
    return math.ceil(n / train.batch_size)


def learning_rate(train: TrainConfig, global_step: int, total: int) -> float:
    """Cosine decay from ``lr`` to ``lr_floor``·``lr`` over the ``total`` steps of the run."""
    frac = min(global_step / max(total, 1), 1.0)
    return train.lr * (train.lr_floor + (1.0 - train.lr_floor) * 0.5 * (1.0 + math.cos(math.pi * frac)))


def kl_weight(train: TrainConfig, epoch: int, step: int, steps: int) -> float:
    """β at ``step`` of ``steps`` in ``epoch``: rising linearly over the warm-up epochs, then constant."""
    if train.kl_warmup_epochs <= 0:
        return train.beta
    return train.beta * min(1.0, (epoch + step / steps) / train.kl_warmup_epochs)


def train_step(model: BetaVAE, opt: torch.optim.Optimizer, params: list[torch.nn.Parameter], x: torch.Tensor,
               a: torch.Tensor, y: torch.Tensor, contact: torch.Tensor | None, *, beta: float, gamma: float,
               grad_clip: float | None, generator: torch.Generator) -> dict[str, float]:
    """One optimiser step on a normalised batch; returns the loss terms."""
    out = model(x, a, generator=generator)
    terms = vae_loss(out, y, contact, beta=beta, gamma=gamma)
    opt.zero_grad(set_to_none=True)
    terms["loss"].backward()
    if grad_clip:
        torch.nn.utils.clip_grad_norm_(params, grad_clip)
    opt.step()
    return {k: float(v.detach()) for k, v in terms.items()}
