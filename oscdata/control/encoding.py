"""Encoding logged or live robot rows into latents with a model's encoder (μ, log σ²), in batches.

Shared by the walking deployment (drive analysis, the gait-phase fit of the warm-up) and by
replays of logs; windows are built with the :class:`~oscdata.windows.WindowFeaturizer` a live
loop uses, so both see the same inputs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from ..layout import Episode
from ..model import LoadedModel
from ..windows import WindowFeaturizer


def encode_episodes(loaded: LoadedModel, episodes: list[Episode], *, batch: int = 4096,
                    stride: int | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """μ and log σ² ``(T_i, D)`` of every window of each episode, anchors every ``stride`` ticks
    (default the window stride r, i.e. the encoder rate) from the first full window."""
    spec = loaded.spec
    fz = WindowFeaturizer(spec)
    step = spec.stride if stride is None else stride
    mus, logvars = [], []
    for ep in episodes:
        rows = fz.rows(ep)
        anchors = np.arange(spec.past_ticks, len(rows), step)
        mu, lv = encode_rows(loaded, fz, rows, anchors, batch=batch)
        mus.append(mu)
        logvars.append(lv)
    return mus, logvars


@torch.inference_mode()
def encode_rows(loaded: LoadedModel, featurizer: WindowFeaturizer, rows: np.ndarray, anchors: np.ndarray, *,
                batch: int = 4096, encode_batch: int | None = None,
                progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """μ and log σ² (float32, ``(len(anchors), D)``) of the windows of raw ``rows`` anchored at ``anchors``.

    Windows are built ``batch`` at a time and encoded ``encode_batch`` at a time (default: all of
    a batch at once); ``encode_batch=1`` uses the same matrix kernels as a batch-1 control loop.
    ``progress(n)`` is called after each batch of ``n`` windows.
    """
    d = loaded.model.latent_dim
    mu = np.empty((len(anchors), d), dtype=np.float32)
    lv = np.empty((len(anchors), d), dtype=np.float32)
    for s in range(0, len(anchors), batch):
        a = anchors[s:s + batch]
        x = loaded.stats.x(featurizer.inputs(rows, a))
        step = len(a) if encode_batch is None else encode_batch
        for e in range(0, len(a), step):
            m, v = loaded.model.encode(torch.from_numpy(x[e:e + step]))
            mu[s + e:s + e + len(m)], lv[s + e:s + e + len(m)] = m.numpy(), v.numpy()
        if progress is not None:
            progress(len(a))
    return mu, lv
