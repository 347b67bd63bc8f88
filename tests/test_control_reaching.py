"""Open-loop Eq. 9 reaching: the joint-position environment, the planner and a short deployment end to end."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import typer
from oscdata.cli import deploy_reach
from typer.testing import CliRunner

from oscdata.control.reaching import DRIVE_DIMS, ReachDeployConfig, ReachPlanner
from oscdata.drive.reaching import reaching_drive
from oscdata.errors import OscError
from oscdata.io.runlog import read_run
from oscdata.jobs.reach import deploy_reach as deploy
from oscdata.jobs.reach import deployment_seed, run_reach, sample_tasks, task_for_goal
from oscdata.layout import ARM
from oscdata.model import LoadedModel, Trainer, load, preset
from oscdata.sim.arm import JointReachEnv
from oscdata.sim.arm_config import PANDA_VELOCITY_LIMITS
from oscdata.sim.arm_ik import forward_kinematics
from oscdata.sim.reach_rollout import iter_reach_episodes, trajectory_seed
from oscdata.windows import build_store
from oscdata.windows import preset as window_preset

TRAIN_EPISODES = 24


@pytest.fixture(scope="module")
def env() -> JointReachEnv:
    e = JointReachEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> LoadedModel:
    """A small reach model trained in seconds on a few expert episodes."""
    from oscdata.sim.arm import ReachEnv

    tmp = tmp_path_factory.mktemp("reach")
    sim = ReachEnv()
    try:
        eps = list(iter_reach_episodes(sim, 0, range(TRAIN_EPISODES)))
    finally:
        sim.close()
    base = preset("reach")
    spec = replace(window_preset("reach"), val_fraction=0.2)
    recipe = replace(base, window=spec, model=replace(base.model, encoder_hidden=(64, 64), decoder_hidden=(64, 64)),
                     train=replace(base.train, epochs=60, batch_size=64, kl_warmup_epochs=2, patience=60, threads=1))
    store = build_store(iter(eps), [len(e) for e in eps], spec, tmp / "w",
                        dataset={"name": "tiny-reach", "content_hash": "sha256:" + "1" * 64})
    result = Trainer(store, recipe, 0, root=tmp / "models", name="tiny", fk=forward_kinematics).run()
    return load(result.path)


def test_joint_env_tracks_and_records_limits(env: JointReachEnv) -> None:
    env.reset(np.random.default_rng(3))
    q0 = env.joint_pos
    target = q0 + np.array([0.2, -0.1, 0.1, -0.15, -0.1, 0.1, 0.2])
    for k in range(1, 41):
        env.step(q0 + (target - q0) * min(k / 20, 1.0))
    np.testing.assert_allclose(env.joint_pos, target, atol=2e-3)
    np.testing.assert_allclose(env.joint_target, target)
    np.testing.assert_allclose(env.setpoint, forward_kinematics(target), atol=1e-9)
    # 0.2 rad in 1 s on a 2.175 rad/s joint: about a tenth of the limit, and seen between ticks too
    assert 0.05 < env.peak_speed_ratio < 0.3
    # joint 4 starts closest to a limit (its lower one) and moves 0.15 rad towards it
    start_margin = float(np.min(np.minimum(q0 - env.lower, env.upper - q0)))
    assert env.min_limit_margin == pytest.approx(start_margin - 0.15, abs=5e-3)
    with pytest.raises(OscError, match="joint limits"):
        env.step(env.upper + 0.1)
    with pytest.raises(OscError, match="7 finite"):
        env.step(np.zeros(3))
    env.reset_to(q0, env.goal_pos)  # a reset clears the records
    assert env.peak_speed_ratio < 1e-6


def test_deploy_config_validation() -> None:
    for bad in ({"horizon": 0}, {"action": "zero"}, {"speed_fraction": 1.5}, {"settle_ticks": -1},
                {"horizon": 500, "max_horizon": 400}):
        with pytest.raises(OscError):
            ReachDeployConfig(**bad)


def test_deployment_seeds_differ_from_dataset_seeds(env: JointReachEnv) -> None:
    a = np.random.default_rng(deployment_seed(0, 5)).random(4)
    b = np.random.default_rng(trajectory_seed(0, 5)).random(4)
    assert not np.allclose(a, b)
    t1, t2 = sample_tasks(env, 3, 7), sample_tasks(env, 3, 7)
    for x, y in zip(t1, t2, strict=True):
        assert np.array_equal(x.goal, y.goal) and np.array_equal(x.q_start, y.q_start)
    c = env.config
    for t in t1:
        assert c.goal_x[0] <= t.goal[0] <= c.goal_x[1] and c.goal_y[0] <= t.goal[1] <= c.goal_y[1]
    with pytest.raises(OscError, match="3 finite"):
        task_for_goal(env, [0.5, 0.0], 0)


def test_plan_starts_at_measured_pose_and_ends_at_decoded_goal(model: LoadedModel, env: JointReachEnv) -> None:
    planner = ReachPlanner(model)
    task = sample_tasks(env, 1, 2)[0]
    env.reset_to(task.q_start, task.goal)
    plan = planner.plan(env.joint_pos, env.ee_pos, env.goal_pos)
    assert plan.horizon == 40 and plan.z.shape == (41, model.model.latent_dim)
    np.testing.assert_array_equal(plan.commands[0], env.joint_pos)
    np.testing.assert_array_equal(plan.commands[-1], plan.decoded_q[-1])
    np.testing.assert_allclose(plan.z, reaching_drive(plan.mu[0], plan.mu[1], plan.horizon))
    np.testing.assert_allclose(plan.decoded_q, planner.decode_joints(plan.z), atol=1e-6)
    delta = plan.mu[0] - plan.mu[1]
    assert plan.phase[0] == pytest.approx(math.atan2(delta[1], delta[0])) and plan.phase[-1] == 0.0
    assert plan.commanded_speed_ratio <= 0.5
    # a horizon too short for the velocity limits is lengthened; the path (a function of k/T) stays the same
    fast = ReachPlanner(model, ReachDeployConfig(horizon=2, speed_fraction=0.2)).plan(
        env.joint_pos, env.ee_pos, env.goal_pos)
    assert fast.horizon > 2 and fast.commanded_speed_ratio <= 0.2
    np.testing.assert_allclose(fast.decoded_q[-1], plan.decoded_q[-1], atol=1e-6)
    steps = np.abs(np.diff(fast.commands, axis=0)) / ARM.dt / PANDA_VELOCITY_LIMITS
    assert steps.max() <= 0.2 + 1e-12


def test_short_reach_end_to_end(model: LoadedModel, env: JointReachEnv, tmp_path: Path) -> None:
    planner = ReachPlanner(model, ReachDeployConfig(horizon=30, settle_ticks=15))
    run = run_reach(env, planner, sample_tasks(env, 1, 1)[0])
    m = run.metrics
    assert m["first_target_jump_rad"] == 0.0 and m["first_step_speed_ratio"] < 0.5
    assert m["joint_limits_respected"] and m["velocity_limits_respected"] and m["peak_speed_ratio"] < 0.8
    # the arm comes to rest on the decoded goal pose: the final error is the decoder's, not corrected
    np.testing.assert_allclose(run.episode.data["joint_pos"][-1], run.plan.decoded_q[-1], atol=5e-3)
    assert abs(m["final_error_m"] - m["decoded_goal_error_m"]) < 3e-3
    assert m["final_error_m"] < 0.15
    assert len(run.episode) == 30 + 15 + 1 and len(run.latent) == 31

    summary = deploy(model, n_goals=2, seed=1, out=tmp_path / "runs", env=env,
                     config=ReachDeployConfig(horizon=30, settle_ticks=15))
    assert summary["goals_total"] == 2 and len(summary["goals"]) == 2
    assert summary["goals"][0]["final_error_m"] == pytest.approx(m["final_error_m"], abs=1e-9)  # deterministic
    top = json.loads((tmp_path / "runs" / "metrics.json").read_text())
    assert top["success_rate"] == summary["success_rate"] and top["latent_dim"] == model.model.latent_dim
    ep, latent = read_run(tmp_path / "runs" / "goal_000", ARM)
    assert latent is not None and len(latent["z"]) == 31
    np.testing.assert_allclose(latent["z"], run.plan.z, atol=1e-6)
    np.testing.assert_array_equal(latent["drive_dims"][0], list(DRIVE_DIMS))
    np.testing.assert_allclose(latent["drive_value"], run.plan.z[:, :2], atol=1e-6)
    assert np.all(latent["stance_counter"] == 0) and latent["phase"][-1] == 0.0
    # μ at k = 0 is the encoding of the measured start, which is z_start
    np.testing.assert_allclose(latent["mu"][0], run.plan.z[0], atol=1e-5)
    np.testing.assert_allclose(ep.data["joint_pos"], run.episode.data["joint_pos"], atol=1e-6)
    info = json.loads((tmp_path / "runs" / "goal_000" / "run.json").read_text())
    assert info["drive"]["dims"] == [0, 1] and len(info["commanded_joint_pos"]) == 31


def _cli() -> typer.Typer:
    app = typer.Typer()
    app.command(name="reach")(deploy_reach.reach)
    app.command(name="noop")(lambda: None)  # a second command keeps "reach" as a named sub-command
    return app


def test_cli_single_goal(model: LoadedModel, tmp_path: Path) -> None:
    out = tmp_path / "one"
    res = CliRunner().invoke(_cli(), ["reach", str(model.path), "--goal", "0.5,0.05,-0.082", "--horizon", "20",
                                      "--settle", "10", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "run.mcap").is_file() and (out / "run.json").is_file()
    m = json.loads((out / "metrics.json").read_text())
    assert m["goals_total"] == 1 and m["goals"][0]["goal"] == pytest.approx([0.5, 0.05, -0.082])
    assert "success" in res.output


@pytest.mark.parametrize("args, message", [
    (["--goals", "2", "--goal", "0.5,0,0"], "either --goals"),
    (["--goal", "0.5,0"], "three comma-separated"),
    (["--goal", "a,b,c"], "x,y,z"),
    (["--goals", "0"], "at least 1"),
    (["--action", "zero"], "decoder action"),
])
def test_cli_bad_input(model: LoadedModel, args: list[str], message: str) -> None:
    res = CliRunner().invoke(_cli(), ["reach", str(model.path), *args])
    assert res.exit_code == 1
    assert message in " ".join(res.output.split()) and "Traceback" not in res.output
