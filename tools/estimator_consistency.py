"""What the autopilot's estimate looked like to the app in flight, from run folders' controller.csv: the figures
the mock's PX4 SIH estimator (``sitl_mock.estimator.EstimatorModel.px4_sih``) is fitted to, and the figures to
hold a mock flight against a real one.

    python tools/estimator_consistency.py RUN_DIR [RUN_DIR ...]

Over the mission segment, per run (one row each):

* ``d slow`` / ``d fast`` [m/s], per NED axis: d = dP/dt - v between consecutive new states, its 1 s moving mean
  (RMS) and what is left above it (RMS).  A real EKF's position and velocity disagree slowly; white noise on the
  position would show as a large ``d fast``.
* ``att 1 s`` [rad], about world N, E, D: how far the published attitude turns in 1 s beyond what the published
  body rates integrate to (RMS over 1 s windows); D is the heading wander.
* ``F std`` [N], per axis: the controller's force command's spread; the estimate's apparent accelerations (an
  error whose position and velocity move together) show here and nowhere else.
* ``e bands`` [m]: the tracking error's RMS over the last half of the mission in 0-0.3, 0.3-0.8, 0.8-2, 2-5 and
  > 5 Hz, per axis (Hann window, linear trend removed).
* ``rms`` [m], ``hdg p95`` [rad]: the run's metrics (rmse_last_half_m, heading_error_p95_rad).

No ground truth is needed: a real autopilot's estimate is all the app ever sees (tools/px4_groundtruth.py
records the real SIH's truth beside it).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from offboard.math.rotations import quat_conj, quat_mul, quat_normalize

MISSION_SEGMENT = 3  # the segment index of "mission" in controller.csv (climb, transfer, settle, mission, ...)
BANDS_HZ = ((0.0, 0.3), (0.3, 0.8), (0.8, 2.0), (2.0, 5.0), (5.0, 1e9))


def load_controller_csv(path: Path) -> dict[str, np.ndarray]:
    """controller.csv's numeric columns by name (units dropped from the header)."""
    with open(path) as f:
        r = csv.reader(f)
        head = [h.split(" [")[0] for h in next(r)]
        rows = list(r)
    cols = {}
    for i, h in enumerate(head):
        try:
            cols[h] = np.array([float(x[i]) if x[i] != "" else np.nan for x in rows])
        except ValueError:
            continue
    return cols


def band_rms(x: np.ndarray, dt: float) -> list[float]:
    n = len(x)
    k = np.arange(n)
    x = x - np.polyval(np.polyfit(k, x, 1), k)
    w = np.hanning(n)
    p = np.abs(np.fft.rfft(x * w)) ** 2 / (np.sum(w ** 2) * n)
    p[1:] *= 2.0
    f = np.fft.rfftfreq(n, dt)
    return [float(np.sqrt(p[(f >= lo) & (f < hi)].sum())) for lo, hi in BANDS_HZ]


def consistency(c: dict[str, np.ndarray]) -> dict:
    """The figures of the module docstring for one run's controller columns."""
    mis = c["segment"] == MISSION_SEGMENT
    ts = c["t_state"]
    new = np.r_[True, np.diff(ts) > 0] & mis  # ticks that saw a new state
    t = ts[new]
    dt = float(np.median(np.diff(t)))
    p = np.c_[c["p_x"], c["p_y"], c["p_z"]][new]
    v = np.c_[c["v_x"], c["v_y"], c["v_z"]][new]
    d = np.diff(p, axis=0) / np.diff(t)[:, None] - 0.5 * (v[1:] + v[:-1])
    n1 = max(1, round(1.0 / dt))
    slow = np.array([np.convolve(d[:, i], np.ones(n1) / n1, "valid") for i in range(3)]).T
    fast = d[n1 // 2:n1 // 2 + len(slow)] - slow
    q = np.ascontiguousarray(np.c_[c["q_x"], c["q_y"], c["q_z"], c["q_w"]][new].T)
    w = np.c_[c["w_x"], c["w_y"], c["w_z"]][new]
    att = []
    for s0 in range(0, len(t) - n1, max(1, n1 // 2)):
        qi = np.ascontiguousarray(q[:, s0])
        for j in range(s0, s0 + n1):  # integrate the published body rates from the window's first attitude
            rot = 0.5 * (w[j] + w[j + 1]) * (t[j + 1] - t[j])
            dq = np.r_[0.5 * rot, 1.0]
            qi = quat_normalize(quat_mul(qi, dq))
        e = quat_mul(q[:, s0 + n1], quat_conj(qi))  # published (x) integrated^-1: the leftover, world axes
        att.append(2.0 * np.sign(e[3]) * e[:3])
    tm = c["t"][mis]
    half = tm > tm[0] + 0.5 * (tm[-1] - tm[0])
    tu = np.linspace(tm[half][0], tm[half][-1], int(half.sum()))
    bands = {ax: band_rms(np.interp(tu, tm[half], c[f"e_{ax}"][mis][half]), float(tu[1] - tu[0])) for ax in "xyz"}
    force = np.c_[c["F_x"], c["F_y"], c["F_z"]][mis]
    return {"d_slow_m_s": np.sqrt(np.mean(slow ** 2, 0)).tolist(), "d_fast_m_s": np.sqrt(np.mean(fast ** 2, 0)).tolist(),
            "att_1s_rad": np.sqrt(np.mean(np.array(att) ** 2, 0)).tolist(), "force_std_n": force.std(0).tolist(),
            "tracking_error_bands_m": bands}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders (with controller.csv and metrics.json)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = ap.parse_args(argv)
    out = {}
    for run in a.runs:
        r = Path(run)
        fig = consistency(load_controller_csv(r / "controller.csv"))
        mpath = r / "metrics.json"
        m = json.loads(mpath.read_text()) if mpath.exists() else {}
        fig["rmse_last_half_m"] = m.get("rmse_last_half_m")
        fig["heading_error_p95_rad"] = m.get("heading_error_p95_rad")
        out[str(r)] = fig
    if a.json:
        print(json.dumps(out, indent=1))
        return 0

    def f3(xs, k=3):
        return "/".join(f"{x:.{k}f}" for x in xs)

    print(f"{'run':<34}{'d slow':>18}{'d fast':>18}{'att 1 s':>21}{'F std':>18}  e bands x | y | z"
          f"{'':>58}{'rms':>8}{'hdg p95':>9}")
    for run, f in out.items():
        b = f["tracking_error_bands_m"]
        bands = " | ".join(f3(b[ax], 4) for ax in "xyz")
        rms = "n/a" if f["rmse_last_half_m"] is None else f"{f['rmse_last_half_m']:.4f}"
        hdg = "n/a" if f["heading_error_p95_rad"] is None else f"{f['heading_error_p95_rad']:.3f}"
        print(f"{run[-34:]:<34}{f3(f['d_slow_m_s']):>18}{f3(f['d_fast_m_s']):>18}{f3(f['att_1s_rad'], 4):>21}"
              f"{f3(f['force_std_n']):>18}  {bands}  {rms:>8}{hdg:>9}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
