"""What a LeRobot v3.0 validation has found so far: the problem lines and the facts later checks build on."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from ...layout import Layout

INFO_KEYS = ("codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
             "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path",
             "features")
EPISODE_CORE = ("episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
                "dataset_to_index", "meta/episodes/chunk_index", "meta/episodes/file_index")
FILE_RE = re.compile(r"chunk-(\d{3,})/file-(\d{3,})\.parquet")
RTOL = 1e-6


def is_int(v: Any) -> bool:
    """An int that is not a bool."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v: Any) -> bool:
    """An int or float that is not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def close(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape and equal within the validator's relative tolerance."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= RTOL * np.maximum(np.abs(a), np.abs(b)) + 1e-9))


def innermost(t: pa.DataType) -> pa.DataType:
    """The element type of a (nested) list type."""
    while pa.types.is_list(t) or pa.types.is_large_list(t) or pa.types.is_fixed_size_list(t):
        t = t.value_type
    return t


def values(col: pa.ChunkedArray | pa.Array, size: int) -> np.ndarray:
    """``(rows, size)`` numpy values of a scalar or list column."""
    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    if pa.types.is_fixed_size_list(arr.type) or pa.types.is_list(arr.type) or pa.types.is_large_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(-1, size)


@dataclass
class Run:
    """One episode's rows in the data files."""

    episode: int
    start: int  # global row position
    length: int
    chunk: int
    file: int
    task_indices: list[int] = field(default_factory=list)


@dataclass
class Findings:
    """The validation of one root: problem lines, and what the checks so far established."""

    root: Path
    layout: Layout | None
    problems: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    features: dict[str, dict[str, Any]] = field(default_factory=dict)
    fps: int | None = None
    tasks: list[str] | None = None
    runs: list[Run] = field(default_factory=list)
    total_rows: int = 0
    data_ok: bool = False
    #: per-episode min/max of each numeric feature as read from data: {feature: (mins, maxs)}
    data_minmax: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = field(default_factory=dict)
    ep_stats: list[dict[str, dict[str, np.ndarray]]] | None = None

    def add(self, where: str, what: str) -> None:
        """Note a problem found at ``where`` (a path relative to the root, or a section)."""
        self.problems.append(f"{where}: {what}")


def parquet_files(report: Findings, sub: str, template: str) -> list[tuple[Path, int, int]]:
    """The parquet files under ``sub`` as (path, chunk, file index); misnamed and stray files are noted."""
    out = []
    chunks_size = report.info.get("chunks_size")
    for p in sorted((report.root / sub).glob("*/*.parquet")):
        rel = p.relative_to(report.root / sub).as_posix()
        m = FILE_RE.fullmatch(rel)
        if not m:
            report.add(f"{sub}/{rel}", f"name does not follow {template}")
            continue
        c, f = int(m.group(1)), int(m.group(2))
        if template.format(chunk_index=c, file_index=f) != f"{sub}/{rel}":
            report.add(f"{sub}/{rel}", f"name does not follow {template}")
            continue
        if is_int(chunks_size) and f >= chunks_size:
            report.add(f"{sub}/{rel}", f"file index {f} not below chunks_size {chunks_size}")
        out.append((p, c, f))
    if [(c, f) for _, c, f in out] != sorted((c, f) for _, c, f in out):
        report.add(sub, "sorted file paths are not in chunk/file index order")
    for p in sorted((report.root / sub).glob("*/*")):
        if p.is_file() and p.suffix != ".parquet":
            report.add(p.relative_to(report.root).as_posix(), "stray file (unfinished write?)")
    return out
