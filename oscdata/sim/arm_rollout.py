"""The one simulation loop of the Panda: step a :class:`~oscdata.sim.arm.ReachEnv` under any controller.

Every tick ``k``: the state is read into row ``k`` of the ARM layout's state buffers (and the
end-effector speed computed), the controller gives the action of the tick and whether to stop,
and the environment is stepped with it unless the rollout stops there. The last tick's action is
the controller's answer to the final state and is not executed. The expert's dataset episodes and
the latent reacher's deployments are both calls of :func:`rollout`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..layout.arm import ARM
from .arm import ReachEnv

#: The ARM fields an environment reads; ``action`` is the controller's.
STATE_FIELDS = [f for f in ARM.fields if f.name != "action"]


class ArmController(Protocol):
    """What an arm rollout steps the robot with."""

    def act(self, tick: int, state: dict[str, np.ndarray], speed: float) -> tuple[np.ndarray, bool]:
        """The action after state row ``tick`` was read (``state`` holds rows ``0..tick``, ``speed`` the
        end-effector speed in m/s), and whether the rollout ends with this tick."""
        ...


@dataclass
class ArmRollout:
    """What a rollout recorded: state buffers (float64, the ARM fields but ``action``), the action of
    every tick (the controller's, whatever its shape), end-effector speeds, and the number of ticks."""

    state: dict[str, np.ndarray]
    actions: np.ndarray
    speeds: np.ndarray
    ticks: int

    def data(self, action: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The recorded ticks as ARM field arrays: the layout's ``action`` is the executed actions, or
        ``action`` repeated (a controller whose commands are not the layout's action)."""
        n = self.ticks
        act = self.actions[:n] if action is None else np.repeat(np.asarray(action)[None, :], n, axis=0)
        return {name: arr[:n] for name, arr in self.state.items()} | {"action": act}


def rollout(env: ReachEnv, controller: ArmController, ticks: int) -> ArmRollout:
    """Run up to ``ticks`` ticks from the environment's current state (see the module docstring)."""
    state = {f.name: np.zeros((ticks, *f.shape), dtype=np.float64 if f.dtype != "bool" else bool)
             for f in STATE_FIELDS}
    actions: np.ndarray | None = None
    speeds = np.zeros(ticks)
    k = 0
    for k in range(ticks):
        speeds[k] = float(np.linalg.norm(env.read_into(state, k)))
        action, stop = controller.act(k, state, float(speeds[k]))
        if actions is None:
            actions = np.zeros((ticks, *np.shape(action)))
        actions[k] = action
        if stop or k == ticks - 1:
            break
        env.step(action)
    assert actions is not None, "a rollout runs at least one tick"
    return ArmRollout(state, actions, speeds, k + 1)
