#!/usr/bin/env python3
"""Benchmark of the control core against RotorPy, side by side in one process.

    python tools/bench/core.py [--json] [--repeat N]

Measures (after JIT warm-up, best of --repeat timing runs):
  controller_update_us      our ASMC ``update(t, state, ref)`` (paper config, torque output)
  rotorpy_se3_update_us     RotorPy ``SE3Control.update(t, state, flat)`` (its Crazyflie parameters)
  plant_step_us             our ideal-plant RK4 step (``Plant.step``, 1 ms)
  rotorpy_step_us           RotorPy ``Multirotor.step`` (1 ms; it integrates with scipy's solve_ivp)
  vehicle_advance_us        our motor + PX4-rate-loop vehicle advancing one 4 ms control period (4 steps)
  closed_loop_realtime_factor   simulated / wall seconds of `offboard sim --config configs/paper.yaml`
                                (20 s, 1 kHz controller and plant, metrics and full log included)
  realistic_realtime_factor     the same for configs/paper_realistic.yaml (250 Hz rates, 1 kHz plant)
  controller_kernel_floor_us, plant_kernel_floor_us, closed_loop_floor_realtime_factor
                                the same kernels called from a compiled loop: what is left without Python
and the ratios ours / RotorPy's.  RotorPy is an optional extra: ``pip install -e '.[bench]'``; without it the
RotorPy fields are null.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import timeit
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def best_us(fn, number: int, repeat: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def bench_ours(repeat: int) -> dict:
    from offboard.scenario import load_scenario
    from offboard.sim import build_controller, simulate
    from offboard.state import VehicleState
    from offboard.trajectory.paper import PaperTrajectory
    from sitl_mock.params import load_vehicle
    from sitl_mock.plant import Plant
    from sitl_mock.vehicle import SimVehicle

    sc = load_scenario(ROOT / "configs/paper.yaml")
    ctl = build_controller(sc)
    st = VehicleState.make(p=(1.0, 3.0, 2.0), v=(0.1, -0.2, 0.0), w=(0.01, 0.02, 0.0))
    ref = PaperTrajectory().sample(0.3)
    ctl.update(0.3, st, ref)
    out = {"controller_update_us": best_us(lambda: ctl.update(0.3, st, ref), 5000, repeat)}

    plant = Plant(sc.vehicle, st)
    tq = np.array([0.01, -0.02, 0.0])
    plant.step(1e-3, thrust_n=34.3, torque_nm=tq)
    out["plant_step_us"] = best_us(lambda: plant.step(1e-3, thrust_n=34.3, torque_nm=tq), 5000, repeat)

    veh = SimVehicle(load_vehicle(ROOT / "configs/vehicles/paper_airframe.yaml"), VehicleState.make(p=(0, 0, -2)))
    u = veh.hover_throttle()
    rates = np.zeros(3)

    def adv():
        veh.command_rates(rates, u)
        veh.advance(0.004)

    adv()
    out["vehicle_advance_us"] = best_us(adv, 2000, repeat)

    for key, cfg in (("closed_loop_realtime_factor", "paper.yaml"), ("realistic_realtime_factor",
                                                                     "paper_realistic.yaml")):
        s = load_scenario(ROOT / "configs" / cfg)
        simulate(s.with_overrides(duration_s=0.2))  # warm-up (JIT cache load)
        best = 0.0
        for _ in range(max(1, repeat // 2)):
            t0 = time.perf_counter()
            r = simulate(s)
            wall = time.perf_counter() - t0
            best = max(best, r.metrics["sim_time_s"] / wall)
        out[key] = best
    return out


def bench_floors(repeat: int) -> dict:
    """The compiled floor: the same kernels called from a compiled loop (no Python, no dispatch, no objects)."""
    from numba import njit

    from offboard.control.asmc import _asmc_kernel
    from offboard.scenario import load_scenario
    from offboard.sim import build_controller
    from offboard.state import VehicleState
    from offboard.trajectory.paper import PaperTrajectory
    from sitl_mock.plant import Plant, plant_step_kernel

    sc = load_scenario(ROOT / "configs/paper.yaml")
    ctl = build_controller(sc)
    st = VehicleState.make(p=(1.0, 3.0, 2.0), v=(0.1, -0.2, 0.0), w=(0.01, 0.02, 0.0))
    ref = PaperTrajectory().sample(0.3)

    @njit
    def ctl_loop(n, p, v, q, w, rd, est, par, lim, w_off):
        acc = 0.0
        for _ in range(n):
            e = est.copy()
            acc += _asmc_kernel(p, v, q, w, rd, 0.0, 0.0, 0.0, e, par, lim, w_off)[0]
        return acc

    plant = Plant(sc.vehicle, st)
    plant.step(1e-3, thrust_n=34.3, torque_nm=np.zeros(3))
    u = plant._u.copy()

    @njit
    def plant_loop(n, x, aux, pc, u, dterms, dsamp, ws, wnoise, work):
        for _ in range(n):
            plant_step_kernel(x, aux, pc, u, dterms, dsamp, False, ws, wnoise, 1e-3, work)
        return x[0]

    args_c = (st.p, st.v, st.q, st.w, ref.d, ctl._est, ctl._par, ctl._lim, np.zeros(3))
    args_p = (plant._x.copy(), plant._aux.copy(), plant._pc, u, plant._dterms, plant._dsamp, plant._ws,
              np.zeros((1, 3)), plant._work)
    ctl_loop(10, *args_c)
    plant_loop(10, *args_p)
    n = 20000
    c = min(timeit.repeat(lambda: ctl_loop(n, *args_c), number=1, repeat=repeat)) / n * 1e6
    p = min(timeit.repeat(lambda: plant_loop(n, *args_p), number=1, repeat=repeat)) / n * 1e6
    return {"controller_kernel_floor_us": c, "plant_kernel_floor_us": p,
            "closed_loop_floor_realtime_factor": 1e3 / (c + p)}


def bench_rotorpy(repeat: int) -> dict:
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return {"rotorpy_se3_update_us": None, "rotorpy_step_us": None, "rotorpy_version": None}
    import importlib.metadata as md

    ctl = SE3Control(quad_params)
    veh = Multirotor(quad_params)
    state = {"x": np.array([0.1, -0.2, 0.0]), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
    flat = {"x": np.zeros(3), "x_dot": np.zeros(3), "x_ddot": np.zeros(3), "x_dddot": np.zeros(3),
            "x_ddddot": np.zeros(3), "yaw": 0.0, "yaw_dot": 0.0, "yaw_ddot": 0.0}
    cmd = ctl.update(0.0, state, flat)
    return {
        "rotorpy_se3_update_us": best_us(lambda: ctl.update(0.0, state, flat), 2000, repeat),
        "rotorpy_step_us": best_us(lambda: veh.step(state, cmd, 1e-3), 200, repeat),
        "rotorpy_version": md.version("rotorpy"),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeat", type=int, default=5, help="timing repetitions (best is kept)")
    args = ap.parse_args(argv)
    res = {**bench_ours(args.repeat), **bench_floors(args.repeat), **bench_rotorpy(args.repeat)}
    if res["rotorpy_se3_update_us"]:
        res["controller_update_ratio"] = res["controller_update_us"] / res["rotorpy_se3_update_us"]
        res["plant_step_ratio"] = res["plant_step_us"] / res["rotorpy_step_us"]
    res["machine"] = {"python": platform.python_version(), "processor": platform.machine(),
                      "numpy": np.__version__}
    if args.json:
        print(json.dumps(res, sort_keys=True))
        return 0
    rows = [
        ("controller update (ASMC)", res["controller_update_us"], res["rotorpy_se3_update_us"], "RotorPy SE3Control.update"),
        ("plant step (RK4, 1 ms)", res["plant_step_us"], res["rotorpy_step_us"], "RotorPy Multirotor.step"),
    ]
    for name, ours, theirs, tname in rows:
        ratio = f"{ours / theirs:.3f}x ({theirs / ours:.0f} times faster)" if theirs else "n/a (rotorpy not installed)"
        th = f"{theirs:.1f} us" if theirs else "n/a"
        print(f"{name:28s} {ours:8.2f} us   vs {tname}: {th}   ratio {ratio}")
    print(f"{'vehicle advance (4 ms)':28s} {res['vehicle_advance_us']:8.2f} us   (4 RK4 steps + PX4 rate loop + motors)")
    print(f"closed loop, paper.yaml (1 kHz):          {res['closed_loop_realtime_factor']:.0f}x real time")
    print(f"compiled floor: ASMC kernel {res['controller_kernel_floor_us']:.2f} us + plant kernel "
          f"{res['plant_kernel_floor_us']:.2f} us per 1 ms step = {res['closed_loop_floor_realtime_factor']:.0f}x real time")
    print(f"closed loop, paper_realistic.yaml (250 Hz): {res['realistic_realtime_factor']:.0f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
