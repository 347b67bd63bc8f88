"""Window stores: base arrays, anchor index and normalisation statistics on disk, gathered per batch.

Windows are never materialised: a store holds the concatenated per-tick arrays of all episodes
(memory-mapped ``.npy``), the valid anchor ticks k, the episode split and the statistics, and
:meth:`WindowStore.gather` assembles a batch of (X_k, X_k^+, a_k, S_k) with one fancy-index
gather per array.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OscError
from ..layout import Episode
from .frames import to_control_frame
from .index import (
    check_fits,
    contact_offsets,
    episode_offsets,
    history_offsets,
    split_episodes,
    target_offsets,
    valid_anchors,
)
from .spec import WindowSpec

INFO = "windows.json"
#: std below this (relative to max(1, |mean|)) counts as a constant column: it is not rescaled
CONSTANT_STD = 1e-6


@dataclass
class Batch:
    """One batch: ``x`` (B, N, Fin), ``y`` (B, M+1, Ftgt), ``action`` (B, A), ``contact`` (B, J, C) bool."""

    x: np.ndarray
    y: np.ndarray
    action: np.ndarray
    contact: np.ndarray
    anchors: np.ndarray


def safe_std(std: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Standard deviations with constant columns replaced by 1, so normalising never divides by 0."""
    std = np.asarray(std, dtype=np.float64)
    const = std < CONSTANT_STD * np.maximum(1.0, np.abs(mean))
    return np.where(const, 1.0, std)


class WindowStore:
    """A built window store (see module docstring). Open with :meth:`open`, build with :func:`build_store`."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        info_path = self.root / INFO
        if not info_path.is_file():
            raise OscError(f"{self.root}: not a window store (no {INFO}); build one with `osc windows build`")
        self.info: dict[str, Any] = json.loads(info_path.read_text())
        self.spec = WindowSpec.from_dict(self.info["spec"])
        self.base = np.load(self.root / "base.npy", mmap_mode="r")
        self.actions = np.load(self.root / "action.npy", mmap_mode="r")
        self.contacts = np.load(self.root / "contact.npy", mmap_mode="r")
        self.offsets = np.load(self.root / "offsets.npy")
        self.anchors = np.load(self.root / "anchors.npy")
        self.anchor_episode = np.load(self.root / "anchor_episode.npy")
        self.train_episodes = np.array(self.info["train_episodes"], dtype=np.int64)
        self.val_episodes = np.array(self.info["val_episodes"], dtype=np.int64)
        stats = self.info["stats"]
        self.x_mean = np.array(stats["x_mean"], np.float32)
        self.x_std = np.array(stats["x_std"], np.float32)
        self.y_mean = np.array(stats["y_mean"], np.float32)
        self.y_std = np.array(stats["y_std"], np.float32)
        self.a_mean = np.array(stats["a_mean"], np.float32)
        self.a_std = np.array(stats["a_std"], np.float32)
        self._plan = _Plan(self.spec, self.info["raw_fields"])

    @classmethod
    def open(cls, root: str | Path) -> WindowStore:
        """Open a store directory."""
        return cls(root)

    def split(self, which: str) -> np.ndarray:
        """Anchor ticks of the ``train`` or ``val`` split."""
        eps = self.train_episodes if which == "train" else self.val_episodes
        return self.anchors[np.isin(self.anchor_episode, eps)]

    @property
    def num_windows(self) -> int:
        """Number of valid windows over all episodes."""
        return int(len(self.anchors))

    def gather(self, anchors: np.ndarray, *, normalise: bool = True) -> Batch:
        """The windows anchored at ``anchors`` (global ticks), normalised by the training statistics."""
        x, y = self._plan.features(self.base, anchors)
        act = np.asarray(self.actions[anchors], dtype=np.float32)
        c_off = contact_offsets(self.spec)
        contact = np.asarray(self.contacts[anchors[:, None] + c_off[None, :]]) if len(c_off) else \
            np.zeros((len(anchors), 0, self.contacts.shape[1]), dtype=bool)
        if normalise:
            x -= self.x_mean
            x /= self.x_std
            y -= self.y_mean
            y /= self.y_std
            act = (act - self.a_mean) / self.a_std
        return Batch(x, y, act, contact, np.asarray(anchors))

    def describe(self) -> dict[str, Any]:
        """Summary for ``osc windows info``."""
        return {
            "dataset": self.info["dataset"],
            "spec": self.info["spec"],
            "episodes": int(len(self.offsets) - 1),
            "ticks": int(self.offsets[-1]),
            "windows": self.num_windows,
            "train_windows": int(len(self.split("train"))),
            "val_windows": int(len(self.split("val"))),
            "x_shape": [self.spec.history, len(self.x_mean)],
            "y_shape": [self.spec.horizon + 1, len(self.y_mean)],
            "constant_columns": self.info["stats"]["constant_columns"],
            "base_bytes": int(self.base.nbytes),
        }


class _Plan:
    """How raw base columns become window features (copies, and control-frame pose transforms)."""

    def __init__(self, spec: WindowSpec, raw_fields: list[str]) -> None:
        self.spec = spec
        layout = spec.layout
        self.raw_slices = layout.slices(raw_fields)
        self.pose = layout.base_pose if spec.control_frame else None
        self.h_off = history_offsets(spec)
        self.t_off = target_offsets(spec)
        # one gather covering history and targets, which share the anchor tick k
        self.all_off = np.unique(np.concatenate([self.h_off, self.t_off]))
        self.h_pos = np.searchsorted(self.all_off, self.h_off)
        self.t_pos = np.searchsorted(self.all_off, self.t_off)
        self.in_width = sum(spec.feature_width(n) for n in spec.inputs)
        self.tgt_width = sum(spec.feature_width(n) for n in spec.targets)

    def _assemble(self, rows: np.ndarray, names: tuple[str, ...], width: int,
                  rel: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
        out = np.empty((*rows.shape[:2], width), dtype=np.float32)
        col = 0
        for n in names:
            if self.pose and rel is not None and n == self.pose[0]:
                out[..., col:col + 3] = rel[0]
                col += 3
            elif self.pose and rel is not None and n == self.pose[1]:
                out[..., col:col + 6] = rel[1]
                col += 6
            else:
                s = self.raw_slices[n]
                out[..., col:col + s.stop - s.start] = rows[..., s]
                col += s.stop - s.start
        return out

    def features(self, base: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        anchors = np.asarray(anchors, dtype=np.int64)
        rows = base[anchors[:, None] + self.all_off[None, :]]
        rel_h = rel_t = None
        if self.pose:
            p, q = self.raw_slices[self.pose[0]], self.raw_slices[self.pose[1]]
            # the control frame is the base pose at the oldest encoder sample, for inputs and targets
            rel_p, rel_r = to_control_frame(rows[..., p].astype(np.float64), rows[..., q].astype(np.float64))
            rel_h, rel_t = (rel_p[:, self.h_pos], rel_r[:, self.h_pos]), (rel_p[:, self.t_pos], rel_r[:, self.t_pos])
        x = self._assemble(rows[:, self.h_pos], self.spec.inputs, self.in_width, rel_h)
        y = self._assemble(rows[:, self.t_pos], self.spec.targets, self.tgt_width, rel_t)
        return x, y


def _raw_fields(spec: WindowSpec) -> list[str]:
    names = list(dict.fromkeys((*spec.inputs, *spec.targets)))
    if spec.control_frame and spec.layout.base_pose:
        names += [n for n in spec.layout.base_pose if n not in names]
    return [n for n in spec.layout.names if n in names]


def build_store(episodes: Iterable[Episode], lengths: list[int], spec: WindowSpec, out: str | Path, *,
                dataset: dict[str, Any], progress: Callable[[int], None] | None = None) -> WindowStore:
    """Write a window store for ``episodes`` (with known ``lengths``) to ``out``, atomically.

    Statistics come from (up to ``spec.stats_max_windows``) windows of the training split only.
    """
    spec.validate()
    check_fits(spec, lengths)
    out = Path(out)
    tmp = out.parent / f".{out.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    layout = spec.layout
    raw_fields = _raw_fields(spec)
    width = layout.width(raw_fields)
    total = int(sum(lengths))
    base = np.lib.format.open_memmap(tmp / "base.npy", mode="w+", dtype=np.float32, shape=(total, width))
    act_f = layout.field(spec.action)
    actions = np.lib.format.open_memmap(tmp / "action.npy", mode="w+", dtype=np.float32, shape=(total, act_f.size))
    c_size = layout.field(spec.contact).size if spec.contact else 0
    contacts = np.lib.format.open_memmap(tmp / "contact.npy", mode="w+", dtype=bool, shape=(total, c_size))
    offsets = episode_offsets(lengths)
    n = 0
    for i, ep in enumerate(episodes):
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
    anchors, anchor_ep = valid_anchors(spec, lengths)
    np.save(tmp / "offsets.npy", offsets)
    np.save(tmp / "anchors.npy", anchors)
    np.save(tmp / "anchor_episode.npy", anchor_ep)
    train_eps, val_eps = split_episodes(len(lengths), spec.val_fraction, spec.split_seed)
    train_anchors = anchors[np.isin(anchor_ep, train_eps)]
    if len(train_anchors) == 0:
        raise OscError("no training window fits: the episodes of the training split are all shorter than a window")
    rng = np.random.default_rng(spec.split_seed)
    sample = np.sort(rng.choice(train_anchors, size=min(len(train_anchors), spec.stats_max_windows), replace=False))
    plan = _Plan(spec, raw_fields)
    xs, ys = [], []
    for chunk in np.array_split(sample, max(1, len(sample) // 4096)):
        x, y = plan.features(base, chunk)
        xs.append(x.reshape(-1, x.shape[-1]).astype(np.float64))
        ys.append(y.reshape(-1, y.shape[-1]).astype(np.float64))
    x_all, y_all = np.concatenate(xs), np.concatenate(ys)
    train_ticks = np.concatenate([np.arange(offsets[e], offsets[e + 1]) for e in train_eps])
    a_all = np.asarray(actions[train_ticks], dtype=np.float64)
    x_mean, y_mean, a_mean = x_all.mean(0), y_all.mean(0), a_all.mean(0)
    x_raw_std = x_all.std(0)
    x_std, y_std, a_std = safe_std(x_raw_std, x_mean), safe_std(y_all.std(0), y_mean), safe_std(a_all.std(0), a_mean)
    in_names = spec.feature_names(spec.inputs)
    constant = [in_names[i] for i in np.flatnonzero(safe_std(x_raw_std, x_mean) != x_raw_std)]
    info = {
        "format": "oscdata-windows-v1",
        "dataset": dataset,
        "spec": spec.to_dict(),
        "raw_fields": raw_fields,
        "input_features": in_names,
        "target_features": spec.feature_names(spec.targets),
        "train_episodes": train_eps.tolist(),
        "val_episodes": val_eps.tolist(),
        "stats": {
            "x_mean": x_mean.tolist(), "x_std": x_std.tolist(),
            "y_mean": y_mean.tolist(), "y_std": y_std.tolist(),
            "a_mean": a_mean.tolist(), "a_std": a_std.tolist(),
            "windows_sampled": int(len(sample)),
            "constant_columns": constant,
        },
    }
    del base, actions, contacts
    (tmp / INFO).write_text(json.dumps(info, indent=1, sort_keys=True))
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return WindowStore(out)
