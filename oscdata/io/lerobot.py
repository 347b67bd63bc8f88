"""LeRobot v3.0 datasets with pyarrow alone: a streaming writer, a reader and a validator.

The layout ↔ feature mapping is in :mod:`.lerobot_features`, the statistics in :mod:`.lerobot_stats`
and the validator in :mod:`.lerobot_validate`. What is written loads offline with
``lerobot.datasets.lerobot_dataset.LeRobotDataset(repo_id, root=...)`` (spec: ``lerobot-v3.0.md``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DataError, FormatError, NotADatasetError, OscError
from ..layout import Episode, Layout
from .lerobot_features import (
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
    arrow_type,
    chunk_file_advance,
    data_schema,
    episodes_schema,
    features_for_layout,
    info_features,
    tasks_schema,
)
from .lerobot_stats import Stats, aggregate_stats, feature_stats, stats_to_json
from .lerobot_validate import validate_lerobot

__all__ = [
    "LeRobotReader",
    "LeRobotWriter",
    "features_for_layout",
    "read_lerobot",
    "validate_lerobot",
    "write_lerobot",
]

MIB = 1024 * 1024
#: Episode rows buffered per meta/episodes write, as the official writer does.
META_BUFFER = 10
PARTIAL = ".partial"


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + PARTIAL)
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_parquet_atomic(path: Path, table: pa.Table) -> None:
    tmp = path.with_name(path.name + PARTIAL)
    pq.write_table(table, tmp, compression="snappy")
    os.replace(tmp, path)


class _RollingParquet:
    """Parquet files under a chunk/file template, rolled over by lerobot's size rule.

    A file is written as ``<name>.partial`` and renamed when closed, so no file that looks like a
    finished parquet file is ever incomplete.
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
        self._path: Path | None = None

    @property
    def path(self) -> Path:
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
        if self._writer is None:
            self._path = self.path
            self._path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self._path.with_name(self._path.name + PARTIAL)
            self._sink = pa.OSFile(str(tmp), "wb")
            self._writer = pq.ParquetWriter(self._sink, self.schema, compression="snappy",
                                            use_dictionary=self.use_dictionary)
        self._writer.write_table(table, row_group_size=max(1, table.num_rows))
        self.rows += table.num_rows

    def close(self) -> None:
        if self._writer is None:
            return
        self._writer.close()
        self._sink.close()
        tmp = self._path.with_name(self._path.name + PARTIAL)
        os.replace(tmp, self._path)
        self.created.append(self._path)
        self._writer = self._sink = None
        self.rows = 0

    def abort(self) -> None:
        """Close without finishing; remove every file this object wrote."""
        if self._writer is not None:
            try:
                self._writer.close()
                self._sink.close()
            except (OSError, pa.ArrowException):
                pass
            self._path.with_name(self._path.name + PARTIAL).unlink(missing_ok=True)
            self._writer = self._sink = None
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
            _write_text_atomic(self.root / STATS_PATH, json.dumps(stats, indent=4))
            info = self.info()
            _write_text_atomic(self.root / INFO_PATH, json.dumps(info, indent=4))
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
            for p in (self.root / rel, self.root / (rel + PARTIAL)):
                p.unlink(missing_ok=True)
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


def _read_parquet(path: Path, what: str, columns: list[str] | None = None) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as e:
        raise FormatError(f"{path}: unreadable {what} parquet ({str(e).splitlines()[0]})") from None


class LeRobotReader:
    """Read a LeRobot v3.0 dataset written for ``layout`` back into episodes, bit-identical per field."""

    _EP_COLUMNS = ("episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                   "dataset_to_index")

    def __init__(self, root: str | Path, layout: Layout):
        self.root = Path(root)
        self.layout = layout
        if not self.root.is_dir():
            raise NotADatasetError(self.root, "not a directory")
        info_path = self.root / INFO_PATH
        if not info_path.is_file():
            raise NotADatasetError(self.root, f"not a LeRobot dataset (no {INFO_PATH})")
        try:
            info = json.loads(info_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise FormatError(f"{info_path}: not valid JSON ({e})") from None
        if not isinstance(info, dict):
            raise FormatError(f"{info_path}: not a JSON object")
        version = info.get("codebase_version")
        if version != CODEBASE_VERSION:
            raise FormatError(f"{self.root}: LeRobot codebase_version {version!r}, "
                              f"this reader reads {CODEBASE_VERSION!r}")
        self.info: dict[str, Any] = info
        if info.get("fps") != layout.rate_hz:
            raise FormatError(f"{self.root}: fps {info.get('fps')!r} does not match the {layout.robot} layout "
                              f"rate {layout.rate_hz} Hz")
        self.specs = features_for_layout(layout)
        self._check_features(info.get("features"))
        self._tasks = self._load_tasks()
        self._episodes = self._load_episodes()
        self._file: tuple[Path, pq.ParquetFile, np.ndarray, np.ndarray] | None = None

    def _check_features(self, features: Any) -> None:
        if not isinstance(features, dict):
            raise FormatError(f"{self.root}: info.json has no features dict")
        expected = info_features(self.specs)
        missing = [k for k in expected if k not in features]
        extra = [k for k in features if k not in expected]
        if missing or extra:
            raise FormatError(f"{self.root}: features do not match the {self.layout.robot} layout "
                              f"(missing: {', '.join(missing) or '-'}; unexpected: {', '.join(extra) or '-'})")
        for k, want in expected.items():
            got = features[k]
            if not isinstance(got, dict) or [got.get(x) for x in ("dtype", "shape", "names")] != [
                    want["dtype"], want["shape"], want["names"]]:
                raise FormatError(f"{self.root}: feature {k} does not match the {self.layout.robot} layout "
                                  f"(dtype/shape/names {want['dtype']} {want['shape']} expected)")

    def _load_tasks(self) -> list[str]:
        path = self.root / TASKS_PATH
        if not path.is_file():
            raise FormatError(f"{self.root}: {TASKS_PATH} missing")
        table = _read_parquet(path, "tasks")
        name = next((c for c in table.column_names if c != "task_index"), None)
        meta = (table.schema.metadata or {}).get(b"pandas")
        if meta:
            try:
                idx = json.loads(meta).get("index_columns") or []
                name = next((c for c in idx if isinstance(c, str) and c in table.column_names), name)
            except json.JSONDecodeError:
                pass
        if name is None or "task_index" not in table.column_names:
            raise FormatError(f"{path}: expected a task_index column and the task strings")
        order = np.argsort(table["task_index"].to_numpy())
        tasks = [str(t) for t in np.asarray(table[name].to_pylist(), dtype=object)[order]]
        if table["task_index"].to_numpy()[order].tolist() != list(range(len(tasks))):
            raise FormatError(f"{path}: task_index is not 0..{len(tasks) - 1}")
        return tasks

    def _load_episodes(self) -> dict[str, np.ndarray]:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise FormatError(f"{self.root}: no meta/episodes/*/*.parquet files")
        parts = []
        for f in files:
            schema = pq.read_schema(f) if f.stat().st_size else None
            if schema is None or any(c not in schema.names for c in self._EP_COLUMNS):
                raise FormatError(f"{f}: episodes metadata lacks columns {', '.join(self._EP_COLUMNS)}")
            parts.append(_read_parquet(f, "episodes metadata", list(self._EP_COLUMNS)))
        table = pa.concat_tables(parts)
        cols = {c: table[c].to_numpy() for c in self._EP_COLUMNS}
        n = len(cols["episode_index"])
        if cols["episode_index"].tolist() != list(range(n)):
            raise FormatError(f"{self.root}: meta/episodes rows are not episodes 0..{n - 1} in order")
        if n != self.info.get("total_episodes"):
            raise FormatError(f"{self.root}: info.json total_episodes {self.info.get('total_episodes')} "
                              f"but meta/episodes has {n} rows")
        return cols

    @property
    def num_episodes(self) -> int:
        """Number of episodes."""
        return len(self._episodes["episode_index"])

    def __len__(self) -> int:
        return self.num_episodes

    def _open(self, chunk: int, file: int) -> tuple[Path, pq.ParquetFile, np.ndarray, np.ndarray]:
        path = self.root / DATA_PATH.format(chunk_index=chunk, file_index=file)
        if self._file is not None and self._file[0] == path:
            return self._file
        if not path.is_file():
            raise FormatError(f"{path}: data file missing")
        try:
            pf = pq.ParquetFile(path)
            episode_index = pf.read(columns=["episode_index"])["episode_index"].to_numpy()
        except (OSError, pa.ArrowException, KeyError) as e:
            raise FormatError(f"{path}: unreadable data parquet ({str(e).splitlines()[0]})") from None
        schema = pf.schema_arrow
        for spec in self.specs:
            want = arrow_type(spec.info())
            if spec.name not in schema.names:
                raise FormatError(f"{path}: column {spec.name} missing")
            got = schema.field(spec.name).type
            same_list = (pa.types.is_list(got) or pa.types.is_large_list(got)) and pa.types.is_fixed_size_list(
                want) and got.value_type == want.value_type
            if got != want and not same_list:
                raise FormatError(f"{path}: column {spec.name} has type {got}, the {self.layout.robot} layout "
                                  f"needs {want}")
        rg_starts = np.cumsum([0] + [pf.metadata.row_group(i).num_rows for i in range(pf.metadata.num_row_groups)])
        self._file = (path, pf, episode_index, rg_starts)
        return self._file

    def read_episode(self, i: int) -> Episode:
        """Episode ``i`` (0-based)."""
        if not 0 <= i < self.num_episodes:
            raise OscError(f"{self.root}: no episode {i} (dataset has {self.num_episodes})")
        e = self._episodes
        path, pf, ep_col, rg_starts = self._open(int(e["data/chunk_index"][i]), int(e["data/file_index"][i]))
        rows = np.flatnonzero(ep_col == i)
        length = int(e["length"][i])
        if len(rows) != length or (length and rows[-1] - rows[0] + 1 != length):
            raise FormatError(f"{path}: episode {i} has {len(rows)} contiguous rows here, meta/episodes says {length}")
        start, stop = int(rows[0]), int(rows[-1]) + 1
        groups = [g for g in range(len(rg_starts) - 1) if rg_starts[g] < stop and rg_starts[g + 1] > start]
        columns = [s.name for s in self.specs] + ["task_index"]
        try:
            table = pf.read_row_groups(groups, columns=columns)
        except (OSError, pa.ArrowException) as ex:
            raise FormatError(f"{path}: unreadable data parquet ({str(ex).splitlines()[0]})") from None
        table = table.slice(start - int(rg_starts[groups[0]]), length)
        return self._to_episode(table, path, i)

    def _to_episode(self, table: pa.Table, path: Path, i: int) -> Episode:
        n = table.num_rows
        data: dict[str, np.ndarray] = {}
        for spec in self.specs:
            col = table[spec.name].combine_chunks()
            if spec.size == 1:
                values = col.to_numpy(zero_copy_only=False).reshape(n, 1)
            else:
                if not pa.types.is_fixed_size_list(col.type):
                    col = col.cast(pa.list_(col.type.value_type, spec.size))
                values = col.flatten().to_numpy(zero_copy_only=False).reshape(n, spec.size)
            for part in spec.parts:
                f = self.layout.field(part.field)
                data[f.name] = np.ascontiguousarray(values[:, part.start:part.stop].reshape(n, *f.shape),
                                                    dtype=f.np_dtype)
        task_index = int(table["task_index"][0].as_py()) if n else 0
        if not 0 <= task_index < len(self._tasks):
            raise FormatError(f"{path}: episode {i} has task_index {task_index} outside tasks.parquet")
        return Episode(self.layout, data, task=self._tasks[task_index])

    def episodes(self) -> Iterator[Episode]:
        """All episodes in index order."""
        for i in range(self.num_episodes):
            yield self.read_episode(i)

    __iter__ = episodes


def read_lerobot(root: str | Path, layout: Layout) -> Iterator[Episode]:
    """The episodes of the LeRobot v3.0 dataset at ``root`` in index order.

    The root and its metadata are checked at once (errors raise here, not on first iteration).
    """
    return LeRobotReader(root, layout).episodes()
