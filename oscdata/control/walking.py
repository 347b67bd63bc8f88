"""Closed-loop walking of the A1 in latent space: encode the live history, inject the drive, decode, track.

Every 400 Hz tick k of a deployment:

1. the rows of ticks up to k−1 are complete (the torque of a tick is only known once it has been
   applied), so the Eq. 1 window anchored at k−1 is built from them with the same
   :class:`~oscdata.windows.WindowFeaturizer` and float32 rows a dataset logs, and encoded (μ);
2. the drive dimension of μ is overwritten with ``center + A sin³(φ)`` from the
   :class:`~oscdata.drive.WalkingDrive` state machine (Eq. 6–8), A, T and ε scheduled over the
   run. With the ``lock`` injection (the default) the gait component of every other dimension is
   first moved to the drive's phase (:mod:`~oscdata.control.walking_lock`): in a latent space
   where the gait oscillation is spread over all dimensions, the drive dimension alone only
   partly sets the gait (the others keep the robot's own phase and size). The cycle scales with
   the drive's amplitude about its full-support latent, so a drive ramped to zero holds all four
   feet down and the robot halts (Fig. 8d of the paper). ``dim`` overwrites the drive dimension only;
3. the latent and the commanded twist are decoded into X̂^+ (the states at k−1, k+3, …) and the
   performance predictor's contact probabilities;
4. a tracker (:mod:`~oscdata.control.walking_wbc`) follows the plan at the current tick,
   interpolating between the decoder's samples: by default a whole-body-controller analogue
   (stance force QP on the decoded base motion, joint PD on the decoded swing-leg angles), or
   joint PD with the decoded torques as feed-forward.

The latent of tick k is logged with the stamp of its window's anchor, k−1, so encoding the logged
rows again (:mod:`oscdata.control.replay`) reproduces it exactly.

A run starts from rest: the trot expert walks for ``warmup_s`` (ramping to the run's first
command over the first half), which fills the history window and settles the gait. The drive's
phase at the hand-over is the phase of the natural-frequency component of the drive dimension
encoded over the last natural period of the warm-up (with ``lock``, the gait component is fitted
on its last ``lock_cycles`` periods). Schedules and push times count from the hand-over; the log
holds the warm-up too (``run.json`` says where latent control starts) and logs the expert's clock
as ``gait_phase`` during the warm-up, φ/2π (mod 1) of the drive after it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import __version__
from ..drive import DriveAnalysis, WalkingDrive, analyse_drive, phase_lag_deg
from ..errors import OscError
from ..io.dataset import Dataset
from ..layout import QUADRUPED, Episode
from ..model import LoadedModel, load, set_drive
from ..sim.quadruped import TOE_RADIUS, QuadrupedSim, QuadrupedSimConfig
from ..sim.trot_expert import TrotExpert, TrotExpertConfig
from ..windows import WindowFeaturizer
from ..windows.frames import quat_to_matrix
from ..windows.index import split_episodes
from .encoding import encode_episodes, encode_rows
from .runlog import LatentLog, write_run
from .schedules import Push, Schedule, parse_schedule
from .walking_lock import CENTRES, GaitComponent
from .walking_wbc import TrackingConfig, make_tracker

#: Called with the number of ticks simulated since the previous call.
Progress = Callable[[int], None]
_PROGRESS_EVERY = 200


# -- drive analysis ----------------------------------------------------------------------------------

def analyse_model_drive(loaded: LoadedModel, dataset: str | Path, *, minutes: float = 8.0,
                        progress: Progress | None = None) -> DriveAnalysis:
    """Find the drive dimension of a trained walking model from its training data.

    Encodes (μ, at the encoder rate) the windows of the dataset's training-split episodes, up to
    ``minutes`` of data, and runs :func:`~oscdata.drive.analyse_drive` on the latent trajectories.
    """
    spec = loaded.spec
    ds = Dataset(dataset)
    if ds.layout.robot != spec.robot:
        raise OscError(f"{dataset} holds {ds.layout.robot} data, the model is for the {spec.robot}")
    if not minutes > 0:
        raise OscError(f"drive analysis needs a positive amount of data, got {minutes} min")
    train, _ = split_episodes(ds.num_episodes, spec.val_fraction, spec.split_seed)
    budget = round(minutes * 60 * ds.layout.rate_hz)
    latents: list[np.ndarray] = []
    used = 0
    for i in train:
        if used >= budget:
            break
        ep = ds.episode(int(i))
        if len(ep) < spec.past_ticks + 1:
            continue
        ep = ep.slice(0, min(len(ep), budget - used + spec.past_ticks))
        used += len(ep)
        latents += encode_episodes(loaded, [ep])[0]
        if progress is not None:
            progress(len(ep))
    if not latents:
        raise OscError(f"{dataset}: no training episode is long enough for one window ({spec.past_ticks + 1} ticks)")
    return analyse_drive(latents, ds.layout.rate_hz / spec.stride)


def training_dataset(loaded: LoadedModel) -> Path | None:
    """The dataset a model was trained on, if its recorded path still exists."""
    training = json.loads((loaded.path / "training.json").read_text())
    path = training.get("dataset", {}).get("path")
    if path and (Path(path) / "manifest.json").is_file():
        return Path(path)
    return None


def ensure_drive(model: str | Path, *, root: str | Path = "models", dataset: str | Path | None = None,
                 minutes: float = 8.0, progress: Progress | None = None) -> tuple[LoadedModel, DriveAnalysis, bool]:
    """The model and its drive analysis, running and storing the analysis first if the model has none.

    Returns ``(model, analysis, analysed_now)``; ``dataset`` defaults to the model's training dataset.
    """
    loaded = load(model, root)
    if loaded.drive:
        return loaded, DriveAnalysis.from_dict(dict(loaded.drive)), False
    source = Path(dataset) if dataset is not None else training_dataset(loaded)
    if source is None:
        raise OscError(f"model {loaded.model_id} has no drive analysis and its training dataset is not found; "
                       "pass the dataset to analyse it on")
    analysis = analyse_model_drive(loaded, source, minutes=minutes, progress=progress)
    set_drive(loaded.path, analysis.to_dict())
    return load(loaded.path), analysis, True


# -- configuration -----------------------------------------------------------------------------------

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
    #: ``dim``: overwrite the drive dimension only (Eq. 6); ``lock``: also move the gait component of
    #: every other dimension to the drive's phase (:mod:`oscdata.control.walking_lock`)
    injection: str = "lock"
    lock_harmonics: int = 3
    #: natural periods of the warm-up the gait component is fitted on
    lock_cycles: float = 3.0
    #: below this relative amplitude the encoder's non-gait feedback fades out with the drive, so a
    #: drive at zero holds the gait's full-support latent (the robot stands) instead of latents of a
    #: robot standing still, which the training data of a trotting expert never showed; with the
    #: default the feedback scales with the drive's amplitude below the natural one (a shrinking
    #: cycle is not swamped by the deviations of a gait it no longer drives)
    lock_fade: float = 1.0
    #: what the locked cycle scales about: ``support`` (its full-support latent) or ``mean``
    lock_centre: str = "support"
    warmup_s: float = 2.0
    #: Metrics skip this much of the start of latent control (the hand-over transient).
    settle_s: float = 1.0
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    sim: QuadrupedSimConfig = field(default_factory=QuadrupedSimConfig)
    expert: TrotExpertConfig = field(default_factory=TrotExpertConfig)

    def __post_init__(self) -> None:
        if not self.seconds > 0:
            raise OscError(f"run length must be positive, got {self.seconds} s")
        if self.command.dims != 3:
            raise OscError(f"the command schedule needs 3 components (vx,vy,wz), got {self.command.dims}")
        for name in ("amplitude", "stance_ticks"):
            s = getattr(self, name)
            if s.dims != 1 or float(s.knots.min()) < 0:
                raise OscError(f"{name} must be a schedule of numbers >= 0")
        if self.period is not None and (self.period.dims != 1 or not float(self.period.knots.min()) > 0):
            raise OscError("period must be a schedule of positive numbers (seconds)")
        if self.injection not in ("dim", "lock"):
            raise OscError(f"injection must be dim or lock, got {self.injection!r}")
        if self.lock_centre not in CENTRES:
            raise OscError(f"lock centre must be one of {', '.join(CENTRES)}, got {self.lock_centre!r}")
        if self.warmup_s < 0 or self.settle_s < 0:
            raise OscError("warm-up and settle times must be >= 0 s")
        if self.sim.rate_hz != QUADRUPED.rate_hz:
            raise OscError(f"the quadruped layout logs at {QUADRUPED.rate_hz} Hz, sim rate is {self.sim.rate_hz}")
        for p in self.pushes:
            if p.time_s > self.seconds:
                raise OscError(f"push at {p.time_s:g} s is after the end of the {self.seconds:g} s run")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form for ``run.json``."""
        return {
            "seconds": self.seconds, "command": str(self.command), "amplitude": str(self.amplitude),
            "period": None if self.period is None else str(self.period), "stance_ticks": str(self.stance_ticks),
            "pushes": [p.to_dict() for p in self.pushes], "seed": self.seed, "injection": self.injection,
            "lock_harmonics": self.lock_harmonics, "lock_cycles": self.lock_cycles, "lock_fade": self.lock_fade,
            "lock_centre": self.lock_centre,
            "warmup_s": self.warmup_s,
            "settle_s": self.settle_s, "tracking": asdict(self.tracking), "sim": asdict(self.sim),
        }


def walking_config(*, seconds: float = 20.0, command: str = "0.3,0,0", amplitude: str = "1.0",
                   period: str | None = None, stance_ticks: str = "0", pushes: tuple[Push, ...] = (),
                   seed: int = 0, **kwargs: Any) -> WalkingConfig:
    """A :class:`WalkingConfig` from option strings (schedules as in :mod:`oscdata.control.schedules`)."""
    return WalkingConfig(
        seconds=seconds,
        command=parse_schedule(command, "--command", dims=3),
        amplitude=parse_schedule(amplitude, "--amplitude", minimum=0.0),
        period=None if period is None else parse_schedule(period, "--period", positive=True),
        stance_ticks=parse_schedule(stance_ticks, "--stance-ticks", minimum=0.0),
        pushes=tuple(pushes), seed=seed, **kwargs)


# -- the loop ----------------------------------------------------------------------------------------

@dataclass
class WalkingRun:
    """A finished deployment: the logged episode (warm-up included), its latents, metrics and run info."""

    episode: Episode
    latent: LatentLog
    metrics: dict[str, Any]
    info: dict[str, Any]

    @property
    def start_tick(self) -> int:
        """The first tick under latent control."""
        return int(self.info["latent_start_tick"])


class _Plan:
    """Batch-1 encode → inject → decode → contact prediction, with the tensors it reuses."""

    def __init__(self, loaded: LoadedModel) -> None:
        s = loaded.stats
        self.model, self.stats = loaded.model, s
        self.y_mean, self.y_std = torch.from_numpy(s.y_mean), torch.from_numpy(s.y_std)

    @torch.inference_mode()
    def encode(self, window: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(μ, log σ²) of one raw window ``(N, Fin)``."""
        # the same normalisation as the batched encoder of replays, so a replay reproduces μ
        mu, logvar = self.model.encode(torch.from_numpy(self.stats.x(window[None])))
        return mu[0].numpy(), logvar[0].numpy()

    @torch.inference_mode()
    def decode(self, z: np.ndarray, action: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(denormalised X̂^+ ``(M+1, Ftgt)``, contact probabilities ``(J, C)`` or None) of a latent."""
        zt = torch.from_numpy(np.asarray(z, dtype=np.float32)[None])
        y = self.model.decode(zt, torch.from_numpy(self.stats.a(action[None])))[0] * self.y_std + self.y_mean
        contact = torch.sigmoid(self.model.predict_contacts(zt)[0]).numpy() if self.model.has_predictor else None
        return y.numpy(), contact


def initial_phase(mu_drive: np.ndarray, ticks: np.ndarray, period_ticks: float, at_tick: int) -> float:
    """The drive phase at ``at_tick`` matching an encoded drive dimension: the phase of its component
    at the natural frequency (least squares on sin, cos and a constant), in [0, 2π)."""
    w = 2.0 * math.pi / period_ticks
    t = np.asarray(ticks, dtype=np.float64)
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(mu_drive, dtype=np.float64), rcond=None)
    return float((w * at_tick + math.atan2(b, a)) % (2.0 * math.pi))


def _heading(quat: tuple[float, float, float, float]) -> float:
    x, y, z, w = quat
    return math.atan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (y * y + z * z))


def run_walking(loaded: LoadedModel, drive: DriveAnalysis, config: WalkingConfig | None = None,
                progress: Progress | None = None) -> WalkingRun:
    """Simulate one deployment of a trot model (see the module docstring) and compute its metrics."""
    cfg = config or WalkingConfig()
    spec = loaded.spec
    if spec.robot != QUADRUPED.robot:
        raise OscError(f"model {loaded.model_id} is a {spec.robot} model; walking needs an {QUADRUPED.robot} one")
    if not 0 <= drive.dim < loaded.model.latent_dim:
        raise OscError(f"drive dimension {drive.dim} is outside the model's {loaded.model.latent_dim}-D latent")
    layout = QUADRUPED
    rate = layout.rate_hz
    fz = WindowFeaturizer(spec)
    tracker = make_tracker(spec, cfg.tracking, rate)
    n_warm = max(round(cfg.warmup_s * rate), spec.past_ticks + 2)
    n_drive = round(cfg.seconds * rate)
    n_total = n_warm + n_drive

    commands = cfg.command.per_tick(n_drive)
    amplitude = cfg.amplitude.per_tick(n_drive)[:, 0] * drive.amplitude
    period_s = (cfg.period.per_tick(n_drive)[:, 0] if cfg.period is not None
                else np.full(n_drive, drive.period_s))
    period_ticks = period_s * rate
    stance_ticks = np.rint(cfg.stance_ticks.per_tick(n_drive)[:, 0]).astype(np.int64)
    push_at: dict[int, Push] = {}
    for p in cfg.pushes:
        push_at[min(n_drive - 1, round(p.time_s * rate))] = p

    slices = layout.slices(layout.names)
    width = layout.width(layout.names)
    p_cols, quat_cols = slices["base_pos"], slices["base_quat"]
    raw_cols = np.concatenate([np.arange(slices[n].start, slices[n].stop) for n in fz.raw_fields])
    log = np.zeros((n_total, width), dtype=np.float32)
    base = np.zeros((n_total + spec.future_ticks + 1, fz.width), dtype=np.float32)

    d = loaded.model.latent_dim
    mus = np.zeros((n_drive, d), dtype=np.float32)
    logvars = np.zeros((n_drive, d), dtype=np.float32)
    zs = np.zeros((n_drive, d), dtype=np.float32)
    drive_values = np.zeros((n_drive, 1), dtype=np.float32)
    phases = np.zeros(n_drive, dtype=np.float64)
    counters = np.zeros(n_drive, dtype=np.uint32)

    rng = np.random.default_rng(cfg.seed)
    heading = float(rng.uniform(-math.pi, math.pi))
    plan = _Plan(loaded)
    sim = QuadrupedSim(cfg.sim)
    fall_tick: int | None = None
    fall_reason: str | None = None
    phase0 = 0.0
    lock: GaitComponent | None = None
    reported = 0
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    started = time.perf_counter()
    try:
        sim.reset(base_yaw=heading)
        expert = TrotExpert(cfg.expert, rate)
        state = sim.sense()
        expert.reset(state)

        def record(k: int, s: Any, tau: list[float], cmd: Any, phase: float, push: tuple[float, float, float]) -> None:
            row = log[k]
            row[slices["joint_pos"]] = s.q
            row[slices["joint_vel"]] = s.dq
            row[slices["joint_torque"]] = tau
            row[slices["foot_pos"]] = s.feet
            row[slices["contact_force"]] = s.forces
            row[slices["gravity"]] = s.gravity
            row[slices["base_lin_vel"]] = s.lin_b
            row[slices["base_ang_vel"]] = s.ang_b
            row[slices["base_pos"]] = s.pos
            row[slices["base_quat"]] = s.quat
            row[slices["contact"]] = s.contact
            row[slices["cmd_twist"]] = cmd
            row[slices["gait_phase"]] = phase
            row[slices["push_force"]] = push
            base[k] = row[raw_cols]
            if k == 0:
                base[1:] = base[0]  # rows after the newest stay valid poses for the featurizer's gather

        ramp = max(1, n_warm // 2)
        for k in range(n_warm):
            reason = sim.fall_reason(state)
            if reason is not None:
                fall_tick, fall_reason = k, f"during the expert warm-up: {reason}"
                break
            cmd = commands[0] * min(1.0, k / ramp)
            phase = expert.phase
            tau, _ = sim.step(expert.act(state, cmd))
            record(k, state, tau, cmd, phase, (0.0, 0.0, 0.0))
            state = sim.sense()
            if progress is not None and k + 1 - reported >= _PROGRESS_EVERY:
                progress(k + 1 - reported)
                reported = k + 1

        if fall_tick is None:
            # phase of the drive dimension over the last natural period of the warm-up
            last = n_warm - 1
            cycles = cfg.lock_cycles if cfg.injection == "lock" else 1.0
            n_fit = min(round(cycles * drive.period_ticks(rate)), last - spec.past_ticks + 1)
            anchors = np.arange(last - n_fit + 1, last + 1)
            mu_fit, _ = encode_rows(loaded, fz, base[:n_warm], anchors)
            # the first injected latent is the one of the window anchored at the last warm-up tick
            phase0 = initial_phase(mu_fit[:, drive.dim], anchors, drive.period_ticks(rate), last)
            if cfg.injection == "lock":
                psi = phase0 - 2 * math.pi / drive.period_ticks(rate) * (last - anchors)
                lock = GaitComponent.fit(mu_fit, psi, cfg.lock_harmonics)
            walker = WalkingDrive(phase=phase0, at_multiple=None)
            center = drive.center
            for i in range(n_drive):
                k = n_warm + i
                reason = sim.fall_reason(state)
                if reason is not None:
                    fall_tick, fall_reason = k, reason
                    break
                p = push_at.get(i)
                if p is not None:
                    sim.push(p.vector(_heading(state.quat)), p.duration_s)
                window = fz.inputs(base, np.array([k - 1]))[0]
                phases[i], counters[i] = walker.phase, walker.stance_counter
                value = center + walker.step(float(amplitude[i]), float(period_ticks[i]), int(stance_ticks[i]))
                cmd = commands[i]
                mu, lv = plan.encode(window)
                if lock is not None:
                    rel = amplitude[i] / drive.amplitude
                    fb = min(1.0, rel / cfg.lock_fade) if cfg.lock_fade > 0 else 1.0
                    z = lock.lock(mu, phases[i], rel, fb, cfg.lock_centre).astype(np.float32)
                else:
                    z = mu.copy()
                z[drive.dim] = value
                y, contact = plan.decode(z, cmd.astype(np.float32))
                mus[i], logvars[i], zs[i], drive_values[i, 0] = mu, lv, z, value
                c0 = k - 1 - spec.past_ticks
                frame = (log[c0, p_cols].astype(np.float64),
                         quat_to_matrix(log[c0, quat_cols].astype(np.float64)))
                servo = tracker.command(state, y, contact, frame)
                push_now = sim.push_force
                tau, _ = sim.step(servo)
                record(k, state, tau, cmd, (phases[i] / (2 * math.pi)) % 1.0, push_now)
                state = sim.sense()
                if progress is not None and k + 1 - reported >= _PROGRESS_EVERY:
                    progress(k + 1 - reported)
                    reported = k + 1
    finally:
        sim.close()
        torch.set_num_threads(threads)
    wall = time.perf_counter() - started
    length = n_total if fall_tick is None else fall_tick
    if progress is not None and length > reported:
        progress(length - reported)
    n_lat = max(0, length - n_warm)
    data: dict[str, np.ndarray] = {}
    for f in layout.fields:
        data[f.name] = log[:length, slices[f.name]].reshape(length, *f.shape)
    data["contact"] = data["contact"] > 0.5
    meta = {
        "seed": cfg.seed, "initial_heading": heading, "fell": fall_tick is not None, "fall_tick": fall_tick,
        "fall_reason": fall_reason, "warmup_ticks": n_warm, "controller": "latent walking",
    }
    episode = Episode(layout, data, task="latent-space walking with an injected drive", meta=meta)
    latent = LatentLog(
        mu=mus[:n_lat], log_var=logvars[:n_lat], z=zs[:n_lat], drive_dims=np.array([drive.dim], dtype=np.uint32),
        drive_value=drive_values[:n_lat], phase=phases[:n_lat], stance_counter=counters[:n_lat],
        stamps_ns=(np.arange(n_warm, n_warm + n_lat, dtype=np.int64) - 1) * layout.period_ns)
    info = {
        "format": "oscdata-run-v1",
        "controller": "latent walking",
        "model_id": loaded.model_id,
        "model_path": str(loaded.path),
        "drive": drive.to_dict(),
        "config": cfg.to_dict(),
        "latent_start_tick": n_warm,
        "warmup": {"controller": "trot expert", "ticks": n_warm,
                   "note": "expert trot ramping to the first command; fills the history window"},
        "initial_drive_phase": phase0,
        "gait_phase": "the expert's clock during the warm-up, the drive phase / 2π (mod 1) under latent control",
        "gait_lock": None if lock is None else lock.to_dict(),
        "latent_stamp": "each /latent message carries the stamp of its window's anchor, the tick before the "
                        "one it controls",
        "ticks": length,
        "wall_s": wall,
        "real_time_factor": (length / rate) / wall if wall > 0 else None,
        "package_version": __version__,
    }
    metrics = walking_metrics(episode, latent, drive, start_tick=n_warm, settle_s=cfg.settle_s,
                              requested_ticks=n_total)
    return WalkingRun(episode, latent, metrics, info)


# -- metrics -----------------------------------------------------------------------------------------

def heading_velocity(episode: Episode) -> np.ndarray:
    """Base velocity per tick ``(T, 3)``: v_x, v_y in the heading frame (yaw only) and v_z, world axes."""
    rot = quat_to_matrix(episode.data["base_quat"].astype(np.float64))
    v_w = np.einsum("tij,tj->ti", rot, episode.data["base_lin_vel"].astype(np.float64))
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v_w[:, 0] + s * v_w[:, 1], -s * v_w[:, 0] + c * v_w[:, 1], v_w[:, 2]], axis=1)


def toe_heights(episode: Episode) -> np.ndarray:
    """Height of each toe's lowest point above the ground ``(T, 4)`` (0 when it touches)."""
    rot = quat_to_matrix(episode.data["base_quat"].astype(np.float64))
    feet = episode.data["foot_pos"].astype(np.float64)
    z = episode.data["base_pos"][:, None, 2].astype(np.float64) + np.einsum("tj,tfj->tf", rot[:, 2], feet)
    return z - TOE_RADIUS


def debounce(contact: np.ndarray, min_ticks: int) -> np.ndarray:
    """Contact states ``(T, F)`` with every run shorter than ``min_ticks`` (in or out of contact, not at
    either end) flipped to its neighbours' state, so single-tick chatter is neither a step nor a landing."""
    out = np.array(contact, dtype=bool, copy=True)
    for f in range(out.shape[1]):
        c = out[:, f]
        edges = np.flatnonzero(c[1:] != c[:-1]) + 1
        starts = np.concatenate([[0], edges])
        ends = np.concatenate([edges, [len(c)]])
        for a, b in zip(starts[1:-1], ends[1:-1], strict=True):
            if b - a < min_ticks:
                c[a:b] = c[a - 1]
    return out


def touchdowns(contact: np.ndarray, min_ticks: int = 8) -> list[np.ndarray]:
    """Ticks at which each foot lands, after :func:`debounce` with ``min_ticks``."""
    c = debounce(contact, min_ticks)
    return [np.flatnonzero(c[1:, f] & ~c[:-1, f]) + 1 for f in range(c.shape[1])]


def step_frequency(contact: np.ndarray, rate_hz: float, min_ticks: int = 8) -> float | None:
    """Steps per second per foot from first to last touchdown, averaged over the feet (None without two)."""
    freqs = []
    for t in touchdowns(contact, min_ticks):
        if len(t) >= 2:
            freqs.append((len(t) - 1) / ((t[-1] - t[0]) / rate_hz))
    return float(np.mean(freqs)) if freqs else None


def walking_metrics(episode: Episode, latent: LatentLog, drive: DriveAnalysis, *, start_tick: int,
                    settle_s: float = 1.0, requested_ticks: int | None = None) -> dict[str, Any]:
    """Metrics of a deployment over the latent-controlled ticks after ``settle_s`` (see ``metrics.json``).

    Forward speed is the base velocity along the heading (world frame, yaw only); swing-foot height
    the toe height above the ground averaged over the ticks each foot is out of contact; step
    frequency touchdowns per second per foot; the secondary lag how many degrees the secondary
    latent dimension's μ lags the drive value at the drive's mean frequency (``phase_lag_deg``);
    final speed the base's horizontal displacement over the last second divided by that second.
    """
    rate = episode.layout.rate_hz
    n = len(episode)
    fell = bool(episode.meta.get("fell"))
    fall_tick = episode.meta.get("fall_tick")
    a = min(n, start_tick + round(settle_s * rate))
    out: dict[str, Any] = {
        "fell": fell,
        "fall_time_s": None if fall_tick is None else (int(fall_tick) - start_tick) / rate,
        "fall_reason": episode.meta.get("fall_reason"),
        "duration_s": max(0, n - start_tick) / rate,
        "requested_s": None if requested_ticks is None else (requested_ticks - start_tick) / rate,
        "measured_from_s": (a - start_tick) / rate,
    }
    keys = ("mean_forward_speed_mps", "mean_lateral_speed_mps", "mean_base_vx_mps", "mean_command_vx_mps",
            "mean_swing_foot_height_m", "mean_swing_apex_m", "step_frequency_hz", "drive_frequency_hz",
            "secondary_dim", "secondary_lag_deg", "final_speed_mps", "final_forward_speed_mps", "lag_deg_per_dim")
    out |= dict.fromkeys(keys)
    if n - a < rate // 4:
        return out
    seg = slice(a, n)
    vel = heading_velocity(episode)
    out["mean_forward_speed_mps"] = float(vel[seg, 0].mean())
    out["mean_lateral_speed_mps"] = float(vel[seg, 1].mean())
    out["mean_base_vx_mps"] = float(episode.data["base_lin_vel"][seg, 0].astype(np.float64).mean())
    out["mean_command_vx_mps"] = float(episode.data["cmd_twist"][seg, 0].astype(np.float64).mean())
    contact = episode.data["contact"][seg]
    heights = toe_heights(episode)[seg]
    air = ~contact
    out["mean_swing_foot_height_m"] = float(heights[air].mean()) if air.any() else 0.0
    apexes = []
    steps = debounce(contact, 8)
    for f in range(4):
        c = steps[:, f]
        lifts = np.flatnonzero(~c[1:] & c[:-1]) + 1
        lands = np.flatnonzero(c[1:] & ~c[:-1]) + 1
        for lo in lifts:
            hi = lands[lands > lo]
            if len(hi):
                apexes.append(heights[lo:hi[0], f].max())
    out["mean_swing_apex_m"] = float(np.mean(apexes)) if apexes else 0.0
    out["step_frequency_hz"] = step_frequency(contact, rate)
    last = slice(max(a, n - rate), n)
    pos = episode.data["base_pos"][last].astype(np.float64)
    dt_last = (last.stop - last.start - 1) / rate
    if dt_last > 0:
        disp = pos[-1, :2] - pos[0, :2]
        out["final_speed_mps"] = float(np.hypot(*disp) / dt_last)
        out["final_forward_speed_mps"] = float(vel[last, 0].mean())
    la = a - start_tick
    lat_n = len(latent)
    if lat_n - la >= rate // 4:
        ph = latent.phase[la:]
        cycles = (ph[-1] - ph[0]) / (2 * math.pi)
        if cycles > 0.5:
            f = cycles / ((len(ph) - 1) / rate)
            out["drive_frequency_hz"] = float(f)
            dv = latent.drive_value[la:, 0].astype(np.float64)
            lags = {}
            for dim in range(latent.mu.shape[1]):
                if dim != drive.dim:
                    lags[str(dim)] = phase_lag_deg(dv, latent.mu[la:, dim].astype(np.float64), f, rate)
            out["lag_deg_per_dim"] = lags
            out["secondary_dim"] = drive.secondary_dim
            out["secondary_sign"] = drive.secondary_sign
            if drive.secondary_dim != drive.dim:
                # the lag of the secondary signal, secondary_sign · μ[secondary_dim]
                sec = drive.secondary_sign * latent.mu[la:, drive.secondary_dim].astype(np.float64)
                out["secondary_lag_deg"] = phase_lag_deg(dv, sec, f, rate)
    return out


# -- deployment --------------------------------------------------------------------------------------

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


def with_tracking(config: WalkingConfig, **settings: Any) -> WalkingConfig:
    """A copy of ``config`` with some tracking settings replaced."""
    return replace(config, tracking=replace(config.tracking, **settings))
