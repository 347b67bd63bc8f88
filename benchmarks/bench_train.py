"""Training-throughput benchmark: the real data pipeline against the same model on pre-built tensors.

    python benchmarks/bench_train.py [--ticks 720000] [--steps 150] [--repeats 2] [--workdir DIR]

On a trot window store over ``--ticks`` synthetic quadruped ticks (built once, as in
``bench_windows.py``) it measures, each in a fresh subprocess so peak memory is per run:

* ``pipeline``: :class:`oscdata.model.Trainer` for one epoch of ``--steps`` steps (shuffled
  anchors → ``WindowStore.gather`` → tensors → forward, loss, backward, AdamW), timed from the
  first to the last step event, with the process's peak resident memory;
* ``prebuilt``: the same model, optimiser and :func:`train_step` looping over batches gathered
  into torch tensors beforehand.

Runs alternate ``--repeats`` times; the medians give samples/s and their ratio (target ≥ 0.8).
Peak memory while training on the 720,000-tick store: target < 3 GB.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from oscdata.model import Trainer, preset
from oscdata.model.optimise import build_model, deterministic, train_step
from oscdata.windows import Split, WindowStore

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_windows import synthetic_store  # noqa: E402

TARGET_RATIO = 0.8
TARGET_PEAK_GB = 3.0


def _recipe(steps: int):
    r = preset("trot")
    return replace(r, train=replace(r.train, epochs=1, samples_per_epoch=steps * r.train.batch_size,
                                    val_max_windows=256))


def run_pipeline(store_dir: Path, steps: int, out: Path) -> dict[str, float]:
    """One epoch of the real trainer; seconds between the first and last step."""
    store = WindowStore.open(store_dir)
    times: list[float] = []
    shutil.rmtree(out, ignore_errors=True)

    def hook(kind: str, info: dict) -> None:
        if kind == "step":
            times.append(time.perf_counter())

    Trainer(store, _recipe(steps), 0, root=out, name="bench").run(fresh=True, on_event=hook)
    n = len(times) - 1
    return {"samples_per_s": n * preset("trot").train.batch_size / (times[-1] - times[0]),
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def run_prebuilt(store_dir: Path, steps: int) -> dict[str, float]:
    """The same steps over batches gathered into tensors beforehand."""
    store = WindowStore.open(store_dir)
    recipe = _recipe(steps)
    t = recipe.train
    rng = np.random.default_rng(0)
    train = store.split(Split.TRAIN)
    batches = []
    for _ in range(min(steps, 40)):
        b = store.gather(np.sort(rng.choice(train, t.batch_size, replace=False)))
        batches.append(tuple(torch.from_numpy(v).clone() for v in (b.x, b.action, b.y, b.contact)))
    with deterministic(t.threads):
        model, opt = build_model(recipe, 0)
        params = list(model.parameters())
        noise = torch.Generator().manual_seed(0)
        model.train()
        start = 0.0
        for i in range(steps + 1):
            if i == 1:
                start = time.perf_counter()  # as for the pipeline: first to last step
            x, a, y, c = batches[i % len(batches)]
            train_step(model, opt, params, x, a, y, c, beta=t.beta, gamma=t.gamma, grad_clip=t.grad_clip,
                       generator=noise)
        elapsed = time.perf_counter() - start
    return {"samples_per_s": steps * t.batch_size / elapsed,
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark (or, with ``--child``, one measurement) and print the results."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=720_000)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "oscdata-bench")
    ap.add_argument("--child", choices=("pipeline", "prebuilt"))
    args = ap.parse_args(argv)
    args.workdir.mkdir(parents=True, exist_ok=True)
    store = synthetic_store(args.ticks, args.workdir)
    if args.child == "pipeline":
        res = run_pipeline(store.root, args.steps, args.workdir / "bench-models")
        print(json.dumps(res))
        return res
    if args.child == "prebuilt":
        res = run_prebuilt(store.root, args.steps)
        print(json.dumps(res))
        return res
    results: dict[str, list[dict[str, float]]] = {"pipeline": [], "prebuilt": []}
    for _ in range(args.repeats):
        for kind in ("pipeline", "prebuilt"):
            out = subprocess.run([sys.executable, __file__, "--child", kind, "--ticks", str(args.ticks),
                                  "--steps", str(args.steps), "--workdir", str(args.workdir)],
                                 check=True, capture_output=True, text=True).stdout
            results[kind].append(json.loads(out.strip().splitlines()[-1]))
    pipe = statistics.median(r["samples_per_s"] for r in results["pipeline"])
    pre = statistics.median(r["samples_per_s"] for r in results["prebuilt"])
    peak = max(r["peak_rss_mib"] for r in results["pipeline"])
    ratio = pipe / pre
    rows = [
        ("store", f"{args.ticks:,} ticks, {store.num_windows:,} windows", "trot preset, batch 256, 2 threads"),
        ("pipeline", f"{pipe:,.0f} samples/s", "Trainer: gather + step, " + ", ".join(
            f"{r['samples_per_s']:,.0f}" for r in results["pipeline"])),
        ("pre-built tensors", f"{pre:,.0f} samples/s", ", ".join(f"{r['samples_per_s']:,.0f}"
                                                                for r in results["prebuilt"])),
        ("ratio", f"{ratio:.2f}", f"target ≥ {TARGET_RATIO}: {'met' if ratio >= TARGET_RATIO else 'MISSED'}"),
        ("peak RSS training", f"{peak / 1024:.2f} GiB",
         f"target < {TARGET_PEAK_GB} GB: {'met' if peak * 2**20 < TARGET_PEAK_GB * 1e9 else 'MISSED'}"),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:<24} {note}")
    return {"pipeline": pipe, "prebuilt": pre, "ratio": ratio, "peak_rss_mib": peak}


if __name__ == "__main__":
    main()
