"""``offboard campaign``: Monte Carlo over uncertainty and faults (see docs/campaign.md).

    offboard campaign --config SCENARIO | --spec CAMPAIGN.yaml [--runs N] [--seed S] [--controller a,b,...]
                      [--vary NAME=LO..HI | NAME=A,B,C | NAME=V]... [--mission F1,F2] [--disturbance none|paper]
                      [--duration S] [--px4-tune fixed|airframe] [--worst K]
                      [--workers N | --scheduler tcp://HOST:PORT] [--out DIR] [--max-runs K] [--no-plots]
                      [--json] [-q]

Importing this module imports nothing heavy: ``offboard --help`` stays fast.
"""

from __future__ import annotations

import json
import shlex
import sys
import time


def add_parser(sub) -> None:
    cp = sub.add_parser(
        "campaign", help="N seeded runs of `offboard sim` over ranges of mass, inertia, wind, faults, ... "
                         "(local process pool or a Dask cluster)",
        description="Fly the scenario N times per controller over drawn uncertainty and faults (the same draws "
                    "and seeds for every controller: a paired comparison), in process, on all cores or on a "
                    "Dask distributed cluster. Results are appended per run: the same command resumes.")
    cp.add_argument("--config", help="base scenario YAML, e.g. configs/paper_realistic.yaml")
    cp.add_argument("--spec", help="campaign YAML (scenario, runs, controllers, vary, ...; docs/campaign.md); "
                    "the options below override it")
    cp.add_argument("--runs", type=int, help="runs per controller (default 100)")
    cp.add_argument("--seed", type=int, help="campaign seed (default 0)")
    cp.add_argument("--controller", help="comma-separated controllers, e.g. asmc,smc,geometric (default: the "
                    "scenario's)")
    cp.add_argument("--vary", action="append", default=[], metavar="NAME=RANGE",
                    help="NAME=LO..HI (uniform), NAME=A,B,C (one of), NAME=V (fixed); V%% is relative to the "
                         "scenario's value (mass_kg=-40%%..+40%%). Names: mass_kg, inertia_kg_m2, cog_offset_m, "
                         "motor_time_constant_s, motor_efficiency, wind_speed_m_s, wind_gust_std_m_s, "
                         "wind_gust_time_constant_s, disturbance_scale, position_noise_std_m, "
                         "velocity_noise_std_m_s, attitude_noise_std_rad, gyro_noise_std_rad_s, gyro_bias_rad_s, "
                         "payload_drop_time_s, payload_drop_mass_kg, rate_hz. Repeatable.")
    cp.add_argument("--mission", help="comma-separated mission files; each run flies one of them (drawn)")
    cp.add_argument("--disturbance", choices=("none", "paper"), help="override the scenario's disturbance")
    cp.add_argument("--duration", type=float, help="override the duration [s]")
    cp.add_argument("--px4-tune", choices=("fixed", "airframe"), help="fixed (default): the emulated PX4 rate "
                    "loop keeps the tune of the scenario's (nominal) airframe, as a real PX4 does unless re-tuned, "
                    "so a drawn inertia really changes the vehicle; airframe: it is re-tuned to every drawn "
                    "inertia (the rate response is then the same for every inertia)")
    cp.add_argument("--worst", type=int, help="worst runs per controller saved as scenarios (default 3)")
    cp.add_argument("--workers", type=int, help="local pool size (default: all cores)")
    cp.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask distributed scheduler")
    cp.add_argument("--out", help="campaign folder (default runs/campaigns/<scenario>-<key>)")
    cp.add_argument("--max-runs", type=int, help="run at most K new runs now (the rest on the next call)")
    cp.add_argument("--no-plots", action="store_true")
    cp.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    cp.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    cp.set_defaults(func=cmd_campaign)


def spec_from_args(args):
    from dataclasses import replace

    from offboard.campaign.spec import CampaignSpec, load_campaign_file, parse_vary
    from offboard.config import ConfigError
    from offboard.control.registry import CONTROLLERS

    if args.spec:
        spec = load_campaign_file(args.spec)
        if args.config:
            spec = replace(spec, scenario=args.config)
    elif args.config:
        spec = CampaignSpec(args.config)
    else:
        raise ConfigError("--config SCENARIO or --spec CAMPAIGN.yaml is required")
    kw = {}
    if args.runs is not None:
        if args.runs < 1:
            raise ConfigError(f"--runs: must be >= 1, got {args.runs}")
        kw["runs"] = args.runs
    if args.seed is not None:
        kw["seed"] = args.seed
    if args.controller:
        names = tuple(c.strip() for c in args.controller.split(",") if c.strip())
        for c in names:
            if c not in CONTROLLERS:
                raise ConfigError(f"--controller: unknown controller {c!r} (choose from: {', '.join(CONTROLLERS)})")
        kw["controllers"] = names
    if args.mission:
        kw["missions"] = tuple(m.strip() for m in args.mission.split(",") if m.strip())
    if args.disturbance:
        kw["disturbance"] = args.disturbance
    if args.duration is not None:
        if not args.duration > 0:
            raise ConfigError(f"--duration: must be > 0 s, got {args.duration}")
        kw["duration_s"] = args.duration
    if args.px4_tune:
        kw["px4_tune"] = args.px4_tune
    if args.worst is not None:
        kw["worst"] = max(0, args.worst)
    spec = replace(spec, **kw)
    for text in args.vary:
        spec = spec.with_variation(parse_vary(text))
    return spec


def nothing_varies(spec) -> str | None:
    """Why the runs of ``spec`` would all be the same (one controller's runs identical), or None: no --vary, at
    most one mission, and no seeded randomness in the scenario (sensor noise, wind gusts / turbulence)."""
    if spec.runs <= 1 or spec.variations or len(spec.missions) > 1:
        return None
    from offboard.scenario import load_scenario

    sc = load_scenario(spec.scenario)
    import numpy as np

    def positive(v) -> bool:
        try:
            return bool(np.any(np.asarray(v, dtype=float) > 0))
        except (TypeError, ValueError):
            return False

    noisy = any(positive(v) for k, v in (sc.sensor_noise or {}).items() if k != "seed")
    gusty = positive((sc.wind or {}).get("gust_std_m_s", 0.0))
    if noisy or gusty:
        return None
    return (f"nothing varies between the runs (no --vary, one mission, no sensor noise or gusts in "
            f"{sc.source}): the {spec.runs} runs of each controller will be identical; add --vary NAME=RANGE "
            "(docs/campaign.md) or --runs 1")


def cmd_campaign(args) -> int:
    from offboard.campaign.campaign import run_campaign
    from offboard.campaign.runner import Progress
    from offboard.campaign.summary import format_table

    spec = spec_from_args(args)
    same = nothing_varies(spec)
    if same:
        print(f"offboard campaign: warning: {same}", file=sys.stderr)
    command = "offboard campaign " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 1 else None
    say = (lambda *a: print(*a, file=sys.stderr)) if args.json else print
    state = {"t0": time.monotonic()}

    def progress(done, todo):
        if "bar" not in state:
            state["bar"] = Progress(sys.stderr, todo, t0=state["t0"])
        state["bar"](done, todo)

    try:
        s = run_campaign(spec, out=args.out, scheduler=args.scheduler, workers=args.workers,
                         max_runs=args.max_runs, progress=None if args.quiet else progress,
                         plots=not args.no_plots, command=command, log=say)
    except KeyboardInterrupt:
        print("\noffboard campaign: interrupted; the finished runs are stored: run the same command again to "
              "resume", file=sys.stderr)
        return 130
    c = s["campaign"]
    if args.json:
        print(json.dumps(s, sort_keys=True, allow_nan=False))
        return 0
    print(f"campaign {c['folder']}: {c['finished']}/{c['tasks']} runs"
          f"{'' if c['complete'] else ' (incomplete: run the same command again to finish)'}; "
          f"{c['executed']} run now, {c['reused']} reused"
          + (f", {c['runs_per_min']:.0f} runs/min on the {c['executor']}" if c["runs_per_min"] else ""))
    print(format_table(s))
    for name, p in s["paired"].items():
        print(f"paired {name}: " + ", ".join(f"{k} {v}" for k, v in p.items()))
    for ctl, cs in s["controllers"].items():
        for w in cs.get("worst", []):
            print(f"worst {ctl} #{w['rank']}: run {w['index']}, {w['outcome']}: {w['command']}")
    if s.get("plots"):
        print(f"plots: {c['folder']}/plots/ ({len(s['plots'])} PNG)")
    return 0


__all__ = ["add_parser", "cmd_campaign", "spec_from_args"]
