"""The acceptance sweeps of latent walking: a long walk, amplitude and period sweeps, and an amplitude ramp to a halt.

Each check is one deployment (:func:`~oscdata.jobs.walk.run_walking`) of the same model:

- ``walk``: ``walk_s`` at ``command``: no fall, mean forward speed within 30 % of v_x, and the
  secondary latent dimension lagging the drive by 90° ± 25°;
- ``amplitude``: ``sweep_s`` runs at each amplitude (× natural): mean swing-foot height strictly increasing;
- ``period``: ``sweep_s`` runs at each period (s): step frequency within 15 % of 1/T;
- ``halt``: ``sweep_s`` with the amplitude ramped linearly from 1 to 0 over the first half and held at 0
  over the second: no fall and a final speed (last second) below 0.05 m/s;
- ``ramp`` (reported, not judged): the amplitude ramped linearly from 1 to 0 over the whole run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..control.schedules import parse_schedule
from ..drive import DriveAnalysis
from ..io.runlog import write_run
from ..model import LoadedModel
from .walk import WalkingConfig, run_walking

_KEYS = ("fell", "fall_time_s", "mean_forward_speed_mps", "mean_swing_foot_height_m", "mean_swing_apex_m",
         "step_frequency_hz", "drive_frequency_hz", "secondary_lag_deg", "final_speed_mps")


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: metrics.get(k) for k in _KEYS}


def walking_sweeps(loaded: LoadedModel, drive: DriveAnalysis, base: WalkingConfig | None = None, *,
                   walk_s: float = 60.0, sweep_s: float = 20.0, command: str = "0.3,0,0",
                   amplitudes: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25), periods: tuple[float, ...] | None = None,
                   runs_dir: str | Path | None = None,
                   on_run: Callable[[str, dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run the sweeps (see the module docstring) and return every run's metrics and the verdicts.

    ``periods`` defaults to 0.8, 1.0 and 1.2 times the natural period; with ``runs_dir`` every run
    is also written there as a run directory.
    """
    cfg = base or WalkingConfig()
    cmd = parse_schedule(command, "command", dims=3)
    vx = float(cmd.start[0])
    periods = periods or tuple(round(drive.period_s * f, 3) for f in (0.8, 1.0, 1.2))
    out: dict[str, Any] = {"model_id": loaded.model_id, "injection": cfg.injection.mode, "tracking": cfg.tracking.mode,
                           "natural_period_s": drive.period_s, "natural_amplitude": drive.amplitude,
                           "drive_dim": drive.dim, "secondary_dim": drive.secondary_dim}

    def run(name: str, c: WalkingConfig) -> dict[str, Any]:
        r = run_walking(loaded, drive, c)
        if runs_dir is not None:
            write_run(Path(runs_dir) / name, r.episode, r.latent, r.metrics, r.info)
        s = _summary(r.metrics) | {"real_time_factor": r.info["real_time_factor"]}
        if on_run is not None:
            on_run(name, s)
        return s

    walk = run("walk", replace(cfg, seconds=walk_s, command=cmd))
    speed, lag = walk["mean_forward_speed_mps"], walk["secondary_lag_deg"]
    out["walk"] = walk | {
        "pass_no_fall": not walk["fell"],
        "pass_speed": speed is not None and abs(speed - vx) <= 0.3 * abs(vx),
        "pass_lag": lag is not None and abs(lag - 90.0) <= 25.0,
    }
    amp_runs = {a: run(f"amplitude-{a:g}", replace(cfg, seconds=sweep_s, command=cmd,
                                                   amplitude=parse_schedule(f"{a}", "amplitude")))
                for a in amplitudes}
    heights = [amp_runs[a]["mean_swing_foot_height_m"] for a in amplitudes]
    out["amplitude"] = {"runs": {f"{a:g}": amp_runs[a] for a in amplitudes}, "swing_heights_m": heights,
                        "pass_increasing": all(h is not None for h in heights)
                        and all(b > a for a, b in zip(heights[:-1], heights[1:], strict=True))
                        and not any(amp_runs[a]["fell"] for a in amplitudes)}
    per_runs = {p: run(f"period-{p:g}", replace(cfg, seconds=sweep_s, command=cmd,
                                                period=parse_schedule(f"{p}", "period", positive=True)))
                for p in periods}
    errors = {}
    for p, r in per_runs.items():
        f = r["step_frequency_hz"]
        errors[f"{p:g}"] = None if f is None else f * p - 1.0
    out["period"] = {"runs": {f"{p:g}": per_runs[p] for p in periods}, "relative_frequency_error": errors,
                     "pass_within_15pct": all(e is not None and abs(e) <= 0.15 for e in errors.values())
                     and not any(r["fell"] for r in per_runs.values())}
    halt = run("halt", replace(cfg, seconds=sweep_s, command=cmd,
                               amplitude=parse_schedule("1.0:0.0:0.0", "amplitude")))
    out["halt"] = halt | {"pass_halt": not halt["fell"] and halt["final_speed_mps"] is not None
                          and halt["final_speed_mps"] < 0.05}
    ramp = run("ramp", replace(cfg, seconds=sweep_s, command=cmd, amplitude=parse_schedule("1.0:0.0", "amplitude")))
    out["ramp"] = ramp
    out["all_pass"] = bool(out["walk"]["pass_no_fall"] and out["walk"]["pass_speed"] and out["walk"]["pass_lag"]
                           and out["amplitude"]["pass_increasing"] and out["period"]["pass_within_15pct"]
                           and out["halt"]["pass_halt"])
    return out
