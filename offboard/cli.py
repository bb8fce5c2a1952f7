"""The `offboard` command line.

    offboard sim --config configs/paper_realistic.yaml [--controller asmc|smc|pid|backstepping|geometric]
                 [--disturbance none|paper] [--mission FILE] [--duration S] [--json] [--csv FILE]
    offboard fly [--connect URL] [--personality px4|ardupilot] [--config SCENARIO] [--mission FILE]
                 [--controller NAME] [--rate HZ] [--lockstep] [--mass-kg M] [--json] ...
    offboard setup (--connect URL | --params FILE --autopilot px4|ardupilot) --out FILE.yaml [--mass-kg M]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from offboard.config import ConfigError
from offboard.control.autopilot_position import BASELINES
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
        ("result", m.get("result") or ("ok" if m["ok"] else f"FAILED: {m['failure']}")),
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
    from offboard.sim import simulate, with_mission

    sc = load_scenario(args.config).with_overrides(
        controller=args.controller, disturbance=args.disturbance,
        duration_s=None if args.mission else args.duration)
    if args.mission:
        sc = with_mission(sc, args.mission, args.duration)
        print_mission_notes(sc.mission_file)
    res = simulate(sc)
    if args.csv:
        from offboard.runtime.csvlog import write_log_csv

        write_log_csv(args.csv, res.log)
    report = None
    if args.report:
        from offboard.report import meta_from_scenario, write_report

        report = write_report(res.log, meta_from_scenario(sc, res.metrics, "sim"), args.report)["html"]
    if args.json:
        print(json.dumps(res.metrics | ({"report": str(report)} if report else {}), indent=None, sort_keys=True))
    else:
        print_table(res.metrics)
        if report:
            print(f"  report: {report}")
    return 0 if res.metrics["ok"] else 1


def print_mission_notes(mf, out=None) -> None:
    """What a mission file says that is not flown as written: skipped items (by index) and warnings."""
    out = out or sys.stderr
    for it in mf.skipped:
        print(f"offboard: mission {mf.name}: item {it.index} (MAV_CMD {it.command}) not flown: {it.reason}",
              file=out)
    for w in mf.warnings:
        print(f"offboard: mission {mf.name}: {w}", file=out)


def cmd_fly(args) -> int:
    from offboard.runtime.app import FlyOptions, StartupInterrupted, _process_start, fly, print_summary

    # --mission wins; a --config flies its own mission; with neither, the first-flight mission
    if args.mission is not None:
        mission = args.mission
    elif args.config is not None or args.scenario_mission:
        mission = None
    else:
        mission = FlyOptions.mission
    opts = FlyOptions(
        config=args.config or FlyOptions.config,
        from_vehicle=args.connect is not None and args.config is None, mass_kg=args.mass_kg,
        mission=mission,
        controller=args.controller, rate_hz=args.rate, lockstep=args.lockstep, connect=args.connect, backend=args.backend,
        personality=args.personality, duration_s=args.duration, end=args.end, on_fault=args.on_fault,
        run_dir=args.run_dir, plots=not args.no_plots, progress=not args.quiet,
        set_guid_options=args.set_guid_options, guided_nogps=args.guided_nogps, return_home=not args.no_return,
        spin_ms=args.spin_ms, rt_priority=args.rt_priority, trigger=args.trigger, predict_ms=args.predict_ms, stale_ms=args.stale_ms, fence_radius_m=args.fence_radius, ceiling_m=args.ceiling,
        seed=args.seed, t_start=_process_start())
    out = sys.stderr if args.json else sys.stdout
    try:
        res = fly(opts, out=out)
    except StartupInterrupted as exc:
        print(f"offboard fly: interrupted ({exc}) during start-up: nothing was flown, no run folder kept",
              file=sys.stderr)
        return 143 if str(exc) == "SIGTERM" else 130
    if args.report is not None and res.metrics["fly"].get("run_dir"):
        from offboard.report import load_run, write_report

        log, meta = load_run(res.run_dir)
        res.metrics["report"] = str(write_report(log, meta, args.report or res.run_dir / "report")["html"])
    if args.json:
        print(json.dumps(res.metrics, indent=None, sort_keys=True, default=str))
    else:
        print_summary(res.metrics)
        if res.metrics.get("report"):
            print(f"  report                             {res.metrics['report']}")
    return 0 if res.ok else (130 if res.metrics["fly"]["outcome"] == "aborted" else 1)


def cmd_setup(args) -> int:
    """offboard setup: the scenario from what the autopilot says about itself (offboard/setup, docs/setup.md)."""
    from offboard.setup import design, summary_lines, write_design

    if (args.connect is None) == (args.params is None):
        raise ConfigError("offboard setup: give exactly one of --connect URL or --params FILE")
    if args.params is not None:
        from offboard.setup.files import read_param_file

        if args.autopilot is None:
            raise ConfigError("offboard setup --params: say whose parameters they are with --autopilot px4|ardupilot")
        autopilot, params, source = args.autopilot, read_param_file(args.params), args.params
    else:
        import asyncio

        autopilot, params = asyncio.run(_read_vehicle(args.connect, args.timeout))
        source = args.connect
    try:
        d = design(autopilot, params, mass_kg=args.mass_kg, name=args.name)
    except ValueError as exc:
        raise ConfigError(f"offboard setup: {exc}") from None
    if args.vehicle is not None:  # the bundled mock flies this vehicle file instead of the assumed airframe
        d.scenario["vehicle"] = args.vehicle
        d.assumed.append(f"the bundled mock flies {args.vehicle} (--vehicle), not the assumed airframe")
    path = write_design(d, args.out, source=source)
    for line in summary_lines(d):
        print(f"  {line}")
    print(f"  scenario written to {path}: offboard fly --connect URL --config {path}")
    return 0


async def _read_vehicle(url: str, timeout_s: float):
    from offboard.link.vehicle import MavlinkVehicle
    from offboard.setup.read import SetupError, params_from_vehicle

    vehicle = MavlinkVehicle(url)
    await vehicle.open()
    try:
        return await params_from_vehicle(vehicle, timeout_s=timeout_s)
    except SetupError as exc:
        raise ConfigError(f"offboard setup: {exc}") from None
    finally:
        await vehicle.close()


def _rt_priority(s: str):
    if s.strip().lower() == "auto":
        return "auto"
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"auto or a SCHED_FIFO priority 0..99, got {s!r}") from None
    if not 0 <= v <= 99:
        raise argparse.ArgumentTypeError(f"auto or a SCHED_FIFO priority 0..99, got {s!r}")
    return v


def _positive(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {s!r}")
    return v


def cmd_compile(args) -> int:
    from offboard import jit

    if jit.active() != "numba":
        print("offboard compile: numba is disabled in this process (OFFBOARD_JIT=off or NUMBA_DISABLE_JIT=1)",
              file=sys.stderr)
        return 2
    if jit.kernels_cached() and not args.force:
        print("offboard compile: the numeric kernels are compiled and cached (--force compiles again)")
        return 0
    dt = jit.compile_all(lambda text: print(f"  {text}", flush=True))
    print(f"offboard compile: done in {dt:.1f} s; `offboard fly` now runs the kernels compiled")
    return 0


# the numeric kernels' policy per command (offboard/jit.py): compiled for the heavy offline work, plain Python
# where a first run must not wait for the compiler
JIT_DEFAULT = {"sim": "on", "campaign": "on", "compile": "on"}
PRECOMPILE = ("sim", "campaign")  # compile everything first (announced); fly compiles what it flies, in parallel


def _version() -> str:
    from offboard import __version__

    return f"offboard {__version__} (Python {sys.version.split()[0]})"


def _jit_arg(argv) -> tuple[str | None, str | None]:
    """(subcommand, --jit value) from argv, before the parser (whose imports load kernel modules) is built."""
    cmd, jit = None, None
    it = iter(argv)
    for a in it:
        if a == "--jit":
            jit = next(it, None)
        elif a.startswith("--jit="):
            jit = a.split("=", 1)[1]
        elif cmd is None and not a.startswith("-"):
            cmd = a
    return cmd, jit


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="offboard", description=__doc__.split("\n")[0] if __doc__ else None)
    ap.add_argument("--version", action="version", version=_version())
    ap.add_argument("--jit", choices=("auto", "on", "off"), help="numeric kernels: numba-compiled (on), plain "
                    "Python (off), or compiled only if already cached (auto); default: on for sim and campaign, "
                    "auto otherwise (env OFFBOARD_JIT)")
    sub = ap.add_subparsers(dest="command", required=True)
    cp = sub.add_parser("compile", help="compile the numeric kernels with numba now (once; cached), so that "
                        "every later command uses them")
    cp.add_argument("--force", action="store_true", help="compile even if the cache looks complete")
    cp.set_defaults(func=cmd_compile)
    sp = sub.add_parser("sim", help="fly a scenario in-process (controller + bundled plant, no MAVLink)")
    sp.add_argument("--config", required=True, help="scenario YAML, e.g. configs/paper_realistic.yaml")
    sp.add_argument("--controller", choices=list(CONTROLLERS), help="override the scenario's controller")
    sp.add_argument("--disturbance", choices=list(DISTURBANCES), help="override: the paper's d(t) or none")
    sp.add_argument("--mission", help="fly this mission file instead of the scenario's: our YAML, a "
                    "QGroundControl .plan, a QGC WPL 110 file or a MAVSDK offboard_from_csv CSV (planned from the "
                    "initial state like `offboard fly` plans it; home = the ground below the start)")
    sp.add_argument("--duration", type=float, help="override the duration [s]")
    sp.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    sp.add_argument("--csv", help="write the per-step log (state, reference, internals) to this CSV file")
    sp.add_argument("--report", metavar="DIR", help="write the flight report (PNGs + report.html) into DIR")
    sp.set_defaults(func=cmd_sim)

    fp = sub.add_parser("fly", help="fly a mission over MAVLink: the bundled mock (default) or --connect URL",
                        description="Connect to the autopilot (or start the bundled mock), take control, fly the "
                                    "mission with the controller, hand back and land. Ctrl-C hands back.")
    fp.add_argument("--connect", metavar="URL", help="the vehicle: udpin://0.0.0.0:14540 (PX4 SITL), "
                    "udpout://HOST:PORT, tcp://HOST:5760 (ArduPilot SITL), serial:///dev/ttyAMA0:921600; "
                    "default: start the bundled mock on loopback")
    fp.add_argument("--backend", choices=("pymavlink", "mavsdk"), default="pymavlink",
                    help="MAVLink library (mavsdk: PX4, real time, no tlog)")
    fp.add_argument("--personality", choices=("px4", "ardupilot"), default="px4",
                    help="the bundled mock's autopilot (without --connect)")
    fp.add_argument("--config", help="scenario YAML: vehicle (for the mock), controller, thrust model, mission "
                    "(default configs/paper_realistic.yaml with the first-flight mission)")
    fp.add_argument("--mission", help="mission file: our YAML, a QGroundControl .plan, a QGC WPL 110 file or "
                    "a MAVSDK offboard_from_csv CSV (default configs/missions/first_flight.yaml, or the scenario's "
                    "own mission when --config is given); a NAV_LAND / RTL end is handed to the autopilot")
    fp.add_argument("--scenario-mission", action="store_true", help="fly the scenario's own mission")
    fp.add_argument("--controller", choices=list(CONTROLLERS) + list(BASELINES),
                    help="override the scenario's controller; px4 / ardupilot: the autopilot's own position "
                         "controller flies the same plan (SET_POSITION_TARGET_LOCAL_NED), the baseline")
    fp.add_argument("--rate", type=_positive, help="control rate [Hz] (default: the scenario's, 250)")
    fp.add_argument("--lockstep", action="store_true", help="lockstep with the mock: one step per state, on "
                    "vehicle time (faster than real time)")
    fp.add_argument("--duration", type=_positive, help="mission duration [s]")
    fp.add_argument("--end", choices=("land", "hold"), default="land", help="hand back to LAND or LOITER/HOLD")
    fp.add_argument("--on-fault", choices=("land", "hold"), default="land", help="hand-back after a fault or "
                    "Ctrl-C")
    fp.add_argument("--no-return", action="store_true", help="do not fly back above the take-off point")
    fp.add_argument("--set-guid-options", action="store_true", help="ArduPilot: set GUID_OPTIONS bit 3 (thrust "
                    "is thrust) if it is not set (implied with the bundled mock)")
    fp.add_argument("--guided-nogps", action="store_true", help="ArduPilot: fly in GUIDED_NOGPS")
    fp.add_argument("--stale-ms", type=_positive, default=200.0, help="state older than this is stale [ms]")
    fp.add_argument("--fence-radius", type=_positive, default=60.0, help="geofence radius around home [m]")
    fp.add_argument("--ceiling", type=_positive, default=40.0, help="max height above home [m]")
    fp.add_argument("--spin-ms", type=float, default=0.0, help="busy-wait the last MS of each period (tighter "
                    "period, costs CPU)")
    fp.add_argument("--predict-ms", default="auto", metavar="MS|auto", help="latency compensation: control the "
                    "state predicted MS ahead; auto (default): by the link delay estimated online from TIMESYNC round "
                    "trips and the state stamps; 0: off")
    fp.add_argument("--rt-priority", type=_rt_priority, default="auto", metavar="N|auto", help="the control loop's "
                    "priority in real time: auto (default) SCHED_FIFO 10 where permitted, else nice -10, else normal -- "
                    "and normal on a loopback link, where the vehicle's simulator shares the CPUs; "
                    "N: SCHED_FIFO N (Linux; needs CAP_SYS_NICE); 0: leave it")
    fp.add_argument("--trigger", choices=("state", "timer"), default="state", help="real time: a control step on "
                    "each new state at most --rate per second, with keepalive steps while the state is late "
                    "(state, default), or on a fixed --rate timer (timer)")
    fp.add_argument("--mass-kg", type=_positive, help="with --connect and no --config (set up from the vehicle): "
                    "the vehicle's mass guess [kg]; without it 1 kg is assumed with wide bounds (the ASMC adapts it)")
    fp.add_argument("--seed", type=int, default=0, help="the bundled mock's seed")
    fp.add_argument("--run-dir", help="run folder (default runs/<timestamp>)")
    fp.add_argument("--no-plots", action="store_true")
    fp.add_argument("--report", nargs="?", const="", metavar="DIR", help="write the flight report (PNGs + "
                    "report.html) at the end, into DIR (default: the run folder's report/)")
    fp.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    fp.add_argument("-q", "--quiet", action="store_true", help="no live progress")
    fp.set_defaults(func=cmd_fly)

    up = sub.add_parser("setup", help="write a scenario set up from the vehicle's own parameters",
                        description="Read what the autopilot says about itself (hover throttle, limits, rate-loop "
                                    "gains), derive the controller by the rules of docs/setup.md and write a "
                                    "commented scenario YAML for `offboard fly --config`.")
    up.add_argument("--connect", metavar="URL", help="the vehicle (as for `offboard fly`)")
    up.add_argument("--params", metavar="FILE", help="instead of a link: a parameter file (QGroundControl "
                    ".params, ArduPilot .parm / NAME,VALUE lines, or JSON {name: value})")
    up.add_argument("--autopilot", choices=("px4", "ardupilot"), help="whose parameters --params holds")
    up.add_argument("--out", required=True, metavar="FILE.yaml", help="where to write the scenario")
    up.add_argument("--mass-kg", type=_positive, help="the vehicle's mass guess [kg] (default: 1 kg assumed, "
                    "wide mass bounds)")
    up.add_argument("--name", help="the scenario's name")
    up.add_argument("--vehicle", metavar="PATH", help="the vehicle the bundled mock flies for this scenario (a "
                    "vehicle YAML, relative to the written file), instead of the airframe the rules assumed")
    up.add_argument("--timeout", type=_positive, default=30.0, help="wait this long for the autopilot [s]")
    up.set_defaults(func=cmd_setup)

    from offboard.replay.cli import add_parser as add_replay_parser

    add_replay_parser(sub)
    from offboard.report.cli import add_parser as add_report_parser

    add_report_parser(sub)
    from offboard.campaign.cli import add_parser as add_campaign_parser

    add_campaign_parser(sub)
    return ap


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    cmd, jit_mode = _jit_arg(argv)
    from offboard import jit

    if jit_mode is not None and jit_mode in jit.MODES:
        os.environ["OFFBOARD_JIT"] = jit_mode
    try:
        jit.configure(JIT_DEFAULT.get(cmd, "auto"))
    except ValueError as exc:
        print(f"offboard: {exc}", file=sys.stderr)
        return 2
    args = build_parser().parse_args(argv)
    try:
        if args.command in PRECOMPILE:
            jit.ensure_compiled(lambda text: print(f"offboard: {text}", file=sys.stderr, flush=True))
        return args.func(args)
    except KeyboardInterrupt:
        print("offboard: interrupted", file=sys.stderr)
        return 130
    except ConfigError as exc:
        print(f"offboard: config error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
