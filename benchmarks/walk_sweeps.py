"""The latent-walking acceptance sweeps on a trained trot model, with the numbers printed.

    python benchmarks/walk_sweeps.py MODEL [--root models] [--injection lock|dim] [--tracking wbc|joint]
        [--walk-s 60] [--sweep-s 20] [--runs-dir DIR] [--json OUT.json] [--dataset DIR]
        [--speed-tolerance 0.2] [--no-twist] [--heading-kp K] [--velocity-source feet|decoded]

Checks (:mod:`oscdata.jobs.sweeps`, whose docstring lists them): a 60 s walk at v_x = 0.3 m/s
(speed, heading, secondary lag, touchdown-phase spread), amplitude, period and stance-tick sweeps,
a halt when the amplitude ramps to zero and stays there, and twist following. With ``--runs-dir``
an interrupted sweep resumes. The drive analysis runs first if the model has none.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from oscdata.errors import OscError
from oscdata.jobs.drive import ensure_drive
from oscdata.jobs.sweeps import walking_sweeps
from oscdata.jobs.walk import walking_config, with_tracking


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the sweeps and print one line per run and the verdicts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--root", default="models")
    ap.add_argument("--dataset", default=None)
    ap.add_argument("--injection", default="lock", choices=("lock", "dim"))
    ap.add_argument("--tracking", default="wbc", choices=("wbc", "joint"))
    ap.add_argument("--walk-s", type=float, default=60.0)
    ap.add_argument("--sweep-s", type=float, default=20.0)
    ap.add_argument("--runs-dir", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--speed-tolerance", type=float, default=0.2, help="relative forward-speed error allowed")
    ap.add_argument("--no-twist", action="store_true", help="skip the twist-following runs")
    ap.add_argument("--heading-kp", type=float, default=None, help="the tracker's heading hold (default: its own)")
    ap.add_argument("--velocity-source", default=None, choices=("feet", "decoded"),
                    help="where the tracker's planned base velocity comes from (default: its own)")
    args = ap.parse_args(argv)
    loaded, drive, analysed = ensure_drive(args.model, root=args.root, dataset=args.dataset)
    print(f"model {loaded.model_id}: drive dim {drive.dim} (natural period {drive.period_s:.3f} s, amplitude "
          f"{drive.amplitude:.3f}, centre {drive.center:.3f}), secondary dim {drive.secondary_dim} "
          f"({drive.secondary_lag_deg:.1f}° in the training data){' — analysed now' if analysed else ''}")
    cfg = with_tracking(walking_config(injection=args.injection), mode=args.tracking)
    if args.heading_kp is not None:
        cfg = with_tracking(cfg, heading_kp=args.heading_kp)
    if args.velocity_source is not None:
        cfg = with_tracking(cfg, velocity_source=args.velocity_source)

    def on_run(name: str, s: dict[str, Any]) -> None:
        print(f"{name:>16}: " + "  ".join(f"{k}={_fmt(v)}" for k, v in s.items()), flush=True)

    res = walking_sweeps(loaded, drive, cfg, walk_s=args.walk_s, sweep_s=args.sweep_s, runs_dir=args.runs_dir,
                         speed_tolerance=args.speed_tolerance, twist=not args.no_twist, on_run=on_run)
    w = res["walk"]
    print(f"walk {args.walk_s:g} s: fell={w['fell']}  forward speed {_fmt(w['mean_forward_speed_mps'])} m/s "
          f"(pass {w['pass_speed']})  heading change {_fmt(w['heading_change_deg'])}° (pass {w['pass_heading']})  "
          f"secondary lag {_fmt(w['secondary_lag_deg'])}° (pass {w['pass_lag']})  touchdown spread "
          f"{[_fmt(s) for s in w['touchdown_spread_deg'] or []]}° (pass {w['pass_touchdown_spread']})")
    a = res["amplitude"]
    print(f"amplitude sweep: swing heights {[_fmt(h) for h in a['swing_heights_m']]} m, apexes "
          f"{[_fmt(h) for h in a['swing_apex_m']]} m (no fall {a['pass_no_fall']}, increasing {a['pass_increasing']}, "
          f"apex {a['pass_apex']})")
    p = res["period"]
    print(f"period sweep: per-foot step-frequency errors {p['relative_frequency_error']} "
          f"(no fall {p['pass_no_fall']}, within 15 % {p['pass_within_15pct']})")
    st = res["stance"]
    print(f"stance sweep: full-support fractions {[_fmt(f) for f in st['full_support_fraction']]} "
          f"(no fall {st['pass_no_fall']}, increasing {st['pass_increasing']})")
    h = res["halt"]
    print(f"amplitude ramp to 0 and hold: fell={h['fell']} final speed {_fmt(h['final_speed_mps'])} m/s "
          f"(pass {h['pass_halt']})")
    r = res["ramp"]
    print(f"amplitude ramp to 0 over the whole run: fell={r['fell']} final speed {_fmt(r['final_speed_mps'])} m/s")
    if "twist" in res:
        for c, t in res["twist"]["runs"].items():
            print(f"twist {c}: {t['judged']} {_fmt(t[t['judged']])} for {t['commanded']:g} (pass {t['pass']})")
    print(f"all pass: {res['all_pass']}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, sort_keys=True) + "\n")
    return res


if __name__ == "__main__":
    try:
        main()
    except OscError as exc:
        raise SystemExit(f"error: {exc}") from None
