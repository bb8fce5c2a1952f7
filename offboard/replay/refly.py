"""``offboard replay LOG --refly``: fly a recorded flight's reference again on the bundled mock and compare the
two flights point by point.

What is flown again:

* an ``offboard fly`` run folder: the reference of its mission segment, exactly as the controller used it
  (position .. acceleration and yaw of every step, from controller.csv), in the same local NED frame;
* anyone's log: the reference the replay used (``--mission``, the logged POSITION_TARGET_LOCAL_NED /
  trajectory_setpoint, or the logged path) over the airborne part of the flight (more than 0.5 m above the
  first logged position). Its horizontal position is shifted so the first airborne point lies above the mock's
  home (a foreign log's local origin can be anywhere); the altitude is kept (both PX4's and ArduPilot's local
  origin is at the home altitude).

The reference is written as a MAVSDK ``offboard_from_csv`` file (``reference.csv`` in the refly folder, 50 Hz)
and flown by ``offboard fly --lockstep --mission reference.csv`` with the replay's controller and config:
take-off, run-up, the reference, landing. The comparison is over the reference's time: the refly's position at
each logged sample's mission time, against the logged position (same shift) and against the reference.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from pathlib import Path

import numpy as np

from offboard.config import ConfigError

CSV_HZ = 50.0
AIRBORNE_M = 0.5


def _mission_rows(run_dir: Path) -> tuple[np.ndarray, dict, np.ndarray]:
    """(mission time [s], controller.csv columns at those rows, the rows' mask) of a run folder's mission
    segment (the final plan's)."""
    from offboard.report.load import read_log_csv

    log = read_log_csv(run_dir / "controller.csv")
    m = json.loads((run_dir / "metrics.json").read_text())
    segs = (m.get("fly") or {}).get("plan") or []
    names = [s["segment"] for s in segs]
    if "mission" not in names:
        raise ConfigError(f"{run_dir}: the run has no mission segment to fly again")
    k = names.index("mission")
    plan_ids = np.unique(log["plan"][log["segment"] == k])
    if not len(plan_ids):
        raise ConfigError(f"{run_dir}: the run never reached its mission segment: nothing to fly again")
    sel = (log["segment"] == k) & (log["plan"] == plan_ids[-1])
    tau = log["t_plan"][sel] - float(segs[k]["start_s"])
    return tau, log, sel


def reference_samples(res) -> dict:
    """What to fly again (see the module docstring): ``tau`` mission time [s], ``p``, ``v``, ``a`` (n, 3) NED,
    ``yaw`` [rad], ``p_logged`` (n, 3) the logged position at each sample, ``shift`` (3,) added to all
    positions, ``source``."""
    run_dir = res.summary.get("run_dir")
    if run_dir:
        tau, log, sel = _mission_rows(Path(run_dir))
        ru = log["ref_used"][sel]
        return {"tau": tau, "p": ru[:, 0:3], "v": ru[:, 3:6], "a": ru[:, 6:9], "yaw": ru[:, 15],
                "p_logged": log["p"][sel], "shift": np.zeros(3),
                "source": f"the mission segment's reference ({Path(run_dir) / 'controller.csv'})"}
    lg = res.log
    t, p = lg["t"], lg["p"]
    air = np.flatnonzero(p[:, 2] < p[0, 2] - AIRBORNE_M)
    if len(air) < 3:
        raise ConfigError(f"{res.summary['log']}: the vehicle never rose {AIRBORNE_M} m above its first logged "
                          "position: no airborne part to fly again")
    i0, i1 = int(air[0]), int(air[-1]) + 1
    keep = np.concatenate([[True], np.diff(t[i0:i1]) > 1e-6])
    tt, pl = t[i0:i1][keep], p[i0:i1][keep]
    # the reference the replay followed, sampled exactly (its own derivatives, not differences of samples)
    refs = [res.reference.sample(float(x) - res.ref_t0) for x in tt]
    shift = np.array([-pl[0, 0], -pl[0, 1], 0.0])
    return {"tau": tt - tt[0], "p": np.array([r.p for r in refs]), "v": np.array([r.v for r in refs]),
            "a": np.array([r.a for r in refs]), "yaw": np.unwrap([r.yaw for r in refs]), "p_logged": pl,
            "shift": shift,
            "source": f"{res.summary['streams_used']['reference']}, airborne part "
                      f"({tt[0]:.2f}..{tt[-1]:.2f} s of the log), shifted by {shift[:2].round(3).tolist()} m"}


def write_reference_csv(path: Path, ref: dict) -> int:
    """The reference resampled at CSV_HZ in MAVSDK's offboard_from_csv layout (yaw in degrees); rows written."""
    tau = ref["tau"]
    grid = np.arange(0.0, float(tau[-1]) + 1e-9, 1.0 / CSV_HZ)
    cols = [np.interp(grid, tau, ref[k][:, i] + (ref["shift"][i] if k == "p" else 0.0))
            for k in ("p", "v", "a") for i in range(3)]
    yaw = np.degrees(np.interp(grid, tau, ref["yaw"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "yaw"])
        for k, tk in enumerate(grid):
            w.writerow([f"{tk:.4f}"] + [f"{c[k]:.6f}" for c in cols] + [f"{yaw[k]:.4f}"])
    return len(grid)


def _refly_positions(flight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mission time, position, reference position) of the refly's mission segment."""
    tau, log, sel = _mission_rows(flight.run_dir)
    return tau, log["p"][sel], log["p_ref"][sel]


def refly(res, *, run_dir=None, out=None) -> dict:
    """Fly ``res``'s reference again (see the module docstring) and compare; returns the summary's ``refly``."""
    from offboard.runtime.app import FlyOptions, fly

    ref = reference_samples(res)
    folder = Path(run_dir) if run_dir else Path("runs") / (time.strftime("%Y%m%d-%H%M%S") + "-refly")
    csv_path = folder / "reference.csv"
    rows = write_reference_csv(csv_path, ref)
    if out is not None:
        print(f"refly: {rows} reference points ({ref['tau'][-1]:.1f} s) from {ref['source']} -> {csv_path}; flying "
              "it on the bundled mock (lockstep)", file=out)
    flight = fly(FlyOptions(config=res.summary["config"], controller=res.summary["controller"],
                            mission=str(csv_path), lockstep=True, run_dir=str(folder / "flight"), plots=False,
                            progress=False), out=io.StringIO() if out is None else out)
    tau_r, p_r, pref_r = _refly_positions(flight)
    tau = ref["tau"]
    inside = (tau >= tau_r[0]) & (tau <= tau_r[-1])
    if inside.sum() < 2:
        raise ConfigError(f"refly: the flight in {flight.run_dir} ended before the reference "
                          f"({flight.metrics.get('failure') or flight.sequence.outcome})")
    p_at = np.column_stack([np.interp(tau[inside], tau_r, p_r[:, i]) for i in range(3)])
    p_log = ref["p_logged"][inside] + ref["shift"]
    p_ref = ref["p"][inside] + ref["shift"]
    d = np.linalg.norm(p_at - p_log, axis=1)
    e_log = np.linalg.norm(p_log - p_ref, axis=1)
    e_refly = np.linalg.norm(p_r - pref_r, axis=1)
    flown = float(tau_r[-1] - tau_r[0])
    return {
        "outcome": flight.sequence.outcome,
        "ok": flight.ok,
        "run_dir": str(flight.run_dir),
        "reference_csv": str(csv_path),
        "reference": ref["source"],
        "shift_m": [float(x) for x in ref["shift"]],
        "points": int(inside.sum()),
        "reference_duration_s": float(tau[-1]),
        "flown_s": flown,
        "position_rms_diff_m": float(np.sqrt(np.mean(d ** 2))),
        "position_max_diff_m": float(np.max(d)),
        "logged_error_rms_m": float(np.sqrt(np.mean(e_log ** 2))),
        "refly_error_rms_m": float(np.sqrt(np.mean(e_refly ** 2))) if len(e_refly) else math.nan,
    }


__all__ = ["refly", "reference_samples", "write_reference_csv"]
