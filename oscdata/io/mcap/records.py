"""MCAP record framing: the fixed parts of records as structs and dtypes, and parsing that names a damaged record.

Every record is an opcode (u8), the length of its body (u64) and the body; the variable parts of
the bodies are read with ``mcap.records``. Sizes and field offsets used elsewhere are computed
from the structs here, never written as numbers. Whatever goes wrong while a record is parsed
becomes a :class:`~oscdata.errors.RecordError` that names the file, the record's byte offset
and its opcode.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from io import BytesIO
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode

from ...errors import RecordError

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"

#: Every record starts with its opcode and the length of its body.
PREFIX = struct.Struct("<BQ")
#: A message record up to its payload: prefix, channel id, sequence, log time, publish time.
MESSAGE_HEAD = np.dtype([("op", "u1"), ("length", "<u8"), ("cid", "<u2"), ("seq", "<u4"), ("log", "<u8"),
                         ("pub", "<u8")])
MESSAGE_HEADER = MESSAGE_HEAD.itemsize
#: A message body before its payload: channel id, sequence, log time, publish time.
MESSAGE_FIELDS = struct.Struct("<HIQQ")
#: A chunk body before its compression name: message start and end time, uncompressed size and CRC.
CHUNK_FIELDS = struct.Struct("<QQQI")
#: Length prefix of strings and of byte arrays whose length fits 32 bits.
U32 = struct.Struct("<I")
#: Length prefix of a chunk's compressed records.
U64 = struct.Struct("<Q")
#: A message index body before its entries: channel id, byte length of the entries.
MESSAGE_INDEX_FIELDS = struct.Struct("<HI")
#: One message index entry: log time, offset of the message record in the decompressed chunk.
INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])
#: The footer body: summary start, summary offset start, summary CRC.
FOOTER_FIELDS = struct.Struct("<QQI")
FOOTER_RECORD = PREFIX.size + FOOTER_FIELDS.size
#: The footer bytes the summary CRC covers after the summary: everything but the CRC itself.
FOOTER_CRC_COVERS = FOOTER_RECORD - U32.size
#: The data end body: the data section CRC.
DATA_END_FIELDS = U32
#: Smallest file: magic, header prefix, footer, magic.
MIN_FILE = 2 * len(MAGIC) + PREFIX.size + FOOTER_RECORD

#: The exceptions ``mcap.records`` parsers raise on a short or garbled body.
PARSE_ERRORS = (McapError, struct.error, UnicodeDecodeError, ValueError, EOFError)


class Readable(Protocol):
    """An ``mcap.records`` class: ``read`` parses a record body from a stream."""

    @staticmethod
    def read(stream: ReadDataStream) -> Any:
        """The record parsed from the body in ``stream``."""


def kind_of(opcode: int) -> str | None:
    """``chunk index`` for ``Opcode.CHUNK_INDEX``; ``None`` for opcodes MCAP does not define."""
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return None


def reason(exc: BaseException) -> str:
    """What a parser's exception says about the bytes, in words."""
    if isinstance(exc, UnicodeDecodeError):
        return "a string is not valid UTF-8"
    if isinstance(exc, EOFError | McapError) and not str(exc):
        return "its body ends early"
    return str(exc) or type(exc).__name__


def damaged(path: str | Path, offset: int, problem: str, opcode: int | None = None, *,
            chunk: int | None = None) -> RecordError:
    """The error for the record at ``offset`` (inside the decompressed records of ``chunk``, if given)."""
    return RecordError(path, offset, problem, opcode=opcode, kind=None if opcode is None else kind_of(opcode),
                       chunk=chunk)


def read_prefix(buf: Any, pos: int, end: int, path: str | Path, *, chunk: int | None = None) -> tuple[int, int]:
    """Opcode and body length of the record at ``pos``; a :class:`RecordError` if it does not fit before ``end``."""
    if pos < 0 or pos + PREFIX.size > end:
        raise damaged(path, pos, f"record cut off at byte {end}", chunk=chunk)
    op, length = PREFIX.unpack_from(buf, pos)
    if op == 0:
        raise damaged(path, pos, "opcode 0x00 is reserved, not a record", chunk=chunk)
    if length > end - pos - PREFIX.size:
        raise damaged(path, pos, f"its {length}-byte body runs past {_end(buf, end, chunk)}", op, chunk=chunk)
    return op, length


def _end(buf: Any, end: int, chunk: int | None) -> str:
    if end != len(buf):
        return f"byte {end}"
    return "the end of the chunk" if chunk is not None else f"the end of the file (byte {end}): truncated?"


def walk(buf: Any, start: int, end: int, path: str | Path, *, chunk: int | None = None
         ) -> Iterator[tuple[int, int, int]]:
    """``(offset, opcode, body length)`` of the records in ``buf[start:end]``, in order.

    Raises :class:`RecordError` at the first record that is cut off or runs past ``end``.
    """
    pos = start
    while pos < end:
        op, length = read_prefix(buf, pos, end, path, chunk=chunk)
        yield pos, op, length
        pos += PREFIX.size + length


def body(buf: Any, pos: int, length: int) -> Any:
    """The body of the record at ``pos`` (a view where ``buf`` allows one)."""
    return buf[pos + PREFIX.size:pos + PREFIX.size + length]


def parse(record: type[Readable], buf: Any, pos: int, length: int, path: str | Path, *,
          chunk: int | None = None) -> Any:
    """The ``mcap.records`` ``record`` whose body follows the prefix at ``pos``.

    A body that is short or garbled raises :class:`RecordError` naming this record.
    """
    try:
        return record.read(ReadDataStream(BytesIO(body(buf, pos, length))))
    except PARSE_ERRORS as exc:
        raise damaged(path, pos, reason(exc), buf[pos], chunk=chunk) from None


def unpack(fields: struct.Struct, buf: Any, pos: int, length: int, path: str | Path, *,
           chunk: int | None = None) -> tuple[Any, ...]:
    """The fixed ``fields`` at the start of the body of the record at ``pos``."""
    if length < fields.size:
        raise damaged(path, pos, f"its {length}-byte body is shorter than its {fields.size} fixed bytes", buf[pos],
                      chunk=chunk)
    return fields.unpack_from(buf, pos + PREFIX.size)
