"""LeRobot v3.0 features: the layout ↔ feature mapping and the feature ↔ parquet column types."""

from __future__ import annotations

import json
from dataclasses import dataclass
from math import prod
from typing import Any

import numpy as np
import pyarrow as pa

from ...layout import Layout

CODEBASE_VERSION = "v3.0"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
DEFAULT_CHUNK_SIZE = 1000
DEFAULT_DATA_FILE_SIZE_IN_MB = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 200

#: The five features every LeRobot dataset has, in the order the official writer appends them.
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
STAT_KEYS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
VISUAL_DTYPES = ("image", "video")

STATE = "observation.state"
ENVIRONMENT_STATE = "observation.environment_state"
ACTION = "action"
SUCCESS = "next.success"


@dataclass(frozen=True)
class Part:
    """Layout field ``field`` occupies columns ``[start, stop)`` of a feature's flat per-frame vector."""

    field: str
    start: int
    stop: int


@dataclass(frozen=True)
class FeatureSpec:
    """One LeRobot feature built from one or more layout fields (concatenated in order)."""

    name: str
    dtype: str
    size: int
    names: tuple[str, ...]
    parts: tuple[Part, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        """The feature shape as info.json states it (``(1,)`` for scalars)."""
        return (self.size,)

    def info(self) -> dict[str, Any]:
        """The feature's entry in ``info.json``."""
        return {"dtype": self.dtype, "shape": [self.size], "names": list(self.names)}


def _spec(layout: Layout, name: str, fields: list[str]) -> FeatureSpec:
    parts, start = [], 0
    for f in layout.select(fields):
        parts.append(Part(f.name, start, start + f.size))
        start += f.size
    dtypes = {layout.field(n).dtype for n in fields}
    if len(dtypes) == 1:
        dtype = dtypes.pop()
    elif dtypes <= {"bool", "float32"}:
        # bool 0/1 fits float32 exactly, so the concatenation stays invertible
        dtype = "float32"
    else:
        raise ValueError(f"layout {layout.robot}: fields {fields} of feature {name} have no common lossless dtype")
    return FeatureSpec(name, dtype, start, tuple(layout.element_names(fields)), tuple(parts))


def features_for_layout(layout: Layout) -> list[FeatureSpec]:
    """The LeRobot features of ``layout``, in column order (the five defaults not included).

    ``observation.state`` concatenates the VAE-input robot fields, ``observation.environment_state``
    the environment fields (the goal), ``action`` is the action field, a ``success`` field becomes
    ``next.success``, and every other field becomes ``observation.<field>``, flattened to ``[size]``.
    """
    action = layout.action
    state = [f.name for f in layout.vae_inputs if not f.environment and f is not action]
    env = [f.name for f in layout.environment if f is not action]
    specs: list[FeatureSpec] = []
    if state:
        specs.append(_spec(layout, STATE, state))
    if env:
        specs.append(_spec(layout, ENVIRONMENT_STATE, env))
    specs.append(_spec(layout, ACTION, [action.name]))
    used = {*state, *env, action.name}
    for f in layout.fields:
        if f.name in used:
            continue
        name = SUCCESS if f.name == "success" else f"observation.{f.name}"
        specs.append(_spec(layout, name, [f.name]))
    names = [s.name for s in specs]
    clash = sorted({n for n in names if names.count(n) > 1} | (set(names) & set(DEFAULT_FEATURES)))
    if clash:
        raise ValueError(f"layout {layout.robot}: feature name(s) {clash} occur twice")
    bad = [n for n in names if "/" in n]
    if bad:
        raise ValueError(f"layout {layout.robot}: feature names must not contain '/': {bad}")
    return specs


def info_features(specs: list[FeatureSpec]) -> dict[str, dict[str, Any]]:
    """``info.json`` ``features``: the layout's features followed by the five defaults."""
    out = {s.name: s.info() for s in specs}
    out.update({k: dict(v, shape=list(v["shape"])) for k, v in DEFAULT_FEATURES.items()})
    return out


def arrow_value_type(dtype: str) -> pa.DataType:
    """The arrow type of one element of a feature of ``dtype``."""
    if dtype == "string":
        return pa.string()
    if dtype == "image":
        return pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    return pa.from_numpy_dtype(np.dtype(dtype))


def arrow_type(feature: dict[str, Any]) -> pa.DataType | None:
    """The parquet column type of a feature (spec §3); ``None`` for videos, which have no column."""
    dtype, shape = feature["dtype"], [int(s) for s in feature["shape"]]
    if dtype == "video":
        return None
    value = arrow_value_type(dtype)
    if dtype in ("image", "string") or shape == [1]:
        return value
    if len(shape) == 1:
        return pa.list_(value, shape[0])
    for _ in shape:
        value = pa.list_(value)
    return value


def data_schema(features: dict[str, dict[str, Any]]) -> pa.Schema:
    """The data parquet schema, with the ``huggingface`` metadata the ``datasets`` library writes."""
    fields = [pa.field(k, t) for k, v in features.items() if (t := arrow_type(v)) is not None]
    return pa.schema(fields, metadata={"huggingface": hf_metadata(features)})


def _hf_feature(feature: dict[str, Any]) -> dict[str, Any]:
    dtype, shape = feature["dtype"], [int(s) for s in feature["shape"]]
    if dtype == "image":
        return {"_type": "Image"}
    value = {"dtype": "string" if dtype == "string" else np.dtype(dtype).name, "_type": "Value"}
    if shape == [1] or dtype == "string":
        return value
    if len(shape) == 1:
        return {"feature": value, "length": shape[0], "_type": "List"}
    return {"shape": shape, "dtype": value["dtype"], "_type": f"Array{len(shape)}D"}


def hf_metadata(features: dict[str, dict[str, Any]]) -> str:
    """The ``huggingface`` schema metadata (``datasets`` features) of a data file."""
    feats = {k: _hf_feature(v) for k, v in features.items() if v["dtype"] != "video"}
    return json.dumps({"info": {"features": feats}})


def feature_size(feature: dict[str, Any]) -> int:
    """Elements per frame of a non-visual feature."""
    return prod(int(s) for s in feature["shape"])


def stat_shape(feature: dict[str, Any], stat: str) -> tuple[int, ...]:
    """The shape a stat of a feature has in ``stats.json`` and the episodes' ``stats/*`` columns."""
    if stat == "count":
        return (1,)
    if feature["dtype"] in VISUAL_DTYPES:
        return (3, 1, 1)
    return tuple(int(s) for s in feature["shape"])


def stats_value_type(feature: dict[str, Any], stat: str) -> pa.DataType:
    """Element type of a ``stats/<feature>/<stat>`` column, as the official writer stores it."""
    if stat == "count":
        return pa.int64()
    if stat in ("min", "max") and feature["dtype"] not in VISUAL_DTYPES:
        kind = np.dtype(feature["dtype"]).kind if feature["dtype"] != "string" else "f"
        if kind == "b":
            return pa.bool_()
        if kind in "iu":
            return pa.int64()
    return pa.float64()


def stats_column_type(feature: dict[str, Any], stat: str) -> pa.DataType:
    """Type of a ``stats/<feature>/<stat>`` column (nested for image/video stats ``[3,1,1]``)."""
    t = stats_value_type(feature, stat)
    for _ in stat_shape(feature, stat):
        t = pa.list_(t)
    return t


def episodes_schema(features: dict[str, dict[str, Any]]) -> pa.Schema:
    """Schema of ``meta/episodes`` files (spec §5), identical across files."""
    fields = [
        pa.field("episode_index", pa.int64()),
        pa.field("tasks", pa.list_(pa.string())),
        pa.field("length", pa.int64()),
        pa.field("data/chunk_index", pa.int64()),
        pa.field("data/file_index", pa.int64()),
        pa.field("dataset_from_index", pa.int64()),
        pa.field("dataset_to_index", pa.int64()),
    ]
    for k, v in features.items():
        if v["dtype"] == "video":
            fields += [pa.field(f"videos/{k}/chunk_index", pa.int64()), pa.field(f"videos/{k}/file_index", pa.int64()),
                       pa.field(f"videos/{k}/from_timestamp", pa.float64()),
                       pa.field(f"videos/{k}/to_timestamp", pa.float64())]
    for k, v in features.items():
        if v["dtype"] == "string":
            continue
        fields += [pa.field(f"stats/{k}/{s}", stats_column_type(v, s)) for s in STAT_KEYS]
    fields += [pa.field("meta/episodes/chunk_index", pa.int64()), pa.field("meta/episodes/file_index", pa.int64())]
    return pa.schema(fields)


def tasks_pandas_metadata(index_column: str = "task") -> str:
    """The ``pandas`` schema metadata that makes ``pd.read_parquet`` index tasks by their string (spec §6)."""
    meta = {
        "index_columns": [index_column],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
            {"name": index_column, "field_name": index_column, "pandas_type": "unicode", "numpy_type": "object",
             "metadata": None},
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return json.dumps(meta)


def tasks_schema() -> pa.Schema:
    """Schema of ``meta/tasks.parquet``: ``task_index`` plus the task strings as the pandas index."""
    return pa.schema([pa.field("task_index", pa.int64()), pa.field("task", pa.large_string())],
                     metadata={"pandas": tasks_pandas_metadata("task")})


def chunk_file_advance(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    """The next (chunk, file) index pair; a chunk holds files ``0..chunks_size-1`` (lerobot U:99)."""
    if file == chunks_size - 1:
        return chunk + 1, 0
    return chunk, file + 1
