"""Fly configs/px4_sih.yaml's first flight on a fresh real PX4 v1.15 SIH and record, beside the app, the SIH's
ground truth and EKF2's estimate on the GCS link: what the estimator's error really is in flight (the SIH vehicle
file's ``estimator:`` section, configs/vehicles/px4_sih_quadx.yaml, is checked against it; docs/mock.md).

    python tools/px4_groundtruth.py --instance 3 --out DIR
    python tools/px4_groundtruth.py --out DIR --analyse     # again, from the recording in DIR (no flight)

PX4's GROUND_TRUTH stream sends HIL_STATE_QUATERNION (id 115) from SIH's ``vehicle_*_groundtruth`` topics; this
tool asks for it and for ODOMETRY (331) at 125 Hz on the GCS link (PX4 sends to UDP 14550; bound on
127.0.0.1).  PX4 v1.15 leaves HIL_STATE_QUATERNION's ``time_usec`` 0 and sends zeros until SIH publishes
its ground truth (from the arming on): the truth is put on the estimate's clock (ODOMETRY ``time_usec``, since
boot) through the receive times of both on the same link, then shifted by the lag that best matches the two
velocities (``truth_lag_s``; 0.35 s on 2026-12-24, not explained: the stream's own delay).  It prints, over the
app's mission segment, the RMS of the estimate's error (estimate - truth) per NED axis in frequency bands
(Hann window, trend removed: the local origin is not the truth's), for position, velocity and heading; and the same bands of the app's tracking error as
the app saw it (estimate) and as it was (truth).  HIL_STATE_QUATERNION carries lat/lon in 1e-7 deg (~1 cm),
alt in mm and velocity in cm/s.  Writes DIR/run (the app's run folder), DIR/groundtruth.npz, DIR/figures.json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np

from offboard.link.frames import from_mavlink_quat
from offboard.math.rotations import quat_to_euler

sys.path.insert(0, str(Path(__file__).resolve().parent))
from estimator_consistency import (
    BANDS_HZ,
    MISSION_SEGMENT,
    band_rms,
    load_controller_csv,
)
from px4_must_show import fly_one
from real_sitl import RealSITL, skip_reason

EARTH_R_M = 6371000.0


class Recorder:
    """Ground truth and estimate from the GCS link, in a thread: ``truth`` rows (t [s since boot], N, E, D
    [m about the first sample], vN, vE, vD [m/s], qx, qy, qz, qw); ``est`` rows (t, x, y, z, vx, vy, vz, qx, qy,
    qz, qw), NED, scalar-last (converted here from MAVLink's scalar-first)."""

    def __init__(self, url: str = "udpin:127.0.0.1:14550", rate_hz: float = 125.0):
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(url, source_system=250)
        self.rate_hz = rate_hz
        self.truth: list[list[float]] = []
        self.est: list[list[float]] = []
        self.est_rx: list[float] = []
        self._ref = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self, timeout_s: float = 60.0) -> None:
        hb = self.conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise RuntimeError("no HEARTBEAT on the GCS link")
        self._request()
        self._thread.start()

    def _request(self) -> None:
        for msg_id in (115, 331):
            self.conn.mav.command_long_send(self.conn.target_system, self.conn.target_component, 511, 0, msg_id,
                                            1e6 / self.rate_hz, 0, 0, 0, 0, 0)

    def _run(self) -> None:
        last_req = time.monotonic()
        while not self._stop.is_set():
            if time.monotonic() - last_req > 5.0:  # again now and then: a request made at boot can be lost
                self._request()
                last_req = time.monotonic()
            m = self.conn.recv_match(type=["HIL_STATE_QUATERNION", "ODOMETRY"], blocking=True, timeout=0.2)
            if m is None:
                continue
            rx = time.monotonic()
            if m.get_type() == "HIL_STATE_QUATERNION":
                if m.lat == 0 and m.lon == 0:  # nothing published yet (the stream copies empty topics)
                    continue
                lat, lon, alt = math.radians(m.lat * 1e-7), math.radians(m.lon * 1e-7), m.alt * 1e-3
                if self._ref is None:
                    self._ref = (lat, lon, alt)
                n = (lat - self._ref[0]) * EARTH_R_M
                e = (lon - self._ref[1]) * EARTH_R_M * math.cos(self._ref[0])
                self.truth.append([rx, n, e, -(alt - self._ref[2]), m.vx * 0.01, m.vy * 0.01,
                                   m.vz * 0.01, *from_mavlink_quat(m.attitude_quaternion)])
            else:
                self.est.append([m.time_usec * 1e-6, m.x, m.y, m.z, m.vx, m.vy, m.vz, *from_mavlink_quat(m.q)])
                self.est_rx.append(rx)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.conn.close()

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(truth, estimate), the truth's time column moved from the receive clock to the boot clock."""
        truth, est = np.array(self.truth), np.array(self.est)
        offset = float(np.median(est[:, 0] - np.array(self.est_rx)))
        truth[:, 0] += offset
        return truth, est


def _yaw(q: np.ndarray) -> np.ndarray:
    """Yaw [rad] of each row of q ([x, y, z, w], body -> NED)."""
    return np.array([quat_to_euler(np.ascontiguousarray(r))[2] for r in q])


def truth_lag_s(truth: np.ndarray, est: np.ndarray, t0: float, t1: float) -> float:
    """The shift [s] to add to the truth's times so that its velocity best matches the estimate's over [t0, t1]
    (least squares over -0.6..0.6 s in 2 ms steps).  On PX4 v1.15 SIH the truth arrived 0.35 s late."""
    tg = np.arange(t0, t1, 0.004)
    best = (np.inf, 0.0)
    for lag in np.arange(-0.6, 0.6, 0.002):
        err = sum(np.mean((np.interp(tg, truth[:, 0] + lag, truth[:, i]) - np.interp(tg, est[:, 0], est[:, i])) ** 2)
                  for i in (4, 5, 6))
        best = min(best, (float(err), float(lag)))
    return best[1]


def analyse(truth: np.ndarray, est: np.ndarray, t0: float, t1: float, ctrl: dict | None = None) -> dict:
    """Estimate error bands over [t0, t1] (boot time [s]) after aligning the truth (truth_lag_s over the whole
    recording), both series resampled on a common 125 Hz grid; band RMS with a Hann window, trend removed."""
    lag = truth_lag_s(truth, est, max(truth[0, 0], est[0, 0]) + 1.0, min(truth[-1, 0], est[-1, 0]) - 1.0)
    truth = truth.copy()
    truth[:, 0] += lag
    dt = 0.008
    tg = np.arange(t0, t1, dt)

    def on_grid(a):
        return np.array([np.interp(tg, a[:, 0], a[:, i]) for i in range(1, a.shape[1])]).T

    tr, es = on_grid(truth), on_grid(est)
    out: dict = {"window_s": [t0, t1], "truth_lag_s": lag, "bands_hz": BANDS_HZ}
    for name, sl in (("position_m", slice(0, 3)), ("velocity_m_s", slice(3, 6))):
        err = es[:, sl] - tr[:, sl]
        out[f"{name}_error_bands"] = {ax: band_rms(err[:, i], dt) for i, ax in enumerate("NED")}
    yaw_err = np.unwrap(_yaw(es[:, 6:10])) - np.unwrap(_yaw(tr[:, 6:10]))
    out["heading_error_bands_rad"] = band_rms(yaw_err, dt)
    if ctrl is not None:  # the app's tracking error as it saw it and as it was (ref - truth, origin aligned)
        ref = np.array([np.interp(tg, ctrl["t_state"], ctrl[f"p_ref_{a}"]) for a in "xyz"]).T
        e_est = es[:, 0:3] - ref
        e_true = (tr[:, 0:3] + (es[:, 0:3] - tr[:, 0:3]).mean(0)) - ref
        out["tracking_error_bands_estimate"] = {ax: band_rms(e_est[:, i], dt) for i, ax in enumerate("NED")}
        out["tracking_error_bands_truth"] = {ax: band_rms(e_true[:, i], dt) for i, ax in enumerate("NED")}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instance", type=int, default=3, help="PX4 instance (ports shift with it)")
    ap.add_argument("--out", required=True, help="folder for the run folder, groundtruth.npz, figures.json")
    ap.add_argument("--analyse", action="store_true", help="do not fly: analyse the recording already in --out")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if a.analyse:
        rec = np.load(out / "groundtruth.npz")
        return _report(out, rec["truth"], rec["est"], {})
    why = skip_reason("px4")
    if why:
        print(why, file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    with RealSITL("px4", instance=a.instance) as px4:
        rec = Recorder()
        rec.start()
        try:
            res = fly_one("sih_yaml", px4.url, out / "run")
        finally:
            rec.stop()
    truth, est = rec.arrays()
    np.savez(out / "groundtruth.npz", truth=truth, est=est)
    return _report(out, truth, est, {k: res.get(k) for k in ("rmse_last_half_m", "heading_error_p95_rad",
                                                              "mass_estimate")})


def _report(out: Path, truth: np.ndarray, est: np.ndarray, flight: dict) -> int:
    ctrl = load_controller_csv(out / "run" / "controller.csv")
    mis = ctrl["segment"] == MISSION_SEGMENT
    t0, t1 = float(ctrl["t_state"][mis][0]), float(ctrl["t_state"][mis][-1])
    fig = analyse(truth, est, t0, t1, {k: v[mis] for k, v in ctrl.items()})
    fig["flight"] = flight
    fig["samples"] = {"truth": len(truth), "estimate": len(est)}
    (out / "figures.json").write_text(json.dumps(fig, indent=1))
    print(json.dumps(fig, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
