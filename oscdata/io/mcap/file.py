"""An MCAP file opened for reading: header, schemas, channels, chunks, statistics and metadata.

The summary (chunk indexes, statistics, definitions) is used when its CRC holds and it lists
everything the data needs; otherwise the data section is walked record by record, and schemas
and channels that only the chunks hold are read from the chunks. A truncated or damaged file
yields its complete chunks and says where it broke (in ``notes``, issued as
:class:`McapRecoveryWarning`), or raises when it is opened with ``recover=False``.
"""

from __future__ import annotations

import contextlib
import mmap
import warnings
import zlib
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Footer, Header, Metadata, MetadataIndex, Schema, Statistics
from rosbags.typesys.store import Typestore

from ...errors import FormatError, RecordError
from ..msgtypes import typestore_for_schemas
from .chunks import (
    ChunkInfo,
    MessageIndex,
    chunk_crc,
    chunk_definitions,
    decompress,
    read_chunk_header,
    read_message_index,
    scan_chunk,
)
from .records import (
    CHUNK_FIELDS,
    FOOTER_CRC_COVERS,
    FOOTER_RECORD,
    MAGIC,
    MESSAGE_FIELDS,
    MESSAGE_INDEX_FIELDS,
    PREFIX,
    PROFILE,
    damaged,
    parse,
    read_prefix,
)

#: Records of the data section whose bodies the walk parses.
_DEFINITIONS = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA)


class McapRecoveryWarning(UserWarning):
    """A damaged or truncated MCAP was read only in part."""


class McapFile:
    """An MCAP file opened for reading, memory-mapped (``mm``) until :meth:`close`.

    With ``recover=False`` any damage the reader notices (a damaged summary, a truncated file)
    raises :class:`FormatError` instead of being read around with a warning.
    """

    def __init__(self, path: str | Path, *, recover: bool = True) -> None:
        self.path = Path(path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunks: list[ChunkInfo] = []
        self.statistics: Statistics | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.loose: list[tuple[int, int, int]] = []  # (channel id, log time, file offset) outside chunks
        self.notes: list[str] = []
        self.complete = True
        self._metadata_complete = False
        try:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - held open for the mmap until close()
        except OSError as exc:
            raise FormatError(f"cannot open: {exc.strerror}", path=self.path) from None
        self.size = self.path.stat().st_size
        if self.size == 0:
            self._fh.close()
            raise FormatError("empty file, not an MCAP", path=self.path)
        self.mm = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            self._open()
            if self.notes and not recover:
                raise FormatError(self.notes[0], path=self.path)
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
        self.header, self.data_start = read_header(self.mm, self.size, self.path)
        footer = self._footer()
        if footer is None:
            self.complete = False
            self._scan(self.data_start, self.size, truncated=True)
            return
        if footer.summary_start and self._summary_is_sound(footer):
            try:
                self._read_summary(footer)
            except RecordError as exc:
                self.notes.append(f"{self.path}: unreadable summary ({exc.problem}); scanned the data section instead")
                self.schemas, self.channels, self.chunks, self.statistics, self.metadata = {}, {}, [], None, {}
            else:
                if not self._summary_lacks_something():
                    return
        # up to the footer, not the summary start: that may be what is damaged (the walk stops at data end)
        self._scan(self.data_start, self.footer_offset, truncated=False)

    def _footer(self) -> Footer | None:
        mm, size = self.mm, self.size
        at = size - len(MAGIC) - FOOTER_RECORD
        if at < self.data_start or mm[size - len(MAGIC):] != MAGIC or mm[at] != Opcode.FOOTER \
                or PREFIX.unpack_from(mm, at)[1] != FOOTER_RECORD - PREFIX.size:
            return None
        footer = parse(Footer, mm, at, FOOTER_RECORD - PREFIX.size, self.path)
        if footer.summary_start and not self.data_start <= footer.summary_start <= at:
            return None
        self.footer_offset = at
        return footer

    def _summary_is_sound(self, footer: Footer) -> bool:
        """Whether the summary's CRC (if it has one) holds; a note says why not."""
        if not footer.summary_crc:
            return True
        with memoryview(self.mm) as whole, whole[footer.summary_start:self.footer_offset + FOOTER_CRC_COVERS] as part:
            if zlib.crc32(part) == footer.summary_crc:
                return True
        self.notes.append(f"{self.path}: summary CRC mismatch; scanned the data section instead")
        return False

    def _read_summary(self, footer: Footer) -> None:
        mm, path = self.mm, self.path
        has_metadata_index = False
        pos, end = footer.summary_start, self.footer_offset
        while pos < end:
            op, length = read_prefix(mm, pos, end, path)
            if op == Opcode.SCHEMA:
                s = parse(Schema, mm, pos, length, path)
                self.schemas[s.id] = s
            elif op == Opcode.CHANNEL:
                c = parse(Channel, mm, pos, length, path)
                self.channels[c.id] = c
            elif op == Opcode.STATISTICS:
                self.statistics = parse(Statistics, mm, pos, length, path)
            elif op == Opcode.CHUNK_INDEX:
                self.chunks.append(self._indexed_chunk(parse(ChunkIndex, mm, pos, length, path), pos))
            elif op == Opcode.METADATA_INDEX:
                has_metadata_index = True
                self._indexed_metadata(parse(MetadataIndex, mm, pos, length, path), pos)
            pos += PREFIX.size + length
        self._metadata_complete = has_metadata_index or (self.statistics is not None
                                                         and self.statistics.metadata_count == len(self.metadata))

    def _indexed_chunk(self, ci: ChunkIndex, at: int) -> ChunkInfo:
        start = ci.chunk_start_offset
        last = self.size - PREFIX.size - CHUNK_FIELDS.size  # the chunk's fixed fields must fit the file
        if not self.data_start <= start <= last or self.mm[start] != Opcode.CHUNK:
            raise damaged(self.path, at, f"points at byte {start}, where no chunk starts", Opcode.CHUNK_INDEX)
        return ChunkInfo(start, ci.chunk_length, ci.message_start_time, ci.message_end_time, ci.compression,
                         ci.compressed_size, ci.uncompressed_size, chunk_crc(self.mm, start),
                         dict(ci.message_index_offsets) or None, ci.message_index_length)

    def _indexed_metadata(self, mi: MetadataIndex, at: int) -> None:
        start = mi.offset
        if not self.data_start <= start < self.size or self.mm[start] != Opcode.METADATA:
            raise damaged(self.path, at, f"points at byte {start}, where no metadata record starts",
                          Opcode.METADATA_INDEX)
        _, length = read_prefix(self.mm, start, self.size, self.path)
        md = parse(Metadata, self.mm, start, length, self.path)
        self.metadata[md.name] = md.metadata

    def _summary_lacks_something(self) -> bool:
        """Whether the data section must be walked: messages outside chunks, or definitions the summary lacks."""
        stats = self.statistics
        if not self.chunks and (stats is None or stats.message_count):
            return True  # not chunked, or not indexed
        return self._lacks_definitions() or not self._metadata_complete

    def _needed_channels(self) -> set[int] | None:
        """Ids of the channels that have messages, as far as indexes and statistics tell (``None``: they do not)."""
        if self.statistics is None and any(c.index_offsets is None for c in self.chunks):
            return None
        needed = {cid for c in self.chunks for cid in c.index_offsets or ()} | {cid for cid, _, _ in self.loose}
        return needed | set(self.statistics.channel_message_counts) if self.statistics else needed

    def _lacks_definitions(self) -> bool:
        """Whether a channel with messages, or the schema of a known channel, has not been read."""
        needed = self._needed_channels()
        if needed is None:
            unknown = bool(self.chunks) and not self.channels
        else:
            unknown = bool(needed - self.channels.keys()) or (bool(self.chunks) and not self.channels)
        return unknown or bool({c.schema_id for c in self.channels.values()} - self.schemas.keys() - {0})

    def _scan(self, pos: int, end: int, *, truncated: bool) -> None:
        """Walk the data section record by record (no usable summary, or a damaged/truncated file)."""
        chunks: list[ChunkInfo] = []
        broke: RecordError | None = None
        try:
            pos = self._walk(pos, end, chunks)
        except RecordError as exc:
            broke = exc
        for c in chunks:
            if not c.index_offsets:
                c.index_offsets = None
        if (broke is not None or truncated) and chunks:
            # the message indexes after the last chunk may be cut short: rebuild them from its records
            chunks[-1].index_offsets = None
        self.chunks = chunks
        self._definitions_from_chunks()
        if (broke is not None or truncated) and not chunks and not self.loose:
            # nothing before the damage to recover
            raise broke or damaged(self.path, pos, f"file ends at byte {self.size} before any chunk or message")
        if broke is not None:
            self.complete = False
            self.notes.append(f"{self.path}: truncated or damaged MCAP: records break at byte {broke.offset} of "
                              f"{self.size} ({broke.problem}); recovered {len(chunks)} complete chunk(s)")
        elif truncated:
            self.notes.append(f"{self.path}: MCAP has no valid footer (cut after byte {pos} of {self.size}); "
                              f"the {len(chunks)} chunk(s) before that point are intact")

    def _walk(self, pos: int, end: int, chunks: list[ChunkInfo]) -> int:
        """Collect the records in ``[pos, end)``; returns where the walk stopped."""
        mm, path = self.mm, self.path
        while pos < end:
            op, length = read_prefix(mm, pos, self.size, path)
            if op in _DEFINITIONS:
                self._definition(op, pos, length)
            elif op == Opcode.CHUNK:
                chunks.append(read_chunk_header(mm, pos, length, path))
            elif op == Opcode.MESSAGE_INDEX and chunks:
                if length < MESSAGE_INDEX_FIELDS.size:
                    raise damaged(path, pos, "too short for a message index", op)
                (cid, _) = MESSAGE_INDEX_FIELDS.unpack_from(mm, pos + PREFIX.size)
                last = chunks[-1]
                assert last.index_offsets is not None
                last.index_offsets[cid] = pos
                last.index_length += PREFIX.size + length
            elif op == Opcode.MESSAGE:
                if length < MESSAGE_FIELDS.size:
                    raise damaged(path, pos, "too short for a message", op)
                cid, _, log_time, _ = MESSAGE_FIELDS.unpack_from(mm, pos + PREFIX.size)
                self.loose.append((cid, log_time, pos))
            elif op in (Opcode.DATA_END, Opcode.FOOTER):
                break
            pos += PREFIX.size + length
        return pos

    def _definition(self, op: int, pos: int, length: int) -> None:
        if op == Opcode.SCHEMA:
            s = parse(Schema, self.mm, pos, length, self.path)
            self.schemas.setdefault(s.id, s)
        elif op == Opcode.CHANNEL:
            c = parse(Channel, self.mm, pos, length, self.path)
            self.channels.setdefault(c.id, c)
        else:
            md = parse(Metadata, self.mm, pos, length, self.path)
            self.metadata.setdefault(md.name, md.metadata)

    def _definitions_from_chunks(self) -> None:
        """Schemas and channels that writers such as mcap's own keep inside the chunks only."""
        if not self._lacks_definitions():
            return
        # without indexes or statistics nothing says which channels exist: read every chunk
        known = self._needed_channels() is not None
        for c in self.chunks:
            chunk_definitions(decompress(self.mm, c, self.path), self.schemas, self.channels, self.path, c.offset)
            if known and not self._lacks_definitions():
                return

    # -- data -------------------------------------------------------------------------------------

    def chunk_records(self, chunk: ChunkInfo, *, validate_crc: bool = True) -> np.ndarray:
        """The decompressed records of a chunk as a uint8 array."""
        return np.frombuffer(decompress(self.mm, chunk, self.path, validate_crc=validate_crc), dtype=np.uint8)

    def message_index(self, chunk: ChunkInfo, records: np.ndarray | None = None) -> MessageIndex:
        """Channel id -> (log times, record offsets in the chunk) of the chunk's messages."""
        if chunk.index_offsets is None:
            data = self.chunk_records(chunk) if records is None else records
            return scan_chunk(data.tobytes(), self.path, chunk.offset)
        out: MessageIndex = {}
        for cid, at in chunk.index_offsets.items():
            found, times, offsets = read_message_index(self.mm, at, self.path)
            if found != cid:
                raise damaged(self.path, at, f"indexes channel {found}, the chunk index says {cid}",
                              Opcode.MESSAGE_INDEX)
            out[cid] = (times, offsets)
        return out

    def channel_for(self, topic: str) -> Channel | None:
        """The first channel of ``topic``, or ``None``."""
        return next((c for c in self.channels.values() if c.topic == topic), None)

    def msgtype(self, channel: Channel) -> str:
        """The schema name (ROS message type) of a channel."""
        schema = self.schemas.get(channel.schema_id)
        if schema is None:
            raise FormatError(f"channel {channel.topic} has no schema (id {channel.schema_id})", path=self.path)
        return schema.name

    def typestore(self) -> Typestore:
        """A typestore for the file's schemas."""
        try:
            texts = {s.name: (s.encoding, s.data.decode()) for s in self.schemas.values()}
        except UnicodeDecodeError:
            raise FormatError("a schema's text is not valid UTF-8", path=self.path) from None
        try:
            return typestore_for_schemas(texts)
        except FormatError as exc:
            raise FormatError(str(exc), path=self.path) from None

    def require_ros2(self) -> None:
        """Raise :class:`FormatError` unless the file has the ``ros2`` profile."""
        if self.header.profile != PROFILE:
            raise FormatError(f"MCAP profile is {self.header.profile!r}, expected 'ros2'", path=self.path)


def read_header(mm: mmap.mmap, size: int, path: Path) -> tuple[Header, int]:
    """The header record after the leading magic, and where the data section starts."""
    magic = len(MAGIC)
    if mm[:min(magic, size)] != MAGIC[:min(magic, size)]:
        raise FormatError("not an MCAP file (bad magic)", path=path)
    if size < magic + PREFIX.size or size < magic + PREFIX.size + PREFIX.unpack_from(mm, magic)[1]:
        raise FormatError(f"truncated MCAP: breaks at byte {size} inside the header record", path=path)
    if mm[magic] != Opcode.HEADER:
        raise FormatError(f"MCAP does not start with a header record (opcode {mm[magic]:#04x})", path=path)
    _, length = PREFIX.unpack_from(mm, magic)
    return parse(Header, mm, magic, length, path), magic + PREFIX.size + length
