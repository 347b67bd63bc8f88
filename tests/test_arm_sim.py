"""robosuite Panda reach: environment, expert, IK/FK, rollouts and quality metrics."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from oscdata.analysis.quality import reach_quality
from oscdata.errors import OscError
from oscdata.layout import ARM
from oscdata.sim.arm import GOAL_SITE, ReachEnv
from oscdata.sim.arm_config import ReachConfig
from oscdata.sim.arm_ik import GRIPPER_DOWN, HOME_QPOS, PandaKinematics, forward_kinematics, solve_ik
from oscdata.sim.reach_expert import ExpertConfig, ReachExpert, min_jerk
from oscdata.sim.reach_rollout import (
    generate_reach_episodes,
    iter_reach_episodes,
    shard_indices,
    simulate_reach_episode,
    trajectory_seed,
)


@pytest.fixture(scope="module")
def env() -> ReachEnv:
    e = ReachEnv()
    yield e
    e.close()


@pytest.fixture(scope="module")
def episodes(env: ReachEnv) -> list:
    return list(iter_reach_episodes(env, 0, range(6)))


def test_state_matches_layout(env: ReachEnv) -> None:
    env.reset(3)
    state = env.state()
    for f in ARM.fields:
        if f.name == "action":
            continue
        assert state[f.name].shape == f.shape, f.name
        assert np.isfinite(state[f.name]).all()
    assert abs(np.linalg.norm(state["ee_quat"]) - 1) < 1e-9
    buf = {f.name: np.zeros((2, *f.shape), dtype=f.np_dtype) for f in ARM.fields if f.name != "action"}
    env.step(np.array([0.2, -0.1, 0.0]))
    env.read_into(buf, 1)
    np.testing.assert_allclose(buf["joint_pos"][1], env.joint_pos.astype(np.float32))
    np.testing.assert_allclose(buf["goal_pos"][1], env.goal_pos.astype(np.float32))


def test_ee_pos_is_forward_kinematics_of_joint_pos(env: ReachEnv) -> None:
    env.reset(11)
    for a in ([1.0, 0.0, -0.5], [0.0, 1.0, 0.0], [-0.3, 0.2, -1.0]):
        env.step(np.array(a))
        # the stand-alone robot model and the simulated one agree, and the state is in sync
        np.testing.assert_allclose(forward_kinematics(env.joint_pos), env.ee_pos, atol=1e-9)
    own = PandaKinematics(env.model)
    np.testing.assert_allclose(own.fk(env.joint_pos), env.ee_pos, atol=1e-9)


def test_goals_on_table_inside_region(env: ReachEnv) -> None:
    c = env.config
    rng = np.random.default_rng(0)
    goals = np.array([env.sample_goal(rng) for _ in range(500)])
    assert goals[:, 0].min() >= c.goal_x[0] and goals[:, 0].max() <= c.goal_x[1]
    assert goals[:, 1].min() >= c.goal_y[0] and goals[:, 1].max() <= c.goal_y[1]
    # spread over the region, not a corner of it
    assert np.ptp(goals[:, 0]) > 0.9 * (c.goal_x[1] - c.goal_x[0])
    assert np.ptp(goals[:, 1]) > 0.9 * (c.goal_y[1] - c.goal_y[0])
    np.testing.assert_allclose(goals[:, 2], env.table_z + c.goal_height)
    # the table top in the base frame is where the environment says it is
    top = env.data.site_xpos[mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_SITE, "table_top")]
    assert abs((env.base_rot.T @ (top - env.base_pos))[2] - env.table_z) < 1e-9
    # the marker is a site (never collides) placed at the goal
    env.reset(5)
    sid = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_SITE, GOAL_SITE)
    assert sid >= 0 and mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_GEOM, GOAL_SITE) < 0
    marker = env.base_rot.T @ (env.data.site_xpos[sid] - env.base_pos)
    np.testing.assert_allclose(marker, env.goal_pos, atol=1e-9)


def test_start_near_home_within_limits(env: ReachEnv) -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q0 = env.sample_start(rng)
        assert np.all(np.abs(q0 - HOME_QPOS) <= env.config.init_noise + 1e-12)
        assert np.all(q0 >= env.lower) and np.all(q0 <= env.upper)


def test_same_seed_same_episode_whatever_ran_before(env: ReachEnv) -> None:
    a = simulate_reach_episode(env, trajectory_seed(7, 3))
    simulate_reach_episode(env, trajectory_seed(7, 4))
    env.reset(99)
    for _ in range(7):
        env.step(np.array([1.0, -1.0, 1.0]))
    b = simulate_reach_episode(env, trajectory_seed(7, 3))
    assert a.equals(b)
    assert a.meta == b.meta
    c = simulate_reach_episode(env, trajectory_seed(7, 4))
    assert not np.array_equal(a.data["goal_pos"][0], c.data["goal_pos"][0])


def test_expert_episodes_succeed(episodes: list) -> None:
    for ep in episodes:
        m = ep.meta
        assert len(ep) <= 100
        assert m["success"] and ep.data["success"][-1, 0]
        assert m["final_error_m"] < 0.005 and m["final_speed_mps"] < 0.01
        assert m["table_contacts"] == 0
        assert 1.0 <= m["path_length_ratio"] < 1.3
        assert all(np.isfinite(v).all() for v in ep.data.values() if v.dtype.kind == "f")
        # the arm starts away from the goal, so success is not trivially true at tick 0
        assert not ep.data["success"][0, 0]
        assert np.abs(ep.data["action"]).max() <= 1.0
        np.testing.assert_array_equal(ep.data["goal_pos"], np.broadcast_to(ep.data["goal_pos"][0], (len(ep), 3)))


def test_gripper_keeps_pointing_down(episodes: list) -> None:
    for ep in episodes:
        q = ep.data["ee_quat"][10:].astype(np.float64)
        wxyz = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
        for row in wxyz:
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, row / np.linalg.norm(row))
            tilt = np.degrees(np.arccos(np.clip(-rot.reshape(3, 3)[2, 2], -1, 1)))
            assert tilt < 2.0


def test_quality_metrics(episodes: list) -> None:
    q = reach_quality(episodes)
    json.dumps(q)
    assert q["episodes"] == len(episodes)
    assert q["success_rate"] == 1.0 and q["table_contacts"] == 0 and q["nonfinite_episodes"] == 0
    assert q["path_length_ratio"]["median"] <= 1.3
    assert q["final_error_m"]["p50"] <= q["final_error_m"]["p99"] <= q["final_error_m"]["max"] < 0.02
    assert reach_quality([e.meta for e in episodes])["success_rate"] == 1.0
    with pytest.raises(OscError):
        reach_quality([])


def test_table_contact_is_counted(env: ReachEnv) -> None:
    env.reset_to(HOME_QPOS, np.array([0.5, 0.0, env.table_z + 0.03]))
    for _ in range(40):
        target = np.array([0.45, 0.0, env.table_z - 0.05])
        env.step(np.clip((target - env.setpoint) / env.config.action_scale, -1, 1))
    assert env.table_contacts > 0
    env.reset(0)
    assert env.table_contacts == 0


def test_ik_random_goals_within_5mm_and_limits(env: ReachEnv) -> None:
    kin = PandaKinematics()
    rng = np.random.default_rng(0)
    ok = 0
    for _ in range(200):
        goal = env.sample_goal(rng)
        q0 = env.sample_start(rng)
        res = kin.ik(goal, q0)
        fk_err = np.linalg.norm(kin.fk(res.q) - goal)
        ok += bool(fk_err < 0.005 and kin.within_limits(res.q) and res.ok)
    assert ok >= 198
    _, rot = kin.fk_pose(res.q)
    np.testing.assert_allclose(rot, GRIPPER_DOWN, atol=5e-3)


def test_ik_matches_where_the_expert_ends(episodes: list) -> None:
    gaps = []
    for ep in episodes:
        res = solve_ik(np.array(ep.meta["goal"]), np.array(ep.meta["start_qpos"]))
        assert res.ok
        gaps.append(np.abs(res.q - ep.data["joint_pos"][-1]).max())
    # same redundancy resolution as the expert's controller: a few hundredths of a radian at most
    assert np.median(gaps) < 0.02 and max(gaps) < 0.1


def test_fk_batch_and_bad_input() -> None:
    qs = np.stack([HOME_QPOS, HOME_QPOS + 0.1])
    out = forward_kinematics(qs)
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[0], forward_kinematics(HOME_QPOS))
    with pytest.raises(OscError):
        forward_kinematics(np.zeros(6))
    with pytest.raises(OscError):
        solve_ik(np.array([0.5, 0.0]))


def test_bad_inputs_raise(env: ReachEnv) -> None:
    env.reset(0)
    with pytest.raises(OscError):
        env.step(np.zeros(4))
    with pytest.raises(OscError):
        env.step(np.array([np.nan, 0, 0]))
    with pytest.raises(OscError):
        ReachConfig(goal_x=(0.7, 0.3))
    with pytest.raises(OscError):
        ExpertConfig(speed_range=(0.0, 0.1))


def test_expert_plan_ends_on_goal() -> None:
    rng = np.random.default_rng(0)
    start, goal = np.array([0.45, 0.0, 0.1]), np.array([0.6, 0.2, -0.08])
    ex = ReachExpert(action_scale=0.05, dt=0.05, max_ticks=100)
    ex.plan(start, goal, rng)
    cmd = ex.planned_setpoints()
    np.testing.assert_allclose(cmd[0], start)
    np.testing.assert_allclose(cmd[ex.duration_ticks :], np.broadcast_to(goal, cmd[ex.duration_ticks :].shape))
    axis = (goal - start) / np.linalg.norm(goal - start)
    lateral = (cmd - start) - np.outer((cmd - start) @ axis, axis)
    assert 0 < np.abs(lateral).max() < 0.05
    # without velocity feed-forward the command never backs up along the reach
    plain = ReachExpert(ExpertConfig(lead=0.0), action_scale=0.05, dt=0.05, max_ticks=100)
    plain.plan(start, goal, np.random.default_rng(0))
    assert np.all(np.diff((plain.planned_setpoints() - start) @ axis) >= -1e-12)
    b, db = min_jerk(np.array([0.0, 0.5, 1.0, 2.0]))
    np.testing.assert_allclose(b, [0, 0.5, 1, 1])
    np.testing.assert_allclose(db, [0, 1.875, 0, 0])


def test_shards_partition_indices() -> None:
    for n, k in [(10, 3), (2000, 2), (5, 8), (0, 2)]:
        parts = [shard_indices(n, k, s) for s in range(k)]
        flat = [i for p in parts for i in p]
        assert flat == list(range(n))
        assert max(map(len, parts)) - min(map(len, parts)) <= 1
    with pytest.raises(OscError):
        shard_indices(10, 2, 2)
    a = np.random.default_rng(trajectory_seed(0, 5)).random(3)
    np.testing.assert_array_equal(a, np.random.default_rng(trajectory_seed(0, 5)).random(3))
    assert not np.array_equal(a, np.random.default_rng(trajectory_seed(0, 6)).random(3))
    assert not np.array_equal(a, np.random.default_rng(trajectory_seed(1, 5)).random(3))


def test_generate_in_process_with_progress(env: ReachEnv, episodes: list) -> None:
    calls: list[int] = []
    got = list(generate_reach_episodes(6, 0, env=env, indices=[4, 1], progress=calls.append))
    assert calls == [1, 1]
    assert got[0].equals(episodes[4]) and got[1].equals(episodes[1])
    assert [g.meta["trajectory_index"] for g in got] == [4, 1]


@pytest.mark.slow
def test_two_workers_give_identical_episodes(episodes: list) -> None:
    got = list(generate_reach_episodes(6, 0, workers=2))
    assert len(got) == 6
    for a, b in zip(got, episodes, strict=True):
        assert a.equals(b) and a.meta == b.meta


@pytest.mark.slow
def test_acceptance_100_episodes(env: ReachEnv) -> None:
    q = reach_quality(iter_reach_episodes(env, 0, range(100)))
    assert q["success_rate"] >= 0.98
    assert q["table_contacts"] == 0
    assert q["path_length_ratio"]["median"] <= 1.3
    assert q["nonfinite_episodes"] == 0
