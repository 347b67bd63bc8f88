"""LeRobot v3.0 writer with pyarrow alone: episodes streamed into rolling parquet files.

What is written loads offline with ``lerobot.datasets.lerobot_dataset.LeRobotDataset(repo_id,
root=...)`` (spec: ``lerobot-v3.0.md``); the layout ↔ feature mapping is in :mod:`.features`,
the statistics in :mod:`.stats`.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ...errors import DataError, OscError
from ...layout import Episode, Layout
from ..atomic import PendingFile, atomic_file, write_text_atomic
from .features import (
    CODEBASE_VERSION,
    DATA_PATH,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_DATA_FILE_SIZE_IN_MB,
    DEFAULT_FEATURES,
    DEFAULT_VIDEO_FILE_SIZE_IN_MB,
    EPISODES_PATH,
    INFO_PATH,
    STAT_KEYS,
    STATS_PATH,
    TASKS_PATH,
    FeatureSpec,
    chunk_file_advance,
    data_schema,
    episodes_schema,
    features_for_layout,
    info_features,
    tasks_schema,
)
from .stats import Stats, aggregate_stats, feature_stats, stats_to_json

MIB = 1024 * 1024
#: Episode rows buffered per meta/episodes write, as the official writer does.
META_BUFFER = 10


def _write_parquet_atomic(path: Path, table: pa.Table) -> None:
    with atomic_file(path) as tmp:
        pq.write_table(table, tmp, compression="snappy")


class _RollingParquet:
    """Parquet files under a chunk/file template, rolled over by lerobot's size rule.

    A file is written under its temporary name (:class:`~oscdata.io.atomic.PendingFile`) and
    renamed when closed, so no file that looks like a finished parquet file is ever incomplete.
    """

    def __init__(self, root: Path, template: str, schema: pa.Schema, chunks_size: int, limit_bytes: float,
                 use_dictionary: bool | list[str]):
        self.root, self.template, self.schema = root, template, schema
        self.chunks_size, self.limit = chunks_size, limit_bytes
        self.use_dictionary = use_dictionary
        self.chunk = self.file = 0
        self.rows = 0
        self.created: list[Path] = []
        self._writer: pq.ParquetWriter | None = None
        self._sink: pa.NativeFile | None = None
        self._pending: PendingFile | None = None

    @property
    def path(self) -> Path:
        """The final name of the file being written."""
        return self.root / self.template.format(chunk_index=self.chunk, file_index=self.file)

    def full_for(self, rows: int) -> bool:
        """Whether adding ``rows`` rows to the open file reaches the size limit (LD:1410)."""
        if self._writer is None or self.rows == 0:
            return False
        size = self._sink.tell()
        return size + size / self.rows * rows >= self.limit

    def roll(self) -> None:
        """Close the open file and move to the next chunk/file index."""
        self.close()
        self.chunk, self.file = chunk_file_advance(self.chunk, self.file, self.chunks_size)

    def write(self, table: pa.Table) -> None:
        """Append ``table`` as one row group of the open file (opening the next file first if none is)."""
        if self._writer is None:
            self._pending = PendingFile(self.path)
            self._pending.path.parent.mkdir(parents=True, exist_ok=True)
            self._sink = pa.OSFile(str(self._pending.tmp), "wb")
            self._writer = pq.ParquetWriter(self._sink, self.schema, compression="snappy",
                                            use_dictionary=self.use_dictionary)
        self._writer.write_table(table, row_group_size=max(1, table.num_rows))
        self.rows += table.num_rows

    def close(self) -> None:
        """Finish the open file and rename it to its final name."""
        if self._writer is None:
            return
        self._writer.close()
        self._sink.close()
        self._pending.commit()
        self.created.append(self._pending.path)
        self._writer = self._sink = self._pending = None
        self.rows = 0

    def abort(self) -> None:
        """Close without finishing; remove every file this object wrote."""
        if self._writer is not None:
            try:
                self._writer.close()
                self._sink.close()
            except (OSError, pa.ArrowException):
                pass
            self._pending.discard()
            self._writer = self._sink = self._pending = None
        for p in self.created:
            p.unlink(missing_ok=True)
        self.created = []


def _feature_array(spec: FeatureSpec, episode: Episode) -> np.ndarray:
    """The ``(frames, size)`` values of a feature, contiguous, in the feature's dtype."""
    n = len(episode)
    parts = [episode.data[p.field].reshape(n, -1) for p in spec.parts]
    if len(parts) == 1:
        return np.ascontiguousarray(parts[0].astype(spec.dtype, copy=False))
    return np.concatenate([p.astype(spec.dtype, copy=False) for p in parts], axis=1)


def _column(values: np.ndarray) -> pa.Array:
    """Arrow column of ``(frames, size)`` values: plain for size 1, fixed-size list otherwise (spec §3)."""
    n, size = values.shape
    if size == 1:
        return pa.array(values[:, 0])
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), size)


class LeRobotWriter:
    """Stream episodes of one layout into a LeRobot v3.0 dataset at ``root``.

    Episodes are appended one at a time (``add_episode``); ``finalize`` writes tasks, stats and
    ``info.json`` last, so a root without ``meta/info.json`` is never mistaken for a dataset.
    Data files roll over by lerobot's rule once ``data_file_size_mb`` would be reached (an episode
    is never split); the same limit applies to ``meta/episodes`` files. Used as a context manager,
    the dataset is finalized on success and every written file removed on error.
    """

    def __init__(self, root: str | Path, layout: Layout, *, robot_type: str | None = None, fps: int | None = None,
                 data_file_size_mb: float = DEFAULT_DATA_FILE_SIZE_IN_MB, chunks_size: int = DEFAULT_CHUNK_SIZE):
        self.root = Path(root)
        self.layout = layout
        if self.root.exists() and (not self.root.is_dir() or any(self.root.iterdir())):
            raise OscError(f"{self.root}: exists and is not an empty directory")
        fps = layout.rate_hz if fps is None else fps
        if isinstance(fps, bool) or int(fps) != fps or fps != layout.rate_hz:
            raise OscError(f"fps {fps!r} does not match the {layout.robot} layout rate {layout.rate_hz} Hz")
        if not data_file_size_mb > 0:
            raise OscError(f"data_file_size_mb must be positive, got {data_file_size_mb}")
        if not (isinstance(chunks_size, int) and 1 <= chunks_size <= DEFAULT_CHUNK_SIZE):
            raise OscError(f"chunks_size must be an integer in 1..{DEFAULT_CHUNK_SIZE}, got {chunks_size!r}")
        self.fps = int(fps)
        self.robot_type = layout.robot_type if robot_type is None else robot_type
        self.data_file_size_mb = data_file_size_mb
        self.chunks_size = chunks_size
        self.specs = features_for_layout(layout)
        self.features = info_features(self.specs)
        self._created_root = not self.root.exists()
        self.root.mkdir(parents=True, exist_ok=True)
        limit = data_file_size_mb * MIB
        # dictionary pages only pay off for the low-cardinality index columns
        self._data = _RollingParquet(self.root, DATA_PATH, data_schema(self.features), chunks_size, limit,
                                     ["episode_index", "task_index"])
        self._meta = _RollingParquet(self.root, EPISODES_PATH, episodes_schema(self.features), chunks_size, limit,
                                     True)
        self._meta_rows: list[dict[str, Any]] = []
        self._tasks: dict[str, int] = {}
        self._stats: list[dict[str, Stats]] = []
        self.num_frames = 0
        self._state = "open"

    @property
    def num_episodes(self) -> int:
        """Episodes added so far."""
        return len(self._stats)

    def __enter__(self) -> LeRobotWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            if self._state == "open":
                self.finalize()
        else:
            self.abort()

    def add_episode(self, episode: Episode) -> int:
        """Append one episode; returns its episode index."""
        if self._state != "open":
            raise OscError(f"{self.root}: writer is {self._state}; no more episodes can be added")
        if episode.layout.robot != self.layout.robot:
            raise DataError(f"episode of robot {episode.layout.robot} added to a {self.layout.robot} LeRobot dataset")
        n = len(episode)
        if n == 0:
            raise DataError("episode has no ticks")
        ep_index = self.num_episodes
        start = self.num_frames
        task_index = self._tasks.get(episode.task, len(self._tasks))
        values = {s.name: _feature_array(s, episode) for s in self.specs}
        frame_index = np.arange(n, dtype=np.int64)
        defaults = {
            "timestamp": (frame_index / self.fps).astype(np.float32),
            "frame_index": frame_index,
            "episode_index": np.full(n, ep_index, dtype=np.int64),
            "index": np.arange(start, start + n, dtype=np.int64),
            "task_index": np.full(n, task_index, dtype=np.int64),
        }
        # stats of timestamp from the float64 k/fps, as lerobot computes them before the float32 cast
        inputs = {**values, "timestamp": frame_index / self.fps,
                  **{k: defaults[k] for k in list(DEFAULT_FEATURES)[1:]}}
        stats = {name: feature_stats(v, name) for name, v in inputs.items()}  # raises before anything is written
        arrays = [_column(values[s.name]) for s in self.specs] + [pa.array(defaults[k]) for k in DEFAULT_FEATURES]
        table = pa.Table.from_arrays(arrays, schema=self._data.schema)
        if self._data.full_for(n):
            self._data.roll()
        try:
            self._data.write(table)
        except BaseException:
            # the open data file may hold part of this episode: the dataset cannot be finished
            self._state = "failed"
            raise

        row: dict[str, Any] = {
            "episode_index": ep_index,
            "tasks": [episode.task],
            "length": n,
            "data/chunk_index": self._data.chunk,
            "data/file_index": self._data.file,
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for feat, st in stats.items():
            for key in STAT_KEYS:
                row[f"stats/{feat}/{key}"] = st[key].tolist()
        self._tasks.setdefault(episode.task, task_index)
        self._add_meta_row(row)
        self._stats.append(stats)
        self.num_frames += n
        return ep_index

    def _add_meta_row(self, row: dict[str, Any]) -> None:
        if self._meta.full_for(1):
            self._flush_meta()
            self._meta.roll()
        row["meta/episodes/chunk_index"] = self._meta.chunk
        row["meta/episodes/file_index"] = self._meta.file
        self._meta_rows.append(row)
        if len(self._meta_rows) >= META_BUFFER:
            self._flush_meta()

    def _flush_meta(self) -> None:
        if self._meta_rows:
            self._meta.write(pa.Table.from_pylist(self._meta_rows, schema=self._meta.schema))
            self._meta_rows = []

    def finalize(self) -> dict[str, Any]:
        """Close all files and write tasks, stats and (last) ``info.json``; returns the info dict."""
        if self._state != "open":
            raise OscError(f"{self.root}: writer is already {self._state}")
        if not self._stats:
            self.abort()
            raise DataError(f"{self.root}: no episodes were added; a LeRobot dataset needs at least one")
        try:
            self._data.close()
            self._flush_meta()
            self._meta.close()
            tasks = sorted(self._tasks.items(), key=lambda kv: kv[1])
            _write_parquet_atomic(self.root / TASKS_PATH, pa.Table.from_arrays(
                [pa.array([i for _, i in tasks], pa.int64()), pa.array([t for t, _ in tasks], pa.large_string())],
                schema=tasks_schema()))
            stats = stats_to_json(aggregate_stats(self._stats))
            write_text_atomic(self.root / STATS_PATH, json.dumps(stats, indent=4))
            info = self.info()
            write_text_atomic(self.root / INFO_PATH, json.dumps(info, indent=4))
        except BaseException:
            self.abort()
            raise
        self._state = "finalized"
        return info

    def info(self) -> dict[str, Any]:
        """The ``info.json`` content for the episodes added so far (spec §2)."""
        size: float = self.data_file_size_mb
        return {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": self.robot_type,
            "total_episodes": self.num_episodes,
            "total_frames": self.num_frames,
            "total_tasks": len(self._tasks),
            "chunks_size": self.chunks_size,
            "data_files_size_in_mb": int(size) if float(size).is_integer() else size,
            "video_files_size_in_mb": DEFAULT_VIDEO_FILE_SIZE_IN_MB,
            "fps": self.fps,
            "splits": {"train": f"0:{self.num_episodes}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": self.features,
        }

    def abort(self) -> None:
        """Stop writing and remove every file written so far (the root too if the writer created it)."""
        if self._state == "aborted":
            return
        self._data.abort()
        self._meta.abort()
        for rel in (TASKS_PATH, STATS_PATH, INFO_PATH):
            (self.root / rel).unlink(missing_ok=True)
        for sub in sorted((p for p in self.root.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
            if not any(sub.iterdir()):
                sub.rmdir()
        if self._created_root and self.root.is_dir() and not any(self.root.iterdir()):
            self.root.rmdir()
        self._state = "aborted"


def write_lerobot(root: str | Path, layout: Layout, episodes: Iterable[Episode], **kwargs: Any) -> dict[str, Any]:
    """Write ``episodes`` as a LeRobot v3.0 dataset at ``root``; returns the info dict.

    ``kwargs`` go to :class:`LeRobotWriter` (``robot_type``, ``fps``, ``data_file_size_mb``, ``chunks_size``).
    """
    with LeRobotWriter(root, layout, **kwargs) as writer:
        for ep in episodes:
            writer.add_episode(ep)
        return writer.finalize()
