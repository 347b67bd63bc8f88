"""LeRobot v3.0 reader with pyarrow alone: episodes back from the parquet files, bit-identical per field."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ...errors import FormatError, NotADatasetError, OscError
from ...layout import Episode, Layout
from .features import CODEBASE_VERSION, DATA_PATH, INFO_PATH, TASKS_PATH, arrow_type, features_for_layout, info_features


def _read_parquet(path: Path, what: str, columns: list[str] | None = None) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as e:
        raise FormatError(f"unreadable {what} parquet ({str(e).splitlines()[0]})", path=path) from None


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
            raise FormatError(f"not valid JSON ({e})", path=info_path) from None
        if not isinstance(info, dict):
            raise FormatError("not a JSON object", path=info_path)
        version = info.get("codebase_version")
        if version != CODEBASE_VERSION:
            raise FormatError(f"LeRobot codebase_version {version!r}, "
                              f"this reader reads {CODEBASE_VERSION!r}", path=self.root)
        self.info: dict[str, Any] = info
        if info.get("fps") != layout.rate_hz:
            raise FormatError(f"fps {info.get('fps')!r} does not match the {layout.robot} layout "
                              f"rate {layout.rate_hz} Hz", path=self.root)
        self.specs = features_for_layout(layout)
        self._check_features(info.get("features"))
        self._tasks = self._load_tasks()
        self._episodes = self._load_episodes()
        self._file: tuple[Path, pq.ParquetFile, np.ndarray, np.ndarray] | None = None

    def _check_features(self, features: Any) -> None:
        if not isinstance(features, dict):
            raise FormatError("info.json has no features dict", path=self.root)
        expected = info_features(self.specs)
        missing = [k for k in expected if k not in features]
        extra = [k for k in features if k not in expected]
        if missing or extra:
            raise FormatError(f"features do not match the {self.layout.robot} layout (missing: "
                              f"{', '.join(missing) or '-'}; unexpected: {', '.join(extra) or '-'})", path=self.root)
        for k, want in expected.items():
            got = features[k]
            if not isinstance(got, dict) or [got.get(x) for x in ("dtype", "shape", "names")] != [
                    want["dtype"], want["shape"], want["names"]]:
                raise FormatError(f"feature {k} does not match the {self.layout.robot} layout "
                                  f"(dtype/shape/names {want['dtype']} {want['shape']} expected)", path=self.root)

    def _load_tasks(self) -> list[str]:
        path = self.root / TASKS_PATH
        if not path.is_file():
            raise FormatError(f"{TASKS_PATH} missing", path=self.root)
        table = _read_parquet(path, "tasks")
        name = next((c for c in table.column_names if c != "task_index"), None)
        meta = (table.schema.metadata or {}).get(b"pandas")
        if meta:
            try:
                idx = json.loads(meta).get("index_columns") or []
                name = next((c for c in idx if isinstance(c, str) and c in table.column_names), name)
            except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
                pass  # no usable pandas index: the first non-index column holds the tasks
        if name is None or "task_index" not in table.column_names:
            raise FormatError("expected a task_index column and the task strings", path=path)
        order = np.argsort(table["task_index"].to_numpy())
        tasks = [str(t) for t in np.asarray(table[name].to_pylist(), dtype=object)[order]]
        if table["task_index"].to_numpy()[order].tolist() != list(range(len(tasks))):
            raise FormatError(f"task_index is not 0..{len(tasks) - 1}", path=path)
        return tasks

    def _load_episodes(self) -> dict[str, np.ndarray]:
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        if not files:
            raise FormatError("no meta/episodes/*/*.parquet files", path=self.root)
        parts = []
        for f in files:
            try:
                schema = pq.read_schema(f) if f.stat().st_size else None
            except (OSError, pa.ArrowException) as e:
                raise FormatError(f"unreadable episodes metadata parquet ({str(e).splitlines()[0]})", path=f) from None
            if schema is None or any(c not in schema.names for c in self._EP_COLUMNS):
                raise FormatError(f"episodes metadata lacks columns {', '.join(self._EP_COLUMNS)}", path=f)
            parts.append(_read_parquet(f, "episodes metadata", list(self._EP_COLUMNS)))
        try:
            table = pa.concat_tables(parts)
        except pa.ArrowException as e:
            raise FormatError(f"meta/episodes files do not fit together ({str(e).splitlines()[0]})",
                              path=self.root) from None
        cols = {c: table[c].to_numpy() for c in self._EP_COLUMNS}
        n = len(cols["episode_index"])
        if cols["episode_index"].tolist() != list(range(n)):
            raise FormatError(f"meta/episodes rows are not episodes 0..{n - 1} in order", path=self.root)
        if n != self.info.get("total_episodes"):
            raise FormatError(f"info.json total_episodes {self.info.get('total_episodes')} "
                              f"but meta/episodes has {n} rows", path=self.root)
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
            raise FormatError("data file missing", path=path)
        try:
            pf = pq.ParquetFile(path)
            episode_index = pf.read(columns=["episode_index"])["episode_index"].to_numpy()
        except (OSError, pa.ArrowException, KeyError) as e:
            raise FormatError(f"unreadable data parquet ({str(e).splitlines()[0]})", path=path) from None
        schema = pf.schema_arrow
        for spec in self.specs:
            want = arrow_type(spec.info())
            if spec.name not in schema.names:
                raise FormatError(f"column {spec.name} missing", path=path)
            got = schema.field(spec.name).type
            same_list = (pa.types.is_list(got) or pa.types.is_large_list(got)) and pa.types.is_fixed_size_list(
                want) and got.value_type == want.value_type
            if got != want and not same_list:
                raise FormatError(f"column {spec.name} has type {got}, the {self.layout.robot} layout "
                                  f"needs {want}", path=path)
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
            raise FormatError(f"episode {i} has {len(rows)} contiguous rows here, meta/episodes says {length}",
                              path=path)
        start, stop = int(rows[0]), int(rows[-1]) + 1
        groups = [g for g in range(len(rg_starts) - 1) if rg_starts[g] < stop and rg_starts[g + 1] > start]
        columns = [s.name for s in self.specs] + ["task_index"]
        try:
            table = pf.read_row_groups(groups, columns=columns)
        except (OSError, pa.ArrowException) as ex:
            raise FormatError(f"unreadable data parquet ({str(ex).splitlines()[0]})", path=path) from None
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
            raise FormatError(f"episode {i} has task_index {task_index} outside tasks.parquet", path=path)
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
