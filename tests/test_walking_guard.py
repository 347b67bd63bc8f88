"""The walking guard: a demo-size trot model, trained here deterministically, walks under the default injection.

Slow: a 2-minute dataset, a demo-size training run and 6 s of closed-loop walking. It
fails when a change to the expert, the windows, the model, the injection or the tracker stops the
latent controller from walking: no fall, forward speed within 30 % of the command and a swing apex
of at least 3 cm, all measured on the simulated robot.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from oscdata.jobs.demo import DemoPaths, train_trot
from oscdata.jobs.generate import generate_trot_dataset
from oscdata.jobs.walk import deploy_trot, walking_config
from oscdata.model import load

COMMAND_VX = 0.3


@pytest.mark.slow
def test_a_demo_size_model_walks_under_the_default_injection(tmp_path: Path) -> None:
    paths = DemoPaths(tmp_path, minutes=2.0, trajectories=0)
    generate_trot_dataset(paths.trot, minutes=paths.minutes, seed=0, workers=2)
    # seeded and on a fixed thread count: the same weights every run (tests/test_model_train.py checks that)
    first = train_trot(paths, seed=0)
    cfg = walking_config(seconds=6.0, command=f"{COMMAND_VX},0,0")
    assert cfg.injection.mode == walking_config().injection.mode  # the default injection
    run, _ = deploy_trot(first.path, tmp_path / "run", cfg, dataset=paths.trot)
    m = run.metrics
    assert not m["fell"], m["fall_reason"]
    assert abs(m["mean_forward_speed_mps"] - COMMAND_VX) <= 0.3 * COMMAND_VX, m
    assert m["mean_swing_apex_m"] >= 0.03, m
    assert load(first.path).drive is not None
