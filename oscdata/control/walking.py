"""Closed-loop walking of the A1 in latent space: encode the live history, inject the drive, decode, track.

Every 400 Hz tick k under latent control, :class:`LatentWalker`:

1. builds the Eq. 1 window anchored at k−1 from the rows of the ticks up to k−1 (complete: the
   torque of a tick is only known once it has been applied) with the same
   :class:`~oscdata.windows.WindowFeaturizer` and float32 rows a dataset logs, and encodes it (μ);
2. overwrites the drive dimension of μ with ``center + A sin³(φ)`` from the
   :class:`~oscdata.drive.WalkingDrive` state machine (Eq. 6–8), A, T and ε scheduled over the
   run (:mod:`~oscdata.control.injection`: with ``lock`` the gait component of every other
   dimension is first moved to the drive's phase);
3. decodes the latent and the commanded twist into X̂^+ (the states at k−1, k+3, …) and the
   performance predictor's contact probabilities;
4. hands the plan to a tracker (:mod:`~oscdata.control.tracking`) for the servo command.

The latent of tick k is logged with the stamp of its window's anchor, k−1, so encoding the logged
rows again (a replay) reproduces it exactly.

A run starts from rest: the trot expert walks first (:class:`~oscdata.control.handover.HandOver`), which
fills the history
window and settles the gait. At the hand-over the drive's phase is the phase of the
natural-frequency component of the drive dimension encoded over the last natural period of the
warm-up (with ``lock``, the gait component is fitted on its last ``lock_cycles`` periods).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..drive import DriveAnalysis, WalkingDrive
from ..errors import ConfigError
from ..layout import QUADRUPED
from ..rotation import quat_to_matrix
from ..sim.quadruped import JointCommand, TickState
from .encoding import LatentPlan
from .injection import GaitComponent, Injection, InjectionConfig, inject
from .tracking import TrackingConfig, make_tracker


def initial_phase(mu_drive: np.ndarray, ticks: np.ndarray, period_ticks: float, at_tick: int) -> float:
    """The drive phase at ``at_tick`` matching an encoded drive dimension: the phase of its component
    at the natural frequency (least squares on sin, cos and a constant), in [0, 2π)."""
    w = 2.0 * math.pi / period_ticks
    t = np.asarray(ticks, dtype=np.float64)
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], axis=1)
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(mu_drive, dtype=np.float64), rcond=None)
    return float((w * at_tick + math.atan2(b, a)) % (2.0 * math.pi))


class DriveSchedule:
    """The drive's parameters per latent-controlled tick: amplitude (absolute, latent units), period
    (ticks) and stance ticks ε."""

    def __init__(self, amplitude: np.ndarray, period_ticks: np.ndarray, stance_ticks: np.ndarray) -> None:
        if not len(amplitude) == len(period_ticks) == len(stance_ticks):
            raise ConfigError("drive schedule", (len(amplitude), len(period_ticks), len(stance_ticks)),
                              "amplitude, period and stance ticks of the same length")
        self.amplitude, self.period_ticks, self.stance_ticks = amplitude, period_ticks, stance_ticks

    def __len__(self) -> int:
        return len(self.amplitude)


class LatentWalker:
    """The latent walking controller (a :class:`~oscdata.sim.quadruped_rollout.QuadrupedController`).

    It sees every recorded row from the first tick of the run (:meth:`observe`), is started at the
    hand-over tick ``start_tick`` (:meth:`start`) and controls the ``len(schedule)`` ticks after it.
    """

    def __init__(self, plan: LatentPlan, drive: DriveAnalysis, schedule: DriveSchedule, *, start_tick: int,
                 injection: InjectionConfig | None = None, tracking: TrackingConfig | None = None) -> None:
        spec = plan.spec
        if spec.robot != QUADRUPED.robot:
            raise ConfigError("walking model", f"a {spec.robot} model", f"an {QUADRUPED.robot} model")
        if not 0 <= drive.dim < plan.latent_dim:
            raise ConfigError("drive dimension", drive.dim, f"inside the model's {plan.latent_dim}-D latent")
        self.plan, self.drive, self.schedule, self.start_tick = plan, drive, schedule, start_tick
        self.injection = injection or InjectionConfig()
        self.rate = QUADRUPED.rate_hz
        self.tracker = make_tracker(spec, tracking or TrackingConfig(), self.rate)
        n_total = start_tick + len(schedule)
        slices = QUADRUPED.slices(QUADRUPED.names)
        self._pose_cols = (slices["base_pos"], slices["base_quat"])
        self._raw_cols = np.concatenate([np.arange(slices[n].start, slices[n].stop)
                                         for n in plan.featurizer.raw_fields])
        self.log = np.zeros((n_total, QUADRUPED.width(QUADRUPED.names)), dtype=np.float32)
        self.base = np.zeros((n_total + spec.future_ticks + 1, plan.featurizer.width), dtype=np.float32)
        n, d = len(schedule), plan.latent_dim
        self.mu = np.zeros((n, d), dtype=np.float32)
        self.log_var = np.zeros((n, d), dtype=np.float32)
        self.z = np.zeros((n, d), dtype=np.float32)
        self.drive_value = np.zeros((n, 1), dtype=np.float32)
        self.phase = np.zeros(n, dtype=np.float64)
        self.stance_counter = np.zeros(n, dtype=np.uint32)
        self.phase0 = 0.0
        self.lock: GaitComponent | None = None
        self.walker: WalkingDrive | None = None

    @property
    def started(self) -> bool:
        """Whether the hand-over has happened."""
        return self.walker is not None

    @property
    def gait_phase(self) -> float:
        """The drive phase / 2π (mod 1) of the coming tick."""
        assert self.walker is not None
        return (self.walker.phase / (2 * math.pi)) % 1.0

    def observe(self, tick: int, row: np.ndarray) -> None:
        """Keep the recorded row: the next windows are built from it."""
        self.log[tick] = row
        self.base[tick] = row[self._raw_cols]
        if tick == 0:
            self.base[1:] = self.base[0]  # rows after the newest stay valid poses for the featurizer's gather

    def start(self) -> None:
        """Hand-over: the drive phase (and, with ``lock``, the gait component) from the encoded warm-up."""
        drive, cfg, last = self.drive, self.injection, self.start_tick - 1
        period = drive.period_ticks(self.rate)
        n_fit = min(round(cfg.fit_cycles() * period), last - self.plan.spec.past_ticks + 1)
        anchors = np.arange(last - n_fit + 1, last + 1)
        mu_fit, _ = self.plan.encode_batch(self.base[:self.start_tick], anchors)
        # the first injected latent is the one of the window anchored at the last warm-up tick
        self.phase0 = initial_phase(mu_fit[:, drive.dim], anchors, period, last)
        if cfg.mode is Injection.LOCK:
            psi = self.phase0 - 2 * math.pi / period * (last - anchors)
            self.lock = GaitComponent.fit(mu_fit, psi, cfg.lock_harmonics)
        self.walker = WalkingDrive(phase=self.phase0, at_multiple=None)

    def act(self, tick: int, state: TickState, command: Sequence[float]) -> JointCommand:
        """Encode the window anchored at ``tick - 1``, inject the drive, decode and track."""
        assert self.walker is not None, "the walker acts only after its start"
        i, sch, drive = tick - self.start_tick, self.schedule, self.drive
        self.phase[i], self.stance_counter[i] = self.walker.phase, self.walker.stance_counter
        value = drive.center + self.walker.step(float(sch.amplitude[i]), float(sch.period_ticks[i]),
                                                int(sch.stance_ticks[i]))
        mu, lv = self.plan.encode_at(self.base, tick - 1)
        z = inject(mu, drive.dim, value, self.lock, psi=self.phase[i], rel=sch.amplitude[i] / drive.amplitude,
                   config=self.injection)
        y, contact = self.plan.decode(z, np.asarray(command, dtype=np.float32))
        self.mu[i], self.log_var[i], self.z[i], self.drive_value[i, 0] = mu, lv, z, value
        c0 = tick - 1 - self.plan.spec.past_ticks
        p_cols, q_cols = self._pose_cols
        frame = (self.log[c0, p_cols].astype(np.float64), quat_to_matrix(self.log[c0, q_cols].astype(np.float64)))
        return self.tracker.command(state, y, contact, frame, float(command[2]))

    def latents(self, steps: int) -> dict[str, np.ndarray]:
        """The latent state of the first ``steps`` latent-controlled ticks (the fields of a run log's
        ``/latent``), stamped with their windows' anchors."""
        period_ns = QUADRUPED.period_ns
        return {"mu": self.mu[:steps], "log_var": self.log_var[:steps], "z": self.z[:steps],
                "drive_dims": np.array([self.drive.dim], dtype=np.uint32), "drive_value": self.drive_value[:steps],
                "phase": self.phase[:steps], "stance_counter": self.stance_counter[:steps],
                "stamps_ns": (np.arange(self.start_tick, self.start_tick + steps, dtype=np.int64) - 1) * period_ns}
