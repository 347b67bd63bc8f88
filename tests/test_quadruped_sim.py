"""A1 simulation, trot expert, command schedules, episode generation and quality metrics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from oscdata.analysis.quality import trot_quality
from oscdata.errors import OscError
from oscdata.jobs.push import push_recovery_suite, push_recovery_test
from oscdata.layout import QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode
from oscdata.rotation import quat_to_matrix
from oscdata.sim.a1_model import (
    ROBOT_MASS,
    STAND_JOINTS,
    TORQUE_LIMITS,
    leg_forward_kinematics,
    leg_inverse_kinematics,
)
from oscdata.sim.commands import CommandConfig, command_schedule
from oscdata.sim.quadruped import JointCommand, QuadrupedSim, QuadrupedSimConfig
from oscdata.sim.quadruped_push import PushTrial
from oscdata.sim.trot_expert import TrotExpert
from oscdata.sim.trot_rollout import (
    PushScheduleConfig,
    TrotConfig,
    episode_seed,
    generate_shard,
    plan_episodes,
    shard_plans,
    simulate_trot_episode,
)

SIM_FIELDS = set(QUADRUPED.names) - {"joint_torque", "cmd_twist", "gait_phase"}


def hold(q: tuple[float, ...] | list[float] = STAND_JOINTS, kp: float = 80.0, kd: float = 2.0) -> JointCommand:
    return JointCommand(list(q), [0.0] * 12, [kp] * 12, [kd] * 12, [0.0] * 12)


def trot(sim: QuadrupedSim, ticks: int, cmd: tuple[float, float, float], swing_height: float | None = None) -> list:
    """Trot under a constant command; the sensed states, one per tick."""
    expert = TrotExpert(rate_hz=sim.config.rate_hz)
    state = sim.sense()
    expert.reset(state)
    states = []
    for _ in range(ticks):
        assert sim.fall_reason(state) is None
        sim.step(expert.act(state, cmd, swing_height))
        state = sim.sense()
        states.append(state)
    return states


# kinematics and state -------------------------------------------------------------------------


def test_leg_kinematics_round_trip_and_jacobian() -> None:
    rng = np.random.default_rng(0)
    q = np.array(STAND_JOINTS).reshape(4, 3) + rng.normal(0.0, 0.25, (4, 3))
    pos, jac = leg_forward_kinematics(q)
    np.testing.assert_allclose(leg_inverse_kinematics(pos), q, atol=1e-9)
    eps = 1e-6
    for j in range(3):
        dq = q.copy()
        dq[:, j] += eps
        np.testing.assert_allclose((leg_forward_kinematics(dq)[0] - pos) / eps, jac[:, :, j], atol=1e-5)


def test_state_fields_shapes_and_frames() -> None:
    with QuadrupedSim() as sim:
        for _ in range(800):  # the stiff stance rocks fore and aft for a while after the drop
            sim.step(hold())
        obs = sim.observe()
        assert set(obs) == SIM_FIELDS
        for name, value in obs.items():
            assert value.shape == QUADRUPED.field(name).shape, name
        # level, standing trunk: gravity straight down, all feet loaded, weight carried by the feet
        np.testing.assert_allclose(np.linalg.norm(obs["gravity"]), 1.0, atol=1e-9)
        np.testing.assert_allclose(obs["gravity"], [0.0, 0.0, -1.0], atol=0.02)
        np.testing.assert_allclose(np.linalg.norm(obs["base_quat"]), 1.0, atol=1e-9)
        assert obs["contact"].all()
        total = obs["contact_force"].sum(axis=0)
        assert abs(total[2] - ROBOT_MASS * 9.81) < 3.0
        assert np.abs(total[:2]).max() < 2.0
        feet = obs["foot_pos"]
        assert np.all(feet[:, 2] < -0.2) and np.all(feet[:, 2] > -0.35)
        assert np.all(np.sign(feet[:, 0]) == [1, 1, -1, -1]) and np.all(np.sign(feet[:, 1]) == [-1, 1, -1, 1])
        assert 0.25 < obs["base_pos"][2] < 0.32
        np.testing.assert_allclose(obs["base_lin_vel"], 0.0, atol=0.02)


def test_contact_forces_include_friction_that_holds_a_steady_push() -> None:
    with QuadrupedSim() as sim:
        for _ in range(800):
            sim.push((15.0, -8.0, 0.0), 1.0 / 400)
            sim.step(hold())
        obs = sim.observe()
        assert np.abs(obs["base_lin_vel"]).max() < 0.01  # held in place by the feet
        np.testing.assert_allclose(obs["contact_force"].sum(axis=0), [-15.0, 8.0, ROBOT_MASS * 9.81], atol=1.0)


def test_foot_positions_match_pybullet_in_a_tilted_pose() -> None:
    rng = np.random.default_rng(1)
    q = (np.array(STAND_JOINTS) + rng.normal(0.0, 0.2, 12)).tolist()
    quat = rng.normal(0.0, 0.2, 4)
    quat[3] = 1.0
    quat /= np.linalg.norm(quat)
    with QuadrupedSim() as sim:
        sim.reset(joint_pos=q, base_quat=tuple(quat), base_height=0.6)
        obs = sim.observe()
        np.testing.assert_allclose(obs["base_quat"], quat, atol=1e-9)
        np.testing.assert_allclose(obs["joint_pos"], q, atol=1e-9)
        np.testing.assert_allclose(obs["base_pos"], [0.0, 0.0, 0.6], atol=1e-9)
        world = obs["base_pos"] + obs["foot_pos"] @ quat_to_matrix(obs["base_quat"]).T
        np.testing.assert_allclose(world, sim.toe_positions_world(), atol=1e-7)
        np.testing.assert_allclose(obs["gravity"], quat_to_matrix(quat).T @ [0.0, 0.0, -1.0], atol=1e-9)
        assert not obs["contact"].any()


def test_base_twist_is_in_the_base_frame() -> None:
    with QuadrupedSim(QuadrupedSimConfig(gravity=0.0)) as sim:
        yaw = math.pi / 2
        sim.reset(base_yaw=yaw, base_height=1.0)
        sim.push((0.0, 20.0, 0.0), 0.05)  # along world +y = the robot's forward
        for _ in range(40):
            sim.step(hold())
        obs = sim.observe()
        assert obs["base_lin_vel"][0] > 0.05
        assert abs(obs["base_lin_vel"][1]) < 0.1 * obs["base_lin_vel"][0]


def test_torques_are_clipped_to_the_urdf_limits() -> None:
    with QuadrupedSim() as sim:
        far = [x + 1.0 for x in STAND_JOINTS]
        tau, clipped = sim.step(hold(far, kp=500.0))
        assert clipped
        np.testing.assert_allclose(np.abs(tau), TORQUE_LIMITS)
        tau, clipped = sim.step(JointCommand([0.0] * 12, [0.0] * 12, [0.0] * 12, [0.0] * 12, [1.0] * 12))
        assert not clipped
        np.testing.assert_allclose(tau, 1.0)


def test_push_applies_the_force_for_its_duration() -> None:
    # weightless and floating: the impulse F*t shows up as momentum of the (stiffly held) robot
    with QuadrupedSim(QuadrupedSimConfig(gravity=0.0)) as sim:
        sim.reset(base_height=1.0)
        sim.push((25.0, 0.0, 0.0), 0.1)
        assert sim.push_force == (25.0, 0.0, 0.0)
        seen = []
        for _ in range(60):
            seen.append(sim.push_force)
            sim.step(hold(kp=200.0, kd=5.0))
        assert seen.count((25.0, 0.0, 0.0)) == 40 and seen[40:] == [(0.0, 0.0, 0.0)] * 20
        obs = sim.observe()
        assert obs["push_force"].tolist() == [0.0, 0.0, 0.0]
        np.testing.assert_allclose(obs["base_lin_vel"][0], 25.0 * 0.1 / ROBOT_MASS, rtol=0.05)
        assert abs(obs["base_lin_vel"][1]) < 0.01
    with pytest.raises(OscError):
        QuadrupedSim().push((1.0, 2.0), 0.1)


def test_fall_detector_fires_when_dropped_upside_down() -> None:
    with QuadrupedSim() as sim:
        sim.reset(base_quat=(1.0, 0.0, 0.0, 0.0), base_height=0.4)
        assert sim.fall_reason() is not None  # inverted: the tilt alone counts
        reasons = []
        for _ in range(400):
            sim.step(hold(kp=0.0, kd=0.0))
            reasons.append(sim.fall_reason())
        assert "body link in contact with the ground" in reasons
        sim.reset()
        assert sim.fall_reason() is None


def test_several_sims_in_one_process_are_independent() -> None:
    with QuadrupedSim() as a, QuadrupedSim() as b, QuadrupedSim() as alone:
        assert len({a.client, b.client, alone.client}) == 3
        b.reset(base_yaw=1.0)
        for _ in range(100):
            a.step(hold())
            b.step(hold(kp=20.0))
            alone.step(hold())
        oa, oal = a.observe(), alone.observe()
        for name in SIM_FIELDS:
            np.testing.assert_array_equal(oa[name], oal[name])
        assert not np.array_equal(b.observe()["base_quat"], oa["base_quat"])


# trotting ------------------------------------------------------------------------------------


def test_short_trot_moves_forward_on_command() -> None:
    with QuadrupedSim() as sim:
        states = trot(sim, 1600, (0.4, 0.0, 0.0))
    x = np.array([s.pos[0] for s in states])
    vx = np.array([s.lin_w[0] for s in states])
    assert x[-1] - x[0] > 0.4 * 3.0
    assert abs(vx[-800:].mean() - 0.4) < 0.05
    contact = np.array([s.contact for s in states])
    assert np.mean((contact[:, 0] == contact[:, 3]) & (contact[:, 1] == contact[:, 2])) > 0.9
    assert 0.5 < contact.mean() < 0.7
    assert abs(states[-1].pos[1]) < 0.1


def test_trot_in_place_stays_put() -> None:
    with QuadrupedSim() as sim:
        states = trot(sim, 1200, (0.0, 0.0, 0.0))
    pos = np.array([s.pos for s in states])
    assert np.abs(pos[-1, :2] - pos[0, :2]).max() < 0.05
    assert np.abs([s.rpy()[:2] for s in states]).max() < 0.1


def test_episode_has_every_field_and_meta() -> None:
    ep = simulate_trot_episode(seed=3, ticks=800)
    assert isinstance(ep, Episode) and len(ep) == 800
    assert set(ep.data) == set(QUADRUPED.names)
    phase = ep.data["gait_phase"][:, 0]
    assert phase.min() >= 0.0 and phase.max() < 1.0
    np.testing.assert_allclose(np.diff(phase) % 1.0, 1.0 / 200.0, atol=1e-6)
    assert not ep.meta["fell"] and ep.meta["fall_tick"] is None
    assert ep.meta["seed"] == 3
    assert np.all(np.abs(ep.data["joint_torque"]) <= np.array(TORQUE_LIMITS))
    assert not ep.data["push_force"].any()
    json.dumps(ep.meta)
    json.dumps(TrotConfig().to_dict())


def test_same_seed_same_arrays_and_other_seed_differs() -> None:
    a = simulate_trot_episode(seed=11, ticks=600)
    b = simulate_trot_episode(seed=11, ticks=600)
    c = simulate_trot_episode(seed=12, ticks=600)
    assert a.equals(b) and a.meta == b.meta
    assert not a.equals(c)


def test_episode_is_the_same_in_any_shard() -> None:
    cfg = TrotConfig(episode_s=0.5, warmup_s=0.2)
    minutes = 1.25 / 60  # 500 ticks: episodes of 200, 200, 100
    plans = plan_episodes(minutes, 7, cfg)
    assert [p.ticks for p in plans] == [200, 200, 100]
    assert [p.seed for p in plans] == [episode_seed(7, i) for i in range(3)]
    assert [p.index for p in shard_plans(plans, 1, 2)] == [1]
    alone = dict((p.index, ep) for p, ep in generate_shard(minutes, 7, 0, 1, cfg))
    second = dict((p.index, ep) for p, ep in generate_shard(minutes, 7, 1, 2, cfg))
    assert list(second) == [1]
    assert second[1].equals(alone[1])
    resumed = [p.index for p, _ in generate_shard(minutes, 7, 0, 1, cfg, skip={0, 1})]
    assert resumed == [2]
    with pytest.raises(OscError):
        shard_plans(plans, 2, 2)


def test_random_pushes_are_applied_and_logged() -> None:
    cfg = TrotConfig(pushes=PushScheduleConfig(rate_per_min=40.0, force_n=(40.0, 40.0), min_gap_s=1.0))
    ep = simulate_trot_episode(seed=4, ticks=2000, config=cfg)
    pushes = ep.meta["pushes"]
    assert pushes and not ep.meta["fell"]
    pushed = np.flatnonzero(np.any(ep.data["push_force"] != 0.0, axis=1))
    assert len(pushed) == 40 * len(pushes)  # 0.1 s each
    for p in pushes:
        k = p["tick"]
        np.testing.assert_allclose(ep.data["push_force"][k], p["force"], rtol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(p["force"]), 40.0)
    with pytest.raises(OscError):
        PushScheduleConfig(force_n=(50.0, 10.0))


def test_progress_reports_every_tick_once() -> None:
    done: list[int] = []
    ep = simulate_trot_episode(seed=0, ticks=1000, progress=done.append)
    assert sum(done) == len(ep) == 1000 and len(done) == 3


def test_fall_ends_the_episode_early() -> None:
    cfg = TrotConfig(warmup_s=0.0, sim=QuadrupedSimConfig(fall_min_height=0.5))
    ep = simulate_trot_episode(seed=0, ticks=400, config=cfg)
    assert ep.meta["fell"] and ep.meta["fall_tick"] == len(ep) == 0
    assert "base height" in ep.meta["fall_reason"]
    assert trot_quality([ep])["falls"] == 1


def test_expert_steps_as_high_as_asked() -> None:
    apex = []
    for height in (0.05, 0.11):
        with QuadrupedSim() as sim:
            states = trot(sim, 1200, (0.0, 0.0, 0.0), swing_height=height)[400:]
        # world height of each toe centre: base height plus the third row of R times the foot position
        toe = np.array([[s.pos[2] + np.dot(s.rot[6:9], s.feet[3 * f:3 * f + 3]) for f in range(4)] for s in states])
        assert toe.min() < 0.05  # the feet come back down to the ground
        apex.append(float(toe.max(axis=0).mean()))
    assert apex[1] - apex[0] > 0.04  # the 6 cm higher step shows up in the toe apex


# commands --------------------------------------------------------------------------------------


def test_command_schedule_ranges_holds_and_smoothing() -> None:
    cfg = CommandConfig()
    rate = 400
    sched = command_schedule(400 * 600, rate, 5, cfg)
    twist = sched.twist
    assert twist.shape == (240000, 3)
    for axis, (lo, hi) in enumerate((cfg.vx_range, cfg.vy_range, cfg.wz_range)):
        assert twist[:, axis].min() >= lo - 1e-12 and twist[:, axis].max() <= hi + 1e-12
    starts = np.array(sched.segment_starts)
    holds = np.diff(starts)[1:] / rate
    assert holds.min() >= 2.0 - 1e-9 and holds.max() <= 5.0 + 1e-9
    assert np.all(twist[: rate] == 0.0)  # starts standing
    standing = [t for t in sched.targets[1:] if t == (0.0, 0.0, 0.0)]
    assert 0.05 < len(standing) / len(sched.targets) < 0.3
    # smooth: the largest per-tick step of a 0.5 s smoothstep ramp is 1.5 * range / ramp ticks
    assert np.abs(np.diff(twist, axis=0)).max() <= 1.5 * 1.2 / 200 + 1e-9
    # exactly constant between ramps
    for s, target in zip(sched.segment_starts[1:-1], sched.targets[1:-1], strict=True):
        np.testing.assert_array_equal(twist[s + 200 : s + 800], np.tile(target, (600, 1)))
    again = command_schedule(400 * 600, rate, 5, cfg)
    np.testing.assert_array_equal(again.twist, twist)
    np.testing.assert_array_equal(again.swing_height, sched.swing_height)
    assert not np.array_equal(command_schedule(400 * 600, rate, 6, cfg).twist, twist)
    # swing heights: drawn per segment inside the range, the first segment at its midpoint, blended
    lift, (lo, hi) = sched.swing_height, cfg.swing_height_range
    assert lift.shape == (240000,) and lift.min() >= lo - 1e-12 and lift.max() <= hi + 1e-12
    assert np.all(lift[:rate] == 0.5 * (lo + hi))
    heights = np.array(sched.swing_heights[1:])
    assert heights.std() > 0.25 * (hi - lo) / np.sqrt(12)
    for s, h in zip(sched.segment_starts[1:-1], sched.swing_heights[1:-1], strict=True):
        assert np.all(lift[s + 200 : s + 800] == h)
    assert np.abs(np.diff(lift)).max() <= 1.5 * (hi - lo) / 200 + 1e-9


def test_command_config_rejects_bad_ranges() -> None:
    with pytest.raises(OscError):
        CommandConfig(vx_range=(0.5, -0.5))
    with pytest.raises(OscError):
        CommandConfig(stand_prob=1.5)
    with pytest.raises(OscError):
        CommandConfig(ramp_s=3.0)
    with pytest.raises(OscError, match="swing_height_range"):
        CommandConfig(swing_height_range=(0.0, 0.1))


# quality metrics -------------------------------------------------------------------------------


def _synthetic(n: int = 4000) -> Episode:
    ep = random_episode(QUADRUPED, n, seed=0)
    d = ep.data
    k = np.arange(n)
    d["gait_phase"][:, 0] = (k % 200) / 200.0
    d["cmd_twist"][:] = (0.3, 0.1, 0.2)
    d["base_quat"][:] = (0.0, 0.0, math.sin(0.5), math.cos(0.5))  # yaw 1 rad
    d["base_lin_vel"][:] = (0.3 + 0.04, 0.1 - 0.03, 0.0)
    d["base_ang_vel"][:] = (0.0, 0.0, 0.2 + 0.02)
    d["push_force"][:] = 0.0
    d["joint_torque"][:] = 0.5 * np.array(TORQUE_LIMITS)
    stance = (k % 200) < 120
    contact = np.stack([stance, ~stance, ~stance, stance], axis=1)
    contact[k % 50 == 0, 0] = ~contact[k % 50 == 0, 0]  # 2 % of ticks disagree
    d["contact"][:] = contact
    return Episode(QUADRUPED, d, meta={"clipped_ticks": 4})


def test_quality_metrics_on_known_data() -> None:
    q = trot_quality([_synthetic()])
    assert q["falls"] == 0 and q["ticks"] == 4000
    assert q["cycles_evaluated"] == 18  # whole cycles between phase wraps
    np.testing.assert_allclose([q["vx_rmse"], q["vy_rmse"], q["wz_rmse"]], [0.04, 0.03, 0.02], atol=1e-5)
    np.testing.assert_allclose(q["diagonal_contact_agreement"], 0.98)
    np.testing.assert_allclose(q["duty_factor"], 0.5, atol=0.01)
    np.testing.assert_allclose(q["torque_clip_fraction"], 4 / 4000)
    np.testing.assert_allclose(q["max_torque_ratio"], 0.5, atol=1e-6)
    json.dumps(q)


def test_quality_leaves_out_cycles_after_command_changes() -> None:
    ep = _synthetic()
    ep.data["cmd_twist"][2000:] = (0.5, 0.1, 0.2)
    ep.data["base_lin_vel"][2000:2200, 0] += 1.0  # a transient right after the change
    ep.data["base_lin_vel"][2200:, 0] += 0.2
    q = trot_quality([ep])
    np.testing.assert_allclose(q["vx_rmse"], 0.04, atol=1e-5)
    assert q["cycles_evaluated"] == 17  # the cycle in the 0.5 s after the change is left out


# push recovery ---------------------------------------------------------------------------------


def test_push_recovery_standing() -> None:
    r = push_recovery_test(PushTrial(60.0, direction=1, speed=0.0, duration_s=0.1, observe_s=2.0))
    assert not r.fell
    assert r.peak_vy_dev > 0.2  # the push did shove the robot
    assert r.recovery_s <= 1.0
    json.dumps(r.to_dict())


@pytest.mark.slow
def test_push_recovery_both_ways_standing_and_walking() -> None:
    results = push_recovery_suite(PushTrial(60.0, duration_s=0.1, observe_s=2.0), speeds=(0.0, 0.3),
                                  phases=(0.0, 0.25, 0.5, 0.75))
    assert len(results) == 16
    for r in results:
        assert not r.fell, r
        assert r.recovery_s <= 1.0, r


@pytest.mark.slow
def test_minute_of_random_commands_meets_the_quality_bar() -> None:
    ep = simulate_trot_episode(seed=2024, ticks=400 * 60)
    q = trot_quality([ep])
    assert q["falls"] == 0
    assert q["vx_rmse"] <= 0.05 and q["vy_rmse"] <= 0.05 and q["wz_rmse"] <= 0.05
    assert q["diagonal_contact_agreement"] >= 0.9
    assert 0.5 <= q["duty_factor"] <= 0.7
    assert q["torque_clip_fraction"] <= 0.001 and q["max_torque_ratio"] <= 1.0
