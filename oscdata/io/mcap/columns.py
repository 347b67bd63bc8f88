"""Columnar MCAP reading: numpy arrays per topic and field.

The chunk and message indexes say how many messages each channel has (so every column is
allocated once) and where they lie; each chunk is decompressed once and handed to every
channel's :class:`~oscdata.io.mcap.channels.ChannelReader`. A truncated file is read up to its
last complete chunk, with a :class:`~oscdata.io.mcap.file.McapRecoveryWarning` saying where it broke.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ...errors import FormatError, TopicError
from .channels import ChannelReader, Fallback, RawChannel
from .chunks import MessageIndex
from .file import McapFile

_INDEXED = re.compile(r"^(?P<head>[^\[]+)\[(?P<i>\d+)\](?:\.(?P<tail>.*))?$")


class Columns(dict):
    """Arrays of one topic keyed by field (``log_time``, ``stamp``, ``position``, ``feet.force`` ...).

    ``msgtype`` is the ROS message type; ``fixed`` says whether the vectorised path decoded it.
    """

    def __init__(self, topic: str, msgtype: str, fixed: bool, data: dict[str, np.ndarray]) -> None:
        super().__init__(data)
        self.topic = topic
        self.msgtype = msgtype
        self.fixed = fixed

    @property
    def messages(self) -> int:
        """Number of messages."""
        return len(self["log_time"])

    @property
    def fields(self) -> list[str]:
        """The field names."""
        return list(self.keys())


def _within(index: MessageIndex, inside: bool, lo: int, hi: int) -> MessageIndex:
    """The entries of a chunk's index whose log times lie in ``[lo, hi)`` (all of them if the chunk does)."""
    if inside:
        return index
    out: MessageIndex = {}
    for cid, (times, offsets) in index.items():
        keep = (times >= lo) & (times < hi)
        out[cid] = (times[keep], offsets[keep])
    return out


def _read_once(f: McapFile, cids: list[int], start_ns: int | None, end_ns: int | None,
               generic: set[int]) -> dict[int, RawChannel]:
    lo = -(2**63) if start_ns is None else int(start_ns)
    hi = 2**63 - 1 if end_ns is None else int(end_ns)
    wanted = set(cids)
    chunks = [c for c in f.chunks if c.end_time >= lo and c.start_time < hi
              and (c.index_offsets is None or wanted & c.index_offsets.keys())]
    # first pass, over the message indexes only: how many messages each channel gets
    indexes = {}
    totals = dict.fromkeys(cids, 0)
    for chunk in chunks:
        index = f.message_index(chunk)
        indexes[chunk.offset] = _within(index, lo <= chunk.start_time and chunk.end_time < hi, lo, hi)
        for cid, (times, _) in indexes[chunk.offset].items():
            if cid in wanted:
                totals[cid] += len(times)
    loose = np.array(f.loose, dtype=np.int64).reshape(-1, 3)
    loose = loose[(loose[:, 1] >= lo) & (loose[:, 1] < hi)]
    for cid in cids:
        totals[cid] += int((loose[:, 0] == cid).sum())
    if start_ns is None and end_ns is None:
        _check_totals(f, totals)
    store = f.typestore()
    readers = {cid: ChannelReader(f, cid, store, cid in generic, totals[cid]) for cid in cids}
    for chunk in chunks:
        data = f.chunk_records(chunk)
        index_at = chunk.index_offsets or {}
        for cid, (times, offsets) in indexes[chunk.offset].items():
            if cid in wanted:
                readers[cid].add(data, offsets, times, chunk.offset, index_at.get(cid))
    if len(loose):
        whole = np.frombuffer(f.mm, dtype=np.uint8)
        for cid in cids:
            mine = loose[loose[:, 0] == cid]
            readers[cid].add(whole, mine[:, 2], mine[:, 1], None)
        del whole
    return {cid: r.result() for cid, r in readers.items()}


def _check_totals(f: McapFile, totals: dict[int, int]) -> None:
    """The message indexes of a whole, complete file must list as many messages as its statistics count."""
    if not f.complete or f.statistics is None:
        return
    stated = f.statistics.channel_message_counts
    for cid, n in totals.items():
        if n != stated.get(cid, 0):
            raise FormatError(f"the message indexes list {n} messages on {f.channels[cid].topic}, the statistics "
                              f"say {stated.get(cid, 0)}", path=f.path)


def read_raw(f: McapFile, cids: list[int], start_ns: int | None = None, end_ns: int | None = None
             ) -> dict[int, RawChannel]:
    """Raw slot columns of channels ``cids`` with log times in ``[start_ns, end_ns)``."""
    generic: set[int] = set()
    while True:
        try:
            return _read_once(f, cids, start_ns, end_ns, generic)
        except Fallback as fb:
            generic.add(fb.cid)


def _stamps_combined(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``x.sec`` and ``x.nanosec`` pairs as one int64 nanosecond column ``x``."""
    combined: dict[str, np.ndarray] = {}
    for key, val in cols.items():
        if key.endswith(".nanosec") and key[:-8] + ".sec" in cols:
            continue
        if key.endswith(".sec") and key[:-4] + ".nanosec" in cols:
            ns = cols[key[:-4] + ".nanosec"]
            combined[key[:-4]] = val.astype(np.int64) * 1_000_000_000 + ns.astype(np.int64)
        else:
            combined[key] = val
    return combined


def _stacked(combined: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Indexed paths (``feet[2].force``) stacked along axis 1 (``feet.force``) where every member has one shape."""
    groups: dict[str, dict[int, str]] = {}
    for key in combined:
        m = _INDEXED.match(key)
        if m:
            name = m["head"] + (f".{m['tail']}" if m["tail"] else "")
            groups.setdefault(name, {})[int(m["i"])] = key
    stacked: dict[str, np.ndarray] = {}
    done: set[str] = set()
    for key in combined:
        m = _INDEXED.match(key)
        if not m:
            stacked[key] = combined[key]
            continue
        name = m["head"] + (f".{m['tail']}" if m["tail"] else "")
        if name in done:
            continue
        members = groups[name]
        complete = sorted(members) == list(range(len(members)))
        arrays = [combined[members[i]] for i in range(len(members))] if complete else []
        if arrays and len({(a.shape, a.dtype) for a in arrays}) == 1 and arrays[0].dtype != object:
            stacked[name] = np.stack(arrays, axis=1)
            done.add(name)
        else:
            stacked[key] = combined[key]
    return stacked


def present(raw: RawChannel) -> dict[str, np.ndarray]:
    """Raw slots as user-facing columns: times as int64 ns, ``header.stamp`` as ``stamp``, indexed
    paths (``feet[2].force``) stacked along axis 1 (``feet.force``)."""
    stacked = _stacked(_stamps_combined({**raw.slots, **raw.constants}))
    out = {"log_time": raw.log_time, "publish_time": raw.publish_time}
    if "header.stamp" in stacked:
        out["stamp"] = stacked.pop("header.stamp")
    out.update(stacked)
    return out


def read_columns(path: str | Path, topics: Iterable[str] | None = None, *,
                 start_ns: int | None = None, end_ns: int | None = None) -> dict[str, Columns]:
    """Arrays per topic and field: ``{topic: {"log_time": int64[n], "stamp": int64[n], "position": ...}}``.

    ``start_ns`` (inclusive) and ``end_ns`` (exclusive) bound the log times; chunks outside the
    range are skipped via the chunk index. String fields come as (read-only) string arrays.
    """
    with McapFile(path) as f:
        f.require_ros2()
        if topics is None:
            chosen = list(f.channels)
        else:
            chosen = []
            for topic in topics:
                ch = f.channel_for(topic)
                if ch is None:
                    known = ", ".join(c.topic for c in f.channels.values())
                    raise TopicError(f.path, topic, f"is not in the file (topics: {known})")
                chosen.append(ch.id)
        raws = read_raw(f, chosen, start_ns, end_ns)
        return {f.channels[cid].topic: Columns(f.channels[cid].topic, raw.msgtype, raw.fixed, present(raw))
                for cid, raw in raws.items()}


def read_topic(path: str | Path, topic: str, *, start_ns: int | None = None, end_ns: int | None = None) -> Columns:
    """The columns of one topic (see :func:`read_columns`)."""
    return read_columns(path, [topic], start_ns=start_ns, end_ns=end_ns)[topic]
