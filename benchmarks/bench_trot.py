"""Trot generation throughput against bare pybullet stepping of the same A1 (target ratio >= 0.7).

Bare: a replay of the per-physics-step joint torques recorded from a trot of the expert, so
pybullet does exactly the same physics (same contacts, bit-identical trajectory, checked) at the
same step and substeps, with per tick the same pybullet state reads (joint states, base pose and
twist, contact points) and no controller. Generation: :func:`generate_fn` -- the whole
``osc generate trot`` job in one process (warm-up, simulation, expert, state assembly, MCAP and
LeRobot writing, content hash, manifest); :func:`simulate_fn` times the simulation part alone. The
runs alternate in the same process, best
of ``--repeats``, timed by wall clock and by this process's CPU time (steadier when the machine is
shared). For reference it also times the A1
standing on pybullet's own position motors, whose constraint rows make each step far dearer.

Run: ``python benchmarks/bench_trot.py [--ticks 24000 --repeats 3]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pybullet as pb

from oscdata.jobs.generate import generate_trot_dataset
from oscdata.layout import QUADRUPED
from oscdata.sim.a1_model import MOTOR_JOINTS, STAND_JOINTS, TORQUE_LIMITS
from oscdata.sim.commands import command_schedule
from oscdata.sim.quadruped import QuadrupedSim, QuadrupedSimConfig
from oscdata.sim.trot_expert import TrotExpert
from oscdata.sim.trot_rollout import TrotConfig, simulate_trot_episode


def record_trot(ticks: int, config: TrotConfig | None = None, seed: int = 0) -> tuple[list[list[float]], tuple]:
    """Trot ``ticks`` ticks under random commands; the per-physics-step torques and the final base
    position."""
    cfg = config or TrotConfig()
    twist = command_schedule(ticks, cfg.sim.rate_hz, seed, cfg.commands).twist
    with QuadrupedSim(cfg.sim) as sim:
        sim.torque_log = []
        expert = TrotExpert(cfg.expert, cfg.sim.rate_hz)
        state = sim.sense()
        expert.reset(state)
        for k in range(ticks):
            sim.step(expert.act(state, twist[k]))
            state = sim.sense()
        return sim.torque_log, state.pos


def bare_fn(torques: list[list[float]], config: QuadrupedSimConfig | None = None) -> tuple[int, tuple]:
    """Replay per-step ``torques`` with the per-tick state reads; (ticks, final base position)."""
    with QuadrupedSim(config) as sim:
        cid, robot, plane = sim.client, sim.robot, sim.plane
        n = sim.config.substeps
        mode = pb.TORQUE_CONTROL
        for k in range(0, len(torques), n):
            for tau in torques[k : k + n]:
                pb.setJointMotorControlArray(robot, MOTOR_JOINTS, mode, forces=tau, physicsClientId=cid)
                pb.stepSimulation(physicsClientId=cid)
            pb.getJointStates(robot, MOTOR_JOINTS, physicsClientId=cid)
            pos, _ = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
            pb.getBaseVelocity(robot, physicsClientId=cid)
            pb.getContactPoints(robot, plane, physicsClientId=cid)
        return len(torques) // n, pos


def position_motor_fn(ticks: int, config: QuadrupedSimConfig | None = None) -> int:
    """The A1 standing on pybullet's position motors for ``ticks`` ticks, same reads (reference)."""
    with QuadrupedSim(config) as sim:
        cid, robot, plane = sim.client, sim.robot, sim.plane
        pb.setJointMotorControlArray(
            robot, MOTOR_JOINTS, pb.POSITION_CONTROL, targetPositions=list(STAND_JOINTS),
            forces=list(TORQUE_LIMITS), physicsClientId=cid,
        )  # fmt: skip
        for _ in range(ticks):
            for _ in range(sim.config.substeps):
                pb.stepSimulation(physicsClientId=cid)
            pb.getJointStates(robot, MOTOR_JOINTS, physicsClientId=cid)
            pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
            pb.getBaseVelocity(robot, physicsClientId=cid)
            pb.getContactPoints(robot, plane, physicsClientId=cid)
    return ticks


def simulate_fn(ticks: int, config: TrotConfig | None = None) -> int:
    """One trot episode of ``ticks`` ticks (no warm-up, no writing); returns the ticks produced."""
    cfg = config or TrotConfig(warmup_s=0.0)
    return len(simulate_trot_episode(seed=0, ticks=ticks, config=cfg))


def generate_fn(ticks: int) -> int:
    """The whole dataset generation (as ``osc generate trot --workers 1``) of ``ticks`` ticks; returns ticks."""
    with tempfile.TemporaryDirectory(prefix="bench-trot-") as tmp:
        out = generate_trot_dataset(Path(tmp) / "trot", minutes=ticks / (60 * QUADRUPED.rate_hz), workers=1)
        return int(json.loads((out / "manifest.json").read_text())["counts"]["frames"])


def _rates(fn: Callable[[], int]) -> tuple[float, float]:
    """Ticks per wall-clock second and per CPU second of this process."""
    w0, c0 = time.perf_counter(), time.process_time()
    done = fn()
    return done / (time.perf_counter() - w0), done / (time.process_time() - c0)


def bench(ticks: int = 24000, repeats: int = 3, generate: Callable[[int], int] = generate_fn) -> dict[str, float]:
    """Best-of-``repeats`` ticks/s of bare stepping and of ``generate`` and their ratio, per wall-clock
    second and per CPU second (the latter is steadier on a machine shared with other work)."""
    if repeats < 1 or ticks < 1:
        raise ValueError("ticks and repeats must be positive")
    torques, final = record_trot(ticks)
    replayed = bare_fn(torques)[1]
    if not np.array_equal(final, replayed):
        raise RuntimeError(f"torque replay diverged from the recorded trot: {final} vs {replayed}")
    bare = [0.0, 0.0]
    full = [0.0, 0.0]
    sim = [0.0, 0.0]
    for _ in range(repeats):
        for best, rates in ((bare, _rates(lambda: bare_fn(torques)[0])), (full, _rates(lambda: generate(ticks))),
                            (sim, _rates(lambda: simulate_fn(ticks)))):
            best[0], best[1] = max(best[0], rates[0]), max(best[1], rates[1])
    motors = _rates(lambda: position_motor_fn(ticks // 4))[0]
    return {
        "ticks": ticks,
        "bare_ticks_per_s": round(bare[0], 1),
        "generate_ticks_per_s": round(full[0], 1),
        "ratio": round(full[0] / bare[0], 3),
        "bare_ticks_per_cpu_s": round(bare[1], 1),
        "generate_ticks_per_cpu_s": round(full[1], 1),
        "ratio_cpu": round(full[1] / bare[1], 3),
        "simulate_only_ticks_per_s": round(sim[0], 1),
        "generate_realtime_factor": round(full[0] / QuadrupedSimConfig().rate_hz, 2),
        "position_motor_standing_ticks_per_s": round(motors, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--ticks", type=int, default=24000, help="control ticks per run (400 per simulated second)")
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each; the best counts")
    args = parser.parse_args()
    print(json.dumps(bench(args.ticks, args.repeats), indent=2))


if __name__ == "__main__":
    main()
