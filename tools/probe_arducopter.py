#!/usr/bin/env python3
"""Measure the real ArduCopter SITL's estimate at rest (the mock ArduPilot personality's estimator model).

    python tools/probe_arducopter.py --instance 5 --out /tmp/ac_probe      # ~100 s (boot + 40 s of streams)

Starts ArduCopter SITL (`../shared/sitl`), asks for LOCAL_POSITION_NED and ATTITUDE_QUATERNION at 50 Hz,
waits for "EKF3 IMU0 is using GPS" plus ``--settle-s``, records ``--record-s`` of both streams with the vehicle
disarmed on the ground, and writes ``streams.json`` (the messages with receive times) and ``summary.json``:
sample-to-sample position / velocity noise, the slow wander of each (std of a 1 s moving mean), the
disagreement between the position's derivative and the velocity (std and mean of d p / dt - v over 1 s
windows), and body-rate noise.  The same figures for the mock's estimator models are printed beside them
(``sitl_mock.estimator``); docs/mock.md quotes both.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT))
from real_sitl import RealSITL  # noqa: E402
from pymavlink import mavutil  # noqa: E402


def stats(t, p, v, w) -> dict:
    """Noise figures of a rest recording.  t [s] (n,), p [m] (n,3) NED, v [m/s] (n,3), w [rad/s] (n,3)."""
    t, p, v, w = (np.asarray(x, dtype=float) for x in (t, p, v, w))
    keep = np.r_[True, np.any(np.diff(p, axis=0) != 0, axis=1) | np.any(np.diff(v, axis=0) != 0, axis=1)]
    t, p, v, w = t[keep], p[keep], v[keep], w[keep]
    dt = float(np.median(np.diff(t)))
    n1 = max(1, round(1.0 / dt))

    def mov(x):
        k = np.ones(n1) / n1
        return np.stack([np.convolve(x[:, i], k, mode="valid") for i in range(3)], axis=1)

    step_p = np.diff(p, axis=0)
    step_v = np.diff(v, axis=0)
    # d p / dt - v over 1 s windows: the disagreement the velocity consistency (theory A17) removes
    dp = (p[n1:] - p[:-n1]) / (t[n1:] - t[:-n1])[:, None]
    vm = mov(v)[: len(dp)]
    dis = dp - vm
    return {
        "samples": len(t), "sample_period_s": dt,
        "pos_step_std_m": np.std(step_p, axis=0).round(5).tolist(),
        "vel_step_std_m_s": np.std(step_v, axis=0).round(5).tolist(),
        "pos_wander_std_m": np.std(mov(p), axis=0).round(4).tolist(),
        "vel_wander_std_m_s": np.std(mov(v), axis=0).round(4).tolist(),
        "dpdt_minus_v_std_m_s": np.std(dis, axis=0).round(4).tolist(),
        "dpdt_minus_v_mean_m_s": np.mean(dis, axis=0).round(4).tolist(),
        "rate_std_rad_s": np.std(w, axis=0).round(4).tolist(),
    }


def mock_stats(model, seconds: float) -> dict:
    """The same figures for a sitl_mock estimator model observing a vehicle at rest."""
    from flightdata.state import VehicleState
    from sitl_mock.estimator import Estimator

    est = Estimator(model)
    t, p, v, w = [], [], [], []
    dt = 0.004
    for k in range(int(seconds / dt)):
        now = k * dt
        est.observe(now, VehicleState.make(t=now))
        _, s = est.output(now)
        if k % 5:  # 50 Hz, as requested from the real one
            continue
        t.append(now)
        p.append(s.p)
        v.append(s.v)
        w.append(s.w)
    return stats(t, p, v, w)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", type=int, default=5)
    ap.add_argument("--out", default="ac_probe")
    ap.add_argument("--settle-s", type=float, default=10.0)
    ap.add_argument("--record-s", type=float, default=40.0)
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = []
    with RealSITL("arducopter", instance=a.instance) as sitl:
        t0 = time.time()
        m = None
        while m is None and time.time() - t0 < 60:
            try:
                m = mavutil.mavlink_connection(sitl.url.replace("tcp://", "tcp:"), source_system=245,
                                               source_component=190)
            except OSError:
                time.sleep(1.0)
        m.wait_heartbeat(timeout=60)
        sysid = m.target_system

        def ask():
            for mid in (32, 31):  # LOCAL_POSITION_NED, ATTITUDE_QUATERNION at 50 Hz
                m.mav.command_long_send(sysid, 1, 511, 0, mid, 20000, 0, 0, 0, 0, 0)

        ask()
        ready = None
        while time.time() - t0 < 120:
            msg = m.recv_match(blocking=True, timeout=1)
            if msg is None:
                continue
            if msg.get_type() == "STATUSTEXT" and "using GPS" in msg.text:
                ready = time.time()
                print(f"{ready - t0:.1f} s: {msg.text}", flush=True)
                break
        if ready is None:
            print("ArduCopter never said it was using GPS", file=sys.stderr)
            return 1
        while time.time() - ready < a.settle_s:
            m.recv_match(blocking=True, timeout=1)
        ask()
        start = time.time()
        while time.time() - start < a.record_s:
            msg = m.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE_QUATERNION"], blocking=True, timeout=1)
            if msg is not None:
                d = msg.to_dict()
                d["_t"] = time.time() - start
                rec.append(d)
    (out / "streams.json").write_text(json.dumps(rec))
    lp = [d for d in rec if d["mavpackettype"] == "LOCAL_POSITION_NED"]
    aq = [d for d in rec if d["mavpackettype"] == "ATTITUDE_QUATERNION"]
    n = min(len(lp), len(aq))
    if n < 100:
        print(f"too few samples: {len(lp)} LOCAL_POSITION_NED, {len(aq)} ATTITUDE_QUATERNION", file=sys.stderr)
        return 1
    t = [d["time_boot_ms"] / 1000.0 for d in lp[:n]]
    p = [[d["x"], d["y"], d["z"]] for d in lp[:n]]
    v = [[d["vx"], d["vy"], d["vz"]] for d in lp[:n]]
    w = [[d["rollspeed"], d["pitchspeed"], d["yawspeed"]] for d in aq[:n]]
    real = stats(t, p, v, w)
    from sitl_mock.estimator import EstimatorModel

    summary = {"real_arducopter": real,
               "mock_px4_sih_model": mock_stats(EstimatorModel.px4_sih(boot_s=0.0), a.record_s)}
    if hasattr(EstimatorModel, "arducopter_sitl"):
        summary["mock_arducopter_sitl_model"] = mock_stats(EstimatorModel.arducopter_sitl(boot_s=0.0), a.record_s)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
