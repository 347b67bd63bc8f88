"""Reach episode generation: expert rollouts in the ARM layout, deterministic sharding, quality metrics.

Trajectory ``i`` of a dataset with seed ``s`` draws everything (start configuration, goal, expert
plan, noise) from ``numpy.random.SeedSequence(s, spawn_key=(i,))``, so any split of the indices over
any number of workers yields the same episodes. One environment is reused per worker; its reset is
deterministic whatever ran on it before.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..errors import OscError
from ..layout.arm import ARM
from ..layout.episode import Episode
from ..progress import Progress
from .arm import ReachEnv
from .arm_config import ReachConfig
from .arm_rollout import rollout as arm_rollout
from .reach_expert import ExpertConfig, ReachExpert

#: At most 5 s per episode at 20 Hz.
MAX_TICKS = 100


@dataclass(frozen=True)
class RolloutConfig:
    """Episode length and early-stop rule: stop once the arm has rested at the goal for ``hold_ticks``."""

    max_ticks: int = MAX_TICKS
    settle_radius: float = 0.005
    settle_speed: float = 0.01
    hold_ticks: int = 5

    def __post_init__(self) -> None:
        if not 1 <= self.max_ticks <= MAX_TICKS:
            raise OscError(f"max_ticks must be in 1..{MAX_TICKS}, got {self.max_ticks}")
        if self.hold_ticks < 1 or self.settle_radius <= 0 or self.settle_speed <= 0:
            raise OscError("hold_ticks must be >= 1 and the settle thresholds positive")


def trajectory_seed(dataset_seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of trajectory ``index`` in a dataset seeded with ``dataset_seed``."""
    if dataset_seed < 0 or index < 0:
        raise OscError(f"seeds and trajectory indices must be >= 0, got seed {dataset_seed}, index {index}")
    return np.random.SeedSequence(int(dataset_seed), spawn_key=(int(index),))


def shard_indices(n_trajectories: int, n_shards: int, shard: int) -> range:
    """Contiguous block of trajectory indices for ``shard`` of ``n_shards`` (sizes differ by at most one)."""
    if n_shards < 1 or not 0 <= shard < n_shards or n_trajectories < 0:
        raise OscError(f"bad shard {shard} of {n_shards} for {n_trajectories} trajectories")
    base, extra = divmod(n_trajectories, n_shards)
    start = shard * base + min(shard, extra)
    return range(start, start + base + (shard < extra))


def _as_generator(rng: np.random.Generator | np.random.SeedSequence | int) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


class _ExpertUntilSettled:
    """The reach expert as an :class:`~oscdata.sim.arm_rollout.ArmController`, stopping once the arm has
    rested at the goal for ``hold_ticks`` after the planned motion."""

    def __init__(self, env: ReachEnv, expert: ReachExpert, goal: np.ndarray, rollout: RolloutConfig) -> None:
        self.env, self.expert, self.goal, self.cfg = env, expert, goal, rollout
        self.held = 0

    def act(self, tick: int, state: dict[str, np.ndarray], speed: float) -> tuple[np.ndarray, bool]:
        c = self.cfg
        err = float(np.linalg.norm(state["ee_pos"][tick] - self.goal))
        settled = tick >= self.expert.duration_ticks and err < c.settle_radius and speed < c.settle_speed
        self.held = self.held + 1 if settled else 0
        return self.expert.act(tick, self.env.setpoint), self.held >= c.hold_ticks


def simulate_reach_episode(
    env: ReachEnv,
    rng: np.random.Generator | np.random.SeedSequence | int,
    expert_config: ExpertConfig | None = None,
    rollout: RolloutConfig | None = None,
    meta: dict[str, object] | None = None,
) -> Episode:
    """One expert reach on ``env`` as an ARM-layout episode.

    Tick ``k`` holds the state after ``k`` control steps and the expert's action at that state;
    the last tick's action is the expert's answer to the final state (not executed). ``meta`` gets
    ``success`` (within the success radius and slower than the success speed at the last tick),
    ``final_error_m``, ``final_speed_mps``, ``path_length_ratio`` (grip-site path length over the
    start–goal distance), ``goal``, ``start_qpos``, ``ticks``, ``table_contacts`` and the plan,
    plus whatever ``meta`` passes in.
    """
    gen = _as_generator(rng)
    roll = rollout or RolloutConfig()
    env.reset(gen)
    expert = ReachExpert(expert_config, action_scale=env.config.action_scale, dt=ARM.dt, max_ticks=roll.max_ticks)
    start = env.ee_pos
    goal = env.goal_pos
    start_q = env.joint_pos
    expert.plan(start, goal, gen)
    run = arm_rollout(env, _ExpertUntilSettled(env, expert, goal, roll), roll.max_ticks)
    data = run.data()
    length = run.ticks
    speed = float(run.speeds[length - 1])
    ee = data["ee_pos"]
    dist = float(np.linalg.norm(goal - start))
    path = float(np.linalg.norm(np.diff(ee, axis=0), axis=1).sum())
    final_error = float(np.linalg.norm(ee[-1] - goal))
    info: dict[str, object] = {
        "success": bool(final_error < env.config.success_radius and speed < env.config.success_speed),
        "final_error_m": final_error,
        "final_speed_mps": speed,
        "path_length_ratio": path / dist if dist > 0 else 1.0,
        "straight_distance_m": dist,
        "goal": [float(v) for v in goal],
        "start_qpos": [float(v) for v in start_q],
        "ticks": length,
        "planned_duration_s": expert.duration,
        "table_contacts": env.table_contacts,
    }
    info.update(meta or {})
    return Episode(ARM, data, meta=info)


def iter_reach_episodes(
    env: ReachEnv,
    dataset_seed: int,
    indices: Iterable[int],
    expert_config: ExpertConfig | None = None,
    rollout: RolloutConfig | None = None,
) -> Iterator[Episode]:
    """Episodes for the given trajectory indices on one environment, in the order given."""
    for i in indices:
        yield simulate_reach_episode(
            env,
            trajectory_seed(dataset_seed, i),
            expert_config,
            rollout,
            meta={"seed": int(dataset_seed), "trajectory_index": int(i)},
        )


# -- multi-process generation ------------------------------------------------------------------


class _Worker:
    """Per-process state of a generation pool: one environment, reused for every episode."""

    env: ReachEnv | None = None
    expert: ExpertConfig | None = None
    rollout: RolloutConfig | None = None


def _init_worker(env_config: ReachConfig, expert_config: ExpertConfig | None, rollout: RolloutConfig | None) -> None:
    _Worker.env = ReachEnv(env_config)
    _Worker.expert = expert_config
    _Worker.rollout = rollout


def _run_index(args: tuple[int, int]) -> Episode:
    seed, index = args
    if _Worker.env is None:
        raise OscError("generation worker was not initialised")
    return next(iter_reach_episodes(_Worker.env, seed, [index], _Worker.expert, _Worker.rollout))


def generate_reach_episodes(
    n_trajectories: int,
    seed: int = 0,
    *,
    workers: int = 1,
    env_config: ReachConfig | None = None,
    expert_config: ExpertConfig | None = None,
    rollout: RolloutConfig | None = None,
    indices: Sequence[int] | None = None,
    progress: Progress | None = None,
    env: ReachEnv | None = None,
) -> Iterator[Episode]:
    """Yield the dataset's episodes in trajectory-index order, computed on ``workers`` processes.

    ``indices`` selects a subset (default ``range(n_trajectories)``); ``progress(1)`` is
    called after each episode. With ``workers == 1`` the episodes run in this process (on ``env``
    if given). The episodes are identical for any worker count. Worker processes are spawned, so a
    calling script needs the usual ``if __name__ == "__main__":`` guard.
    """
    if n_trajectories < 0:
        raise OscError(f"number of trajectories must be >= 0, got {n_trajectories}")
    if workers < 1:
        raise OscError(f"workers must be >= 1, got {workers}")
    todo = list(range(n_trajectories)) if indices is None else [int(i) for i in indices]
    total = len(todo)
    cfg = env_config or ReachConfig()
    if workers == 1 or total <= 1:
        own = env or ReachEnv(cfg)
        try:
            for ep in iter_reach_episodes(own, seed, todo, expert_config, rollout):
                if progress:
                    progress(1)
                yield ep
        finally:
            if env is None:
                own.close()
        return
    # spawn: the parent may hold threads (torch, pyarrow) that fork would copy in a broken state
    ctx = multiprocessing.get_context("spawn")
    chunk = max(1, min(16, total // (4 * workers)))
    pool = ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_init_worker, initargs=(cfg, expert_config, rollout)
    )
    try:
        for ep in pool.map(_run_index, [(seed, i) for i in todo], chunksize=chunk):
            if progress:
                progress(1)
            yield ep
    finally:
        # a consumer that stops early must not wait for the rest of the dataset
        pool.shutdown(wait=True, cancel_futures=True)
