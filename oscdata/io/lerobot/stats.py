"""LeRobot v3.0 statistics: per-episode stats as lerobot 0.4.4 computes them, vectorised, and their aggregation.

Per episode, lerobot feeds each feature's ``(frames, n)`` array once into ``RunningQuantileStats``:
min/max, mean and mean of squares in the array's dtype (std = sqrt(max(0, E[x²] − E[x]²))), and
quantiles interpolated in a 5000-bin histogram spanning [min − 1e-10, max + 1e-10] whose edges numpy 2
computes in the data's dtype. This module reproduces that bit for bit (checked against the golden
reference) from sorted columns instead of per-column histograms.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import DataError
from .features import STAT_KEYS

NUM_BINS = 5000
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{int(q * 100):02d}" for q in QUANTILES)

Stats = dict[str, np.ndarray]


def _edges(mn: np.ndarray, mx: np.ndarray) -> np.ndarray:
    """Histogram edges per column, ``(d, NUM_BINS + 1)``, as ``np.linspace`` builds them under numpy 2 rules."""
    t = mn.dtype.type
    lo = mn - t(1e-10)
    hi = mx + t(1e-10)
    step = (hi - lo) / t(NUM_BINS)
    edges = np.arange(NUM_BINS + 1, dtype=mn.dtype)[None, :] * step[:, None]
    edges += lo[:, None]
    edges[:, -1] = hi
    return edges


def _quantiles(x: np.ndarray, mn: np.ndarray, mx: np.ndarray) -> dict[str, np.ndarray]:
    """The five histogram quantiles of every column, without building the histograms.

    With the columns sorted, the bin holding quantile ``q`` is the bin of the ``ceil(q·n)``-th
    smallest value, and the cumulative counts lerobot interpolates between are counts of values
    below that bin's two edges, all found by binary search.
    """
    n, d = x.shape
    edges = _edges(mn, mx)
    cols = np.sort(np.ascontiguousarray(x.T), axis=1)
    targets = [q * n for q in QUANTILES]
    ranks = [math.ceil(t) - 1 for t in targets]
    out = np.empty((len(QUANTILES), d))
    t = np.array(targets)
    for j in range(d):
        e, col = edges[j], cols[j]
        b = np.searchsorted(e[1:NUM_BINS], col[ranks], side="right")
        before = np.searchsorted(col, e[b], side="left").astype(np.float64)
        upper = np.where(b < NUM_BINS - 1, np.searchsorted(col, e[np.minimum(b + 1, NUM_BINS)], side="left"), n)
        in_bin = upper - before
        lo_edge = e[b].astype(np.float64)
        width = (e[b + 1] - e[b]).astype(np.float64)
        interp = lo_edge + (t - before) / np.where(in_bin == 0, 1, in_bin) * width
        out[:, j] = np.where(b == 0, np.float64(e[0]), np.where(in_bin == 0, lo_edge, interp))
    return dict(zip(QUANTILE_KEYS, out, strict=True))


def feature_stats(values: np.ndarray, name: str = "feature") -> Stats:
    """The ten per-episode stats of one feature, ``values`` of shape ``(frames,)`` or ``(frames, n)``.

    Returns arrays of shape ``(n,)`` (``(1,)`` for scalars): ``min``/``max`` in the values' dtype,
    ``mean``/``std`` in the working dtype (float32 for float32 data, float64 otherwise), quantiles
    in float64, ``count`` = ``[frames]``. NaN or inf raise :class:`DataError`.
    """
    x = np.asarray(values)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise DataError(f"stats of {name}: expected (frames, n) values, got shape {x.shape}")
    n = x.shape[0]
    if n == 0:
        raise DataError(f"stats of {name}: no frames")
    if x.dtype.kind == "f":
        if not np.isfinite(x).all():
            raise DataError(f"stats of {name}: NaN or inf in the values")
        work = np.ascontiguousarray(x)
    elif x.dtype.kind in "biu":
        work = x.astype(np.float64)
    else:
        raise DataError(f"stats of {name}: unsupported dtype {x.dtype}")
    mn, mx = x.min(axis=0), x.max(axis=0)
    mean = np.mean(work, axis=0)
    stats: Stats = {"min": mn, "max": mx, "mean": mean}
    if n < 2:
        stats["std"] = np.std(work, axis=0)
        stats["count"] = np.array([n], dtype=np.int64)
        for key in QUANTILE_KEYS:
            stats[key] = mean.astype(np.float64)
        return stats
    var = np.mean(work * work, axis=0) - mean * mean
    stats["std"] = np.sqrt(np.maximum(0, var))
    stats["count"] = np.array([n], dtype=np.int64)
    stats.update(_quantiles(work, work.min(axis=0), work.max(axis=0)))
    return stats


def aggregate_stats(per_episode: list[dict[str, Stats]]) -> dict[str, Stats]:
    """Dataset stats from per-episode stats (spec §7): min/max elementwise, count-weighted mean and
    quantiles, variance by the parallel formula."""
    if not per_episode:
        raise DataError("cannot aggregate stats of zero episodes")
    out: dict[str, Stats] = {}
    for feat in per_episode[0]:
        eps = [s[feat] for s in per_episode]
        counts = np.array([int(s["count"][0]) for s in eps], dtype=np.float64)
        total = counts.sum()
        w = counts.reshape(-1, *([1] * np.ndim(eps[0]["mean"])))
        means = np.stack([np.asarray(s["mean"], dtype=np.float64) for s in eps])
        mean = (means * w).sum(axis=0) / total
        var = ((np.stack([np.asarray(s["std"], dtype=np.float64) for s in eps]) ** 2 + (means - mean) ** 2) * w)
        agg: Stats = {
            "min": np.min(np.stack([s["min"] for s in eps]), axis=0),
            "max": np.max(np.stack([s["max"] for s in eps]), axis=0),
            "mean": mean,
            "std": np.sqrt(var.sum(axis=0) / total),
            "count": np.array([int(total)], dtype=np.int64),
        }
        for key in QUANTILE_KEYS:
            agg[key] = (np.stack([np.asarray(s[key], dtype=np.float64) for s in eps]) * w).sum(axis=0) / total
        out[feat] = agg
    return out


def stats_to_json(stats: dict[str, Stats]) -> dict[str, dict[str, Any]]:
    """Stats as JSON-able nested lists, keys in ``STAT_KEYS`` order."""
    return {feat: {k: np.asarray(s[k]).tolist() for k in STAT_KEYS} for feat, s in stats.items()}

