"""Open-loop Eq. 9 reaching over random goals for several trained models (acceptance numbers).

For every (latent size, seed) asked for, the model is trained on the dataset (or reused from the
registry when it is already trained) and selected on its held-out goal-state error: the median FK
distance of the decoded goal joint angles to the goal over the validation episodes
(``reach_goal_error``). A model above ``--threshold`` is retrained from restart seeds
``seed + 1000·j`` (j = 1..``--restarts``) and the candidate with the smallest held-out goal error is
kept; the report says which. Each kept model is then deployed open loop to the same ``--goals``
random goals (deployment seed ``--seed``), and the simulated final error, success within 3 cm,
joint position / velocity limit checks and the first-step jump are reported.

    python benchmarks/reach_eval.py --dataset datasets/reach-2000 --models models \
        --seeds 0 1 2 3 --paper-latents 2 3 --goals 100 --out reach_eval/results.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import torch

from oscdata.control.reaching import ReachDeployConfig
from oscdata.jobs.reach import deploy_reach
from oscdata.model import load, preset, train_dataset
from oscdata.sim.arm import JointReachEnv
from oscdata.sim.arm_ik import forward_kinematics

RESTART_STRIDE = 1000


def trained(dataset: Path, root: Path, latent: int, seed: int) -> dict[str, Any]:
    """Train (or find) one model; returns its id, path and held-out metrics."""
    t0 = time.perf_counter()
    recipe = preset("reach").with_overrides(latent_dim=latent)
    result = train_dataset(dataset, recipe, seed, root=root, fk=forward_kinematics)
    return {"model_id": result.model_id, "path": str(result.path), "seed": seed, "latent_dim": latent,
            "held_out_goal_error_median_m": result.metrics["goal_error_median_m"],
            "held_out_goal_error_max_m": result.metrics["goal_error_max_m"],
            "joint_angle_nmse": result.metrics["joint_angle_nmse"],
            "train_s": round(time.perf_counter() - t0, 1), "already_trained": result.already_trained}


def select(dataset: Path, root: Path, latent: int, seed: int, threshold: float, restarts: int) -> dict[str, Any]:
    """The model for ``seed``, retrained from restart seeds while its held-out goal error is above ``threshold``."""
    candidates = [trained(dataset, root, latent, seed)]
    j = 0
    while candidates[-1]["held_out_goal_error_median_m"] > threshold and j < restarts:
        j += 1
        candidates.append(trained(dataset, root, latent, seed + RESTART_STRIDE * j))
    best = min(candidates, key=lambda c: c["held_out_goal_error_median_m"])
    return dict(best, slot_seed=seed, candidates=candidates, retrained=len(candidates) > 1)


def evaluate(entry: dict[str, Any], n_goals: int, seed: int, env: JointReachEnv,
             config: ReachDeployConfig) -> dict[str, Any]:
    """Deploy one model on the shared random goals; the summary without the per-goal list."""
    t0 = time.perf_counter()
    summary = deploy_reach(load(entry["path"]), n_goals=n_goals, seed=seed, env=env, config=config)
    failed = [{"index": g["index"], "goal": [round(v, 3) for v in g["goal"]], "final_error_m": g["final_error_m"]}
              for g in summary["goals"] if not g["success"]]
    summary = {k: v for k, v in summary.items() if k != "goals"}
    return dict(summary, failed=failed, deploy_s=round(time.perf_counter() - t0, 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--models", type=Path, required=True, help="model registry root")
    ap.add_argument("--latent", type=int, default=4, help="latent size of the seed study (the reach preset's)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--paper-latents", type=int, nargs="*", default=[2, 3], help="also evaluated, seed 0")
    ap.add_argument("--goals", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0, help="deployment seed (goals and starts)")
    ap.add_argument("--threshold", type=float, default=0.015, help="held-out goal error (m) above which to retrain")
    ap.add_argument("--restarts", type=int, default=2)
    ap.add_argument("--horizon", type=int, default=40)
    ap.add_argument("--action", default="rest")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    torch.set_num_threads(1)  # batch-1 inference; leave the other core to the simulator and neighbours

    slots = [(args.latent, s) for s in args.seeds] + [(d, 0) for d in args.paper_latents]
    config = ReachDeployConfig(horizon=args.horizon, action=args.action)
    env = JointReachEnv()
    rows = []
    try:
        for latent, seed in slots:
            entry = select(args.dataset, args.models, latent, seed, args.threshold, args.restarts)
            entry["deploy"] = evaluate(entry, args.goals, args.seed, env, config)
            rows.append(entry)
            d = entry["deploy"]
            print(f"latent {latent} seed {seed} -> {entry['model_id']} (seed {entry['seed']}"
                  f"{', retrained' if entry['retrained'] else ''}): held-out goal FK error median "
                  f"{entry['held_out_goal_error_median_m'] * 100:.2f} cm | success {d['success_rate']:.0%}, "
                  f"final error median {d['final_error_m']['median'] * 100:.2f} cm, p90 "
                  f"{d['final_error_m']['p90'] * 100:.2f} cm, max {d['final_error_m']['max'] * 100:.2f} cm, "
                  f"limits {d['joint_limits_respected'] and d['velocity_limits_respected']} (peak speed "
                  f"{d['peak_speed_ratio']:.0%}), first jump {d['first_target_jump_rad']:g} rad, "
                  f"table contacts {d['table_contacts']}", flush=True)
    finally:
        env.close()
    report = {"dataset": str(args.dataset), "goals": args.goals, "deploy_seed": args.seed,
              "threshold_m": args.threshold, "config": vars(args) | {"dataset": str(args.dataset),
                                                                      "models": str(args.models),
                                                                      "out": str(args.out)},
              "models": rows}
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
