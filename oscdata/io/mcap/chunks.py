"""MCAP chunks: where a chunk's records lie, decompressing them, and their message indexes.

A message index maps each channel to the log times and record offsets of its messages in the
decompressed chunk; it is read from the message index records after the chunk or, where those
are missing, rebuilt by walking the chunk's records.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame
import numpy as np
import zstandard
from mcap.opcode import Opcode
from mcap.records import Channel, Schema

from .records import (
    CHUNK_FIELDS,
    INDEX_ENTRY,
    MESSAGE_FIELDS,
    MESSAGE_INDEX_FIELDS,
    PREFIX,
    U32,
    U64,
    damaged,
    parse,
    walk,
)

#: Channel id -> (log times, record offsets in the decompressed chunk) of the chunk's messages.
MessageIndex = dict[int, tuple[np.ndarray, np.ndarray]]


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
        """File offset of the compressed records: after the fixed fields, the compression name and its length."""
        return self.offset + PREFIX.size + CHUNK_FIELDS.size + U32.size + len(self.compression.encode()) + U64.size


def read_chunk_header(buf: Any, pos: int, length: int, path: str | Path) -> ChunkInfo:
    """The chunk record at ``pos`` (body ``length`` bytes) without its compressed records."""
    fixed = CHUNK_FIELDS.size + U32.size
    if length < fixed:
        raise damaged(path, pos, f"its {length}-byte body is shorter than its {fixed} fixed bytes", Opcode.CHUNK)
    start, end, usize, crc = CHUNK_FIELDS.unpack_from(buf, pos + PREFIX.size)
    at = pos + PREFIX.size + CHUNK_FIELDS.size
    (clen,) = U32.unpack_from(buf, at)
    if fixed + clen + U64.size > length:
        raise damaged(path, pos, f"its {clen}-byte compression name runs past the record", Opcode.CHUNK)
    try:
        compression = bytes(buf[at + U32.size:at + U32.size + clen]).decode()
    except UnicodeDecodeError:
        raise damaged(path, pos, "its compression name is not valid UTF-8", Opcode.CHUNK) from None
    (csize,) = U64.unpack_from(buf, at + U32.size + clen)
    if fixed + clen + U64.size + csize != length:
        raise damaged(path, pos, f"record length {length} does not match its {csize} data bytes", Opcode.CHUNK)
    return ChunkInfo(pos, PREFIX.size + length, start, end, compression, csize, usize, crc, {})


def chunk_crc(buf: Any, pos: int) -> int:
    """The uncompressed CRC in the header of the chunk record at ``pos``."""
    return CHUNK_FIELDS.unpack_from(buf, pos + PREFIX.size)[-1]


def _zstd(raw: Any, size: int) -> bytes:
    declared = zstandard.frame_content_size(raw)
    if declared >= 0:
        if declared != size:
            raise ValueError(f"its zstd frame holds {declared} bytes, the chunk says {size}")
        return zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
    # no size in the frame: stream, so that a damaged size allocates nothing
    return zstandard.ZstdDecompressor().decompressobj().decompress(raw)


def _lz4(raw: Any, size: int) -> bytes:
    declared = lz4.frame.get_frame_info(raw)["content_size"]
    if declared and declared != size:
        raise ValueError(f"its lz4 frame holds {declared} bytes, the chunk says {size}")
    return lz4.frame.decompress(raw)


def decompress(buf: Any, chunk: ChunkInfo, path: str | Path, *, validate_crc: bool = True) -> bytes:
    """The decompressed records of ``chunk``, checked against its size and (unless told not to) its CRC."""
    end = chunk.data_offset + chunk.compressed_size
    if end > len(buf):
        raise damaged(path, chunk.offset, f"its data run past the end of the file ({len(buf)} bytes)", Opcode.CHUNK)
    raw = buf[chunk.data_offset:end]
    try:
        if chunk.compression == "zstd":
            data = _zstd(raw, chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = _lz4(raw, chunk.uncompressed_size)
        elif chunk.compression == "":
            data = bytes(raw)
        else:
            raise damaged(path, chunk.offset, f"unsupported compression {chunk.compression!r}", Opcode.CHUNK)
    except (zstandard.ZstdError, RuntimeError, ValueError) as exc:
        raise damaged(path, chunk.offset, f"does not decompress: {exc}", Opcode.CHUNK) from None
    if len(data) != chunk.uncompressed_size:
        raise damaged(path, chunk.offset, f"holds {len(data)} bytes, its header says {chunk.uncompressed_size}",
                      Opcode.CHUNK)
    if validate_crc and chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise damaged(path, chunk.offset, "CRC mismatch", Opcode.CHUNK)
    return data


def read_message_index(buf: Any, at: int, path: str | Path) -> tuple[int, np.ndarray, np.ndarray]:
    """Channel id, log times and record offsets of the message index record at ``at``."""
    size = len(buf)
    fixed = PREFIX.size + MESSAGE_INDEX_FIELDS.size
    if at < 0 or at + fixed > size or buf[at] != Opcode.MESSAGE_INDEX:
        raise damaged(path, at, "a chunk index points here, but this is no message index record")
    (_, length), (cid, n) = PREFIX.unpack_from(buf, at), MESSAGE_INDEX_FIELDS.unpack_from(buf, at + PREFIX.size)
    if n % INDEX_ENTRY.itemsize or MESSAGE_INDEX_FIELDS.size + n > length or at + fixed + n > size:
        raise damaged(path, at, f"{n} bytes of entries do not fit the record", Opcode.MESSAGE_INDEX)
    entries = np.frombuffer(buf, dtype=INDEX_ENTRY, count=n // INDEX_ENTRY.itemsize, offset=at + fixed)
    return cid, entries["log_time"].astype(np.int64), entries["offset"].astype(np.int64)


def scan_chunk(records: bytes, path: str | Path, chunk_at: int) -> MessageIndex:
    """The message index rebuilt from a chunk's decompressed records."""
    found: dict[int, tuple[list[int], list[int]]] = {}
    for pos, op, length in walk(records, 0, len(records), path, chunk=chunk_at):
        if op == Opcode.MESSAGE:
            if length < MESSAGE_FIELDS.size:
                raise damaged(path, pos, "too short for a message", op, chunk=chunk_at)
            cid, _, log_time, _ = MESSAGE_FIELDS.unpack_from(records, pos + PREFIX.size)
            times, offsets = found.setdefault(cid, ([], []))
            times.append(log_time)
            offsets.append(pos)
    return {cid: (np.array(t, dtype=np.int64), np.array(o, dtype=np.int64)) for cid, (t, o) in found.items()}


def chunk_definitions(records: bytes, schemas: dict[int, Schema], channels: dict[int, Channel], path: str | Path,
                      chunk_at: int, lo: int = 0, hi: int | None = None) -> int:
    """Add the schema and channel records in ``records[lo:hi]`` (a chunk's); returns how many messages it holds."""
    messages = 0
    for pos, op, length in walk(records, lo, len(records) if hi is None else hi, path, chunk=chunk_at):
        if op == Opcode.SCHEMA:
            schema = parse(Schema, records, pos, length, path, chunk=chunk_at)
            schemas.setdefault(schema.id, schema)
        elif op == Opcode.CHANNEL:
            channel = parse(Channel, records, pos, length, path, chunk=chunk_at)
            channels.setdefault(channel.id, channel)
        elif op == Opcode.MESSAGE:
            messages += 1
    return messages
