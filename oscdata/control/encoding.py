"""A model's encoder and decoder as the controllers use them: one encoder for live control and replay.

Logged or live robot rows are encoded into latents (μ, log σ²) with windows built by the
:class:`~oscdata.windows.WindowFeaturizer` a live loop uses, so a replay sees the same inputs as
the deployment did: in batches (drive analysis, the gait-phase fit of the warm-up, replays) or one
window at a time with the decoder beside it (:class:`LatentPlan`, the live loop).
"""

from __future__ import annotations

import numpy as np
import torch

from ..errors import OscError
from ..layout import Episode
from ..model import LoadedModel
from ..progress import Progress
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
                progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray]:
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


def encode_every_window(loaded: LoadedModel, episode: Episode, *, exact: bool = False, batch: int = 4096,
                        progress: Progress | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(anchor ticks, μ, log σ²) of every full window of ``episode`` (anchors r(N−1) … T−1, one per tick).

    ``exact`` encodes one window at a time on one thread, as a live loop does, so a deployment's
    logged latents are reproduced bit for bit (batched matrix products round differently, by a
    few float32 units in the last place).
    """
    spec = loaded.spec
    if episode.layout.robot != spec.robot:
        raise OscError(f"the log holds {episode.layout.robot} data, the model is for the {spec.robot}")
    fz = WindowFeaturizer(spec)
    rows = fz.rows(episode)
    ticks = np.arange(spec.past_ticks, len(rows), dtype=np.int64)
    if len(ticks) == 0:
        raise OscError(f"the log has {len(rows)} ticks, fewer than one window needs ({spec.past_ticks + 1})")
    threads = torch.get_num_threads()
    if exact:
        torch.set_num_threads(1)
    try:
        mu, log_var = encode_rows(loaded, fz, rows, ticks, batch=batch, encode_batch=1 if exact else None,
                                  progress=progress)
    finally:
        torch.set_num_threads(threads)
    return ticks, mu, log_var


class LatentPlan:
    """Batch-1 encode → decode → contact prediction of one model, with the tensors it reuses."""

    def __init__(self, loaded: LoadedModel) -> None:
        s = loaded.stats
        self.loaded, self.model, self.stats = loaded, loaded.model, s
        self.spec = loaded.spec
        self.featurizer = WindowFeaturizer(loaded.spec)
        self.y_mean, self.y_std = torch.from_numpy(s.y_mean), torch.from_numpy(s.y_std)

    @property
    def latent_dim(self) -> int:
        """Dimension of z."""
        return self.model.latent_dim

    @torch.inference_mode()
    def encode_at(self, rows: np.ndarray, anchor: int) -> tuple[np.ndarray, np.ndarray]:
        """(μ, log σ²) of the window of raw ``rows`` anchored at ``anchor``."""
        window = self.featurizer.inputs(rows, np.array([anchor]))[0]
        # the same normalisation as the batched encoder of replays, so a replay reproduces μ
        mu, logvar = self.model.encode(torch.from_numpy(self.stats.x(window[None])))
        return mu[0].numpy(), logvar[0].numpy()

    def encode_batch(self, rows: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(μ, log σ²) of the windows of raw ``rows`` at ``anchors``, batched (:func:`encode_rows`)."""
        return encode_rows(self.loaded, self.featurizer, rows, anchors)

    @torch.inference_mode()
    def decode(self, z: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(denormalised X̂^+ ``(M+1, Ftgt)``, contact probabilities ``(J, C)`` or None) of a latent."""
        zt = torch.from_numpy(np.asarray(z, dtype=np.float32)[None])
        y = self.model.decode(zt, torch.from_numpy(self.stats.a(action[None])))[0] * self.y_std + self.y_mean
        contact = torch.sigmoid(self.model.predict_contacts(zt)[0]).numpy() if self.model.has_predictor else None
        return y.numpy(), contact
