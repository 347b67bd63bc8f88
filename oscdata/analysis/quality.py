"""Dataset quality metrics: how well the trot expert tracks its commands and how the reach expert reaches.

Pure functions over episodes (or, for reaching, their per-episode measurements); each returns
JSON-able numbers that go into a dataset's manifest.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..errors import OscError
from ..layout import QUADRUPED, Episode
from ..sim.a1_model import TORQUE_LIMITS
from .motion import heading_twist

_LIMITS = np.array(TORQUE_LIMITS)


def _settled_mask(cmd: np.ndarray, push: np.ndarray, settle: int) -> np.ndarray:
    """Ticks ``settle`` or more ticks after the last command change and after the last push."""
    n = len(cmd)
    changed = np.zeros(n, dtype=bool)
    changed[1:] = np.any(cmd[1:] != cmd[:-1], axis=1)
    changed |= np.any(push != 0.0, axis=1)
    idx = np.arange(n)
    last = np.maximum.accumulate(np.where(changed, idx, -(settle + 1)))
    return idx - last >= settle


def trot_quality(episodes: list[Episode], settle_s: float = 0.5) -> dict[str, object]:
    """Quality metrics of trot episodes, JSON-able.

    Twist tracking errors are RMSEs over whole gait cycles (from ``gait_phase`` wrap to wrap) of the
    cycle-mean measured twist (v_x, v_y in the heading frame, w_z) minus the cycle-mean command,
    over cycles lying entirely ``settle_s`` or more after the last change of the command (a command
    ramp counts as changing on every tick) and after any push; ``None`` when no cycle qualifies.
    Contact agreement is the fraction of ticks in which FR and RL share a contact state and FL and
    RR do too; the duty factor is the
    mean fraction of ticks a foot is in contact. Torque clipping counts ticks where any joint hit
    its limit at any physics step (``meta['clipped_ticks']``; from the logged torques otherwise).
    """
    if not episodes:
        raise OscError("trot_quality needs at least one episode")
    rate = QUADRUPED.rate_hz
    settle = round(settle_s * rate)
    errors = []
    agree = contact_ticks = ticks = clipped = 0
    per_foot = np.zeros(4)
    max_ratio = 0.0
    falls = []
    for i, ep in enumerate(episodes):
        n = len(ep)
        ticks += n
        if ep.meta.get("fell"):
            falls.append(ep.meta.get("index", i))
        if n == 0:
            continue
        contact = ep.data["contact"]
        agree += int(np.sum((contact[:, 0] == contact[:, 3]) & (contact[:, 1] == contact[:, 2])))
        per_foot += contact.sum(axis=0)
        contact_ticks += n
        ratio = np.abs(ep.data["joint_torque"].astype(np.float64)) / _LIMITS
        max_ratio = max(max_ratio, float(ratio.max()))
        if "clipped_ticks" in ep.meta:
            clipped += int(ep.meta["clipped_ticks"])  # type: ignore[arg-type]
        else:
            clipped += int(np.sum(np.any(ratio >= 1.0 - 1e-6, axis=1)))
        cmd = ep.data["cmd_twist"].astype(np.float64)
        meas = heading_twist(ep)
        ok = _settled_mask(cmd, ep.data["push_force"], settle)
        phase = ep.data["gait_phase"][:, 0]
        starts = np.flatnonzero(np.diff(phase) < -0.5) + 1
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            if ok[a:b].all():
                errors.append(meas[a:b].mean(axis=0) - cmd[a:b].mean(axis=0))
    err = np.array(errors).reshape(-1, 3)
    rmse = [float(x) for x in np.sqrt(np.mean(err**2, axis=0))] if len(err) else [None, None, None]
    duty = per_foot / max(contact_ticks, 1)
    return {
        "episodes": len(episodes),
        "ticks": int(ticks),
        "duration_s": ticks / rate,
        "falls": len(falls),
        "fallen_episodes": falls,
        "cycles_evaluated": len(err),
        "vx_rmse": rmse[0],
        "vy_rmse": rmse[1],
        "wz_rmse": rmse[2],
        "diagonal_contact_agreement": agree / max(contact_ticks, 1),
        "duty_factor": float(duty.mean()),
        "duty_factor_per_foot": {leg: float(d) for leg, d in zip(QUADRUPED.foot_names, duty, strict=True)},
        "torque_clip_fraction": clipped / max(ticks, 1),
        "max_torque_ratio": max_ratio,
    }


def reach_quality(episodes: Iterable[Episode | dict[str, object]]) -> dict[str, object]:
    """Quality metrics over episodes (or their ``meta`` dicts), JSON-able.

    ``success_rate``, ``table_contacts`` (arm–table contacts over all physics steps),
    ``episodes_with_contact``, ``path_length_ratio`` median / p95 / max, ``final_error_m``
    percentiles, ``final_speed_mps`` max, ``ticks`` mean / max, and ``nonfinite_episodes``
    (episodes with NaN or inf in any float field; always 0 for metas, which carry no arrays).
    """
    metas: list[dict[str, object]] = []
    nonfinite = 0
    for ep in episodes:
        if isinstance(ep, Episode):
            metas.append(ep.meta)
            if not all(np.isfinite(a).all() for a in ep.data.values() if a.dtype.kind == "f"):
                nonfinite += 1
        else:
            metas.append(ep)
    n = len(metas)
    if n == 0:
        raise OscError("reach quality needs at least one episode")

    def col(key: str) -> np.ndarray:
        try:
            return np.array([float(m[key]) for m in metas])  # type: ignore[arg-type]
        except KeyError:
            raise OscError(f"episode meta lacks {key!r}; not a reach rollout") from None

    err = col("final_error_m")
    ratio = col("path_length_ratio")
    contacts = col("table_contacts")
    ticks = col("ticks")
    pct = (50, 90, 95, 99)
    return {
        "episodes": n,
        "success_rate": float(np.mean([bool(m["success"]) for m in metas])),
        "table_contacts": int(contacts.sum()),
        "episodes_with_contact": int(np.count_nonzero(contacts)),
        "path_length_ratio": {
            "median": float(np.median(ratio)),
            "p95": float(np.percentile(ratio, 95)),
            "max": float(ratio.max()),
        },
        "final_error_m": {f"p{p}": float(np.percentile(err, p)) for p in pct} | {"max": float(err.max())},
        "final_speed_mps_max": float(col("final_speed_mps").max()),
        "ticks": {"mean": float(ticks.mean()), "max": int(ticks.max()), "total": int(ticks.sum())},
        "nonfinite_episodes": nonfinite,
    }
