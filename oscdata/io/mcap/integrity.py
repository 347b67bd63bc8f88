"""MCAP integrity check: magic, record bounds, CRCs, chunk and message indexes, statistics.

:func:`check_mcap` walks the whole file and reports every problem it finds as one line naming
byte offsets (never raising on damaged bytes), and checks the summary against what the data
section actually holds.
"""

from __future__ import annotations

import contextlib
import mmap
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Footer, Header, Schema, Statistics, SummaryOffset

from ...errors import RecordError
from .chunks import (
    ChunkInfo,
    MessageIndex,
    chunk_definitions,
    decompress,
    read_chunk_header,
    read_message_index,
    scan_chunk,
)
from .records import (
    DATA_END_FIELDS,
    FOOTER_CRC_COVERS,
    FOOTER_RECORD,
    MAGIC,
    MESSAGE_FIELDS,
    MESSAGE_HEAD,
    MESSAGE_HEADER,
    MESSAGE_INDEX_FIELDS,
    PREFIX,
    PROFILE,
    parse,
    read_prefix,
    unpack,
)


@dataclass
class ScannedChunk:
    """A chunk found in the data section and the message index records that follow it."""

    info: ChunkInfo
    indexes: dict[int, int] = field(default_factory=dict)  # channel id -> file offset of its message index
    index_end: int = 0


@dataclass
class DataSection:
    """What the data section holds, as found by walking it."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[ScannedChunk] = field(default_factory=list)
    metadata_count: int = 0
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel
    start: int | None = None  # log time range of all messages
    end: int | None = None

    def add_times(self, lo: int, hi: int) -> None:
        """Widen the log-time range to include ``lo..hi``."""
        self.start = lo if self.start is None else min(self.start, lo)
        self.end = hi if self.end is None else max(self.end, hi)


def crc_of(mm: mmap.mmap, lo: int, hi: int) -> int:
    """CRC-32 of ``mm[lo:hi]`` without copying it."""
    with memoryview(mm) as whole, whole[lo:hi] as part:
        return zlib.crc32(part)


class _Checker:
    """One integrity check of one file; ``problems`` collects the lines."""

    def __init__(self, mm: mmap.mmap, size: int, path: Path) -> None:
        self.mm, self.size, self.path = mm, size, path
        self.problems: list[str] = []
        self.found = DataSection()

    def line(self, exc: RecordError) -> str:
        """A record error as a problem line (without the file name)."""
        return str(exc).removeprefix(f"{self.path}: ")

    def run(self) -> list[str]:
        """Check the whole file; returns the problem lines."""
        data_start = self._header()
        if data_start is None:
            return self.problems
        footer = self._footer(data_start)
        self._data_section(data_start, self.size if footer is None else footer.summary_start or self.footer_at)
        for sc in self.found.chunks:
            self._chunk(sc)
        for c in self.found.channels.values():
            if c.schema_id and c.schema_id not in self.found.schemas:
                self.problems.append(f"channel {c.id} ({c.topic}) refers to missing schema {c.schema_id}")
        if footer is not None and footer.summary_start:
            _SummaryCheck(self, footer).run()
        return self.problems

    def _header(self) -> int | None:
        """Where the data section starts, or ``None`` (with the problem noted) when there is no sound header."""
        mm, size, magic = self.mm, self.size, len(MAGIC)
        if size < magic or mm[:magic] != MAGIC:
            self.problems.append("bad leading magic: not an MCAP file")
            return None
        if size < magic + PREFIX.size or mm[magic] != Opcode.HEADER:
            self.problems.append("no header record after the magic")
            return None
        (_, length) = PREFIX.unpack_from(mm, magic)
        if magic + PREFIX.size + length > size:
            self.problems.append("header record runs past the end of the file")
            return None
        try:
            header = parse(Header, mm, magic, length, self.path)
        except RecordError as exc:
            self.problems.append(self.line(exc))
            return None
        if header.profile != PROFILE:
            self.problems.append(f"profile is {header.profile!r}, expected 'ros2'")
        return magic + PREFIX.size + length

    def _footer(self, data_start: int) -> Footer | None:
        mm, size = self.mm, self.size
        self.footer_at = at = size - len(MAGIC) - FOOTER_RECORD
        if mm[size - len(MAGIC):] != MAGIC:
            self.problems.append(f"no trailing magic: file truncated or damaged ({size} bytes)")
        elif at < data_start or mm[at] != Opcode.FOOTER or PREFIX.unpack_from(mm, at)[1] != FOOTER_RECORD - PREFIX.size:
            self.problems.append("no footer record before the trailing magic")
        else:
            footer = parse(Footer, mm, at, FOOTER_RECORD - PREFIX.size, self.path)
            if not footer.summary_start or data_start <= footer.summary_start <= at:
                return footer
            self.problems.append(f"footer's summary start {footer.summary_start} lies outside the file")
        return None

    def _data_section(self, pos: int, limit: int) -> None:
        """Walk the data section's records; stops at the data end record."""
        mm, size = self.mm, self.size
        data_end: int | None = None
        while pos < limit:
            try:
                op, length = read_prefix(mm, pos, size, self.path)
            except RecordError as exc:
                self.problems.append(self.line(exc))
                break
            try:
                if op == Opcode.DATA_END:
                    data_end = pos
                    self._data_end(pos, length)
                    break
                if op == Opcode.FOOTER:
                    break
                self._data_record(op, pos, length)
            except RecordError as exc:
                self.problems.append(self.line(exc))
            pos += PREFIX.size + length
        if data_end is None:
            self.problems.append("no data end record")

    def _data_record(self, op: int, pos: int, length: int) -> None:
        mm, found = self.mm, self.found
        if op == Opcode.SCHEMA:
            s = parse(Schema, mm, pos, length, self.path)
            found.schemas[s.id] = s
        elif op == Opcode.CHANNEL:
            c = parse(Channel, mm, pos, length, self.path)
            found.channels[c.id] = c
        elif op == Opcode.CHUNK:
            found.chunks.append(ScannedChunk(read_chunk_header(mm, pos, length, self.path)))
        elif op == Opcode.MESSAGE_INDEX:
            (cid, _) = unpack(MESSAGE_INDEX_FIELDS, mm, pos, length, self.path)
            if found.chunks:
                found.chunks[-1].indexes[cid] = pos
                found.chunks[-1].index_end = pos + PREFIX.size + length
            else:
                self.problems.append(f"message index at byte {pos} precedes every chunk")
        elif op == Opcode.MESSAGE:
            cid, _, log_time, _ = unpack(MESSAGE_FIELDS, mm, pos, length, self.path)
            found.counts[cid] = found.counts.get(cid, 0) + 1
            found.add_times(log_time, log_time)
        elif op == Opcode.METADATA:
            found.metadata_count += 1

    def _data_end(self, pos: int, length: int) -> None:
        (crc,) = unpack(DATA_END_FIELDS, self.mm, pos, length, self.path)
        if crc and crc != crc_of(self.mm, 0, pos):
            self.problems.append(f"data section CRC mismatch (data end at byte {pos})")

    def _chunk(self, sc: ScannedChunk) -> None:
        """A chunk's size, CRC, records and message indexes; its messages into the counts."""
        ci, found = sc.info, self.found
        try:
            data = decompress(self.mm, ci, self.path, validate_crc=False)
        except RecordError as exc:
            self.problems.append(self.line(exc))
            return
        if ci.uncompressed_crc and zlib.crc32(data) != ci.uncompressed_crc:
            self.problems.append(f"chunk at byte {ci.offset}: CRC mismatch")
        try:
            index = self._message_index(sc)
            chunk_counts, lo, hi = _ChunkRecords(self, data, ci.offset).check(index)
        except RecordError as exc:
            self.problems.append(self.line(exc))
            return
        for cid, k in chunk_counts.items():
            found.counts[cid] = found.counts.get(cid, 0) + k
            if cid not in found.channels:
                self.problems.append(f"chunk at byte {ci.offset} holds messages of unknown channel {cid}")
        if lo is not None and hi is not None:
            if (lo, hi) != (ci.start_time, ci.end_time):
                self.problems.append(f"chunk at byte {ci.offset}: header says log times {ci.start_time}.."
                                     f"{ci.end_time}, messages span {lo}..{hi}")
            found.add_times(lo, hi)

    def _message_index(self, sc: ScannedChunk) -> MessageIndex | None:
        if not sc.indexes:
            return None
        index: MessageIndex = {}
        for cid, at in sc.indexes.items():
            _, times, offsets = read_message_index(self.mm, at, self.path)
            index[cid] = (times, offsets)
        return index


class _ChunkRecords:
    """The records of one decompressed chunk, checked against its message index."""

    def __init__(self, checker: _Checker, data: bytes, at: int) -> None:
        self.checker, self.data, self.at = checker, data, at
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.problems = checker.problems

    def check(self, index: MessageIndex | None) -> tuple[dict[int, int], int | None, int | None]:
        """Messages per channel and the log-time range; index consistency into the problems."""
        found, path = self.checker.found, self.checker.path
        if not index:
            chunk_definitions(self.data, found.schemas, found.channels, path, self.at)
            rebuilt = scan_chunk(self.data, path, self.at)
            counts = {cid: len(ts) for cid, (ts, _) in rebuilt.items()}
            times = [ts for ts, _ in rebuilt.values()]
        else:
            cids, ts, offs = self._entries(index)
            ends = self._heads(cids, ts, offs)
            self._gaps(offs, ends)
            counts = {cid: int((cids == cid).sum()) for cid in np.unique(cids).tolist()}
            times = [ts]
        allt = np.concatenate(times) if times else np.zeros(0, dtype=np.int64)
        if not len(allt):
            return counts, None, None
        return counts, int(allt.min()), int(allt.max())

    def _entries(self, index: MessageIndex) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Channel ids, log times and offsets of every index entry, by offset; entries outside the chunk dropped."""
        cids = np.concatenate([np.full(len(v[0]), cid, dtype=np.int64) for cid, v in index.items()])
        ts = np.concatenate([v[0] for v in index.values()])
        offs = np.concatenate([v[1] for v in index.values()])
        order = np.argsort(offs, kind="stable")
        cids, ts, offs = cids[order], ts[order], offs[order]
        outside = (offs < 0) | (offs + MESSAGE_HEADER > len(self.data))
        if outside.any():
            self.problems.append(f"chunk at byte {self.at}: {int(outside.sum())} message index entries point outside "
                                 f"the chunk")
            keep = ~outside
            cids, ts, offs = cids[keep], ts[keep], offs[keep]
        return cids, ts, offs

    def _heads(self, cids: np.ndarray, ts: np.ndarray, offs: np.ndarray) -> np.ndarray:
        """Check that the entries point at the messages they name; returns where each record ends."""
        heads = self.buf[offs[:, None] + np.arange(MESSAGE_HEADER)].view(MESSAGE_HEAD)[:, 0]
        # a damaged length may not fit int64: clip it to the chunk, which still runs past its end
        ends = offs + PREFIX.size + np.minimum(heads["length"], len(self.data)).astype(np.int64)
        for what, bad in (("a non-message record", heads["op"] != Opcode.MESSAGE),
                          ("a message of another channel", heads["cid"] != cids),
                          ("a message with another log time", heads["log"].astype(np.int64) != ts),
                          ("a record running past the chunk end", ends > len(self.data))):
            if bad.any():
                i = int(np.argmax(bad))
                self.problems.append(f"chunk at byte {self.at}: {int(bad.sum())} message index entries point at "
                                     f"{what} (first at chunk byte {int(offs[i])})")
        if len(offs) > 1 and (offs[1:] < ends[:-1]).any():
            self.problems.append(f"chunk at byte {self.at}: message index entries overlap")
        return ends

    def _gaps(self, offs: np.ndarray, ends: np.ndarray) -> None:
        """Records between indexed messages must not be messages."""
        size = len(self.data)
        gaps = [(0, int(offs[0]))] if len(offs) else [(0, size)]
        holes = np.flatnonzero(offs[1:] > ends[:-1]) if len(offs) > 1 else np.zeros(0, dtype=np.int64)
        gaps += [(int(ends[i]), int(offs[i + 1])) for i in holes]
        if len(offs):
            gaps.append((int(ends[-1]), size))
        found, path = self.checker.found, self.checker.path
        unindexed = 0
        for lo, hi in gaps:
            try:
                unindexed += chunk_definitions(self.data, found.schemas, found.channels, path, self.at, lo, hi)
            except RecordError as exc:
                self.problems.append(self.checker.line(exc))
        if unindexed:
            self.problems.append(f"chunk at byte {self.at}: {unindexed} message(s) missing from the message index")


class _SummaryCheck:
    """The summary section against the data section: CRC, record bounds, summary offsets, chunk
    indexes and statistics."""

    def __init__(self, checker: _Checker, footer: Footer) -> None:
        self.checker, self.footer = checker, footer
        self.mm, self.path, self.found = checker.mm, checker.path, checker.found
        self.problems = checker.problems
        self.ops: dict[int, int] = {}  # offset -> opcode of every summary record
        self.statistics: Statistics | None = None
        self.indexes: list[ChunkIndex] = []
        self.offsets: list[SummaryOffset] = []

    def run(self) -> None:
        """Check the summary; problems go to the checker's lines."""
        footer, footer_at = self.footer, self.checker.footer_at
        if footer.summary_crc and crc_of(self.mm, footer.summary_start, footer_at + FOOTER_CRC_COVERS) \
                != footer.summary_crc:
            self.problems.append("summary CRC mismatch")
        self._records(footer.summary_start, footer_at)
        sos = footer.summary_offset_start
        if sos and sos not in self.ops and sos != footer_at:
            self.problems.append(f"footer's summary offset start {sos} is not a summary record")
        for so in self.offsets:
            inside = [p for p in self.ops if so.group_start <= p < so.group_start + so.group_length]
            if so.group_start not in self.ops or any(self.ops[p] != so.group_opcode for p in inside):
                self.problems.append(f"summary offset for opcode {so.group_opcode:#04x} at byte {so.group_start} "
                                     f"does not cover records of that opcode")
        self._chunk_indexes()
        if self.statistics is not None:
            self._statistics(self.statistics)

    def _records(self, pos: int, end: int) -> None:
        readers = {Opcode.STATISTICS: Statistics, Opcode.CHUNK_INDEX: ChunkIndex, Opcode.SUMMARY_OFFSET: SummaryOffset}
        while pos < end:
            op, length = PREFIX.unpack_from(self.mm, pos)
            if pos + PREFIX.size + length > end:
                self.problems.append(f"summary record at byte {pos} runs into the footer")
                break
            self.ops[pos] = op
            try:
                record = parse(readers[op], self.mm, pos, length, self.path) if op in readers else None
            except RecordError as exc:
                self.problems.append("summary " + self.checker.line(exc).removeprefix("damaged "))
                record = None
            if isinstance(record, Statistics):
                self.statistics = record
            elif isinstance(record, ChunkIndex):
                self.indexes.append(record)
            elif isinstance(record, SummaryOffset):
                self.offsets.append(record)
            pos += PREFIX.size + length

    def _chunk_indexes(self) -> None:
        chunks = self.found.chunks
        by_offset = {sc.info.offset: sc for sc in chunks}
        if self.indexes and len(self.indexes) != len(chunks):
            self.problems.append(f"chunk index lists {len(self.indexes)} chunks, the data section has {len(chunks)}")
        for ci in self.indexes:
            sc = by_offset.get(ci.chunk_start_offset)
            if sc is None:
                self.problems.append(f"chunk index entry points at byte {ci.chunk_start_offset}, where no chunk starts")
                continue
            info = sc.info
            mismatched = [name for name, a, b in (
                ("length", ci.chunk_length, info.length), ("compression", ci.compression, info.compression),
                ("compressed size", ci.compressed_size, info.compressed_size),
                ("uncompressed size", ci.uncompressed_size, info.uncompressed_size),
                ("start time", ci.message_start_time, info.start_time),
                ("end time", ci.message_end_time, info.end_time)) if a != b]
            where = f"chunk index entry for the chunk at byte {info.offset}"
            if mismatched:
                self.problems.append(f"{where} disagrees on " + ", ".join(mismatched))
            if dict(ci.message_index_offsets) != sc.indexes:
                self.problems.append(f"{where} lists message indexes that are not the ones after the chunk")
            actual = sc.index_end - (info.offset + info.length) if sc.indexes else 0
            if ci.message_index_length != actual:
                self.problems.append(f"{where} says {ci.message_index_length} bytes of message indexes, "
                                     f"there are {actual}")

    def _statistics(self, statistics: Statistics) -> None:
        found = self.found
        total = sum(found.counts.values())
        for name, stated, have in (("messages", statistics.message_count, total),
                                   ("chunks", statistics.chunk_count, len(found.chunks)),
                                   ("schemas", statistics.schema_count, len(found.schemas)),
                                   ("channels", statistics.channel_count, len(found.channels)),
                                   ("metadata records", statistics.metadata_count, found.metadata_count)):
            if stated != have:
                self.problems.append(f"statistics say {stated} {name}, the file has {have}")
        for cid in sorted(set(statistics.channel_message_counts) | set(found.counts)):
            stated, have = statistics.channel_message_counts.get(cid, 0), found.counts.get(cid, 0)
            if stated != have:
                topic = found.channels[cid].topic if cid in found.channels else f"channel {cid}"
                self.problems.append(f"statistics say {stated} messages on {topic}, the file has {have}")
        if total and (statistics.message_start_time, statistics.message_end_time) != (found.start, found.end):
            self.problems.append(f"statistics say log times {statistics.message_start_time}.."
                                 f"{statistics.message_end_time}, messages span {found.start}..{found.end}")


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
            return _Checker(mm, size, path).run()
        finally:
            with contextlib.suppress(BufferError):
                mm.close()
