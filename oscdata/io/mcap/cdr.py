"""Vectorised little-endian CDR for messages whose byte layout is fixed per channel.

A channel whose string contents (frame ids, joint names) and sequence lengths never change has
the same byte layout in every message: only the numbers move. :class:`FixedLayout` walks the
rosbags message definition once, with the exact alignment rules of rosbags' ``serialize_cdr``
(alignment relative to the end of the 4-byte encapsulation header), and turns the result into a
numpy structured dtype. A whole episode is then serialised or deserialised with a handful of
array assignments, byte-identical to ``serialize_cdr`` message by message.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike
from rosbags.interfaces import Nodetype
from rosbags.serde.utils import SIZEMAP, align, align_after
from rosbags.typesys.store import Typestore

from ...errors import DataError, FormatError

#: numpy dtype of each CDR primitive (little-endian).
PRIMITIVE_DTYPES: dict[str, str] = {
    "bool": "?",
    "byte": "u1",
    "char": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}


def _up(pos: int, alignment: int) -> int:
    return (pos + alignment - 1) & -alignment


@dataclass(frozen=True)
class Slot:
    """One numeric leaf of a fixed layout.

    ``name`` is the field path (``position``, ``header.stamp.sec``, ``feet[2].force``),
    ``offset`` the byte offset in the serialised message (encapsulation header included),
    ``shape`` ``()`` for a scalar or ``(count,)`` for arrays, sequences and structs whose
    members all share one primitive type (``Vector3``, ``Point``, ``Quaternion``).
    """

    name: str
    offset: int
    dtype: np.dtype
    shape: tuple[int, ...]

    @property
    def nbytes(self) -> int:
        """Bytes the slot occupies in every message."""
        return self.dtype.itemsize * int(np.prod(self.shape, dtype=np.int64))


def uniform_members(store: Typestore, typename: str) -> tuple[str, int] | None:
    """(primitive, count) when a struct has at least two members, all of one primitive type
    (``Vector3``, ``Point``, ``Quaternion``): such structs are one vector slot."""
    fields = store.get_msgdef(typename).fields
    kinds = {desc[1][0] if desc[0] == Nodetype.BASE else None for _, desc in fields}
    if len(fields) < 2 or len(kinds) != 1:
        return None
    (kind,) = kinds
    if kind is None or kind not in PRIMITIVE_DTYPES:
        return None
    return kind, len(fields)


class _Walker:
    """Mirror of rosbags' generated ``serialize_cdr``: same positions, same padding decisions."""

    def __init__(self, store: Typestore) -> None:
        self.store = store
        self.slots: list[Slot] = []
        self.constants: dict[str, object] = {}

    def slot(self, name: str, pos: int, kind: str, shape: tuple[int, ...]) -> None:
        if kind not in PRIMITIVE_DTYPES:
            raise DataError(f"field {name}: CDR type {kind} has no fixed-layout representation")
        self.slots.append(Slot(name, 4 + pos, np.dtype(PRIMITIVE_DTYPES[kind]), shape))

    def message(self, typename: str, message: object, pos: int, prefix: str) -> int:
        store = self.store
        fields = list(store.get_msgdef(typename).fields)
        aligned = 8
        for fcurr, fnext in pairwise([*fields, None]):
            assert fcurr is not None
            fname, desc = fcurr
            val = getattr(message, fname)
            path = prefix + fname
            if desc[0] == Nodetype.NAME:
                uniform = uniform_members(store, desc[1])
                if uniform:
                    kind, count = uniform
                    self.slot(path, pos, kind, (count,))
                    pos += SIZEMAP[kind] * count
                else:
                    pos = self.message(desc[1], val, pos, path + ".")
                aligned = align_after(desc, store)
            elif desc[0] == Nodetype.BASE:
                kind = desc[1][0]
                if kind == "string":
                    self.constants[path] = val
                    pos += 4 + len(val.encode()) + 1
                    aligned = 1
                else:
                    self.slot(path, pos, kind, ())
                    pos += SIZEMAP[kind]
                    aligned = SIZEMAP[kind]
            elif desc[0] == Nodetype.ARRAY:
                subdesc, length = desc[1]
                if len(val) != length:
                    raise DataError(f"field {path}: {len(val)} elements for an array of {length}")
                if subdesc[0] == Nodetype.BASE:
                    kind = subdesc[1][0]
                    if kind == "string":
                        pos = self.strings(path, val, pos)
                        aligned = 1
                    else:
                        self.slot(path, pos, kind, (length,))
                        pos += SIZEMAP[kind] * length
                        aligned = SIZEMAP[kind]
                else:
                    before, after = align(subdesc, store), align_after(subdesc, store)
                    for idx in range(length):
                        if before > after:
                            pos = _up(pos, before)
                        pos = self.item(subdesc[1], val[idx], pos, f"{path}[{idx}]")
                    aligned = after
            else:
                pos += 4
                aligned = 4
                subdesc = desc[1][0]
                if subdesc[0] == Nodetype.BASE:
                    kind = subdesc[1][0]
                    if kind == "string":
                        pos = self.strings(path, val, pos)
                        aligned = 1
                    else:
                        before = align(subdesc, store)
                        if len(val) and aligned < before:
                            pos = _up(pos, before)
                        self.slot(path, pos, kind, (len(val),))
                        pos += SIZEMAP[kind] * len(val)
                        aligned = before
                else:
                    before = align(subdesc, store)
                    for idx, item in enumerate(val):
                        pos = _up(pos, before)
                        pos = self.item(subdesc[1], item, pos, f"{path}[{idx}]")
                    aligned = align_after(subdesc, store)
                aligned = min(4, aligned)
            if fnext is not None and aligned < (nxt := align(fnext[1], store)):
                pos = _up(pos, nxt)
                aligned = nxt
        return pos

    def strings(self, path: str, values: list[str], pos: int) -> int:
        """A string array or sequence's elements (constants of the layout); the position after them."""
        self.constants[path] = list(values)
        for item in values:
            pos = _up(pos, 4) + 4 + len(item.encode()) + 1
        return pos

    def item(self, typename: str, value: object, pos: int, path: str) -> int:
        uniform = uniform_members(self.store, typename)
        if uniform:
            kind, count = uniform
            self.slot(path, pos, kind, (count,))
            return pos + SIZEMAP[kind] * count
        return self.message(typename, value, pos, path + ".")


class FixedLayout:
    """The byte layout shared by every message of one channel.

    Built from one example message, whose strings and sequence lengths fix the layout and whose
    numbers are the defaults of slots that a serialisation does not set. ``template`` is the
    serialised example, ``dtype`` a structured dtype over the whole message (``itemsize == size``).
    """

    def __init__(self, store: Typestore, typename: str, example: object) -> None:
        walker = _Walker(store)
        end = walker.message(typename, example, 0, "")
        reference = bytes(store.serialize_cdr(example, typename, little_endian=True))
        if end + 4 != len(reference):
            raise FormatError(f"{typename}: fixed layout of {end + 4} bytes but rosbags serialises {len(reference)}")
        self.typename = typename
        self.size = len(reference)
        self.slots: dict[str, Slot] = {s.name: s for s in walker.slots}
        #: String contents fixed by the layout: path -> str or list of str.
        self.constants: dict[str, object] = walker.constants
        variable = np.zeros(self.size, dtype=bool)
        for s in walker.slots:
            variable[s.offset:s.offset + s.nbytes] = True
        self.template = np.frombuffer(reference, dtype=np.uint8).copy()
        #: True for bytes that are the same in every message of the channel.
        self.constant_mask = ~variable
        edges = np.flatnonzero(np.diff(np.concatenate([[0], self.constant_mask.view(np.int8), [0]])))
        self._constant_runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
        self.dtype = self.record_dtype(0, "")

    def default(self, name: str) -> np.ndarray:
        """The example's value of slot ``name`` (what a serialisation that does not set it writes)."""
        s = self.slots[name]
        raw = self.template[s.offset:s.offset + s.nbytes]
        return raw.view(s.dtype).reshape(s.shape).astype(s.dtype.newbyteorder("="))

    def record_dtype(self, base: int, prefix: str, itemsize: int | None = None) -> np.dtype:
        """The structured dtype of the slots, shifted by ``base`` bytes and named ``prefix + slot``."""
        names, formats, offsets = self.dtype_parts(base, prefix)
        return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                         "itemsize": self.size + base if itemsize is None else itemsize})

    def dtype_parts(self, base: int, prefix: str) -> tuple[list[str], list, list[int]]:
        """Names, formats and offsets of the slots for composing larger structured dtypes."""
        slots = list(self.slots.values())
        return ([prefix + s.name for s in slots],
                [(s.dtype, s.shape) if s.shape else s.dtype for s in slots],
                [base + s.offset for s in slots])

    def fill(self, out: np.ndarray, columns: Mapping[str, ArrayLike], prefix: str = "") -> None:
        """Write ``columns`` (slot name -> values of shape ``(n, *slot.shape)`` or broadcastable) into ``out``.

        ``out`` is a structured array whose dtype came from :meth:`record_dtype` / :meth:`dtype_parts`
        and whose bytes already hold the template.
        """
        for name, values in columns.items():
            if name not in self.slots:
                raise DataError(f"{self.typename} has no numeric field {name!r} (fields: {', '.join(self.slots)})")
            out[prefix + name] = values

    def serialize(self, columns: Mapping[str, ArrayLike], n: int) -> np.ndarray:
        """``n`` serialised messages as a ``(n, size)`` uint8 array; slots not given keep the example's values."""
        out = np.empty(n, dtype=self.dtype)
        out.view(np.uint8).reshape(n, self.size)[:] = self.template
        self.fill(out, columns)
        return out.view(np.uint8).reshape(n, self.size)

    def deserialize(self, payloads: np.ndarray | bytes) -> dict[str, np.ndarray]:
        """Slot name -> values (native byte order) of ``(n, size)`` serialised messages."""
        rows = self._rows(payloads)
        view = rows.view(self.dtype).reshape(len(rows))
        return {name: np.ascontiguousarray(view[name]).astype(s.dtype.newbyteorder("="), copy=False)
                for name, s in self.slots.items()}

    def first_mismatch(self, payloads: np.ndarray | bytes) -> int:
        """Index of the first message whose constant bytes differ from the template, or -1."""
        rows = self._rows(payloads)
        if not len(rows):
            return -1
        bad = np.zeros(len(rows), dtype=bool)
        for a, b in self._constant_runs:
            bad |= (rows[:, a:b] != self.template[a:b]).any(axis=1)
        hits = np.flatnonzero(bad)
        return int(hits[0]) if len(hits) else -1

    def _rows(self, payloads: np.ndarray | bytes) -> np.ndarray:
        rows = np.frombuffer(payloads, dtype=np.uint8) if isinstance(payloads, bytes | bytearray | memoryview) \
            else np.asarray(payloads, dtype=np.uint8)
        if rows.ndim == 1:
            if rows.size % self.size:
                raise FormatError(f"{self.typename}: {rows.size} bytes is not a whole number of "
                                  f"{self.size}-byte messages")
            rows = rows.reshape(-1, self.size)
        if rows.shape[1] != self.size:
            raise FormatError(f"{self.typename}: messages of {rows.shape[1]} bytes, the fixed layout has {self.size}")
        return rows
