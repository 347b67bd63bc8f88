"""Window stores: base arrays, anchor index and normalisation statistics on disk, gathered per batch.

Windows are never materialised: a store holds the concatenated per-tick arrays of all episodes
(memory-mapped ``.npy``), the valid anchor ticks k, the episode split and the statistics, and
:meth:`WindowStore.gather` assembles a batch of (X_k, X_k^+, a_k, S_k) from in-memory per-tick
feature tables: a block copy per window and table, and, where the features include the
control-frame base pose, the compiled kernel of :mod:`.kernels`.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OscError
from ..layout import Episode
from ..rotation import matrix_to_rot6d, quat_to_matrix
from .frames import to_control_frame
from .index import (
    check_fits,
    episode_offsets,
    history_offsets,
    split_episodes,
    target_offsets,
    valid_anchors,
)
from .kernels import FRAME_WIDTH, POSE_WIDTH, gather_posed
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
        self._table_cache: dict[bool, _Tables] = {}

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
        """The windows anchored at ``anchors`` (global ticks), normalised by the training statistics.

        The first call (per ``normalise``) builds in-memory per-tick feature tables (see
        :meth:`_Plan.tables`; about the size of the base arrays); later calls only copy rows.
        """
        anchors = np.asarray(anchors, dtype=np.int64)
        x, y, act, contact = self._plan.gather(self._tables(normalise), anchors)
        return Batch(x, y, act, contact, anchors)

    def _tables(self, normalise: bool) -> _Tables:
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

    def _columns(self, names: tuple[str, ...]) -> tuple[list[tuple[slice, slice]], slice | None, slice | None]:
        """(destination, raw source) column pairs of the plain fields, and where the pose features go."""
        plain: list[tuple[slice, slice]] = []
        pos_dst = rot_dst = None
        col = 0
        for n in names:
            w = self.spec.feature_width(n)
            dst = slice(col, col + w)
            if self.pose and n == self.pose[0]:
                pos_dst = dst
            elif self.pose and n == self.pose[1]:
                rot_dst = dst
            else:
                plain.append((dst, self.raw_slices[n]))
            col += w
        return plain, pos_dst, rot_dst

    def tables(self, base: np.ndarray, actions: np.ndarray, contacts: np.ndarray, offsets: np.ndarray,
               x_mean: np.ndarray, x_std: np.ndarray, y_mean: np.ndarray, y_std: np.ndarray,
               a_mean: np.ndarray, a_std: np.ndarray) -> _Tables:
        """Per-tick feature rows, already normalised, laid out so that every window is contiguous.

        Plain fields are copied (and normalised) once per tick. Rows are stored grouped by tick
        modulo the stride r (all ticks ≡ 0, then ≡ 1, …), so the N history samples of a window, its
        M+1 targets and its J contact states are consecutive rows: a batch is one block copy per
        window and table. The control-frame pose depends on the window, so a pose table keeps each
        tick's position p (relative to its episode's first tick, for float32 precision) and the
        first two columns of its rotation matrix R, and a frame table (R, (Rᵀp)ᵀ) the tick as a
        control frame; :meth:`gather` turns the pose rows into the normalised R0ᵀ(p − p0) and the
        6-D rotation of R0ᵀR as it copies each feature row (:func:`kernels.gather_posed`).
        """
        x_plain, x_pos, x_rot = self._columns(self.spec.inputs)
        y_plain, y_pos, y_rot = self._columns(self.spec.targets)
        same = (self.spec.inputs == self.spec.targets and np.array_equal(x_mean, y_mean)
                and np.array_equal(x_std, y_std))
        r, total = self.spec.stride, len(base)
        per_residue = -(-total // r)
        rows_total = r * per_residue
        fx = _zeroed((rows_total, self.in_width), np.float32)
        fy = fx if same else _zeroed((rows_total, self.tgt_width), np.float32)
        fc = _zeroed((rows_total, contacts.shape[1]), bool)
        pose = _zeroed((rows_total, POSE_WIDTH), np.float32) if self.pose else None
        frame = _zeroed((rows_total, FRAME_WIDTH), np.float32) if self.pose else None
        chunk = 1 << 16
        for start in range(0, total, chunk):
            rows = np.asarray(base[start:start + chunk])
            ticks = np.arange(start, start + len(rows))
            dest = (ticks % r) * per_residue + ticks // r
            for out, plain, mean, std in ((fx, x_plain, x_mean, x_std), (fy, y_plain, y_mean, y_std)):
                block = np.empty((len(rows), out.shape[1]), dtype=np.float32)
                for dst, src in plain:
                    block[:, dst] = (rows[:, src] - mean[dst]) / std[dst]
                out[dest] = block
                if same:
                    break
            fc[dest] = contacts[start:start + len(rows)]
            if pose is not None and frame is not None:
                p, q = self.raw_slices[self.pose[0]], self.raw_slices[self.pose[1]]
                first = offsets[np.searchsorted(offsets, ticks, side="right") - 1]
                m = quat_to_matrix(rows[:, q].astype(np.float64))
                rel = rows[:, p].astype(np.float64) - np.asarray(base[first][:, p], dtype=np.float64)
                pose[dest] = np.concatenate([rel, matrix_to_rot6d(m)], axis=1)
                # as a control frame: (R row-major, (Rᵀp)ᵀ)
                frame[dest] = np.concatenate([m.reshape(len(rows), 9), np.einsum("ti,tij->tj", rel, m)], axis=1)
        act = ((np.asarray(actions, dtype=np.float64) - a_mean) / a_std).astype(np.float32)
        return _Tables(
            stride=r, per_residue=per_residue, history=self.spec.history, targets=self.spec.horizon + 1,
            contacts=self.spec.contact_horizon, x_rows=fx, y_rows=fy, contact_rows=fc,
            x=_windows(fx, self.spec.history), y=_windows(fy, self.spec.horizon + 1),
            contact=_windows(fc, self.spec.contact_horizon) if self.spec.contact_horizon else None,
            action=act, contact_width=contacts.shape[1], pose=pose, frame=frame,
            x_pose=_PoseColumns.of(x_mean, x_std, x_pos, x_rot), y_pose=_PoseColumns.of(y_mean, y_std, y_pos, y_rot))

    def gather(self, tables: _Tables, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, action, contact) of the windows at ``anchors`` from :meth:`tables`."""
        n = tables.history
        quotient, residue = np.divmod(anchors - self.spec.past_ticks, tables.stride)
        start = residue * tables.per_residue + quotient
        # window rows run from start to start + N − 1 + max(M + 1, J); outside the tables is not a window
        future_rows = max(tables.targets, tables.contacts)
        if len(start) and (quotient.min() < 0 or quotient.max() + n - 1 + future_rows > tables.per_residue
                           or anchors.max() >= len(tables.action)):
            raise OscError("an anchor is outside the store's ticks (use anchors from `anchors` or `split`)")
        if tables.pose is not None and tables.frame is not None:
            xp, yp = tables.x_pose, tables.y_pose
            return gather_posed(tables.x_rows, tables.y_rows, tables.pose, tables.frame, tables.contact_rows,
                                tables.action, start, anchors, n, tables.targets, tables.contacts,
                                xp.cols, xp.mean, xp.inv, yp.cols, yp.mean, yp.inv)
        act = np.take(tables.action, anchors, axis=0)
        contact = tables.contact[start + (n - 1)] if tables.contact is not None else \
            np.zeros((len(anchors), 0, tables.contact_width), dtype=bool)
        return tables.x[start], tables.y[start + (n - 1)], act, contact


def _zeroed(shape: tuple[int, int], dtype: type) -> np.ndarray:
    """A zero-filled table. ``np.empty`` + fill, not ``np.zeros``: numpy advises transparent huge
    pages for large ``empty`` buffers but not for ``zeros`` (calloc), and with 4 KiB pages the random
    window reads of :meth:`_Plan.gather` miss the TLB far more often (gathers about 15 % slower)."""
    table = np.empty(shape, dtype=dtype)
    table.fill(0)
    return table


def _windows(table: np.ndarray, length: int) -> np.ndarray:
    """Read-only view ``(rows - length + 1, length, F)`` of a table: window i is rows i … i+length-1."""
    rows, width = table.shape
    step = table.strides[0]
    return np.lib.stride_tricks.as_strided(table, (rows - length + 1, length, width), (step, step, table.strides[1]),
                                           writeable=False)


@dataclass
class _PoseColumns:
    """Where the 9 control-frame pose features (p, then the 6-D rotation) go in a feature row
    (column, or −1 where the spec lacks the field), and their normalisation."""

    mean: np.ndarray
    inv: np.ndarray
    cols: np.ndarray

    @classmethod
    def of(cls, mean: np.ndarray, std: np.ndarray, pos: slice | None, rot: slice | None) -> _PoseColumns:
        m, sd, cols = np.zeros(9, np.float32), np.ones(9, np.float32), np.full(9, -1, np.int64)
        for d, s in ((pos, slice(0, 3)), (rot, slice(3, 9))):
            if d is not None:
                m[s], sd[s], cols[s] = mean[d], std[d], np.arange(d.start, d.stop)
        return cls(m, (1.0 / sd).astype(np.float32), cols)


@dataclass
class _Tables:
    """The per-tick tables of one normalisation (see :meth:`_Plan.tables`), with window views."""

    stride: int
    per_residue: int
    history: int
    targets: int
    contacts: int
    x_rows: np.ndarray
    y_rows: np.ndarray
    contact_rows: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray | None
    action: np.ndarray
    contact_width: int
    pose: np.ndarray | None
    frame: np.ndarray | None
    x_pose: _PoseColumns
    y_pose: _PoseColumns


class _Moments:
    """Column means and population standard deviations accumulated chunk by chunk (Chan et al.)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean: np.ndarray | None = None
        self.m2: np.ndarray | None = None

    def add(self, rows: np.ndarray) -> None:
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
        assert self.mean is not None and self.m2 is not None
        return self.mean, np.sqrt(self.m2 / self.n)


class WindowFeaturizer:
    """Eq. 1 windows from raw per-tick rows, for live control loops and replays of logged runs.

    Rows are the layout fields a spec needs, flattened and concatenated in layout order
    (:attr:`raw_fields`, float32), exactly as a window store's base array holds them; the
    features are computed the way store statistics are, so a live loop and a replay of its log
    produce identical windows.
    """

    def __init__(self, spec: WindowSpec) -> None:
        spec.validate()
        self.spec = spec
        self.raw_fields = _raw_fields(spec)
        self.width = spec.layout.width(self.raw_fields)
        self._plan = _Plan(spec, self.raw_fields)

    def rows(self, episode: Episode) -> np.ndarray:
        """The raw rows ``(T, width)`` of an episode."""
        return episode.flat(self.raw_fields)

    def rows_of(self, fields: Mapping[str, np.ndarray]) -> np.ndarray:
        """Raw rows ``(..., width)`` from field values with any leading shape (float32, as a logged
        episode stores them); an :class:`OscError` names the fields the spec needs but ``fields`` lacks."""
        missing = [n for n in self.raw_fields if n not in fields]
        if missing:
            raise OscError(f"the window spec needs field(s) {', '.join(missing)}, which the states lack")
        parts = []
        for n in self.raw_fields:
            v = np.asarray(fields[n], dtype=np.float32)
            shape = self.spec.layout.field(n).shape
            parts.append(v.reshape(*v.shape[:v.ndim - len(shape)], -1))
        return np.concatenate(parts, axis=-1)

    def resting_inputs(self, rows: np.ndarray) -> np.ndarray:
        """Encoder inputs ``(n, N, Fin)`` of states held still: each raw row ``(n, width)`` repeated
        over the whole history (the encoding of a resting state, e.g. a reach's start or goal)."""
        rows = np.asarray(rows, dtype=np.float32).reshape(-1, self.width)
        span = self.spec.past_ticks + 1
        base = np.repeat(rows, span, axis=0)
        return self.inputs(base, np.arange(len(rows)) * span + self.spec.past_ticks)

    def features(self, base: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised encoder inputs ``(B, N, Fin)`` and targets ``(B, M+1, Ftgt)`` at ``anchors``.

        ``base`` holds raw rows; every anchor needs r(N-1) rows before it and the target horizon
        after it (for encoder inputs alone, pass rows up to the anchor and ignore the targets).
        """
        return self._plan.features(base, np.asarray(anchors, dtype=np.int64))

    def inputs(self, base: np.ndarray, anchors: np.ndarray) -> np.ndarray:
        """Encoder inputs only ``(B, N, Fin)``: rows after the anchors are not needed."""
        anchors = np.asarray(anchors, dtype=np.int64)
        need = int(anchors.max()) + self.spec.future_ticks + 1 if len(anchors) else 0
        if need > len(base):
            base = np.concatenate([base, np.repeat(base[-1:], need - len(base), axis=0)])
        return self._plan.features(base, anchors)[0]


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
    x_acc, y_acc = _Moments(), _Moments()
    for chunk in np.array_split(sample, max(1, len(sample) // 1024)):
        x, y = plan.features(base, chunk)
        x_acc.add(x.reshape(-1, x.shape[-1]))
        y_acc.add(y.reshape(-1, y.shape[-1]))
    train_ticks = np.concatenate([np.arange(offsets[e], offsets[e + 1]) for e in train_eps])
    a_all = np.asarray(actions[train_ticks], dtype=np.float64)
    (x_mean, x_raw_std), (y_mean, y_raw_std) = x_acc.result(), y_acc.result()
    a_mean = a_all.mean(0)
    x_std, y_std, a_std = safe_std(x_raw_std, x_mean), safe_std(y_raw_std, y_mean), safe_std(a_all.std(0), a_mean)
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
