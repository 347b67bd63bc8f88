"""Run directories of deployments: writing, summarising, and `osc dataset info` on them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from oscdata.cli.main import app
from typer.testing import CliRunner

from oscdata.errors import OscError
from oscdata.io.runlog import LatentLog, is_run_dir, read_run, sub_runs, summarise_run, write_run
from oscdata.layout import QUADRUPED
from oscdata.layout.synthetic import random_episode

runner = CliRunner()


def _latent(n: int, d: int = 3) -> LatentLog:
    rng = np.random.default_rng(0)
    return LatentLog(
        mu=rng.normal(size=(n, d)).astype(np.float32), log_var=rng.normal(size=(n, d)).astype(np.float32),
        z=rng.normal(size=(n, d)).astype(np.float32), drive_dims=np.array([0], dtype=np.uint32),
        drive_value=rng.normal(size=(n, 1)).astype(np.float32), phase=np.linspace(0, 3, n),
        stance_counter=np.zeros(n, dtype=np.uint32), stamps_ns=np.arange(n, dtype=np.int64) * QUADRUPED.period_ns)


def _run(path: Path, fell: bool) -> Path:
    episode = random_episode(QUADRUPED, 60, seed=1)
    info = {"controller": "latent walking", "model_id": "abc123", "model_path": "models/trot/abc123",
            "ticks": 60, "latent_start_tick": 20}
    return write_run(path, episode, _latent(40), {"fell": fell, "mean_forward_speed_mps": 0.25}, info)


def test_summary_lists_topics_counts_span_and_metrics(tmp_path: Path) -> None:
    path = _run(tmp_path / "run", fell=False)
    assert is_run_dir(path)
    s = summarise_run(path)
    topics = {t: (m, c) for t, m, c in s.topics}
    assert topics["/latent"] == ("oscdata_msgs/msg/LatentState", 40)
    assert topics["/joint_states"] == ("sensor_msgs/msg/JointState", 60)
    assert s.duration_s == pytest.approx(59 / QUADRUPED.rate_hz)
    assert s.controller == "latent walking" and s.model == ("abc123", "models/trot/abc123")
    assert s.metrics["mean_forward_speed_mps"] == 0.25
    episode, latent = read_run(path, QUADRUPED)
    assert len(episode) == 60 and latent is not None and len(latent["mu"]) == 40


def test_dataset_info_shows_a_run_and_a_set_of_runs(tmp_path: Path) -> None:
    path = _run(tmp_path / "one", fell=True)
    r = runner.invoke(app, ["dataset", "info", str(path)])
    assert r.exit_code == 0, r.output
    assert "latent walking" in r.output and "/latent" in r.output and "fell = True" in r.output
    many = tmp_path / "many"
    _run(many / "goal_000", fell=False)
    _run(many / "goal_001", fell=True)
    (many / "metrics.json").write_text(json.dumps({"success_rate": 0.5}))
    assert [p.name for p in sub_runs(many)] == ["goal_000", "goal_001"]
    r = runner.invoke(app, ["dataset", "info", str(many)])
    assert r.exit_code == 0, r.output
    assert "success_rate = 0.5" in r.output and "goal_001" in r.output and "fell=True" in r.output


def test_not_a_run_directory_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(OscError, match="not a run directory"):
        summarise_run(tmp_path)
    r = runner.invoke(app, ["dataset", "info", str(tmp_path)])
    assert r.exit_code == 1 and "Traceback" not in r.output
