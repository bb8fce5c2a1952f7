#!/usr/bin/env python3
"""Benchmark of the real-time control loop against the bundled mock, with the machine's other core busy.

    python tools/bench/loop.py [--json] [--hover-s 10] [--rate 250] [--trigger state|timer] [--baseline]
                               [--rt-priority N|0|auto] [--spin-ms 0] [--no-load]

Flies ``offboard fly`` for real (the mock in its own process, real time, loopback UDP): take off, hover for
``--hover-s``, land; meanwhile a third process spins on a core (``--no-load``: it does not).  Reports, from
the loop's own measurements over the whole flight:

  state_to_setpoint_latency_ms  the state's datagram received -> its setpoint handed to the socket
  period_jitter_ms              state-triggered (default): for consecutive steps on consecutive new states,
                                |(interval between the two setpoints) - (interval between the two states'
                                arrivals)|: the timing noise the loop adds to the state stream (0 when every
                                state is answered after the same delay).  The stream's own jitter (the mock's
                                and the link's) is state_interval_ms.  Fixed timer (--trigger timer, and the
                                baseline): |tick period - 1/rate|.
  period_ms                     interval between consecutive steps (state-triggered: new-state and keepalive)
  state_age_ms                  age of the newest state at the step (our clock, since its datagram arrived)
  cpu_per_step_us               thread CPU time of one step (state -> controller -> clamps -> encode -> send,
                                then the log row); the receive path (parse, state assembly) is extra:
                                profile_us gives each part, timed in this process after the flight
  keepalive_steps, deferred_steps, overruns, skipped_ticks   (see offboard/runtime/loop.py)
  baseline_timer_mode           --baseline: the same flight with the former fixed-timer loop, side by side
  bare_timer_ms                 lateness of a bare asyncio timer at --rate under the same load and priority:
                                what the machine and the event loop allow a timer, without any work
  load                          the 1-minute load average before and after, and the CPU count

Targets of issue 13 at 250 Hz with the other core busy: period jitter p99 <= 1 ms, latency p99 <= 2 ms
(``targets_met``).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def _q(xs, k=1e3):
    xs = np.asarray(xs, dtype=float)
    if not len(xs):
        return None
    return {"p50": float(np.percentile(xs, 50) * k), "p99": float(np.percentile(xs, 99) * k),
            "max": float(xs.max() * k)}


def bare_timer(seconds: float, rate: float, rt_priority) -> dict:
    from offboard.runtime.priority import raise_priority

    async def main():
        period = 1.0 / rate
        late = []
        t0 = time.monotonic() + period
        for k in range(int(seconds * rate)):
            d = t0 + k * period
            await asyncio.sleep(max(0.0, d - time.monotonic()))
            late.append(time.monotonic() - d)
        return late
    _, restore = raise_priority(rt_priority)
    try:
        return _q(asyncio.run(main()))
    finally:
        restore()


def profile_hot_path(rate: float) -> dict:
    """Each part of one state -> setpoint path, best of 5, timed here (after the flight, same load)."""
    from pymavlink.dialects.v20 import common as mav

    from offboard.control.registry import make_controller
    from offboard.link.convert import attitude_target
    from offboard.link.profiles import PX4
    from offboard.link.vehicle import MavlinkVehicle
    from offboard.runtime.app import FlyOptions, load_fly_scenario
    from offboard.runtime.loop import predict_state
    from offboard.state import Reference, VehicleState
    from offboard.trajectory import Hover

    def us(fn, n=2000):
        return min(timeit.repeat(fn, number=n, repeat=5)) / n * 1e6

    sc = load_fly_scenario(FlyOptions(rate_hz=rate))
    packer = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    nan = float("nan")
    frame = mav.MAVLink_odometry_message(123456, 1, 1, 0.1, 0.2, -2.0, [1, 0, 0, 0], 0.1, 0, 0, 0.01, 0.02, 0.0,
                                         [nan] * 21, [nan] * 21, 0, 0, 0).pack(packer)
    veh = MavlinkVehicle("udpin://127.0.0.1:9", profile=PX4)
    veh.target_system = 1

    class _Loop:
        def call_soon(self, f):
            pass
    veh._loop = _Loop()
    veh._changed = asyncio.Event()
    msg = veh.conn._new_parser().parse_buffer(frame)[0]
    ctl = make_controller(sc.controller, sc.setup, sc.gains.get(sc.controller))
    st = VehicleState.make(p=(0, 0, -2), v=(0.1, 0, 0), w=(0.01, 0, 0))
    ref = Reference.hover((0, 0, -2))
    ctl.update(0.0, st, ref)
    hover = Hover([0, 0, -2])
    tm = sc.thrust_model
    sp = attitude_target([0.1, 0.2, 0.3], 30.0, tm, time_boot_ms=1, target_system=1, target_component=1)
    return {
        "receive_datagram_us": us(lambda: veh.conn._feed(frame, stream=False)),
        "of_which_pymavlink_decode_us": us(lambda: veh.conn._new_parser().parse_buffer(frame)),
        "of_which_state_assembly_us": us(lambda: veh.assembler.handle(msg, 0.0)),
        "state_check_us": us(lambda: st.is_finite()),
        "predict_state_us": us(lambda: predict_state(st, 0.04)),
        "reference_sample_us": us(lambda: hover.sample(1.0)),
        "controller_update_us": us(lambda: ctl.update(0.0, st, ref)),
        "encode_setpoint_us": us(lambda: attitude_target([0.1, 0.2, 0.3], 30.0, tm, time_boot_ms=1,
                                                         target_system=1, target_component=1)),
        "pack_setpoint_us": us(lambda: sp.pack(packer)),
    }


def fly_once(args, trigger: str) -> dict:
    from offboard.runtime.app import FlyOptions, fly

    with tempfile.TemporaryDirectory() as tmp:
        mission = Path(tmp) / "hover.yaml"
        mission.write_text(f"name: bench_hover\nframe: home\nduration_s: {args.hover_s}\n"
                           "trajectory: {type: hover, position_m: [0, 0, -2]}\n")
        res = fly(FlyOptions(mission=str(mission), rate_hz=args.rate, spin_ms=args.spin_ms,
                             rt_priority=args.rt_priority, trigger=trigger, run_dir=str(Path(tmp) / "run"),
                             plots=False, progress=False))
        events = (Path(tmp) / "run" / "events.log").read_text()
    m = res.metrics
    lp = dict(m["fly"]["loop"])
    lp["ok"] = m["ok"]
    lp["priority"] = next((ln.split(" ", 1)[1] for ln in events.splitlines()
                           if "SCHED_FIFO" in ln or "priority" in ln or "nice" in ln), None)
    lp["predict_ms_flown"] = m["fly"]["predict_ms"]
    return lp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--hover-s", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--trigger", choices=("state", "timer"), default="state")
    ap.add_argument("--baseline", action="store_true", help="also fly the fixed-timer loop, side by side")
    ap.add_argument("--spin-ms", type=float, default=0.0)
    ap.add_argument("--rt-priority", default="10", help="the loop's SCHED_FIFO priority (default 10; 0: normal; "
                    "auto: offboard fly's default, normal priority on a loopback link)")
    ap.add_argument("--no-load", action="store_true", help="do not keep the other core busy")
    ap.add_argument("--no-profile", action="store_true", help="skip the hot-path profile")
    args = ap.parse_args(argv)
    if args.rt_priority != "auto":
        args.rt_priority = int(args.rt_priority)

    load0 = os.getloadavg()[0]
    burner = None
    if not args.no_load:
        burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        lp = fly_once(args, args.trigger)
        base = fly_once(args, "timer") if args.baseline and args.trigger != "timer" else None
        bare = bare_timer(5.0, args.rate, args.rt_priority)
        prof = None if args.no_profile else profile_hot_path(args.rate)
    finally:
        if burner is not None:
            burner.terminate()
            burner.wait()
    keys = ("ok", "mode", "priority", "steps", "setpoints_sent", "achieved_rate_hz", "period_ms", "period_jitter_ms",
            "state_to_setpoint_latency_ms", "state_age_ms", "state_interval_ms", "cpu_per_step_us", "compute_us",
            "keepalive_steps", "keepalive_lateness_ms", "deferred_steps", "ticks_without_new_state", "overruns",
            "skipped_ticks", "tick_lateness_ms", "predict_ms_flown")

    def pick(d):
        return None if d is None else {k: d.get(k) for k in keys if k in d}

    jit, lat = lp["period_jitter_ms"], lp["state_to_setpoint_latency_ms"]
    out = {
        "rate_hz": args.rate,
        "loop": pick(lp),
        "baseline_timer_mode": pick(base),
        "bare_timer_ms": bare,
        "profile_us": prof,
        "targets": {"period_jitter_p99_ms": 1.0, "state_to_setpoint_latency_p99_ms": 2.0},
        "targets_met": bool(jit and lat and jit["p99"] <= 1.0 and lat["p99"] <= 2.0),
        "spin_ms": args.spin_ms,
        "other_core_busy": not args.no_load,
        "load": {"loadavg_1min_before": load0, "loadavg_1min_after": os.getloadavg()[0], "cpus": os.cpu_count()},
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
    }
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        def f(d, unit):
            return f"p50 {d['p50']:.3f}  p99 {d['p99']:.3f}  max {d['max']:.3f} {unit}" if d else "n/a"

        print(f"control loop at {args.rate:g} Hz, real time against the bundled mock"
              f"{', other core busy' if not args.no_load else ''} ({os.cpu_count()} CPUs, load average "
              f"{load0:.2f} before)")
        for name, d in (("loop", lp), ("baseline: fixed timer", base)):
            if d is None:
                continue
            print(f"  {name}: {d['mode']}, {d['priority']}; {d['steps']} steps, achieved "
                  f"{d['achieved_rate_hz']:.1f} Hz")
            for k, u in (("period_jitter_ms", "ms"), ("state_to_setpoint_latency_ms", "ms"), ("state_age_ms", "ms"),
                         ("state_interval_ms", "ms"), ("cpu_per_step_us", "us")):
                if k in d:
                    print(f"    {k:<30} {f(d[k], u)}")
        print(f"  {'bare asyncio timer lateness':<32} {f(bare, 'ms')}")
        if prof:
            print("  hot path (us): " + ", ".join(f"{k[:-3]} {v:.1f}" for k, v in prof.items()))
        print(f"  targets (jitter p99 <= 1 ms, latency p99 <= 2 ms): {'met' if out['targets_met'] else 'NOT met'}")
    return 0 if lp["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
