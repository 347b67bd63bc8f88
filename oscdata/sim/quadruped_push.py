"""Push-recovery test of the trot expert: a lateral shove while trotting, and how fast it settles.

The robot trots under a constant command (in place or walking forward), is pushed sideways at the
base centre of mass at a chosen gait phase, and is watched for a few seconds. Lateral velocity
(heading frame) and roll are "in band" within ``vy_band`` / ``roll_band`` of their means over the
second before the push (which absorbs the gait's own sway); the recovery time of each is the time
from the start of the push until it is in band for good.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import OscError
from .quadruped import QuadrupedSim, QuadrupedSimConfig
from .trot_expert import TrotExpert, TrotExpertConfig


@dataclass(frozen=True)
class PushResult:
    """Outcome of one push: recovery times (s, from push onset; ``inf`` if never back in band)."""

    force_n: float
    direction: int
    duration_s: float
    speed: float
    push_phase: float
    fell: bool
    fall_reason: str | None
    recovery_s: float
    vy_recovery_s: float
    roll_recovery_s: float
    peak_vy_dev: float
    peak_roll_dev: float
    pre_vy_envelope: float
    pre_roll_envelope: float
    vy_band: float
    roll_band: float

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (infinities as ``None``)."""
        return {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in asdict(self).items()}


def _recovery(dev: np.ndarray, band: float, dt: float) -> float:
    outside = np.flatnonzero(np.abs(dev) > band)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(dev) - 1:
        return math.inf
    return (outside[-1] + 1) * dt


def push_recovery_test(
    force_n: float = 60.0,
    direction: int = 1,
    speed: float = 0.0,
    duration_s: float = 0.1,
    push_phase: float = 0.0,
    settle_s: float = 3.0,
    observe_s: float = 3.0,
    vy_band: float = 0.1,
    roll_band: float = 0.1,
    sim_config: QuadrupedSimConfig | None = None,
    expert_config: TrotExpertConfig | None = None,
) -> PushResult:
    """Trot at forward ``speed`` (m/s) for ``settle_s``, push with ``force_n`` along the robot's
    left (``direction=1``) or right (``-1``) for ``duration_s`` starting at gait phase
    ``push_phase``, then observe for ``observe_s`` and report the recovery."""
    if direction not in (1, -1):
        raise OscError(f"push direction must be 1 (left) or -1 (right), got {direction}")
    if settle_s < 1.5 or observe_s <= 0:
        raise OscError("settle_s must be >= 1.5 s (one second of baseline after ramping up), observe_s > 0")
    sim = QuadrupedSim(sim_config)
    rate = sim.config.rate_hz
    dt = 1.0 / rate
    try:
        expert = TrotExpert(expert_config, rate)
        state = sim.sense()
        expert.reset(state)
        ramp = round(0.5 * rate)
        settle = round(settle_s * rate)
        observe = round(observe_s * rate)
        vy: list[float] = []
        roll: list[float] = []
        push_tick: int | None = None
        step_phase = dt / expert.config.period_s
        k = 0
        while push_tick is None or k < push_tick + observe:
            reason = sim.fall_reason(state)
            if reason is not None:
                return _result(force_n, direction, duration_s, speed, push_phase, reason, vy_band, roll_band)
            if push_tick is None and k >= settle and (expert.phase - push_phase) % 1.0 < step_phase - 1e-12:
                _, _, yaw = state.rpy()
                # the robot's left in the world, horizontal
                sim.push((-math.sin(yaw) * force_n * direction, math.cos(yaw) * force_n * direction, 0.0), duration_s)
                push_tick = k
            cmd = (speed * min(1.0, k / ramp), 0.0, 0.0)
            sim.step(expert.act(state, cmd))
            r, _, yaw = state.rpy()
            vw = state.lin_w
            vy.append(-math.sin(yaw) * vw[0] + math.cos(yaw) * vw[1])
            roll.append(r)
            state = sim.sense()
            k += 1
    finally:
        sim.close()
    vy_a, roll_a = np.array(vy), np.array(roll)
    pre = slice(push_tick - rate, push_tick)
    vy_dev = vy_a[push_tick:] - vy_a[pre].mean()
    roll_dev = roll_a[push_tick:] - roll_a[pre].mean()
    vy_rec = _recovery(vy_dev, vy_band, dt)
    roll_rec = _recovery(roll_dev, roll_band, dt)
    return PushResult(
        force_n=force_n,
        direction=direction,
        duration_s=duration_s,
        speed=speed,
        push_phase=push_phase,
        fell=False,
        fall_reason=None,
        recovery_s=max(vy_rec, roll_rec),
        vy_recovery_s=vy_rec,
        roll_recovery_s=roll_rec,
        peak_vy_dev=float(np.abs(vy_dev).max()),
        peak_roll_dev=float(np.abs(roll_dev).max()),
        pre_vy_envelope=float(np.abs(vy_a[pre] - vy_a[pre].mean()).max()),
        pre_roll_envelope=float(np.abs(roll_a[pre] - roll_a[pre].mean()).max()),
        vy_band=vy_band,
        roll_band=roll_band,
    )


def _result(force_n: float, direction: int, duration_s: float, speed: float, phase: float, reason: str,
            vy_band: float, roll_band: float) -> PushResult:
    inf = math.inf
    return PushResult(force_n, direction, duration_s, speed, phase, True, reason, inf, inf, inf, inf, inf,
                      inf, inf, vy_band, roll_band)


def push_recovery_suite(
    force_n: float = 60.0,
    duration_s: float = 0.1,
    speeds: tuple[float, ...] = (0.0, 0.3),
    phases: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75),
    **kwargs: object,
) -> list[PushResult]:
    """The push test in both directions at every speed and push phase."""
    return [
        push_recovery_test(force_n, d, speed=v, duration_s=duration_s, push_phase=p, **kwargs)  # type: ignore[arg-type]
        for v in speeds
        for d in (1, -1)
        for p in phases
    ]
