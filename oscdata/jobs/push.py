"""The trot expert's push-recovery suite: push trials simulated (:mod:`oscdata.sim.quadruped_push`) and
measured (:mod:`oscdata.analysis.push`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..analysis.push import PushRecovery, push_recovery
from ..sim.quadruped import QuadrupedSimConfig
from ..sim.quadruped_push import PushTrial, simulate_push_trial
from ..sim.trot_expert import TrotExpertConfig


@dataclass(frozen=True)
class PushResult(PushRecovery):
    """A trial's settings and outcome: the fall, and the recovery measures (infinite after a fall)."""

    force_n: float = 0.0
    direction: int = 1
    duration_s: float = 0.0
    speed: float = 0.0
    push_phase: float = 0.0
    fell: bool = False
    fall_reason: str | None = None

    @classmethod
    def of(cls, trial: PushTrial, recovery: PushRecovery | None, fall_reason: str | None,
           vy_band: float, roll_band: float) -> PushResult:
        """The result of ``trial``: measured by ``recovery``, or a fall (``recovery`` None)."""
        settings = {"force_n": trial.force_n, "direction": trial.direction, "duration_s": trial.duration_s,
                    "speed": trial.speed, "push_phase": trial.push_phase}
        if recovery is None:
            inf = math.inf
            return cls(inf, inf, inf, inf, inf, inf, inf, vy_band, roll_band, **settings, fell=True,
                       fall_reason=fall_reason)
        return cls(**asdict(recovery), **settings)


def push_recovery_test(trial: PushTrial | None = None, *, vy_band: float = 0.1, roll_band: float = 0.1,
                       sim_config: QuadrupedSimConfig | None = None,
                       expert_config: TrotExpertConfig | None = None) -> PushResult:
    """Simulate one push trial of the expert and measure its recovery."""
    trial = trial or PushTrial()
    episode, push_tick = simulate_push_trial(trial, sim_config, expert_config)
    if episode.meta["fell"] or push_tick is None:
        return PushResult.of(trial, None, str(episode.meta["fall_reason"]), vy_band, roll_band)
    return PushResult.of(trial, push_recovery(episode, push_tick, vy_band=vy_band, roll_band=roll_band), None,
                         vy_band, roll_band)


def push_recovery_suite(trial: PushTrial | None = None, speeds: tuple[float, ...] = (0.0, 0.3),
                        phases: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75), **kwargs: object) -> list[PushResult]:
    """The push trial in both directions at every speed and push phase (other settings from ``trial``)."""
    base = trial or PushTrial()
    return [push_recovery_test(replace(base, direction=d, speed=v, push_phase=p), **kwargs)  # type: ignore[arg-type]
            for v in speeds for d in (1, -1) for p in phases]
