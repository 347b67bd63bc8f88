"""Dataset generation jobs: simulate episodes (in parallel, resumably) into a dataset directory.

Progress comes as two callbacks: ``progress`` for the simulation (ticks for the trot, episodes
for the reach, including those a resumed build already has) and ``write_progress`` for the final
commit (frames written to LeRobot and hashed).
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import queue
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import pybullet_data

from ..analysis.quality import reach_quality, trot_quality
from ..errors import OscError
from ..io.dataset import DatasetBuilder, parse_formats
from ..io.hashing import file_sha256
from ..layout import ARM, QUADRUPED, Episode
from ..progress import Progress


def _plain(v: Any) -> Any:
    """Dataclass configs as JSON-able plain data."""
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    return v


def _robot_model(path: str, label: str) -> dict[str, Any]:
    return {"file": label, "sha256": file_sha256(path)}


def _check_workers(workers: int) -> int:
    if workers < 1:
        raise OscError(f"--workers must be at least 1, got {workers}")
    return min(workers, os.cpu_count() or 1) if workers > 1 else 1


def generate_reach_dataset(
    out: str | Path,
    *,
    trajectories: int = 2000,
    seed: int = 0,
    workers: int = 1,
    formats: str | tuple[str, ...] = ("mcap", "lerobot"),
    overwrite: bool = False,
    progress: Progress | None = None,
    write_progress: Progress | None = None,
) -> Path:
    """Generate the Panda reach dataset: ``trajectories`` expert reaches in robosuite at 20 Hz."""
    # robosuite loads here, not at import, so the rest of the toolkit starts fast
    from ..sim.arm_config import ReachConfig
    from ..sim.arm_ik import import_robosuite_quietly
    from ..sim.reach_expert import ExpertConfig
    from ..sim.reach_rollout import MAX_TICKS, RolloutConfig, generate_reach_episodes

    if trajectories < 1:
        raise OscError(f"--trajectories must be at least 1, got {trajectories}")
    env_cfg, expert_cfg, rollout_cfg = ReachConfig(), ExpertConfig(), RolloutConfig()
    config = {"trajectories": trajectories, "max_ticks": MAX_TICKS, "env": _plain(env_cfg),
              "expert": _plain(expert_cfg), "rollout": _plain(rollout_cfg)}
    import_robosuite_quietly()
    import robosuite

    panda_xml = Path(robosuite.__file__).parent / "models/assets/robots/panda/robot.xml"
    builder = DatasetBuilder(out, ARM, generator={"name": "osc generate reach", "config": config},
                             seeds={"dataset": seed}, robot_model=_robot_model(str(panda_xml), "robosuite/panda"),
                             formats=parse_formats(formats), overwrite=overwrite)
    todo = [i for i in range(trajectories) if i not in builder.completed()]
    if progress and len(todo) < trajectories:
        progress(trajectories - len(todo))

    gen = generate_reach_episodes(trajectories, seed, workers=_check_workers(workers), env_config=env_cfg,
                                  expert_config=expert_cfg, rollout=rollout_cfg, indices=todo)
    for index, ep in zip(todo, gen, strict=True):
        builder.add_episode(index, ep)
        if progress:
            progress(1)
    return builder.commit(quality=reach_quality, progress=write_progress)


class _TrotWorker:
    """Per-process state of the trot pool: the config and where tick counts go."""

    config: Any = None
    on_ticks: Callable[[int], None] | None = None


def _init_trot_worker(config: Any, ticks: Any) -> None:
    _TrotWorker.config = config
    _TrotWorker.on_ticks = ticks if callable(ticks) else ticks.put


def _trot_episode(plan: Any, path: str) -> Episode:
    """Simulate one planned episode and write its MCAP file (in a worker process, or in this one)."""
    from ..io.mcap import write_episode
    from ..sim.trot_rollout import simulate_trot_episode

    ep = simulate_trot_episode(plan.seed, plan.ticks, _TrotWorker.config, _TrotWorker.on_ticks, plan.index)
    write_episode(path, ep)
    return ep


def _parallel(todo: list[Any], paths: list[str], workers: int, config: Any,
              on_ticks: Callable[[int], None]) -> Iterator[tuple[Any, Episode]]:
    """Run ``_trot_episode`` over ``todo`` on ``workers`` processes, yielding as episodes finish."""
    if workers == 1:
        _init_trot_worker(config, on_ticks)
        for plan, path in zip(todo, paths, strict=True):
            yield plan, _trot_episode(plan, path)
        return
    # spawn: the parent may hold threads (torch, pyarrow) that fork would copy in a broken state
    ctx = multiprocessing.get_context("spawn")
    ticks = ctx.Queue()
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_trot_worker,
                             initargs=(config, ticks)) as pool:
        pending: dict[Future[Episode], Any] = {pool.submit(_trot_episode, plan, path): plan
                                               for plan, path in zip(todo, paths, strict=True)}
        try:
            while pending:
                done, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                while True:
                    try:
                        on_ticks(ticks.get_nowait())
                    except queue.Empty:
                        break
                for fut in done:
                    yield pending.pop(fut), fut.result()
        finally:
            for fut in pending:
                fut.cancel()


def generate_trot_dataset(
    out: str | Path,
    *,
    minutes: float = 30.0,
    seed: int = 0,
    workers: int = 2,
    formats: str | tuple[str, ...] = ("mcap", "lerobot"),
    overwrite: bool = False,
    progress: Progress | None = None,
    write_progress: Progress | None = None,
) -> Path:
    """Generate the A1 trot dataset: ``minutes`` of trotting at 400 Hz under random twist commands."""
    from ..sim.trot_rollout import TrotConfig, plan_episodes

    cfg = TrotConfig()
    plans = plan_episodes(minutes, seed, cfg)
    config = {"minutes": minutes, **_plain(cfg)}
    builder = DatasetBuilder(out, QUADRUPED, generator={"name": "osc generate trot", "config": config},
                             seeds={"dataset": seed, "episodes": [p.seed for p in plans]},
                             robot_model=_robot_model(a1_urdf(), "pybullet_data/a1/a1.urdf"),
                             formats=parse_formats(formats), overwrite=overwrite)
    todo = [p for p in plans if p.index not in builder.completed()]
    if progress and len(todo) < len(plans):
        progress(sum(p.ticks for p in plans if p.index in builder.completed()))

    def on_ticks(n: int) -> None:
        if progress:
            progress(n)

    paths = [str(builder.episode_path(p.index)) for p in todo]
    for plan, ep in _parallel(todo, paths, _check_workers(workers), cfg, on_ticks):
        builder.add_episode(plan.index, ep, written=True)
    return builder.commit(quality=trot_quality, progress=write_progress)


def a1_urdf() -> str:
    """Path of the A1 URDF shipped in pybullet_data."""
    return os.path.join(pybullet_data.getDataPath(), "a1", "a1.urdf")
