"""Episodes from MCAP files: every layout field rebuilt from its topic, checked against the layout."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError, TopicError
from ...layout import Episode, Layout
from .channels import RawChannel
from .columns import read_raw
from .file import McapFile
from .topics import EPISODE_METADATA, TopicSpec, topic_table


def _describe(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(value) + "]"
    return repr(value)


def _distinct(col: np.ndarray, fixed: bool) -> list[object]:
    """The distinct values of a string column (one row suffices where the layout fixed it)."""
    rows = col[:1] if fixed else col
    seen: dict[object, object] = {}
    for row in rows:
        value = list(row) if isinstance(row, np.ndarray | list) else row
        value = [str(v) for v in value] if isinstance(value, list) else str(value)
        seen.setdefault(tuple(value) if isinstance(value, list) else value, value)
    return list(seen.values())


def _check_constants(path: Path, robot: str, spec: TopicSpec, raw: RawChannel) -> None:
    """Frame ids and joint or foot names as the layout has them."""
    for key, want in spec.layout.constants.items():
        col = raw.constants.get(key)
        if col is None:
            raise TopicError(path, spec.topic, f"lacks {key} (the {robot} layout expects {_describe(want)})")
        for got in _distinct(col, raw.fixed):
            if got == want:
                continue
            if key == "name" and spec.msgtype == "sensor_msgs/msg/JointState":
                if len(got) != len(want):
                    raise TopicError(path, spec.topic, f"has {len(got)} joints, the {robot} layout has {len(want)}")
                raise TopicError(path, spec.topic, f"joint names {_describe(got)} do not match the {robot} layout's "
                                                   f"{_describe(want)}")
            raise TopicError(path, spec.topic, f"has {key} {_describe(got)}, the {robot} layout expects "
                                               f"{_describe(want)}")


def _check_slots(path: Path, robot: str, spec: TopicSpec, raw: RawChannel) -> None:
    """Every numeric field the layout needs, with its shape."""
    for name, slot in spec.layout.slots.items():
        col = raw.slots.get(name)
        if col is None:
            raise TopicError(path, spec.topic, f"has no field {name} (its message layout differs from the {robot} "
                                               f"layout)")
        if len(col) and (col.dtype == object or col.shape[1:] != slot.shape):
            got = "varying" if col.dtype == object else f"{col.shape[1:]}"
            raise TopicError(path, spec.topic, f"has field {name} of shape {got} per message, the {robot} "
                                               f"layout expects {slot.shape}")


def _channels(f: McapFile, layout: Layout, specs: list[TopicSpec]) -> list[int]:
    """The channel id of each topic the layout needs, checked for its message type."""
    cids = []
    for spec in specs:
        ch = f.channel_for(spec.topic)
        if ch is None:
            raise TopicError(f.path, spec.topic, f"is missing (the {layout.robot} layout needs it)")
        msgtype = f.msgtype(ch)
        if msgtype != spec.msgtype:
            raise TopicError(f.path, spec.topic, f"has type {msgtype}, the {layout.robot} layout expects "
                                                 f"{spec.msgtype}")
        cids.append(ch.id)
    return cids


def _episode_meta(meta: dict[str, str]) -> dict[str, Any]:
    """The episode's ``meta`` dict from the metadata record (empty where it is not a JSON object)."""
    try:
        extra = json.loads(meta.get("meta", "{}"))
    except json.JSONDecodeError:
        return {}
    return extra if isinstance(extra, dict) else {}


def _stamps(spec: TopicSpec, raw: RawChannel, n: int) -> np.ndarray:
    if not spec.stamp:
        return raw.log_time[:n]
    return raw.slots[f"{spec.stamp}.sec"][:n].astype(np.int64) * 1_000_000_000 \
        + raw.slots[f"{spec.stamp}.nanosec"][:n].astype(np.int64)


def read_episode(path: str | Path, layout: Layout, *, recover: bool = True) -> Episode:
    """The episode stored in ``path``, every field of ``layout`` rebuilt from its topic.

    Raises :class:`FormatError` when the file is not ``ros2`` or its topics, message types, joint
    names or counts do not match the layout. A truncated file gives the ticks of its complete
    chunks (with a warning); with ``recover=False`` it raises instead.
    """
    with McapFile(path, recover=recover) as f:
        f.require_ros2()
        meta = f.metadata.get(EPISODE_METADATA, {})
        if meta.get("robot") not in (None, layout.robot):
            raise FormatError(f"holds a {meta['robot']} episode, not {layout.robot}", path=f.path)
        specs = [s for s in topic_table(layout) if not s.write_only]
        cids = _channels(f, layout, specs)
        raws = read_raw(f, cids)
        complete = f.complete
    counts = {spec.topic: len(raws[cid]) for spec, cid in zip(specs, cids, strict=True)}
    n = min(counts.values())
    task = meta.get("task", "")
    extra = _episode_meta(meta)
    if n == 0:
        empty = {f.name: np.zeros((0, *f.shape), dtype=f.np_dtype) for f in layout.fields}
        return Episode(layout, empty, task=task, meta=extra)
    for spec, cid in zip(specs, cids, strict=True):
        _check_constants(f.path, layout.robot, spec, raws[cid])
        _check_slots(f.path, layout.robot, spec, raws[cid])
    if complete and len(set(counts.values())) > 1:
        raise FormatError("topics have different message counts: " + ", ".join(f"{t} {c}" for t, c in counts.items()),
                          path=f.path)
    expected = np.arange(n, dtype=np.int64) * layout.period_ns
    data: dict[str, np.ndarray] = {}
    for spec, cid in zip(specs, cids, strict=True):
        stamps = _stamps(spec, raws[cid], n)
        if not np.array_equal(stamps, expected):
            bad = int(np.argmax(stamps != expected))
            raise TopicError(f.path, spec.topic, f"is stamped {int(stamps[bad])} ns, the {layout.rate_hz} Hz layout "
                                                 f"expects {int(expected[bad])} ns", index=bad)
        data.update(spec.recover(raws[cid].slots, n))
    return Episode(layout, data, task=task, meta=extra)
