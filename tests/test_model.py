"""β-VAE network, losses, recipes, model ids, checkpoints and evaluation metrics."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from oscdata.errors import OscError
from oscdata.layout import ARM, QUADRUPED
from oscdata.layout.synthetic import random_episode
from oscdata.model import BetaVAE, ModelDims, Recipe, kl_divergence, model_id, preset, vae_loss
from oscdata.model.checkpoint import load_checkpoint, optimizer_tensors, restore_optimizer, save_checkpoint
from oscdata.model.evaluate import evaluate, reach_goal_error
from oscdata.windows import Split, build_store
from oscdata.windows import preset as window_preset


def test_trot_preset_shapes_follow_the_window_spec() -> None:
    r = preset("trot")
    dims = ModelDims.from_spec(r.window)
    # 12 joints, 12 torques, 4×3 feet, 4×3 forces, gravity, 2 velocities, position, 6-D rotation
    assert (dims.history, dims.input_features) == (50, 66)
    assert (dims.target_steps, dims.target_features) == (11, 66)
    assert (dims.action_dim, dims.contact_steps, dims.contact_feet) == (3, 11, 4)
    assert r.model.latent_dim == 8 and r.model.predictor_hidden is not None
    reach = preset("reach")
    assert reach.model.latent_dim == 4 and reach.model.predictor_hidden is None
    assert ModelDims.from_spec(reach.window).input_features == 13


def test_encode_decode_and_predict_contacts_shapes() -> None:
    r = preset("trot").with_overrides(latent_dim=3)
    dims = ModelDims.from_spec(r.window)
    torch.manual_seed(0)
    m = BetaVAE(r.model, dims)
    x = torch.randn(5, dims.history, dims.input_features)
    a = torch.randn(5, dims.action_dim)
    mu, logvar = m.encode(x)
    assert mu.shape == logvar.shape == (5, 3)
    # the decoder accepts any latent, e.g. one with a drive dimension overwritten
    z = mu.clone()
    z[:, 1] = 0.7
    assert m.decode(z, a).shape == (5, 11, 66)
    assert m.predict_contacts(z).shape == (5, 11, 4)
    out = m(x, a, sample=False)
    torch.testing.assert_close(out.z, mu)
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    torch.testing.assert_close(m(x, a, generator=g1).z, m(x, a, generator=g2).z)
    assert not torch.equal(m(x, a, generator=g1).z, mu)


def test_reach_model_has_no_predictor() -> None:
    r = preset("reach")
    m = BetaVAE(r.model, ModelDims.from_spec(r.window))
    with pytest.raises(OscError, match="no performance predictor"):
        m.predict_contacts(torch.zeros(1, 4))


def test_loss_is_eq3_plus_eq5() -> None:
    r = preset("trot").with_overrides(latent_dim=2)
    dims = ModelDims.from_spec(r.window)
    m = BetaVAE(r.model, dims)
    x, a = torch.randn(4, 50, 66), torch.randn(4, 3)
    y, c = torch.randn(4, 11, 66), torch.rand(4, 11, 4) > 0.5
    out = m(x, a, generator=torch.Generator().manual_seed(1))
    terms = vae_loss(out, y, c, beta=0.1, gamma=2.0)
    mse = ((out.y - y) ** 2).mean()
    kl = (0.5 * (out.mu ** 2 + out.logvar.exp() - 1 - out.logvar).sum(1)).mean()
    bce = F.binary_cross_entropy(torch.sigmoid(out.contact_logits), c.float())
    torch.testing.assert_close(terms["loss"], mse + 0.1 * kl + 2.0 * bce, rtol=1e-5, atol=1e-6)
    assert float(kl_divergence(torch.zeros(3, 2), torch.zeros(3, 2))) == 0.0
    no_contact = vae_loss(out, y, None, beta=0.1, gamma=2.0)
    assert "bce" not in no_contact
    torch.testing.assert_close(no_contact["loss"], mse + 0.1 * kl, rtol=1e-5, atol=1e-6)


def test_recipe_round_trip_overrides_and_bad_values() -> None:
    r = preset("trot").with_overrides(epochs=3, latent_dim=5, threads=1)
    assert Recipe.from_dict(r.to_dict()) == r
    assert r.model.latent_dim == 5 and r.train.epochs == 3 and r.train.threads == 1
    with pytest.raises(OscError, match="latent dimension"):
        preset("reach").with_overrides(latent_dim=0)
    with pytest.raises(OscError, match="unknown model preset"):
        preset("gallop")
    bad = r.to_dict()
    bad["train"]["warp"] = 1
    with pytest.raises(OscError, match="unknown key"):
        Recipe.from_dict(bad)
    with pytest.raises(OscError, match="contact"):
        replace(preset("reach"), model=preset("trot").model).validate()


def test_model_id_is_a_content_hash_of_dataset_recipe_and_seed() -> None:
    r = preset("trot")
    a = model_id("sha256:aa", r, 0)
    assert len(a) == 12 and all(ch in "0123456789abcdef" for ch in a)
    assert a == model_id("sha256:aa", preset("trot"), 0)
    assert len({a, model_id("sha256:ab", r, 0), model_id("sha256:aa", r, 1),
                model_id("sha256:aa", r.with_overrides(latent_dim=4), 0)}) == 4


def test_checkpoint_round_trip_restores_optimizer_exactly(tmp_path: Path) -> None:
    torch.manual_seed(0)
    net = torch.nn.Linear(4, 3)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-2)
    for _ in range(3):
        opt.zero_grad()
        net(torch.randn(8, 4)).square().mean().backward()
        opt.step()
    tensors, rest = optimizer_tensors(opt)
    gen = torch.Generator().manual_seed(5)
    torch.randn(3, generator=gen)
    save_checkpoint(tmp_path, {**{f"optim.{k}": v for k, v in tensors.items()}, "rng": gen.get_state()},
                    {"optimizer": rest, "epoch": 2})
    save_checkpoint(tmp_path, {**{f"optim.{k}": v for k, v in tensors.items()}, "rng": gen.get_state()},
                    {"optimizer": rest, "epoch": 3})
    assert len(list(tmp_path.glob("tensors-*.safetensors"))) == 1  # the older tensor file is gone
    ck = load_checkpoint(tmp_path)
    assert ck is not None and ck.scalars["epoch"] == 3
    net2 = torch.nn.Linear(4, 3)
    net2.load_state_dict(net.state_dict())
    opt2 = torch.optim.AdamW(net2.parameters(), lr=1e-2)
    restore_optimizer(opt2, ck.group("optim"), ck.scalars["optimizer"])
    gen2 = torch.Generator()
    gen2.set_state(ck.tensors["rng"])
    torch.testing.assert_close(torch.randn(4, generator=gen), torch.randn(4, generator=gen2))
    batch = torch.randn(8, 4)
    for n, o in ((net, opt), (net2, opt2)):
        o.zero_grad()
        n(batch).square().mean().backward()
        o.step()
    assert all(torch.equal(p, q) for p, q in zip(net.parameters(), net2.parameters(), strict=True))
    assert load_checkpoint(tmp_path / "none") is None


def _store(tmp: Path, spec, layout, n_eps: int, length: int):
    eps = [random_episode(layout, length, seed=i) for i in range(n_eps)]
    return build_store(iter(eps), [length] * n_eps, spec, tmp / "w", dataset={"name": "t", "content_hash": "x"})


def test_evaluate_metrics_of_a_perfect_and_a_mean_predictor(tmp_path: Path) -> None:
    spec = replace(window_preset("reach"), val_fraction=0.5)
    store = _store(tmp_path, spec, ARM, 4, 40)
    r = replace(preset("reach"), window=spec)
    m = BetaVAE(r.model, ModelDims.from_spec(spec))
    val = store.split(Split.VAL)
    b = store.gather(val)

    class Oracle(BetaVAE):
        """Decodes the true (normalised) targets of the windows it was shown: a perfect model."""

        def encode(self, x):  # type: ignore[override]
            self.seen = x
            return torch.zeros(len(x), 4), torch.zeros(len(x), 4)

        def decode(self, z, a):  # type: ignore[override]
            return self.seen.clone()

    oracle = Oracle(r.model, ModelDims.from_spec(spec))
    perfect = evaluate(oracle, store, val)
    assert perfect["joint_angle_nmse"] == pytest.approx(0.0, abs=1e-10)
    assert "contact_accuracy" not in perfect
    # decoding the validation mean of every column scores nMSE = 1
    mean = torch.from_numpy(b.y.mean(axis=0, keepdims=True).astype(np.float32))

    class MeanModel(Oracle):
        def decode(self, z, a):  # type: ignore[override]
            return mean.expand(len(z), -1, -1)

    assert evaluate(MeanModel(r.model, ModelDims.from_spec(spec)), store, val)["joint_angle_nmse"] == \
        pytest.approx(1.0, rel=1e-4)
    # forward kinematics: the identity on the first three joints, so the error is computable by hand
    res = reach_goal_error(oracle, store, lambda q: q[:, :3])
    raw = store.gather(store.offsets[store.val_episodes + 1] - 1, normalise=False)
    want = np.linalg.norm(raw.x[:, -1, :3] - raw.x[:, -1, 10:13], axis=1)
    assert res["goal_error_median_m"] == pytest.approx(float(np.median(want)), rel=1e-5)
    assert evaluate(m, store)["windows"] == len(val)


def test_contact_accuracy_counts_every_foot_and_step(tmp_path: Path) -> None:
    spec = replace(window_preset("trot"), history=3, stride=2, horizon=1, contact_horizon=2, val_fraction=0.5)
    store = _store(tmp_path, spec, QUADRUPED, 2, 30)
    r = replace(preset("trot"), window=spec)
    val = store.split(Split.VAL)
    truth = store.gather(val).contact

    class AllDown(BetaVAE):
        def predict_contacts(self, z):  # type: ignore[override]
            return torch.ones(len(z), 2, 4)

    acc = evaluate(AllDown(r.model, ModelDims.from_spec(spec)), store, val)["contact_accuracy"]
    assert acc == pytest.approx(truth.mean())
