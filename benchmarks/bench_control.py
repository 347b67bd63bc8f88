"""The deployed 400 Hz control tick of latent walking, timed as ``osc deploy trot`` runs it.

    python benchmarks/bench_control.py MODEL [--root models] [--dataset DIR] [--seconds 10]
        [--injection dim,lock]

Runs a real deployment (:func:`oscdata.jobs.walk.run_walking`, one torch thread, batch 1) and
times, for every latent-controlled tick, what the controller does between two physics steps: the
row of the last tick kept, the Eq. 1 window built from the live state and encoded, the drive
injected, the latent and the command decoded into the plan and the contact probabilities, the
tracking QP solved and the servo command (with its feed-forward torque) returned. The physics step
and the logging are outside the timed part. Prints p50/p99/max per injection mode against the
2.5 ms budget of 400 Hz (target: p99 ≤ 1 ms for the default injection).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence

import numpy as np

from oscdata.errors import OscError
from oscdata.jobs.drive import ensure_drive
from oscdata.jobs.walk import run_walking, walking_config, warmup_ticks
from oscdata.sim.quadruped import JointCommand, TickState
from oscdata.sim.quadruped_rollout import QuadrupedController

BUDGET_MS = 1000.0 / 400
TARGET_P99_MS = 1.0


class TimedController:
    """Wraps the rollout's controller and records the time of each tick from ``start_tick`` on."""

    def __init__(self, inner: QuadrupedController, start_tick: int) -> None:
        self.inner, self.start_tick = inner, start_tick
        self.times_ns: list[int] = []
        self._pending = 0

    @property
    def gait_phase(self) -> float:
        """The wrapped controller's gait phase."""
        return self.inner.gait_phase

    def act(self, tick: int, state: TickState, command: Sequence[float]) -> JointCommand:
        """The wrapped controller's command; a latent tick's time includes the previous row's observe."""
        t0 = time.perf_counter_ns()
        out = self.inner.act(tick, state, command)
        if tick >= self.start_tick:
            self.times_ns.append(time.perf_counter_ns() - t0 + self._pending)
        return out

    def observe(self, tick: int, row: np.ndarray) -> None:
        """Pass the row on, timing it as part of the next tick."""
        t0 = time.perf_counter_ns()
        self.inner.observe(tick, row)
        self._pending = time.perf_counter_ns() - t0


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Run one deployment per injection mode and print the tick percentiles."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--root", default="models")
    ap.add_argument("--dataset", default=None)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--injection", default="dim,lock")
    args = ap.parse_args(argv)
    loaded, drive, _ = ensure_drive(args.model, root=args.root, dataset=args.dataset)
    results: dict[str, dict[str, float]] = {}
    for mode in args.injection.split(","):
        cfg = walking_config(seconds=args.seconds, injection=mode)
        start = warmup_ticks(cfg, loaded)
        timers: list[TimedController] = []

        def wrap(c: QuadrupedController, timers: list[TimedController] = timers,
                 start: int = start) -> QuadrupedController:
            timers.append(TimedController(c, start))
            return timers[-1]

        run = run_walking(loaded, drive, cfg, instrument=wrap)
        t = np.asarray(timers[0].times_ns[1:], dtype=np.float64) / 1e6  # the first tick holds the hand-over fit
        p50, p99, worst = np.percentile(t, [50, 99, 100])
        results[mode] = {"ticks": len(t), "p50_ms": p50, "p99_ms": p99, "max_ms": worst,
                         "over_budget": int((t > BUDGET_MS).sum()), "fell": bool(run.metrics["fell"])}
        verdict = "met" if p99 <= TARGET_P99_MS else "MISSED"
        print(f"{mode:>5}: {len(t)} ticks  p50 {p50:.3f} ms  p99 {p99:.3f} ms  max {worst:.3f} ms  "
              f"over the {BUDGET_MS:.1f} ms budget: {results[mode]['over_budget']}  fell={run.metrics['fell']}  "
              f"(p99 target ≤ {TARGET_P99_MS} ms: {verdict})", flush=True)
    return results


if __name__ == "__main__":
    try:
        main()
    except OscError as exc:
        raise SystemExit(f"error: {exc}") from None
