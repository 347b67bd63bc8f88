"""Replays of logged runs: exact reproduction of deployment latents, imports via a mapping, both robots."""

from __future__ import annotations

import json
from dataclasses import replace
from importlib.resources import files
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import typer
from oscdata.cli.replay import replay as replay_command
from typer.testing import CliRunner

from oscdata.drive import DriveAnalysis
from oscdata.errors import OscError
from oscdata.io.dataset import write_dataset
from oscdata.io.mcap import read_columns
from oscdata.io.runlog import read_run
from oscdata.jobs.replay import read_log, replay, replay_episode
from oscdata.jobs.walk import deploy_trot, walking_config
from oscdata.layout import ARM, QUADRUPED
from oscdata.layout.synthetic import random_episode
from oscdata.model import load, preset, set_drive, train_dataset

A1_MAP = str(files("oscdata._schemas").joinpath("mappings/a1.toml"))
META = {"generator": {"name": "test", "config": {}}, "seeds": {"dataset": 0},
        "robot_model": {"file": "none", "sha256": None}}
runner = CliRunner()


def _tiny(name: str, hidden: int = 32):
    base = preset(name)
    return replace(base, model=replace(base.model, encoder_hidden=(hidden,), decoder_hidden=(hidden,),
                                       predictor_hidden=(8,) if base.model.predictor_hidden else None),
                   train=replace(base.train, epochs=1, batch_size=64, samples_per_epoch=256, kl_warmup_epochs=0,
                                 threads=1))


@pytest.fixture(scope="module")
def trot_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A tiny trot model (trained on random data, given a drive by hand) and a 1 s deployment of it."""
    tmp = tmp_path_factory.mktemp("replay")
    ds = write_dataset(tmp / "ds", QUADRUPED, [random_episode(QUADRUPED, 600, seed=i) for i in range(3)], **META)
    model = train_dataset(ds, _tiny("trot"), seed=0, root=tmp / "models").path
    drive = DriveAnalysis(dim=0, frequency_hz=2.0, period_s=0.5, amplitude=1.0, center=0.0, secondary_dim=1,
                          secondary_lag_deg=90.0, power_at_gait=[1.0] * 8, sample_rate_hz=100.0)
    set_drive(model, drive.to_dict())
    run, path = deploy_trot(model, tmp / "run", walking_config(seconds=1.0, warmup_s=0.6, injection="dim"))
    assert len(run.latent) > 0
    return model, path


def test_replay_reproduces_the_deployment_latents(trot_run: tuple[Path, Path], tmp_path: Path) -> None:
    model, run = trot_run
    result, out = replay(run, model, tmp_path / "rep")
    c = result.comparison
    assert c is not None and c["missing"] == 0 and c["compared"] > 0
    assert c["max_abs_mu"] <= 1e-5 and c["max_abs_log_var"] <= 1e-5
    episode, logged = read_run(run, QUADRUPED)
    assert logged is not None and c["compared"] == len(logged["mu"])
    # every tick with a full window: anchors r(N-1) … T-1
    spec = load(model).spec
    np.testing.assert_array_equal(result.ticks, np.arange(spec.past_ticks, len(episode)))
    table = pq.read_table(out / "latent.parquet")
    assert table.num_rows == len(result.ticks)
    assert table.column_names[:3] == ["tick", "stamp_ns", "mu_0"] and "log_var_7" in table.column_names
    np.testing.assert_array_equal(table.column("stamp_ns").to_numpy(), result.ticks * QUADRUPED.period_ns)
    # the new MCAP holds the original topics and the replayed /latent
    ep2, lat2 = read_run(out / "replay.mcap", QUADRUPED)
    assert ep2.equals(episode)
    assert lat2 is not None
    np.testing.assert_array_equal(lat2["stamp"], result.stamps_ns)
    np.testing.assert_array_equal(np.asarray(lat2["mu"]), result.mu)
    np.testing.assert_array_equal(table.column("mu_3").to_numpy(), result.mu[:, 3])
    info = json.loads((out / "replay.json").read_text())
    assert info["windows"] == len(result.ticks) and info["comparison_with_logged_latent"]["compared"] > 0
    # the run.mcap file works as well as its directory
    again, _ = replay(run / "run.mcap", model, tmp_path / "rep2")
    np.testing.assert_array_equal(again.mu, result.mu)


def test_batched_replay_stays_within_tolerance(trot_run: tuple[Path, Path]) -> None:
    model, run = trot_run
    loaded = load(model)
    episode, logged = read_log(run, loaded)
    batched = replay_episode(episode, loaded, logged=logged, exact=False)
    assert not batched.exact
    assert batched.comparison is not None
    # batched matrix products round differently: a few float32 ulps of the values' magnitude (this
    # model saw random data, so the simulator's states drive |μ| and |log σ²| into the hundreds)
    for key, values in (("max_abs_mu", batched.mu), ("max_abs_log_var", batched.log_var)):
        assert batched.comparison[key] <= 1e-5 * max(1.0, float(np.abs(values).max()))


def test_replay_of_a_recording_through_an_import_mapping(trot_run: tuple[Path, Path], tmp_path: Path) -> None:
    model, run = trot_run
    direct, _ = replay(run, model, tmp_path / "direct")
    imported, out = replay(run / "run.mcap", model, tmp_path / "imported", mapping=A1_MAP)
    assert imported.comparison is None
    np.testing.assert_array_equal(imported.ticks, direct.ticks)
    np.testing.assert_allclose(imported.mu, direct.mu, atol=1e-4)
    assert "/latent" in read_columns(out / "replay.mcap", ["/latent"])


def test_reach_models_replay_every_tick(tmp_path: Path) -> None:
    eps = [random_episode(ARM, 60, seed=i) for i in range(3)]
    ds = write_dataset(tmp_path / "reach", ARM, eps, **META)
    model = train_dataset(ds, _tiny("reach"), seed=0, root=tmp_path / "models").path
    app = typer.Typer()
    app.command()(replay_command)
    out = tmp_path / "rep"
    r = runner.invoke(app, [str(ds / "mcap" / "episode_000001.mcap"), "--model", str(model), "--out", str(out)])
    assert r.exit_code == 0, r.output
    table = pq.read_table(out / "latent.parquet")
    assert table.column("tick").to_pylist() == list(range(60))  # N = 1: a window at every tick
    loaded = load(model)
    x = loaded.stats.x(eps[1].flat(list(loaded.spec.inputs))[:, None, :])
    import torch

    with torch.inference_mode():
        mu, _ = loaded.model.encode(torch.from_numpy(x))
    np.testing.assert_allclose(table.column("mu_0").to_numpy(), mu[:, 0].numpy(), atol=1e-5)


def test_replay_bad_input(trot_run: tuple[Path, Path], tmp_path: Path) -> None:
    model, run = trot_run
    with pytest.raises(OscError, match="no such file"):
        replay(tmp_path / "missing", model, tmp_path / "out")
    with pytest.raises(OscError, match="not a run directory"):
        replay(tmp_path, model, tmp_path / "out")
    app = typer.Typer()
    app.command()(replay_command)
    r = runner.invoke(app, [str(tmp_path / "nothing.mcap"), "--model", str(model), "--out", str(tmp_path / "o")])
    assert r.exit_code != 0 and "Traceback" not in r.output and "no such file" in r.output
