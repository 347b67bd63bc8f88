"""Columnar MCAP reader: numpy arrays per topic and field, episodes, and an integrity check.

Channels whose messages all share one CDR byte layout (fixed strings and sequence lengths, as
our writer produces) are gathered with the chunk and message indexes and decoded for a whole
chunk at once through :class:`~oscdata.io.cdr.FixedLayout`; any other channel is decoded message
by message with rosbags. A truncated file is read up to its last complete chunk, with a
:class:`McapRecoveryWarning` saying where it broke.
"""

from __future__ import annotations

import contextlib
import json
import mmap
import re
import struct
import warnings
import zlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from ..errors import DataError, FormatError
from ..layout import Episode, Layout
from .cdr import PRIMITIVE_DTYPES, FixedLayout, uniform_members
from .mcap_writer import EPISODE_METADATA, MAGIC, MESSAGE_HEADER, PROFILE
from .msgtypes import typestore_for_schemas
from .topics import TopicSpec, topic_table

_FOOTER_SIZE = 1 + 8 + 20
_INDEXED = re.compile(r"^(?P<head>[^\[]+)\[(?P<i>\d+)\](?:\.(?P<tail>.*))?$")


class McapRecoveryWarning(UserWarning):
    """A damaged or truncated MCAP was read only in part."""


@dataclass
class ChunkInfo:
    """Where a chunk lies and what its index says (``index_offsets`` is ``None`` when its message
    indexes are missing and must be rebuilt from the records)."""

    offset: int
    length: int
    start_time: int
    end_time: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    uncompressed_crc: int
    index_offsets: dict[int, int] | None
    index_length: int = 0

    @property
    def data_offset(self) -> int:
        """File offset of the compressed records."""
        return self.offset + 9 + 28 + 4 + len(self.compression.encode()) + 8


def _parse(record_cls, body: bytes | memoryview):
    return record_cls.read(ReadDataStream(BytesIO(body)))


def _chunk_header(mm: mmap.mmap | bytes, pos: int, length: int) -> ChunkInfo:
    start, end, usize, crc = struct.unpack_from("<QQQI", mm, pos + 9)
    (clen,) = struct.unpack_from("<I", mm, pos + 9 + 28)
    compression = bytes(mm[pos + 9 + 32:pos + 9 + 32 + clen]).decode()
    (csize,) = struct.unpack_from("<Q", mm, pos + 9 + 32 + clen)
    if 32 + clen + 8 + csize != length:
        raise FormatError(f"chunk at byte {pos}: record length {length} does not match its {csize} data bytes")
    return ChunkInfo(pos, 9 + length, start, end, compression, csize, usize, crc, {})


def _decompress(raw: bytes | memoryview, compression: str, size: int) -> bytes:
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
    if compression == "lz4":
        return lz4.frame.decompress(raw)
    if compression == "":
        return bytes(raw)
    raise FormatError(f"unsupported chunk compression {compression!r}")


class McapFile:
    """An MCAP file opened for reading: header, schemas, channels, chunks, statistics, metadata.

    The summary (chunk index, statistics) is used when present and intact; otherwise the data
    section is scanned, and a truncated file yields its complete chunks plus a note in ``notes``
    (also issued as a :class:`McapRecoveryWarning`).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunks: list[ChunkInfo] = []
        self.statistics: Statistics | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.loose: list[tuple[int, int, int]] = []  # (channel id, log time, file offset) outside chunks
        self.notes: list[str] = []
        self.complete = True
        try:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - held open for the mmap until close()
        except OSError as exc:
            raise FormatError(f"{self.path}: cannot open: {exc.strerror}") from None
        self.size = self.path.stat().st_size
        if self.size == 0:
            self._fh.close()
            raise FormatError(f"{self.path}: empty file, not an MCAP")
        self.mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            self._open()
        except BaseException:
            self.close()
            raise
        for note in self.notes:
            warnings.warn(note, McapRecoveryWarning, stacklevel=3)

    def close(self) -> None:
        """Release the file."""
        # an array may still view the map; it is then unmapped when that array goes
        with contextlib.suppress(BufferError):
            self.mm.close()
        self._fh.close()

    def __enter__(self) -> McapFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- structure --------------------------------------------------------------------------------

    def _open(self) -> None:
        mm, size, path = self.mm, self.size, self.path
        if mm[:min(8, size)] != MAGIC[:min(8, size)]:
            raise FormatError(f"{path}: not an MCAP file (bad magic)")
        if size < 8 + 9 or size < 17 + struct.unpack_from("<Q", mm, 9)[0]:
            raise FormatError(f"{path}: truncated MCAP: breaks at byte {size} inside the header record")
        if mm[8] != Opcode.HEADER:
            raise FormatError(f"{path}: MCAP does not start with a header record (opcode {mm[8]:#04x})")
        (hlen,) = struct.unpack_from("<Q", mm, 9)
        self.header: Header = _parse(Header, mm[17:17 + hlen])
        self.data_start = 17 + hlen
        footer = self._footer()
        if footer is None:
            self.complete = False
            self._scan(self.data_start, size, truncated=True)
            return
        if footer.summary_start:
            try:
                self._read_summary(footer)
            except (FormatError, struct.error, UnicodeDecodeError, ValueError, EOFError) as exc:
                self.notes.append(f"{path}: unreadable summary ({exc}); scanned the data section instead")
                self.schemas, self.channels, self.chunks, self.statistics = {}, {}, [], None
                self._scan(self.data_start, footer.summary_start, truncated=False)
                return
            expected = self.statistics.message_count if self.statistics else None
            if not self.chunks and expected != 0:
                self._scan(self.data_start, footer.summary_start, truncated=False)
        else:
            self._scan(self.data_start, size - 8 - _FOOTER_SIZE, truncated=False)

    def _footer(self) -> Footer | None:
        mm, size = self.mm, self.size
        at = size - 8 - _FOOTER_SIZE
        if at < self.data_start or mm[size - 8:] != MAGIC or mm[at] != Opcode.FOOTER \
                or struct.unpack_from("<Q", mm, at + 1)[0] != 20:
            return None
        footer = _parse(Footer, mm[at + 9:at + _FOOTER_SIZE])
        if footer.summary_start and not self.data_start <= footer.summary_start <= at:
            return None
        self.footer_offset = at
        return footer

    def _read_summary(self, footer: Footer) -> None:
        mm = self.mm
        pos, end = footer.summary_start, self.footer_offset
        while pos < end:
            op = mm[pos]
            (length,) = struct.unpack_from("<Q", mm, pos + 1)
            if pos + 9 + length > end:
                raise FormatError(f"summary record at byte {pos} runs past the footer")
            body = mm[pos + 9:pos + 9 + length]
            if op == Opcode.SCHEMA:
                s = _parse(Schema, body)
                self.schemas[s.id] = s
            elif op == Opcode.CHANNEL:
                c = _parse(Channel, body)
                self.channels[c.id] = c
            elif op == Opcode.STATISTICS:
                self.statistics = _parse(Statistics, body)
            elif op == Opcode.CHUNK_INDEX:
                ci = _parse(ChunkIndex, body)
                (crc,) = struct.unpack_from("<I", mm, ci.chunk_start_offset + 9 + 24)
                self.chunks.append(ChunkInfo(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time,
                                             ci.message_end_time, ci.compression, ci.compressed_size,
                                             ci.uncompressed_size, crc, dict(ci.message_index_offsets) or None,
                                             ci.message_index_length))
            elif op == Opcode.METADATA_INDEX:
                mi = _parse(MetadataIndex, body)
                if mm[mi.offset] == Opcode.METADATA:
                    md = _parse(Metadata, mm[mi.offset + 9:mi.offset + mi.length])
                    self.metadata[md.name] = md.metadata
            pos += 9 + length

    def _scan(self, pos: int, end: int, *, truncated: bool) -> None:
        """Walk the data section record by record (no summary, or a damaged/truncated file)."""
        mm, size = self.mm, self.size
        chunks: list[ChunkInfo] = []
        broke: int | None = None
        while pos < end:
            if pos + 9 > size:
                broke = pos
                break
            op = mm[pos]
            (length,) = struct.unpack_from("<Q", mm, pos + 1)
            if op == 0 or pos + 9 + length > size:
                broke = pos
                break
            body = mm[pos + 9:pos + 9 + length] if op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA) else b""
            if op == Opcode.SCHEMA:
                s = _parse(Schema, body)
                self.schemas.setdefault(s.id, s)
            elif op == Opcode.CHANNEL:
                c = _parse(Channel, body)
                self.channels.setdefault(c.id, c)
            elif op == Opcode.CHUNK:
                chunks.append(_chunk_header(mm, pos, length))
            elif op == Opcode.MESSAGE_INDEX and chunks:
                (cid,) = struct.unpack_from("<H", mm, pos + 9)
                assert chunks[-1].index_offsets is not None
                chunks[-1].index_offsets[cid] = pos
                chunks[-1].index_length += 9 + length
            elif op == Opcode.MESSAGE:
                cid, _, log_time = struct.unpack_from("<HIQ", mm, pos + 9)
                self.loose.append((cid, log_time, pos))
            elif op == Opcode.METADATA:
                md = _parse(Metadata, body)
                self.metadata[md.name] = md.metadata
            elif op in (Opcode.DATA_END, Opcode.FOOTER):
                break
            pos += 9 + length
        for c in chunks:
            if not c.index_offsets:
                c.index_offsets = None
        if broke is not None and chunks:
            # the message indexes after the last chunk may be cut short
            chunks[-1].index_offsets = None
        self.chunks = chunks
        if chunks and not self.channels:
            # writers such as mcap's own put schemas and channels inside the chunks
            for c in chunks:
                _chunk_definitions(self.chunk_records(c), self.schemas, self.channels)
        if broke is not None:
            self.complete = False
            self.notes.append(f"{self.path}: truncated or damaged MCAP: records break at byte {broke} of {size}; "
                              f"recovered {len(chunks)} complete chunk(s)")
        elif truncated:
            self.notes.append(f"{self.path}: MCAP has no valid footer (cut after byte {pos} of {size}); "
                              f"the {len(chunks)} chunk(s) before that point are intact")

    # -- data -------------------------------------------------------------------------------------

    def chunk_records(self, chunk: ChunkInfo, *, validate_crc: bool = True) -> np.ndarray:
        """The decompressed records of a chunk as a uint8 array."""
        raw = self.mm[chunk.data_offset:chunk.data_offset + chunk.compressed_size]
        try:
            data = _decompress(raw, chunk.compression, chunk.uncompressed_size)
        except (zstandard.ZstdError, RuntimeError) as exc:
            raise FormatError(f"{self.path}: chunk at byte {chunk.offset} does not decompress: {exc}") from None
        if len(data) != chunk.uncompressed_size:
            raise FormatError(f"{self.path}: chunk at byte {chunk.offset} holds {len(data)} bytes, "
                              f"its header says {chunk.uncompressed_size}")
        if validate_crc and chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            raise FormatError(f"{self.path}: CRC mismatch in chunk at byte {chunk.offset}")
        return np.frombuffer(data, dtype=np.uint8)

    def message_index(self, chunk: ChunkInfo, records: np.ndarray | None = None
                      ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Channel id -> (log times, record offsets in the chunk) of the chunk's messages."""
        if chunk.index_offsets is None:
            return _scan_chunk(self.chunk_records(chunk) if records is None else records)
        out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for cid, at in chunk.index_offsets.items():
            if at + 15 > self.size or self.mm[at] != Opcode.MESSAGE_INDEX:
                raise FormatError(f"{self.path}: chunk index of chunk at byte {chunk.offset} points at byte {at}, "
                                  f"which is no message index")
            (n,) = struct.unpack_from("<I", self.mm, at + 11)
            entries = np.frombuffer(self.mm, dtype="<u8", count=n // 8, offset=at + 15).reshape(-1, 2)
            out[cid] = (entries[:, 0].astype(np.int64), entries[:, 1].astype(np.int64))
        return out

    def channel_for(self, topic: str) -> Channel | None:
        """The first channel of ``topic``, or ``None``."""
        return next((c for c in self.channels.values() if c.topic == topic), None)

    def msgtype(self, channel: Channel) -> str:
        """The schema name (ROS message type) of a channel."""
        schema = self.schemas.get(channel.schema_id)
        if schema is None:
            raise FormatError(f"{self.path}: channel {channel.topic} has no schema (id {channel.schema_id})")
        return schema.name

    def typestore(self) -> Typestore:
        """A typestore for the file's schemas."""
        return typestore_for_schemas({s.name: (s.encoding, s.data.decode()) for s in self.schemas.values()})

    def require_ros2(self) -> None:
        """Raise :class:`FormatError` unless the file has the ``ros2`` profile."""
        if self.header.profile != PROFILE:
            raise FormatError(f"{self.path}: MCAP profile is {self.header.profile!r}, expected 'ros2'")


def _chunk_definitions(data: bytes | np.ndarray, schemas: dict[int, Schema], channels: dict[int, Channel],
                       lo: int = 0, hi: int | None = None) -> int:
    """Add the schema and channel records found in ``data[lo:hi]`` (chunk records); returns the message count."""
    hi = len(data) if hi is None else hi
    messages = 0
    pos = lo
    while pos + 9 <= hi:
        op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > hi:
            break
        body = bytes(data[pos + 9:pos + 9 + length]) if op in (Opcode.SCHEMA, Opcode.CHANNEL) else b""
        if op == Opcode.SCHEMA:
            sch = _parse(Schema, body)
            schemas.setdefault(sch.id, sch)
        elif op == Opcode.CHANNEL:
            ch = _parse(Channel, body)
            channels.setdefault(ch.id, ch)
        elif op == Opcode.MESSAGE:
            messages += 1
        pos += 9 + length
    return messages


def _scan_chunk(records: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Message index rebuilt from a chunk's records."""
    data = records.tobytes() if isinstance(records, np.ndarray) else records
    found: dict[int, tuple[list[int], list[int]]] = {}
    pos = 0
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > len(data):
            break
        if op == Opcode.MESSAGE and length >= 22:
            cid, _, log_time = struct.unpack_from("<HIQ", data, pos + 9)
            times, offsets = found.setdefault(cid, ([], []))
            times.append(log_time)
            offsets.append(pos)
        pos += 9 + length
    return {cid: (np.array(t, dtype=np.int64), np.array(o, dtype=np.int64)) for cid, (t, o) in found.items()}


# -- columns --------------------------------------------------------------------------------------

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


@dataclass
class _Raw:
    """One channel read: raw slot columns, string constants and message times."""

    msgtype: str
    fixed: bool
    log_time: np.ndarray
    publish_time: np.ndarray
    slots: dict[str, np.ndarray]
    constants: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.log_time)


class _Fallback(Exception):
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


_HEAD = np.dtype([("op", "u1"), ("length", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("log", "<u8"), ("pub", "<u8")])


def _rows(data: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """``(m, width)`` bytes starting at each offset: a strided view where the offsets are evenly spaced."""
    steps = np.diff(offsets)
    if not len(steps) or ((steps == steps[0]).all() and steps[0] >= width):
        step = int(steps[0]) if len(steps) else width
        return np.lib.stride_tricks.as_strided(data[int(offsets[0]):], shape=(len(offsets), width),
                                               strides=(step, 1), writeable=False)
    return data[offsets[:, None] + np.arange(width)]


class _ChannelReader:
    def __init__(self, f: McapFile, cid: int, store: Typestore, generic: bool, total: int) -> None:
        self.f = f
        self.cid = cid
        self.channel = f.channels[cid]
        self.msgtype = f.msgtype(self.channel)
        if self.channel.message_encoding != "cdr":
            raise FormatError(f"{f.path}: topic {self.channel.topic} has message encoding "
                              f"{self.channel.message_encoding!r}, expected 'cdr'")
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

    def _decode(self, payload: bytes, where: str) -> object:
        try:
            return self.store.deserialize_cdr(payload, self.msgtype)
        except Exception as exc:  # rosbags raises SerdeError and assorted struct errors
            raise FormatError(f"{self.f.path}: {self.channel.topic}: message {where} does not decode as "
                              f"{self.msgtype}: {exc}") from None

    def add(self, data: np.ndarray, offsets: np.ndarray, chunk_at: int) -> None:
        m = len(offsets)
        if not m:
            return
        if offsets.min() < 0 or offsets.max() + MESSAGE_HEADER > len(data):
            raise FormatError(f"{self.f.path}: message index of chunk at byte {chunk_at} points past the chunk")
        if self.filled + m > self.total:
            raise FormatError(f"{self.f.path}: {self.channel.topic} has more messages than its indexes say")
        heads = _rows(data, offsets, MESSAGE_HEADER).view(_HEAD)[:, 0]
        if (heads["op"] != Opcode.MESSAGE).any() or (heads["cid"] != self.cid).any():
            raise FormatError(f"{self.f.path}: message index of chunk at byte {chunk_at} does not point at "
                              f"messages of {self.channel.topic}")
        if (heads["length"].astype(np.int64) + 9 + offsets > len(data)).any():
            raise FormatError(f"{self.f.path}: message record runs past the end of the chunk at byte {chunk_at}")
        span = slice(self.filled, self.filled + m)
        self.log[span] = heads["log"]
        self.pub[span] = heads["pub"]
        if self.generic:
            self._add_generic(data, offsets, heads["length"], chunk_at)
        else:
            self._add_fixed(data, offsets, heads["length"], chunk_at, span)
        self.filled += m

    def _add_fixed(self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, chunk_at: int,
                   span: slice) -> None:
        if self.layout is None:
            start = int(offsets[0])
            payload = data[start + MESSAGE_HEADER:start + 9 + int(lengths[0])].tobytes()
            example = self._decode(payload, f"at chunk byte {start} of chunk {chunk_at}")
            try:
                self.layout = FixedLayout(self.store, self.msgtype, example)
            except (DataError, FormatError):
                raise _Fallback(self.cid) from None
            self.record = self.layout.record_dtype(MESSAGE_HEADER, "")
            self.out = {name: np.empty((self.total, *s.shape), dtype=s.dtype.newbyteorder("="))
                        for name, s in self.layout.slots.items()}
        layout = self.layout
        size = MESSAGE_HEADER + layout.size
        if (lengths != size - 9).any():
            raise _Fallback(self.cid)
        rows = _rows(data, offsets, size)
        if layout.first_mismatch(rows[:, MESSAGE_HEADER:]) >= 0:
            raise _Fallback(self.cid)
        view = rows.view(self.record)[:, 0]
        for name, out in self.out.items():
            out[span] = view[name]

    def _add_generic(self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, chunk_at: int) -> None:
        for off, length in zip(offsets.tolist(), lengths.tolist(), strict=True):
            msg = self._decode(data[off + MESSAGE_HEADER:off + 9 + length].tobytes(),
                               f"at chunk byte {off} of chunk {chunk_at}")
            flat: dict = {}
            _message_fields(self.store, self.msgtype, msg, "", flat, self.kinds)
            self.messages.append(flat)

    def result(self) -> _Raw:
        n = self.filled
        logs, pubs = self.log[:n], self.pub[:n]
        if self.generic or self.layout is None:
            keys: dict[str, None] = {}
            for m in self.messages:
                keys.update(dict.fromkeys(m))
            cols = {k: _column([m.get(k) for m in self.messages], self.kinds.get(k)) for k in keys}
            consts = {k: v for k, v in cols.items() if self.kinds.get(k) == "string"}
            slots = {k: v for k, v in cols.items() if k not in consts}
            raw = _Raw(self.msgtype, False, logs, pubs, slots, consts)
        else:
            slots = {name: out[:n] for name, out in self.out.items()}
            consts = {k: np.broadcast_to(np.array(v), (n, *np.shape(v))) for k, v in self.layout.constants.items()}
            raw = _Raw(self.msgtype, True, logs, pubs, slots, consts)
        if n > 1 and (np.diff(raw.log_time) < 0).any():
            order = np.argsort(raw.log_time, kind="stable")
            raw = _Raw(raw.msgtype, raw.fixed, raw.log_time[order], raw.publish_time[order],
                       {k: v[order] for k, v in raw.slots.items()}, {k: v[order] for k, v in raw.constants.items()})
        return raw


def _read_raw(f: McapFile, cids: list[int], start_ns: int | None, end_ns: int | None,
              generic: set[int]) -> dict[int, _Raw]:
    lo = -(2**63) if start_ns is None else int(start_ns)
    hi = 2**63 - 1 if end_ns is None else int(end_ns)
    wanted = set(cids)
    chunks = [c for c in f.chunks if c.end_time >= lo and c.start_time < hi
              and (c.index_offsets is None or wanted & c.index_offsets.keys())]
    # first pass, over the message indexes only: how many messages each channel gets
    totals = dict.fromkeys(cids, 0)
    rebuilt: dict[int, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in chunks:
        if chunk.index_offsets is None:
            rebuilt[chunk.offset] = f.message_index(chunk)
        index = rebuilt.get(chunk.offset) or f.message_index(chunk)
        inside = lo <= chunk.start_time and chunk.end_time < hi
        for cid, (times, _) in index.items():
            if cid in wanted:
                totals[cid] += len(times) if inside else int(((times >= lo) & (times < hi)).sum())
    loose = np.array(f.loose, dtype=np.int64).reshape(-1, 3)
    loose = loose[(loose[:, 1] >= lo) & (loose[:, 1] < hi)]
    for cid in cids:
        totals[cid] += int((loose[:, 0] == cid).sum())
    store = f.typestore()
    readers = {cid: _ChannelReader(f, cid, store, cid in generic, totals[cid]) for cid in cids}
    for chunk in chunks:
        data = f.chunk_records(chunk)
        index = rebuilt.get(chunk.offset) or f.message_index(chunk)
        inside = lo <= chunk.start_time and chunk.end_time < hi
        for cid, (times, offsets) in index.items():
            if cid in wanted:
                readers[cid].add(data, offsets if inside else offsets[(times >= lo) & (times < hi)], chunk.offset)
    if len(loose):
        whole = np.frombuffer(f.mm, dtype=np.uint8)
        for cid in cids:
            readers[cid].add(whole, loose[loose[:, 0] == cid, 2], 0)
        del whole
    return {cid: r.result() for cid, r in readers.items()}


def _read(f: McapFile, cids: list[int], start_ns: int | None, end_ns: int | None) -> dict[int, _Raw]:
    generic: set[int] = set()
    while True:
        try:
            return _read_raw(f, cids, start_ns, end_ns, generic)
        except _Fallback as fb:
            generic.add(fb.cid)


def _present(raw: _Raw) -> dict[str, np.ndarray]:
    """Raw slots as user-facing columns: times as int64 ns, ``header.stamp`` as ``stamp``, indexed
    paths (``feet[2].force``) stacked along axis 1 (``feet.force``)."""
    cols: dict[str, np.ndarray] = {**raw.slots, **raw.constants}
    combined: dict[str, np.ndarray] = {}
    for key, val in cols.items():
        if key.endswith(".nanosec") and key[:-8] + ".sec" in cols:
            continue
        if key.endswith(".sec") and key[:-4] + ".nanosec" in cols:
            ns = cols[key[:-4] + ".nanosec"]
            combined[key[:-4]] = val.astype(np.int64) * 1_000_000_000 + ns.astype(np.int64)
        else:
            combined[key] = val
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
                    raise FormatError(f"{f.path}: no topic {topic} (topics: {known})")
                chosen.append(ch.id)
        raws = _read(f, chosen, start_ns, end_ns)
        return {f.channels[cid].topic: Columns(f.channels[cid].topic, raw.msgtype, raw.fixed, _present(raw))
                for cid, raw in raws.items()}


def read_topic(path: str | Path, topic: str, *, start_ns: int | None = None, end_ns: int | None = None) -> Columns:
    """The columns of one topic (see :func:`read_columns`)."""
    return read_columns(path, [topic], start_ns=start_ns, end_ns=end_ns)[topic]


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


def _check_spec(path: Path, robot: str, spec: TopicSpec, raw: _Raw) -> None:
    expected = spec.layout
    for key, want in expected.constants.items():
        col = raw.constants.get(key)
        if col is None:
            raise FormatError(f"{path}: {spec.topic} lacks {key} (the {robot} layout expects {_describe(want)})")
        for got in _distinct(col, raw.fixed):
            if got == want:
                continue
            if key == "name" and spec.msgtype == "sensor_msgs/msg/JointState":
                if len(got) != len(want):
                    raise FormatError(f"{path}: {spec.topic} has {len(got)} joints, the {robot} layout has {len(want)}")
                raise FormatError(f"{path}: {spec.topic} joint names {_describe(got)} do not match the {robot} "
                                  f"layout's {_describe(want)}")
            raise FormatError(f"{path}: {spec.topic} {key} is {_describe(got)}, "
                              f"the {robot} layout expects {_describe(want)}")
    for name, slot in expected.slots.items():
        col = raw.slots.get(name)
        if col is None:
            raise FormatError(f"{path}: {spec.topic} has no field {name} "
                              f"(its message layout differs from the {robot} layout)")
        if len(col) and (col.dtype == object or col.shape[1:] != slot.shape):
            got = "varying" if col.dtype == object else f"{col.shape[1:]}"
            raise FormatError(f"{path}: {spec.topic} field {name} has shape {got} per message, "
                              f"the {robot} layout expects {slot.shape}")


def read_episode(path: str | Path, layout: Layout) -> Episode:
    """The episode stored in ``path``, every field of ``layout`` rebuilt from its topic.

    Raises :class:`FormatError` when the file is not ``ros2`` or its topics, message types, joint
    names or counts do not match the layout. A truncated file gives the ticks of its complete chunks.
    """
    with McapFile(path) as f:
        f.require_ros2()
        meta = f.metadata.get(EPISODE_METADATA, {})
        if meta.get("robot") not in (None, layout.robot):
            raise FormatError(f"{f.path}: holds a {meta['robot']} episode, not {layout.robot}")
        specs = [s for s in topic_table(layout) if not s.write_only]
        cids = []
        for spec in specs:
            ch = f.channel_for(spec.topic)
            if ch is None:
                raise FormatError(f"{f.path}: topic {spec.topic} is missing (the {layout.robot} layout needs it)")
            msgtype = f.msgtype(ch)
            if msgtype != spec.msgtype:
                raise FormatError(f"{f.path}: topic {spec.topic} has type {msgtype}, the {layout.robot} layout "
                                  f"expects {spec.msgtype}")
            cids.append(ch.id)
        raws = _read(f, cids, None, None)
        complete = f.complete
    counts = {spec.topic: len(raws[cid]) for spec, cid in zip(specs, cids, strict=True)}
    n = min(counts.values())
    task = meta.get("task", "")
    try:
        extra = json.loads(meta.get("meta", "{}"))
    except json.JSONDecodeError:
        extra = {}
    extra = extra if isinstance(extra, dict) else {}
    if n == 0:
        empty = {f.name: np.zeros((0, *f.shape), dtype=f.np_dtype) for f in layout.fields}
        return Episode(layout, empty, task=task, meta=extra)
    for spec, cid in zip(specs, cids, strict=True):
        _check_spec(f.path, layout.robot, spec, raws[cid])
    if complete and len(set(counts.values())) > 1:
        raise FormatError(f"{f.path}: topics have different message counts: "
                          + ", ".join(f"{t} {c}" for t, c in counts.items()))
    expected = np.arange(n, dtype=np.int64) * layout.period_ns
    data: dict[str, np.ndarray] = {}
    for spec, cid in zip(specs, cids, strict=True):
        raw = raws[cid]
        stamps = raw.log_time[:n]
        if spec.stamp:
            stamps = raw.slots[f"{spec.stamp}.sec"][:n].astype(np.int64) * 1_000_000_000 \
                + raw.slots[f"{spec.stamp}.nanosec"][:n].astype(np.int64)
        if not np.array_equal(stamps, expected):
            bad = int(np.argmax(stamps != expected))
            raise FormatError(f"{f.path}: {spec.topic} message {bad} is stamped {int(stamps[bad])} ns, "
                              f"the {layout.rate_hz} Hz layout expects {int(expected[bad])} ns")
        data.update(spec.recover(raw.slots, n))
    return Episode(layout, data, task=task, meta=extra)


# -- integrity ------------------------------------------------------------------------------------

@dataclass
class _ScannedChunk:
    info: ChunkInfo
    indexes: dict[int, int] = field(default_factory=dict)  # channel id -> file offset of its message index
    index_end: int = 0


def _check_records(data: bytes, at: int, index: dict[int, tuple[np.ndarray, np.ndarray]] | None,
                   problems: list[str], schemas: dict[int, Schema], channels: dict[int, Channel]
                   ) -> tuple[dict[int, int], int | None, int | None]:
    """Messages per channel and log-time range of a chunk's records; index consistency into ``problems``."""
    size = len(data)
    counts: dict[int, int] = {}
    times: list[np.ndarray] = []
    buf = np.frombuffer(data, dtype=np.uint8)
    if index:
        cids = np.concatenate([np.full(len(v[0]), cid, dtype=np.int64) for cid, v in index.items()])
        ts = np.concatenate([v[0] for v in index.values()])
        offs = np.concatenate([v[1] for v in index.values()])
        order = np.argsort(offs, kind="stable")
        cids, ts, offs = cids[order], ts[order], offs[order]
        outside = (offs < 0) | (offs + MESSAGE_HEADER > size)
        if outside.any():
            problems.append(f"chunk at byte {at}: {int(outside.sum())} message index entries point outside the chunk")
            keep = ~outside
            cids, ts, offs = cids[keep], ts[keep], offs[keep]
        heads = buf[offs[:, None] + np.arange(MESSAGE_HEADER)].view(
            np.dtype([("op", "u1"), ("length", "<u8"), ("cid", "<u2"), ("seq", "<u4"),
                      ("log", "<u8"), ("pub", "<u8")]))[:, 0]
        ends = offs + 9 + heads["length"].astype(np.int64)
        for what, bad in (("a non-message record", heads["op"] != Opcode.MESSAGE),
                          ("a message of another channel", heads["cid"] != cids),
                          ("a message with another log time", heads["log"].astype(np.int64) != ts),
                          ("a record running past the chunk end", ends > size)):
            if bad.any():
                i = int(np.argmax(bad))
                problems.append(f"chunk at byte {at}: {int(bad.sum())} message index entries point at {what} "
                                f"(first at chunk byte {int(offs[i])})")
        if len(offs) > 1 and (offs[1:] < ends[:-1]).any():
            problems.append(f"chunk at byte {at}: message index entries overlap")
        # records between indexed messages must not be messages
        gaps = [(0, int(offs[0]))] if len(offs) else [(0, size)]
        holes = np.flatnonzero(offs[1:] > ends[:-1]) if len(offs) > 1 else np.zeros(0, dtype=np.int64)
        gaps += [(int(ends[i]), int(offs[i + 1])) for i in holes]
        if len(offs):
            gaps.append((int(ends[-1]), size))
        unindexed = sum(_chunk_definitions(data, schemas, channels, lo, hi) for lo, hi in gaps)
        if unindexed:
            problems.append(f"chunk at byte {at}: {unindexed} message(s) missing from the message index")
        for cid in np.unique(cids).tolist():
            counts[cid] = int((cids == cid).sum())
        times.append(ts)
    else:
        _chunk_definitions(data, schemas, channels)
        for cid, (ts, _) in _scan_chunk(buf).items():
            counts[cid] = len(ts)
            times.append(ts)
    allt = np.concatenate(times) if times else np.zeros(0, dtype=np.int64)
    if not len(allt):
        return counts, None, None
    return counts, int(allt.min()), int(allt.max())


def _crc_of(mm: mmap.mmap, lo: int, hi: int) -> int:
    """CRC-32 of ``mm[lo:hi]`` without copying it."""
    with memoryview(mm) as whole, whole[lo:hi] as part:
        return zlib.crc32(part)


def check_mcap(path: str | Path) -> list[str]:
    """One line per integrity problem: magic, record bounds, CRCs of chunks, data section and summary,
    chunk and message index consistency, and message counts against the statistics. Empty when sound.

    Lines name byte offsets within the file, not the file itself (the caller knows which file it asked about).
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        fh = open(path, "rb")  # noqa: SIM115 - closed by the with below
    except OSError as exc:
        return [f"cannot open: {exc.strerror}"]
    with fh:
        if size == 0:
            return ["empty file"]
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            return _check(mm, size)
        finally:
            with contextlib.suppress(BufferError):
                mm.close()


def _check(mm: mmap.mmap, size: int) -> list[str]:
    problems: list[str] = []
    if mm[:min(8, size)] != MAGIC[:min(8, size)] or size < 8:
        return ["bad leading magic: not an MCAP file"]
    if size < 17 or mm[8] != Opcode.HEADER:
        return ["no header record after the magic"]
    (hlen,) = struct.unpack_from("<Q", mm, 9)
    if 17 + hlen > size:
        return ["header record runs past the end of the file"]
    header = _parse(Header, mm[17:17 + hlen])
    if header.profile != PROFILE:
        problems.append(f"profile is {header.profile!r}, expected 'ros2'")
    footer: Footer | None = None
    footer_at = size - 8 - _FOOTER_SIZE
    if mm[size - 8:] != MAGIC:
        problems.append(f"no trailing magic: file truncated or damaged ({size} bytes)")
    elif footer_at < 17 + hlen or mm[footer_at] != Opcode.FOOTER:
        problems.append("no footer record before the trailing magic")
    else:
        footer = _parse(Footer, mm[footer_at + 9:footer_at + _FOOTER_SIZE])
    data_limit = footer.summary_start if footer and footer.summary_start else (footer_at if footer else size)

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    chunks: list[_ScannedChunk] = []
    metadata_count = 0
    loose_counts: dict[int, int] = {}
    loose_times: list[int] = []
    data_end: int | None = None
    pos = 17 + hlen
    while pos < data_limit:
        if pos + 9 > size:
            problems.append(f"record header at byte {pos} cut off by the end of the file")
            break
        op = mm[pos]
        (length,) = struct.unpack_from("<Q", mm, pos + 1)
        if pos + 9 + length > size:
            problems.append(f"record at byte {pos} (opcode {op:#04x}, {length} bytes) runs past the end of the file")
            break
        if op == 0:
            problems.append(f"invalid opcode 0x00 at byte {pos}")
            break
        body = mm[pos + 9:pos + 9 + length] if op in (Opcode.SCHEMA, Opcode.CHANNEL) else b""
        try:
            if op == Opcode.SCHEMA:
                s = _parse(Schema, body)
                schemas[s.id] = s
            elif op == Opcode.CHANNEL:
                c = _parse(Channel, body)
                channels[c.id] = c
            elif op == Opcode.CHUNK:
                chunks.append(_ScannedChunk(_chunk_header(mm, pos, length)))
            elif op == Opcode.MESSAGE_INDEX:
                (cid,) = struct.unpack_from("<H", mm, pos + 9)
                if chunks:
                    chunks[-1].indexes[cid] = pos
                    chunks[-1].index_end = pos + 9 + length
                else:
                    problems.append(f"message index at byte {pos} precedes every chunk")
            elif op == Opcode.MESSAGE:
                cid, _, log_time = struct.unpack_from("<HIQ", mm, pos + 9)
                loose_counts[cid] = loose_counts.get(cid, 0) + 1
                loose_times.append(log_time)
            elif op == Opcode.METADATA:
                metadata_count += 1
            elif op == Opcode.DATA_END:
                data_end = pos
                (crc,) = struct.unpack_from("<I", mm, pos + 9)
                if crc and crc != _crc_of(mm, 0, pos):
                    problems.append(f"data section CRC mismatch (data end at byte {pos})")
                break
            elif op == Opcode.FOOTER:
                break
        except (FormatError, struct.error, UnicodeDecodeError, ValueError, EOFError) as exc:
            problems.append(f"record at byte {pos} (opcode {op:#04x}) is malformed: {exc}")
        pos += 9 + length
    if data_end is None:
        problems.append("no data end record")

    counts: dict[int, int] = dict(loose_counts)
    start = min(loose_times, default=None)
    end = max(loose_times, default=None)
    for sc in chunks:
        ci = sc.info
        raw = mm[ci.data_offset:ci.data_offset + ci.compressed_size]
        try:
            data = _decompress(raw, ci.compression, ci.uncompressed_size)
        except (FormatError, zstandard.ZstdError, RuntimeError) as exc:
            problems.append(f"chunk at byte {ci.offset} does not decompress: {exc}")
            continue
        if len(data) != ci.uncompressed_size:
            problems.append(f"chunk at byte {ci.offset} holds {len(data)} bytes, "
                            f"its header says {ci.uncompressed_size}")
            continue
        if ci.uncompressed_crc and zlib.crc32(data) != ci.uncompressed_crc:
            problems.append(f"chunk at byte {ci.offset}: CRC mismatch")
        index: dict[int, tuple[np.ndarray, np.ndarray]] | None = None
        if sc.indexes:
            index = {}
            for cid, at in sc.indexes.items():
                (n,) = struct.unpack_from("<I", mm, at + 11)
                e = np.frombuffer(mm, dtype="<u8", count=n // 8, offset=at + 15).reshape(-1, 2).astype(np.int64)
                index[cid] = (e[:, 0].copy(), e[:, 1].copy())
        chunk_counts, lo, hi = _check_records(data, ci.offset, index, problems, schemas, channels)
        for cid, k in chunk_counts.items():
            counts[cid] = counts.get(cid, 0) + k
            if cid not in channels:
                problems.append(f"chunk at byte {ci.offset} holds messages of unknown channel {cid}")
        if lo is not None:
            if (lo, hi) != (ci.start_time, ci.end_time):
                problems.append(f"chunk at byte {ci.offset}: header says log times {ci.start_time}..{ci.end_time}, "
                                f"messages span {lo}..{hi}")
            start = lo if start is None else min(start, lo)
            end = hi if end is None else max(end, hi)
    for c in channels.values():
        if c.schema_id and c.schema_id not in schemas:
            problems.append(f"channel {c.id} ({c.topic}) refers to missing schema {c.schema_id}")

    if footer is not None and footer.summary_start:
        problems += _check_summary(mm, footer, footer_at, chunks, schemas, channels, counts, start, end,
                                   metadata_count)
    return problems


def _check_summary(mm: mmap.mmap, footer: Footer, footer_at: int, chunks: list[_ScannedChunk],
                   schemas: dict[int, Schema], channels: dict[int, Channel], counts: dict[int, int],
                   start: int | None, end: int | None, metadata_count: int) -> list[str]:
    problems: list[str] = []
    lo = footer.summary_start
    if footer.summary_crc and _crc_of(mm, lo, footer_at + 25) != footer.summary_crc:
        problems.append("summary CRC mismatch")
    ops: dict[int, int] = {}
    statistics: Statistics | None = None
    indexes: list[ChunkIndex] = []
    offsets: list[SummaryOffset] = []
    summary_channels = 0
    pos = lo
    while pos < footer_at:
        op = mm[pos]
        (length,) = struct.unpack_from("<Q", mm, pos + 1)
        if pos + 9 + length > footer_at:
            problems.append(f"summary record at byte {pos} runs into the footer")
            break
        ops[pos] = op
        body = mm[pos + 9:pos + 9 + length]
        try:
            if op == Opcode.STATISTICS:
                statistics = _parse(Statistics, body)
            elif op == Opcode.CHUNK_INDEX:
                indexes.append(_parse(ChunkIndex, body))
            elif op == Opcode.SUMMARY_OFFSET:
                offsets.append(_parse(SummaryOffset, body))
            elif op == Opcode.CHANNEL:
                summary_channels += 1
        except (struct.error, UnicodeDecodeError, ValueError, EOFError) as exc:
            problems.append(f"summary record at byte {pos} (opcode {op:#04x}) is malformed: {exc}")
        pos += 9 + length
    sos = footer.summary_offset_start
    if sos and sos not in ops and sos != footer_at:
        problems.append(f"footer's summary offset start {footer.summary_offset_start} is not a summary record")
    for so in offsets:
        inside = [p for p in ops if so.group_start <= p < so.group_start + so.group_length]
        if so.group_start not in ops or any(ops[p] != so.group_opcode for p in inside):
            problems.append(f"summary offset for opcode {so.group_opcode:#04x} at byte {so.group_start} "
                            f"does not cover records of that opcode")

    by_offset = {sc.info.offset: sc for sc in chunks}
    if indexes and len(indexes) != len(chunks):
        problems.append(f"chunk index lists {len(indexes)} chunks, the data section has {len(chunks)}")
    for ci in indexes:
        sc = by_offset.get(ci.chunk_start_offset)
        if sc is None:
            problems.append(f"chunk index entry points at byte {ci.chunk_start_offset}, where no chunk starts")
            continue
        info = sc.info
        mismatched = [name for name, a, b in (
            ("length", ci.chunk_length, info.length), ("compression", ci.compression, info.compression),
            ("compressed size", ci.compressed_size, info.compressed_size),
            ("uncompressed size", ci.uncompressed_size, info.uncompressed_size),
            ("start time", ci.message_start_time, info.start_time),
            ("end time", ci.message_end_time, info.end_time)) if a != b]
        if mismatched:
            problems.append(f"chunk index entry for the chunk at byte {info.offset} disagrees on "
                            + ", ".join(mismatched))
        if dict(ci.message_index_offsets) != sc.indexes:
            problems.append(f"chunk index entry for the chunk at byte {info.offset} lists message indexes "
                            f"that are not the ones after the chunk")
        actual = sc.index_end - (info.offset + info.length) if sc.indexes else 0
        if ci.message_index_length != actual:
            problems.append(f"chunk index entry for the chunk at byte {info.offset} says {ci.message_index_length} "
                            f"bytes of message indexes, there are {actual}")
    if statistics is not None:
        total = sum(counts.values())
        for name, stated, found in (("messages", statistics.message_count, total),
                                    ("chunks", statistics.chunk_count, len(chunks)),
                                    ("schemas", statistics.schema_count, len(schemas)),
                                    ("channels", statistics.channel_count, len(channels)),
                                    ("metadata records", statistics.metadata_count, metadata_count)):
            if stated != found:
                problems.append(f"statistics say {stated} {name}, the file has {found}")
        for cid in sorted(set(statistics.channel_message_counts) | set(counts)):
            stated, found = statistics.channel_message_counts.get(cid, 0), counts.get(cid, 0)
            if stated != found:
                topic = channels[cid].topic if cid in channels else f"channel {cid}"
                problems.append(f"statistics say {stated} messages on {topic}, the file has {found}")
        if total and (statistics.message_start_time, statistics.message_end_time) != (start, end):
            problems.append(f"statistics say log times {statistics.message_start_time}..{statistics.message_end_time}, "
                            f"messages span {start}..{end}")
    return problems
