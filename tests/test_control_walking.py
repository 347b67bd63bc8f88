"""Closed-loop latent walking: schedules, pushes, the gait lock, metrics, and a short deployment end to end."""

from __future__ import annotations

import copy
import json
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import typer
from oscdata.cli.deploy import app as deploy_app
from typer.testing import CliRunner

from oscdata.analysis.gait import (
    circular_mean_spread,
    foot_step_frequencies,
    full_support_fraction,
    raw_touchdown_rate,
    step_frequency,
    touchdowns,
)
from oscdata.analysis.motion import toe_heights
from oscdata.analysis.walking import walking_metrics
from oscdata.control.injection import GaitComponent, phase_features
from oscdata.control.schedules import Push, parse_direction, parse_push, parse_schedule
from oscdata.control.tracking import JointPD, PlanReader, PlanWBC, TrackingConfig
from oscdata.control.walking import initial_phase
from oscdata.drive import DriveAnalysis
from oscdata.errors import OscError
from oscdata.io.dataset import write_dataset
from oscdata.io.runlog import read_run
from oscdata.jobs import sweeps
from oscdata.jobs.walk import deploy_trot, walking_config, with_tracking
from oscdata.layout import QUADRUPED, Episode
from oscdata.model import load, preset, train_dataset
from oscdata.sim.a1_model import ROBOT_MASS, TOE_RADIUS
from oscdata.sim.quadruped import QuadrupedSim, TickState
from oscdata.sim.trot_rollout import TrotConfig, simulate_trot_episode
from oscdata.windows import WindowSpec

runner = CliRunner()
#: ``osc deploy`` as the main application registers it
osc = typer.Typer()
osc.add_typer(deploy_app, name="deploy")
META = {"generator": {"name": "test", "config": {}}, "seeds": {"dataset": 0},
        "robot_model": {"file": "a1.urdf", "sha256": None}}


# -- schedules and pushes ---------------------------------------------------------------------------

def test_constant_ramp_and_multi_knot_schedules() -> None:
    s = parse_schedule("1.5", "--amplitude")
    assert s.constant and np.allclose(s.per_tick(5)[:, 0], 1.5)
    r = parse_schedule("1.0:0.0", "--amplitude")
    v = r.per_tick(5)[:, 0]
    np.testing.assert_allclose(v, [1.0, 0.75, 0.5, 0.25, 0.0])
    assert r.at(0.0)[0] == 1.0 and r.at(1.0)[0] == 0.0 and r.at(2.0)[0] == 0.0
    h = parse_schedule("1:1:0", "--amplitude")
    np.testing.assert_allclose(h.values(np.array([0.0, 0.25, 0.5, 0.75, 1.0]))[:, 0], [1, 1, 1, 0.5, 0])
    c = parse_schedule("0.3,0,0:0,0,0.5", "--command", dims=3)
    np.testing.assert_allclose(c.at(0.5), [0.15, 0.0, 0.25])
    assert str(c) == "0.3,0,0:0,0,0.5"


@pytest.mark.parametrize(("text", "kw", "needle"), [
    ("", {}, "empty"),
    ("1.0:x", {}, "'x' is not a number"),
    ("nan", {}, "not a finite number"),
    ("0.3,0", {"dims": 3}, "3 comma-separated numbers"),
    ("1:-1", {"minimum": 0.0}, "below the minimum"),
    ("0.5:0", {"positive": True}, "must be positive"),
])
def test_bad_schedules_raise_one_clear_error(text: str, kw: dict, needle: str) -> None:
    with pytest.raises(OscError, match=needle):
        parse_schedule(text, "--opt", **kw)


def test_push_parsing_and_directions() -> None:
    p = parse_push("60@5:0.1")
    assert p == Push(60.0, 5.0, 0.1, 90.0)
    np.testing.assert_allclose(p.vector(0.0), (0.0, 60.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(p.vector(math.pi / 2), (-60.0, 0.0, 0.0), atol=1e-12)
    assert parse_push("10@0:1", "-y").direction_deg == -90.0
    assert parse_push("10@0:1", "x").direction_deg == 0.0
    assert parse_direction("-x") == 180.0 and parse_direction("45") == 45.0
    np.testing.assert_allclose(parse_push("10@0:1", "45").vector(0.0), (10 / math.sqrt(2), 10 / math.sqrt(2), 0.0))


@pytest.mark.parametrize(("text", "needle"), [
    ("60@5", "FORCE_N@TIME_S:DURATION_S"),
    ("60:5@0.1", "FORCE_N@TIME_S:DURATION_S"),
    ("a@5:0.1", "not a number"),
    ("-5@5:0.1", "force must be >= 0"),
    ("5@-1:0.1", "time must be >= 0"),
    ("5@1:0", "duration must be > 0"),
])
def test_bad_pushes(text: str, needle: str) -> None:
    with pytest.raises(OscError, match=needle):
        parse_push(text)


def test_bad_direction() -> None:
    with pytest.raises(OscError, match="use x, -x, y, -y or an angle"):
        parse_direction("up")


def test_walking_config_rejects_impossible_runs() -> None:
    with pytest.raises(OscError, match="positive"):
        walking_config(seconds=0)
    with pytest.raises(OscError, match="after the end"):
        walking_config(seconds=1, pushes=(parse_push("10@2:0.1"),))
    with pytest.raises(OscError, match="injection"):
        walking_config(injection="both")
    with pytest.raises(OscError, match="tracking mode"):
        with_tracking(walking_config(), mode="magic")


# -- phase, gait lock and metrics --------------------------------------------------------------------

def test_initial_phase_recovers_a_sinusoid() -> None:
    t = np.arange(400)  # whole periods: the harmonic is orthogonal to the fundamental
    period = 200.0
    for phi in (0.3, 2.0, 5.5):
        x = 1.7 + 2.0 * np.sin(2 * np.pi * t / period + phi) + 0.3 * np.sin(2 * (2 * np.pi * t / period + phi))
        got = initial_phase(x, t, period, at_tick=0)
        assert abs((got - phi + np.pi) % (2 * np.pi) - np.pi) < 1e-9
        assert abs(initial_phase(x, t, period, at_tick=50) - (phi + np.pi / 2) % (2 * np.pi)) < 1e-9


def test_gait_lock_moves_the_cycle_to_the_drive_phase() -> None:
    rng = np.random.default_rng(0)
    psi = np.linspace(0, 6 * np.pi, 600)
    coef = rng.normal(size=(6, 5))
    mean = rng.normal(size=5)

    z = mean + phase_features(psi, 3) @ coef
    g = GaitComponent.fit(z, psi, harmonics=3)
    np.testing.assert_allclose(g.coef, coef, atol=1e-9)
    np.testing.assert_allclose(g.mean, mean, atol=1e-9)
    ph, rho = g.encoded_phase(z[123])
    assert abs((ph - psi[123] + np.pi) % (2 * np.pi) - np.pi) < 1e-3 and abs(rho - 1.0) < 1e-3
    locked = g.lock(z[40], psi[300], 1.0)
    np.testing.assert_allclose(locked, z[300], atol=1e-2)
    # zero amplitude leaves the mean plus whatever is not gait; without feedback, the mean alone
    np.testing.assert_allclose(g.lock(z[77], 1.0, 0.0), mean, atol=1e-2)
    off = np.full(5, 0.5)
    np.testing.assert_allclose(g.lock(z[77] + off, 1.0, 0.0, feedback=0.0), mean, atol=1e-12)


def test_gait_lock_about_full_support_shrinks_the_cycle_towards_psi_zero_and_pi() -> None:
    rng = np.random.default_rng(1)
    psi = np.linspace(0, 6 * np.pi, 600)
    mean, coef = rng.normal(size=4), rng.normal(size=(6, 4))

    z = mean + phase_features(psi, 3) @ coef
    g = GaitComponent.fit(z, psi, harmonics=3)
    support = mean + 0.5 * (phase_features(0.0, 3) + phase_features(np.pi, 3)) @ coef
    np.testing.assert_allclose(g.mean + g.support(), support, atol=1e-9)
    # full size: the same as about the mean; zero: the full-support latent at any phase
    for target in (0.3, 2.0, 4.5):
        np.testing.assert_allclose(g.lock(z[40], target, 1.0, centre="support"), g.lock(z[40], target, 1.0),
                                   atol=1e-9)
        np.testing.assert_allclose(g.lock(z[40], target, 0.0, feedback=0.0, centre="support"), support, atol=1e-9)
    half = g.lock(z[40], 2.0, 0.5, feedback=0.0, centre="support")
    np.testing.assert_allclose(half, 0.5 * (support + g.lock(z[40], 2.0, 1.0, feedback=0.0)), atol=1e-9)
    with pytest.raises(OscError, match="centre"):
        g.lock(z[0], 0.0, 1.0, centre="middle")


def test_touchdowns_and_step_frequency() -> None:
    rate = 400
    t = np.arange(4 * rate)
    stance = ((t % 200) < 120)  # 2 Hz, 60 % duty
    contact = np.stack([stance, np.roll(stance, 100), np.roll(stance, 100), stance], axis=1)
    contact[5::97] = ~contact[5::97]  # single-tick flickers are not steps
    td = touchdowns(contact)
    assert [len(x) for x in td] == [7, 8, 8, 7]
    assert step_frequency(contact, rate) == pytest.approx(2.0, rel=1e-2)
    assert step_frequency(np.ones((400, 4), bool), rate) is None


def test_per_foot_frequencies_support_and_chatter() -> None:
    rate = 400
    t = np.arange(4 * rate)
    slow, fast = (t % 200) < 120, (t % 100) < 60  # 2 Hz and 4 Hz
    contact = np.stack([slow, fast, np.ones_like(slow), slow], axis=1)
    f = foot_step_frequencies(contact, rate)
    assert f[0] == pytest.approx(2.0, rel=1e-2) and f[1] == pytest.approx(4.0, rel=1e-2) and f[2] is None
    # all four down: where the 2 Hz feet and the 4 Hz foot are all in stance
    assert full_support_fraction(contact) == pytest.approx(np.mean(slow & fast), abs=1e-3)
    chatter = contact.copy()
    chatter[3::10, 2] = False  # a foot flickering at 40 Hz is not stepping, but its touchdowns count raw
    assert raw_touchdown_rate(chatter, rate) > raw_touchdown_rate(contact, rate) + 9.0
    assert foot_step_frequencies(chatter, rate)[2] is None


def test_circular_mean_and_spread() -> None:
    mean, spread = circular_mean_spread(np.array([0.1, -0.1, 0.1, -0.1]) + 2 * math.pi)
    assert mean == pytest.approx(0.0, abs=1e-9) or mean == pytest.approx(2 * math.pi, abs=1e-9)
    assert spread == pytest.approx(0.1, rel=1e-2)
    assert circular_mean_spread(np.linspace(0, 2 * math.pi, 100, endpoint=False))[1] > 3.0
    assert circular_mean_spread(np.array([])) is None


def _stepping_episode(phase: np.ndarray, lift: np.ndarray) -> Episode:
    """A still base whose feet lift where ``lift`` (T, 4) is true."""
    n = len(phase)
    data = {f.name: np.zeros((n, *f.shape), dtype=f.np_dtype) for f in QUADRUPED.fields}
    data["base_quat"][:, 3] = 1.0
    data["base_pos"][:, 2] = 0.3
    data["foot_pos"][:, :, 2] = -(0.3 - TOE_RADIUS) + 0.05 * lift
    data["contact"][:] = ~lift
    return Episode(QUADRUPED, data, meta={"fell": False})


@pytest.mark.parametrize("locked", [True, False])
def test_touchdown_phase_spread_tells_a_gait_on_the_drive_from_one_on_its_own_clock(locked: bool) -> None:
    n = 8 * 400
    phase = 2 * math.pi * np.arange(n) / 200  # a 0.5 s drive
    own = 2 * math.pi * np.arange(n) / 230  # the robot's own, slower clock
    clock = phase if locked else own
    lift = np.stack([np.sin(clock) > 0.3, np.sin(clock) < -0.3, np.sin(clock) < -0.3, np.sin(clock) > 0.3], axis=1)
    ep = _stepping_episode(phase, lift)
    drive = DriveAnalysis(dim=0, frequency_hz=2.0, period_s=0.5, amplitude=1.0, center=0.0, secondary_dim=1,
                          secondary_lag_deg=90.0, power_at_gait=[1.0, 0.5], sample_rate_hz=400.0)
    latent = {"phase": phase, "drive_value": np.sin(phase)[:, None] ** 3,
              "mu": np.stack([np.sin(phase) ** 3, -np.cos(phase)], axis=1).astype(np.float32)}
    m = walking_metrics(ep, latent, drive, start_tick=0, settle_s=0.0)
    spreads = m["touchdown_spread_deg"]
    assert len(spreads) == 4
    if locked:
        assert max(spreads) < 1.0
        # the diagonal pairs land half a cycle apart
        d = (m["touchdown_phase_deg"][1] - m["touchdown_phase_deg"][0]) % 360
        assert d == pytest.approx(180.0, abs=2.0)
    else:
        assert min(spreads) > 60.0
    assert m["heading_change_deg"] == pytest.approx(0.0, abs=1e-6)
    assert 0.0 < m["full_support_fraction"] < 1.0


def test_toe_heights_are_zero_on_the_ground() -> None:
    n = 3
    data = {f.name: np.zeros((n, *f.shape), dtype=f.np_dtype) for f in QUADRUPED.fields}
    data["base_quat"][:, 3] = 1.0
    data["base_pos"][:, 2] = 0.3
    data["foot_pos"][:, :, 2] = -(0.3 - TOE_RADIUS)
    data["foot_pos"][1, 2, 2] += 0.05
    h = toe_heights(Episode(QUADRUPED, data))
    expected = np.zeros((n, 4))
    expected[1, 2] = 0.05
    np.testing.assert_allclose(h, expected, atol=1e-6)


def test_plan_reader_interpolates_between_decoder_samples() -> None:
    spec = preset("trot").window
    reader = PlanReader(spec)
    width = sum(spec.feature_width(n) for n in spec.targets)
    plan = np.arange(spec.horizon + 1, dtype=np.float64)[:, None] * np.ones((1, width))  # sample j holds j
    assert reader.weights(0.0) == (0, 0.0) and reader.weights(6.0) == (1, 0.5)
    np.testing.assert_allclose(reader.at(plan, "joint_pos", 6.0), 1.5)
    np.testing.assert_allclose(reader.at(plan, "joint_pos", 1e6), spec.horizon)  # clipped to the last sample
    np.testing.assert_allclose(reader.rate(plan, "foot_pos", 3.0, 1 / 400), 1 / (spec.stride / 400))
    assert reader.cols["base_quat"].stop - reader.cols["base_quat"].start == 6


def _still_plan(spec: WindowSpec, s: TickState) -> np.ndarray:
    """A plan that holds the sensed standing pose, the weight shared by the four feet."""
    reader = PlanReader(spec)
    row = np.zeros(sum(spec.feature_width(n) for n in spec.targets))
    cols = reader.cols
    row[cols["joint_pos"]] = s.q
    row[cols["foot_pos"]] = s.feet
    row[cols["contact_force"]] = np.tile([0.0, 0.0, ROBOT_MASS * 9.81 / 4], 4)
    row[cols["gravity"]] = (0.0, 0.0, -1.0)
    row[cols["base_quat"]] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    return np.repeat(row[None], spec.horizon + 1, axis=0)


Standing = tuple[WindowSpec, TickState, np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]


def _standing() -> Standing:
    """The trot spec, the sensed standing robot, a still plan of it, all-stance contacts and its frame."""
    spec = preset("trot").window
    with QuadrupedSim() as sim:
        s = sim.sense()
    frame = (np.array(s.pos), np.array(s.rot).reshape(3, 3))
    return spec, s, _still_plan(spec, s), np.ones((spec.contact_horizon, 4)), frame


def test_wbc_holds_a_standing_robot_on_a_still_plan() -> None:
    spec, s, plan, contact, frame = _standing()
    wbc = PlanWBC(spec, TrackingConfig(), 400)
    cmd = wbc.command(s, plan, contact, frame)
    assert cmd.kp == [0.0] * 12  # every leg in stance: forces, no position servo
    total = wbc.last_forces.sum(axis=0)
    assert total[2] == pytest.approx(ROBOT_MASS * 9.81, rel=0.05)
    assert abs(total[0]) < 2.0 and abs(total[1]) < 2.0
    swing = np.ones((spec.contact_horizon, 4))
    swing[:, 0] = 0.0
    cmd = wbc.command(s, plan, swing, frame)
    assert cmd.kp[:3] == [60.0] * 3 and cmd.kp[3:] == [0.0] * 9
    np.testing.assert_allclose(cmd.q_des[:3], s.q[:3], atol=1e-6)
    pd = JointPD(spec, TrackingConfig(mode="joint"), 400).command(s, plan, swing, frame)
    assert pd.kp[:3] == [60.0] * 3 and pd.kp[3:] == [20.0] * 9


def test_heading_hold_turns_towards_the_commanded_heading_within_its_bound() -> None:
    spec, s, plan, contact, frame = _standing()
    rot = frame[1]
    arms = np.array(s.feet).reshape(4, 3) @ rot.T

    def yaw_moment(cfg: TrackingConfig, ticks: int, wz: float) -> float:
        wbc = PlanWBC(spec, cfg, 400)
        for _ in range(ticks):
            wbc.command(s, plan, contact, frame, wz)
        return float(np.cross(arms, wbc.last_forces).sum(axis=0)[2])

    plain = yaw_moment(TrackingConfig(), 40, 1.0)
    # the reference starts at the sensed yaw and advances 2.5 mrad per tick at 1 rad/s
    held = yaw_moment(TrackingConfig(heading_kp=25.0), 4, 1.0)  # 7.5 mrad behind the commanded heading
    bounded = yaw_moment(TrackingConfig(heading_kp=25.0), 40, 1.0)  # 97.5 mrad behind, clipped to 40
    assert abs(plain) < 0.05  # without the hold a still plan asks for no turn, whatever the command
    assert 0.0 < held < bounded
    assert bounded == pytest.approx(held * 40 / 7.5, rel=0.05)
    assert yaw_moment(TrackingConfig(heading_kp=25.0), 40, -1.0) == pytest.approx(-bounded, rel=0.05)


def test_wbc_scales_the_planned_travel_by_the_measured_stepping() -> None:
    spec = preset("trot").window
    reader = PlanReader(spec)
    width = sum(spec.feature_width(n) for n in spec.targets)
    with QuadrupedSim() as sim:
        s = sim.sense()
    row = np.zeros(width)
    row[reader.cols["joint_pos"]] = s.q
    row[reader.cols["base_quat"]] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    plan = np.repeat(row[None], spec.horizon + 1, axis=0)
    # the plan's feet sweep backwards at 0.3 m/s: the base is planned to travel forwards
    offsets = np.arange(spec.horizon + 1) * spec.stride / 400.0
    feet = np.tile(np.array(s.feet).reshape(4, 3), (spec.horizon + 1, 1, 1))
    feet[:, :, 0] -= 0.3 * offsets[:, None]
    plan[:, reader.cols["foot_pos"]] = feet.reshape(len(plan), 12)
    contact = np.ones((spec.contact_horizon, 4))
    frame = (np.array(s.pos), np.array(s.rot).reshape(3, 3))
    cfg = TrackingConfig(stepping_ticks=10, stepping_full=0.25)
    wbc = PlanWBC(spec, cfg, 400)
    standing = copy.copy(s)
    standing.contact = [True] * 4
    for _ in range(10):  # the window fills with four-foot contact: no stepping, no travel
        wbc.command(standing, plan, contact, frame)
    assert wbc.last_targets["stepping"] == 0.0
    assert np.allclose(wbc.last_targets["v_plan"][:2], 0.0)
    trotting = copy.copy(s)
    trotting.contact = [True, False, False, True]
    for _ in range(10):  # two feet in the air: swing fraction 0.5 >= 0.25, the full planned travel
        wbc.command(trotting, plan, contact, frame)
    assert wbc.last_targets["stepping"] == 1.0
    assert wbc.last_targets["v_plan"][0] == pytest.approx(0.3, abs=1e-6)
    free = PlanWBC(spec, TrackingConfig(stepping_full=0.0), 400)
    free.command(s, plan, contact, frame)
    assert free.last_targets["v_plan"][0] == pytest.approx(0.3, abs=1e-6)


# -- end to end ----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def trot_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small trot model trained for seconds on 20 s of expert trotting simulated here (it keeps the robot up
    for about a second under the gait lock, not more: enough to check what a run logs)."""
    tmp = tmp_path_factory.mktemp("walk")
    cfg = TrotConfig(episode_s=10.0, warmup_s=0.5)
    eps = [simulate_trot_episode(seed, config=cfg, index=seed) for seed in range(2)]
    ds = write_dataset(tmp / "trot20s", QUADRUPED, eps, **META)
    base = preset("trot")
    small = replace(base.model, encoder_hidden=(128, 128), decoder_hidden=(128, 128), predictor_hidden=(32,))
    recipe = replace(base, model=small,
                     train=replace(base.train, epochs=10, batch_size=128, samples_per_epoch=8192, kl_warmup_epochs=1,
                                   threads=1))
    return train_dataset(ds, recipe, seed=0, root=tmp / "models").path


@pytest.mark.slow
def test_short_closed_loop_trot_logs_a_consistent_run(trot_model: Path, tmp_path: Path) -> None:
    cfg = walking_config(seconds=1.0, amplitude="1.0:0.5", pushes=(parse_push("20@0.25:0.05", "-y"),))
    run, path = deploy_trot(trot_model, tmp_path / "run", cfg)
    # the drive analysis ran on the training data and is stored with the model
    drive = load(trot_model).drive
    assert drive is not None and DriveAnalysis.from_dict(drive).dim == run.info["drive"]["dim"]
    assert run.info["drive_analysed_now"]
    metrics = json.loads((path / "metrics.json").read_text())
    info = json.loads((path / "run.json").read_text())
    assert metrics["fell"] == run.metrics["fell"]
    start = info["latent_start_tick"]
    episode, latent = read_run(path, QUADRUPED)
    assert latent is not None
    n_lat = len(episode) - start
    # a fall may end the run of so small a model early, but not before the push is over
    assert len(latent["mu"]) == n_lat >= 0.3 * 400
    assert (n_lat < round(cfg.seconds * 400)) == metrics["fell"]
    # each latent is stamped with the anchor of its window, the tick before the one it controls
    np.testing.assert_array_equal(latent["stamp"], (np.arange(start, start + n_lat) - 1) * QUADRUPED.period_ns)
    # the drive dimension of z is center + A sin^3(phase), A ramping from 1.0 to 0.5 of the natural one
    d = run.info["drive"]
    ticks = round(cfg.seconds * 400)
    amp = np.linspace(1.0, 0.5, ticks)[:n_lat] * d["amplitude"]
    expected = d["center"] + amp * np.sin(latent["phase"]) ** 3
    np.testing.assert_allclose(latent["z"][:, d["dim"]], expected, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(latent["drive_value"][:, 0], expected, rtol=1e-5, atol=1e-5)
    # the push was applied and logged on /push, the warm-up ran the expert at the commanded speed
    push = episode.data["push_force"]
    norm = np.linalg.norm(push, axis=1)
    assert np.count_nonzero(norm) == 20 and norm.max() == pytest.approx(20.0)
    assert np.flatnonzero(norm)[0] == start + 100
    assert np.allclose(episode.data["cmd_twist"][start:], [0.3, 0.0, 0.0])
    assert 0.0 < episode.data["cmd_twist"][start // 4, 0] < 0.3
    for key in ("mean_forward_speed_mps", "mean_swing_foot_height_m", "step_frequency_hz", "secondary_lag_deg",
                "final_speed_mps", "fall_time_s"):
        assert key in metrics


@pytest.mark.slow
def test_deploy_cli_runs_and_rejects_bad_values(trot_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli-run"
    r = runner.invoke(osc, ["deploy", "trot", str(trot_model), "--seconds", "0.5", "--out", str(out),
                                   "--injection", "dim", "--tracking", "joint", "--stance-ticks", "10"])
    assert r.exit_code == 0, r.output
    assert (out / "run.mcap").is_file() and (out / "metrics.json").is_file()
    for args, needle in ((["--amplitude", "1:x"], "'x' is not a number"),
                         (["--push", "40@1"], "FORCE_N@TIME_S:DURATION_S"),
                         (["--command", "0.3,0"], "3 comma-separated numbers"),
                         (["--period", "0"], "must be positive"),
                         (["--seconds", "1", "--push", "40@5:0.1"], "after the end")):
        r = runner.invoke(osc, ["deploy", "trot", str(trot_model), "--out", str(tmp_path / "bad"), *args])
        assert r.exit_code != 0 and "Traceback" not in r.output
        assert needle in " ".join(r.output.split()), r.output
    assert not (tmp_path / "bad").exists()


# -- the acceptance sweeps: verdicts and resume -------------------------------------------------------


def _fake_metrics(cfg: Any) -> dict[str, Any]:
    """Metrics a well-behaved walker would give for ``cfg``: the commanded twist, the drive's cadence,
    swing height growing with the amplitude and four-foot support with ε."""
    vx, vy, wz = (float(v) for v in cfg.command.start)
    amp = float(cfg.amplitude.knots[-1, 0])
    period = 0.5 if cfg.period is None else float(cfg.period.start[0])
    eps = float(cfg.stance_ticks.start[0])
    return {"fell": False, "fall_time_s": None, "mean_forward_speed_mps": vx * amp, "mean_lateral_speed_mps": vy,
            "mean_yaw_rate_radps": wz, "heading_change_deg": 2.0, "mean_swing_foot_height_m": 0.04 * amp,
            "mean_swing_apex_m": 0.09 * amp, "step_frequency_hz": 1 / period,
            "foot_step_frequency_hz": [1 / period] * 4, "raw_touchdown_rate_hz": 1 / period,
            "full_support_fraction": 0.05 + eps / 100, "drive_frequency_hz": 1 / period, "secondary_lag_deg": 85.0,
            "touchdown_phase_deg": [20.0, 200.0, 200.0, 20.0], "touchdown_spread_deg": [2.0] * 4,
            "final_speed_mps": 0.01 if amp == 0 else vx}


def test_sweeps_judge_every_check_and_resume_from_their_run_directories(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []

    def fake_run(loaded: Any, drive: Any, cfg: Any) -> Any:
        calls.append(str(cfg.to_dict()))
        return SimpleNamespace(episode=None, latent=None, metrics=_fake_metrics(cfg),
                               info={"model_id": loaded.model_id, "config": cfg.to_dict(), "real_time_factor": 1.0})

    def fake_write(rundir: Path, episode: Any, latent: Any, metrics: dict, info: dict) -> Path:
        rundir.mkdir(parents=True)
        (rundir / "metrics.json").write_text(json.dumps(metrics))
        (rundir / "run.json").write_text(json.dumps(info))
        return rundir

    monkeypatch.setattr(sweeps, "run_walking", fake_run)
    monkeypatch.setattr(sweeps, "write_run", fake_write)
    model = SimpleNamespace(model_id="m1")
    drive = DriveAnalysis(dim=0, frequency_hz=2.0, period_s=0.5, amplitude=1.0, center=0.0, secondary_dim=1,
                          secondary_lag_deg=90.0, power_at_gait=[1.0, 0.5], sample_rate_hz=400.0)
    res = sweeps.walking_sweeps(model, drive, walking_config(), runs_dir=tmp_path)  # type: ignore[arg-type]
    assert res["all_pass"], res
    n_runs = len(calls)
    assert n_runs == 1 + 4 + 3 + 3 + 2 + len(sweeps.TWISTS)
    # a second call reads every run back instead of running it
    again = sweeps.walking_sweeps(model, drive, walking_config(), runs_dir=tmp_path)  # type: ignore[arg-type]
    assert len(calls) == n_runs and again == res
    # another model's runs are not taken for this one's
    sweeps.walking_sweeps(SimpleNamespace(model_id="m2"), drive, walking_config(), runs_dir=tmp_path / "m2")  # type: ignore[arg-type]
    assert len(calls) == 2 * n_runs
    # a check fails on what the robot did
    monkeypatch.setattr(sweeps, "run_walking", lambda loaded, drive, cfg: SimpleNamespace(
        episode=None, latent=None, info={"real_time_factor": 1.0},
        metrics=_fake_metrics(cfg) | ({"full_support_fraction": 0.01} if float(cfg.stance_ticks.start[0]) == 40
                                      else {})))
    bad = sweeps.walking_sweeps(model, drive, walking_config())  # type: ignore[arg-type]
    assert not bad["stance"]["pass_increasing"] and not bad["all_pass"] and bad["walk"]["pass_speed"]
