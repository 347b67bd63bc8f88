"""The one progress-callback type of the package."""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    """Called with the units of work done since the previous call (ticks, frames, episodes, goals).

    Long steps that have more than one phase (simulate, then write) take one callback per phase.
    """

    def __call__(self, done: int, /) -> None: ...
