#!/usr/bin/env python3
"""Measure the real PX4 v1.15 SIH: parameters, boot phase, ODOMETRY rates and noise (the mock's defaults).

    python tools/probe_px4_sih.py --instance 4 --out /tmp/px4_probe     # ~80 s (PX4 boot + 32 s of streams)

Writes into --out: params.json (PARAM_REQUEST_LIST, raw float values: integer parameters are bytewise),
boot.json (the first 55 s of ODOMETRY / ESTIMATOR_STATUS / HOME_POSITION / GPS_GLOBAL_ORIGIN / STATUSTEXT /
LOCAL_POSITION_NED / HEARTBEAT, with receive times), odo_<rate>.json (8 s of ODOMETRY at each requested rate,
0 = PX4's default) and timesync.json.  docs/mock.md gives the figures read from them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from real_sitl import RealSITL  # noqa: E402
from pymavlink import mavutil  # noqa: E402

BOOT_TYPES = ("ODOMETRY", "ESTIMATOR_STATUS", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "STATUSTEXT",
              "LOCAL_POSITION_NED", "COMMAND_ACK", "EXTENDED_SYS_STATE", "SYS_STATUS", "HEARTBEAT")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", type=int, default=0)
    ap.add_argument("--out", default="px4_probe")
    ap.add_argument("--boot-s", type=float, default=55.0)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    with RealSITL("px4", instance=a.instance) as sitl:
        t0 = time.time()
        m = mavutil.mavlink_connection(sitl.url.replace("udpin://", "udpin:"), source_system=245,
                                       source_component=190)
        m.wait_heartbeat(timeout=60)
        sysid = m.target_system
        m.mav.command_long_send(sysid, 1, 511, 0, 331, 0, 0, 0, 0, 0, 0)
        for mid in (230, 242, 49, 32):  # ESTIMATOR_STATUS, HOME_POSITION, GPS_GLOBAL_ORIGIN, LOCAL_POSITION_NED
            m.mav.command_long_send(sysid, 1, 511, 0, mid, 200000, 0, 0, 0, 0, 0)
        log = []
        while time.time() - t0 < a.boot_s:
            msg = m.recv_match(blocking=True, timeout=1)
            if msg is not None and msg.get_type() in BOOT_TYPES:
                d = msg.to_dict()
                d["_t"] = time.time() - t0
                log.append(d)
        (out / "boot.json").write_text(json.dumps(log, default=str))
        m.mav.param_request_list_send(sysid, 1)
        params, last = {}, time.time()
        while time.time() - last < 5:
            msg = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
            if msg:
                params[msg.param_id] = msg.param_value
                last = time.time()
        (out / "params.json").write_text(json.dumps(params, indent=0))
        for rate in (0, 50, 100, 250):
            m.mav.command_long_send(sysid, 1, 511, 0, 331, 0 if rate == 0 else int(1e6 / rate), 0, 0, 0, 0, 0)
            time.sleep(1.0)
            ts, odo, start = [], [], time.time()
            while time.time() - start < 8:
                msg = m.recv_match(type="ODOMETRY", blocking=True, timeout=1)
                if msg:
                    ts.append(time.time())
                    odo.append(msg.to_dict())
            (out / f"odo_{rate}.json").write_text(json.dumps({"t": ts, "odo": odo}))
            print(f"ODOMETRY requested {rate or 'default'} Hz: received {len(ts) / 8.0:.1f} Hz", flush=True)
        samples = []
        for _ in range(30):
            ts_send = time.time()
            m.mav.timesync_send(0, int(ts_send * 1e9))
            msg = m.recv_match(type="TIMESYNC", blocking=True, timeout=1)
            if msg and msg.tc1 != 0:
                samples.append((ts_send, time.time(), msg.tc1 / 1e9))
            time.sleep(0.05)
        (out / "timesync.json").write_text(json.dumps(samples))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
