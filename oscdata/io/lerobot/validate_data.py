"""LeRobot v3.0 validation of the data files (spec §1, §3, §4): columns, types, and the row invariants."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from .features import DATA_PATH, DEFAULT_FEATURES, INFO_PATH, TASKS_PATH, VISUAL_DTYPES, arrow_type, feature_size
from .findings import Findings, Run, innermost, is_int, parquet_files, values


def _column_type(report: Findings, where: str, name: str, got: pa.DataType, feat: dict[str, Any],
                 col: pa.ChunkedArray | None) -> bool:
    """Whether column ``name`` has the arrow type of ``feat`` (variable lists of the right length count)."""
    want = arrow_type(feat)
    if got == want:
        return True
    if (pa.types.is_fixed_size_list(want) and (pa.types.is_list(got) or pa.types.is_large_list(got))
            and got.value_type == want.value_type):
        if col is not None and not pc.all(pc.equal(pc.list_value_length(col), want.list_size)).as_py():
            report.add(where, f"column {name}: list lengths differ from shape {feat['shape']}")
            return False
        return True
    if len(feat["shape"]) > 1 and innermost(got) == innermost(want):
        return True
    report.add(where, f"column {name} has type {got}, expected {want}")
    return False


@dataclass
class _Rows:
    """The default columns of every data file, concatenated in file order, and which file each row is in."""

    index: np.ndarray
    episode: np.ndarray
    frame: np.ndarray
    timestamp: np.ndarray
    task: np.ndarray
    location: list[tuple[int, int]]  # (chunk, file) of every row
    boundaries: np.ndarray  # first row of every file, then the total


def _read_file(report: Findings, path: Path, expect: set[str]) -> pa.Table | None:
    """One data file's table, its columns checked against the features; ``None`` if unreadable."""
    rel = path.relative_to(report.root).as_posix()
    try:
        pf = pq.ParquetFile(path)
        schema = pf.schema_arrow
        names = list(schema.names)
        missing = sorted(expect - set(names))
        extra = [n for n in names if n not in expect]
        if missing:
            report.add(rel, f"column(s) {', '.join(missing)} missing")
        if extra:
            report.add(rel, f"column(s) {', '.join(extra)} are not features (no extra columns allowed)")
        if len(set(names)) != len(names):
            report.add(rel, "duplicate column names")
        table = pf.read()
    except (OSError, pa.ArrowException) as e:
        report.add(rel, f"unreadable parquet ({str(e).splitlines()[0]})")
        return None
    for name in names:
        if name not in report.features:
            continue
        col = table[name]
        if col.null_count:
            report.add(rel, f"column {name} has {col.null_count} null(s)")
        _column_type(report, rel, name, schema.field(name).type, report.features[name], col)
    return table


def _read_rows(report: Findings, files: list[tuple[Path, int, int]]) -> _Rows | None:
    """The default columns of all data files, or ``None`` when a file is unreadable or lacks one."""
    expect = {k for k, feat in report.features.items() if feat.get("dtype") != "video"}
    parts: dict[str, list[np.ndarray]] = {k: [] for k in DEFAULT_FEATURES}
    location: list[tuple[int, int]] = []
    sizes = [0]
    ok = True
    for path, c, f in files:
        table = _read_file(report, path, expect)
        if table is None or any(k not in table.column_names for k in DEFAULT_FEATURES):
            ok = False
            continue
        try:
            cols = {k: table[k].to_numpy(zero_copy_only=False) for k in DEFAULT_FEATURES}
        except (pa.ArrowException, ValueError, TypeError):
            ok = False
            continue
        for k, col in cols.items():
            parts[k].append(col if k == "timestamp" else col.astype(np.int64))
        location += [(c, f)] * table.num_rows
        sizes.append(table.num_rows)
        _collect_minmax(report, table, parts["episode_index"][-1])
    if not ok or not parts["index"]:
        return None
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return _Rows(cat["index"], cat["episode_index"], cat["frame_index"], cat["timestamp"], cat["task_index"],
                 location, np.cumsum(sizes))


def check_data(report: Findings) -> None:
    """§1, §3, §4 data files: names, columns and types, then the row invariants over all files."""
    files = parquet_files(report, "data", DATA_PATH)
    if not files:
        report.add("data", "no data/*/*.parquet files")
        return
    rows = _read_rows(report, files)
    if rows is None:
        return
    total = report.total_rows = len(rows.index)
    tf = report.info.get("total_frames")
    if is_int(tf) and tf != total:
        report.add(INFO_PATH, f"total_frames {tf} but the data files hold {total} rows")
    bad = np.flatnonzero(rows.index != np.arange(total))
    if len(bad):
        report.add("data", f"index is not the row position 0..{total - 1} (first mismatch at row {bad[0]})")
    starts = _check_episode_runs(report, rows)
    _check_frames(report, rows, starts)
    lengths = np.diff(np.concatenate([starts, [total]]))
    for s, n in zip(starts, lengths, strict=True):
        c, f = rows.location[s]
        report.runs.append(Run(int(rows.episode[s]), int(s), int(n), c, f,
                               list(dict.fromkeys(rows.task[s:s + n].tolist()))))
    report.data_ok = True


def _check_episode_runs(report: Findings, rows: _Rows) -> np.ndarray:
    """Episodes as contiguous runs 0, 1, 2, ... never split across files; returns where each run starts."""
    episode = rows.episode
    starts = np.concatenate([[0], np.flatnonzero(np.diff(episode)) + 1])
    run_eps = episode[starts]
    if run_eps.tolist() != list(range(len(run_eps))):
        if len(set(run_eps.tolist())) != len(run_eps):
            report.add("data", "an episode's rows are not contiguous")
        else:
            report.add("data", "episode_index runs are not 0, 1, 2, ... in row order")
    n_ep = report.info.get("total_episodes")
    if is_int(n_ep) and n_ep != len(set(run_eps.tolist())):
        report.add(INFO_PATH, f"total_episodes {n_ep} but the data files hold {len(set(run_eps.tolist()))} episodes")
    # file boundaries: an episode must not continue into the next file
    for b in rows.boundaries[1:-1]:
        if b > 0 and episode[b] == episode[b - 1]:
            report.add("data", f"episode {int(episode[b])} is split across data files")
    return starts


def _check_frames(report: Findings, rows: _Rows, starts: np.ndarray) -> None:
    """frame_index counts within each episode, timestamps are frame_index / fps, task indices exist."""
    total, episode, frame = len(rows.index), rows.episode, rows.frame
    lengths = np.diff(np.concatenate([starts, [total]]))
    run_of_row = np.repeat(np.arange(len(starts)), lengths)
    bad = np.flatnonzero(frame != np.arange(total) - starts[run_of_row])
    if len(bad):
        report.add("data", f"frame_index is not 0..len-1 within episode {episode[bad[0]]} (row {bad[0]})")
    if report.fps is not None:
        ts = rows.timestamp
        bad = np.flatnonzero(ts != (frame / report.fps).astype(np.float32))
        if len(bad):
            report.add("data", f"timestamp != frame_index/fps at row {bad[0]} "
                               f"({float(ts[bad[0]])} vs {frame[bad[0]]}/{report.fps})")
    n_tasks = len(report.tasks) if report.tasks is not None else report.info.get("total_tasks")
    if is_int(n_tasks):
        task = rows.task
        bad = np.flatnonzero((task < 0) | (task >= n_tasks))
        if len(bad):
            report.add("data", f"task_index {task[bad[0]]} at row {bad[0]} is not a row of {TASKS_PATH}")


def _collect_minmax(report: Findings, table: pa.Table, episode: np.ndarray) -> None:
    """Per-episode min/max of each numeric feature in one data file, to check the stats against."""
    if len(episode) == 0:
        return
    starts = np.concatenate([[0], np.flatnonzero(np.diff(episode)) + 1])
    for name, feat in report.features.items():
        if feat.get("dtype") in ("string", *VISUAL_DTYPES) or name not in table.column_names:
            continue
        try:
            vals = values(table[name], feature_size(feat))
        except (pa.ArrowException, ValueError, TypeError):
            continue
        if vals.dtype.kind == "f" and not np.isfinite(vals).all():
            report.add("data", f"column {name} has NaN or inf values")
            continue
        mins, maxs = report.data_minmax.setdefault(name, ([], []))
        mins += list(np.minimum.reduceat(vals, starts, axis=0))
        maxs += list(np.maximum.reduceat(vals, starts, axis=0))

# §5 meta/episodes
