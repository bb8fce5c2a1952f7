"""The `offboard` command line.

    offboard sim --config configs/paper_realistic.yaml [--controller asmc|smc|pid|backstepping|geometric]
                 [--disturbance none|paper] [--duration S] [--json] [--csv FILE]
"""

from __future__ import annotations

import argparse
import json
import sys

from offboard.config import ConfigError
from offboard.control.registry import CONTROLLERS
from offboard.scenario import DISTURBANCES


def _fmt(x, unit="", nd=3):
    if x is None:
        return "never" if unit == "s" else "n/a"
    if isinstance(x, list):
        return "[" + ", ".join(_fmt(v, "", nd) for v in x) + "]" + (f" {unit}" if unit else "")
    return f"{x:.{nd}f}{(' ' + unit) if unit else ''}"


def print_table(m: dict, out=sys.stdout) -> None:
    rows = [
        ("result", "ok" if m["ok"] else f"FAILED: {m['failure']}"),
        ("scenario / controller", f"{m['scenario']} / {m['controller']} ({m['output']} output), "
                                  f"disturbance {m['disturbance']}"),
        ("settling time (|e| <= 0.05 m)", _fmt(m["settling_time_s"], "s", 2)),
        ("max |e| after settling", _fmt(m["max_error_after_settle_m"], "m", 4)),
        ("RMS |e|, last half", _fmt(m["rmse_last_half_m"], "m", 4)),
        ("|e| at 5 / 10 / 20 s", " / ".join(_fmt(m["error_at_s"][k], "", 4) for k in ("5", "10", "20")) + " m"),
        ("mass estimate (true)", f"{_fmt(m['mass_estimate'], 'kg')} ({m['true_mass_kg']} kg)"),
        ("inertia estimate (true)", f"{_fmt(m['inertia_estimate'], 'kg m^2', 4)} ({m['true_inertia_kg_m2']})"),
        ("thrust max / min / RMS last 10 s",
         f"{_fmt(m['thrust_n']['max'], '', 1)} / {_fmt(m['thrust_n']['min'], '', 1)} / "
         f"{_fmt(m['thrust_n']['rms_last_10s'], '', 1)} N"),
        ("torque max", _fmt(m["torque_nm"]["max"], "N m")),
        ("torque min", _fmt(m["torque_nm"]["min"], "N m")),
        ("torque RMS last 10 s", _fmt(m["torque_nm"]["rms_last_10s"], "N m")),
        ("time saturated (thrust/tilt/rate/torque)",
         " / ".join(f"{100 * v:.1f}%" for v in m["saturation_fraction"].values())),
        ("simulated / wall time", f"{m['sim_time_s']:.1f} s / {m['wall_time_s']:.2f} s "
                                  f"({m['realtime_factor']:.0f}x real time)"),
    ]
    w = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=out)


def cmd_sim(args) -> int:
    from offboard.scenario import load_scenario
    from offboard.sim import simulate

    sc = load_scenario(args.config).with_overrides(
        controller=args.controller, disturbance=args.disturbance, duration_s=args.duration)
    res = simulate(sc)
    if args.csv:
        from offboard.runtime.csvlog import write_log_csv

        write_log_csv(args.csv, res.log)
    if args.json:
        print(json.dumps(res.metrics, indent=None, sort_keys=True))
    else:
        print_table(res.metrics)
    return 0 if res.metrics["ok"] else 1


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="offboard", description=__doc__.split("\n")[0] if __doc__ else None)
    sub = ap.add_subparsers(dest="command", required=True)
    sp = sub.add_parser("sim", help="fly a scenario in-process (controller + bundled plant, no MAVLink)")
    sp.add_argument("--config", required=True, help="scenario YAML, e.g. configs/paper_realistic.yaml")
    sp.add_argument("--controller", choices=list(CONTROLLERS), help="override the scenario's controller")
    sp.add_argument("--disturbance", choices=list(DISTURBANCES), help="override: the paper's d(t) or none")
    sp.add_argument("--duration", type=float, help="override the duration [s]")
    sp.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    sp.add_argument("--csv", help="write the per-step log (state, reference, internals) to this CSV file")
    sp.set_defaults(func=cmd_sim)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"offboard: config error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
