"""Building a window store: base arrays, anchor index, split and statistics, written atomically.

The store is written in the hidden ``.<name>.partial`` sibling of its final directory
(:func:`oscdata.io.atomic.atomic_dir`) and renamed into place only when complete, so a build that
fails or is interrupted leaves neither a half-written store nor its temporary directory behind.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import OscError
from ..io.atomic import atomic_dir
from ..layout import Episode
from ..progress import Progress
from .index import check_fits, episode_offsets, split_episodes, valid_anchors
from .spec import WindowSpec
from .stats import window_stats
from .store import (
    ACTION,
    ANCHOR_EPISODE,
    ANCHORS,
    BASE,
    CONTACT,
    INFO,
    OFFSETS,
    STORE_FORMAT,
    DatasetRef,
    StoreInfo,
    WindowStore,
)


def build_store(episodes: Iterable[Episode], lengths: list[int], spec: WindowSpec, out: str | Path, *,
                dataset: DatasetRef, progress: Progress | None = None) -> WindowStore:
    """Write a window store for ``episodes`` (with known ``lengths``) to ``out``, atomically.

    Statistics come from (up to ``spec.stats_max_windows``) windows of the training split only.
    ``progress`` is called with the ticks of each episode as it is copied.
    """
    spec.validate()
    check_fits(spec, lengths)
    out = Path(out)
    offsets = episode_offsets(lengths)
    with atomic_dir(out) as tmp:
        base, actions = _write_base_arrays(tmp, episodes, lengths, offsets, spec, progress)
        anchors, anchor_ep = valid_anchors(spec, lengths)
        np.save(tmp / OFFSETS, offsets)
        np.save(tmp / ANCHORS, anchors)
        np.save(tmp / ANCHOR_EPISODE, anchor_ep)
        train_eps, val_eps = split_episodes(len(lengths), spec.val_fraction, spec.split_seed)
        stats = window_stats(spec, base, actions, offsets, anchors[np.isin(anchor_ep, train_eps)], train_eps)
        del base, actions  # the memory maps are flushed; the store reopens its arrays read-only
        info: StoreInfo = {
            "format": STORE_FORMAT,
            "dataset": dataset,
            "spec": spec.to_dict(),
            "raw_fields": spec.raw_fields(),
            "input_features": spec.feature_names(spec.inputs),
            "target_features": spec.feature_names(spec.targets),
            "train_episodes": train_eps.tolist(),
            "val_episodes": val_eps.tolist(),
            "stats": stats,
        }
        (tmp / INFO).write_text(json.dumps(info, indent=1, sort_keys=True))
    return WindowStore(out)


def _write_base_arrays(directory: Path, episodes: Iterable[Episode], lengths: list[int], offsets: np.ndarray,
                       spec: WindowSpec, progress: Progress | None) -> tuple[np.ndarray, np.ndarray]:
    """Copy every episode's raw fields, actions and contacts into memory-mapped arrays in ``directory``.

    Returns the (flushed) base and action maps; an episode count or length other than ``lengths``
    says is an error.
    """
    layout = spec.layout
    raw_fields = spec.raw_fields()
    total = int(sum(lengths))
    base = np.lib.format.open_memmap(directory / BASE, mode="w+", dtype=np.float32,
                                     shape=(total, layout.width(raw_fields)))
    actions = np.lib.format.open_memmap(directory / ACTION, mode="w+", dtype=np.float32,
                                        shape=(total, layout.field(spec.action).size))
    c_size = layout.field(spec.contact).size if spec.contact else 0
    contacts = np.lib.format.open_memmap(directory / CONTACT, mode="w+", dtype=bool, shape=(total, c_size))
    n = 0
    for i, ep in enumerate(episodes):
        if i >= len(lengths):
            raise OscError(f"got more episodes than the {len(lengths)} expected")
        if len(ep) != lengths[i]:
            raise OscError(f"episode {i} has {len(ep)} ticks, expected {lengths[i]}")
        s = slice(int(offsets[i]), int(offsets[i + 1]))
        base[s] = ep.flat(raw_fields)
        actions[s] = ep.data[spec.action].reshape(len(ep), -1)
        if spec.contact:
            contacts[s] = ep.data[spec.contact].reshape(len(ep), -1)
        n += 1
        if progress:
            progress(len(ep))
    if n != len(lengths):
        raise OscError(f"got {n} episodes, expected {len(lengths)}")
    for arr in (base, actions, contacts):
        arr.flush()
    return base, actions
