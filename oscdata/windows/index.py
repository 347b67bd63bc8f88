"""Window index arithmetic: which ticks k are valid window anchors, and the train/val split."""

from __future__ import annotations

import numpy as np

from ..errors import OscError
from .spec import WindowSpec


def episode_offsets(lengths: list[int] | np.ndarray) -> np.ndarray:
    """Start tick of every episode in the concatenated base arrays, plus the total at the end."""
    return np.concatenate([[0], np.cumsum(np.asarray(lengths, dtype=np.int64))]).astype(np.int64)


def valid_anchors(spec: WindowSpec, lengths: list[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global anchor ticks k of every window and the episode each belongs to.

    In an episode of length L starting at global tick s, k runs over
    ``s + r(N-1) … s + L-1 - future``; windows never cross an episode boundary and an episode
    shorter than the window span yields none.
    """
    offsets = episode_offsets(lengths)
    lengths = np.diff(offsets)
    counts = np.maximum(lengths - spec.span + 1, 0)
    total = int(counts.sum())
    episode = np.repeat(np.arange(len(lengths), dtype=np.int64), counts)
    # position of each window within its episode's run of windows
    run_start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    within = np.arange(total, dtype=np.int64) - np.repeat(run_start, counts)
    anchors = offsets[:-1][episode] + spec.past_ticks + within
    return anchors, episode


def check_fits(spec: WindowSpec, lengths: list[int] | np.ndarray) -> None:
    """A clear error when no episode is long enough for one window."""
    if len(lengths) == 0 or int(np.max(lengths)) < spec.span:
        longest = int(np.max(lengths)) if len(lengths) else 0
        raise OscError(f"window spec needs {spec.span} ticks per window (r={spec.stride}, N={spec.history}, "
                       f"M={spec.horizon}, J={spec.contact_horizon}) but the longest episode has {longest}")


def split_episodes(n_episodes: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded split of episode indices into (train, validation); at least one train episode."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(n_episodes)
    n_val = int(round(n_episodes * val_fraction))
    n_val = min(max(n_val, 1), n_episodes - 1) if val_fraction > 0 and n_episodes > 1 else 0
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def history_offsets(spec: WindowSpec) -> np.ndarray:
    """Tick offsets of the encoder samples relative to k: -r(N-1) … 0."""
    return spec.stride * (np.arange(spec.history, dtype=np.int64) - (spec.history - 1))


def target_offsets(spec: WindowSpec) -> np.ndarray:
    """Tick offsets of the decoder targets relative to k: 0, r, …, rM."""
    return spec.stride * np.arange(spec.horizon + 1, dtype=np.int64)

