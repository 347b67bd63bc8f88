"""Error types. The CLI turns any :class:`OscError` into one line and a non-zero exit.

One root, :class:`OscError`, and four kinds under it (bad data, a bad file, a path that is not a
dataset, a bad setting). The subclasses carry what they are about — the file, the byte offset and
opcode of a damaged record, the topic of a log that does not fit, the field and tick of a bad value,
the name and value of a setting — as attributes, so callers and tests can read them without parsing
the message.
"""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import TypeVar


def _where(path: str | Path | None) -> str:
    return f"{path}: " if path is not None else ""


class OscError(Exception):
    """A problem with the user's input or data, reported as one clear line."""


class DataError(OscError):
    """Data that violates its layout: wrong shape or dtype, NaN/inf, missing fields."""


class FieldError(DataError):
    """A bad value of one field, at one tick where that is known."""

    def __init__(self, field: str, problem: str, *, tick: int | None = None, path: str | Path | None = None) -> None:
        self.field, self.problem, self.tick, self.path = field, problem, tick, path
        at = f" at tick {tick}" if tick is not None else ""
        super().__init__(f"{_where(path)}field {field!r}{at}: {problem}")


class FormatError(OscError):
    """A file that is not what it claims to be (truncated MCAP, wrong profile, bad parquet)."""

    def __init__(self, message: str, *, path: str | Path | None = None) -> None:
        self.path = path
        super().__init__(f"{_where(path)}{message}" if path is not None and not message.startswith(str(path))
                         else message)


class RecordError(FormatError):
    """A damaged record in a binary file: where it starts, what kind it claims to be, what is wrong.

    ``chunk`` is the file offset of the compressed chunk that holds the record; ``offset`` then
    counts from the start of the chunk's decompressed records.
    """

    def __init__(self, path: str | Path, offset: int, problem: str, *, opcode: int | None = None,
                 kind: str | None = None, chunk: int | None = None) -> None:
        self.offset, self.opcode, self.kind, self.problem, self.chunk = offset, opcode, kind, problem, chunk
        what = "record" if kind is None else f"{kind} record"
        op = f" (opcode 0x{opcode:02x})" if opcode is not None else ""
        inside = f" of the chunk at byte {chunk}" if chunk is not None else ""
        super().__init__(f"damaged {what}{op} at byte {offset}{inside}: {problem}", path=path)


class TopicError(FormatError):
    """A topic of a log that is missing or does not match what the reader expects (type, names, shapes, stamps).

    ``problem`` completes the sentence "topic T ..." (``is missing``, ``has type ...``); ``index``
    is the message of the topic the problem was found at, where there is one.
    """

    def __init__(self, path: str | Path, topic: str, problem: str, *, index: int | None = None) -> None:
        self.topic, self.problem, self.index = topic, problem, index
        at = f" message {index}" if index is not None else ""
        super().__init__(f"topic {topic}{at} {problem}", path=path)


class NotADatasetError(OscError):
    """A path that is not an oscdata dataset directory."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


class ConfigError(OscError):
    """A setting outside its allowed values: which one, what it was, what was expected."""

    def __init__(self, name: str, value: object, expected: str) -> None:
        self.name, self.value, self.expected = name, value, expected
        super().__init__(f"{name} must be {expected}, got {value!r}")


E = TypeVar("E", bound=Enum)


def choice(enum: type[E], value: object, name: str) -> E:
    """``value`` as a member of ``enum`` (a member or its value), or a :class:`ConfigError` naming the choices."""
    try:
        return enum(value)
    except ValueError:
        raise ConfigError(name, value, " or ".join(str(m.value) for m in enum)) from None
