"""Trot episodes of the A1 expert as QUADRUPED-layout :class:`~oscdata.layout.Episode` objects.

Each episode is independent: a fresh pybullet client, its own seed derived from
``(dataset seed, episode index)`` with :class:`numpy.random.SeedSequence`, so a dataset split into
any number of shards by episode index holds exactly the same episodes, and an interrupted run can
resume by skipping the indices already written. A fall ends an episode early and is recorded in
``episode.meta``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Container, Iterator
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import OscError
from ..layout import QUADRUPED, Episode
from .commands import CommandConfig, command_schedule
from .quadruped import TORQUE_LIMITS, QuadrupedSim, QuadrupedSimConfig
from .trot_expert import TrotExpert, TrotExpertConfig

#: Called with the number of ticks simulated since the previous call.
Progress = Callable[[int], None]
_PROGRESS_EVERY = 400
_LIMITS = np.array(TORQUE_LIMITS)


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
    push_at = dict(pushes)

    sim = QuadrupedSim(cfg.sim)
    try:
        sim.reset(base_yaw=heading)
        expert = TrotExpert(cfg.expert, rate)
        state = sim.sense()
        expert.reset(state)
        zero = (0.0, 0.0, 0.0)
        for _ in range(round(cfg.warmup_s * rate)):
            sim.step(expert.act(state, zero))
            state = sim.sense()
        # one row per tick; columns follow _COLUMNS
        rows = np.empty((n, _WIDTH))
        twist = schedule.twist.tolist()
        lift = schedule.swing_height.tolist()
        clipped_ticks = 0
        fall_tick: int | None = None
        fall_reason: str | None = None
        reported = 0
        for k in range(n):
            reason = sim.fall_reason(state)
            if reason is not None:
                fall_tick, fall_reason = k, reason
                break
            push = push_at.get(k)
            if push is not None:
                sim.push(push, cfg.pushes.duration_s)
            phase = expert.phase
            cmd = twist[k]
            servo = expert.act(state, cmd, lift[k])
            push_now = sim.push_force
            tau, clipped = sim.step(servo)
            clipped_ticks += clipped
            s = state
            rows[k] = (
                s.q + s.dq + tau + s.feet + s.forces
                + [*s.gravity, *s.lin_b, *s.ang_b, *s.pos, *s.quat, *s.contact, *cmd, phase, *push_now]
            )  # fmt: skip
            state = sim.sense()
            if progress is not None and k + 1 - reported >= _PROGRESS_EVERY:
                progress(k + 1 - reported)
                reported = k + 1
    finally:
        sim.close()
    length = n if fall_tick is None else fall_tick
    if progress is not None and length > reported:
        progress(length - reported)
    rows = rows[:length]
    data = {name: rows[:, sl].reshape(length, *QUADRUPED.field(name).shape) for name, sl in _COLUMNS.items()}
    data["contact"] = data["contact"] > 0.5
    torque = np.abs(data["joint_torque"]) / _LIMITS if length else np.zeros((0, 12))
    meta: dict[str, object] = {
        "seed": int(seed),
        "index": index,
        "requested_ticks": n,
        "fell": fall_tick is not None,
        "fall_tick": fall_tick,
        "fall_reason": fall_reason,
        "clipped_ticks": int(clipped_ticks),
        "max_torque_ratio": float(torque.max()) if length else 0.0,
        "initial_heading": heading,
        "command_segments": [
            {"tick": t, "twist": list(target)}
            for t, target in zip(schedule.segment_starts, schedule.targets, strict=True)
            if t < length
        ],
        "pushes": [{"tick": t, "force": list(f), "duration_s": cfg.pushes.duration_s} for t, f in pushes if t < length],
    }
    return Episode(QUADRUPED, data, meta=meta)


def _column_slices() -> tuple[dict[str, slice], int]:
    order = ["joint_pos", "joint_vel", "joint_torque", "foot_pos", "contact_force", "gravity", "base_lin_vel",
             "base_ang_vel", "base_pos", "base_quat", "contact", "cmd_twist", "gait_phase", "push_force"]
    if sorted(order) != sorted(QUADRUPED.names):
        raise RuntimeError("trot rollout columns out of step with the QUADRUPED layout")
    slices, start = {}, 0
    for name in order:
        size = QUADRUPED.field(name).size
        slices[name] = slice(start, start + size)
        start += size
    return slices, start


_COLUMNS, _WIDTH = _column_slices()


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


# quality ---------------------------------------------------------------------------------------


def _heading_twist(ep: Episode) -> np.ndarray:
    """Base velocity (v_x, v_y in the heading frame, w_z world) per tick, shape (n, 3)."""
    rot = Rotation.from_quat(ep.data["base_quat"].astype(np.float64))
    v_w = rot.apply(ep.data["base_lin_vel"].astype(np.float64))
    w_w = rot.apply(ep.data["base_ang_vel"].astype(np.float64))
    yaw = rot.as_euler("ZYX")[:, 0]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v_w[:, 0] + s * v_w[:, 1], -s * v_w[:, 0] + c * v_w[:, 1], w_w[:, 2]], axis=1)


def _settled_mask(cmd: np.ndarray, push: np.ndarray, settle: int) -> np.ndarray:
    """Ticks ``settle`` or more ticks after the last command change and after the last push."""
    n = len(cmd)
    changed = np.zeros(n, dtype=bool)
    changed[1:] = np.any(cmd[1:] != cmd[:-1], axis=1)
    changed |= np.any(push != 0.0, axis=1)
    idx = np.arange(n)
    last = np.maximum.accumulate(np.where(changed, idx, -(settle + 1)))
    return idx - last >= settle


def trot_quality(episodes: list[Episode], settle_s: float = 0.5) -> dict[str, object]:
    """Quality metrics of trot episodes, JSON-able.

    Twist tracking errors are RMSEs over whole gait cycles (from ``gait_phase`` wrap to wrap) of the
    cycle-mean measured twist (v_x, v_y in the heading frame, w_z) minus the cycle-mean command,
    over cycles lying entirely ``settle_s`` or more after the last change of the command (a command
    ramp counts as changing on every tick) and after any push; ``None`` when no cycle qualifies.
    Contact agreement is the fraction of ticks in which FR and RL share a contact state and FL and
    RR do too; the duty factor is the
    mean fraction of ticks a foot is in contact. Torque clipping counts ticks where any joint hit
    its limit at any physics step (``meta['clipped_ticks']``; from the logged torques otherwise).
    """
    if not episodes:
        raise OscError("trot_quality needs at least one episode")
    rate = QUADRUPED.rate_hz
    settle = round(settle_s * rate)
    errors = []
    agree = contact_ticks = ticks = clipped = 0
    per_foot = np.zeros(4)
    max_ratio = 0.0
    falls = []
    for i, ep in enumerate(episodes):
        n = len(ep)
        ticks += n
        if ep.meta.get("fell"):
            falls.append(ep.meta.get("index", i))
        if n == 0:
            continue
        contact = ep.data["contact"]
        agree += int(np.sum((contact[:, 0] == contact[:, 3]) & (contact[:, 1] == contact[:, 2])))
        per_foot += contact.sum(axis=0)
        contact_ticks += n
        ratio = np.abs(ep.data["joint_torque"].astype(np.float64)) / _LIMITS
        max_ratio = max(max_ratio, float(ratio.max()))
        if "clipped_ticks" in ep.meta:
            clipped += int(ep.meta["clipped_ticks"])  # type: ignore[arg-type]
        else:
            clipped += int(np.sum(np.any(ratio >= 1.0 - 1e-6, axis=1)))
        cmd = ep.data["cmd_twist"].astype(np.float64)
        meas = _heading_twist(ep)
        ok = _settled_mask(cmd, ep.data["push_force"], settle)
        phase = ep.data["gait_phase"][:, 0]
        starts = np.flatnonzero(np.diff(phase) < -0.5) + 1
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            if ok[a:b].all():
                errors.append(meas[a:b].mean(axis=0) - cmd[a:b].mean(axis=0))
    err = np.array(errors).reshape(-1, 3)
    rmse = [float(x) for x in np.sqrt(np.mean(err**2, axis=0))] if len(err) else [None, None, None]
    duty = per_foot / max(contact_ticks, 1)
    return {
        "episodes": len(episodes),
        "ticks": int(ticks),
        "duration_s": ticks / rate,
        "falls": len(falls),
        "fallen_episodes": falls,
        "cycles_evaluated": len(err),
        "vx_rmse": rmse[0],
        "vy_rmse": rmse[1],
        "wz_rmse": rmse[2],
        "diagonal_contact_agreement": agree / max(contact_ticks, 1),
        "duty_factor": float(duty.mean()),
        "duty_factor_per_foot": {leg: float(d) for leg, d in zip(QUADRUPED.foot_names, duty, strict=True)},
        "torque_clip_fraction": clipped / max(ticks, 1),
        "max_torque_ratio": max_ratio,
    }
