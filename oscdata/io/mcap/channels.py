"""Decoding one channel's messages into raw slot columns.

A channel whose messages all share one CDR byte layout is decoded a whole chunk at a time
through :class:`~oscdata.io.mcap.cdr.FixedLayout` (one structured-array view per chunk); the
first message that breaks the layout raises :class:`Fallback`, and the channel is read again
message by message with rosbags.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.opcode import Opcode
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from ...errors import DataError, FormatError
from .cdr import PRIMITIVE_DTYPES, FixedLayout, uniform_members
from .file import McapFile
from .records import MESSAGE_HEAD, MESSAGE_HEADER, PREFIX, damaged


@dataclass
class RawChannel:
    """One channel read: raw slot columns, string constants and message times."""

    msgtype: str
    fixed: bool
    log_time: np.ndarray
    publish_time: np.ndarray
    slots: dict[str, np.ndarray]
    constants: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.log_time)

    def sorted_by_log_time(self) -> RawChannel:
        """The same messages ordered by log time (stable), as readers expect them."""
        if len(self) < 2 or not (np.diff(self.log_time) < 0).any():
            return self
        order = np.argsort(self.log_time, kind="stable")
        return RawChannel(self.msgtype, self.fixed, self.log_time[order], self.publish_time[order],
                          {k: v[order] for k, v in self.slots.items()},
                          {k: v[order] for k, v in self.constants.items()})


class Fallback(Exception):
    """Channel ``cid`` has messages that do not share one byte layout: decode it with rosbags."""

    def __init__(self, cid: int) -> None:
        self.cid = cid


def _message_fields(store: Typestore, typename: str, msg: object, prefix: str, out: dict, kinds: dict) -> None:
    """Flatten a decoded message into raw slot paths, as FixedLayout names them."""
    for name, desc in store.get_msgdef(typename).fields:
        val = getattr(msg, name)
        path = prefix + name
        if desc[0] == Nodetype.NAME:
            _struct_fields(store, desc[1], val, path, out, kinds)
        elif desc[0] == Nodetype.BASE:
            out[path] = val
            kinds[path] = desc[1][0]
        else:
            sub = desc[1][0]
            if sub[0] == Nodetype.BASE:
                out[path] = list(val) if sub[1][0] == "string" else np.asarray(val)
                kinds[path] = sub[1][0] if sub[1][0] == "string" else "array"
            else:
                for i, item in enumerate(val):
                    _struct_fields(store, sub[1], item, f"{path}[{i}]", out, kinds)


def _struct_fields(store: Typestore, typename: str, val: object, path: str, out: dict, kinds: dict) -> None:
    if uniform_members(store, typename):
        out[path] = np.array([getattr(val, n) for n, _ in store.get_msgdef(typename).fields])
        kinds[path] = "array"
    else:
        _message_fields(store, typename, val, path + ".", out, kinds)


def _column(values: list, kind: str | None) -> np.ndarray:
    if kind in PRIMITIVE_DTYPES and all(v is not None for v in values):
        return np.array(values, dtype=np.dtype(PRIMITIVE_DTYPES[kind]).newbyteorder("="))
    try:
        arr = np.array(values)
        if arr.dtype != object and arr.shape[:1] == (len(values),):
            return arr
    except ValueError:
        pass
    out = np.empty(len(values), dtype=object)
    for i, v in enumerate(values):
        out[i] = v
    return out


def rows(data: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """``(m, width)`` bytes starting at each offset: a strided view where the offsets are evenly spaced."""
    steps = np.diff(offsets)
    if not len(steps) or ((steps == steps[0]).all() and steps[0] >= width):
        step = int(steps[0]) if len(steps) else width
        return np.lib.stride_tricks.as_strided(data[int(offsets[0]):], shape=(len(offsets), width),
                                               strides=(step, 1), writeable=False)
    return data[offsets[:, None] + np.arange(width)]


class ChannelReader:
    """Gathers the messages of channel ``cid`` chunk by chunk (``add``) into ``total`` preallocated rows."""

    def __init__(self, f: McapFile, cid: int, store: Typestore, generic: bool, total: int) -> None:
        self.path: Path = f.path
        self.cid = cid
        self.channel = f.channels[cid]
        self.msgtype = f.msgtype(self.channel)
        if self.channel.message_encoding != "cdr":
            raise FormatError(f"topic {self.channel.topic} has message encoding {self.channel.message_encoding!r}, "
                              f"expected 'cdr'", path=f.path)
        self.store = store
        self.generic = generic
        self.total = total
        self.layout: FixedLayout | None = None
        self.record: np.dtype | None = None
        self.out: dict[str, np.ndarray] = {}
        self.log = np.empty(total, dtype=np.int64)
        self.pub = np.empty(total, dtype=np.int64)
        self.filled = 0
        self.messages: list[dict] = []
        self.kinds: dict[str, str] = {}

    def _decode(self, payload: bytes, offset: int, chunk_at: int | None) -> Any:
        try:
            return self.store.deserialize_cdr(payload, self.msgtype)
        except Exception as exc:  # rosbags raises SerdeError and assorted struct and index errors
            raise damaged(self.path, offset, f"its {self.channel.topic} payload does not decode as {self.msgtype} "
                          f"({exc})", Opcode.MESSAGE, chunk=chunk_at) from None

    def add(self, data: np.ndarray, offsets: np.ndarray, times: np.ndarray, chunk_at: int | None,
            index_at: int | None = None) -> None:
        """Add the messages whose records start at ``offsets`` of ``data`` (a chunk's records, or the
        whole file when ``chunk_at`` is ``None``); ``times`` are their log times as indexed by the
        message index record at file offset ``index_at`` (``None``: an index rebuilt from the records)."""
        m = len(offsets)
        if not m:
            return
        if offsets.min() < 0 or offsets.max() + MESSAGE_HEADER > len(data):
            raise self._index_error(chunk_at, index_at, "points past the end of the chunk")
        if self.filled + m > self.total:
            raise FormatError(f"{self.channel.topic} has more messages than its indexes say", path=self.path)
        heads = rows(data, offsets, MESSAGE_HEADER).view(MESSAGE_HEAD)[:, 0]
        if (heads["op"] != Opcode.MESSAGE).any() or (heads["cid"] != self.cid).any() \
                or (heads["log"].astype(np.int64) != times).any():
            raise self._index_error(chunk_at, index_at, f"does not point at the messages of {self.channel.topic}")
        room = (len(data) - PREFIX.size - offsets).astype(np.uint64)  # offsets leave room for a message header
        if (heads["length"] > room).any():
            bad = int(offsets[np.argmax(heads["length"] > room)])
            raise damaged(self.path, bad, "it runs past the end of its chunk", Opcode.MESSAGE, chunk=chunk_at)
        span = slice(self.filled, self.filled + m)
        self.log[span] = heads["log"]
        self.pub[span] = heads["pub"]
        if self.generic:
            self._add_generic(data, offsets, heads["length"], chunk_at)
        else:
            self._add_fixed(data, offsets, heads["length"], chunk_at, span)
        self.filled += m

    def _index_error(self, chunk_at: int | None, index_at: int | None, problem: str) -> FormatError:
        if index_at is not None:
            return damaged(self.path, index_at, f"it {problem}", Opcode.MESSAGE_INDEX)
        where = f"the chunk at byte {chunk_at}" if chunk_at is not None else "the messages outside chunks"
        return FormatError(f"message index of {where} {problem}", path=self.path)

    def _add_fixed(self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, chunk_at: int | None,
                   span: slice) -> None:
        if self.layout is None:
            start = int(offsets[0])
            example = self._decode(data[start + MESSAGE_HEADER:start + PREFIX.size + int(lengths[0])].tobytes(),
                                   start, chunk_at)
            try:
                self.layout = FixedLayout(self.store, self.msgtype, example)
            except (DataError, FormatError):
                raise Fallback(self.cid) from None
            self.record = self.layout.record_dtype(MESSAGE_HEADER, "")
            self.out = {name: np.empty((self.total, *s.shape), dtype=s.dtype.newbyteorder("="))
                        for name, s in self.layout.slots.items()}
        layout = self.layout
        size = MESSAGE_HEADER + layout.size
        if (lengths != size - PREFIX.size).any():
            raise Fallback(self.cid)
        records = rows(data, offsets, size)
        if layout.first_mismatch(records[:, MESSAGE_HEADER:]) >= 0:
            raise Fallback(self.cid)
        view = records.view(self.record)[:, 0]
        for name, out in self.out.items():
            out[span] = view[name]

    def _add_generic(self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, chunk_at: int | None) -> None:
        for off, length in zip(offsets.tolist(), lengths.tolist(), strict=True):
            msg = self._decode(data[off + MESSAGE_HEADER:off + PREFIX.size + length].tobytes(), off, chunk_at)
            flat: dict = {}
            _message_fields(self.store, self.msgtype, msg, "", flat, self.kinds)
            self.messages.append(flat)

    def result(self) -> RawChannel:
        """The channel's columns, ordered by log time."""
        n = self.filled
        logs, pubs = self.log[:n], self.pub[:n]
        if self.generic or self.layout is None:
            keys: dict[str, None] = {}
            for m in self.messages:
                keys.update(dict.fromkeys(m))
            cols = {k: _column([m.get(k) for m in self.messages], self.kinds.get(k)) for k in keys}
            consts = {k: v for k, v in cols.items() if self.kinds.get(k) == "string"}
            slots = {k: v for k, v in cols.items() if k not in consts}
            raw = RawChannel(self.msgtype, False, logs, pubs, slots, consts)
        else:
            slots = {name: out[:n] for name, out in self.out.items()}
            consts = {k: np.broadcast_to(np.array(v), (n, *np.shape(v))) for k, v in self.layout.constants.items()}
            raw = RawChannel(self.msgtype, True, logs, pubs, slots, consts)
        return raw.sorted_by_log_time()
