"""Validation of LeRobot v3.0 dataset roots: every invariant of the spec's §2, §4–§7 and §12 checklist."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ..layout import Layout
from .lerobot_features import (
    CODEBASE_VERSION,
    DATA_PATH,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FEATURES,
    EPISODES_PATH,
    INFO_PATH,
    STAT_KEYS,
    STATS_PATH,
    TASKS_PATH,
    VIDEO_PATH,
    VISUAL_DTYPES,
    arrow_type,
    episodes_schema,
    feature_size,
    features_for_layout,
    info_features,
    stat_shape,
)
from .lerobot_stats import aggregate_stats

INFO_KEYS = ("codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
             "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path",
             "features")
EPISODE_CORE = ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                "dataset_to_index", "meta/episodes/chunk_index", "meta/episodes/file_index")
FILE_RE = re.compile(r"chunk-(\d{3,})/file-(\d{3,})\.parquet")
RTOL = 1e-6


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= RTOL * np.maximum(np.abs(a), np.abs(b)) + 1e-9))


def _innermost(t: pa.DataType) -> pa.DataType:
    while pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t):
        t = t.value_type
    return t


def _values(col: pa.ChunkedArray | pa.Array, size: int) -> np.ndarray:
    """``(rows, size)`` numpy values of a scalar or list column."""
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if pa.types.is_fixed_size_list(arr.type) or pa.types.is_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(-1, size)


@dataclass
class _Run:
    """One episode's rows in the data files."""

    episode: int
    start: int  # global row position
    length: int
    chunk: int
    file: int
    task_indices: list[int] = field(default_factory=list)


class _Validator:
    def __init__(self, root: Path, layout: Layout | None):
        self.root, self.layout = root, layout
        self.problems: list[str] = []
        self.info: dict[str, Any] = {}
        self.features: dict[str, dict[str, Any]] = {}
        self.fps: int | None = None
        self.tasks: list[str] | None = None
        self.runs: list[_Run] = []
        self.total_rows = 0
        self.data_ok = False
        # per-episode min/max of each numeric feature as read from data: {feature: (mins, maxs)}
        self.data_minmax: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self.ep_stats: list[dict[str, dict[str, np.ndarray]]] | None = None

    def add(self, where: str, what: str) -> None:
        self.problems.append(f"{where}: {what}")

    def run(self) -> list[str]:
        if not self.root.is_dir():
            return [f"{self.root}: not a directory"]
        if not self._check_info():
            return self.problems
        self._check_features()
        self._check_tasks()
        self._check_data()
        self._check_episodes()
        self._check_stats()
        self._check_videos()
        return self.problems

    # §2 info.json
    def _check_info(self) -> bool:
        path = self.root / INFO_PATH
        if not path.is_file():
            self.add(INFO_PATH, "missing (not a LeRobot dataset root)")
            return False
        try:
            info = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            self.add(INFO_PATH, f"not valid JSON ({e})")
            return False
        if not isinstance(info, dict):
            self.add(INFO_PATH, "not a JSON object")
            return False
        self.info = info
        for k in INFO_KEYS:
            if k not in info:
                self.add(INFO_PATH, f"key {k} missing")
        for k in ("total_chunks", "total_videos"):
            if k in info:
                self.add(INFO_PATH, f"key {k} is a v2.1 key, not part of v3.0")
        if info.get("codebase_version") != CODEBASE_VERSION:
            self.add(INFO_PATH, f"codebase_version {info.get('codebase_version')!r}, expected {CODEBASE_VERSION!r}")
        fps = info.get("fps")
        if not (_is_int(fps) and fps > 0):
            self.add(INFO_PATH, f"fps {fps!r} is not a positive int")
        else:
            self.fps = fps
        for k in ("total_episodes", "total_frames", "total_tasks"):
            if k in info and not (_is_int(info[k]) and info[k] >= 0):
                self.add(INFO_PATH, f"{k} {info[k]!r} is not a non-negative int")
        cs = info.get("chunks_size")
        if "chunks_size" in info and not (_is_int(cs) and 1 <= cs <= DEFAULT_CHUNK_SIZE):
            self.add(INFO_PATH, f"chunks_size {cs!r} is not an int in 1..{DEFAULT_CHUNK_SIZE}")
        for k in ("data_files_size_in_mb", "video_files_size_in_mb"):
            if k in info and not (_is_number(info[k]) and info[k] > 0):
                self.add(INFO_PATH, f"{k} {info[k]!r} is not a positive number")
        rt = info.get("robot_type")
        if rt is not None and not isinstance(rt, str):
            self.add(INFO_PATH, f"robot_type {rt!r} is neither a string nor null")
        n = info.get("total_episodes")
        if _is_int(n) and info.get("splits") != {"train": f"0:{n}"}:
            self.add(INFO_PATH, f"splits {info.get('splits')!r}, expected {{'train': '0:{n}'}}")
        if "data_path" in info and info["data_path"] != DATA_PATH:
            self.add(INFO_PATH, f"data_path {info['data_path']!r}, expected {DATA_PATH!r}")
        feats = info.get("features")
        if not isinstance(feats, dict) or not feats:
            self.add(INFO_PATH, "features is not a non-empty dict")
            return True
        has_video = any(isinstance(v, dict) and v.get("dtype") == "video" for v in feats.values())
        want_video = VIDEO_PATH if has_video else None
        if "video_path" in info and info["video_path"] != want_video:
            self.add(INFO_PATH, f"video_path {info['video_path']!r}, expected {want_video!r}")
        return True

    def _check_features(self) -> None:
        feats = self.info.get("features")
        if not isinstance(feats, dict):
            return
        for name, spec in feats.items():
            where = f"{INFO_PATH} feature {name}"
            if "/" in name:
                self.add(where, "name contains '/'")
            if not isinstance(spec, dict):
                self.add(where, "spec is not a dict")
                continue
            dtype, shape, names = spec.get("dtype"), spec.get("shape"), spec.get("names", "absent")
            if not (isinstance(shape, list) and shape and all(_is_int(s) and s > 0 for s in shape)):
                self.add(where, f"shape {shape!r} is not a list of positive ints")
                continue
            try:
                if dtype not in ("string", *VISUAL_DTYPES):
                    np.dtype(dtype)
            except TypeError:
                self.add(where, f"dtype {dtype!r} is not a numpy dtype, string, image or video")
                continue
            if names == "absent":
                self.add(where, "names key missing")
            elif names is not None and not isinstance(names, list | dict):
                self.add(where, f"names {names!r} is neither a list, a dict nor null")
            elif dtype in VISUAL_DTYPES and not (isinstance(names, list) and len(names) == 3):
                self.add(where, "visual features need a 3-element names list (height, width, channels)")
            elif isinstance(names, list) and len(shape) == 1 and dtype not in VISUAL_DTYPES and len(names) != shape[0]:
                self.add(where, f"{len(names)} names for shape {shape}")
            self.features[name] = spec
        for name, spec in DEFAULT_FEATURES.items():
            got = feats.get(name)
            if not isinstance(got, dict):
                self.add(INFO_PATH, f"default feature {name} missing")
            elif got.get("dtype") != spec["dtype"] or got.get("shape") != spec["shape"]:
                self.add(INFO_PATH, f"default feature {name} is {got.get('dtype')} {got.get('shape')}, "
                                    f"expected {spec['dtype']} {spec['shape']}")
        if self.layout is not None:
            self._check_layout(feats)

    def _check_layout(self, feats: dict[str, Any]) -> None:
        layout = self.layout
        want = info_features(features_for_layout(layout))
        for k in want:
            if k not in feats:
                self.add(INFO_PATH, f"feature {k} of the {layout.robot} layout missing")
            elif isinstance(feats[k], dict) and any(feats[k].get(x) != want[k][x] for x in ("dtype", "shape", "names")):
                self.add(INFO_PATH, f"feature {k} does not match the {layout.robot} layout "
                                    f"(expected {want[k]['dtype']} {want[k]['shape']} with its element names)")
        for k in feats:
            if k not in want:
                self.add(INFO_PATH, f"feature {k} is not part of the {layout.robot} layout")
        if self.fps is not None and self.fps != layout.rate_hz:
            self.add(INFO_PATH, f"fps {self.fps} differs from the {layout.robot} layout rate {layout.rate_hz} Hz")

    # §6 tasks.parquet
    def _check_tasks(self) -> None:
        path = self.root / TASKS_PATH
        if not path.is_file():
            self.add(TASKS_PATH, "missing")
            return
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as e:
            self.add(TASKS_PATH, f"unreadable parquet ({str(e).splitlines()[0]})")
            return
        raw = (table.schema.metadata or {}).get(b"pandas")
        index_col = None
        if raw is None:
            self.add(TASKS_PATH, "pandas schema metadata missing (pd.read_parquet would index tasks 0..T-1)")
        else:
            try:
                meta = json.loads(raw)
                idx = meta.get("index_columns")
            except (json.JSONDecodeError, AttributeError):
                self.add(TASKS_PATH, "pandas schema metadata is not valid JSON")
                idx = None
            if isinstance(idx, list) and len(idx) == 1 and isinstance(idx[0], str):
                index_col = idx[0]
                if index_col not in table.column_names:
                    self.add(TASKS_PATH, f"pandas index column {index_col!r} is not a column of the file")
                    index_col = None
            elif idx is not None:
                self.add(TASKS_PATH, f"pandas index_columns {idx!r} does not name one stored task column")
        if "task_index" not in table.column_names:
            self.add(TASKS_PATH, "task_index column missing")
            return
        if table.schema.field("task_index").type != pa.int64():
            self.add(TASKS_PATH, f"task_index is {table.schema.field('task_index').type}, expected int64")
            return
        extra = [c for c in table.column_names if c not in ("task_index", index_col)]
        if extra and index_col is not None:
            self.add(TASKS_PATH, f"unexpected column(s) {', '.join(extra)}")
        ti = table["task_index"].to_numpy(zero_copy_only=False)
        if ti.tolist() != list(range(len(ti))):
            self.add(TASKS_PATH, f"task_index is not 0..{len(ti) - 1} in row order")
        total = self.info.get("total_tasks")
        if _is_int(total) and total != len(ti):
            self.add(INFO_PATH, f"total_tasks {total} but {TASKS_PATH} has {len(ti)} rows")
        if index_col is None:
            return
        t = table.schema.field(index_col).type
        if not (pa.types.is_string(t) or pa.types.is_large_string(t)):
            self.add(TASKS_PATH, f"task column {index_col} is {t}, expected a string column")
            return
        if table[index_col].null_count:
            self.add(TASKS_PATH, "null task strings")
            return
        tasks = [str(s) for s in table[index_col].to_pylist()]
        if len(set(tasks)) != len(tasks):
            self.add(TASKS_PATH, "task strings are not unique")
        self.tasks = tasks

    # §1, §3, §4 data files
    def _files(self, sub: str, template: str) -> list[tuple[Path, int, int]]:
        out = []
        chunks_size = self.info.get("chunks_size")
        for p in sorted((self.root / sub).glob("*/*.parquet")):
            rel = p.relative_to(self.root / sub).as_posix()
            m = FILE_RE.fullmatch(rel)
            if not m:
                self.add(f"{sub}/{rel}", f"name does not follow {template}")
                continue
            c, f = int(m.group(1)), int(m.group(2))
            if template.format(chunk_index=c, file_index=f) != f"{sub}/{rel}":
                self.add(f"{sub}/{rel}", f"name does not follow {template}")
                continue
            if _is_int(chunks_size) and f >= chunks_size:
                self.add(f"{sub}/{rel}", f"file index {f} not below chunks_size {chunks_size}")
            out.append((p, c, f))
        if [(c, f) for _, c, f in out] != sorted((c, f) for _, c, f in out):
            self.add(sub, "sorted file paths are not in chunk/file index order")
        for p in sorted((self.root / sub).glob("*/*")):
            if p.is_file() and p.suffix != ".parquet":
                self.add(p.relative_to(self.root).as_posix(), "stray file (unfinished write?)")
        return out

    def _check_column_type(self, where: str, name: str, got: pa.DataType, feat: dict[str, Any],
                           col: pa.ChunkedArray | None) -> bool:
        want = arrow_type(feat)
        if got == want:
            return True
        if (pa.types.is_fixed_size_list(want) and (pa.types.is_list(got) or pa.types.is_large_list(got))
                and got.value_type == want.value_type):
            if col is not None and not pc.all(pc.equal(pc.list_value_length(col), want.list_size)).as_py():
                self.add(where, f"column {name}: list lengths differ from shape {feat['shape']}")
                return False
            return True
        if len(feat["shape"]) > 1 and _innermost(got) == _innermost(want):
            return True
        self.add(where, f"column {name} has type {got}, expected {want}")
        return False

    def _check_data(self) -> None:
        files = self._files("data", DATA_PATH)
        if not files:
            self.add("data", "no data/*/*.parquet files")
            return
        expect_cols = {k for k, v in self.features.items() if v.get("dtype") != "video"}
        idx_parts, ep_parts, fi_parts, ts_parts, ti_parts = [], [], [], [], []
        file_of_row: list[tuple[int, int, int]] = []  # (rows, chunk, file)
        ok = True
        for path, c, f in files:
            rel = path.relative_to(self.root).as_posix()
            try:
                pf = pq.ParquetFile(path)
                schema = pf.schema_arrow
            except (OSError, pa.ArrowException) as e:
                self.add(rel, f"unreadable parquet ({str(e).splitlines()[0]})")
                ok = False
                continue
            names = list(schema.names)
            missing = sorted(expect_cols - set(names))
            extra = [n for n in names if n not in expect_cols]
            if missing:
                self.add(rel, f"column(s) {', '.join(missing)} missing")
            if extra:
                self.add(rel, f"column(s) {', '.join(extra)} are not features (no extra columns allowed)")
            if len(set(names)) != len(names):
                self.add(rel, "duplicate column names")
            try:
                table = pf.read()
            except (OSError, pa.ArrowException) as e:
                self.add(rel, f"unreadable parquet ({str(e).splitlines()[0]})")
                ok = False
                continue
            for name in names:
                if name not in self.features:
                    continue
                col = table[name]
                if col.null_count:
                    self.add(rel, f"column {name} has {col.null_count} null(s)")
                self._check_column_type(rel, name, schema.field(name).type, self.features[name], col)
            if any(k not in names for k in DEFAULT_FEATURES):
                ok = False
                continue
            try:
                idx_parts.append(table["index"].to_numpy(zero_copy_only=False).astype(np.int64))
                ep_parts.append(table["episode_index"].to_numpy(zero_copy_only=False).astype(np.int64))
                fi_parts.append(table["frame_index"].to_numpy(zero_copy_only=False).astype(np.int64))
                ts_parts.append(table["timestamp"].to_numpy(zero_copy_only=False))
                ti_parts.append(table["task_index"].to_numpy(zero_copy_only=False).astype(np.int64))
            except (pa.ArrowException, ValueError, TypeError):
                ok = False
                continue
            file_of_row.append((table.num_rows, c, f))
            self._collect_minmax(table, ep_parts[-1])
        if not ok or not idx_parts:
            return
        index, episode = np.concatenate(idx_parts), np.concatenate(ep_parts)
        frame, ts, task = np.concatenate(fi_parts), np.concatenate(ts_parts), np.concatenate(ti_parts)
        total = len(index)
        self.total_rows = total
        tf = self.info.get("total_frames")
        if _is_int(tf) and tf != total:
            self.add(INFO_PATH, f"total_frames {tf} but the data files hold {total} rows")
        bad = np.flatnonzero(index != np.arange(total))
        if len(bad):
            self.add("data", f"index is not the row position 0..{total - 1} (first mismatch at row {bad[0]})")
        starts = np.concatenate([[0], np.flatnonzero(np.diff(episode)) + 1])
        lengths = np.diff(np.concatenate([starts, [total]]))
        run_eps = episode[starts]
        if run_eps.tolist() != list(range(len(run_eps))):
            if len(set(run_eps.tolist())) != len(run_eps):
                self.add("data", "an episode's rows are not contiguous")
            else:
                self.add("data", "episode_index runs are not 0, 1, 2, ... in row order")
        n_ep = self.info.get("total_episodes")
        if _is_int(n_ep) and n_ep != len(set(run_eps.tolist())):
            self.add(INFO_PATH, f"total_episodes {n_ep} but the data files hold {len(set(run_eps.tolist()))} episodes")
        # file boundaries: an episode must not continue into the next file
        bounds = np.cumsum([0] + [r for r, _, _ in file_of_row])
        loc = []
        for k, (_, c, f) in enumerate(file_of_row):
            loc += [(c, f)] * int(bounds[k + 1] - bounds[k])
        split = [int(episode[b]) for b in bounds[1:-1] if b > 0 and episode[b] == episode[b - 1]]
        for e in split:
            self.add("data", f"episode {e} is split across data files")
        run_of_row = np.repeat(np.arange(len(starts)), lengths)
        expect_frame = np.arange(total) - starts[run_of_row]
        bad = np.flatnonzero(frame != expect_frame)
        if len(bad):
            self.add("data", f"frame_index is not 0..len-1 within episode {episode[bad[0]]} (row {bad[0]})")
        if self.fps is not None:
            bad = np.flatnonzero(ts != (frame / self.fps).astype(np.float32))
            if len(bad):
                self.add("data", f"timestamp != frame_index/fps at row {bad[0]} "
                                 f"({float(ts[bad[0]])} vs {frame[bad[0]]}/{self.fps})")
        n_tasks = len(self.tasks) if self.tasks is not None else self.info.get("total_tasks")
        if _is_int(n_tasks):
            bad = np.flatnonzero((task < 0) | (task >= n_tasks))
            if len(bad):
                self.add("data", f"task_index {task[bad[0]]} at row {bad[0]} is not a row of {TASKS_PATH}")
        for s, n in zip(starts, lengths, strict=True):
            c, f = loc[s]
            self.runs.append(_Run(int(episode[s]), int(s), int(n), c, f,
                                  list(dict.fromkeys(task[s:s + n].tolist()))))
        self.data_ok = True

    def _collect_minmax(self, table: pa.Table, episode: np.ndarray) -> None:
        """Per-episode min/max of each numeric feature in one data file, to check the stats against."""
        if len(episode) == 0:
            return
        starts = np.concatenate([[0], np.flatnonzero(np.diff(episode)) + 1])
        for name, feat in self.features.items():
            if feat.get("dtype") in ("string", *VISUAL_DTYPES) or name not in table.column_names:
                continue
            try:
                vals = _values(table[name], feature_size(feat))
            except (pa.ArrowException, ValueError, TypeError):
                continue
            if vals.dtype.kind == "f" and not np.isfinite(vals).all():
                self.add("data", f"column {name} has NaN or inf values")
                continue
            mins, maxs = self.data_minmax.setdefault(name, ([], []))
            mins += list(np.minimum.reduceat(vals, starts, axis=0))
            maxs += list(np.maximum.reduceat(vals, starts, axis=0))

    # §5 meta/episodes
    def _check_episodes(self) -> None:
        files = self._files("meta/episodes", EPISODES_PATH)
        if not files:
            self.add("meta/episodes", "no meta/episodes/*/*.parquet files")
            return
        want = episodes_schema(self.features) if self.features else None
        first: pa.Schema | None = None
        tables = []
        for path, c, f in files:
            rel = path.relative_to(self.root).as_posix()
            try:
                table = pq.read_table(path)
            except (OSError, pa.ArrowException) as e:
                self.add(rel, f"unreadable parquet ({str(e).splitlines()[0]})")
                return
            if first is None:
                first = table.schema
            elif not table.schema.equals(first, check_metadata=False):
                self.add(rel, f"schema differs from {files[0][0].relative_to(self.root).as_posix()}")
            if not self._check_episode_columns(rel, table, want):
                return
            cs = table["meta/episodes/chunk_index"].to_numpy(zero_copy_only=False)
            fs = table["meta/episodes/file_index"].to_numpy(zero_copy_only=False)
            if len(cs) and not (np.all(cs == c) and np.all(fs == f)):
                self.add(rel, f"meta/episodes/chunk_index, file_index do not point at this file ({c}, {f})")
            tables.append(table.select([n for n in first.names if n in table.column_names]))
        try:
            table = pa.concat_tables(tables, promote_options="permissive")
        except pa.ArrowException as e:
            self.add("meta/episodes", f"files cannot be concatenated ({str(e).splitlines()[0]})")
            return
        self._check_episode_rows(table)

    def _check_episode_columns(self, rel: str, table: pa.Table, want: pa.Schema | None) -> bool:
        ok = True
        for name in EPISODE_CORE:
            if name not in table.column_names:
                self.add(rel, f"column {name} missing")
                ok = False
            elif name == "tasks":
                t = table.schema.field(name).type
                if not ((pa.types.is_list(t) or pa.types.is_large_list(t)) and
                        (pa.types.is_string(t.value_type) or pa.types.is_large_string(t.value_type))):
                    self.add(rel, f"column tasks is {t}, expected list<string>")
                    ok = False
            elif table.schema.field(name).type != pa.int64():
                self.add(rel, f"column {name} is {table.schema.field(name).type}, expected int64")
                ok = False
            if name in table.column_names and table[name].null_count:
                self.add(rel, f"column {name} has nulls")
                ok = False
        if want is None:
            return ok
        for fld in want:
            if fld.name in EPISODE_CORE:
                continue
            if fld.name not in table.column_names:
                self.add(rel, f"column {fld.name} missing")
                continue
            got = table.schema.field(fld.name).type
            if fld.name.startswith("stats/"):
                # min/max may be stored in the feature's own type or as double; the rest must be double
                inner, want_inner = _innermost(got), _innermost(fld.type)
                is_list = pa.types.is_list(got) or pa.types.is_large_list(got)
                if not is_list or not (inner == want_inner or (pa.types.is_floating(inner)
                                                              and not fld.name.endswith("/count"))):
                    self.add(rel, f"column {fld.name} is {got}, expected {fld.type}")
            elif got != fld.type:
                self.add(rel, f"column {fld.name} is {got}, expected {fld.type}")
        return ok

    def _check_episode_rows(self, table: pa.Table) -> None:
        where = "meta/episodes"
        col = {n: table[n].to_pylist() for n in EPISODE_CORE}
        n = table.num_rows
        if col["episode_index"] != list(range(n)):
            self.add(where, f"rows are not episodes 0..{n - 1} in order (row position is the episode id)")
        n_ep = self.info.get("total_episodes")
        if _is_int(n_ep) and n_ep != n:
            self.add(INFO_PATH, f"total_episodes {n_ep} but meta/episodes has {n} rows")
        prev_to = 0
        for i in range(n):
            e = col["episode_index"][i]
            if col["dataset_from_index"][i] != prev_to:
                self.add(where, f"episode {e}: dataset_from_index {col['dataset_from_index'][i]}, expected {prev_to}")
            if col["dataset_to_index"][i] - col["dataset_from_index"][i] != col["length"][i]:
                self.add(where, f"episode {e}: dataset_to_index - dataset_from_index != length")
            prev_to = col["dataset_to_index"][i]
        if self.data_ok:
            if prev_to != self.total_rows:
                self.add(where, f"last dataset_to_index {prev_to} but the data hold {self.total_rows} rows")
            runs = {r.episode: r for r in self.runs}
            for i in range(n):
                e = col["episode_index"][i]
                r = runs.get(e)
                if r is None:
                    self.add(where, f"episode {e} has no rows in the data files")
                    continue
                if col["length"][i] != r.length:
                    self.add(where, f"episode {e}: length {col['length'][i]} but the data hold {r.length} rows")
                if col["dataset_from_index"][i] != r.start:
                    self.add(where, f"episode {e}: dataset_from_index {col['dataset_from_index'][i]} "
                                    f"but its rows start at index {r.start}")
                if (col["data/chunk_index"][i], col["data/file_index"][i]) != (r.chunk, r.file):
                    self.add(where, f"episode {e}: data/chunk_index, data/file_index "
                                    f"({col['data/chunk_index'][i]}, {col['data/file_index'][i]}) but its rows are in "
                                    f"{DATA_PATH.format(chunk_index=r.chunk, file_index=r.file)}")
                if self.tasks is not None and all(0 <= t < len(self.tasks) for t in r.task_indices):
                    want = [self.tasks[t] for t in r.task_indices]
                    if sorted(col["tasks"][i]) != sorted(want):
                        self.add(where, f"episode {e}: tasks {col['tasks'][i]} but its frames have tasks {want}")
            missing = sorted(set(runs) - set(col["episode_index"]))
            if missing:
                self.add(where, f"no rows for episode(s) {missing[:10]} found in the data files")
        self._check_episode_stats(table, col["length"])

    def _check_episode_stats(self, table: pa.Table, lengths: list[int]) -> None:
        where = "meta/episodes"
        out: list[dict[str, dict[str, np.ndarray]]] = [{} for _ in range(table.num_rows)]
        complete = True
        for name, feat in self.features.items():
            if feat.get("dtype") == "string":
                continue
            for key in STAT_KEYS:
                cname = f"stats/{name}/{key}"
                if cname not in table.column_names:
                    complete = False
                    continue
                shape = stat_shape(feat, key)
                values = table[cname].to_pylist()
                for i, v in enumerate(values):
                    a = np.asarray(v) if v is not None else None
                    if a is None or a.shape != shape or a.dtype == object:
                        self.add(where, f"episode {i}: {cname} has shape {None if a is None else a.shape}, "
                                        f"expected {list(shape)}")
                        complete = False
                        break
                    if a.dtype.kind == "f" and not np.isfinite(a).all():
                        self.add(where, f"episode {i}: {cname} has NaN or inf")
                    out[i].setdefault(name, {})[key] = a
        if complete:
            for i, length in enumerate(lengths):
                for name in out[i]:
                    if out[i][name]["count"].tolist() != [length]:
                        self.add(where, f"episode {i}: stats/{name}/count {out[i][name]['count'].tolist()} "
                                        f"but length {length}")
            self._check_minmax_against_data(out)
            self.ep_stats = out

    def _check_minmax_against_data(self, ep_stats: list[dict[str, dict[str, np.ndarray]]]) -> None:
        if not self.data_ok:
            return
        for name, (mins, maxs) in self.data_minmax.items():
            if len(mins) != len(ep_stats):
                continue
            for i, (lo, hi) in enumerate(zip(mins, maxs, strict=True)):
                st = ep_stats[i].get(name)
                if st is None:
                    continue
                if not (_close(st["min"].reshape(-1), lo) and _close(st["max"].reshape(-1), hi)):
                    self.add("meta/episodes", f"episode {i}: stats/{name}/min or max disagrees with the data")
                    break

    # §7 stats.json
    def _check_stats(self) -> None:
        path = self.root / STATS_PATH
        if not path.is_file():
            self.add(STATS_PATH, "missing (training normalizers need it)")
            return
        try:
            stats = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            self.add(STATS_PATH, f"not valid JSON ({e})")
            return
        if not isinstance(stats, dict):
            self.add(STATS_PATH, "not a JSON object")
            return
        for name in stats:
            if name not in self.features:
                self.add(STATS_PATH, f"feature {name} is not in {INFO_PATH}")
        arrays: dict[str, dict[str, np.ndarray]] = {}
        for name, feat in self.features.items():
            if feat.get("dtype") == "string":
                continue
            st = stats.get(name)
            if not isinstance(st, dict):
                self.add(STATS_PATH, f"feature {name} missing")
                continue
            good = True
            for key in STAT_KEYS:
                if key not in st:
                    self.add(STATS_PATH, f"{name}: stat {key} missing")
                    good = False
                    continue
                try:
                    a = np.asarray(st[key], dtype=np.float64)
                except (TypeError, ValueError):
                    self.add(STATS_PATH, f"{name}/{key}: not a nested list of numbers")
                    good = False
                    continue
                if a.shape != stat_shape(feat, key):
                    self.add(STATS_PATH, f"{name}/{key}: shape {list(a.shape)}, expected {list(stat_shape(feat, key))}")
                    good = False
                elif not np.isfinite(a).all():
                    self.add(STATS_PATH, f"{name}/{key}: NaN or inf")
                    good = False
                arrays.setdefault(name, {})[key] = a
            if not good:
                arrays.pop(name, None)
                continue
            a = arrays[name]
            if np.any(a["min"] > a["max"]):
                self.add(STATS_PATH, f"{name}: min > max")
            if np.any(a["std"] < 0):
                self.add(STATS_PATH, f"{name}: negative std")
            if feat.get("dtype") not in VISUAL_DTYPES and self.data_ok and a["count"].tolist() != [self.total_rows]:
                self.add(STATS_PATH, f"{name}: count {a['count'].astype(int).tolist()} but the data hold "
                                     f"{self.total_rows} frames")
        if self.ep_stats:
            self._check_aggregation(arrays)

    def _check_aggregation(self, arrays: dict[str, dict[str, np.ndarray]]) -> None:
        try:
            agg = aggregate_stats(self.ep_stats)
        except (ValueError, KeyError):
            return
        for name, st in arrays.items():
            if name not in agg or len(st) != len(STAT_KEYS):
                continue
            bad = [k for k in STAT_KEYS if not _close(st[k], agg[name][k])]
            if bad:
                self.add(STATS_PATH, f"{name}: {', '.join(bad)} disagree with the aggregate of the per-episode "
                                     f"stats in meta/episodes")

    # §8 videos (existence of every referenced file)
    def _check_videos(self) -> None:
        keys = [k for k, v in self.features.items() if v.get("dtype") == "video"]
        if not keys:
            return
        files = sorted((self.root / "meta" / "episodes").glob("*/*.parquet"))
        try:
            table = pa.concat_tables([pq.read_table(f) for f in files])
        except (OSError, pa.ArrowException):
            return
        for key in keys:
            cols = [f"videos/{key}/chunk_index", f"videos/{key}/file_index"]
            if any(c not in table.column_names for c in cols):
                self.add("meta/episodes", f"video columns of {key} missing")
                continue
            for c, f in sorted(set(zip(table[cols[0]].to_pylist(), table[cols[1]].to_pylist(), strict=True))):
                rel = VIDEO_PATH.format(video_key=key, chunk_index=c, file_index=f)
                if not (self.root / rel).is_file():
                    self.add(rel, "referenced by meta/episodes but missing")


def validate_lerobot(root: str | Path, layout: Layout | None = None) -> list[str]:
    """Problems of the LeRobot v3.0 dataset at ``root``, one line each; ``[]`` when it is valid.

    With ``layout``, the features must also be exactly the layout's (names, dtypes, shapes) and
    ``fps`` its rate.
    """
    return _Validator(Path(root), layout).run()
