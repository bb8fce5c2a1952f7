#!/usr/bin/env python3
"""A scenario flown with and without the ASMC's force-disturbance and drag estimates, side by side.

    python tools/force_estimates.py --config tests/e2e/data/drag_side_force_circle.yaml [--steady-from 25]
    python tools/force_estimates.py --config configs/paper_windy.yaml

"without" is the same scenario with gamma_d = gamma_drag = 0 (the paper's law: d_hat = D_hat = 0).  Printed per
row: max and RMS |e| over the steady state (t >= --steady-from, default: the second half), the max error after
settling of the metrics, the mean error vector, the final estimates and the truth: the mean true external
force the sim reports (wind share of the drag + d(t)) and the vehicle's drag.  The first line is the
prediction of the law without estimates for a constant force: e = F / (c k_s).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from offboard.config import Section  # noqa: E402
from offboard.scenario import load_scenario  # noqa: E402
from offboard.sim import simulate  # noqa: E402


def without_estimates(sc):
    """The scenario with the ASMC's force and drag estimates off (gamma_d = gamma_drag = 0)."""
    sec = sc.gains.get("asmc")
    data = dict(sec.data) if sec is not None else {}
    data.update(gamma_d=0.0, gamma_drag=0.0)
    return replace(sc, gains={**sc.gains, "asmc": Section(data, sc.source, "controller.gains.asmc")})


def steady(res, t0):
    t, e = res.log["t"], res.log["e"]
    sel = t >= t0
    n = np.linalg.norm(e[sel], axis=1)
    return {"max": float(n.max()), "rms": float(np.sqrt(np.mean(n**2))), "mean": e[sel].mean(axis=0)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--config", required=True)
    ap.add_argument("--steady-from", type=float, default=None, help="start of the steady state [s]")
    a = ap.parse_args(argv)
    sc = load_scenario(a.config).with_overrides(controller="asmc")
    t0 = a.steady_from if a.steady_from is not None else 0.5 * sc.duration_s
    g = sc.gains.get("asmc")
    c = float(g.raw("c", 0.2)) if g is not None else 0.2
    k_s = float(g.raw("k_s", 10.0)) if g is not None else 10.0
    rows = []
    for label, s in (("with d_hat, D_hat", sc), ("without (gamma_d = gamma_drag = 0)", without_estimates(sc))):
        r = simulate(s)
        rows.append((label, r, steady(r, t0)))
    ftrue = np.array(rows[0][1].metrics["true_force_mean_n"])
    print(f"scenario {sc.name}: steady state t >= {t0:g} s of {sc.duration_s:g} s; c = {c:g} 1/s, k_s = {k_s:g} N s/m")
    print(f"mean true external force (wind share of the drag + d(t)): {np.round(ftrue, 3)} N; "
          f"vehicle drag (body axes) {list(sc.vehicle.drag_n_s_m)} N s/m")
    print(f"prediction without estimates for that force: |e| = |F| / (c k_s) = {np.linalg.norm(ftrue) / (c * k_s):.4f} m")
    for label, r, st in rows:
        m = r.metrics
        fe = np.array(m["force_estimate_mean_n"])
        rel = np.linalg.norm(fe[:2] - ftrue[:2]) / max(np.linalg.norm(ftrue[:2]), 1e-9)
        mae = m["max_error_after_settle_m"]
        print(f"{label:36s} steady max {st['max'] * 1000:7.2f} mm  rms {st['rms'] * 1000:7.2f} mm  "
              f"mean e {np.round(st['mean'], 4)} m  max after settling "
              f"{'—' if mae is None else f'{mae:.4f} m'}")
        print(f"{'':36s} d_hat mean {np.round(fe, 3)} N (horizontal {100 * rel:.0f} % from the truth)  "
              f"D_hat {np.round(m['drag_estimate_n_s_m'], 3)} N s/m  m_hat {m['mass_estimate']:.3f} kg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
