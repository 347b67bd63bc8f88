"""Episodes: per-tick arrays of one layout, checked on construction."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import DataError
from .fields import Layout


@dataclass
class Episode:
    """One episode: ``data[field]`` has shape ``(length, *field.shape)`` and the field's dtype.

    Tick ``k`` is at simulated time ``k / layout.rate_hz`` from the episode start.
    ``meta`` holds per-episode facts (seed, success, final error, fall) as JSON-able values.
    """

    layout: Layout
    data: dict[str, np.ndarray]
    task: str = ""
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.task:
            self.task = self.layout.task
        missing = [n for n in self.layout.names if n not in self.data]
        if missing:
            raise DataError(f"episode is missing layout field(s): {', '.join(missing)}")
        extra = [n for n in self.data if n not in self.layout]
        if extra:
            raise DataError(f"episode has field(s) the {self.layout.robot} layout lacks: {', '.join(extra)}")
        lengths = set()
        clean: dict[str, np.ndarray] = {}
        for f in self.layout.fields:
            arr = np.asarray(self.data[f.name])
            if arr.ndim == 1 and f.shape == (1,):
                arr = arr[:, None]
            if arr.shape[1:] != f.shape:
                raise DataError(f"field {f.name}: per-tick shape {arr.shape[1:]} but the layout says {f.shape}")
            if arr.dtype != f.np_dtype:
                if f.np_dtype == np.bool_ and arr.dtype.kind not in "biu":
                    raise DataError(f"field {f.name}: dtype {arr.dtype} cannot hold bool contact states")
                arr = arr.astype(f.np_dtype)
            if arr.dtype.kind == "f" and not np.isfinite(arr).all():
                bad = int(np.argwhere(~np.isfinite(arr).reshape(len(arr), -1).all(axis=1))[0, 0])
                raise DataError(f"field {f.name}: NaN or inf at tick {bad}")
            clean[f.name] = np.ascontiguousarray(arr)
            lengths.add(arr.shape[0])
        if len(lengths) != 1:
            raise DataError(f"fields have different lengths: {sorted(lengths)}")
        self.data = clean

    def __len__(self) -> int:
        return next(iter(self.data.values())).shape[0]

    @property
    def duration_s(self) -> float:
        """Duration in seconds (ticks / rate)."""
        return len(self) / self.layout.rate_hz

    def stamps_ns(self) -> np.ndarray:
        """Header stamps of every tick in integer nanoseconds from the episode start."""
        return np.arange(len(self), dtype=np.int64) * self.layout.period_ns

    def flat(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """The named fields concatenated per tick, shape ``(length, width)``."""
        return np.concatenate([self.data[n].reshape(len(self), -1).astype(np.float32) for n in names], axis=1)

    def slice(self, start: int, stop: int) -> Episode:
        """A copy of ticks ``[start, stop)`` as an episode of its own."""
        return Episode(self.layout, {k: v[start:stop] for k, v in self.data.items()}, self.task, dict(self.meta))

    def equals(self, other: Episode) -> bool:
        """Bit-identical data in every field, same layout and task."""
        return (
            self.layout.robot == other.layout.robot
            and self.task == other.task
            and all(np.array_equal(self.data[n], other.data[n]) and self.data[n].dtype == other.data[n].dtype
                    for n in self.layout.names)
        )
