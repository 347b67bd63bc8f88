"""Reach generation throughput against bare robosuite stepping of the same controller.

Bare: robosuite's ``env.step`` on the same task and OSC_POSITION controller with random
actions (a reset every 100 steps). Generation: ``generate_fn(n_trajectories)`` — by default the
whole dataset generation on the same warm env: expert rollouts, state assembly, MCAP and LeRobot
writing, content hash, quality metrics and manifest (``--no-write`` leaves the writing out); it
returns the number of ticks produced, and its control steps are ticks minus one reset state per
trajectory. Both run warm, alternating, in one process; the medians of the repeats are compared.

    python benchmarks/bench_reach.py --trajectories 40 --bare-steps 1200 --repeats 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from oscdata.io.dataset import DatasetBuilder
from oscdata.layout import ARM
from oscdata.sim.arm import ReachEnv
from oscdata.sim.reach_rollout import iter_reach_episodes, reach_quality


def bare_steps_per_s(env: ReachEnv, steps: int, seed: int = 0) -> float:
    """Control steps per second of robosuite's own ``step`` with random normalised actions."""
    rng = np.random.default_rng(seed)
    task = env._task  # the robosuite environment itself, below our state reading
    action = np.zeros(task.action_dim)
    t0 = time.perf_counter()
    for k in range(steps):
        if k % 100 == 0:
            env.reset(rng)
        action[:3] = rng.uniform(-0.5, 0.5, 3)
        task.step(action)
    return steps / (time.perf_counter() - t0)


def default_generate_fn(env: ReachEnv, seed: int = 0, write: bool = True) -> Callable[[int], int]:
    """Generation as ``osc generate reach`` runs it (with ``write``, into a temporary dataset): ticks produced."""
    offset = [0]

    def generate(n: int) -> int:
        start = offset[0]
        offset[0] += n
        episodes = iter_reach_episodes(env, seed, range(start, start + n))
        if not write:
            return sum(len(ep) for ep in episodes)
        with tempfile.TemporaryDirectory(prefix="bench-reach-") as tmp:
            builder = DatasetBuilder(Path(tmp) / "reach", ARM, generator={"name": "bench", "config": {}},
                                     seeds={"dataset": seed}, robot_model={"file": "robosuite/panda", "sha256": None})
            ticks = 0
            for i, ep in enumerate(episodes):
                builder.add_episode(i, ep)
                ticks += len(ep)
            builder.commit(quality=reach_quality)
        return ticks

    return generate


def run(
    n_trajectories: int = 40,
    bare_steps: int = 1200,
    repeats: int = 2,
    generate_fn: Callable[[int], int] | None = None,
    env: ReachEnv | None = None,
    write: bool = True,
) -> dict[str, object]:
    """Measure both and return a JSON-able summary."""
    env = env or ReachEnv()
    gen = generate_fn or default_generate_fn(env, write=write)
    env.reset(0)
    for _ in range(60):  # numba compilation and caches
        env.step(np.zeros(3))
    gen(2)
    bare, steps_gen, ticks_gen = [], [], []
    for r in range(repeats):
        bare.append(bare_steps_per_s(env, bare_steps, seed=r))
        t0 = time.perf_counter()
        ticks = gen(n_trajectories)
        dt = time.perf_counter() - t0
        steps_gen.append((ticks - n_trajectories) / dt)
        ticks_gen.append(ticks / dt)
    b = statistics.median(bare)
    g = statistics.median(steps_gen)
    return {
        "bare_steps_per_s": b,
        "generation_steps_per_s": g,
        "generation_ticks_per_s": statistics.median(ticks_gen),
        "ratio": g / b,
        "bare_ms_per_step": 1e3 / b,
        "generation_ms_per_step": 1e3 / g,
        "repeats": {"bare": bare, "generation": steps_gen},
        "n_trajectories": n_trajectories,
        "bare_steps": bare_steps,
        "includes_writing": write and generate_fn is None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--bare-steps", type=int, default=1200)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--json", help="also write the summary to this file")
    ap.add_argument("--no-write", action="store_true", help="time the simulation without writing the dataset")
    args = ap.parse_args()
    out = run(args.trajectories, args.bare_steps, args.repeats, write=not args.no_write)
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
