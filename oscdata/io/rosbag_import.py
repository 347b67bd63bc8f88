"""Import rosbag2 directories, ROS 1 bags and ros2 MCAP files into layout episodes.

A mapping file (TOML) names, for every layout field, the topic and the message field that fills
it; messages are read with rosbags' ``AnyReader`` and resampled to the layout's control rate::

    robot = "a1"
    time = "header"            # "header" (message stamps) or "log" (recording time)

    [fields.joint_pos]
    topic = "/joint_states"
    field = "position"         # dotted path into the message
    order_by = "name"          # reorder elements by this message field to the layout's joint names
    # names = ["lf_hip", ...]  # or to these names of the log, given in layout order

    [fields.foot_pos]
    topic = "/feet"
    field = "feet[].position"  # "[]" maps over a sequence of sub-messages
    order_by = "feet[].name"

    [fields.cmd_twist]
    topic = "/cmd_vel"
    field = ["twist.linear.x", "twist.linear.y", "twist.angular.z"]  # several paths, concatenated

    [defaults]                 # constant values for fields the log does not have
    gait_phase = 0.0
"""

from __future__ import annotations

import struct
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import ReaderError as Rosbag1Error
from rosbags.rosbag2 import ReaderError as Rosbag2Error
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError

from ..errors import DataError, FormatError, OscError
from ..layout import Episode, Layout, get_layout
from .mcap import check_mcap
from .msgtypes import typestore

_VECTOR_KEYS = (("x", "y", "z", "w"), ("x", "y", "z"))
#: What rosbags' readers raise on damaged bytes: their own errors, and those of the parsing below them
#: (struct, index and value errors; decompression; asserts on record sizes in its MCAP storage).
_DAMAGED = (AnyReaderError, Rosbag1Error, Rosbag2Error, SerdeError, TypesysError, struct.error, IndexError,
            ValueError, EOFError, KeyError, AssertionError, zstandard.ZstdError)


@dataclass(frozen=True)
class FieldSource:
    """Where one layout field comes from."""

    field: str
    topic: str
    paths: tuple[str, ...]
    order_by: str | None = None
    names: tuple[str, ...] | None = None
    scale: float = 1.0


@dataclass(frozen=True)
class ImportMapping:
    """A parsed mapping file."""

    layout: Layout
    sources: tuple[FieldSource, ...]
    defaults: dict[str, Any]
    time: str = "header"

    @property
    def topics(self) -> list[str]:
        """Topics the mapping reads, in first-use order."""
        return list(dict.fromkeys(s.topic for s in self.sources))


def load_mapping(path: str | Path) -> ImportMapping:
    """Parse and check a mapping TOML file against the layout it names."""
    path = Path(path)
    if not path.is_file():
        raise OscError(f"{path}: mapping file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(f"not valid TOML ({exc})", path=path) from None
    if "robot" not in raw:
        raise FormatError("mapping must name the robot (robot = \"a1\" or \"panda\")", path=path)
    layout = get_layout(str(raw["robot"]))
    time = raw.get("time", "header")
    if time not in ("header", "log"):
        raise FormatError(f"time must be \"header\" or \"log\", not {time!r}", path=path)
    sources = []
    for name, spec in raw.get("fields", {}).items():
        if name not in layout:
            raise FormatError(f"field {name!r} is not in the {layout.robot} layout", path=path)
        if "topic" not in spec or "field" not in spec:
            raise FormatError(f"fields.{name} needs both topic and field", path=path)
        paths = (spec["field"],) if isinstance(spec["field"], str) else tuple(spec["field"])
        names = tuple(spec["names"]) if "names" in spec else None
        sources.append(FieldSource(name, spec["topic"], paths, spec.get("order_by"), names,
                                   float(spec.get("scale", 1.0))))
    defaults = dict(raw.get("defaults", {}))
    for name in defaults:
        if name not in layout:
            raise FormatError(f"default for {name!r}, which is not in the {layout.robot} layout", path=path)
    covered = {s.field for s in sources} | set(defaults)
    missing = [n for n in layout.names if n not in covered]
    if missing:
        raise FormatError(f"mapping gives no source or default for field(s) {', '.join(missing)}", path=path)
    return ImportMapping(layout, tuple(sources), defaults, time)


def _walk(value: Any, parts: list[str]) -> Any:
    """Follow a dotted path with ``[]`` sequence maps into a deserialised message."""
    if not parts:
        return value
    head, rest = parts[0], parts[1:]
    if head.endswith("[]"):
        return [_walk(item, rest) for item in getattr(value, head[:-2])]
    return _walk(getattr(value, head), rest)


def _to_numbers(value: Any) -> np.ndarray:
    """Message values (numbers, arrays, Vector3/Point/Quaternion, lists of them) as a float array."""
    if isinstance(value, list | tuple):
        return np.stack([_to_numbers(v) for v in value]) if value else np.zeros(0)
    if isinstance(value, np.ndarray):
        return value.astype(np.float64)
    if isinstance(value, bool | int | float | np.number | np.bool_):
        return np.array([float(value)])
    for keys in _VECTOR_KEYS:
        if all(hasattr(value, k) for k in keys):
            return np.array([float(getattr(value, k)) for k in keys])
    if hasattr(value, "data"):
        return _to_numbers(value.data)
    raise FormatError(f"cannot turn a {type(value).__name__} into numbers")


def _stamp_ns(msg: Any) -> int | None:
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _said(exc: BaseException) -> str:
    """What a reader's exception says, or its type where it says nothing."""
    return str(exc) or type(exc).__name__


def _check_mcap_files(paths: Sequence[Path]) -> None:
    """Refuse damaged MCAP files (given, or in a rosbag2 directory) before rosbags reads them: its
    reader trusts record lengths (a damaged one makes it allocate that many bytes)."""
    for path in paths:
        for f in [path] if path.suffix == ".mcap" else sorted(path.glob("*.mcap")) if path.is_dir() else []:
            problems = check_mcap(f)
            if problems:
                more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
                raise FormatError(f"damaged MCAP: {problems[0]}{more}", path=f)


def _read_topics(paths: Sequence[Path], mapping: ImportMapping) -> dict[str, list[tuple[int, Any]]]:
    """Deserialised messages per mapped topic with their chosen timestamps."""
    _check_mcap_files(paths)
    try:
        reader = AnyReader(list(paths), default_typestore=typestore())
        reader.open()
    except (*_DAMAGED, FileNotFoundError) as exc:
        raise FormatError(f"cannot open as a rosbag ({_said(exc)})", path=", ".join(map(str, paths))) from None
    try:
        present = {c.topic for c in reader.connections}
        missing = [t for t in mapping.topics if t not in present]
        if missing:
            raise FormatError(f"topic(s) {', '.join(missing)} named in the mapping are not in the log "
                              f"(it has {', '.join(sorted(present)) or 'no topics'})", path=paths[0])
        conns = [c for c in reader.connections if c.topic in mapping.topics]
        out: dict[str, list[tuple[int, Any]]] = {t: [] for t in mapping.topics}
        for conn, log_time, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = _stamp_ns(msg) if mapping.time == "header" else None
            out[conn.topic].append((log_time if stamp is None else stamp, msg))
    except _DAMAGED as exc:
        raise FormatError(f"damaged log: {_said(exc)}", path=paths[0]) from None
    finally:
        reader.close()
    for topic, msgs in out.items():
        if not msgs:
            raise FormatError(f"topic {topic} has no messages", path=paths[0])
        msgs.sort(key=lambda m: m[0])
    return out


def _field_series(source: FieldSource, msgs: list[tuple[int, Any]], layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps and values (n, *field.shape) of one field from its topic's messages."""
    field = layout.field(source.field)
    # order_by reorders elements to the given names (default: the layout's joint or foot names)
    wanted = list(source.names or (layout.joint_names if field.frame == "joint" else layout.foot_names))
    times, values = [], []
    for t, msg in msgs:
        try:
            val = np.concatenate([_to_numbers(_walk(msg, p.split("."))).reshape(-1) for p in source.paths])
        except AttributeError as exc:
            raise FormatError(f"topic {source.topic}: message has no field {'/'.join(source.paths)!r} "
                              f"({exc})") from None
        except ValueError as exc:  # sequences of differing lengths
            raise DataError(f"topic {source.topic}: {'/'.join(source.paths)} of the message at {t} ns is not "
                            f"an array of numbers ({exc})") from None
        if source.order_by:
            names = [str(n) for n in _walk(msg, source.order_by.split("."))]
            if wanted and names != wanted:
                try:
                    val = val.reshape(len(names), -1)[[names.index(w) for w in wanted]]
                except ValueError:
                    raise DataError(f"topic {source.topic}: names {names} lack some of {wanted}") from None
        if val.size != field.size:
            raise DataError(f"field {field.name}: {source.topic} {'/'.join(source.paths)} gives {val.size} values, "
                            f"the layout wants {field.size} {field.shape}")
        times.append(t)
        values.append(val.reshape(field.shape) * source.scale)
    return np.asarray(times, dtype=np.int64), np.stack(values)


def _resample(times: np.ndarray, values: np.ndarray, grid: np.ndarray, kind: str) -> np.ndarray:
    """Values at ``grid`` times: linear for floats, previous sample for bools, nlerp for quaternions."""
    flat = values.reshape(len(values), -1)
    if kind == "bool":
        idx = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(times) - 1)
        return flat[idx].reshape(len(grid), *values.shape[1:])
    if kind == "quat":
        # keep consecutive quaternions in one hemisphere so interpolation takes the short way
        flat = flat.copy()
        for i in range(1, len(flat)):
            if np.dot(flat[i], flat[i - 1]) < 0:
                flat[i] = -flat[i]
    out = np.stack([np.interp(grid, times, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    if kind == "quat":
        out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out.reshape(len(grid), *values.shape[1:])


def import_rosbag(paths: Sequence[str | Path], mapping: ImportMapping) -> Episode:
    """One episode of ``mapping.layout`` from a recording (rosbag2 dir, ROS 1 bags or an MCAP file)."""
    paths = [Path(p) for p in paths]
    for p in paths:
        if not p.exists():
            raise OscError(f"{p}: no such file or directory")
    layout = mapping.layout
    msgs = _read_topics(paths, mapping)
    series = {s.field: _field_series(s, msgs[s.topic], layout) for s in mapping.sources}
    start = max(int(t[0]) for t, _ in series.values())
    end = min(int(t[-1]) for t, _ in series.values())
    period = layout.period_ns
    if end - start < period:
        raise DataError(f"{paths[0]}: mapped topics overlap for less than one control period")
    grid = np.arange(start, end + 1, period, dtype=np.int64)
    data: dict[str, np.ndarray] = {}
    for f in layout.fields:
        if f.name in series:
            t, v = series[f.name]
            kind = "bool" if f.dtype == "bool" else "quat" if f.name.endswith("quat") else "float"
            data[f.name] = _resample(t, v, grid, kind).astype(f.np_dtype)
        else:
            data[f.name] = np.broadcast_to(np.asarray(mapping.defaults[f.name], dtype=f.np_dtype),
                                           (len(grid), *f.shape)).copy()
    source = {"files": [str(p) for p in paths], "start_ns": start, "end_ns": int(grid[-1])}
    return Episode(layout, data, meta={"imported_from": source})
