"""Deterministic training, resume after SIGINT and SIGKILL, the registry, loading and publishing."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from oscdata.drive import DriveAnalysis
from oscdata.errors import FormatError, OscError
from oscdata.layout import QUADRUPED
from oscdata.layout.synthetic import random_episode
from oscdata.model import Recipe, Trainer, TrainingInterrupted, load, model_id, preset, resolve, set_drive
from oscdata.model.card import card_problems, read_card_metadata
from oscdata.model.checkpoint import load_state
from oscdata.model.evaluate import evaluate
from oscdata.model.publish import publish
from oscdata.model.registry import diff_models, list_models
from oscdata.windows import Split, WindowStore, build_store
from oscdata.windows import preset as window_preset


def tiny_recipe(epochs: int = 4) -> Recipe:
    """The trot recipe shrunk to seconds: short windows, small MLPs, 8 steps per epoch."""
    base = preset("trot")
    spec = replace(window_preset("trot"), history=6, stride=2, horizon=2, contact_horizon=3, val_fraction=0.25)
    return replace(base, window=spec,
                   model=replace(base.model, encoder_hidden=(32,), decoder_hidden=(32,), predictor_hidden=(16,)),
                   train=replace(base.train, epochs=epochs, batch_size=32, samples_per_epoch=256, kl_warmup_epochs=1,
                                 patience=10, threads=1))


def weights_hash(model_dir: Path) -> str:
    return hashlib.sha256((model_dir / "model.safetensors").read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> WindowStore:
    tmp = tmp_path_factory.mktemp("store")
    eps = [random_episode(QUADRUPED, 200, seed=i) for i in range(4)]
    return build_store(iter(eps), [200] * 4, tiny_recipe().window, tmp / "w",
                       dataset={"name": "tiny", "content_hash": "sha256:" + "0" * 64})


@pytest.fixture(scope="module")
def registry(tmp_path_factory: pytest.TempPathFactory, store: WindowStore) -> Path:
    root = tmp_path_factory.mktemp("models")
    for seed in (0, 1):
        Trainer(store, tiny_recipe(), seed, root=root, name="tiny").run()
    return root


def _entry(root: Path, seed: int):
    mid = model_id("sha256:" + "0" * 64, tiny_recipe(), seed)
    return resolve(mid, root)


def test_same_data_recipe_and_seed_give_identical_weights(tmp_path: Path, store: WindowStore,
                                                          registry: Path) -> None:
    again = Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny").run()
    first, other = _entry(registry, 0), _entry(registry, 1)
    assert again.path.name == first.model_id
    assert weights_hash(again.path) == weights_hash(first.path)
    assert weights_hash(other.path) != weights_hash(first.path)
    assert not list(tmp_path.glob("tiny/.*"))  # no partial directory left behind
    assert Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny").run().already_trained


@pytest.fixture
def sigint_handler() -> Iterator[Callable[..., object]]:
    """Python's own SIGINT handler, installed whatever this process inherited (a shell script's
    background job or ``nohup`` starts with SIGINT ignored), and the inherited one put back after."""
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, inherited)


def test_sigint_saves_a_checkpoint_and_resume_matches(tmp_path: Path, store: WindowStore, registry: Path,
                                                      sigint_handler: Callable[..., object]) -> None:
    trainer = Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny")

    def interrupt(kind: str, info: dict) -> None:
        if kind == "step" and info["epoch"] == 1 and info["step"] == 3:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(TrainingInterrupted, match="--resume"):
        trainer.run(on_event=interrupt)
    state = load_state(trainer.work_dir / "checkpoint")
    assert state is not None and (state["state"]["epoch"], state["state"]["step"]) == (1, 3)
    assert signal.getsignal(signal.SIGINT) is sigint_handler  # the handler found is back
    with pytest.raises(OscError, match="pass --resume"):
        Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny").run()
    result = Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny").run(resume=True)
    assert result.resumed
    assert weights_hash(result.path) == weights_hash(_entry(registry, 0).path)
    assert json.loads((result.path / "training.json").read_text())["sessions"] == 2


def _record_signal(signum: int, frame: object) -> None:
    """A handler of the test's own, to tell it from every other."""


@pytest.mark.parametrize("found", [signal.SIG_IGN, signal.SIG_DFL, _record_signal], ids=["ignored", "default", "own"])
def test_training_puts_back_the_signal_handlers_it_found(tmp_path: Path, store: WindowStore, found: object) -> None:
    during: dict[int, object] = {}

    def look(kind: str, info: dict) -> None:
        if kind == "step":
            during.update({s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)})

    inherited = {s: signal.signal(s, found) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        Trainer(store, tiny_recipe(epochs=1), 0, root=tmp_path, name="tiny").run(on_event=look)
        after = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    finally:
        for s, h in inherited.items():
            signal.signal(s, h)
    assert all(h is not found for h in during.values())  # training catches both while it runs
    assert after == {signal.SIGINT: found, signal.SIGTERM: found}


KILL_SCRIPT = """
import json, sys, time
from oscdata.model import Recipe, Trainer
from oscdata.windows import WindowStore
store = WindowStore.open(sys.argv[1])
recipe = Recipe.from_dict(json.loads(sys.argv[3]))
def hook(kind, info):
    if kind == "step":
        print(info["epoch"], info["step"], flush=True)
        if (info["epoch"], info["step"]) == (2, 4):
            time.sleep(60)  # parked mid-epoch until the test kills the process
Trainer(store, recipe, 0, root=sys.argv[2], name="tiny").run(on_event=hook)
"""


def test_sigkill_mid_epoch_then_resume_matches_uninterrupted(tmp_path: Path, store: WindowStore,
                                                             registry: Path) -> None:
    script = tmp_path / "train_and_wait.py"
    script.write_text(KILL_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(store.root), str(tmp_path / "models"),
                             json.dumps(tiny_recipe().to_dict())], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            if line.split() == ["2", "4"]:
                break
        else:
            pytest.fail(f"training subprocess ended early (rc {proc.wait()})")
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    trainer = Trainer(store, tiny_recipe(), 0, root=tmp_path / "models", name="tiny")
    state = load_state(trainer.work_dir / "checkpoint")
    assert state is not None and (state["state"]["epoch"], state["state"]["step"]) == (2, 0)
    assert not trainer.final_dir.exists()
    result = trainer.run(resume=True)
    assert weights_hash(result.path) == weights_hash(_entry(registry, 0).path)


def test_model_directory_files(registry: Path, store: WindowStore) -> None:
    e = _entry(registry, 0)
    assert e.path.parent.name == "tiny"
    assert sorted(p.name for p in e.path.iterdir()) == ["README.md", "config.json", "metrics.parquet",
                                                        "model.safetensors", "training.json"]
    c, t = e.config, e.training
    assert c["drive"] is None and c["model_id"] == e.model_id
    assert c["stats"]["x_mean"] == pytest.approx(store.x_mean.tolist())
    assert c["recipe"]["window"]["history"] == 6 and c["features"]["input"] == store.info["input_features"]
    assert t["dataset"] == {"name": "tiny", "content_hash": "sha256:" + "0" * 64}
    assert t["seed"] == 0 and t["epochs_run"] == 4 and t["package_version"] and t["wall_time_s"] > 0
    for k in ("joint_angle_nmse", "contact_accuracy", "val_loss"):
        assert isinstance(t["final_metrics"][k], float)
    m = pq.read_table(e.path / "metrics.parquet").to_pydict()
    assert m["epoch"] == [1, 2, 3, 4] and len(m["val_loss"]) == 4 and all(v is not None for v in m["train_bce"])
    meta = read_card_metadata(e.path / "README.md")
    assert card_problems(meta) == []
    assert meta["library_name"] == "oscdata" and meta["oscdata"]["model_id"] == e.model_id
    assert meta["oscdata"]["drive"] is None and meta["datasets"] == ["tiny"]


def test_load_without_pickle_gives_an_eval_model_with_its_stats(registry: Path, store: WindowStore) -> None:
    e = _entry(registry, 0)
    m = load(e.model_id[:6], root=registry)
    assert m.model_id == e.model_id and not m.model.training
    assert m.spec == tiny_recipe().window and m.drive is None
    np.testing.assert_array_equal(m.stats.x_std, store.x_std)
    metrics = evaluate(m.model, store)
    assert metrics["joint_angle_nmse"] == pytest.approx(e.training["final_metrics"]["joint_angle_nmse"], rel=1e-6)
    # the recorded validation terms (the best epoch's) belong to the saved weights
    assert metrics["recon_mse"] == pytest.approx(e.training["final_metrics"]["val_recon"], rel=1e-5)
    assert metrics["kl"] == pytest.approx(e.training["final_metrics"]["val_kl"], rel=1e-5)
    assert load(e.path).model_id == e.model_id
    # the batch-1 planning step equals normalise → encode → overwrite → decode → denormalise by hand
    raw = store.gather(store.split(Split.VAL)[:1], normalise=False)
    step = m.planner()
    y, z = step(raw.x[0], raw.action[0], {1: 0.25})
    with torch.no_grad():
        mu, _ = m.model.encode(torch.from_numpy(m.stats.x(raw.x)))
        mu[0, 1] = 0.25
        want = m.stats.y_inverse(m.model.decode(mu, torch.from_numpy(m.stats.a(raw.action))).numpy())[0]
    assert z[1] == pytest.approx(0.25)
    np.testing.assert_allclose(y, want, rtol=1e-5, atol=1e-5)


def test_registry_lookup_and_errors(registry: Path, tmp_path: Path) -> None:
    ids = [e.model_id for e in list_models(registry)]
    assert sorted(ids) == sorted(_entry(registry, s).model_id for s in (0, 1))
    assert list_models(tmp_path / "nothing") == []
    with pytest.raises(OscError, match="unknown model id 'ffffff'"):
        resolve("ffffff", registry)
    with pytest.raises(OscError, match="neither a model directory nor a model id"):
        resolve("not-a-model", registry)
    with pytest.raises(OscError, match="not a model directory"):
        load(tmp_path, root=registry)


def test_diff_lists_what_differs(registry: Path) -> None:
    a, b = _entry(registry, 0), _entry(registry, 1)
    rows = {k: (va, vb) for k, va, vb in diff_models(a, b)}
    assert rows["training.seed"] == (0, 1)
    assert rows["config.model_id"] == (a.model_id, b.model_id)
    assert "training.final_metrics.val_loss" in rows
    assert not any(k.startswith("config.recipe") for k in rows)
    assert diff_models(a, a) == []


def test_publish_to_a_directory_and_dry_run(registry: Path, tmp_path: Path) -> None:
    e = _entry(registry, 0)
    items, where = publish(e, "me/tiny-trot", to=tmp_path / "repo", dry_run=True)
    assert [i.path_in_repo for i in items] == ["README.md", "config.json", "model.safetensors", "training.json",
                                               "metrics.parquet"]
    assert "dry run" in where and not (tmp_path / "repo").exists()
    publish(e, "me/tiny-trot", to=tmp_path / "repo")
    for i in items:
        assert (tmp_path / "repo" / i.path_in_repo).read_bytes() == i.local.read_bytes()
    assert load(tmp_path / "repo").model_id == e.model_id
    with pytest.raises(OscError, match="not empty"):
        publish(e, "me/tiny-trot", to=tmp_path / "repo")
    with pytest.raises(OscError, match="namespace/name"):
        publish(e, "no-namespace", dry_run=True)


def test_drive_slot_can_be_filled_later(registry: Path, tmp_path: Path) -> None:
    src = _entry(registry, 1)
    publish(src, "me/x", to=tmp_path / "copy")
    drive = DriveAnalysis(dim=3, frequency_hz=2.0, period_s=0.5, amplitude=1.5, center=0.1, secondary_dim=5,
                          secondary_lag_deg=88.0, power_at_gait=[0.1] * 8, sample_rate_hz=100.0)
    e = set_drive(tmp_path / "copy", drive.to_dict())
    assert DriveAnalysis.from_dict(e.config["drive"]) == drive
    assert read_card_metadata(e.path / "README.md")["oscdata"]["drive"]["amplitude"] == 1.5
    assert "not yet analysed" not in (e.path / "README.md").read_text()
    with pytest.raises(FormatError, match="model card"):
        set_drive(e.path, {"amplitude": 1.0})  # names no dimension
    assert resolve(e.path).config["drive"]["dim"] == 3
    assert load(e.path).drive == drive.to_dict()


def test_a_model_being_trained_elsewhere_is_refused(tmp_path: Path, store: WindowStore) -> None:
    trainer = Trainer(store, tiny_recipe(), 0, root=tmp_path, name="tiny")
    lock = tmp_path / "tiny" / f".{trainer.model_id}.lock"
    lock.parent.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)",
                               str(lock)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(OscError, match="being trained by another process"):
            trainer.run()
    finally:
        holder.kill()
        holder.wait()


def test_divergence_is_one_clear_error(tmp_path: Path, store: WindowStore) -> None:
    r = tiny_recipe(epochs=1)
    r = replace(r, train=replace(r.train, lr=1e30, grad_clip=None))
    with pytest.raises(OscError, match="training diverged"):
        Trainer(store, r, 0, root=tmp_path, name="tiny").run()
