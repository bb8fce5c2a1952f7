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
from dataclasses import dataclass, replace

import numpy as np

from offboard.control.base import REC_FIELDS, REC_LEN, REC_RATES, REC_THRUST, REC_TORQUE, Controller
from offboard.control.registry import make_controller
from offboard.metrics import tracking_metrics, verdict
from offboard.scenario import Scenario
from offboard.state import VehicleState
from offboard.math.rotations import quat_to_euler, rot_bi
from offboard.trajectory import Shifted, join_section, make_trajectory, with_join
from sitl_mock.plant import SensorNoise, Wind, paper_disturbance
from sitl_mock.vehicle import SimVehicle

DIVERGENCE_M = 50.0  # |e| beyond this is a divergence, the run stops

STATE_FIELDS = {"p": slice(0, 3), "v": slice(3, 6), "q": slice(6, 10), "w": slice(10, 13)}
DIVERGENCE_CHECK_EVERY = 10  # steps


@dataclass
class SimResult:
    scenario: Scenario
    controller: str
    log: dict  # field -> array (n,) or (n, k), at the controller rate; true (not measured) vehicle state
    metrics: dict


def mission_home(sc: Scenario) -> np.ndarray:
    """Home (the take-off point) for a ``frame: home`` mission in the simulator: the ground below the initial
    position (the initial position itself on a vehicle without ground)."""
    home = np.array(sc.initial.p, dtype=float)
    if sc.vehicle.ground_z_m is not None:
        home[2] = sc.vehicle.ground_z_m
    return home


def mission_plan(sc: Scenario):
    """The flight plan of ``sc.mission_file`` from the initial state, as ``offboard fly`` plans it (climb /
    transfer to the mission's start, settle, the mission, brake, hover; offboard/runtime/plan.py), without the
    take-off (the simulation starts airborne) and without the return (the mission's own landing, if any, is
    the autopilot's: the plan stops where the final descent begins)."""
    from offboard.runtime.plan import build_plan

    mf = sc.mission_file
    traj, dur = mf.flown()
    home = mission_home(sc)
    if mf.frame == "home":
        traj = Shifted(traj, home)
    yaw0 = float(quat_to_euler(sc.initial.q)[2])
    return build_plan(traj, dur if dur is not None else sc.duration_s, sc.initial.p, yaw0, on_ground=False,
                      start=mf.start, join=mf.join, home=home, return_alt_m=None)


def with_mission(sc: Scenario, path, duration_s: float | None = None) -> Scenario:
    """``sc`` flying the mission file at ``path`` (offboard sim --mission); the duration is the plan's unless
    ``duration_s`` [s] is given."""
    sc = sc.with_mission(path)
    return replace(sc, duration_s=float(duration_s) if duration_s is not None else mission_plan(sc).duration)


def build_reference(sc: Scenario):
    """The mission's trajectory, joined smoothly from the initial state when its section asks for it (or the
    plan of a mission file, :func:`mission_plan`)."""
    if sc.mission_file is not None:
        return mission_plan(sc)
    tsec = sc.mission.section("trajectory")
    traj = make_trajectory(tsec)
    spec = join_section(tsec)
    if spec is not None:
        yaw0 = float(quat_to_euler(sc.initial.q)[2])
        traj = with_join(traj, sc.initial.p, yaw0, spec)
    return traj


def build_vehicle(sc: Scenario) -> SimVehicle:
    """The true vehicle with the scenario's disturbance, wind and sensor noise, all seeded by ``sc.seed``."""
    dist = paper_disturbance if sc.disturbance == "paper" else None
    if dist is not None and sc.disturbance_scale != 1.0:
        dist = dist.scaled(sc.disturbance_scale)
    wind = Wind(**sc.wind, seed=sc.seed) if sc.wind is not None else None
    noise = SensorNoise(**sc.sensor_noise, seed=sc.seed) if sc.sensor_noise is not None else None
    return SimVehicle(sc.vehicle, sc.initial, disturbance=dist, wind=wind, sensor_noise=noise, seed=sc.seed)


def build_controller(sc: Scenario, name: str | None = None) -> Controller:
    name = name or sc.controller
    return make_controller(name, sc.setup, sc.gains.get(name))


def force_metrics(log: dict, sc: Scenario) -> dict:
    """The force-disturbance and drag estimates against the truth, over the second half of the run: the mean
    of d_hat [N] (NED) beside the mean true external force (wind share of the drag + d(t)), the final drag
    estimate [N s/m] (world axes) beside the vehicle's drag (body axes)."""
    t = log["t"]
    if len(t) == 0:
        return {}
    half = t >= 0.5 * t[-1]
    return {
        "force_estimate_mean_n": [float(x) for x in np.mean(log["d_hat"][half], axis=0)],
        "true_force_mean_n": [float(x) for x in np.mean(log["force_true_n"][half], axis=0)],
        "drag_estimate_n_s_m": [float(x) for x in log["drag_hat"][-1]],
        "true_drag_n_s_m": list(sc.vehicle.drag_n_s_m),
    }


def simulate(sc: Scenario) -> SimResult:
    """Fly scenario `sc` (its controller, disturbance, duration) and return the log and the metrics.

    The log holds, at the controller rate, the TRUE vehicle state (p, v, q, w), the reference (p_ref, yaw_ref),
    the true error e = p - p_ref, the controller's record (S, X, q_err, q_d, F, m_hat, I_hat, d_hat, drag_hat,
    thrust_n, rates_cmd, saturation flags: offboard/control/base.py REC_FIELDS), the torque the vehicle actually
    applied (torque_nm) and the true external force d_hat estimates (force_true_n [N], NED: the wind's share of
    the drag plus d(t)).  The loop copies whole records (one row per step) and names the columns at the end:
    logging costs ~1 us per step.
    """
    wall0 = time.perf_counter()
    traj = build_reference(sc)
    vehicle = build_vehicle(sc)
    plant = vehicle.plant
    ctl = build_controller(sc)
    ctl.reset(vehicle.measured_state())
    dt = sc.setup.dt
    n = int(round(sc.duration_s / dt))
    torque_mode = sc.setup.output == "torque"
    tm = sc.thrust_model
    noisy = sc.sensor_noise is not None
    t_log = np.arange(n) * dt
    x_log = np.full((n, 13), np.nan)
    ref_log = np.full((n, 4), np.nan)
    rec_log = np.full((n, REC_LEN), np.nan)
    tq_log = np.full((n, 3), np.nan)
    # the true external force the ASMC's d_hat estimates: the wind's share of the drag, R D R^T w, plus d(t)
    dist = vehicle.plant.disturbance
    track_force = sc.wind is not None or dist is not None
    drag_b = np.asarray(sc.vehicle.drag_n_s_m, dtype=float)
    fx_log = np.zeros((n, 3))
    failure = None
    drop = sc.payload_drop
    k_drop = math.ceil(drop["time_s"] / dt - 1e-9) if drop is not None else -1  # the step the payload leaves at
    k = -1
    for k in range(n):
        t = k * dt
        xk = x_log[k]
        xk[:] = plant.state_vector
        true = VehicleState(t, xk[0:3], xk[3:6], xk[6:10], xk[10:13])
        meas = vehicle.measured_state() if noisy else true
        ref = traj.sample(t)
        cmd = ctl.update(t, meas, ref)
        rec = cmd.rec
        if torque_mode:
            vehicle.command_torque(rec[REC_THRUST], rec[REC_TORQUE])
        else:
            vehicle.command_rates(rec[REC_RATES], tm.to_normalized(rec[REC_THRUST]))
        rk = ref_log[k]
        rk[0:3] = ref.p
        rk[3] = ref.yaw
        rec_log[k] = rec[:REC_LEN]
        if k == k_drop:
            vehicle.set_mass(vehicle.mass_kg - drop["mass_kg"])
        if track_force:
            fk = fx_log[k]
            if sc.wind is not None:
                Rk = rot_bi(xk[6:10])
                fk[:] = Rk @ (drag_b * (Rk.T @ plant.wind.velocity()))
            if dist is not None:
                fk += dist(t)
        vehicle.advance(dt)
        tq_log[k] = plant.applied_torque_nm
        if not math.isfinite(rec[REC_THRUST]):
            failure = f"non-finite command at t = {t:.3f} s"
            break
        if k % DIVERGENCE_CHECK_EVERY == 0:
            e = xk[0:3] - rk[0:3]
            if not float(e @ e) <= DIVERGENCE_M**2:
                failure = f"diverged: |e| > {DIVERGENCE_M} m at t = {t:.3f} s"
                break
        if plant.crashed:
            failure = f"ground impact at t = {t:.3f} s"
            break
    k += 1
    log = {"t": t_log[:k]}
    for name, sl in STATE_FIELDS.items():
        log[name] = x_log[:k, sl]
    log["p_ref"] = ref_log[:k, 0:3]
    log["yaw_ref"] = ref_log[:k, 3]
    log["e"] = log["p"] - log["p_ref"]
    for name, sl in REC_FIELDS.items():
        log[name] = rec_log[:k, sl]
    log["torque_nm"] = tq_log[:k]
    log["force_true_n"] = fx_log[:k]
    err = np.linalg.norm(log["e"], axis=1)
    m = tracking_metrics(log["t"], err, log["thrust_n"], log["torque_nm"], sc.duration_s)
    if failure is not None:
        m["settling_time_s"] = None
        m["max_error_after_settle_m"] = None
        m["settling_time_by_band_s"] = dict.fromkeys(m["settling_time_by_band_s"])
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
        "true_mass_kg": vehicle.mass_kg,  # at the end (after a payload drop)
        "true_inertia_kg_m2": list(sc.vehicle.inertia_kg_m2),
        **force_metrics(log, sc),
        "saturation_fraction": {
            name: float(np.mean(log["flags"][:, i] > 0.5)) if k else 0.0
            for i, name in enumerate(("thrust", "tilt", "rate", "torque"))
        },
        "sim_time_s": float(k * dt),
        "wall_time_s": time.perf_counter() - wall0,
    }
    metrics["realtime_factor"] = metrics["sim_time_s"] / metrics["wall_time_s"] if metrics["wall_time_s"] else None
    metrics["targets_met"], metrics["result"] = verdict(metrics)
    return SimResult(sc, sc.controller, log, metrics)
