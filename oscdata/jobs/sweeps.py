"""The acceptance sweeps of latent walking: a long walk, drive sweeps, a halt and twist following.

Each check is one or more deployments (:func:`~oscdata.jobs.walk.run_walking`) of the same model,
judged on what the simulated robot did (:func:`~oscdata.analysis.walking.walking_metrics`):

- ``walk``: ``walk_s`` at ``command``: no fall, mean forward speed within ``speed_tolerance`` of
  v_x, heading change ≤ 20° (at ω_z = 0), the secondary latent dimension lagging the drive by
  90° ± 25°, and each foot's touchdowns at a drive phase with a circular spread ≤ 30°;
- ``amplitude``: ``sweep_s`` runs at each amplitude (× natural): no fall, mean swing-foot height
  strictly increasing, mean swing apex ≥ 5 cm at the natural amplitude;
- ``period``: ``sweep_s`` runs at each period (s): no fall, every foot's touchdown frequency
  within 15 % of 1/T;
- ``stance``: ``sweep_s`` runs at each ε (stance ticks): no fall, the four-foot-support fraction
  strictly increasing;
- ``halt``: the amplitude ramped from 1 to 0 over the first half of ``sweep_s`` and held at 0
  over the second: no fall and a speed below 0.05 m/s over the last second;
- ``twist``: ``sweep_s`` runs at other commands: no fall, the commanded component's mean measured
  value within 30 % of the command (or 0.05 m/s / rad/s where that is larger);
- ``ramp`` (reported, not judged): the amplitude ramped from 1 to 0 over the whole run.

With ``runs_dir`` every run is written there as a run directory, and a run whose directory already
holds the same model's metrics for the same configuration is read back instead of run again, so an
interrupted sweep resumes.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..control.schedules import parse_schedule
from ..drive import DriveAnalysis
from ..io.runlog import write_run
from ..model import LoadedModel
from .walk import WalkingConfig, run_walking

_KEYS = ("fell", "fall_time_s", "mean_forward_speed_mps", "mean_lateral_speed_mps", "mean_yaw_rate_radps",
         "heading_change_deg", "mean_swing_foot_height_m", "mean_swing_apex_m", "step_frequency_hz",
         "foot_step_frequency_hz", "raw_touchdown_rate_hz", "full_support_fraction", "drive_frequency_hz",
         "secondary_lag_deg", "touchdown_phase_deg", "touchdown_spread_deg", "final_speed_mps")

#: The twist-following commands (v_x, v_y, ω_z) and the component each one judges.
TWISTS: tuple[tuple[str, int], ...] = (("0.1,0,0", 0), ("0.5,0,0", 0), ("0,0.15,0", 1), ("0.2,0,0.4", 2),
                                       ("0.2,0,-0.4", 2))
_TWIST_KEYS = ("mean_forward_speed_mps", "mean_lateral_speed_mps", "mean_yaw_rate_radps")

RunFn = Callable[[str, WalkingConfig], dict[str, Any]]


def _summary(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: metrics.get(k) for k in _KEYS}


def _increasing(values: Sequence[float | None]) -> bool:
    return all(v is not None for v in values) and all(b > a for a, b in zip(values[:-1], values[1:], strict=True))  # type: ignore[operator]


def _runner(loaded: LoadedModel, drive: DriveAnalysis, runs_dir: str | Path | None,
            on_run: Callable[[str, dict[str, Any]], None] | None) -> RunFn:
    def run(name: str, cfg: WalkingConfig) -> dict[str, Any]:
        s = _cached(Path(runs_dir) / name, loaded, cfg) if runs_dir is not None else None
        if s is None:
            r = run_walking(loaded, drive, cfg)
            if runs_dir is not None:
                write_run(Path(runs_dir) / name, r.episode, r.latent, r.metrics, r.info)
            s = _summary(r.metrics) | {"real_time_factor": r.info["real_time_factor"]}
        if on_run is not None:
            on_run(name, s)
        return s
    return run


def _cached(path: Path, loaded: LoadedModel, cfg: WalkingConfig) -> dict[str, Any] | None:
    """The summary of a finished run in ``path`` of this model and configuration, if there is one."""
    try:
        info = json.loads((path / "run.json").read_text())
        metrics = json.loads((path / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if info.get("model_id") != loaded.model_id or info.get("config") != json.loads(json.dumps(cfg.to_dict())):
        return None
    return _summary(metrics) | {"real_time_factor": info.get("real_time_factor")}


def _walk(run: RunFn, cfg: WalkingConfig, tolerance: float) -> dict[str, Any]:
    w = run("walk", cfg)
    vx, wz = (float(v) for v in (cfg.command.start[0], cfg.command.start[2]))
    speed, lag, heading = w["mean_forward_speed_mps"], w["secondary_lag_deg"], w["heading_change_deg"]
    spreads = w["touchdown_spread_deg"] or [None]
    return w | {
        "pass_no_fall": not w["fell"],
        "pass_speed": speed is not None and abs(speed - vx) <= tolerance * abs(vx),
        "pass_heading": heading is not None and (wz != 0 or abs(heading) <= 20.0),
        "pass_lag": lag is not None and abs(lag - 90.0) <= 25.0,
        "pass_touchdown_spread": all(s is not None and s <= 30.0 for s in spreads),
    }


def _amplitude(run: RunFn, cfg: WalkingConfig, amplitudes: Sequence[float]) -> dict[str, Any]:
    runs = {a: run(f"amplitude-{a:g}", replace(cfg, amplitude=parse_schedule(f"{a}", "amplitude")))
            for a in amplitudes}
    heights = [runs[a]["mean_swing_foot_height_m"] for a in amplitudes]
    apex = runs[1.0]["mean_swing_apex_m"] if 1.0 in runs else None
    return {"runs": {f"{a:g}": runs[a] for a in amplitudes}, "swing_heights_m": heights,
            "swing_apex_m": [runs[a]["mean_swing_apex_m"] for a in amplitudes],
            "pass_no_fall": not any(r["fell"] for r in runs.values()), "pass_increasing": _increasing(heights),
            "pass_apex": apex is not None and apex >= 0.05}


def _period(run: RunFn, cfg: WalkingConfig, periods: Sequence[float]) -> dict[str, Any]:
    runs = {p: run(f"period-{p:g}", replace(cfg, period=parse_schedule(f"{p}", "period", positive=True)))
            for p in periods}
    errors = {f"{p:g}": [None if f is None else f * p - 1.0 for f in (r["foot_step_frequency_hz"] or [None])]
              for p, r in runs.items()}
    return {"runs": {f"{p:g}": runs[p] for p in periods}, "relative_frequency_error": errors,
            "pass_no_fall": not any(r["fell"] for r in runs.values()),
            "pass_within_15pct": all(e is not None and abs(e) <= 0.15 for es in errors.values() for e in es)}


def _stance(run: RunFn, cfg: WalkingConfig, stance_ticks: Sequence[int]) -> dict[str, Any]:
    runs = {e: run(f"stance-{e}", replace(cfg, stance_ticks=parse_schedule(f"{e}", "stance ticks", minimum=0.0)))
            for e in stance_ticks}
    support = [runs[e]["full_support_fraction"] for e in stance_ticks]
    return {"runs": {str(e): runs[e] for e in stance_ticks}, "full_support_fraction": support,
            "pass_no_fall": not any(r["fell"] for r in runs.values()), "pass_increasing": _increasing(support)}


def _twist(run: RunFn, cfg: WalkingConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for command, axis in TWISTS:
        c = replace(cfg, command=parse_schedule(command, "command", dims=3))
        r = run(f"twist-{command}", c)
        want = float(c.command.start[axis])
        got = r[_TWIST_KEYS[axis]]
        ok = got is not None and abs(got - want) <= max(0.3 * abs(want), 0.05)
        out[command] = r | {"judged": _TWIST_KEYS[axis], "commanded": want, "pass": ok and not r["fell"]}
    return {"runs": out, "pass": all(r["pass"] for r in out.values())}


def walking_sweeps(loaded: LoadedModel, drive: DriveAnalysis, base: WalkingConfig | None = None, *,
                   walk_s: float = 60.0, sweep_s: float = 20.0, command: str = "0.3,0,0",
                   amplitudes: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25), periods: tuple[float, ...] = (0.4, 0.5, 0.6),
                   stance_ticks: tuple[int, ...] = (0, 20, 40), speed_tolerance: float = 0.2, twist: bool = True,
                   runs_dir: str | Path | None = None,
                   on_run: Callable[[str, dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run the sweeps (see the module docstring) and return every run's metrics and the verdicts."""
    cfg = base or WalkingConfig()
    sweep = replace(cfg, seconds=sweep_s, command=parse_schedule(command, "command", dims=3))
    run = _runner(loaded, drive, runs_dir, on_run)
    out: dict[str, Any] = {"model_id": loaded.model_id, "injection": cfg.injection.mode, "tracking": cfg.tracking.mode,
                           "natural_period_s": drive.period_s, "natural_amplitude": drive.amplitude,
                           "drive_dim": drive.dim, "secondary_dim": drive.secondary_dim,
                           "speed_tolerance": speed_tolerance}
    out["walk"] = _walk(run, replace(sweep, seconds=walk_s), speed_tolerance)
    out["amplitude"] = _amplitude(run, sweep, amplitudes)
    out["period"] = _period(run, sweep, periods)
    out["stance"] = _stance(run, sweep, stance_ticks)
    halt = run("halt", replace(sweep, amplitude=parse_schedule("1.0:0.0:0.0", "amplitude")))
    out["halt"] = halt | {"pass_halt": not halt["fell"] and halt["final_speed_mps"] is not None
                          and halt["final_speed_mps"] < 0.05}
    out["ramp"] = run("ramp", replace(sweep, amplitude=parse_schedule("1.0:0.0", "amplitude")))
    if twist:
        out["twist"] = _twist(run, sweep)
    verdicts = [v for part in ("walk", "amplitude", "period", "stance") for k, v in out[part].items()
                if k.startswith("pass_")]
    verdicts += [out["halt"]["pass_halt"]] + ([out["twist"]["pass"]] if twist else [])
    out["all_pass"] = bool(all(verdicts))
    return out
