#!/usr/bin/env python3
"""The figures of one `offboard fly` run folder that docs/setup.md reports, from its metrics.json and
controller.csv:

    python tools/run_figures.py runs/20261217-123456 [more run folders ...] [--json]

tracking (RMS over the last half, max after settling, as metrics.json has them), heading error p95 over the
mission segment [rad], the share of mission steps with a body-rate limit active, m_hat, and the estimator's
consistency: RMS over the flight of d(position)/dt - velocity on 0.5 s windows [m/s] per NED axis, from the
states the autopilot sent (0 for a perfect estimate; a controller that trusts the velocity settles at
e ~ -(velocity error) / c).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np


def _table(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    cols = {name: i for i, name in enumerate(rows[0])}
    return cols, np.array(rows[1:], dtype=float)


def figures(run: Path) -> dict:
    m = json.loads((run / "metrics.json").read_text())
    cols, a = _table(run / "controller.csv")

    def col(name):
        return a[:, cols[name]]

    names = [s["segment"] for s in m["fly"]["plan"]]
    sel = col("segment") == names.index("mission") if "mission" in names else np.zeros(len(a), bool)
    q = a[:, [cols["q_x"], cols["q_y"], cols["q_z"], cols["q_w"]]]
    yaw = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    he = np.abs(np.angle(np.exp(1j * (yaw - col("yaw_ref [rad]")))))
    ts = col("t_state [s]")
    new = np.r_[True, np.diff(ts) > 0]
    t, p, v = ts[new], a[new][:, [cols["p_x [m]"], cols["p_y [m]"], cols["p_z [m]"]]], \
        a[new][:, [cols["v_x [m/s]"], cols["v_y [m/s]"], cols["v_z [m/s]"]]]
    consistency = None
    if len(t) > 10 and t[-1] > t[0]:
        k = max(1, int(round(0.5 * len(t) / (t[-1] - t[0]))))
        dpdt = (p[k:] - p[:-k]) / (t[k:] - t[:-k])[:, None]
        consistency = [round(float(x), 3) for x in np.sqrt(np.mean((dpdt - 0.5 * (v[k:] + v[:-k])) ** 2, axis=0))]
    return {
        "run": str(run), "ok": m["ok"], "scenario": m["scenario"], "mission": m["mission"],
        "rmse_last_half_m": m["rmse_last_half_m"], "max_error_after_settle_m": m["max_error_after_settle_m"],
        "settling_time_s": m["settling_time_s"],
        "heading_error_p95_rad": float(np.percentile(he[sel], 95)) if sel.any() else None,
        "rate_limit_fraction": float(np.mean(col("rate_sat")[sel] > 0.5)) if sel.any() else None,
        "mass_estimate_kg": m["mass_estimate"],
        "estimate_consistency_m_s": consistency,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    for r in a.runs:
        f = figures(Path(r))
        if a.json:
            print(json.dumps(f))
            continue

        def fmt(x, nd=3):
            return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"

        print(f"{f['run']}: {'ok' if f['ok'] else 'FAILED'} {f['scenario']} / {f['mission']}: RMS last half "
              f"{fmt(f['rmse_last_half_m'])} m, max after settling {fmt(f['max_error_after_settle_m'])} m "
              f"(settled {fmt(f['settling_time_s'], 1)} s), heading p95 {fmt(f['heading_error_p95_rad'])} rad, "
              f"rate limit {100 * (f['rate_limit_fraction'] or 0):.1f} %, m_hat {fmt(f['mass_estimate_kg'])} kg, "
              f"estimate consistency {f['estimate_consistency_m_s']} m/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
