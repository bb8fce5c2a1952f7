"""In-process closed loop: a controller flying the bundled plant, no MAVLink.

The loop is the same data path as a real flight minus the sockets: the vehicle's (measured) state goes to
``Controller.update`` at the controller's rate; its Command goes to the vehicle either as thrust + torque
(where we own the rate loop, the paper's study) or, like over MAVLink, as body rates + normalized thrust
through the explicit thrust model into the emulated PX4 rate loop.  Everything is seeded: the same scenario
gives the same flight bit for bit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from offboard.control.base import Controller
from offboard.control.registry import make_controller
from offboard.metrics import tracking_metrics
from offboard.scenario import Scenario
from offboard.math.rotations import quat_to_euler
from offboard.trajectory import join_section, make_trajectory, with_join
from sitl_mock.plant import paper_disturbance
from sitl_mock.vehicle import SimVehicle

DIVERGENCE_M = 50.0  # |e| beyond this is a divergence, the run stops

LOG_FIELDS = {  # name -> width
    "t": 1, "p": 3, "v": 3, "q": 4, "w": 3, "p_ref": 3, "yaw_ref": 1, "e": 3, "S": 3, "X": 3, "q_err": 4,
    "q_d": 4, "m_hat": 1, "I_hat": 3, "thrust_n": 1, "rates_cmd": 3, "torque_nm": 3, "flags": 4,
}


@dataclass
class SimResult:
    scenario: Scenario
    controller: str
    log: dict  # field -> array (n,) or (n, k), at the controller rate; true (not measured) vehicle state
    metrics: dict


def build_reference(sc: Scenario):
    """The mission's trajectory, joined smoothly from the initial state when its section asks for it."""
    tsec = sc.mission.section("trajectory")
    traj = make_trajectory(tsec)
    spec = join_section(tsec)
    if spec is not None:
        yaw0 = float(quat_to_euler(sc.initial.q)[2])
        traj = with_join(traj, sc.initial.p, yaw0, spec)
    return traj


def build_vehicle(sc: Scenario) -> SimVehicle:
    dist = paper_disturbance if sc.disturbance == "paper" else None
    kw = {}
    if sc.wind is not None:
        from sitl_mock.plant import wind_from_section

        kw["wind"] = wind_from_section(sc.wind, seed=sc.seed)
    if sc.sensor_noise is not None:
        from sitl_mock.plant import sensor_noise_from_section

        kw["sensor_noise"] = sensor_noise_from_section(sc.sensor_noise, seed=sc.seed)
    return SimVehicle(sc.vehicle, sc.initial, disturbance=dist, seed=sc.seed, **kw)


def build_controller(sc: Scenario, name: str | None = None) -> Controller:
    name = name or sc.controller
    return make_controller(name, sc.setup, sc.gains.get(name))


def simulate(sc: Scenario) -> SimResult:
    """Fly scenario `sc` (its controller, disturbance, duration) and return the log and the metrics."""
    wall0 = time.perf_counter()
    traj = build_reference(sc)
    vehicle = build_vehicle(sc)
    ctl = build_controller(sc)
    ctl.reset(vehicle.measured_state())
    dt = sc.setup.dt
    n = int(round(sc.duration_s / dt))
    torque_mode = sc.setup.output == "torque"
    tm = sc.thrust_model
    log = {k: np.full((n, w) if w > 1 else n, np.nan) for k, w in LOG_FIELDS.items()}
    failure = None
    noisy = sc.sensor_noise is not None
    k = 0
    for k in range(n):
        t = k * dt
        true = vehicle.true_state()
        meas = vehicle.measured_state() if noisy else true
        ref = traj.sample(t)
        cmd = ctl.update(t, meas, ref)
        if torque_mode:
            vehicle.command_torque(cmd.thrust_n, cmd.torque)
        else:
            vehicle.command_rates(cmd.rates, tm.to_normalized(cmd.thrust_n))
        d = cmd.diag
        log["t"][k] = t
        log["p"][k] = true.p
        log["v"][k] = true.v
        log["q"][k] = true.q
        log["w"][k] = true.w
        log["p_ref"][k] = ref.p
        log["yaw_ref"][k] = ref.yaw
        log["e"][k] = true.p - ref.p
        log["S"][k] = d.S
        log["X"][k] = d.X
        log["q_err"][k] = d.q_err
        log["q_d"][k] = cmd.q_d
        log["m_hat"][k] = d.m_hat
        log["I_hat"][k] = d.I_hat
        log["thrust_n"][k] = cmd.thrust_n
        if cmd.rates is not None:
            log["rates_cmd"][k] = cmd.rates
        log["flags"][k] = (d.thrust_sat, d.tilt_sat, d.rate_sat, d.torque_sat)
        vehicle.advance(dt)
        log["torque_nm"][k] = vehicle.plant.applied_torque_nm
        if not math.isfinite(cmd.thrust_n + float(log["e"][k].sum()) + float(true.q.sum())):
            failure = f"non-finite state or command at t = {t:.3f} s"
            break
        if float(log["e"][k] @ log["e"][k]) > DIVERGENCE_M**2:
            failure = f"diverged: |e| > {DIVERGENCE_M} m at t = {t:.3f} s"
            break
        if vehicle.crashed:
            failure = f"ground impact at t = {t:.3f} s"
            break
    else:
        k = n
    if failure is not None:
        k += 1
    log = {name: arr[:k] for name, arr in log.items()}
    err = np.linalg.norm(log["e"], axis=1)
    m = tracking_metrics(log["t"], err, log["thrust_n"], log["torque_nm"], sc.duration_s)
    if failure is not None:
        m["settling_time_s"] = None
        m["max_error_after_settle_m"] = None
    metrics = {
        "ok": failure is None,
        "failure": failure,
        "scenario": sc.name,
        "controller": sc.controller,
        "output": sc.setup.output,
        "disturbance": sc.disturbance,
        **m,
        "mass_estimate": float(log["m_hat"][-1]) if k else None,
        "inertia_estimate": [float(x) for x in log["I_hat"][-1]] if k else None,
        "true_mass_kg": sc.vehicle.mass_kg,
        "true_inertia_kg_m2": list(sc.vehicle.inertia_kg_m2),
        "saturation_fraction": {
            name: float(np.mean(log["flags"][:, i] > 0.5)) if k else 0.0
            for i, name in enumerate(("thrust", "tilt", "rate", "torque"))
        },
        "sim_time_s": float(k * dt),
        "wall_time_s": time.perf_counter() - wall0,
    }
    metrics["realtime_factor"] = metrics["sim_time_s"] / metrics["wall_time_s"] if metrics["wall_time_s"] else None
    return SimResult(sc, sc.controller, log, metrics)
