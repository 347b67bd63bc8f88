"""Content hashing: a dataset's identity is the hash of its episodes' canonical bytes."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

from ..layout import Episode


class ContentHasher:
    """Incremental SHA-256 over episodes in index order.

    Each episode contributes its length, task and, per layout field in layout order, the field's
    name, dtype, shape and C-order little-endian bytes. The hash therefore depends on the data
    alone, not on file chunking, compression or the number of workers that produced it.
    """

    def __init__(self) -> None:
        self._h = hashlib.sha256(b"oscdata-content-v1\n")
        self.episodes = 0

    def update(self, episode: Episode) -> None:
        """Add the next episode."""
        h = self._h
        h.update(f"episode {self.episodes} length {len(episode)} task {episode.task}\n".encode())
        for f in episode.layout.fields:
            arr = episode.data[f.name]
            h.update(f"{f.name} {arr.dtype.newbyteorder('<').str} {arr.shape}\n".encode())
            h.update(arr.astype(arr.dtype.newbyteorder("<"), copy=False).tobytes())
        self.episodes += 1

    def hexdigest(self) -> str:
        """The hash as ``sha256:<hex>``."""
        return "sha256:" + self._h.hexdigest()


def content_hash(episodes: Iterable[Episode]) -> str:
    """Content hash of episodes given in index order."""
    hasher = ContentHasher()
    for ep in episodes:
        hasher.update(ep)
    return hasher.hexdigest()


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
