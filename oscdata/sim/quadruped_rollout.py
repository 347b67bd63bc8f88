"""The one simulation loop of the A1: step a :class:`QuadrupedSim` under any controller, record the ticks.

Every tick ``k`` of a rollout, in this order:

1. the robot is checked for a fall (the rollout ends at the first tick that shows one, unlogged);
2. a push due at ``k`` starts (:class:`Pushes`);
3. the controller's gait phase for the tick is read, then it is asked for the servo command of the
   sensed state and the tick's commanded twist;
4. the simulator runs the tick; the row of tick ``k`` (the sensed state, the torque applied over
   the tick, command, phase and the push force of the tick) is recorded in the layout's field order
   and handed back to the controller (:meth:`QuadrupedController.observe`), which may read it to
   build its next input;
5. the state is sensed for the next tick.

The trot expert's dataset episodes, the latent walker's deployments and the push trials are all
calls of :func:`rollout`; ``sim`` never imports a controller, it only knows the Protocol.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..layout import QUADRUPED, Episode
from ..progress import Progress
from ..rotation import yaw_of_quat
from .a1_model import TORQUE_LIMITS
from .quadruped import JointCommand, QuadrupedSim, TickState

#: A push: the world-frame force (N) applied at the base centre of mass, and for how long (s).
PushForce = tuple[tuple[float, float, float], float]
#: The layout fields in the order a tick row is assembled (checked against the layout on import).
_ROW_ORDER = ("joint_pos", "joint_vel", "joint_torque", "foot_pos", "contact_force", "gravity", "base_lin_vel",
              "base_ang_vel", "base_pos", "base_quat", "contact", "cmd_twist", "gait_phase", "push_force")
if list(_ROW_ORDER) != QUADRUPED.names:
    raise RuntimeError("the quadruped rollout's row order is out of step with the QUADRUPED layout")
ROW_WIDTH = QUADRUPED.width(QUADRUPED.names)


class QuadrupedController(Protocol):
    """What a rollout steps the A1 with."""

    @property
    def gait_phase(self) -> float:
        """The gait phase (cycles, [0, 1)) logged for the coming tick; read before :meth:`act`."""
        ...

    def act(self, tick: int, state: TickState, command: Sequence[float]) -> JointCommand:
        """The servo command for ``tick`` from the sensed ``state`` and the commanded twist (v_x, v_y, ω_z)."""
        ...

    def observe(self, tick: int, row: np.ndarray) -> None:
        """The recorded row of ``tick`` (layout order, float32), once the tick's torque is known."""
        ...


class Pushes(Protocol):
    """The pushes of a rollout: the push that starts at ``tick`` given the sensed state, or None."""

    def __call__(self, tick: int, state: TickState) -> PushForce | None: ...


@dataclass(frozen=True)
class WorldPushes:
    """Pushes at fixed ticks with fixed world-frame forces: ``{tick: ((fx, fy, fz), duration_s)}``."""

    at: dict[int, PushForce]

    def __call__(self, tick: int, state: TickState) -> PushForce | None:
        return self.at.get(tick)


@dataclass(frozen=True)
class HeadingPushes:
    """Horizontal pushes at fixed ticks, aimed relative to the robot's heading at that tick:
    ``{tick: (force_n, direction_deg counter-clockwise from the heading, duration_s)}``."""

    at: dict[int, tuple[float, float, float]]

    def __call__(self, tick: int, state: TickState) -> PushForce | None:
        p = self.at.get(tick)
        if p is None:
            return None
        force, direction_deg, duration = p
        a = yaw_of_quat(state.quat) + math.radians(direction_deg)
        return (force * math.cos(a), force * math.sin(a), 0.0), duration


@dataclass
class RolloutResult:
    """What a rollout did: ``ticks`` run (the fall tick when it fell), why it stopped, torque clipping
    and peak, and the recorded rows ``(ticks, width)`` in layout order (None when not recording)."""

    ticks: int
    fall_tick: int | None
    fall_reason: str | None
    clipped_ticks: int
    #: the largest |joint torque| / limit over the recorded ticks (torques as logged); None without rows
    peak_torque_ratio: float | None
    rows: np.ndarray | None

    @property
    def fell(self) -> bool:
        """Whether the rollout ended in a fall."""
        return self.fall_tick is not None

    def episode_data(self) -> dict[str, np.ndarray]:
        """The recorded rows as QUADRUPED field arrays (contact states as bools)."""
        if self.rows is None:
            raise ValueError("this rollout recorded no rows")
        rows = self.rows[: self.ticks]
        slices = QUADRUPED.slices(QUADRUPED.names)
        data = {f.name: rows[:, slices[f.name]].reshape(len(rows), *f.shape) for f in QUADRUPED.fields}
        data["contact"] = data["contact"] > 0.5
        return data

    def episode(self, *, task: str = "", meta: dict[str, object] | None = None) -> Episode:
        """The recorded ticks as an :class:`~oscdata.layout.Episode`."""
        return Episode(QUADRUPED, self.episode_data(), task=task, meta=dict(meta or {}))


def rollout(
    sim: QuadrupedSim,
    controller: QuadrupedController,
    ticks: int,
    commands: Sequence[Sequence[float]],
    *,
    pushes: Pushes | None = None,
    record: bool = True,
    stop: Callable[[int], bool] | None = None,
    progress: Progress | None = None,
    progress_every: int = 400,
) -> RolloutResult:
    """Run up to ``ticks`` ticks from the simulator's current state (see the module docstring).

    ``commands[k]`` is the twist commanded at tick ``k``; ``stop(k)``, checked before each tick,
    ends the rollout early; ``progress`` gets the ticks run, every ``progress_every`` and at the end.
    """
    rows = np.empty((ticks, ROW_WIDTH), dtype=np.float32) if record else None
    state = sim.sense()
    fall_tick: int | None = None
    fall_reason: str | None = None
    clipped_ticks = 0
    reported = 0
    k = 0
    while k < ticks:
        if stop is not None and stop(k):
            break
        reason = sim.fall_reason(state)
        if reason is not None:
            fall_tick, fall_reason = k, reason
            break
        if pushes is not None:
            push = pushes(k, state)
            if push is not None:
                sim.push(*push)
        phase = controller.gait_phase
        cmd = commands[k]
        servo = controller.act(k, state, cmd)
        push_now = sim.push_force
        tau, clipped = sim.step(servo)
        clipped_ticks += clipped
        if rows is not None:
            s = state
            rows[k] = (
                s.q + s.dq + tau + s.feet + s.forces
                + [*s.gravity, *s.lin_b, *s.ang_b, *s.pos, *s.quat, *s.contact, *cmd, phase, *push_now]
            )  # fmt: skip
            controller.observe(k, rows[k])
        state = sim.sense()
        k += 1
        if progress is not None and k - reported >= progress_every:
            progress(k - reported)
            reported = k
    if progress is not None and k > reported:
        progress(k - reported)
    peak = None
    if rows is not None and k:
        torque = QUADRUPED.slices(QUADRUPED.names)["joint_torque"]
        peak = float((np.abs(rows[:k, torque]) / np.array(TORQUE_LIMITS, dtype=np.float32)).max())
    return RolloutResult(k, fall_tick, fall_reason, clipped_ticks, peak, rows)
