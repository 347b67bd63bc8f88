"""Open-loop latent reaching deployments: sampled reach tasks, the Panda simulated tracking each plan,
per-goal run logs and a summary.

The run log of a reach (:func:`oscdata.io.runlog.write_run`) holds the arm topics, the decoder
action on ``/action`` and ``/latent`` per planning step k = 0..T: μ and log σ² of the *measured*
state at tick k (encoded afterwards; open loop, they are not fed back), z as decoded (R(k)),
drive dimensions [0, 1] with their values, the Eq. 9 phase φ_k, stance counter 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.reaching import goal_distance, reach_goal_metrics, summarize
from ..control.reaching import DRIVE_DIMS, PlanFollower, ReachDeployConfig, ReachPlan, ReachPlanner
from ..errors import OscError
from ..io.runlog import LatentLog, RunRecord, write_run, write_run_set_summary
from ..layout import ARM, Episode
from ..model import LoadedModel
from ..progress import Progress
from ..sim.arm import JointReachEnv
from ..sim.arm_config import JointReachConfig
from ..sim.arm_rollout import rollout as arm_rollout

#: Spawn-key head of deployment seeds: ``SeedSequence(seed, spawn_key=(DEPLOY_STREAM, i))`` never
#: equals a dataset trajectory's ``SeedSequence(seed, spawn_key=(i,))``, so evaluation goals are not
#: the training goals.
DEPLOY_STREAM = 0xDE9


@dataclass(frozen=True)
class ReachTask:
    """One deployment: start joint angles and goal position (base frame)."""

    q_start: np.ndarray
    goal: np.ndarray
    index: int = 0


def deployment_seed(seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of deployment ``index`` under ``seed`` (disjoint from dataset trajectory seeds)."""
    if seed < 0 or index < 0:
        raise OscError(f"seeds and goal indices must be >= 0, got seed {seed}, index {index}")
    return np.random.SeedSequence(int(seed), spawn_key=(DEPLOY_STREAM, int(index)))


def sample_tasks(env: JointReachEnv, n: int, seed: int) -> list[ReachTask]:
    """``n`` random reaches: start configuration and goal drawn as the dataset draws them (env's regions)."""
    if n < 1:
        raise OscError(f"number of goals must be >= 1, got {n}")
    tasks = []
    for i in range(n):
        gen = np.random.default_rng(deployment_seed(seed, i))
        q0 = env.sample_start(gen)
        tasks.append(ReachTask(q0, env.sample_goal(gen), i))
    return tasks


def task_for_goal(env: JointReachEnv, goal: Sequence[float], seed: int) -> ReachTask:
    """A reach to ``goal`` (base frame, m) from a start configuration drawn with ``seed``."""
    g = np.asarray(goal, dtype=np.float64)
    if g.shape != (3,) or not np.isfinite(g).all():
        raise OscError(f"a goal is 3 finite coordinates x,y,z (m, robot base frame), got {list(goal)}")
    return ReachTask(env.sample_start(np.random.default_rng(deployment_seed(seed, 0))), g, 0)


@dataclass
class ReachRun:
    """A simulated deployment: the plan, the robot episode, the latent log and per-goal metrics."""

    plan: ReachPlan
    episode: Episode
    latent: LatentLog
    metrics: dict[str, Any]


def run_reach(env: JointReachEnv, planner: ReachPlanner, task: ReachTask) -> ReachRun:
    """Reset ``env`` to the task, plan from the measured start, track the targets open loop, measure."""
    c = planner.config
    env.reset_to(task.q_start, task.goal)
    plan = planner.plan(env.joint_pos, env.ee_pos, env.goal_pos)
    horizon = plan.horizon
    run = arm_rollout(env, PlanFollower(plan), horizon + c.settle_ticks + 1)
    state, speeds = run.state, run.speeds
    state["success"][:, 0] = (goal_distance(state["ee_pos"], plan.goal) < c.success_radius) & (
        speeds < env.config.success_speed)
    steps = slice(0, horizon + 1)
    mu, log_var = planner.encode(planner.state_rows(state["joint_pos"][steps], state["ee_pos"][steps],
                                                    state["goal_pos"][steps]))
    latent = LatentLog(mu=mu, log_var=log_var, z=plan.z, drive_dims=np.array(DRIVE_DIMS, dtype=np.int32),
                       drive_value=plan.z[:, list(DRIVE_DIMS)], phase=plan.phase,
                       stance_counter=np.zeros(horizon + 1, dtype=np.int32),
                       stamps_ns=np.arange(horizon + 1, dtype=np.int64) * ARM.period_ns)
    metrics = reach_goal_metrics(plan, state["joint_pos"], state["ee_pos"], speeds, index=task.index,
                                 settle_ticks=c.settle_ticks, success_radius=c.success_radius,
                                 velocity_limits=planner.velocity_limits, peak_speed_ratio=env.peak_speed_ratio,
                                 min_limit_margin=env.min_limit_margin, table_contacts=env.table_contacts)
    episode = Episode(ARM, run.data(plan.action), meta={"task": "open-loop latent reach (Eq. 9)",
                                                        "goal_index": task.index})
    return ReachRun(plan, episode, latent, metrics)


def _run_info(planner: ReachPlanner, run: ReachRun, env: JointReachEnv) -> RunRecord:
    p, loaded, env_config = run.plan, planner.loaded, env.config
    assert isinstance(env_config, JointReachConfig)
    return {
        "kind": "reach",
        "package_version": __version__,
        "model": {"id": loaded.model_id, "name": loaded.config.get("name"), "path": str(loaded.path),
                  "latent_dim": planner.latent_dim, "dataset": loaded.training["dataset"]},
        "drive": {"equation": "Eq. 9", "dims": list(DRIVE_DIMS),
                  "note": "with a latent larger than 2, Eq. 9 drives dimensions 0 and 1 and the others move "
                          "linearly from start to goal"},
        "config": asdict(planner.config),
        "controller": {"type": "JOINT_POSITION", "input_type": "absolute", "rate_hz": ARM.rate_hz,
                       "kp": env_config.joint_kp, "damping_ratio": env_config.joint_damping_ratio,
                       "ramp": env_config.joint_ramp},
        "decoder_action": {"mode": planner.config.action, "raw": p.action.tolist()},
        "z_start": {"mu": p.mu[0].tolist(), "log_var": p.log_var[0].tolist()},
        "z_goal": {"mu": p.mu[1].tolist(), "log_var": p.log_var[1].tolist()},
        "q_goal_ik": p.q_goal.tolist(),
        "decoded_joint_pos": p.decoded_q.tolist(),
        "commanded_joint_pos": p.commands.tolist(),
        "velocity_limits_rad_s": planner.velocity_limits.tolist(),
    }


def deploy_reach(loaded: LoadedModel, tasks: Sequence[ReachTask] | None = None, *, n_goals: int = 100,
                 goal: Sequence[float] | None = None, seed: int = 0, out: str | Path | None = None,
                 config: ReachDeployConfig | None = None, env_config: JointReachConfig | None = None,
                 env: JointReachEnv | None = None, progress: Progress | None = None) -> dict[str, Any]:
    """Deploy ``loaded`` open loop on reach tasks and return the summary metrics.

    The tasks are ``tasks`` if given, else ``goal`` from a seeded start, else ``n_goals`` random
    reaches under ``seed``. ``env_config`` configures the environment made when ``env`` is not
    given. With ``out``, one goal writes the run directory ``out`` itself; several write
    ``out/goal_NNN/`` each plus ``out/metrics.json`` with the summary and the per-goal list.
    ``progress(1)`` is called after each goal.
    """
    planner = ReachPlanner(loaded, config)
    own = env is None
    sim = JointReachEnv(env_config or JointReachConfig()) if own else env
    assert sim is not None
    extra = {"model_id": loaded.model_id, "latent_dim": planner.latent_dim, "seed": seed,
             "decoder_action": planner.config.action}
    out_dir = Path(out) if out is not None else None
    try:
        if tasks is None:
            tasks = [task_for_goal(sim, goal, seed)] if goal is not None else sample_tasks(sim, n_goals, seed)
        if not tasks:
            raise OscError("no reach tasks given")
        single = len(tasks) == 1
        per_goal = []
        for task in tasks:
            run = run_reach(sim, planner, task)
            per_goal.append(run.metrics)
            if out_dir is not None:
                metrics = summarize([run.metrics]) | extra if single else run.metrics
                rundir = out_dir if single else out_dir / f"goal_{task.index:03d}"
                write_run(rundir, run.episode, run.latent, metrics, _run_info(planner, run, sim) | {"seed": seed})
            if progress:
                progress(1)
    finally:
        if own:
            sim.close()
    summary = summarize(per_goal) | extra
    if out_dir is not None and not single:
        write_run_set_summary(out_dir, summary)
    return summary
