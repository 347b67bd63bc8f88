"""Closed-loop planning-step latency of the trot model at batch 1 on one thread.

    python benchmarks/bench_infer.py [--model ID_OR_DIR] [--root models] [--calls 5000]

One step: normalise an Eq. 1 window (N × Fin), encode, overwrite the drive dimension of z,
decode with the action, denormalise X̂_k^+ (:class:`oscdata.model.PlanStep`). Without
``--model`` the trot preset's architecture is used with its initial weights and unit statistics
(latency does not depend on the weights). Prints p50/p99 (target p99 ≤ 1 ms).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from oscdata.model import BetaVAE, LoadedModel, ModelDims, Normaliser, PlanStep, load, preset

TARGET_P99_MS = 1.0


def untrained_trot() -> LoadedModel:
    """The trot preset's network (seeded initial weights) with zero-mean, unit-std statistics."""
    recipe = preset("trot")
    dims = ModelDims.from_spec(recipe.window)
    torch.manual_seed(0)
    model = BetaVAE(recipe.model, dims).eval()
    f, g, a = dims.input_features, dims.target_features, dims.action_dim
    stats = Normaliser(np.zeros(f, np.float32), np.ones(f, np.float32), np.zeros(g, np.float32),
                       np.ones(g, np.float32), np.zeros(a, np.float32), np.ones(a, np.float32))
    return LoadedModel(model, {"drive": None}, recipe, stats, Path("."), "untrained")


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Time ``--calls`` planning steps after a warm-up and print the percentiles."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=None)
    ap.add_argument("--root", default="models")
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--drive-dim", type=int, default=0)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    loaded = load(args.model, args.root) if args.model else untrained_trot()
    step = PlanStep(loaded)
    dims = loaded.model.dims
    rng = np.random.default_rng(0)
    windows = rng.normal(size=(64, dims.history, dims.input_features)).astype(np.float32)
    actions = rng.normal(size=(64, dims.action_dim)).astype(np.float32)
    for i in range(500):
        step(windows[i % 64], actions[i % 64], {args.drive_dim: 0.5})
    times = np.empty(args.calls)
    for i in range(args.calls):
        phase = 2 * np.pi * i / 400.0
        t0 = time.perf_counter_ns()
        step(windows[i % 64], actions[i % 64], {args.drive_dim: float(np.sin(phase) ** 3)})
        times[i] = time.perf_counter_ns() - t0
    p50, p99 = np.percentile(times, [50, 99]) / 1e6
    print(f"model {loaded.model_id}: X_k ({dims.history}, {dims.input_features}) → z ({loaded.model.latent_dim}) → "
          f"X̂_k^+ ({dims.target_steps}, {dims.target_features}); batch 1, 1 thread, {args.calls} calls")
    print(f"p50 {p50:.3f} ms   p99 {p99:.3f} ms   max {times.max() / 1e6:.3f} ms   "
          f"target p99 ≤ {TARGET_P99_MS} ms: {'met' if p99 <= TARGET_P99_MS else 'MISSED'}")
    return {"p50_ms": float(p50), "p99_ms": float(p99)}


if __name__ == "__main__":
    main()
