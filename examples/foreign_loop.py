"""Fly our ASMC in someone else's simulation loop: a tiny rigid-body quadrotor integrated here, nothing of it
from offboard (docs/api.md walks through it).

Frames and units (the controller's conventions; a foreign simulator converts at its boundary):
  world NED [m], body FRD; quaternion q = [x, y, z, w] (scalar last) rotating body FRD -> NED;
  p, v: position [m] / velocity [m/s] in NED; w: body rates [rad/s] in FRD;
  thrust T [N] along body -z (up for a level vehicle), torque M [N m] in FRD.

The vehicle: 3.5 kg, inertia diag(0.045, 0.045, 0.045) kg m^2 -- the controller is told 3.0 kg and 0.039 kg m^2
and must find the truth inside its bounds.  The reference: take off from the ground to 2 m (smooth, 5 s),
then a 1.5 m circle at 0.5 rad/s.  The controller runs at 250 Hz with torque output, the body is integrated
with RK4 at 500 Hz (zero-order hold of the command between controller updates).

    python examples/foreign_loop.py [--duration 30] [--json]
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from offboard import api

G = 9.80665
MASS_TRUE = 3.5
INERTIA_TRUE = np.array([0.045, 0.045, 0.045])

CONTROLLER = {  # the controller section alone: what the controller is told, its limits and gains
    "type": "asmc",
    "output": "torque",
    "rate_hz": 250,
    "nominal": {"mass_kg": 3.0, "inertia_kg_m2": [0.039, 0.039, 0.039], "gravity_m_s2": G},
    "bounds": {"mass_kg": [2.0, 5.0], "inertia_kg_m2": [0.02, 0.08]},
    "limits": {"thrust_n": [0.0, 80.0], "tilt_max_deg": 35, "torque_max_nm": [3.0, 3.0, 1.0]},
    "gains": {"asmc": {"c": 3.0, "k_s": 30, "k_omega": 15, "k_q": 15, "k_beta": 20, "gamma": 2, "alpha": 4,
                       "s_max": 4.0, "coupling_max": 3.0}},
}


# ---------------------------------------------------------------------------------------------------------
# the foreign simulator: its own quaternion algebra and rigid body (plain numpy, independent of offboard)
# ---------------------------------------------------------------------------------------------------------
def qmul(a, b):
    """Hamilton product of scalar-last quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def rotation(q):
    """R(q): body FRD -> NED."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def derivative(x, thrust, torque):
    """x = [p(3), v(3), q(4), w(3)];  m v' = m g e3 - T R e3,  I w' = M - w x I w,  q' = q (x) [w, 0] / 2."""
    v, q, w = x[3:6], x[6:10], x[10:13]
    acc = np.array([0.0, 0.0, G]) - thrust / MASS_TRUE * rotation(q)[:, 2]
    wdot = (torque - np.cross(w, INERTIA_TRUE * w)) / INERTIA_TRUE
    qdot = 0.5 * qmul(q, np.array([w[0], w[1], w[2], 0.0]))
    return np.concatenate([v, acc, qdot, wdot])


def rk4(x, dt, thrust, torque):
    k1 = derivative(x, thrust, torque)
    k2 = derivative(x + 0.5 * dt * k1, thrust, torque)
    k3 = derivative(x + 0.5 * dt * k2, thrust, torque)
    k4 = derivative(x + dt * k3, thrust, torque)
    x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    x[6:10] /= np.linalg.norm(x[6:10])
    return x


def reference(t):
    """(p, v, a, j, s) NED at time t: a smooth climb to 2 m over 5 s, then a circle of 1.5 m at 0.5 rad/s."""
    h, T, r, om = 2.0, 5.0, 1.5, 0.5
    d = np.zeros((5, 3))
    tau = min(max(t / T, 0.0), 1.0)  # climb: a 7th-order smoothstep (zero velocity .. jerk at both ends)
    s = [35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7,
         (140 * tau**3 - 420 * tau**4 + 420 * tau**5 - 140 * tau**6) / T,
         (420 * tau**2 - 1680 * tau**3 + 2100 * tau**4 - 840 * tau**5) / T**2,
         (840 * tau - 5040 * tau**2 + 8400 * tau**3 - 4200 * tau**4) / T**3,
         (840 - 10080 * tau + 25200 * tau**2 - 16800 * tau**3) / T**4]
    for k in range(5):
        d[k, 2] = -h * s[k] if (0.0 < tau < 1.0 or k == 0) else 0.0
    if t > T:  # the circle, through the point above the origin
        tc = t - T  # the circle's angular rate ramps up linearly over 5 s (its acceleration steps at the ends)
        th = om * (tc * tc / 10.0 if tc < 5.0 else tc - 2.5)
        thd = om * (tc / 5.0 if tc < 5.0 else 1.0)
        thdd = om / 5.0 if tc < 5.0 else 0.0
        c, sn = math.cos(th), math.sin(th)
        d[0, 0], d[0, 1] = r * (c - 1.0), r * sn
        d[1, 0], d[1, 1] = -r * sn * thd, r * c * thd
        d[2, 0] = -r * (c * thd**2 + sn * thdd)
        d[2, 1] = r * (-sn * thd**2 + c * thdd)
        d[3, 0] = r * (sn * thd**3 - 3 * c * thd * thdd)
        d[3, 1] = r * (-c * thd**3 - 3 * sn * thd * thdd)
        d[4, 0] = r * (c * thd**4 + 6 * sn * thd**2 * thdd)
        d[4, 1] = r * (sn * thd**4 - 6 * c * thd**2 * thdd)
    return d


def fly(duration_s: float = 30.0) -> dict:
    """Run the loop; returns the tracking summary (errors [m], estimates [kg, kg m^2])."""
    ctl = api.make_controller(CONTROLLER)
    rate = CONTROLLER["rate_hz"]
    substeps = 2  # physics at 2 x the controller rate
    dt = 1.0 / (rate * substeps)
    x = np.zeros(13)
    x[9] = 1.0  # level, on the ground at the origin
    t = 0.0
    errors, times = [], []
    for k in range(int(round(duration_s * rate))):
        t = k / rate
        state = api.State.make(t=t, p=x[0:3], v=x[3:6], q=x[6:10], w=x[10:13])
        d = reference(t)
        cmd = ctl.update(t, state, api.Reference(d[0], d[1], d[2], d[3], d[4]))
        thrust, torque = cmd.thrust_n, cmd.torque
        for _ in range(substeps):
            x = rk4(x, dt, thrust, torque)
        errors.append(float(np.linalg.norm(x[0:3] - reference(t + 1.0 / rate)[0])))
        times.append(t + 1.0 / rate)
    e = np.array(errors)
    tt = np.array(times)
    late = tt > duration_s / 2
    return {"duration_s": duration_s, "max_error_m": float(e.max()),
            "max_error_second_half_m": float(e[late].max()),
            "rms_error_second_half_m": float(np.sqrt(np.mean(e[late] ** 2))),
            "final_error_m": float(e[-1]), "m_hat_kg": ctl.m_hat, "true_mass_kg": MASS_TRUE,
            "I_hat_kg_m2": [float(v) for v in ctl.I_hat], "true_inertia_kg_m2": INERTIA_TRUE.tolist(),
            "kernels": api._jit.active()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated time [s]")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    a = ap.parse_args(argv)
    res = fly(a.duration)
    if a.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"  {k:<26} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
