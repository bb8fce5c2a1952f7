"""Vehicle parameters (the *true* airframe the mock simulates), read from YAML with units in the key names.

Example (configs/vehicles/paper_airframe.yaml)::

    name: paper_airframe
    mass_kg: 3.5
    inertia_kg_m2: [0.045, 0.045, 0.045]   # diagonal, body FRD
    gravity_m_s2: 9.8
    drag_n_s_m: [0.15, 0.15, 0.25]          # linear drag, body axes, on air-relative velocity
    angular_drag_n_m_s_rad: [0, 0, 0]        # optional: rotational damping [N m per rad/s], body axes
    ground_z_m: 5.0                          # NED z of flat ground (null: no ground)
    physics_hz: 1000
    motors:                                  # null: the paper's ideal plant (thrust, torque applied exactly)
      arm_length_m: 0.30
      max_thrust_n: 25.0                     # per motor, at full signal
      time_constant_s: 0.03                  # first-order thrust lag
      yaw_moment_coeff_m: 0.016              # rotor reaction torque [N m] per newton of thrust
      curve_factor: 0.35                     # true motor curve: thrust/max = f s^2 + (1-f) s, s = signal 0..1
    rate_loop:                               # emulated PX4 mc_rate_control (null with motors: null)
      rate_hz: 400
      ...                                    # tuned_inertia_kg_m2: the airframe the tune was made on (optional)
    cog_offset_m: [0.01, 0, 0]               # optional: centre of gravity from the rotors' centre, body FRD
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from flightdata.config import ConfigError, Section, load_yaml


@dataclass(frozen=True)
class MotorParams:
    """Four identical rotors in PX4's quad-X layout (see sitl_mock/mixer.py for numbering and spin)."""

    arm_length_m: float
    max_thrust_n: float
    time_constant_s: float
    yaw_moment_coeff_m: float
    curve_factor: float = 0.0
    efficiency: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  # 1 = healthy; fault injection


@dataclass(frozen=True)
class RateLoopParams:
    """PX4 mc_rate_control parameters (names in comments), normalized-torque units as in PX4.

    The normalized torque u in [-1, 1] is turned into newton-metres as ``u * I_axis * ang_accel_per_unit``:
    PX4's default gains are thereby scaled by the vehicle's inertia so that every airframe gets the closed-loop
    rate response PX4's defaults give their reference airframe (docs/mock.md).
    """

    rate_hz: float = 400.0  # IMU_GYRO_RATEMAX
    p: tuple[float, float, float] = (0.15, 0.15, 0.2)  # MC_ROLLRATE_P, MC_PITCHRATE_P, MC_YAWRATE_P
    i: tuple[float, float, float] = (0.2, 0.2, 0.1)  # MC_*RATE_I
    d: tuple[float, float, float] = (0.003, 0.003, 0.0)  # MC_*RATE_D
    ff: tuple[float, float, float] = (0.0, 0.0, 0.0)  # MC_*RATE_FF
    k: tuple[float, float, float] = (1.0, 1.0, 1.0)  # MC_*RATE_K
    int_lim: tuple[float, float, float] = (0.3, 0.3, 0.3)  # MC_RR_INT_LIM, MC_PR_INT_LIM, MC_YR_INT_LIM
    # angular acceleration [rad/s^2] of one unit of normalized torque; with PX4's default gains this gives a
    # ~17 rad/s crossover (24 rad/s closed-loop -3 dB) on roll/pitch and ~8 rad/s on yaw, on any inertia
    # (derivation in sitl_mock/rate_control.py)
    ang_accel_per_unit_rad_s2: tuple[float, float, float] = (120.0, 120.0, 40.0)
    dgyro_cutoff_hz: float = 20.0  # IMU_DGYRO_CUTOFF (D-term low-pass)
    gyro_cutoff_hz: float = 30.0  # IMU_GYRO_CUTOFF (low-pass on the rate the loop controls; 0 = off)
    thr_mdl_fac: float = 0.0  # THR_MDL_FAC: the curve PX4 *believes*; the truth is motors.curve_factor
    # the inertia the tune was made on: a unit of normalized torque is tuned_inertia * ang_accel_per_unit N m, a
    # fixed torque, so a heavier airframe (payload) responds slower, as on PX4; None: the vehicle's own inertia
    tuned_inertia_kg_m2: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class VehicleParams:
    """The true vehicle simulated by the plant."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    gravity_m_s2: float = 9.80665
    drag_n_s_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ground_z_m: float | None = None
    physics_hz: float = 1000.0
    motors: MotorParams | None = None
    rate_loop: RateLoopParams | None = None
    cog_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # centre of gravity from the rotors' centre, FRD
    angular_drag_n_m_s_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)  # rotational damping, body axes
    # what the autopilot's estimator publishes on this vehicle (keyword arguments of the mock's EstimatorModel,
    # e.g. the real SIH's EKF2 noise); None: the mock's default
    estimator: dict | None = None

    @property
    def ideal(self) -> bool:
        """The paper's plant: thrust and torque act exactly and instantly, without limits."""
        return self.motors is None

    @property
    def max_total_thrust_n(self) -> float:
        return float("inf") if self.motors is None else 4.0 * self.motors.max_thrust_n

    def with_changes(self, **kw) -> "VehicleParams":
        return replace(self, **kw)


def _tuple3(sec: Section, key: str, default, positive=False):
    return tuple(sec.vector(key, 3, default, positive=positive))


def _nonneg3(sec: Section, key: str) -> list[float]:
    v = sec.vector(key, 3, [0.0, 0.0, 0.0])
    for i, x in enumerate(v):
        if x < 0.0:
            raise sec.error(f"{key}[{i}]", f"must be >= 0, got {x}")
    return v


ESTIMATOR_KEYS = ("rate_hz", "delay_s", "pos_walk_m", "pos_walk_tau_s", "vel_noise_m_s",
                  "vel_walk_tau_s", "coupled_walk_tau_s", "att_noise_rad", "att_walk_tau_s")
#: the estimator's rate and time constants: > 0 (the rest >= 0)
ESTIMATOR_POSITIVE_KEYS = ("rate_hz", "pos_walk_tau_s", "vel_walk_tau_s", "coupled_walk_tau_s", "att_walk_tau_s")
#: per-axis estimator values: a list of 3 or one number for every axis
ESTIMATOR_VECTOR_KEYS = ("pos_noise_m", "vel_walk_m_s", "coupled_walk_m", "att_walk_rad", "gyro_noise_rad_s")


def _estimator(sec: Section) -> dict:
    """The vehicle's estimator output model (sitl_mock/estimator.py), every value >= 0 (time constants > 0)."""
    sec.check_keys(set(ESTIMATOR_KEYS) | set(ESTIMATOR_VECTOR_KEYS))
    out: dict = {}
    for k in ESTIMATOR_KEYS:
        if sec.has(k):
            out[k] = sec.positive(k) if k in ESTIMATOR_POSITIVE_KEYS else sec.number(k, lo=0.0)
    for k in ESTIMATOR_VECTOR_KEYS:
        if sec.has(k):
            out[k] = tuple(_nonneg3(sec, k))
    return out


def vehicle_from_section(sec: Section) -> VehicleParams:
    sec.check_keys(
        {"name", "mass_kg", "inertia_kg_m2", "gravity_m_s2", "drag_n_s_m", "ground_z_m", "physics_hz",
         "motors", "rate_loop", "description", "cog_offset_m", "angular_drag_n_m_s_rad", "estimator"}
    )
    motors = None
    if sec.has("motors"):
        m = sec.section("motors")
        m.check_keys({"arm_length_m", "max_thrust_n", "time_constant_s", "yaw_moment_coeff_m", "curve_factor",
                      "efficiency"})
        eff = tuple(m.vector("efficiency", 4, [1.0] * 4))
        for i, e in enumerate(eff):
            if not 0.0 <= e <= 1.0:
                raise m.error(f"efficiency[{i}]", f"must be in [0, 1], got {e}")
        motors = MotorParams(
            arm_length_m=m.positive("arm_length_m"),
            max_thrust_n=m.positive("max_thrust_n"),
            time_constant_s=m.number("time_constant_s", lo=0.0),
            yaw_moment_coeff_m=m.number("yaw_moment_coeff_m", lo=0.0),
            curve_factor=m.number("curve_factor", 0.0, lo=0.0, hi=1.0),
            efficiency=eff,  # type: ignore[arg-type]
        )
    rate = None
    if sec.has("rate_loop"):
        if motors is None:
            raise sec.error("rate_loop", "needs motors (the rate loop's torque goes through the mixer)")
        r = sec.section("rate_loop")
        r.check_keys({"rate_hz", "p", "i", "d", "ff", "k", "int_lim", "ang_accel_per_unit_rad_s2",
                      "dgyro_cutoff_hz", "gyro_cutoff_hz", "thr_mdl_fac", "tuned_inertia_kg_m2"})
        dflt = RateLoopParams()
        rate = RateLoopParams(
            rate_hz=r.number("rate_hz", dflt.rate_hz, lo=50.0, hi=8000.0),
            p=_tuple3(r, "p", list(dflt.p)),
            i=_tuple3(r, "i", list(dflt.i)),
            d=_tuple3(r, "d", list(dflt.d)),
            ff=_tuple3(r, "ff", list(dflt.ff)),
            k=_tuple3(r, "k", list(dflt.k)),
            int_lim=_tuple3(r, "int_lim", list(dflt.int_lim)),
            ang_accel_per_unit_rad_s2=_tuple3(r, "ang_accel_per_unit_rad_s2",
                                              list(dflt.ang_accel_per_unit_rad_s2), positive=True),
            dgyro_cutoff_hz=r.number("dgyro_cutoff_hz", dflt.dgyro_cutoff_hz, lo=0.0),
            gyro_cutoff_hz=r.number("gyro_cutoff_hz", dflt.gyro_cutoff_hz, lo=0.0),
            thr_mdl_fac=r.number("thr_mdl_fac", dflt.thr_mdl_fac, lo=0.0, hi=1.0),
            tuned_inertia_kg_m2=(_tuple3(r, "tuned_inertia_kg_m2", None, positive=True)
                                 if r.has("tuned_inertia_kg_m2") else None),
        )
    ground = sec.raw("ground_z_m", None)
    return VehicleParams(
        name=sec.string("name", "vehicle"),
        mass_kg=sec.positive("mass_kg"),
        inertia_kg_m2=_tuple3(sec, "inertia_kg_m2", None, positive=True),  # type: ignore[arg-type]
        gravity_m_s2=sec.positive("gravity_m_s2", 9.80665),
        drag_n_s_m=_tuple3(sec, "drag_n_s_m", [0.0, 0.0, 0.0]),  # type: ignore[arg-type]
        ground_z_m=None if ground is None else sec.number("ground_z_m"),
        physics_hz=sec.number("physics_hz", 1000.0, lo=100.0, hi=100000.0),
        motors=motors,
        rate_loop=rate,
        cog_offset_m=_tuple3(sec, "cog_offset_m", [0.0, 0.0, 0.0]),  # type: ignore[arg-type]
        angular_drag_n_m_s_rad=tuple(_nonneg3(sec, "angular_drag_n_m_s_rad")),  # type: ignore[arg-type]
        estimator=_estimator(sec.section("estimator")) if sec.has("estimator") else None,
    )


def load_vehicle(path: str | Path) -> VehicleParams:
    """Read a vehicle YAML file (raises ConfigError naming the field on any problem)."""
    return vehicle_from_section(load_yaml(path))


__all__ = ["MotorParams", "RateLoopParams", "VehicleParams", "load_vehicle", "vehicle_from_section", "ConfigError"]
