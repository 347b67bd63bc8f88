"""Bulk MCAP writer: whole episodes as numpy arrays into a ``ros2``-profile MCAP file.

Message records (opcode, length, channel id, sequence, log time, publish time, CDR payload) are
built for many messages at once with one structured-array fill per batch; every other record
(header, schema, channel, chunk, chunk index, statistics, summary offsets, footer) comes from
``mcap.records``. Message index records are built with numpy in the record format of
``mcap.records.MessageIndex`` (its per-entry Python writes would dominate the run time).
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from io import StringIO
from pathlib import Path
from typing import BinaryIO

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from ... import __version__
from ...errors import DataError
from ...layout import Episode
from ..atomic import atomic_file
from ..msgtypes import schema_text
from .records import (
    FOOTER_CRC_COVERS,
    INDEX_ENTRY,
    MAGIC,
    MESSAGE_HEAD,
    MESSAGE_HEADER,
    MESSAGE_INDEX_FIELDS,
    PREFIX,
    PROFILE,
)
from .topics import EPISODE_METADATA, TopicData, episode_topics

LIBRARY = f"oscdata-{__version__}"
#: Uncompressed bytes of message records per chunk (at most; a chunk holds whole ticks).
CHUNK_SIZE = 1 << 20
_BATCH_BYTES = 16 << 20
#: The message header fields a writer fills per message: column name -> field of ``MESSAGE_HEAD``.
_STAMPED = {"sequence": "seq", "log_time": "log", "publish_time": "pub"}
_INFINITE = QosTime(9223372036, 854775807)


@cache
def offered_qos_profiles(depth: int = 10) -> str:
    """The ``offered_qos_profiles`` channel metadata as rosbag2 (format 9) writes it:
    one reliable, volatile, keep-last publisher with infinite deadline, lifespan and lease.
    """
    qos = Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE,
              _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)
    stream = StringIO()
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    yaml.dump(dump_qos_v9([qos]), stream)
    return stream.getvalue().strip()


@dataclass
class WriteResult:
    """What a write produced."""

    path: Path
    messages: int
    chunks: int
    size_bytes: int
    topics: dict[str, int] = field(default_factory=dict)


class _Sink:
    """The output file, with its position and the CRC of everything written so far."""

    def __init__(self, fh: BinaryIO) -> None:
        self.fh = fh
        self.pos = 0
        self.crc = 0

    def write(self, data: bytes | memoryview) -> None:
        self.fh.write(data)
        self.crc = zlib.crc32(data, self.crc)
        self.pos += len(data)


class _ChannelPlan:
    """One channel's message records: template bytes and the fill of its variable parts."""

    def __init__(self, cid: int, data: TopicData) -> None:
        self.cid = cid
        self.data = data
        self.layout = data.spec.layout
        self.size = MESSAGE_HEADER + self.layout.size
        head = np.zeros(1, dtype=MESSAGE_HEAD)
        head["op"], head["length"], head["cid"] = Opcode.MESSAGE, self.size - PREFIX.size, cid
        self.template = np.concatenate([head.view(np.uint8), self.layout.template])

    def parts(self, base: int, prefix: str) -> tuple[list[str], list, list[int]]:
        """Names, formats and offsets of the varying parts of this channel's records at ``base`` of a row."""
        names, formats, offsets = self.layout.dtype_parts(base + MESSAGE_HEADER, prefix)
        head = [MESSAGE_HEAD.fields[field] for field in _STAMPED.values()]
        return ([prefix + name for name in _STAMPED] + names, [dtype for dtype, _ in head] + formats,
                [base + at for _, at in head] + offsets)

    def fill(self, out: np.ndarray, prefix: str, start: int, stop: int) -> None:
        stamps = self.data.stamps_ns[start:stop]
        out[prefix + "sequence"] = np.arange(start, stop, dtype=np.int64) & 0xFFFFFFFF
        out[prefix + "log_time"] = stamps
        out[prefix + "publish_time"] = stamps
        arrays = {k: v[start:stop] for k, v in self.data.arrays.items()}
        self.layout.fill(out, self.data.spec.columns(arrays, stamps), prefix)

    def records(self, start: int, stop: int) -> np.ndarray:
        """Records of messages ``[start, stop)`` as a ``(m, size)`` uint8 array."""
        names, formats, offsets = self.parts(0, "")
        rec = np.empty(stop - start, dtype=np.dtype({"names": names, "formats": formats, "offsets": offsets,
                                                      "itemsize": self.size}))
        rows = rec.view(np.uint8).reshape(stop - start, self.size)
        rows[:] = self.template
        self.fill(rec, "", start, stop)
        return rows


@dataclass
class _ChunkData:
    records: memoryview
    start: int
    end: int
    index: dict[int, tuple[np.ndarray, np.ndarray]]  # channel id -> (log times, record offsets)


def _message_index(cid: int, times: np.ndarray, offsets: np.ndarray) -> bytes:
    """A MessageIndex record (same bytes as ``mcap.records.MessageIndex.write``)."""
    entries = np.empty(len(times), dtype=INDEX_ENTRY)
    entries["log_time"] = times
    entries["offset"] = offsets
    body = entries.tobytes()
    return (PREFIX.pack(Opcode.MESSAGE_INDEX, MESSAGE_INDEX_FIELDS.size + len(body))
            + MESSAGE_INDEX_FIELDS.pack(cid, len(body)) + body)


def _regular_chunks(plans: list[_ChannelPlan], chunk_size: int) -> Iterator[_ChunkData]:
    """Chunks for channels sharing one clock: each tick holds one message of every channel, in channel order."""
    bases = np.cumsum([0] + [p.size for p in plans])
    tick = int(bases[-1])
    names: list[str] = []
    formats: list = []
    offsets: list[int] = []
    for p, base in zip(plans, bases[:-1], strict=False):
        n_, f_, o_ = p.parts(int(base), f"{p.cid}:")
        names += n_
        formats += f_
        offsets += o_
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": tick})
    template = np.concatenate([p.template for p in plans])
    stamps = plans[0].data.stamps_ns
    total = len(stamps)
    per_chunk = max(1, chunk_size // tick)
    per_batch = per_chunk * max(1, _BATCH_BYTES // (per_chunk * tick))
    for a in range(0, total, per_batch):
        b = min(total, a + per_batch)
        batch = np.empty(b - a, dtype=dtype)
        rows = batch.view(np.uint8).reshape(b - a, tick)
        rows[:] = template
        for p in plans:
            p.fill(batch, f"{p.cid}:", a, b)
        flat = memoryview(rows.reshape(-1))
        for c in range(a, b, per_chunk):
            d = min(b, c + per_chunk)
            within = np.arange(d - c, dtype=np.int64) * tick
            times = stamps[c:d]
            index = {p.cid: (times, within + int(base)) for p, base in zip(plans, bases[:-1], strict=False)}
            yield _ChunkData(flat[(c - a) * tick:(d - a) * tick], int(times[0]), int(times[-1]), index)


def _general_chunks(plans: list[_ChannelPlan], chunk_size: int) -> Iterator[_ChunkData]:
    """Chunks for channels on different clocks: messages merged by log time (ties in channel order)."""
    times = np.concatenate([p.data.stamps_ns for p in plans])
    chan = np.concatenate([np.full(len(p.data), i, dtype=np.int64) for i, p in enumerate(plans)])
    seq = np.concatenate([np.arange(len(p.data), dtype=np.int64) for p in plans])
    order = np.lexsort((seq, chan, times))
    sizes = np.array([p.size for p in plans], dtype=np.int64)[chan[order]]
    starts = np.cumsum(sizes) - sizes
    bucket = starts // chunk_size
    cuts = [0, *(np.flatnonzero(np.diff(bucket)) + 1).tolist(), len(order)]
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=False):
        base = int(starts[lo])
        length = int(starts[hi - 1] + sizes[hi - 1]) - base
        buf = np.empty(length, dtype=np.uint8)
        index: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        members = order[lo:hi]
        for i, p in enumerate(plans):
            sel = np.flatnonzero(chan[members] == i)
            if not len(sel):
                continue
            first, last = int(seq[members[sel[0]]]), int(seq[members[sel[-1]]])
            dest = starts[lo + sel] - base
            recs = p.records(first, last + 1)
            buf[dest[:, None] + np.arange(p.size)] = recs
            index[p.cid] = (p.data.stamps_ns[first:last + 1], dest)
        t = times[members]
        yield _ChunkData(memoryview(buf), int(t.min()), int(t.max()), index)


def write_topics(path: str | Path, topics: Sequence[TopicData], *,
                 metadata: Mapping[str, Mapping[str, str]] | None = None,
                 chunk_size: int = CHUNK_SIZE, compression_level: int = 3) -> WriteResult:
    """Write the topics' messages to ``path`` (atomically: a temporary file renamed on success).

    Channels follow the order of ``topics``; topics that share one clock (equal stamps) are
    interleaved tick by tick, others are merged by log time. Log and publish times equal the stamps.
    """
    topics = list(topics)
    if not topics:
        raise DataError("nothing to write: no topics")
    names = [t.spec.topic for t in topics]
    if len(set(names)) != len(names):
        raise DataError(f"duplicate topics: {', '.join(sorted({n for n in names if names.count(n) > 1}))}")
    if chunk_size < 1:
        raise DataError(f"chunk_size must be positive, got {chunk_size}")
    path = Path(path)
    with atomic_file(path) as tmp, open(tmp, "wb") as fh:
        result = _write(fh, topics, dict(metadata or {}), chunk_size, compression_level)
    result.path = path
    return result


def write_episode(path: str | Path, episode: Episode, extra: Sequence[TopicData] = (), *,
                  chunk_size: int = CHUNK_SIZE, compression_level: int = 3) -> WriteResult:
    """Write an episode (every layout field on its topic) plus optional extra topics such as ``/latent``.

    An ``oscdata.episode`` metadata record keeps robot, rate, task and the episode's meta.
    """
    meta = {
        "robot": episode.layout.robot,
        "rate_hz": str(episode.layout.rate_hz),
        "ticks": str(len(episode)),
        "task": episode.task,
        "meta": json.dumps(episode.meta, sort_keys=True, default=str),
    }
    return write_topics(path, [*episode_topics(episode), *extra], metadata={EPISODE_METADATA: meta},
                        chunk_size=chunk_size, compression_level=compression_level)


def _definitions(topics: list[TopicData]) -> tuple[dict[str, Schema], list[Channel]]:
    """One schema per message type and one channel per topic, ids in topic order."""
    schemas: dict[str, Schema] = {}
    channels: list[Channel] = []
    for i, t in enumerate(topics):
        msgtype = t.spec.msgtype
        if msgtype not in schemas:
            schemas[msgtype] = Schema(id=len(schemas) + 1, name=msgtype, encoding="ros2msg",
                                      data=schema_text(msgtype).encode())
        qos = offered_qos_profiles(100 if t.spec.topic == "/tf" else 10)
        channels.append(Channel(id=i + 1, topic=t.spec.topic, message_encoding="cdr",
                                schema_id=schemas[msgtype].id, metadata={"offered_qos_profiles": qos}))
    return schemas, channels


def _chunks(topics: list[TopicData], chunk_size: int) -> Iterator[_ChunkData]:
    plans = [_ChannelPlan(i + 1, t) for i, t in enumerate(topics) if len(t)]
    if not plans:
        return iter(())
    if all(len(p.data) == len(plans[0].data) and np.array_equal(p.data.stamps_ns, plans[0].data.stamps_ns)
           for p in plans):
        return _regular_chunks(plans, chunk_size)
    return _general_chunks(plans, chunk_size)


def _write_chunk(sink: _Sink, rb: RecordBuilder, chunk: _ChunkData, compressor: zstandard.ZstdCompressor
                 ) -> ChunkIndex:
    """The chunk record and its message indexes; returns the chunk's index entry."""
    compressed = compressor.compress(chunk.records)
    Chunk(compression="zstd", data=compressed, message_start_time=chunk.start, message_end_time=chunk.end,
          uncompressed_crc=zlib.crc32(chunk.records), uncompressed_size=len(chunk.records)).write(rb)
    record = rb.end()
    chunk_start = sink.pos
    sink.write(record)
    index_start = pos = sink.pos
    offsets: dict[int, int] = {}
    parts: list[bytes] = []
    for cid in sorted(chunk.index):
        part = _message_index(cid, *chunk.index[cid])
        offsets[cid] = pos
        pos += len(part)
        parts.append(part)
    sink.write(b"".join(parts))
    return ChunkIndex(message_start_time=chunk.start, message_end_time=chunk.end, chunk_start_offset=chunk_start,
                      chunk_length=len(record), message_index_offsets=offsets, message_index_length=pos - index_start,
                      compression="zstd", compressed_size=len(compressed), uncompressed_size=len(chunk.records))


def _write_summary(sink: _Sink, groups: Sequence[tuple[Opcode, Sequence]]) -> None:
    """The summary (each group of records, then their summary offsets), the footer and the closing magic."""
    summary_start = sink.pos
    summary = RecordBuilder()
    offsets: list[SummaryOffset] = []
    for opcode, records in groups:
        start = summary.count
        for r in records:
            r.write(summary)
        if records:
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))
    summary_offset_start = summary_start + summary.count
    for o in offsets:
        o.write(summary)
    data = summary.end()
    rb = RecordBuilder()
    # the summary CRC covers the footer up to the CRC itself
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=0).write(rb)
    crc = zlib.crc32(rb.end()[:FOOTER_CRC_COVERS], zlib.crc32(data))
    sink.write(data)
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(rb)
    sink.write(rb.end())
    sink.write(MAGIC)


def _write(fh: BinaryIO, topics: list[TopicData], metadata: dict[str, Mapping[str, str]],
           chunk_size: int, level: int) -> WriteResult:
    sink = _Sink(fh)
    sink.write(MAGIC)
    rb = RecordBuilder()
    Header(profile=PROFILE, library=LIBRARY).write(rb)
    schemas, channels = _definitions(topics)
    for record in [*schemas.values(), *channels]:
        record.write(rb)
    sink.write(rb.end())

    metadata_indexes: list[MetadataIndex] = []
    for name, values in metadata.items():
        start = sink.pos
        Metadata(name=name, metadata=dict(values)).write(rb)
        record = rb.end()
        sink.write(record)
        metadata_indexes.append(MetadataIndex(offset=start, length=len(record), name=name))

    compressor = zstandard.ZstdCompressor(level=level)
    chunk_indexes = [_write_chunk(sink, rb, chunk, compressor) for chunk in _chunks(topics, chunk_size)]
    DataEnd(data_section_crc=sink.crc).write(rb)
    sink.write(rb.end())

    counts = {c.id: len(t) for c, t in zip(channels, topics, strict=True)}
    stamped = [t.stamps_ns for t in topics if len(t)]
    statistics = Statistics(
        message_count=sum(counts.values()), schema_count=len(schemas), channel_count=len(channels),
        attachment_count=0, metadata_count=len(metadata_indexes), chunk_count=len(chunk_indexes),
        message_start_time=min((int(s[0]) for s in stamped), default=0),
        message_end_time=max((int(s[-1]) for s in stamped), default=0),
        channel_message_counts=counts)
    _write_summary(sink, [(Opcode.SCHEMA, list(schemas.values())), (Opcode.CHANNEL, channels),
                          (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, chunk_indexes),
                          (Opcode.METADATA_INDEX, metadata_indexes)])
    return WriteResult(Path(), statistics.message_count, len(chunk_indexes), sink.pos,
                       {c.topic: counts[c.id] for c in channels})
