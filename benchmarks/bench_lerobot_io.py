"""LeRobot v3.0 write and read-back throughput (pyarrow writer vs the official writer's ~940 frames/s).

Run: ``python benchmarks/bench_lerobot_io.py [--episodes 12 --length 60000]`` (720,000 quadruped ticks,
30 minutes at 400 Hz, by default).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from oscdata.io.lerobot import LeRobotReader, LeRobotWriter, validate_lerobot
from oscdata.layout import QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode


def _size(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def bench_lerobot_write(episodes: Sequence[Episode], root: str | Path | None = None, **writer_kwargs: Any) -> dict:
    """Write ``episodes`` with :class:`LeRobotWriter` and time it (stats included).

    Writes under ``root`` (kept) or a temporary directory (removed). Returns frames, seconds,
    frames_per_s, bytes on disk and the number of data files.
    """
    if not episodes:
        raise ValueError("no episodes to write")
    layout = episodes[0].layout
    tmp = None if root is not None else Path(tempfile.mkdtemp(prefix="bench-lerobot-"))
    out = Path(root) if root is not None else tmp / "lerobot"
    try:
        t0 = time.perf_counter()
        with LeRobotWriter(out, layout, **writer_kwargs) as writer:
            for ep in episodes:
                writer.add_episode(ep)
        seconds = time.perf_counter() - t0
        frames = sum(len(ep) for ep in episodes)
        return {
            "frames": frames,
            "seconds": seconds,
            "frames_per_s": frames / seconds,
            "bytes": _size(out),
            "data_files": len(list((out / "data").glob("*/*.parquet"))),
        }
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def bench_lerobot_read(root: str | Path, episodes: Sequence[Episode] | None = None) -> dict:
    """Read every episode of the dataset at ``root`` back and time it; with ``episodes``, check bit-identity."""
    layout = episodes[0].layout if episodes else QUADRUPED
    t0 = time.perf_counter()
    back = list(LeRobotReader(root, layout).episodes())
    seconds = time.perf_counter() - t0
    frames = sum(len(ep) for ep in back)
    identical = None if episodes is None else all(a.equals(b) for a, b in zip(episodes, back, strict=True))
    return {"frames": frames, "seconds": seconds, "frames_per_s": frames / seconds, "identical": identical}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--length", type=int, default=60_000)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    episodes = [random_episode(QUADRUPED, args.length, seed=i) for i in range(args.episodes)]
    print(f"generated {args.episodes} x {args.length} quadruped ticks in {time.perf_counter() - t0:.1f} s")
    with tempfile.TemporaryDirectory(prefix="bench-lerobot-") as tmp:
        root = Path(tmp) / "lerobot"
        w = bench_lerobot_write(episodes, root)
        print(f"write: {w['frames']} frames in {w['seconds']:.2f} s = {w['frames_per_s']:,.0f} frames/s "
              f"({w['bytes'] / 2**20:.0f} MiB, {w['data_files']} data files)")
        r = bench_lerobot_read(root, episodes)
        print(f"read:  {r['frames']} frames in {r['seconds']:.2f} s = {r['frames_per_s']:,.0f} frames/s "
              f"(bit-identical: {r['identical']})")
        t0 = time.perf_counter()
        problems = validate_lerobot(root, QUADRUPED)
        print(f"validate: {len(problems)} problem(s) in {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
