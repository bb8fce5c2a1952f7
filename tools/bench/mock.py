#!/usr/bin/env python3
"""Benchmark of the mock vehicle (sitl_mock): how many simulated seconds it runs per wall second.

    python tools/bench/mock.py [--json] [--seconds S] [--personality px4|fake]

Measures (after JIT warm-up):
  physics_realtime_factor     SimVehicle.advance (RK4 at 1 kHz, motors, the emulated PX4 rate loop at 400 Hz)
                              in the server's ticks (one call per 2 ms), body-rate command held
  free_run_realtime_factor    MockServer.simulate(): the same plus autopilot.step() every tick and the
                              fault/tick bookkeeping, no sockets (the server's whole simulation core)
  lockstep_realtime_factor    MockServer in lockstep (4 ms period) on loopback UDP, driven by a pymavlink
                              client in another process that answers each ATTITUDE_QUATERNION (250 Hz) with a
                              SET_ATTITUDE_TARGET; telemetry at the personality's rates on that link as well
  lockstep_round_trip_us      wall time per lockstep period, and the server's CPU time per period
  lockstep_state_only_*       the same with the client switching the personality's other default streams off
Lockstep figures are the best of --repeat runs (other load on the machine only slows a ping-pong down).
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
    veh.advance(0.1)
    n = int(seconds / 0.002)
    t0 = time.perf_counter()
    for _ in range(n):
        veh.advance(0.002)  # the server's tick: 2 physics steps (>= the 400 Hz rate loop)
    wall = time.perf_counter() - t0
    return n * 0.002 / wall


def bench_free_run(seconds: float, personality: str) -> float:
    from sitl_mock.server import MockServer, ServerConfig

    cfg = ServerConfig(links=["udpin://127.0.0.1:0"], personality="px4" if personality == "fake" else personality,
                       autopilot_factory=_factory(personality), status_interval_s=0)
    srv = MockServer(cfg)
    srv.simulate(0.5)  # warm-up
    wall = srv.simulate(seconds)
    return seconds / wall


def client_main(port: int, answers: int, state_only: bool) -> None:
    """The 250 Hz controller: answer each ATTITUDE_QUATERNION with a SET_ATTITUDE_TARGET; print timings.
    A plain UDP socket and pymavlink's parser/packer (mavutil's per-message bookkeeping would make the client,
    not the mock, the bottleneck).  state_only: also switch off the personality's other default streams."""
    import socket

    from pymavlink.dialects.v20 import common as mavlink

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    addr = ("127.0.0.1", port)
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=195)
    rx = mavlink.MAVLink(None)
    rx.robust_parsing = True

    def send(msg):
        sock.sendto(msg.pack(tx), addr)
        tx.seq = (tx.seq + 1) & 0xFF

    send(mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 0, 3))
    ids = [(31, 4000), (32, 4000)]  # ATTITUDE_QUATERNION and LOCAL_POSITION_NED every 4 ms
    if state_only:  # PX4's other onboard streams, off
        ids += [(m, -1) for m in (30, 105, 33, 331, 111, 83, 74, 245, 24, 1, 147, 242, 230)]
    for mid, iv in ids:
        send(mavlink.MAVLink_command_long_message(1, 1, 511, 0, mid, iv, 0, 0, 0, 0, 0))
    n = 0
    t_start = None
    ms_start = None
    last_ms = -1
    deadline = time.monotonic() + 120
    while n < answers and time.monotonic() < deadline:
        try:
            data, _ = sock.recvfrom(65536)
        except socket.timeout:
            # the state sent while we configured the streams may have been missed: answer the last one again
            send(mavlink.MAVLink_set_attitude_target_message(max(last_ms, 0), 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.3))
            continue
        q = None
        for m in rx.parse_buffer(data) or ():
            if m.get_msgId() == 31 and m.time_boot_ms > last_ms:
                q = m
        if q is None:
            continue
        last_ms = q.time_boot_ms
        send(mavlink.MAVLink_set_attitude_target_message(q.time_boot_ms, 1, 1, 128, [1.0, 0.0, 0.0, 0.0],
                                                         0.0, 0.0, 0.0, 0.3))
        n += 1
        if n == 200:  # after the warm-up
            t_start, ms_start = time.perf_counter(), q.time_boot_ms
    wall = time.perf_counter() - t_start if t_start is not None else float("nan")
    print(json.dumps({"answers": n, "sim_s": (last_ms - (ms_start or 0)) / 1000.0, "wall_s": wall}))


def bench_lockstep(seconds: float, personality: str, state_only: bool = False, pin: bool = False) -> dict:
    """pin: on >= 2 CPUs, the server (this process) on CPU 0 and the client on CPU 1 (wake-ups are cheaper
    than when the scheduler moves the two back and forth)."""
    from sitl_mock.server import MockServer, ServerConfig

    cfg = ServerConfig(links=["udpin://127.0.0.1:0"], lockstep=True, status_interval_s=0,
                       personality="px4" if personality == "fake" else personality,
                       autopilot_factory=_factory(personality))
    srv = MockServer(cfg)
    srv.simulate(0.0)
    answers = int(seconds / 0.004) + 200
    pin = pin and hasattr(os, "sched_setaffinity") and len(os.sched_getaffinity(0)) >= 2
    cpus = sorted(os.sched_getaffinity(0)) if pin else []
    saved = os.sched_getaffinity(0) if pin else None
    try:
        if pin:
            os.sched_setaffinity(0, {cpus[0]})
        with srv:
            port = srv.local_port(0)
            t0 = time.process_time()
            cmd = [sys.executable, __file__, "--client", str(port), str(answers), str(int(state_only))]
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                                  preexec_fn=(lambda: os.sched_setaffinity(0, {cpus[1]})) if pin else None)
            cpu = time.process_time() - t0
            st = srv.call(srv.stats)
    finally:
        if saved is not None:
            os.sched_setaffinity(0, saved)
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
    ap.add_argument("--repeat", type=int, default=3, help="lockstep runs per figure; the best is reported")
    ap.add_argument("--pin", action="store_true", help="pin the server and the client to different CPUs")
    ap.add_argument("--client", nargs=3, type=int, metavar=("PORT", "N", "STATE_ONLY"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.client:
        client_main(a.client[0], a.client[1], bool(a.client[2]))
        return 0
    import logging
    logging.basicConfig(level=logging.WARNING)
    out = {
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
        "personality": a.personality,
        "physics_realtime_factor": bench_physics(a.seconds),
        "free_run_realtime_factor": bench_free_run(a.seconds, a.personality),
    }
    def best(**kw):  # best of --repeat: the machine's other load only ever slows a ping-pong down
        runs = [bench_lockstep(min(a.seconds, 10.0), a.personality, pin=a.pin, **kw) for _ in range(a.repeat)]
        return max(runs, key=lambda r: r["lockstep_realtime_factor"])
    out.update(best())
    only = best(state_only=True)
    out["lockstep_state_only_realtime_factor"] = only["lockstep_realtime_factor"]
    out["lockstep_state_only_round_trip_us"] = only["lockstep_round_trip_us"]
    if a.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"  {k:28s} {v:.1f}" if isinstance(v, float) else f"  {k:28s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
