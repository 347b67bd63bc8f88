"""Window-store benchmark: gathering training batches against a plain numpy copy of the same bytes.

    python benchmarks/bench_windows.py [--ticks 720000] [--batch 256] [--repeats 300] [--workdir DIR]

Builds (once, cached in ``--workdir``) a trot window store over a synthetic quadruped dataset of
``--ticks`` ticks (``random_episode``, 3-minute episodes), then times, interleaved in one run,

* ``WindowStore.gather`` of a random sorted training batch (X_k, X_k^+, a_k, S_k, normalised), and
* ``ndarray.copy`` of a slice of a large array holding the same number of bytes, at a random offset,

and reports the median times, the bandwidths and their ratio (target ≥ 0.5), plus the one-off cost
of the in-memory feature tables the first gather builds.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from oscdata.layout import QUADRUPED
from oscdata.layout.synthetic import random_episode
from oscdata.windows import Split, WindowStore, build_store, preset

TARGET_RATIO = 0.5
EPISODE_TICKS = 72_000


def synthetic_store(ticks: int, workdir: Path) -> WindowStore:
    """A trot window store over ``ticks`` synthetic quadruped ticks (built once per size)."""
    out = workdir / f"trot-windows-{ticks}"
    if (out / "windows.json").is_file():
        return WindowStore.open(out)
    lengths = [EPISODE_TICKS] * (ticks // EPISODE_TICKS) + ([ticks % EPISODE_TICKS] if ticks % EPISODE_TICKS else [])
    episodes = (random_episode(QUADRUPED, n, seed=i) for i, n in enumerate(lengths))
    return build_store(episodes, lengths, preset("trot"), out,
                       dataset={"name": f"synthetic-{ticks}", "content_hash": f"synthetic-{ticks}"})


def _anon_huge_mib() -> float | None:
    """Anonymous memory of this process in transparent huge pages (Linux), in MiB."""
    try:
        for line in Path("/proc/self/smaps_rollup").read_text().splitlines():
            if line.startswith("AnonHugePages:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark, print a table and return the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=720_000)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=300)
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "oscdata-bench")
    args = ap.parse_args(argv)
    args.workdir.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    store = synthetic_store(args.ticks, args.workdir)
    t_store = time.perf_counter() - t0
    train = store.split(Split.TRAIN)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    first = store.gather(np.sort(rng.choice(train, args.batch, replace=False)))
    t_tables = time.perf_counter() - t0
    huge_mib = _anon_huge_mib()
    nbytes = first.x.nbytes + first.y.nbytes + first.action.nbytes + first.contact.nbytes
    n_floats = nbytes // 4
    # a source as large as the store's base arrays, so the copy reads memory, not cache
    source = np.random.default_rng(1).random(max(len(store.base) * store.base.shape[1], 4 * n_floats),
                                             dtype=np.float32)

    gather_s, copy_s = [], []
    for _ in range(args.repeats):
        anchors = np.sort(rng.choice(train, args.batch, replace=False))
        off = int(rng.integers(0, len(source) - n_floats))
        t0 = time.perf_counter()
        store.gather(anchors)
        t1 = time.perf_counter()
        source[off:off + n_floats].copy()
        t2 = time.perf_counter()
        gather_s.append(t1 - t0)
        copy_s.append(t2 - t1)
    g, c = statistics.median(gather_s), statistics.median(copy_s)
    ratio = c / g
    verdict = "met" if ratio >= TARGET_RATIO else "MISSED"
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rows = [
        ("store", f"{args.ticks:,} ticks, {store.num_windows:,} windows, "
                  f"base {store.base.nbytes / 2**20:,.0f} MiB", f"ready in {t_store:.1f} s"),
        ("batch", f"{args.batch} windows = {nbytes / 2**20:.2f} MiB", "x, y, action, contact"),
        ("feature tables", f"{t_tables:.2f} s", "one-off, on the first gather"),
        ("gather (median)", f"{g * 1e3:.3f} ms", f"{nbytes / g / 2**30:.2f} GiB/s, {args.batch / g:,.0f} windows/s"),
        ("numpy copy (median)", f"{c * 1e3:.3f} ms", f"{nbytes / c / 2**30:.2f} GiB/s"),
        ("ratio copy/gather", f"{ratio:.2f}", f"target ≥ {TARGET_RATIO}: {verdict}"),
        ("peak RSS", f"{peak_mib:,.0f} MiB", "whole process"),
        ("huge pages", "n/a" if huge_mib is None else f"{huge_mib:,.0f} MiB",
         "transparent huge pages backing the process after the tables were built"),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:<40} {note}")
    return {"gather_s": g, "copy_s": c, "ratio": ratio, "tables_s": t_tables, "peak_mib": peak_mib}


if __name__ == "__main__":
    main()
