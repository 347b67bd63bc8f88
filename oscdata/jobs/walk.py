"""Latent walking deployments: the A1 simulated under a trot model's latent walker, measured and logged.

A deployment (:func:`run_walking`) starts from rest: the trot expert walks for ``warmup_s``
(ramping to the run's first command over the first half), which fills the history window and
settles the gait; then the :class:`~oscdata.control.walking.LatentWalker` takes over for
``seconds``. Schedules and push times count from the hand-over; the log holds the warm-up too
(``run.json`` says where latent control starts) and logs the expert's clock as ``gait_phase``
during the warm-up, the drive phase / 2π (mod 1) after it. Metrics are measured on the simulated
robot (:func:`~oscdata.analysis.walking.walking_metrics`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import __version__
from ..analysis.walking import walking_metrics
from ..control.encoding import LatentPlan
from ..control.handover import HandOver
from ..control.injection import InjectionConfig
from ..control.schedules import Push, Schedule, parse_schedule
from ..control.tracking import TrackingConfig
from ..control.walking import DriveSchedule, LatentWalker
from ..drive import DriveAnalysis
from ..errors import ConfigError
from ..io.runlog import LatentLog, RunRecord, write_run
from ..layout import QUADRUPED, Episode
from ..model import LoadedModel
from ..progress import Progress
from ..sim.quadruped import QuadrupedSim, QuadrupedSimConfig
from ..sim.quadruped_rollout import HeadingPushes, QuadrupedController, rollout
from ..sim.trot_expert import ExpertController, TrotExpert, TrotExpertConfig
from .drive import ensure_drive


def _const(value: float | tuple[float, ...]) -> Schedule:
    return Schedule(np.atleast_2d(np.asarray(value, dtype=np.float64)))


@dataclass(frozen=True)
class WalkingConfig:
    """A deployment: how long, what command, how the drive is shaped, pushes, seed, servo and simulator.

    ``amplitude`` is in units of the model's natural drive amplitude, ``period`` in seconds (``None``:
    the natural period), ``stance_ticks`` the ε of Eq. 7–8; all are schedules over the run.
    """

    seconds: float = 20.0
    command: Schedule = field(default_factory=lambda: _const((0.3, 0.0, 0.0)))
    amplitude: Schedule = field(default_factory=lambda: _const(1.0))
    period: Schedule | None = None
    stance_ticks: Schedule = field(default_factory=lambda: _const(0.0))
    pushes: tuple[Push, ...] = ()
    seed: int = 0
    injection: InjectionConfig = field(default_factory=InjectionConfig)
    warmup_s: float = 2.0
    #: Metrics skip this much of the start of latent control (the hand-over transient).
    settle_s: float = 1.0
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    sim: QuadrupedSimConfig = field(default_factory=QuadrupedSimConfig)
    expert: TrotExpertConfig = field(default_factory=TrotExpertConfig)

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise ConfigError("run length", self.seconds, "positive (s)")
        if self.command.dims != 3:
            raise ConfigError("command schedule", str(self.command), "3 components (vx,vy,wz)")
        for name in ("amplitude", "stance_ticks"):
            s = getattr(self, name)
            if s.dims != 1 or float(s.knots.min()) < 0:
                raise ConfigError(name, str(s), "a schedule of numbers >= 0")
        if self.period is not None and (self.period.dims != 1 or not float(self.period.knots.min()) > 0):
            raise ConfigError("period", str(self.period), "a schedule of positive numbers (seconds)")
        if self.warmup_s < 0 or self.settle_s < 0:
            raise ConfigError("warm-up and settle times", (self.warmup_s, self.settle_s), ">= 0 s")
        if self.sim.rate_hz != QUADRUPED.rate_hz:
            raise ConfigError("sim rate", self.sim.rate_hz, f"the quadruped layout's {QUADRUPED.rate_hz} Hz")
        for p in self.pushes:
            if p.time_s > self.seconds:
                raise ConfigError("push time", p.time_s, f"not after the end of the {self.seconds:g} s run")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form for ``run.json``."""
        inj = self.injection
        return {
            "seconds": self.seconds, "command": str(self.command), "amplitude": str(self.amplitude),
            "period": None if self.period is None else str(self.period), "stance_ticks": str(self.stance_ticks),
            "pushes": [p.to_dict() for p in self.pushes], "seed": self.seed, "injection": inj.mode,
            "lock_harmonics": inj.lock_harmonics, "lock_cycles": inj.lock_cycles, "lock_fade": inj.lock_fade,
            "lock_centre": inj.lock_centre, "warmup_s": self.warmup_s,
            "settle_s": self.settle_s, "tracking": asdict(self.tracking), "sim": asdict(self.sim),
        }


def walking_config(*, seconds: float = 20.0, command: str = "0.3,0,0", amplitude: str = "1.0",
                   period: str | None = None, stance_ticks: str = "0", pushes: tuple[Push, ...] = (),
                   seed: int = 0, injection: str | InjectionConfig = "lock", **kwargs: Any) -> WalkingConfig:
    """A :class:`WalkingConfig` from option strings (schedules as in :mod:`oscdata.control.schedules`)."""
    return WalkingConfig(
        seconds=seconds,
        command=parse_schedule(command, "--command", dims=3),
        amplitude=parse_schedule(amplitude, "--amplitude", minimum=0.0),
        period=None if period is None else parse_schedule(period, "--period", positive=True),
        stance_ticks=parse_schedule(stance_ticks, "--stance-ticks", minimum=0.0),
        pushes=tuple(pushes), seed=seed,
        injection=injection if isinstance(injection, InjectionConfig) else InjectionConfig(mode=injection),  # type: ignore[arg-type]
        **kwargs)


def with_tracking(config: WalkingConfig, **settings: Any) -> WalkingConfig:
    """A copy of ``config`` with some tracking settings replaced."""
    return replace(config, tracking=replace(config.tracking, **settings))


@dataclass
class WalkingRun:
    """A finished deployment: the logged episode (warm-up included), its latents, metrics and run info."""

    episode: Episode
    latent: LatentLog
    metrics: dict[str, Any]
    info: RunRecord

    @property
    def start_tick(self) -> int:
        """The first tick under latent control."""
        return int(self.info["latent_start_tick"])


def _drive_schedule(cfg: WalkingConfig, drive: DriveAnalysis, n_drive: int, rate: int) -> DriveSchedule:
    amplitude = cfg.amplitude.per_tick(n_drive)[:, 0] * drive.amplitude
    period_s = cfg.period.per_tick(n_drive)[:, 0] if cfg.period is not None else np.full(n_drive, drive.period_s)
    stance = np.rint(cfg.stance_ticks.per_tick(n_drive)[:, 0]).astype(np.int64)
    return DriveSchedule(amplitude, period_s * rate, stance)


def _commands(cfg: WalkingConfig, n_warm: int, n_drive: int) -> np.ndarray:
    """The twist per tick: ramping to the first command over the first half of the warm-up, then scheduled."""
    commands = cfg.command.per_tick(n_drive)
    ramp = max(1, n_warm // 2)
    warm = np.stack([commands[0] * min(1.0, k / ramp) for k in range(n_warm)])
    return np.concatenate([warm, commands])


def warmup_ticks(config: WalkingConfig, loaded: LoadedModel) -> int:
    """Ticks of expert warm-up before latent control: ``warmup_s``, and at least one full history window."""
    return max(round(config.warmup_s * QUADRUPED.rate_hz), loaded.spec.past_ticks + 2)


def run_walking(loaded: LoadedModel, drive: DriveAnalysis, config: WalkingConfig | None = None,
                progress: Progress | None = None,
                instrument: Callable[[QuadrupedController], QuadrupedController] | None = None) -> WalkingRun:
    """Simulate one deployment of a trot model (see the module docstring) and compute its metrics.

    ``instrument`` wraps the controller the rollout steps (the expert warm-up handing over to the
    latent walker), e.g. to time its ticks.
    """
    cfg = config or WalkingConfig()
    rate = QUADRUPED.rate_hz
    n_warm = warmup_ticks(cfg, loaded)
    n_drive = round(cfg.seconds * rate)
    walker = LatentWalker(LatentPlan(loaded), drive, _drive_schedule(cfg, drive, n_drive, rate), start_tick=n_warm,
                          injection=cfg.injection, tracking=cfg.tracking)
    pushes = HeadingPushes({n_warm + min(n_drive - 1, round(p.time_s * rate)): (p.force_n, p.direction_deg,
                                                                                 p.duration_s)
                            for p in cfg.pushes})
    heading = float(np.random.default_rng(cfg.seed).uniform(-math.pi, math.pi))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    started = time.perf_counter()
    sim = QuadrupedSim(cfg.sim)
    try:
        sim.reset(base_yaw=heading)
        expert = TrotExpert(cfg.expert, rate)
        expert.reset(sim.sense())
        controller: QuadrupedController = HandOver(ExpertController(expert), walker)
        if instrument is not None:
            controller = instrument(controller)
        run = rollout(sim, controller, n_warm + n_drive, _commands(cfg, n_warm, n_drive), pushes=pushes,
                      progress=progress, progress_every=200)
    finally:
        sim.close()
        torch.set_num_threads(threads)
    wall = time.perf_counter() - started
    reason = run.fall_reason
    if run.fall_tick is not None and run.fall_tick < n_warm:
        reason = f"during the expert warm-up: {reason}"
    meta = {"seed": cfg.seed, "initial_heading": heading, "fell": run.fell, "fall_tick": run.fall_tick,
            "fall_reason": reason, "warmup_ticks": n_warm, "controller": "latent walking"}
    episode = run.episode(task="latent-space walking with an injected drive", meta=meta)
    latent = LatentLog(**walker.latents(max(0, run.ticks - n_warm)))
    info = _run_info(loaded, drive, cfg, walker, run.ticks, n_warm, wall)
    metrics = walking_metrics(episode, latent.columns(), drive, start_tick=n_warm, settle_s=cfg.settle_s,
                              requested_ticks=n_warm + n_drive)
    return WalkingRun(episode, latent, metrics, info)


def _run_info(loaded: LoadedModel, drive: DriveAnalysis, cfg: WalkingConfig, walker: LatentWalker, ticks: int,
              n_warm: int, wall: float) -> RunRecord:
    rate = QUADRUPED.rate_hz
    return {
        "format": "oscdata-run-v1",
        "controller": "latent walking",
        "model_id": loaded.model_id,
        "model_path": str(loaded.path),
        "drive": drive.to_dict(),
        "config": cfg.to_dict(),
        "latent_start_tick": n_warm,
        "warmup": {"controller": "trot expert", "ticks": n_warm,
                   "note": "expert trot ramping to the first command; fills the history window"},
        "initial_drive_phase": walker.phase0,
        "gait_phase": "the expert's clock during the warm-up, the drive phase / 2π (mod 1) under latent control",
        "gait_lock": None if walker.lock is None else walker.lock.to_dict(),
        "latent_stamp": "each /latent message carries the stamp of its window's anchor, the tick before the "
                        "one it controls",
        "ticks": ticks,
        "wall_s": wall,
        "real_time_factor": (ticks / rate) / wall if wall > 0 else None,
        "package_version": __version__,
    }


def deploy_trot(model: str | Path, out: str | Path, config: WalkingConfig | None = None, *,
                root: str | Path = "models", dataset: str | Path | None = None,
                progress: Progress | None = None) -> tuple[WalkingRun, Path]:
    """Run a walking deployment and write its run directory (``run.mcap``, ``metrics.json``, ``run.json``).

    Analyses (and stores) the model's drive first if it has none yet.
    """
    loaded, drive, analysed = ensure_drive(model, root=root, dataset=dataset)
    run = run_walking(loaded, drive, config, progress)
    run.info["drive_analysed_now"] = analysed
    path = write_run(out, run.episode, run.latent, run.metrics, run.info)
    return run, path
