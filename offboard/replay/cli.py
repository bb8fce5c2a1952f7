"""The ``offboard replay LOG`` subcommand (argparse only at import time; the work is in :func:`cmd_replay`)."""

from __future__ import annotations

import argparse
import json
import math
import sys


def _vec(x, nd=3) -> str:
    return " ".join("   nan" if not math.isfinite(v) else f"{v:+.{nd}f}" for v in x)


def print_side_by_side(log: dict, every_s: float, out=None) -> None:
    """One line every ``every_s`` seconds: logged vs replayed body rates [rad/s] and thrust [N], m_hat, I_hat."""
    out = out or sys.stdout
    t = log["t"]
    if not len(t):
        return
    print(f"{'t [s]':>8}  {'rates logged [rad/s]':>22}  {'rates replay [rad/s]':>22}  {'thrust log/replay [N]':>22}"
          f"  {'m_hat [kg]':>10}  I_hat [kg m^2]", file=out)
    rows, next_t = [], t[0]
    for k in range(len(t)):
        if t[k] + 1e-9 >= next_t:
            rows.append(k)
            next_t = t[k] + every_s
    if rows[-1] != len(t) - 1:
        rows.append(len(t) - 1)  # always the last step
    for k in rows:
        tl, tr = log["thrust_logged_n"][k], log["thrust_n"][k]
        tl_s = "   nan" if not math.isfinite(tl) else f"{tl:6.2f}"
        print(f"{t[k]:8.2f}  {_vec(log['rates_logged'][k]):>22}  {_vec(log['rates_cmd'][k]):>22}  "
              f"{tl_s + ' / ' + f'{tr:6.2f}':>22}  {log['m_hat'][k]:10.3f}  {_vec(log['I_hat'][k], 4)}", file=out)


def print_summary(s: dict, out=None) -> None:
    out = out or sys.stdout
    u = s["streams_used"]
    rows = [("log", f"{s['log']} ({s['vehicle']})"), ("replay", s["replay"]),
            ("controller / config", f"{s['controller']} / {s['config']} at {s['rate_hz']:g} Hz"),
            ("state from", u["state"]), ("commands from", u["commands"] or "none in the log"),
            ("reference", u["reference"]), ("steps / duration", f"{s['steps']} / {s['duration_s']:.2f} s")]
    c = s["compare"]
    if c:
        rows.append(("replayed - logged rates (RMS)", _vec(c["rates_rms_diff_rad_s"], 6) + " rad/s"))
        rows.append(("replayed - logged rates (max)", _vec(c["rates_max_abs_diff_rad_s"], 6) + " rad/s"))
        rows.append(("replayed - logged thrust RMS / max", f"{c['thrust_rms_diff_n']:.6f} / "
                                                           f"{c['thrust_max_abs_diff_n']:.6f} N"))
    rows.append(("final m_hat / I_hat", f"{s['mass_estimate']:.3f} kg / {_vec(s['inertia_estimate'], 4)} kg m^2"))
    for n in s["notes"]:
        rows.append(("note", n))
    if s.get("refly"):
        r = s["refly"]
        rows.append(("refly", f"{r['outcome']} in {r['run_dir']}"))
        rows.append(("refly vs logged position", f"RMS {r['position_rms_diff_m']:.4f} m, max "
                                                 f"{r['position_max_diff_m']:.4f} m over {r['points']} points"))
        rows.append(("tracking error logged / refly", f"RMS {r['logged_error_rms_m']:.4f} / "
                                                      f"{r['refly_error_rms_m']:.4f} m"))
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        print(f"  {k:<{w}}  {v}", file=out)


def cmd_replay(args) -> int:
    from offboard.replay import replay

    res = replay(args.log, config=args.config, controller=args.controller, mission=args.mission,
                 from_log=args.from_log)
    out = sys.stderr if args.json else sys.stdout
    if args.refly:
        from offboard.replay.refly import refly

        res.summary["refly"] = refly(res, run_dir=args.refly_dir, out=out)
    if args.csv:
        from offboard.runtime.csvlog import write_log_csv

        write_log_csv(args.csv, res.log)
    if args.report:
        from offboard.replay import replay_scenario
        from offboard.report import meta_from_scenario, write_report

        sc = replay_scenario(None, res.summary["config"], res.summary["controller"])
        meta = meta_from_scenario(sc, res.summary, "replay")
        meta["source"] = str(args.log)
        paths = write_report(res.log, meta, args.report)
        res.summary["report"] = paths["html"]
    if args.json:
        print(json.dumps(res.summary, sort_keys=True, default=str))
    else:
        if not args.quiet:
            print_side_by_side(res.log, args.every)
            print(file=out)
        print_summary(res.summary, out)
        if args.report:
            print(f"  report: {res.summary['report']}", file=out)
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    from offboard.control.registry import CONTROLLERS

    rp = sub.add_parser(
        "replay", help="run a controller on a recorded flight (.tlog, .ulg, run folder): what it would command",
        description="Open-loop replay: the logged state stream through the controller, its commands printed beside "
                    "the logged ones with m_hat and I_hat. An `offboard fly` run folder is replayed step for step "
                    "(same states, reference and clamps); any other log one step per state against --mission, the "
                    "autopilot's logged setpoints or the logged path. --refly flies the reference again on the "
                    "bundled mock and compares the two flights.")
    rp.add_argument("log", metavar="LOG", help="a .tlog (ours, QGroundControl's, MAVProxy's, a SITL's), a PX4 .ulg, "
                    "or an `offboard fly` run folder")
    rp.add_argument("--config", help="scenario YAML: controller gains, thrust model, limits (default: the run's own, "
                    "else configs/paper_realistic.yaml)")
    rp.add_argument("--controller", choices=list(CONTROLLERS), help="replay with another controller")
    rp.add_argument("--mission", help="the reference: a mission file (any format `offboard fly --mission` takes)")
    rp.add_argument("--from-log", action="store_true", help="ignore the run folder: step once per logged state")
    rp.add_argument("--every", type=float, default=1.0, metavar="S", help="side-by-side table: one line every S "
                    "seconds (default 1)")
    rp.add_argument("--csv", help="write the replayed per-step log (with the logged commands) to this CSV")
    rp.add_argument("--report", metavar="DIR", help="write the flight report (PNGs + report.html) of the replay")
    rp.add_argument("--refly", action="store_true", help="fly the logged reference again on the bundled mock "
                    "(lockstep) and compare the flights point by point")
    rp.add_argument("--refly-dir", help="run folder of the refly (default runs/<timestamp>-refly)")
    rp.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    rp.add_argument("-q", "--quiet", action="store_true", help="no side-by-side table")
    rp.set_defaults(func=cmd_replay)
    return rp


__all__ = ["add_parser", "cmd_replay", "print_side_by_side", "print_summary"]
