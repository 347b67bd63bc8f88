"""Trot episodes of the A1 expert as QUADRUPED-layout :class:`~oscdata.layout.Episode` objects.

Each episode is independent: a fresh pybullet client, its own seed derived from
``(dataset seed, episode index)`` with :class:`numpy.random.SeedSequence`, so a dataset split into
any number of shards by episode index holds exactly the same episodes, and an interrupted run can
resume by skipping the indices already written. A fall ends an episode early and is recorded in
``episode.meta``.
"""

from __future__ import annotations

import math
from collections.abc import Container, Iterator
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import OscError
from ..layout import QUADRUPED, Episode
from ..progress import Progress
from .commands import CommandConfig, command_schedule
from .quadruped import QuadrupedSim, QuadrupedSimConfig
from .quadruped_rollout import WorldPushes, rollout
from .trot_expert import ExpertController, TrotExpert, TrotExpertConfig


@dataclass(frozen=True)
class PushScheduleConfig:
    """Random lateral/longitudinal pushes during dataset episodes (off unless ``rate_per_min > 0``)."""

    rate_per_min: float = 0.0
    force_n: tuple[float, float] = (20.0, 60.0)
    duration_s: float = 0.1
    #: No push in the first ``min_gap_s`` seconds, nor within ``min_gap_s`` of the previous one.
    min_gap_s: float = 2.0

    def __post_init__(self) -> None:
        if self.rate_per_min < 0:
            raise OscError(f"push rate_per_min must be >= 0, got {self.rate_per_min}")
        if not 0 <= self.force_n[0] <= self.force_n[1]:
            raise OscError(f"push force_n must be (low, high) with 0 <= low <= high, got {self.force_n}")
        if self.duration_s < 0 or self.min_gap_s < 0:
            raise OscError("push duration_s and min_gap_s must be >= 0")


@dataclass(frozen=True)
class TrotConfig:
    """Everything that determines a trot dataset besides its seed and size."""

    episode_s: float = 60.0
    #: Trotting in place before tick 0 (not logged), so episodes start in a settled gait.
    warmup_s: float = 1.0
    #: Randomise the initial heading (uniform); otherwise every episode starts facing +x.
    random_heading: bool = True
    sim: QuadrupedSimConfig = field(default_factory=QuadrupedSimConfig)
    expert: TrotExpertConfig = field(default_factory=TrotExpertConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    pushes: PushScheduleConfig = field(default_factory=PushScheduleConfig)

    def __post_init__(self) -> None:
        if not self.episode_s > 0:
            raise OscError(f"episode_s must be positive, got {self.episode_s}")
        if self.warmup_s < 0:
            raise OscError(f"warmup_s must be >= 0, got {self.warmup_s}")
        if self.sim.rate_hz != QUADRUPED.rate_hz:
            raise OscError(f"the quadruped layout logs at {QUADRUPED.rate_hz} Hz, sim rate is {self.sim.rate_hz}")

    @property
    def episode_ticks(self) -> int:
        """Ticks in a full-length episode."""
        return round(self.episode_s * self.sim.rate_hz)

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (for manifests and dataset cards)."""

        def plain(v: object) -> object:
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            if isinstance(v, tuple | list):
                return [plain(x) for x in v]
            return v

        return plain(asdict(self))  # type: ignore[return-value]


@dataclass(frozen=True)
class EpisodePlan:
    """One episode of a dataset: its index, derived seed and length in ticks."""

    index: int
    seed: int
    ticks: int


def episode_seed(dataset_seed: int, index: int) -> int:
    """The seed of episode ``index`` of a dataset seeded ``dataset_seed`` (a 32-bit integer)."""
    if dataset_seed < 0 or index < 0:
        raise OscError(f"dataset seed and episode index must be >= 0, got {dataset_seed} and {index}")
    return int(np.random.SeedSequence(dataset_seed, spawn_key=(index,)).generate_state(1)[0])


def plan_episodes(minutes: float, dataset_seed: int, config: TrotConfig | None = None) -> list[EpisodePlan]:
    """Episodes covering ``minutes`` of data: full-length episodes, the last one shorter if needed."""
    cfg = config or TrotConfig()
    if not minutes > 0:
        raise OscError(f"dataset length must be positive, got {minutes} min")
    total = round(minutes * 60.0 * cfg.sim.rate_hz)
    per = cfg.episode_ticks
    plans = []
    for index, start in enumerate(range(0, total, per)):
        plans.append(EpisodePlan(index, episode_seed(dataset_seed, index), min(per, total - start)))
    return plans


def shard_plans(plans: list[EpisodePlan], shard: int, num_shards: int) -> list[EpisodePlan]:
    """The episodes of shard ``shard`` of ``num_shards`` (every ``num_shards``-th by index)."""
    if num_shards < 1 or not 0 <= shard < num_shards:
        raise OscError(f"shard must be in [0, {num_shards}), got {shard} (num_shards {num_shards})")
    return [p for p in plans if p.index % num_shards == shard]


def _push_schedule(rng: np.random.Generator, ticks: int, rate_hz: int, cfg: PushScheduleConfig) -> list[tuple]:
    """(tick, (fx, fy, fz)) pushes, horizontal, random direction, a Poisson process with a dead time."""
    if cfg.rate_per_min <= 0:
        return []
    pushes = []
    gap = cfg.min_gap_s
    t = gap + rng.exponential(60.0 / cfg.rate_per_min)
    while t < ticks / rate_hz:
        mag = rng.uniform(*cfg.force_n)
        ang = rng.uniform(-math.pi, math.pi)
        pushes.append((round(t * rate_hz), (mag * math.cos(ang), mag * math.sin(ang), 0.0)))
        t += gap + rng.exponential(60.0 / cfg.rate_per_min)
    return pushes


def simulate_trot_episode(
    seed: int,
    ticks: int | None = None,
    config: TrotConfig | None = None,
    progress: Progress | None = None,
    index: int | None = None,
) -> Episode:
    """Simulate one trot episode of ``ticks`` control ticks (default: a full ``episode_s``).

    ``seed`` draws the command schedule, the pushes and the initial heading. ``progress`` (if
    given) is called with the number of ticks simulated since its previous call. A fall ends the
    episode at the tick that shows it (that tick is not logged); ``meta`` records ``fell``,
    ``fall_tick`` and ``fall_reason``, the seed and index, the torque clipping count, command
    segments and pushes.
    """
    cfg = config or TrotConfig()
    n = cfg.episode_ticks if ticks is None else int(ticks)
    if n <= 0:
        raise OscError(f"episode length must be positive, got {n} ticks")
    rate = cfg.sim.rate_hz
    rng = np.random.default_rng(seed)
    heading = float(rng.uniform(-math.pi, math.pi)) if cfg.random_heading else 0.0
    schedule = command_schedule(n, rate, rng, cfg.commands)
    pushes = _push_schedule(rng, n, rate, cfg.pushes)

    sim = QuadrupedSim(cfg.sim)
    try:
        sim.reset(base_yaw=heading)
        expert = TrotExpert(cfg.expert, rate)
        expert.reset(sim.sense())
        warm = round(cfg.warmup_s * rate)
        rollout(sim, ExpertController(expert), warm, [(0.0, 0.0, 0.0)] * warm, record=False)
        run = rollout(sim, ExpertController(expert, schedule.swing_height.tolist()), n, schedule.twist.tolist(),
                      pushes=WorldPushes({t: (f, cfg.pushes.duration_s) for t, f in pushes}), progress=progress)
    finally:
        sim.close()
    length = run.ticks
    meta: dict[str, object] = {
        "seed": int(seed),
        "index": index,
        "requested_ticks": n,
        "fell": run.fell,
        "fall_tick": run.fall_tick,
        "fall_reason": run.fall_reason,
        "clipped_ticks": int(run.clipped_ticks),
        "max_torque_ratio": run.peak_torque_ratio or 0.0,
        "initial_heading": heading,
        "command_segments": [
            {"tick": t, "twist": list(target)}
            for t, target in zip(schedule.segment_starts, schedule.targets, strict=True)
            if t < length
        ],
        "pushes": [{"tick": t, "force": list(f), "duration_s": cfg.pushes.duration_s} for t, f in pushes if t < length],
    }
    return run.episode(meta=meta)


def generate_episodes(
    plans: list[EpisodePlan],
    config: TrotConfig | None = None,
    progress: Progress | None = None,
    skip: Container[int] = (),
) -> Iterator[tuple[EpisodePlan, Episode]]:
    """Simulate the planned episodes in order, skipping indices in ``skip`` (already written)."""
    for plan in plans:
        if plan.index in skip:
            continue
        yield plan, simulate_trot_episode(plan.seed, plan.ticks, config, progress, plan.index)


def generate_shard(
    minutes: float,
    dataset_seed: int,
    shard: int = 0,
    num_shards: int = 1,
    config: TrotConfig | None = None,
    progress: Progress | None = None,
    skip: Container[int] = (),
) -> Iterator[tuple[EpisodePlan, Episode]]:
    """The episodes of one shard of a ``minutes``-long dataset, as ``(plan, episode)`` pairs."""
    plans = shard_plans(plan_episodes(minutes, dataset_seed, config), shard, num_shards)
    yield from generate_episodes(plans, config, progress, skip)
