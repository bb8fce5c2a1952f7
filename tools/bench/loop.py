#!/usr/bin/env python3
"""Benchmark of the real-time control loop against the bundled mock, with the machine's other core busy.

    python tools/bench/loop.py [--json] [--hover-s 10] [--rate 250] [--spin-ms 0] [--no-load]

Flies ``offboard fly`` for real (the mock in its own process, real time, loopback UDP): take off, hover for
``--hover-s``, land; meanwhile a third process spins on a core (``--no-load``: it does not).  Reports, from
the loop's own measurements over the whole flight:

  period_ms / period_jitter_ms   tick-to-tick period and |period - 1/rate| (p50 / p99 / max)
  tick_lateness_ms               how late each tick ran after its deadline
  overruns / skipped_ticks       ticks that ended after the next deadline / deadlines skipped
  state_age_ms                   age of the newest state at the tick (250 Hz state, unsynchronized: ~U(0, 4 ms))
  state_to_setpoint_latency_ms   state received -> setpoint sent
  cpu_per_step_us                thread CPU time of one control step (state -> controller -> clamps -> encode)
  timer_baseline_ms              lateness of a bare asyncio 250 Hz timer under the same load (what the machine
                                 and the event loop allow, without any work)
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


def timer_baseline(seconds: float, rate: float) -> dict:
    async def main():
        period = 1.0 / rate
        late = []
        t0 = time.monotonic() + period
        for k in range(int(seconds * rate)):
            d = t0 + k * period
            await asyncio.sleep(max(0.0, d - time.monotonic()))
            late.append(time.monotonic() - d)
        return late
    return _q(asyncio.run(main()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--hover-s", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=250.0)
    ap.add_argument("--spin-ms", type=float, default=0.0)
    ap.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority of the loop (0: normal)")
    ap.add_argument("--no-load", action="store_true", help="do not keep the other core busy")
    args = ap.parse_args(argv)
    from offboard.runtime.app import FlyOptions, fly

    burner = None
    if not args.no_load:
        burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        with tempfile.TemporaryDirectory() as tmp:
            mission = Path(tmp) / "hover.yaml"
            mission.write_text(f"name: bench_hover\nframe: home\nduration_s: {args.hover_s}\n"
                               "trajectory: {type: hover, position_m: [0, 0, -2]}\n")
            res = fly(FlyOptions(mission=str(mission), rate_hz=args.rate, spin_ms=args.spin_ms, rt_priority=args.rt_priority,
                                 run_dir=str(Path(tmp) / "run"), plots=False, progress=False))
        base = timer_baseline(5.0, args.rate)
    finally:
        if burner is not None:
            burner.terminate()
            burner.wait()
    m = res.metrics
    lp = m["fly"]["loop"]
    out = {
        "ok": m["ok"],
        "rate_hz": args.rate,
        "steps": lp["steps"],
        "achieved_rate_hz": lp["achieved_rate_hz"],
        "overruns": lp["overruns"],
        "skipped_ticks": lp["skipped_ticks"],
        "period_ms": lp["period_ms"],
        "period_jitter_ms": lp["period_jitter_ms"],
        "tick_lateness_ms": lp["tick_lateness_ms"],
        "state_age_ms": lp["state_age_ms"],
        "state_to_setpoint_latency_ms": lp["state_to_setpoint_latency_ms"],
        "cpu_per_step_us": lp["cpu_per_step_us"],
        "compute_us": lp["compute_us"],
        "timer_baseline_ms": base,
        "spin_ms": args.spin_ms,
        "rt_priority": args.rt_priority,
        "other_core_busy": not args.no_load,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
    }
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        def f(d, unit):
            return f"p50 {d['p50']:.3f}  p99 {d['p99']:.3f}  max {d['max']:.3f} {unit}" if d else "n/a"
        print(f"control loop at {args.rate:g} Hz, real time against the bundled mock"
              f"{', other core busy' if not args.no_load else ''} ({os.cpu_count()} CPUs)")
        print(f"  steps {out['steps']}, achieved {out['achieved_rate_hz']:.1f} Hz, overruns {out['overruns']}, "
              f"skipped {out['skipped_ticks']}")
        for k, u in (("period_jitter_ms", "ms"), ("tick_lateness_ms", "ms"), ("state_age_ms", "ms"),
                     ("state_to_setpoint_latency_ms", "ms"), ("cpu_per_step_us", "us"), ("timer_baseline_ms", "ms")):
            print(f"  {k:<30} {f(out[k], u)}")
    return 0 if m["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
