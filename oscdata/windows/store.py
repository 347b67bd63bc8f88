"""Window stores on disk: base arrays, anchor index and normalisation statistics, gathered per batch.

Windows are never materialised: a store holds the concatenated per-tick arrays of all episodes
(memory-mapped ``.npy``), the valid anchor ticks k, the episode split and the statistics
(``windows.json``, :class:`StoreInfo`), and :meth:`WindowStore.gather` assembles a batch of
(X_k, X_k^+, a_k, S_k) from in-memory per-tick feature tables (:mod:`.features`). Stores are
written by :func:`oscdata.windows.build.build_store`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any, NotRequired, TypedDict

import numpy as np

from ..errors import ConfigError, OscError
from .features import FeaturePlan, FeatureTables
from .spec import WindowSpec, WindowSpecDict

INFO = "windows.json"
#: format tag of ``windows.json``
STORE_FORMAT = "oscdata-windows-v1"
#: the arrays of a store: per-tick (memory-mapped) and index
BASE, ACTION, CONTACT = "base.npy", "action.npy", "contact.npy"
OFFSETS, ANCHORS, ANCHOR_EPISODE = "offsets.npy", "anchors.npy", "anchor_episode.npy"


class Split(StrEnum):
    """The two parts of a store's episodes: training and held-out validation."""

    TRAIN = "train"
    VAL = "val"


class DatasetRef(TypedDict):
    """Which dataset a store (and a model trained on it) was built from."""

    name: str
    content_hash: str
    #: where it was read from, when it was read from a dataset directory
    path: NotRequired[str]


class NormStats(TypedDict):
    """The training-split statistics inputs, targets and actions are normalised with (constant columns:
    std 1); a model's ``config.json`` carries them too."""

    x_mean: list[float]
    x_std: list[float]
    y_mean: list[float]
    y_std: list[float]
    a_mean: list[float]
    a_std: list[float]


class StoreStats(NormStats):
    """The normalisation statistics and how they were measured."""

    windows_sampled: int
    #: input feature names whose std was replaced by 1
    constant_columns: list[str]


class StoreInfo(TypedDict):
    """``windows.json``: what a store holds and how its arrays are laid out."""

    format: str
    dataset: DatasetRef
    spec: WindowSpecDict
    #: the layout fields flattened into the columns of ``base.npy``
    raw_fields: list[str]
    input_features: list[str]
    target_features: list[str]
    train_episodes: list[int]
    val_episodes: list[int]
    stats: StoreStats


@dataclass
class Batch:
    """One batch: ``x`` (B, N, Fin), ``y`` (B, M+1, Ftgt), ``action`` (B, A), ``contact`` (B, J, C) bool."""

    x: np.ndarray
    y: np.ndarray
    action: np.ndarray
    contact: np.ndarray
    anchors: np.ndarray


class WindowStore:
    """A built window store (see module docstring). Open with :meth:`open`, build with :func:`build_store`."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        info_path = self.root / INFO
        if not info_path.is_file():
            raise OscError(f"{self.root}: not a window store (no {INFO}); build one with `osc windows build`")
        self.info: StoreInfo = json.loads(info_path.read_text())
        self.spec = WindowSpec.from_dict(self.info["spec"])
        self.base = np.load(self.root / BASE, mmap_mode="r")
        self.actions = np.load(self.root / ACTION, mmap_mode="r")
        self.contacts = np.load(self.root / CONTACT, mmap_mode="r")
        self.offsets = np.load(self.root / OFFSETS)
        self.anchors = np.load(self.root / ANCHORS)
        self.anchor_episode = np.load(self.root / ANCHOR_EPISODE)
        self.train_episodes = np.array(self.info["train_episodes"], dtype=np.int64)
        self.val_episodes = np.array(self.info["val_episodes"], dtype=np.int64)
        stats = self.info["stats"]
        self.x_mean = np.array(stats["x_mean"], np.float32)
        self.x_std = np.array(stats["x_std"], np.float32)
        self.y_mean = np.array(stats["y_mean"], np.float32)
        self.y_std = np.array(stats["y_std"], np.float32)
        self.a_mean = np.array(stats["a_mean"], np.float32)
        self.a_std = np.array(stats["a_std"], np.float32)
        self._plan = FeaturePlan(self.spec, self.info["raw_fields"])
        self._table_cache: dict[bool, FeatureTables] = {}

    @classmethod
    def open(cls, root: str | Path) -> WindowStore:
        """Open a store directory."""
        return cls(root)

    def split(self, which: Split) -> np.ndarray:
        """Anchor ticks of the training or the validation split."""
        try:
            which = Split(which)
        except ValueError:
            raise ConfigError("split", which, "train or val") from None
        eps = self.train_episodes if which is Split.TRAIN else self.val_episodes
        return self.anchors[np.isin(self.anchor_episode, eps)]

    @property
    def num_windows(self) -> int:
        """Number of valid windows over all episodes."""
        return int(len(self.anchors))

    def gather(self, anchors: np.ndarray, *, normalise: bool = True) -> Batch:
        """The windows anchored at ``anchors`` (global ticks), normalised by the training statistics.

        The first call (per ``normalise``) builds in-memory per-tick feature tables (see
        :meth:`FeaturePlan.tables`; about the size of the base arrays); later calls only copy rows.
        """
        anchors = np.asarray(anchors, dtype=np.int64)
        x, y, act, contact = self._plan.gather(self._tables(normalise), anchors)
        return Batch(x, y, act, contact, anchors)

    def _tables(self, normalise: bool) -> FeatureTables:
        """Per-tick feature tables for :meth:`gather`, built on first use and kept in memory."""
        if normalise not in self._table_cache:
            stats = (self.x_mean, self.x_std, self.y_mean, self.y_std, self.a_mean, self.a_std)
            if not normalise:  # mean 0, std 1: the same tables, unscaled
                stats = tuple((np.zeros_like if i % 2 == 0 else np.ones_like)(v) for i, v in enumerate(stats))
            self._table_cache[normalise] = self._plan.tables(self.base, self.actions, self.contacts, self.offsets,
                                                             *stats)
        return self._table_cache[normalise]

    def describe(self) -> dict[str, Any]:
        """Summary for ``osc windows info``."""
        return {
            "dataset": self.info["dataset"],
            "spec": self.info["spec"],
            "episodes": int(len(self.offsets) - 1),
            "ticks": int(self.offsets[-1]),
            "windows": self.num_windows,
            "train_windows": int(len(self.split(Split.TRAIN))),
            "val_windows": int(len(self.split(Split.VAL))),
            "x_shape": [self.spec.history, len(self.x_mean)],
            "y_shape": [self.spec.horizon + 1, len(self.y_mean)],
            "constant_columns": self.info["stats"]["constant_columns"],
            "base_bytes": int(self.base.nbytes),
        }

