"""Write a flight log (dict of per-step arrays) as CSV with one column per component and units in the header."""

from __future__ import annotations

import csv

import numpy as np

UNITS = {
    "t": "s", "p": "m", "v": "m/s", "q": "", "w": "rad/s", "p_ref": "m", "yaw_ref": "rad", "e": "m",
    "S": "m/s", "X": "rad/s", "q_err": "", "q_d": "", "m_hat": "kg", "I_hat": "kg m^2", "d_hat": "N",
    "drag_hat": "N s/m", "v_bias": "m/s", "omega_d": "rad/s", "coupling": "rad/s", "heading_offset": "rad/s",
    "force_true_n": "N", "thrust_n": "N",
    "rates_cmd": "rad/s", "torque_nm": "N m", "flags": "", "F": "N", "t_plan": "s", "segment": "", "plan": "",
    "u_thrust": "", "state_age": "s", "latency": "s", "t_state": "s", "tx_seq": "", "t_clock": "s", "predict": "s",
}
COMPONENTS = {3: ("x", "y", "z"), 4: ("x", "y", "z", "w")}  # other widths: name_0 .. (ref_used: see runtime/loop.py)
FLAG_NAMES = ("thrust_sat", "tilt_sat", "rate_sat", "torque_sat")


def column_names(log: dict) -> list[str]:
    cols = []
    for name, arr in log.items():
        unit = UNITS.get(name, "")
        suffix = f" [{unit}]" if unit else ""
        if arr.ndim == 1:
            cols.append(name + suffix)
        elif name == "flags":
            cols.extend(FLAG_NAMES)
        else:
            comps = COMPONENTS.get(arr.shape[1], tuple(str(i) for i in range(arr.shape[1])))
            cols.extend(f"{name}_{c}{suffix}" for c in comps)
    return cols


def write_log_csv(path, log: dict) -> None:
    n = len(log["t"])
    blocks = [a.reshape(n, -1) if n else a.reshape(0, a.shape[1] if a.ndim > 1 else 1) for a in log.values()]
    data = np.hstack(blocks) if blocks else np.zeros((0, 0))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(column_names(log))
        for row in data:
            w.writerow([f"{x:.12g}" for x in row])  # 12 digits: us resolution of vehicle time past 1e5 s
