"""Push trials of the trot expert: trot, shove the base sideways at a chosen gait phase, keep watching.

The robot trots under a constant command (in place or walking forward, ramping up over the first
0.5 s), is pushed along its left or right at the base centre of mass when the expert's clock
reaches ``push_phase`` after ``settle_s``, and is simulated for ``observe_s`` more. The trial's
episode is what :func:`oscdata.analysis.push.push_recovery` measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ConfigError
from ..layout import Episode
from .quadruped import QuadrupedSim, QuadrupedSimConfig, TickState
from .quadruped_rollout import PushForce, rollout
from .trot_expert import ExpertController, TrotExpert, TrotExpertConfig


@dataclass(frozen=True)
class PushTrial:
    """One push: ``force_n`` along the robot's left (``direction=1``) or right (``-1``) for
    ``duration_s``, at gait phase ``push_phase`` once ``settle_s`` have passed, while trotting at
    forward ``speed`` (m/s); then ``observe_s`` of watching."""

    force_n: float = 60.0
    direction: int = 1
    speed: float = 0.0
    duration_s: float = 0.1
    push_phase: float = 0.0
    settle_s: float = 3.0
    observe_s: float = 3.0

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ConfigError("push direction", self.direction, "1 (left) or -1 (right)")
        if self.settle_s < 1.5:
            raise ConfigError("settle_s", self.settle_s, ">= 1.5 s (one second of baseline after ramping up)")
        if not self.observe_s > 0:
            raise ConfigError("observe_s", self.observe_s, "> 0 s")


class _PhasePush:
    """The trial's push: the first tick after the settling time at which the expert's clock reaches the phase."""

    def __init__(self, trial: PushTrial, expert: TrotExpert, settle_ticks: int) -> None:
        self.trial, self.expert, self.settle = trial, expert, settle_ticks
        self.step_phase = expert.dt / expert.config.period_s
        self.tick: int | None = None

    def __call__(self, tick: int, state: TickState) -> PushForce | None:
        t = self.trial
        if self.tick is not None or tick < self.settle:
            return None
        if (self.expert.phase - t.push_phase) % 1.0 >= self.step_phase - 1e-12:
            return None
        _, _, yaw = state.rpy()
        self.tick = tick
        # the robot's left in the world, horizontal
        f = t.force_n * t.direction
        return (-math.sin(yaw) * f, math.cos(yaw) * f, 0.0), t.duration_s


def simulate_push_trial(trial: PushTrial, sim_config: QuadrupedSimConfig | None = None,
                        expert_config: TrotExpertConfig | None = None) -> tuple[Episode, int | None]:
    """Run the trial; returns its episode (it ends early on a fall, with ``meta['fell']``) and the
    tick the push started at (None if the robot fell before it)."""
    sim = QuadrupedSim(sim_config)
    rate = sim.config.rate_hz
    try:
        expert = TrotExpert(expert_config, rate)
        expert.reset(sim.sense())
        settle, observe, ramp = round(trial.settle_s * rate), round(trial.observe_s * rate), round(0.5 * rate)
        push = _PhasePush(trial, expert, settle)
        # the push comes within one gait period after the settling time
        ticks = settle + math.ceil(expert.config.period_s * rate) + 1 + observe
        commands = [(trial.speed * min(1.0, k / ramp), 0.0, 0.0) for k in range(ticks)]
        run = rollout(sim, ExpertController(expert), ticks, commands, pushes=push,
                      stop=lambda k: push.tick is not None and k >= push.tick + observe)
    finally:
        sim.close()
    meta = {"fell": run.fell, "fall_tick": run.fall_tick, "fall_reason": run.fall_reason, "push_tick": push.tick,
            "trial": {"force_n": trial.force_n, "direction": trial.direction, "speed": trial.speed,
                      "duration_s": trial.duration_s, "push_phase": trial.push_phase}}
    return run.episode(task="push-recovery trial of the trot expert", meta=meta), push.tick
