"""I/O benchmark: bulk MCAP write and columnar read against per-message rosbags + mcap, and write memory.

    python benchmarks/bench_io.py [--ticks 720000] [--workdir DIR]

On a synthetic quadruped episode (``random_episode``) it measures, in one run:

* our MCAP write (``write_episode``) against rosbags ``serialize_cdr`` per message plus
  ``mcap.writer.Writer.add_message`` on the same messages (the messages decoded from our file);
* our columnar read (``read_columns``, every topic) against rosbags ``AnyReader`` +
  ``deserialize_cdr`` of every message;
* the peak memory of our write in a fresh subprocess (tracemalloc peak and resident-set growth)
  relative to the bytes of the episode arrays written.

Each section is a function ``(Context) -> list[Row]``; ``main`` runs ``SECTIONS`` and then any
extra sections handed to it, and prints one results table.
"""

from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

from mcap.writer import CompressionType, Writer
from rosbags.highlevel import AnyReader

from oscdata.io.mcap import read_columns, write_episode
from oscdata.io.mcap.writer import offered_qos_profiles
from oscdata.io.msgtypes import schema_text, typestore
from oscdata.layout import QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode

TARGET_WRITE = 2.5
TARGET_READ = 3.0
TARGET_MEMORY = 2.0


@dataclass
class Row:
    """One line of the results table."""

    measure: str
    value: str
    note: str = ""


@dataclass
class Context:
    """Shared state of a benchmark run: the episode, the work directory and measured numbers."""

    ticks: int
    workdir: Path
    seed: int = 0
    numbers: dict[str, float] = field(default_factory=dict)

    @cached_property
    def episode(self) -> Episode:
        return random_episode(QUADRUPED, self.ticks, seed=self.seed)

    @property
    def mcap_path(self) -> Path:
        return self.workdir / "episode.mcap"


def _rate(count: float, seconds: float) -> str:
    return f"{count / seconds:,.0f}/s"


def _verdict(met: bool, target: str) -> str:
    return f"target {target}: {'met' if met else 'MISSED'}"


def bench_mcap_write(ctx: Context) -> list[Row]:
    """Our bulk writer on the whole episode (after a small warm-up for one-time type set-up)."""
    episode = ctx.episode
    write_episode(ctx.workdir / "warmup.mcap", episode.slice(0, 100))
    gc.collect()
    t0 = time.perf_counter()
    result = write_episode(ctx.mcap_path, episode)
    seconds = time.perf_counter() - t0
    ctx.numbers.update(write_s=seconds, messages=result.messages, file_bytes=result.size_bytes)
    return [
        Row("ticks / messages", f"{ctx.ticks:,} / {result.messages:,}", f"{len(result.topics)} topics"),
        Row("our MCAP write", f"{seconds:.2f} s",
            f"{_rate(result.messages, seconds)} msgs, {_rate(ctx.ticks, seconds)} ticks, "
            f"{result.size_bytes / 2**20:.0f} MiB in {result.chunks} chunks"),
    ]


def bench_mcap_read(ctx: Context) -> list[Row]:
    """Our columnar read of every topic."""
    gc.collect()
    t0 = time.perf_counter()
    cols = read_columns(ctx.mcap_path)
    seconds = time.perf_counter() - t0
    messages = sum(c.messages for c in cols.values())
    ctx.numbers.update(read_s=seconds)
    return [Row("our columnar read", f"{seconds:.2f} s", f"{_rate(messages, seconds)} msgs, all topics")]


def bench_baselines(ctx: Context) -> list[Row]:
    """rosbags AnyReader + deserialize_cdr (read) and serialize_cdr + Writer.add_message (write), one pass.

    Every message of our file is decoded (timed as read), then serialised again and added to an
    mcap Writer with zstd 1 MiB chunks (timed as write); the loop time minus the write time is the read.
    """
    store = typestore()
    out = ctx.workdir / "baseline.mcap"
    clock = time.perf_counter
    write_s = 0.0
    count = 0
    gc.collect()
    with AnyReader([ctx.mcap_path]) as reader, open(out, "wb") as fh:
        writer = Writer(fh, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="baseline")
        channels = {}
        for conn in reader.connections:
            sid = writer.register_schema(conn.msgtype, "ros2msg", schema_text(conn.msgtype).encode())
            channels[conn.id] = writer.register_channel(conn.topic, "cdr", sid,
                                                        {"offered_qos_profiles": offered_qos_profiles()})
        deserialize, serialize, add = reader.deserialize, store.serialize_cdr, writer.add_message
        t0 = clock()
        for conn, timestamp, raw in reader.messages():
            msg = deserialize(raw, conn.msgtype)
            t1 = clock()
            add(channels[conn.id], timestamp, serialize(msg, conn.msgtype), timestamp)
            write_s += clock() - t1
            count += 1
        t1 = clock()
        writer.finish()
        write_s += clock() - t1
        loop_s = clock() - t0
    read_s = loop_s - write_s
    ctx.numbers.update(base_write_s=write_s, base_read_s=read_s)
    w_ratio = write_s / ctx.numbers["write_s"]
    r_ratio = read_s / ctx.numbers["read_s"]
    return [
        Row("baseline write: serialize_cdr + add_message", f"{write_s:.2f} s", f"{_rate(count, write_s)} msgs"),
        Row("write speed-up", f"{w_ratio:.1f}x", _verdict(w_ratio >= TARGET_WRITE, f">= {TARGET_WRITE}x")),
        Row("baseline read: AnyReader + deserialize_cdr", f"{read_s:.2f} s", f"{_rate(count, read_s)} msgs"),
        Row("read speed-up", f"{r_ratio:.1f}x", _verdict(r_ratio >= TARGET_READ, f">= {TARGET_READ}x")),
    ]


_MEMORY_PROBE = r"""
import gc, json, sys, tracemalloc
from pathlib import Path
from oscdata.io.mcap import write_episode
from oscdata.layout import QUADRUPED
from oscdata.layout.synthetic import random_episode

ticks, seed, workdir = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
episode = random_episode(QUADRUPED, ticks, seed=seed)
arrays = sum(v.nbytes for v in episode.data.values())
write_episode(workdir / "probe-warmup.mcap", episode.slice(0, 100))
gc.collect()
before = rss()
try:
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # reset the resident-set high-water mark
    resettable = True
except OSError:
    resettable = False
write_episode(workdir / "probe.mcap", episode)
rss_peak = hwm() - before if resettable else None
gc.collect()
tracemalloc.start()
write_episode(workdir / "probe.mcap", episode)
traced = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
print(json.dumps({"arrays": arrays, "traced_peak": traced, "rss_growth": rss_peak}))
"""


def bench_write_memory(ctx: Context) -> list[Row]:
    """Peak memory of our write in a fresh process, against the bytes of the arrays written."""
    proc = subprocess.run([sys.executable, "-c", _MEMORY_PROBE, str(ctx.ticks), str(ctx.seed), str(ctx.workdir)],
                          capture_output=True, text=True, check=True)
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    arrays = info["arrays"]
    rows = [Row("episode arrays written", f"{arrays / 2**20:.1f} MiB")]
    ratio = info["traced_peak"] / arrays
    rows.append(Row("write peak (tracemalloc)", f"{info['traced_peak'] / 2**20:.1f} MiB",
                    f"{ratio:.2f}x arrays, " + _verdict(ratio < TARGET_MEMORY, f"< {TARGET_MEMORY}x")))
    if info["rss_growth"] is not None:
        ratio = info["rss_growth"] / arrays
        rows.append(Row("write peak (resident-set growth)", f"{info['rss_growth'] / 2**20:.1f} MiB",
                        f"{ratio:.2f}x arrays"))
    return rows


TARGET_LEROBOT_FPS = 100_000


def bench_lerobot(ctx: Context) -> list[Row]:
    """LeRobot v3.0 write rate of the same ticks, as 60-second episodes (the official writer: ~940 frames/s)."""
    from bench_lerobot_io import bench_lerobot_write  # sibling script; benchmarks/ is on sys.path when run

    per = 60 * 400
    episodes = [ctx.episode.slice(s, min(s + per, ctx.ticks)) for s in range(0, ctx.ticks, per)]
    w = bench_lerobot_write(episodes, ctx.workdir / "lerobot")
    fps = w["frames_per_s"]
    return [Row("our LeRobot write", f"{w['seconds']:.2f} s",
                f"{fps:,.0f} frames/s, {len(episodes)} episodes; "
                + _verdict(fps >= TARGET_LEROBOT_FPS, f">= {TARGET_LEROBOT_FPS:,} frames/s"))]


SECTIONS: list[Callable[[Context], list[Row]]] = [bench_mcap_write, bench_mcap_read, bench_baselines,
                                                  bench_write_memory, bench_lerobot]


def print_table(rows: Sequence[Row]) -> None:
    """The results as an aligned text table."""
    w1 = max(len(r.measure) for r in rows)
    w2 = max(len(r.value) for r in rows)
    print(f"{'measure':<{w1}}  {'value':>{w2}}  note")
    print(f"{'-' * w1}  {'-' * w2}  ----")
    for r in rows:
        print(f"{r.measure:<{w1}}  {r.value:>{w2}}  {r.note}")


def main(argv: Sequence[str] | None = None, extra_sections: Sequence[Callable[[Context], list[Row]]] = ()) -> int:
    """Run every section and print the results table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=720_000, help="quadruped ticks (400 Hz) in the episode")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workdir", type=Path, default=None, help="scratch directory (default: a temporary one)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="oscdata-bench-") as tmp:
        workdir = args.workdir or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        ctx = Context(args.ticks, workdir, args.seed)
        rows: list[Row] = []
        for section in [*SECTIONS, *extra_sections]:
            rows += section(ctx)
        print_table(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
