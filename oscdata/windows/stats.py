"""Normalisation statistics of a window store, from windows of the training split only."""

from __future__ import annotations

import numpy as np

from ..errors import OscError
from .features import FeaturePlan
from .spec import WindowSpec
from .store import StoreStats

#: std below this (relative to max(1, |mean|)) counts as a constant column: it is not rescaled
CONSTANT_STD = 1e-6
#: windows whose features are computed at a time while accumulating the moments
CHUNK_WINDOWS = 1024


def safe_std(std: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Standard deviations with constant columns replaced by 1, so normalising never divides by 0."""
    std = np.asarray(std, dtype=np.float64)
    const = std < CONSTANT_STD * np.maximum(1.0, np.abs(mean))
    return np.where(const, 1.0, std)


class Moments:
    """Column means and population standard deviations accumulated chunk by chunk (Chan et al.)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean: np.ndarray | None = None
        self.m2: np.ndarray | None = None

    def add(self, rows: np.ndarray) -> None:
        """Fold the rows ``(n, F)`` into the running moments."""
        rows = rows.astype(np.float64)
        n, mean = len(rows), rows.mean(0)
        m2 = ((rows - mean) ** 2).sum(0)
        if self.mean is None or self.m2 is None:
            self.n, self.mean, self.m2 = n, mean, m2
            return
        total = self.n + n
        delta = mean - self.mean
        self.mean = self.mean + delta * (n / total)
        self.m2 = self.m2 + m2 + delta ** 2 * (self.n * n / total)
        self.n = total

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """(mean, population standard deviation) of every column so far."""
        assert self.mean is not None and self.m2 is not None
        return self.mean, np.sqrt(self.m2 / self.n)


def window_stats(spec: WindowSpec, base: np.ndarray, actions: np.ndarray, offsets: np.ndarray,
                 train_anchors: np.ndarray, train_episodes: np.ndarray) -> StoreStats:
    """Means and (safe) standard deviations of encoder inputs, targets and actions.

    Inputs and targets over a seeded sample of up to ``spec.stats_max_windows`` of the training
    windows ``train_anchors``; actions over every tick of ``train_episodes``. ``base`` holds the
    raw fields of :meth:`WindowSpec.raw_fields`, ``offsets`` the episodes' first ticks.
    """
    if len(train_anchors) == 0:
        raise OscError("no training window fits: the episodes of the training split are all shorter than a window")
    rng = np.random.default_rng(spec.split_seed)
    size = min(len(train_anchors), spec.stats_max_windows)
    sample = np.sort(rng.choice(train_anchors, size=size, replace=False))
    plan = FeaturePlan(spec, spec.raw_fields())
    x_acc, y_acc = Moments(), Moments()
    for chunk in np.array_split(sample, max(1, len(sample) // CHUNK_WINDOWS)):
        x, y = plan.features(base, chunk)
        x_acc.add(x.reshape(-1, x.shape[-1]))
        y_acc.add(y.reshape(-1, y.shape[-1]))
    train_ticks = np.concatenate([np.arange(offsets[e], offsets[e + 1]) for e in train_episodes])
    a_all = np.asarray(actions[train_ticks], dtype=np.float64)
    (x_mean, x_raw_std), (y_mean, y_raw_std) = x_acc.result(), y_acc.result()
    a_mean = a_all.mean(0)
    x_std, y_std, a_std = safe_std(x_raw_std, x_mean), safe_std(y_raw_std, y_mean), safe_std(a_all.std(0), a_mean)
    in_names = spec.feature_names(spec.inputs)
    constant = [in_names[i] for i in np.flatnonzero(x_std != x_raw_std)]
    return {
        "x_mean": x_mean.tolist(), "x_std": x_std.tolist(),
        "y_mean": y_mean.tolist(), "y_std": y_std.tolist(),
        "a_mean": a_mean.tolist(), "a_std": a_std.tolist(),
        "windows_sampled": int(len(sample)),
        "constant_columns": constant,
    }
