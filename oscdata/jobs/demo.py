"""The demo's stages on small defaults: two short datasets, two small β-VAEs, a latent walk and reaches.

The models are trained for a few epochs on little data, so they show the pipeline working end to
end, not the paper-scale results.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model import TrainResult, load, preset, train_dataset
from .reach import deploy_reach
from .walk import WalkingRun, deploy_trot, walking_config

#: Simulated seconds of the demo's latent walk.
WALK_S = 4.0
#: Goals of the demo's reaches.
REACH_GOALS = 3


@dataclass(frozen=True)
class DemoPaths:
    """Where the demo's outputs go under its root."""

    root: Path
    minutes: float
    trajectories: int

    @property
    def trot(self) -> Path:
        """The trot dataset."""
        return self.root / f"trot-{self.minutes:g}min"

    @property
    def reach(self) -> Path:
        """The reach dataset."""
        return self.root / f"reach-{self.trajectories}"

    @property
    def models(self) -> Path:
        """The model registry."""
        return self.root / "models"

    @property
    def runs(self) -> Path:
        """The deployment run logs."""
        return self.root / "runs"


def train_trot(paths: DemoPaths, seed: int) -> TrainResult:
    """A small trot model: the preset's architecture for 16 short epochs (enough for the 4 s walk to walk)."""
    recipe = preset("trot").with_overrides(epochs=16, samples_per_epoch=20_000)
    return train_dataset(paths.trot, recipe, seed, root=paths.models, fresh=True)


def train_reach(paths: DemoPaths, seed: int) -> TrainResult:
    """A small reach model: the preset for 40 epochs."""
    return train_dataset(paths.reach, preset("reach").with_overrides(epochs=40), seed, root=paths.models, fresh=True)


def walk(paths: DemoPaths, model: Path, seed: int) -> tuple[WalkingRun, Path]:
    """Walk the A1 for :data:`WALK_S` at 0.3 m/s by the drive injected into ``model``'s latent space."""
    return deploy_trot(model, paths.runs / "trot", walking_config(seconds=WALK_S, seed=seed), dataset=paths.trot)


def reach(paths: DemoPaths, model: Path, seed: int) -> dict[str, Any]:
    """Reach :data:`REACH_GOALS` random goals with the Eq. 9 rotation in ``model``'s latent space."""
    return deploy_reach(load(model), n_goals=REACH_GOALS, seed=seed, out=paths.runs / "reach")
