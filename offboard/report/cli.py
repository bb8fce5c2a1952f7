"""The ``offboard report RUN_OR_LOG [--out DIR] [--config SCENARIO]`` subcommand.

Only argparse at import time (``offboard --help`` must stay fast); the report is built in :func:`cmd_report`.
"""

from __future__ import annotations

import argparse
import sys


def cmd_report(args) -> int:
    from offboard.report.load import default_out_dir, load_run
    from offboard.report.meta import merge_meta, meta_from_scenario
    from offboard.report.write import write_report

    log, meta = load_run(args.path)
    if args.config:
        from offboard.scenario import load_scenario

        sc = load_scenario(args.config)
        fallback = meta_from_scenario(sc, meta.get("metrics"), meta.get("kind", "sim"))
        had_metrics = bool(meta.get("metrics"))
        meta = merge_meta(meta, fallback)
        if not had_metrics:
            meta["title"] = fallback["title"]  # a bare CSV: the scenario names the run better than the file
    if not len(log["t"]):
        print(f"offboard: {args.path}: the log has no control steps, nothing to report", file=sys.stderr)
        return 1
    paths = write_report(log, meta, args.out or default_out_dir(args.path))
    for p in paths["pngs"]:
        print(p)
    print(paths["html"])
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Register ``report`` on the subparsers ``sub`` of ``offboard/cli.py``."""
    rp = sub.add_parser("report", help="the flight report of a run: PNG figures and one HTML page",
                        description="Plot a run (path, error, sliding variables, estimates with bounds and truth, "
                                    "thrust/tilt/rates/torques against their limits, loop timing) as PNG files and "
                                    "one report.html that opens without a server.")
    rp.add_argument("path", metavar="RUN_OR_LOG", help="a run folder of 'offboard fly', a CSV of 'offboard sim "
                    "--csv', or a flight log (.tlog, .ulg)")
    rp.add_argument("--out", metavar="DIR", help="output folder (default: <run>/report/, or <name>_report/ next "
                    "to a file)")
    rp.add_argument("--config", metavar="SCENARIO", help="scenario YAML: bounds, limits and (for a simulation) "
                    "the true vehicle, where the run did not record them")
    rp.set_defaults(func=cmd_report)
    return rp


__all__ = ["add_parser", "cmd_report"]
