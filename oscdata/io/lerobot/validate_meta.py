"""LeRobot v3.0 validation of the metadata (spec §5, §7): meta/episodes rows and stats, and stats.json."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .features import (
    DATA_PATH,
    EPISODES_PATH,
    INFO_PATH,
    STAT_KEYS,
    STATS_PATH,
    VISUAL_DTYPES,
    episodes_schema,
    stat_shape,
)
from .findings import EPISODE_CORE, Findings, close, innermost, is_int, parquet_files
from .stats import aggregate_stats


def check_episodes(report: Findings) -> None:
    """§5 meta/episodes: names, schemas, pointers, rows and per-episode stats."""
    files = parquet_files(report, "meta/episodes", EPISODES_PATH)
    if not files:
        report.add("meta/episodes", "no meta/episodes/*/*.parquet files")
        return
    want = episodes_schema(report.features) if report.features else None
    first: pa.Schema | None = None
    tables = []
    for path, c, f in files:
        rel = path.relative_to(report.root).as_posix()
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as e:
            report.add(rel, f"unreadable parquet ({str(e).splitlines()[0]})")
            return
        if first is None:
            first = table.schema
        elif not table.schema.equals(first, check_metadata=False):
            report.add(rel, f"schema differs from {files[0][0].relative_to(report.root).as_posix()}")
        if not _episode_columns(report, rel, table, want):
            return
        cs = table["meta/episodes/chunk_index"].to_numpy(zero_copy_only=False)
        fs = table["meta/episodes/file_index"].to_numpy(zero_copy_only=False)
        if len(cs) and not (np.all(cs == c) and np.all(fs == f)):
            report.add(rel, f"meta/episodes/chunk_index, file_index do not point at this file ({c}, {f})")
        tables.append(table.select([n for n in first.names if n in table.column_names]))
    try:
        table = pa.concat_tables(tables, promote_options="permissive")
    except pa.ArrowException as e:
        report.add("meta/episodes", f"files cannot be concatenated ({str(e).splitlines()[0]})")
        return
    _episode_rows(report, table)


def _episode_columns(report: Findings, rel: str, table: pa.Table, want: pa.Schema | None) -> bool:
    ok = True
    for name in EPISODE_CORE:
        if name not in table.column_names:
            report.add(rel, f"column {name} missing")
            ok = False
        elif name == "tasks":
            t = table.schema.field(name).type
            if not ((pa.types.is_list(t) or pa.types.is_large_list(t)) and
                    (pa.types.is_string(t.value_type) or pa.types.is_large_string(t.value_type))):
                report.add(rel, f"column tasks is {t}, expected list<string>")
                ok = False
        elif table.schema.field(name).type != pa.int64():
            report.add(rel, f"column {name} is {table.schema.field(name).type}, expected int64")
            ok = False
        if name in table.column_names and table[name].null_count:
            report.add(rel, f"column {name} has nulls")
            ok = False
    if want is None:
        return ok
    for fld in want:
        if fld.name in EPISODE_CORE:
            continue
        if fld.name not in table.column_names:
            report.add(rel, f"column {fld.name} missing")
            continue
        got = table.schema.field(fld.name).type
        if fld.name.startswith("stats/"):
            # min/max may be stored in the feature's own type or as double; the rest must be double
            inner, want_inner = innermost(got), innermost(fld.type)
            is_list = pa.types.is_list(got) or pa.types.is_large_list(got)
            if not is_list or not (inner == want_inner or (pa.types.is_floating(inner)
                                                          and not fld.name.endswith("/count"))):
                report.add(rel, f"column {fld.name} is {got}, expected {fld.type}")
        elif got != fld.type:
            report.add(rel, f"column {fld.name} is {got}, expected {fld.type}")
    return ok


def _episode_rows(report: Findings, table: pa.Table) -> None:
    where = "meta/episodes"
    col = {n: table[n].to_pylist() for n in EPISODE_CORE}
    n = table.num_rows
    if col["episode_index"] != list(range(n)):
        report.add(where, f"rows are not episodes 0..{n - 1} in order (row position is the episode id)")
    n_ep = report.info.get("total_episodes")
    if is_int(n_ep) and n_ep != n:
        report.add(INFO_PATH, f"total_episodes {n_ep} but meta/episodes has {n} rows")
    prev_to = 0
    for i in range(n):
        e = col["episode_index"][i]
        if col["dataset_from_index"][i] != prev_to:
            report.add(where, f"episode {e}: dataset_from_index {col['dataset_from_index'][i]}, expected {prev_to}")
        if col["dataset_to_index"][i] - col["dataset_from_index"][i] != col["length"][i]:
            report.add(where, f"episode {e}: dataset_to_index - dataset_from_index != length")
        prev_to = col["dataset_to_index"][i]
    if report.data_ok:
        if prev_to != report.total_rows:
            report.add(where, f"last dataset_to_index {prev_to} but the data hold {report.total_rows} rows")
        runs = {r.episode: r for r in report.runs}
        for i in range(n):
            e = col["episode_index"][i]
            r = runs.get(e)
            if r is None:
                report.add(where, f"episode {e} has no rows in the data files")
                continue
            if col["length"][i] != r.length:
                report.add(where, f"episode {e}: length {col['length'][i]} but the data hold {r.length} rows")
            if col["dataset_from_index"][i] != r.start:
                report.add(where, f"episode {e}: dataset_from_index {col['dataset_from_index'][i]} "
                                f"but its rows start at index {r.start}")
            if (col["data/chunk_index"][i], col["data/file_index"][i]) != (r.chunk, r.file):
                report.add(where, f"episode {e}: data/chunk_index, data/file_index "
                                f"({col['data/chunk_index'][i]}, {col['data/file_index'][i]}) but its rows are in "
                                f"{DATA_PATH.format(chunk_index=r.chunk, file_index=r.file)}")
            if report.tasks is not None and all(0 <= t < len(report.tasks) for t in r.task_indices):
                want = [report.tasks[t] for t in r.task_indices]
                if sorted(col["tasks"][i]) != sorted(want):
                    report.add(where, f"episode {e}: tasks {col['tasks'][i]} but its frames have tasks {want}")
        missing = sorted(set(runs) - set(col["episode_index"]))
        if missing:
            report.add(where, f"no rows for episode(s) {missing[:10]} found in the data files")
    _episode_stats(report, table, col["length"])


def _episode_stats(report: Findings, table: pa.Table, lengths: list[int]) -> None:
    where = "meta/episodes"
    out: list[dict[str, dict[str, np.ndarray]]] = [{} for _ in range(table.num_rows)]
    complete = True
    for name, feat in report.features.items():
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
                    report.add(where, f"episode {i}: {cname} has shape {None if a is None else a.shape}, "
                                    f"expected {list(shape)}")
                    complete = False
                    break
                if a.dtype.kind == "f" and not np.isfinite(a).all():
                    report.add(where, f"episode {i}: {cname} has NaN or inf")
                out[i].setdefault(name, {})[key] = a
    if complete:
        for i, length in enumerate(lengths):
            for name in out[i]:
                if out[i][name]["count"].tolist() != [length]:
                    report.add(where, f"episode {i}: stats/{name}/count {out[i][name]['count'].tolist()} "
                                    f"but length {length}")
        _minmax_against_data(report, out)
        report.ep_stats = out


def _minmax_against_data(report: Findings, ep_stats: list[dict[str, dict[str, np.ndarray]]]) -> None:
    if not report.data_ok:
        return
    for name, (mins, maxs) in report.data_minmax.items():
        if len(mins) != len(ep_stats):
            continue
        for i, (lo, hi) in enumerate(zip(mins, maxs, strict=True)):
            st = ep_stats[i].get(name)
            if st is None:
                continue
            if not (close(st["min"].reshape(-1), lo) and close(st["max"].reshape(-1), hi)):
                report.add("meta/episodes", f"episode {i}: stats/{name}/min or max disagrees with the data")
                break

# §7 stats.json


def check_stats(report: Findings) -> None:
    """§7 stats.json: every feature's stats, their shapes, and their aggregation of meta/episodes."""
    path = report.root / STATS_PATH
    if not path.is_file():
        report.add(STATS_PATH, "missing (training normalizers need it)")
        return
    try:
        stats = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        report.add(STATS_PATH, f"not valid JSON ({e})")
        return
    if not isinstance(stats, dict):
        report.add(STATS_PATH, "not a JSON object")
        return
    for name in stats:
        if name not in report.features:
            report.add(STATS_PATH, f"feature {name} is not in {INFO_PATH}")
    arrays: dict[str, dict[str, np.ndarray]] = {}
    for name, feat in report.features.items():
        if feat.get("dtype") == "string":
            continue
        st = stats.get(name)
        if not isinstance(st, dict):
            report.add(STATS_PATH, f"feature {name} missing")
            continue
        good = True
        for key in STAT_KEYS:
            if key not in st:
                report.add(STATS_PATH, f"{name}: stat {key} missing")
                good = False
                continue
            try:
                a = np.asarray(st[key], dtype=np.float64)
            except (TypeError, ValueError):
                report.add(STATS_PATH, f"{name}/{key}: not a nested list of numbers")
                good = False
                continue
            if a.shape != stat_shape(feat, key):
                report.add(STATS_PATH, f"{name}/{key}: shape {list(a.shape)}, expected {list(stat_shape(feat, key))}")
                good = False
            elif not np.isfinite(a).all():
                report.add(STATS_PATH, f"{name}/{key}: NaN or inf")
                good = False
            arrays.setdefault(name, {})[key] = a
        if not good:
            arrays.pop(name, None)
            continue
        a = arrays[name]
        if np.any(a["min"] > a["max"]):
            report.add(STATS_PATH, f"{name}: min > max")
        if np.any(a["std"] < 0):
            report.add(STATS_PATH, f"{name}: negative std")
        if feat.get("dtype") not in VISUAL_DTYPES and report.data_ok and a["count"].tolist() != [report.total_rows]:
            report.add(STATS_PATH, f"{name}: count {a['count'].astype(int).tolist()} but the data hold "
                                 f"{report.total_rows} frames")
    if report.ep_stats:
        _aggregation(report, arrays)


def _aggregation(report: Findings, arrays: dict[str, dict[str, np.ndarray]]) -> None:
    try:
        agg = aggregate_stats(report.ep_stats)
    except (ValueError, KeyError):
        return
    for name, st in arrays.items():
        if name not in agg or len(st) != len(STAT_KEYS):
            continue
        bad = [k for k in STAT_KEYS if not close(st[k], agg[name][k])]
        if bad:
            report.add(STATS_PATH, f"{name}: {', '.join(bad)} disagree with the aggregate of the per-episode "
                                 f"stats in meta/episodes")

# §8 videos (existence of every referenced file)
