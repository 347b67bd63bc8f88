"""Held-out evaluation: validation losses, joint-angle prediction error, contact accuracy and the
decoded reach goal state.

All metrics decode z = μ (no sampling) on windows of the validation split, so they are
deterministic for given weights.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from ..errors import OscError
from ..windows import Split, WindowStore
from .vae import BetaVAE, kl_divergence, vae_loss

#: FK: joint angles ``(n, J)`` (rad) → positions ``(n, 3)`` (m).
ForwardKinematics = Callable[[np.ndarray], np.ndarray]


def _columns(names: list[str], field: str) -> np.ndarray:
    return np.array([i for i, n in enumerate(names) if n.split(".", 1)[0] == field], dtype=np.int64)


def _batches(anchors: np.ndarray, size: int) -> list[np.ndarray]:
    return [anchors[i:i + size] for i in range(0, len(anchors), size)]


#: validation windows per forward pass
VAL_BATCH = 2048


@torch.inference_mode()
def validation_losses(model: BetaVAE, store: WindowStore, val: np.ndarray, *, beta: float,
                      gamma: float) -> dict[str, float]:
    """Eq. 3/5 loss terms (``loss``, ``recon``, ``kl``, ``bce``) of z = μ, averaged over the windows ``val``.

    ``kl`` is the full KL divergence of the posterior (the loss weighs it by ``beta``).
    """
    model.eval()
    sums: dict[str, float] = {}
    for i in range(0, len(val), VAL_BATCH):
        b = store.gather(val[i:i + VAL_BATCH])
        contact = torch.from_numpy(b.contact) if model.has_predictor else None
        out = model(torch.from_numpy(b.x), torch.from_numpy(b.action), sample=False)
        terms = vae_loss(out, torch.from_numpy(b.y), contact, beta=beta, gamma=gamma)
        terms["kl"] = kl_divergence(out.mu, out.logvar)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + float(v) * len(b.anchors)
    return {k: v / len(val) for k, v in sums.items()}


@torch.inference_mode()
def evaluate(model: BetaVAE, store: WindowStore, anchors: np.ndarray | None = None, *, field: str = "joint_pos",
             batch_size: int = 2048) -> dict[str, float]:
    """Held-out metrics over ``anchors`` (default: the validation split).

    * ``joint_angle_nmse``: mean over the joints of field ``field`` of the MSE of the decoded
      joint angles (all M+1 predicted steps) divided by that joint's variance over the same
      targets — 0 is perfect, 1 is no better than predicting each joint's mean;
    * ``recon_mse``: Eq. 3's MSE over all normalised target columns;
    * ``kl``: mean KL divergence of the posterior;
    * ``contact_accuracy``: fraction of the J×C contact states the performance predictor gets
      right (logit > 0), when the model has one.
    """
    anchors = store.split(Split.VAL) if anchors is None else np.asarray(anchors, dtype=np.int64)
    if len(anchors) == 0:
        raise OscError("no held-out windows to evaluate (the validation split is empty)")
    names = store.info["target_features"]
    cols = _columns(names, field)
    if len(cols) == 0:
        raise OscError(f"the model's targets have no {field!r} columns")
    model.eval()
    n_el = 0
    sse = np.zeros(len(cols))
    s1 = np.zeros(len(cols))
    s2 = np.zeros(len(cols))
    recon_sum = kl_sum = 0.0
    correct = total_contacts = 0
    for chunk in _batches(np.sort(anchors), batch_size):
        b = store.gather(chunk)
        x, a, y = torch.from_numpy(b.x), torch.from_numpy(b.action), b.y
        mu, logvar = model.encode(x)
        y_hat = model.decode(mu, a).numpy()
        kl_sum += float(kl_divergence(mu, logvar)) * len(chunk)
        recon_sum += float(np.mean((y_hat - y) ** 2, dtype=np.float64)) * len(chunk)
        yj, hj = y[..., cols].reshape(-1, len(cols)).astype(np.float64), y_hat[..., cols].reshape(-1, len(cols))
        sse += np.sum((hj - yj) ** 2, axis=0)
        s1 += yj.sum(0)
        s2 += (yj ** 2).sum(0)
        n_el += len(yj)
        if model.has_predictor and b.contact.size:
            pred = model.predict_contacts(mu).numpy() > 0
            correct += int(np.sum(pred == b.contact))
            total_contacts += b.contact.size
    var = s2 / n_el - (s1 / n_el) ** 2
    mse = sse / n_el
    varying = var > 1e-12  # a joint that never moves has no variance to normalise by
    out: dict[str, float] = {
        "joint_angle_nmse": float(np.mean(mse[varying] / var[varying])) if varying.any() else float("nan"),
        "recon_mse": recon_sum / len(anchors),
        "kl": kl_sum / len(anchors),
        "windows": float(len(anchors)),
    }
    for i in np.flatnonzero(varying):
        out[f"nmse.{names[cols[i]]}"] = float(mse[i] / var[i])
    if total_contacts:
        out["contact_accuracy"] = correct / total_contacts
    return out


@torch.inference_mode()
def reach_goal_error(model: BetaVAE, store: WindowStore, fk: ForwardKinematics, *, split: Split = Split.VAL,
                     joint_field: str = "joint_pos", ee_field: str = "ee_pos", goal_field: str = "goal_pos",
                     ) -> dict[str, float]:
    """How well the decoded goal state reaches: FK of the decoded joint angles of each episode's last window.

    For every episode of ``split`` the final state x_T is encoded, z = μ decoded, and ``fk``
    applied to the decoded joint angles; the result is compared with the goal position and with
    the recorded final end-effector position (both from the window's inputs, in metres).
    """
    eps = store.val_episodes if Split(split) is Split.VAL else store.train_episodes
    if len(eps) == 0:
        raise OscError(f"no episodes in the {split} split to evaluate the goal state on")
    last = store.offsets[eps + 1] - 1 - store.spec.future_ticks
    anchors = last[np.isin(last, store.anchors)]
    if len(anchors) == 0:
        raise OscError("no episode is long enough for a window ending at its final state")
    in_names, tgt_names = store.info["input_features"], store.info["target_features"]
    q_cols = _columns(tgt_names, joint_field)
    ee_cols, goal_cols = _columns(in_names, ee_field), _columns(in_names, goal_field)
    if len(q_cols) == 0 or len(ee_cols) != 3 or len(goal_cols) != 3:
        raise OscError(f"reach goal evaluation needs {joint_field} targets and {ee_field}, {goal_field} inputs")
    model.eval()
    b = store.gather(anchors)
    raw = store.gather(anchors, normalise=False)
    mu, _ = model.encode(torch.from_numpy(b.x))
    y = model.decode(mu, torch.from_numpy(b.action)).numpy()[:, 0] * store.y_std + store.y_mean
    reached = np.asarray(fk(y[:, q_cols].astype(np.float64)), dtype=np.float64).reshape(len(anchors), 3)
    goal = raw.x[:, -1, goal_cols].astype(np.float64)
    final = raw.x[:, -1, ee_cols].astype(np.float64)
    to_goal = np.linalg.norm(reached - goal, axis=1)
    to_final = np.linalg.norm(reached - final, axis=1)
    return {
        "goal_error_median_m": float(np.median(to_goal)),
        "goal_error_mean_m": float(np.mean(to_goal)),
        "goal_error_max_m": float(np.max(to_goal)),
        "final_ee_error_median_m": float(np.median(to_final)),
        "goal_episodes": float(len(anchors)),
    }


def final_metrics(model: BetaVAE, store: WindowStore, best_row: dict[str, Any],
                  fk: ForwardKinematics | None = None) -> dict[str, float]:
    """A trained model's held-out metrics: the validation terms of its best epoch (``best_row``, measured
    on exactly these weights), :func:`evaluate`'s and, given the arm's ``fk``, :func:`reach_goal_error`'s."""
    metrics = {k: float(v) for k, v in best_row.items() if k.startswith("val_") and v is not None}
    held_out = evaluate(model, store)  # its recon_mse and kl repeat val_recon and val_kl
    metrics["val_windows"] = held_out.pop("windows")
    metrics |= {k: v for k, v in held_out.items() if k not in ("recon_mse", "kl")}
    if fk is not None:
        metrics |= reach_goal_error(model, store, fk)
    return metrics
