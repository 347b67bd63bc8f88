"""Robot state layouts: the one place that knows what a tick x_k contains for each robot."""

from __future__ import annotations

from ..errors import OscError
from .arm import ARM
from .episode import Episode
from .fields import Field, Layout
from .quadruped import QUADRUPED

LAYOUTS: dict[str, Layout] = {QUADRUPED.robot: QUADRUPED, ARM.robot: ARM}


def get_layout(robot: str) -> Layout:
    """The layout of ``robot`` (``a1`` or ``panda``)."""
    try:
        return LAYOUTS[robot]
    except KeyError:
        raise OscError(f"unknown robot {robot!r}; known: {', '.join(LAYOUTS)}") from None


__all__ = ["ARM", "QUADRUPED", "LAYOUTS", "Episode", "Field", "Layout", "get_layout"]
