"""Run-time schedules of deployment parameters and external pushes, parsed from short strings.

A schedule is a list of knots separated by ``:``, spread evenly over the run and joined by
straight lines: ``1.0`` is constant, ``1.0:0.0`` ramps linearly from 1.0 at the start to 0.0
at the end, ``1:1:0`` holds for the first half and then ramps. A knot of a vector schedule has
its components separated by ``,`` (``0.3,0,0:0,0,0``). A push is ``FORCE_N@TIME_S:DURATION_S``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import OscError


@dataclass(frozen=True)
class Schedule:
    """A piecewise-linear schedule: ``knots`` ``(K, D)`` evenly spaced over the run, from its start to its end."""

    knots: np.ndarray
    text: str = ""

    def __post_init__(self) -> None:
        knots = np.atleast_2d(np.asarray(self.knots, dtype=np.float64))
        if knots.shape[0] < 1 or knots.shape[1] < 1:
            raise OscError("a schedule needs at least one value")
        object.__setattr__(self, "knots", knots)

    @property
    def dims(self) -> int:
        """Components per value."""
        return int(self.knots.shape[1])

    @property
    def constant(self) -> bool:
        """Whether every knot is the same."""
        return bool(np.all(self.knots == self.knots[0]))

    @property
    def start(self) -> np.ndarray:
        """The value at the start of the run."""
        return self.knots[0].copy()

    @property
    def end(self) -> np.ndarray:
        """The value at the end of the run."""
        return self.knots[-1].copy()

    def at(self, fraction: float) -> np.ndarray:
        """The value at ``fraction`` of the run (clipped to [0, 1])."""
        return self.values(np.array([fraction]))[0]

    def values(self, fractions: np.ndarray) -> np.ndarray:
        """Values ``(n, D)`` at run fractions ``fractions`` (clipped to [0, 1])."""
        f = np.clip(np.asarray(fractions, dtype=np.float64), 0.0, 1.0)
        k = len(self.knots)
        if k == 1:
            return np.repeat(self.knots, len(f), axis=0)
        grid = np.linspace(0.0, 1.0, k)
        return np.stack([np.interp(f, grid, self.knots[:, d]) for d in range(self.dims)], axis=1)

    def per_tick(self, ticks: int) -> np.ndarray:
        """Values ``(ticks, D)`` for a run of ``ticks`` ticks, the first at the start and the last at the end."""
        if ticks < 1:
            return np.zeros((0, self.dims))
        return self.values(np.arange(ticks) / max(ticks - 1, 1))

    def __str__(self) -> str:
        return self.text or ":".join(",".join(f"{v:g}" for v in row) for row in self.knots)


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise OscError(f"{what}: {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise OscError(f"{what}: {text.strip()!r} is not a finite number")
    return v


def parse_schedule(text: str, what: str, *, dims: int = 1, minimum: float | None = None,
                   positive: bool = False) -> Schedule:
    """Parse ``v[:v...]`` (each ``v`` a number, or ``dims`` comma-separated numbers).

    ``minimum`` bounds every component from below (inclusive), ``positive`` requires > 0;
    ``what`` names the option in error messages.
    """
    text = str(text).strip()
    if not text:
        raise OscError(f"{what}: empty value")
    knots = []
    for part in text.split(":"):
        comps = part.split(",")
        if len(comps) != dims:
            want = "one number" if dims == 1 else f"{dims} comma-separated numbers"
            raise OscError(f"{what}: {part.strip()!r} must be {want} (knots separated by ':', e.g. "
                           f"{'1.0:0.0' if dims == 1 else ','.join(['0'] * dims) + ':' + ','.join(['0'] * dims)})")
        row = [_number(c, what) for c in comps]
        for v in row:
            if positive and not v > 0:
                raise OscError(f"{what}: {v:g} must be positive")
            if minimum is not None and v < minimum:
                raise OscError(f"{what}: {v:g} is below the minimum {minimum:g}")
        knots.append(row)
    return Schedule(np.array(knots), text)


#: Push directions by name, in degrees counter-clockwise from the robot's heading (``y`` is its left).
DIRECTIONS = {"x": 0.0, "y": 90.0, "-x": 180.0, "-y": -90.0}


def parse_direction(text: str) -> float:
    """A push direction: ``x``, ``-x``, ``y``, ``-y`` (heading frame; ``y`` is the robot's left) or an
    angle in degrees counter-clockwise from the heading."""
    key = str(text).strip().lower()
    if key in DIRECTIONS:
        return DIRECTIONS[key]
    try:
        v = float(key)
    except ValueError:
        raise OscError(f"push direction {text!r}: use x, -x, y, -y or an angle in degrees") from None
    if not math.isfinite(v):
        raise OscError(f"push direction {text!r} is not a finite angle")
    return v


@dataclass(frozen=True)
class Push:
    """A horizontal push of ``force_n`` newtons at ``time_s`` (from the start of latent control) for
    ``duration_s`` seconds, ``direction_deg`` counter-clockwise from the robot's heading at that time."""

    force_n: float
    time_s: float
    duration_s: float
    direction_deg: float = 90.0

    def vector(self, yaw: float) -> tuple[float, float, float]:
        """The world-frame force for a robot heading ``yaw`` (rad)."""
        a = yaw + math.radians(self.direction_deg)
        return (self.force_n * math.cos(a), self.force_n * math.sin(a), 0.0)

    def to_dict(self) -> dict[str, float]:
        """Plain data."""
        return {"force_n": self.force_n, "time_s": self.time_s, "duration_s": self.duration_s,
                "direction_deg": self.direction_deg}


def parse_push(text: str, direction: str | float = "y") -> Push:
    """Parse ``FORCE_N@TIME_S:DURATION_S`` (e.g. ``60@5:0.1``) with a direction (see :func:`parse_direction`)."""
    raw = str(text).strip()
    form = "pushes look like FORCE_N@TIME_S:DURATION_S, e.g. 60@5:0.1"
    if raw.count("@") != 1 or raw.count(":") != 1 or raw.index("@") > raw.index(":"):
        raise OscError(f"push {raw!r}: {form}")
    force_s, rest = raw.split("@")
    time_s, dur_s = rest.split(":")
    force = _number(force_s, f"push {raw!r} force")
    t = _number(time_s, f"push {raw!r} time")
    dur = _number(dur_s, f"push {raw!r} duration")
    if force < 0:
        raise OscError(f"push {raw!r}: force must be >= 0 N (use --push-direction to push the other way)")
    if t < 0:
        raise OscError(f"push {raw!r}: time must be >= 0 s")
    if not dur > 0:
        raise OscError(f"push {raw!r}: duration must be > 0 s")
    angle = direction if isinstance(direction, float | int) else parse_direction(direction)
    return Push(force, t, dur, float(angle))
