"""Validation of LeRobot v3.0 dataset roots: every invariant of the spec's §2, §4–§7 and §12 checklist.

This module checks ``info.json``, the features, ``tasks.parquet`` and the videos, and runs the
data file checks of :mod:`.validate_data` and the metadata checks of :mod:`.validate_meta`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ...layout import Layout
from .features import (
    CODEBASE_VERSION,
    DATA_PATH,
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FEATURES,
    INFO_PATH,
    TASKS_PATH,
    VIDEO_PATH,
    VISUAL_DTYPES,
    features_for_layout,
    info_features,
)
from .findings import INFO_KEYS, Findings, is_int, is_number
from .validate_data import check_data
from .validate_meta import check_episodes, check_stats


def validate_lerobot(root: str | Path, layout: Layout | None = None) -> list[str]:
    """Problems of the LeRobot v3.0 dataset at ``root``, one line each; ``[]`` when it is valid.

    With ``layout``, the features must also be exactly the layout's (names, dtypes, shapes) and
    ``fps`` its rate.
    """
    report = Findings(Path(root), layout)
    if not report.root.is_dir():
        return [f"{report.root}: not a directory"]
    if not _check_info(report):
        return report.problems
    _check_features(report)
    _check_tasks(report)
    check_data(report)
    check_episodes(report)
    check_stats(report)
    _check_videos(report)
    return report.problems


# §2 info.json
def _check_info(report: Findings) -> bool:
    path = report.root / INFO_PATH
    if not path.is_file():
        report.add(INFO_PATH, "missing (not a LeRobot dataset root)")
        return False
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        report.add(INFO_PATH, f"not valid JSON ({e})")
        return False
    if not isinstance(info, dict):
        report.add(INFO_PATH, "not a JSON object")
        return False
    report.info = info
    for k in INFO_KEYS:
        if k not in info:
            report.add(INFO_PATH, f"key {k} missing")
    for k in ("total_chunks", "total_videos"):
        if k in info:
            report.add(INFO_PATH, f"key {k} is a v2.1 key, not part of v3.0")
    if info.get("codebase_version") != CODEBASE_VERSION:
        report.add(INFO_PATH, f"codebase_version {info.get('codebase_version')!r}, expected {CODEBASE_VERSION!r}")
    fps = info.get("fps")
    if not (is_int(fps) and fps > 0):
        report.add(INFO_PATH, f"fps {fps!r} is not a positive int")
    else:
        report.fps = fps
    for k in ("total_episodes", "total_frames", "total_tasks"):
        if k in info and not (is_int(info[k]) and info[k] >= 0):
            report.add(INFO_PATH, f"{k} {info[k]!r} is not a non-negative int")
    cs = info.get("chunks_size")
    if "chunks_size" in info and not (is_int(cs) and 1 <= cs <= DEFAULT_CHUNK_SIZE):
        report.add(INFO_PATH, f"chunks_size {cs!r} is not an int in 1..{DEFAULT_CHUNK_SIZE}")
    for k in ("data_files_size_in_mb", "video_files_size_in_mb"):
        if k in info and not (is_number(info[k]) and info[k] > 0):
            report.add(INFO_PATH, f"{k} {info[k]!r} is not a positive number")
    rt = info.get("robot_type")
    if rt is not None and not isinstance(rt, str):
        report.add(INFO_PATH, f"robot_type {rt!r} is neither a string nor null")
    n = info.get("total_episodes")
    if is_int(n) and info.get("splits") != {"train": f"0:{n}"}:
        report.add(INFO_PATH, f"splits {info.get('splits')!r}, expected {{'train': '0:{n}'}}")
    if "data_path" in info and info["data_path"] != DATA_PATH:
        report.add(INFO_PATH, f"data_path {info['data_path']!r}, expected {DATA_PATH!r}")
    feats = info.get("features")
    if not isinstance(feats, dict) or not feats:
        report.add(INFO_PATH, "features is not a non-empty dict")
        return True
    has_video = any(isinstance(v, dict) and v.get("dtype") == "video" for v in feats.values())
    want_video = VIDEO_PATH if has_video else None
    if "video_path" in info and info["video_path"] != want_video:
        report.add(INFO_PATH, f"video_path {info['video_path']!r}, expected {want_video!r}")
    return True


def _known_dtype(dtype: object) -> bool:
    """A feature dtype LeRobot knows: a numpy dtype name, string, image or video."""
    if not isinstance(dtype, str):
        return False
    if dtype in ("string", *VISUAL_DTYPES):
        return True
    try:
        np.dtype(dtype)
    except TypeError:
        return False
    return True


def _check_features(report: Findings) -> None:
    feats = report.info.get("features")
    if not isinstance(feats, dict):
        return
    for name, spec in feats.items():
        where = f"{INFO_PATH} feature {name}"
        if "/" in name:
            report.add(where, "name contains '/'")
        if not isinstance(spec, dict):
            report.add(where, "spec is not a dict")
            continue
        dtype, shape, names = spec.get("dtype"), spec.get("shape"), spec.get("names", "absent")
        if not (isinstance(shape, list) and shape and all(is_int(s) and s > 0 for s in shape)):
            report.add(where, f"shape {shape!r} is not a list of positive ints")
            continue
        if not _known_dtype(dtype):
            report.add(where, f"dtype {dtype!r} is not a numpy dtype, string, image or video")
            continue
        if names == "absent":
            report.add(where, "names key missing")
        elif names is not None and not isinstance(names, list | dict):
            report.add(where, f"names {names!r} is neither a list, a dict nor null")
        elif dtype in VISUAL_DTYPES and not (isinstance(names, list) and len(names) == 3):
            report.add(where, "visual features need a 3-element names list (height, width, channels)")
        elif isinstance(names, list) and len(shape) == 1 and dtype not in VISUAL_DTYPES and len(names) != shape[0]:
            report.add(where, f"{len(names)} names for shape {shape}")
        report.features[name] = spec
    for name, spec in DEFAULT_FEATURES.items():
        got = feats.get(name)
        if not isinstance(got, dict):
            report.add(INFO_PATH, f"default feature {name} missing")
        elif got.get("dtype") != spec["dtype"] or got.get("shape") != spec["shape"]:
            report.add(INFO_PATH, f"default feature {name} is {got.get('dtype')} {got.get('shape')}, "
                                f"expected {spec['dtype']} {spec['shape']}")
    if report.layout is not None:
        _check_layout(report, feats)


def _check_layout(report: Findings, feats: dict[str, Any]) -> None:
    layout = report.layout
    want = info_features(features_for_layout(layout))
    for k in want:
        if k not in feats:
            report.add(INFO_PATH, f"feature {k} of the {layout.robot} layout missing")
        elif isinstance(feats[k], dict) and any(feats[k].get(x) != want[k][x] for x in ("dtype", "shape", "names")):
            report.add(INFO_PATH, f"feature {k} does not match the {layout.robot} layout "
                                f"(expected {want[k]['dtype']} {want[k]['shape']} with its element names)")
    for k in feats:
        if k not in want:
            report.add(INFO_PATH, f"feature {k} is not part of the {layout.robot} layout")
    if report.fps is not None and report.fps != layout.rate_hz:
        report.add(INFO_PATH, f"fps {report.fps} differs from the {layout.robot} layout rate {layout.rate_hz} Hz")

# §6 tasks.parquet


def _check_tasks(report: Findings) -> None:
    path = report.root / TASKS_PATH
    if not path.is_file():
        report.add(TASKS_PATH, "missing")
        return
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as e:
        report.add(TASKS_PATH, f"unreadable parquet ({str(e).splitlines()[0]})")
        return
    raw = (table.schema.metadata or {}).get(b"pandas")
    index_col = None
    if raw is None:
        report.add(TASKS_PATH, "pandas schema metadata missing (pd.read_parquet would index tasks 0..T-1)")
    else:
        try:
            meta = json.loads(raw)
            idx = meta.get("index_columns")
        except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
            report.add(TASKS_PATH, "pandas schema metadata is not valid JSON")
            idx = None
        if isinstance(idx, list) and len(idx) == 1 and isinstance(idx[0], str):
            index_col = idx[0]
            if index_col not in table.column_names:
                report.add(TASKS_PATH, f"pandas index column {index_col!r} is not a column of the file")
                index_col = None
        elif idx is not None:
            report.add(TASKS_PATH, f"pandas index_columns {idx!r} does not name one stored task column")
    if "task_index" not in table.column_names:
        report.add(TASKS_PATH, "task_index column missing")
        return
    if table.schema.field("task_index").type != pa.int64():
        report.add(TASKS_PATH, f"task_index is {table.schema.field('task_index').type}, expected int64")
        return
    extra = [c for c in table.column_names if c not in ("task_index", index_col)]
    if extra and index_col is not None:
        report.add(TASKS_PATH, f"unexpected column(s) {', '.join(extra)}")
    ti = table["task_index"].to_numpy(zero_copy_only=False)
    if ti.tolist() != list(range(len(ti))):
        report.add(TASKS_PATH, f"task_index is not 0..{len(ti) - 1} in row order")
    total = report.info.get("total_tasks")
    if is_int(total) and total != len(ti):
        report.add(INFO_PATH, f"total_tasks {total} but {TASKS_PATH} has {len(ti)} rows")
    if index_col is None:
        return
    t = table.schema.field(index_col).type
    if not (pa.types.is_string(t) or pa.types.is_large_string(t)):
        report.add(TASKS_PATH, f"task column {index_col} is {t}, expected a string column")
        return
    if table[index_col].null_count:
        report.add(TASKS_PATH, "null task strings")
        return
    tasks = [str(s) for s in table[index_col].to_pylist()]
    if len(set(tasks)) != len(tasks):
        report.add(TASKS_PATH, "task strings are not unique")
    report.tasks = tasks

# §1, §3, §4 data files


def _check_videos(report: Findings) -> None:
    keys = [k for k, v in report.features.items() if v.get("dtype") == "video"]
    if not keys:
        return
    files = sorted((report.root / "meta" / "episodes").glob("*/*.parquet"))
    try:
        table = pa.concat_tables([pq.read_table(f) for f in files])
    except (OSError, pa.ArrowException):
        return
    for key in keys:
        cols = [f"videos/{key}/chunk_index", f"videos/{key}/file_index"]
        if any(c not in table.column_names for c in cols):
            report.add("meta/episodes", f"video columns of {key} missing")
            continue
        for c, f in sorted(set(zip(table[cols[0]].to_pylist(), table[cols[1]].to_pylist(), strict=True))):
            rel = VIDEO_PATH.format(video_key=key, chunk_index=c, file_index=f)
            if not (report.root / rel).is_file():
                report.add(rel, "referenced by meta/episodes but missing")
