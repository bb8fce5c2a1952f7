#!/usr/bin/env python3
"""Benchmark of the mock vehicle (sitl_mock): how many simulated seconds it runs per wall second.

    python tools/bench/mock.py [--json] [--seconds S] [--personality px4|fake]

Measures (after JIT warm-up):
  physics_realtime_factor     SimVehicle.advance (RK4 at 1 kHz, motors, the emulated PX4 rate loop at 400 Hz)
                              in the server's ticks (one call per rate-loop period), body-rate command held
  free_run_realtime_factor    MockServer.simulate(): the same plus autopilot.step() every tick and the
                              fault/tick bookkeeping, no sockets (the server's whole simulation core)
  lockstep_realtime_factor    MockServer in lockstep (4 ms period) on loopback UDP, driven by a pymavlink
                              client in another process that answers each ATTITUDE_QUATERNION (250 Hz) with a
                              SET_ATTITUDE_TARGET; telemetry at the personality's rates on that link as well
  lockstep_round_trip_us      wall time per lockstep period, and the server's share of it (server_us_per_period)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def _factory(name):
    if name == "fake":
        sys.path.insert(0, str(ROOT / "tests" / "protocol"))
        from _mock_helpers import fake_factory
        return fake_factory
    return None


def bench_physics(seconds: float) -> float:
    from offboard.state import VehicleState
    from sitl_mock.params import load_vehicle
    from sitl_mock.vehicle import SimVehicle

    vp = load_vehicle(ROOT / "configs/vehicles/paper_airframe.yaml")
    veh = SimVehicle(vp, VehicleState.make(p=(0, 0, -2)))
    veh.command_rates([0.1, -0.05, 0.02], veh.hover_throttle())
    ticks = [3, 2]  # 400 Hz rate loop on 1 kHz physics: 2.5 ms on average
    veh.advance(0.1)
    n = int(seconds / 0.005)
    t0 = time.perf_counter()
    for _ in range(n):
        veh.advance(0.003)
        veh.advance(0.002)
    wall = time.perf_counter() - t0
    del ticks
    return n * 0.005 / wall


def bench_free_run(seconds: float, personality: str) -> float:
    from sitl_mock.server import MockServer, ServerConfig

    cfg = ServerConfig(links=["udpin://127.0.0.1:0"], personality="px4" if personality == "fake" else personality,
                       autopilot_factory=_factory(personality), status_interval_s=0)
    srv = MockServer(cfg)
    srv.simulate(0.5)  # warm-up
    wall = srv.simulate(seconds)
    return seconds / wall


def client_main(port: int, answers: int) -> None:
    """The 250 Hz controller: answer each ATTITUDE_QUATERNION with a SET_ATTITUDE_TARGET; print timings."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=195,
                                   dialect="common")
    c.mav.heartbeat_send(18, 8, 0, 0, 0)
    for mid in (31, 32):  # ATTITUDE_QUATERNION and LOCAL_POSITION_NED every 4 ms
        c.mav.command_long_send(1, 1, 511, 0, mid, 4000, 0, 0, 0, 0, 0)
    n = 0
    t_start = None
    ms_start = None
    last_ms = 0
    deadline = time.monotonic() + 120
    while n < answers and time.monotonic() < deadline:
        m = c.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=2.0)
        if m is None:
            break
        c.mav.set_attitude_target_send(m.time_boot_ms, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.3)
        n += 1
        if n == 200:  # after the warm-up
            t_start, ms_start = time.perf_counter(), m.time_boot_ms
        last_ms = m.time_boot_ms
    wall = time.perf_counter() - t_start if t_start is not None else float("nan")
    print(json.dumps({"answers": n, "sim_s": (last_ms - (ms_start or 0)) / 1000.0, "wall_s": wall}))


def bench_lockstep(seconds: float, personality: str) -> dict:
    from sitl_mock.server import MockServer, ServerConfig

    cfg = ServerConfig(links=["udpin://127.0.0.1:0"], lockstep=True, status_interval_s=0,
                       personality="px4" if personality == "fake" else personality,
                       autopilot_factory=_factory(personality))
    srv = MockServer(cfg)
    srv.simulate(0.0)
    answers = int(seconds / 0.004) + 200
    with srv:
        port = srv.local_port(0)
        t0 = time.process_time()
        proc = subprocess.run([sys.executable, __file__, "--client", str(port), str(answers)],
                              capture_output=True, text=True, timeout=300)
        cpu = time.process_time() - t0
        st = srv.call(srv.stats)
    if proc.returncode != 0:
        raise RuntimeError(f"lockstep client failed: {proc.stderr[-2000:]}")
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    periods = r["sim_s"] / 0.004
    return {
        "lockstep_realtime_factor": r["sim_s"] / r["wall_s"],
        "lockstep_round_trip_us": r["wall_s"] / periods * 1e6 if periods else float("nan"),
        "server_cpu_us_per_period": cpu / max(1, st["lockstep_waits"]) * 1e6,
        "lockstep_timeouts": st["lockstep_timeouts"],
        "lockstep_sim_s": r["sim_s"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per measurement")
    ap.add_argument("--personality", default="px4", help="px4, ardupilot, or fake (the tests' minimal one)")
    ap.add_argument("--client", nargs=2, type=int, metavar=("PORT", "N"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.client:
        client_main(*a.client)
        return 0
    import logging
    logging.basicConfig(level=logging.WARNING)
    out = {
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "personality": a.personality,
        "physics_realtime_factor": bench_physics(a.seconds),
        "free_run_realtime_factor": bench_free_run(a.seconds, a.personality),
    }
    out.update(bench_lockstep(min(a.seconds, 10.0), a.personality))
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"  {k:28s} {v:.1f}" if isinstance(v, float) else f"  {k:28s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
