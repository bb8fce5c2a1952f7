"""A scenario file combines a true vehicle, a controller (told only nominal parameters), a mission and a
simulation setup.  See configs/paper.yaml for a commented example.

    name: paper
    vehicle: vehicles/paper_table1.yaml        # or an inline mapping (sitl_mock/params.py)
    controller: {type: asmc, output: torque, rate_hz: 1000, nominal: ..., bounds: ..., limits: ...,
                 gains: {asmc: {...}, smc: {...}, pid: {...}, backstepping: {...}, geometric: {...}}}
    thrust_model: {max_thrust_n: 100}           # needed for output: rates (N -> normalized at the boundary)
    mission: {trajectory: {type: paper, join: {time_s: 4}}}   # join: optional, see offboard/trajectory
             # optional: max_speed_m_s: 3, max_acc_m_s2: 2 -- the limits waypoint paths from mission files
             # (.plan, WPL) are planned within (offboard sim/fly --mission)
    initial_state: {position_m: [1, 3, 2], velocity_m_s: [0, 0, 0], attitude_xyzw: [0, 0, 0, 1],
                    body_rates_rad_s: [0, 0, 0]}
    sim: {duration_s: 20, disturbance: none, seed: 0,
          wind: {mean_m_s: [2, 0, 0], gust_std_m_s: [1, 1, 0.3], gust_time_constant_s: 2},      # optional
          sensor_noise: {position_std_m: 0.01, velocity_std_m_s: 0.02, attitude_std_rad: 0.002,  # optional
                         gyro_std_rad_s: 0.005, gyro_bias_rad_s: [0, 0, 0],
                         velocity_bias_m_s: [0, 0, 0]},
          disturbance_scale: 1.0,                     # optional: multiplies the paper's d(t)
          payload_drop: {time_s: 10, mass_kg: 0.5}}   # optional: the true mass drops by mass_kg at time_s
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from offboard.config import ConfigError, Section, load_yaml, resolve_include
from offboard.control.base import ControllerSetup, setup_from_section
from offboard.control.registry import CONTROLLERS, make_controller
from offboard.trajectory import join_section, make_trajectory
from offboard.control.thrust_model import ThrustModel, thrust_model_from_section
from offboard.state import VehicleState
from flightdata.airframe import VehicleParams, vehicle_from_section

DISTURBANCES = ("none", "paper")


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    vehicle: VehicleParams
    controller: str
    setup: ControllerSetup
    gains: dict  # controller name -> Section (or missing: defaults)
    thrust_model: ThrustModel | None
    mission: Section
    initial: VehicleState
    duration_s: float
    disturbance: str = "none"
    seed: int = 0
    wind: dict | None = None  # keyword arguments of sitl_mock.plant.Wind
    sensor_noise: dict | None = None  # keyword arguments of sitl_mock.plant.SensorNoise
    extra: dict = field(default_factory=dict)
    mission_limits: tuple = (3.0, 2.0)  # (max speed [m/s], max acceleration [m/s^2]) for planned waypoint paths
    mission_file: object = None  # offboard.mission.MissionFile flown instead of `mission` (offboard sim --mission)
    disturbance_scale: float = 1.0  # multiplies every amplitude of the paper's d(t)
    payload_drop: dict | None = None  # {"time_s", "mass_kg"}: the true mass drops by mass_kg at time_s

    def with_mission(self, path) -> "Scenario":
        """This scenario flying the mission file at ``path`` (any format offboard.mission reads), planned within
        ``mission_limits``; the duration becomes the plan's (see offboard/sim.py) unless set afterwards."""
        from offboard.mission import load_mission

        mf = load_mission(path, max_speed_m_s=self.mission_limits[0], max_acc_m_s2=self.mission_limits[1])
        return replace(self, mission_file=mf)

    def with_overrides(self, *, controller=None, disturbance=None, duration_s=None, seed=None) -> "Scenario":
        kw = {}
        if controller is not None:
            if controller not in CONTROLLERS:
                raise ConfigError(f"unknown controller {controller!r} (choose from: {', '.join(CONTROLLERS)})")
            kw["controller"] = controller
        if disturbance is not None:
            if disturbance not in DISTURBANCES:
                raise ConfigError(f"unknown disturbance {disturbance!r} (choose from: {', '.join(DISTURBANCES)})")
            kw["disturbance"] = disturbance
        if duration_s is not None:
            if not duration_s > 0:
                raise ConfigError(f"duration must be > 0 s, got {duration_s}")
            kw["duration_s"] = float(duration_s)
        if seed is not None:
            kw["seed"] = int(seed)
        return replace(self, **kw)


def _initial_state(sec: Section) -> VehicleState:
    sec.check_keys({"position_m", "velocity_m_s", "attitude_xyzw", "body_rates_rad_s"})
    q = np.array(sec.vector("attitude_xyzw", 4, [0.0, 0.0, 0.0, 1.0]))
    n = np.linalg.norm(q)
    if abs(n - 1.0) > 1e-6:
        raise sec.error("attitude_xyzw", f"must be a unit quaternion [x, y, z, w], |q| = {n:.6f}")
    return VehicleState.make(
        0.0,
        sec.vector("position_m", 3, [0.0, 0.0, 0.0]),
        sec.vector("velocity_m_s", 3, [0.0, 0.0, 0.0]),
        q / n,
        sec.vector("body_rates_rad_s", 3, [0.0, 0.0, 0.0]),
    )


def _wind(sec: Section) -> dict:
    sec.check_keys({"mean_m_s", "gust_std_m_s", "gust_time_constant_s"})
    return {"mean_m_s": tuple(sec.vector("mean_m_s", 3, [0.0] * 3)),
            "gust_std_m_s": tuple(sec.vector("gust_std_m_s", 3, [0.0] * 3)),
            "gust_time_constant_s": sec.positive("gust_time_constant_s", 2.0)}


def _sensor_noise(sec: Section) -> dict:
    sec.check_keys({"position_std_m", "velocity_std_m_s", "attitude_std_rad", "gyro_std_rad_s", "gyro_bias_rad_s",
                    "velocity_bias_m_s"})
    return {"position_std_m": sec.number("position_std_m", 0.0, lo=0.0),
            "velocity_std_m_s": sec.number("velocity_std_m_s", 0.0, lo=0.0),
            "attitude_std_rad": sec.number("attitude_std_rad", 0.0, lo=0.0),
            "gyro_std_rad_s": sec.number("gyro_std_rad_s", 0.0, lo=0.0),
            "gyro_bias_rad_s": tuple(sec.vector("gyro_bias_rad_s", 3, [0.0] * 3)),
            "velocity_bias_m_s": tuple(sec.vector("velocity_bias_m_s", 3, [0.0] * 3))}


def _payload_drop(sec: Section, mass_kg: float) -> dict:
    sec.check_keys({"time_s", "mass_kg"})
    out = {"time_s": sec.number("time_s", lo=0.0), "mass_kg": sec.positive("mass_kg")}
    if not out["mass_kg"] < mass_kg:
        raise sec.error("mass_kg", f"must be < the vehicle's mass ({mass_kg} kg), got {out['mass_kg']}")
    return out


def scenario_from_section(top: Section, base_dir: Path) -> Scenario:
    top.check_keys({"name", "description", "vehicle", "controller", "thrust_model", "mission", "initial_state",
                    "sim"})
    vsec = resolve_include(top, "vehicle", base_dir)
    vehicle = vehicle_from_section(vsec)
    csec = top.section("controller")
    setup = setup_from_section(csec)
    ctype = csec.string("type", "asmc", choices=tuple(CONTROLLERS))
    gsec = csec.section("gains", {})
    for k in gsec.keys():
        if k not in CONTROLLERS:
            raise gsec.error(str(k), f"unknown controller (choose from: {', '.join(CONTROLLERS)})")
    gains = {k: gsec.section(k, {}) for k in gsec.keys()}
    tm = None
    if top.has("thrust_model"):
        tm = thrust_model_from_section(top.section("thrust_model"), setup.nominal_mass_kg, setup.gravity_m_s2)
    if setup.output == "rates":
        if vehicle.rate_loop is None:
            raise csec.error("output", "'rates' needs a vehicle with a rate loop (vehicle.rate_loop)")
        if tm is None:
            raise top.error("thrust_model", "missing: output 'rates' sends normalized thrust, which needs a model")
    mission = top.section("mission")
    mission.check_keys({"trajectory", "max_speed_m_s", "max_acc_m_s2"})
    mission_limits = (mission.positive("max_speed_m_s", 3.0), mission.positive("max_acc_m_s2", 2.0))
    tsec = mission.section("trajectory")
    make_trajectory(tsec)  # validate now: a broken mission must fail before anything flies
    join_section(tsec)
    for name in set(gains) | {ctype}:
        make_controller(name, setup, gains.get(name))  # validates the gains (unknown keys, ranges)
    init = _initial_state(top.section("initial_state", {}))
    sim = top.section("sim", {})
    sim.check_keys({"duration_s", "disturbance", "seed", "wind", "sensor_noise", "disturbance_scale",
                    "payload_drop"})
    return Scenario(
        name=top.string("name", Path(top.source).stem),
        source=top.source,
        vehicle=vehicle,
        controller=ctype,
        setup=setup,
        gains=gains,
        thrust_model=tm,
        mission=mission,
        initial=init,
        duration_s=sim.positive("duration_s", 20.0),
        disturbance=sim.string("disturbance", "none", choices=DISTURBANCES),
        seed=int(sim.number("seed", 0)),
        wind=_wind(sim.section("wind")) if sim.has("wind") else None,
        sensor_noise=_sensor_noise(sim.section("sensor_noise")) if sim.has("sensor_noise") else None,
        mission_limits=mission_limits,
        disturbance_scale=sim.number("disturbance_scale", 1.0, lo=0.0),
        payload_drop=_payload_drop(sim.section("payload_drop"), vehicle.mass_kg) if sim.has("payload_drop") else None,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario YAML; any problem raises ConfigError naming the file and the field."""
    p = Path(path)
    return scenario_from_section(load_yaml(p), p.resolve().parent)
