"""SimVehicle: the PX4 body-rate path, the torque path, fault injection, determinism and cost."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from offboard.math.rotations import quat_from_euler
from offboard.state import VehicleState
from sitl_mock.params import load_vehicle
from sitl_mock.plant import SensorNoise, Wind, paper_disturbance
from sitl_mock.thrust_curve import collective_thrust_n
from sitl_mock.vehicle import SimVehicle

AIRFRAME_FILE = load_vehicle("configs/vehicles/paper_airframe.yaml")  # ground at z = 0 (the local origin)
# these tests start at the origin in free flight 5 m above the ground (before the local frame was put on the
# ground, the file had the ground there): same flights, same assertions
AIRFRAME = AIRFRAME_FILE.with_changes(ground_z_m=5.0)
TABLE1 = load_vehicle("configs/vehicles/paper_table1.yaml")


def test_paper_airframe_config():
    p = AIRFRAME_FILE
    assert p.mass_kg == 3.5 and p.inertia_kg_m2 == (0.045,) * 3 and p.ground_z_m == 0.0
    assert p.motors.max_thrust_n * 4 == 100.0 and p.motors.arm_length_m == 0.30
    assert p.motors.curve_factor == p.rate_loop.thr_mdl_fac == 0.35
    assert p.rate_loop.rate_hz == 400 and p.physics_hz == 1000
    # able to fly the aggressive trajectory: 60 N peak and 55 deg tilt with margin for attitude control
    assert p.max_total_thrust_n > 60.0 / 0.8
    assert 60.0 * np.cos(np.radians(55.0)) == pytest.approx(p.mass_kg * p.gravity_m_s2, rel=0.01)


def test_hover_throttle_holds_altitude():
    v = SimVehicle(AIRFRAME, VehicleState.make(p=(0.0, 0.0, 0.0)))
    h = v.hover_throttle()
    assert h == pytest.approx(3.5 * 9.8 / 100.0)  # matched THR_MDL_FAC: linear in newtons
    assert float(collective_thrust_n(h, 0.35, 0.35, 25.0)) == pytest.approx(3.5 * 9.8)
    for _ in range(1250):  # 5 s of offboard setpoints at 250 Hz
        v.command_rates([0.0, 0.0, 0.0], h)
        v.advance(0.004)
    s = v.true_state()
    assert v.t == pytest.approx(5.0)
    assert abs(s.p[2]) < 0.03 and np.linalg.norm(s.p[:2]) < 0.03
    assert not v.crashed and not v.on_ground


def test_hover_throttle_follows_the_curves():
    mismatched = AIRFRAME.with_changes(rate_loop=dataclasses.replace(AIRFRAME.rate_loop, thr_mdl_fac=0.0))
    v = SimVehicle(mismatched, VehicleState.make())
    h = v.hover_throttle()
    assert h > 0.343  # PX4 believes linear; the true curve gives less at mid signal, so it needs more
    v.command_rates([0.0, 0.0, 0.0], h)
    v.advance(2.0)
    assert abs(v.true_state().p[2]) < 0.01


def test_commanded_roll_rate_is_produced():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    h = v.hover_throttle()
    for _ in range(150):  # 0.6 s
        v.command_rates([0.5, 0.0, -0.3], h)
        v.advance(0.004)
    w = v.true_state().w
    assert w[0] == pytest.approx(0.5, rel=0.1) and abs(w[1]) < 0.01
    # yaw is a slower loop (8 rad/s): close, not there yet
    assert w[2] == pytest.approx(-0.3, rel=0.25)


def test_payload_drop_changes_the_required_throttle():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    h_full = v.hover_throttle()
    v.set_mass(2.5)  # drop 1 kg
    h_light = v.hover_throttle()
    assert h_light == pytest.approx(h_full * 2.5 / 3.5)
    v.command_rates([0.0, 0.0, 0.0], h_full)
    v.advance(1.0)
    assert v.true_state().v[2] < -2.0  # climbs at the old throttle (1 kg * g / 2.5 kg = 3.9 m/s^2)
    v2 = SimVehicle(AIRFRAME, VehicleState.make())
    v2.set_mass(2.5)
    v2.command_rates([0.0, 0.0, 0.0], h_light)
    v2.advance(0.5)  # (the motors spin down from the old hover thrust over ~0.1 s: a small upward kick)
    vz = v2.true_state().v[2]
    v2.advance(0.5)
    assert abs(v2.true_state().v[2] - vz) < 0.01  # then ~no vertical acceleration (drag on 0.1 m/s: 0.005)


def test_motor_loss_needs_more_throttle_and_upsets_attitude():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    h = v.hover_throttle()
    v.set_motor_efficiency([1.0, 1.0, 1.0, 0.5])
    assert v.hover_throttle() == pytest.approx(h * 4.0 / 3.5)
    v.command_torque(3.5 * 9.8, [0.0, 0.0, 0.0])  # open loop, no rate loop
    v.advance(0.3)
    assert np.linalg.norm(v.true_state().w) > 0.5


def test_torque_path_on_the_ideal_plant_is_exact():
    v = SimVehicle(TABLE1, VehicleState.make())
    v.command_torque(3.5 * 9.8, [0.009, -0.0045, 0.0])
    v.advance(1.0)
    s = v.true_state()
    np.testing.assert_allclose(s.w, [0.2, -0.1, 0.0], atol=1e-9)  # omega_dot = tau / I
    with pytest.raises(ValueError):
        v.command_rates([0.0, 0.0, 0.0], 0.5)
    with pytest.raises(ValueError):
        v.hover_throttle()


def test_torque_path_with_motors_goes_through_the_mixer():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    v.command_torque(40.0, [0.5, -0.3, 0.1])
    v.advance(0.3)  # 10 motor time constants
    assert v.plant.applied_thrust_n == pytest.approx(40.0, rel=1e-4)
    np.testing.assert_allclose(v.plant.applied_torque_nm, [0.5, -0.3, 0.1], rtol=1e-4)
    v.command_torque(200.0, [0.0, 0.0, 0.0])  # beyond the motors: clipped
    np.testing.assert_allclose(v.motor_command_n, 25.0)
    assert v.last_allocation().thrust_n == pytest.approx(100.0)


def test_advance_is_deterministic_and_independent_of_chunking():
    def make():
        return SimVehicle(AIRFRAME, VehicleState.make(), disturbance=paper_disturbance,
                          wind=Wind((1.0, 0.5, 0.0), (0.5, 0.5, 0.2), 1.0, seed=11),
                          sensor_noise=SensorNoise(0.01, 0.01, 0.001, 0.005, (0.001, 0.0, 0.0)), seed=5)

    a, b = make(), make()
    h = a.hover_throttle()
    a.command_rates([0.1, 0.0, 0.0], h)
    b.command_rates([0.1, 0.0, 0.0], h)
    a.advance(1.0)
    for _ in range(400):
        b.advance(0.0025)  # not a whole number of physics steps: the remainder carries over
    sa, sb = a.true_state(), b.true_state()
    assert sa.t == pytest.approx(sb.t)
    np.testing.assert_array_equal(sa.p, sb.p)
    np.testing.assert_array_equal(sa.w, sb.w)
    np.testing.assert_array_equal(a.measured_state().p, b.measured_state().p)
    c = SimVehicle(AIRFRAME, VehicleState.make(), disturbance=paper_disturbance,
                   wind=Wind((1.0, 0.5, 0.0), (0.5, 0.5, 0.2), 1.0, seed=11),
                   sensor_noise=SensorNoise(0.01, 0.01, 0.001, 0.005, (0.001, 0.0, 0.0)), seed=6)
    c.command_rates([0.1, 0.0, 0.0], h)
    c.advance(1.0)
    assert not np.array_equal(c.true_state().w, sa.w)  # another seed, another gyro noise sequence


def test_measured_state_is_noisy_true_state_is_not():
    v = SimVehicle(AIRFRAME, VehicleState.make(p=(1.0, 2.0, 3.0)), sensor_noise=SensorNoise(0.05, seed=1))
    assert v.true_state().p.tolist() == [1.0, 2.0, 3.0]
    assert np.linalg.norm(v.measured_state().p - [1.0, 2.0, 3.0]) > 1e-4
    assert SimVehicle(AIRFRAME, VehicleState.make()).measured_state().p.tolist() == [0.0, 0.0, 0.0]


def test_crash_detection():
    v = SimVehicle(AIRFRAME, VehicleState.make())
    v.command_rates([0.0, 0.0, 0.0], 0.0)  # motors off 5 m above the ground
    v.advance(2.0)
    assert v.on_ground and v.crashed and v.plant.last_impact_speed_m_s > 9.0
    # a slow descent is a landing, and the integrator stays frozen on the ground
    v = SimVehicle(AIRFRAME, VehicleState.make(p=(0.0, 0.0, 4.0)))
    h = v.hover_throttle()
    v.command_rates([0.0, 0.0, 0.0], h * 0.97)
    v.advance(3.0)
    assert v.on_ground and not v.crashed and 0.0 < v.plant.last_impact_speed_m_s < 2.0
    frozen = v.rate_controller.integrator.copy()
    v.command_rates([1.0, 0.0, 0.0], 0.05)
    v.advance(0.2)
    np.testing.assert_array_equal(v.rate_controller.integrator, frozen)
    # upside down close to the ground
    v = SimVehicle(AIRFRAME, VehicleState.make(p=(0.0, 0.0, 4.8), q=quat_from_euler(np.radians(120.0), 0, 0)))
    v.advance(0.01)
    assert v.crashed


# The cost of command_rates + advance is measured by tools/bench/mock.py (physics_realtime_factor), not
# asserted here: a wall-clock bound failed on a loaded machine (521 us against 80 us) with nothing wrong.
