"""Commanded base twists for the trot expert: random targets held for a few seconds, smoothed.

A schedule is a sequence of segments. Each segment draws a target twist (v_x, v_y, w_z) in the
heading frame -- zero (trotting in place) with probability ``stand_prob``, otherwise uniform in the
configured box -- holds it for a random 2-5 s, and blends from the previous target with a cubic
smoothstep over ``ramp_s`` at the start of the segment. Between ramps the command is exactly
constant, so "the command changed at tick k" is simply ``twist[k] != twist[k - 1]``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import OscError


@dataclass(frozen=True)
class CommandConfig:
    """Ranges and timing of random twist commands."""

    vx_range: tuple[float, float] = (-0.3, 0.6)
    vy_range: tuple[float, float] = (-0.2, 0.2)
    wz_range: tuple[float, float] = (-0.6, 0.6)
    hold_s: tuple[float, float] = (2.0, 5.0)
    ramp_s: float = 0.5
    #: Probability that a segment commands zero twist (trotting in place).
    stand_prob: float = 0.15
    #: Duration of the zero-twist segment every schedule starts with (s); 0 for none.
    initial_stand_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("vx_range", "vy_range", "wz_range", "hold_s"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise OscError(f"command {name} must be (low, high) with low <= high, got {(lo, hi)}")
        if self.hold_s[0] <= 0:
            raise OscError(f"command hold_s must be positive, got {self.hold_s}")
        if not 0.0 <= self.ramp_s <= self.hold_s[0]:
            raise OscError(f"command ramp_s must be in [0, {self.hold_s[0]}] (the shortest hold), got {self.ramp_s}")
        if not 0.0 <= self.stand_prob <= 1.0:
            raise OscError(f"command stand_prob must be in [0, 1], got {self.stand_prob}")
        if self.initial_stand_s < 0:
            raise OscError(f"command initial_stand_s must be >= 0, got {self.initial_stand_s}")

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (for manifests)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class CommandSchedule:
    """A command per tick and the segments it was made from.

    ``twist`` has shape (ticks, 3): v_x, v_y (m/s), w_z (rad/s) in the heading frame.
    ``segment_starts[i]`` is the first tick of segment ``i``, whose target is ``targets[i]``.
    """

    twist: np.ndarray
    segment_starts: tuple[int, ...]
    targets: tuple[tuple[float, float, float], ...]


def command_schedule(
    ticks: int, rate_hz: float, seed: int | np.random.Generator, config: CommandConfig | None = None
) -> CommandSchedule:
    """A seeded random twist schedule of ``ticks`` control ticks at ``rate_hz``."""
    cfg = config or CommandConfig()
    if ticks < 0:
        raise OscError(f"command schedule length must be >= 0 ticks, got {ticks}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    twist = np.zeros((ticks, 3))
    ramp = max(1, round(cfg.ramp_s * rate_hz)) if cfg.ramp_s > 0 else 0
    starts: list[int] = []
    targets: list[tuple[float, float, float]] = []
    prev = np.zeros(3)
    k = 0
    if cfg.initial_stand_s > 0:
        starts.append(0)
        targets.append((0.0, 0.0, 0.0))
        k = min(ticks, round(cfg.initial_stand_s * rate_hz))
    while k < ticks:
        hold = max(1, round(rng.uniform(*cfg.hold_s) * rate_hz))
        if rng.random() < cfg.stand_prob:
            target = np.zeros(3)
        else:
            target = np.array([rng.uniform(*cfg.vx_range), rng.uniform(*cfg.vy_range), rng.uniform(*cfg.wz_range)])
        end = min(ticks, k + hold)
        twist[k:end] = target
        if ramp:
            n = min(ramp, end - k)
            s = np.arange(1, n + 1) / ramp
            twist[k : k + n] = prev + (target - prev) * (s * s * (3.0 - 2.0 * s))[:, None]
        starts.append(k)
        targets.append((float(target[0]), float(target[1]), float(target[2])))
        prev = target
        k = end
    return CommandSchedule(twist=twist, segment_starts=tuple(starts), targets=tuple(targets))
