"""The rigid-body plant: physics checks (free fall, hover, conservation, RK4 order, ground, drag, motors)."""

from __future__ import annotations


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.math.rotations import quat_from_euler, rot_bi
from offboard.state import VehicleState
from sitl_mock.params import MotorParams, VehicleParams, load_vehicle
from sitl_mock.plant import Plant, SensorNoise, SinusoidalDisturbance, Wind, paper_disturbance

G = 9.8
IDEAL = VehicleParams("ideal", 3.5, (0.045, 0.045, 0.045), G)
ASYM = VehicleParams("asym", 1.2, (0.02, 0.031, 0.047), G)
MOTORS = MotorParams(arm_length_m=0.3, max_thrust_n=25.0, time_constant_s=0.03, yaw_moment_coeff_m=0.016,
                     curve_factor=0.35)


def run(plant, seconds, dt=0.001, **cmd):
    for _ in range(int(round(seconds / dt))):
        plant.step(dt, **cmd)
    return plant.state


def test_free_fall_accelerates_at_g():
    pl = Plant(IDEAL, VehicleState.make(), )
    s = run(pl, 1.0, thrust_n=0.0, torque_nm=np.zeros(3))
    assert s.v == pytest.approx([0.0, 0.0, G], abs=1e-9)
    assert s.p == pytest.approx([0.0, 0.0, 0.5 * G], abs=1e-9)
    assert pl.acceleration == pytest.approx([0.0, 0.0, G], abs=1e-9)
    assert pl.t == pytest.approx(1.0)


def test_hover_thrust_holds_position_and_tilted_thrust_accelerates_sideways():
    pl = Plant(IDEAL, VehicleState.make(p=(1, 2, -3)))
    s = run(pl, 5.0, thrust_n=3.5 * G, torque_nm=np.zeros(3))
    assert s.p == pytest.approx([1, 2, -3], abs=1e-9) and s.v == pytest.approx([0, 0, 0], abs=1e-9)
    assert pl.applied_thrust_n == pytest.approx(3.5 * G)
    # rolled right by 30 deg with T = m g / cos: no vertical acceleration, g tan(30) to the right (east)
    q = quat_from_euler(np.radians(30.0), 0.0, 0.0)
    pl = Plant(IDEAL, VehicleState.make(q=q))
    run(pl, 0.1, thrust_n=3.5 * G / np.cos(np.radians(30.0)), torque_nm=np.zeros(3))
    assert pl.acceleration == pytest.approx([0.0, G * np.tan(np.radians(30.0)), 0.0], abs=1e-9)


def test_torque_free_rigid_body_conserves_energy_and_angular_momentum():
    w0 = np.array([1.0, -2.0, 3.0])  # tumbling about all axes of an asymmetric body
    pl = Plant(ASYM, VehicleState.make(w=w0, q=quat_from_euler(0.3, -0.2, 1.0)))
    inertia = np.array(ASYM.inertia_kg_m2)

    def invariants(s):
        return 0.5 * np.sum(inertia * s.w**2), rot_bi(s.q) @ (inertia * s.w)

    e0, l0 = invariants(pl.state)
    norms = []
    for _ in range(10_000):  # 10 s at 1 kHz
        pl.step(0.001, thrust_n=0.0, torque_nm=np.zeros(3))
        norms.append(np.linalg.norm(pl.state.q))
    e1, l1 = invariants(pl.state)
    assert abs(e1 - e0) / e0 < 1e-8
    assert np.linalg.norm(l1 - l0) / np.linalg.norm(l0) < 1e-8
    assert np.max(np.abs(np.array(norms) - 1.0)) < 1e-14
    assert np.linalg.norm(pl.state.w - w0) > 0.1  # it really tumbled (not a trivial spin)


@given(st.lists(st.floats(-5, 5), min_size=3, max_size=3), st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       st.floats(0.0, 80.0), st.sampled_from([0.0005, 0.002, 0.01]))
@settings(max_examples=50, deadline=None)
def test_quaternion_stays_unit(w, tau, thrust, dt):
    pl = Plant(ASYM, VehicleState.make(w=w))
    for _ in range(200):
        pl.step(dt, thrust_n=thrust, torque_nm=np.array(tau))
        q = pl.state.q
        assert abs(np.linalg.norm(q) - 1.0) < 1e-14


def _final_state(params, dt, seconds, cmd, disturbance=None):
    pl = Plant(params, VehicleState.make(w=(0.8, -0.5, 1.1), v=(1.0, 0.0, -0.5)), disturbance=disturbance,
               motor_thrust_n=[3.0, 4.0, 5.0, 6.0] if params.motors else None)
    for _ in range(int(round(seconds / dt))):
        pl.step(dt, **cmd)
    s = pl.state
    return np.concatenate([s.p, s.v, s.q, s.w, pl.motor_thrust_n])


@pytest.mark.parametrize("with_motors", [False, True])
def test_rk4_converges_with_order_four(with_motors):
    dist = SinusoidalDisturbance([(0, 2.0, 3.0, 0.1), (2, 1.0, 5.0, 0.0)], offset_n=(0.0, 0.5, 0.0))
    params = ASYM.with_changes(drag_n_s_m=(0.3, 0.4, 0.5))
    if with_motors:
        params = params.with_changes(motors=MOTORS)
        cmd = {"motor_cmd_n": np.array([6.0, 2.0, 5.0, 3.0])}
    else:
        cmd = {"thrust_n": 10.0, "torque_nm": np.array([0.02, -0.03, 0.01])}
    dts = [0.008, 0.004, 0.002, 0.001]
    xs = [_final_state(params, dt, 0.8, cmd, dist) for dt in dts]
    diffs = [np.linalg.norm(xs[i] - xs[i + 1]) for i in range(len(xs) - 1)]
    orders = [np.log2(diffs[i] / diffs[i + 1]) for i in range(len(diffs) - 1)]
    assert all(3.6 < o < 4.4 for o in orders), orders


def test_ground_stops_a_dropped_vehicle_and_reports_impact():
    params = IDEAL.with_changes(ground_z_m=5.0)
    pl = Plant(params, VehicleState.make(p=(0, 0, 0)))
    assert not pl.on_ground
    run(pl, 2.0, thrust_n=0.0, torque_nm=np.zeros(3))
    s = pl.state
    assert s.p[2] == pytest.approx(5.0) and s.v[2] == 0.0
    assert pl.on_ground and pl.touchdowns == 1
    assert pl.last_impact_speed_m_s == pytest.approx(np.sqrt(2 * G * 5.0), abs=0.02)
    assert pl.crashed  # ~9.9 m/s > 2 m/s
    # a gentle touchdown is not a crash; horizontal velocity and rates are damped while on the ground
    pl = Plant(params, VehicleState.make(p=(0, 0, 4.95), v=(2.0, 0, 0), w=(0, 0, 1.0)))
    run(pl, 1.0, thrust_n=0.0, torque_nm=np.zeros(3))
    assert pl.on_ground and not pl.crashed
    assert pl.last_impact_speed_m_s == pytest.approx(np.sqrt(2 * G * 0.05), abs=0.02)
    assert np.linalg.norm(pl.state.v) < 1e-3 and np.linalg.norm(pl.state.w) < 1e-3
    # and it takes off again with thrust above its weight
    run(pl, 0.5, thrust_n=2.0 * 3.5 * G)
    assert not pl.on_ground and pl.state.p[2] < 4.0


def test_tipped_over_near_ground_is_a_crash():
    params = IDEAL.with_changes(ground_z_m=5.0)
    pl = Plant(params, VehicleState.make(p=(0, 0, 5.0), q=quat_from_euler(np.radians(100.0), 0, 0)))
    run(pl, 0.01, thrust_n=0.0, torque_nm=np.zeros(3))
    assert pl.crashed and pl.on_ground


def test_drag_terminal_velocity_and_wind():
    params = VehicleParams("drag", 1.0, (0.01, 0.01, 0.01), G, drag_n_s_m=(0.5, 0.5, 2.0))
    pl = Plant(params, VehicleState.make())
    run(pl, 12.0, thrust_n=0.0, torque_nm=np.zeros(3))  # time constant m/c = 0.5 s
    assert pl.state.v[2] == pytest.approx(G * 1.0 / 2.0, rel=1e-6)
    # drag acts on the air-relative velocity: a hovering vehicle drifts with a steady wind
    pl = Plant(params, VehicleState.make(), wind=Wind(mean_m_s=(3.0, -1.0, 0.0)))
    run(pl, 20.0, thrust_n=G, torque_nm=np.zeros(3))  # time constant m/c = 2 s
    assert pl.state.v == pytest.approx([3.0, -1.0, 0.0], abs=1e-3)
    # body axes: drag along body z is the strong one even when the body is rolled 90 deg
    q = quat_from_euler(np.pi / 2, 0.0, 0.0)  # body z now points east
    pl = Plant(params, VehicleState.make(q=q, v=(0.0, 1.0, 0.0)))
    pl.step(0.001, thrust_n=0.0, torque_nm=np.zeros(3))
    assert pl.acceleration[1] == pytest.approx(-2.0 * 1.0, rel=1e-2)


def test_disturbance_force_moves_the_vehicle_as_f_over_m():
    force = np.array([1.0, -0.7, 0.35])
    pl = Plant(IDEAL, VehicleState.make(), disturbance=SinusoidalDisturbance.constant(force))
    s = run(pl, 2.0, thrust_n=3.5 * G, torque_nm=np.zeros(3))
    np.testing.assert_allclose(s.p, 0.5 * force / 3.5 * 4.0, atol=1e-9)
    # the paper's disturbance, and a plain callable gives the very same trajectory as the in-kernel sinusoid
    np.testing.assert_allclose(paper_disturbance(0.0), [0.0, 0.5, 0.3], atol=1e-15)
    np.testing.assert_allclose(paper_disturbance(2.0), [0.5 * np.sin(1.0), 0.5 * np.cos(1.0), 0.3], atol=1e-15)

    def as_function(t):
        return np.array([0.5 * np.sin(0.5 * t), 0.5 * np.cos(0.5 * t), 0.3])

    a = Plant(IDEAL, VehicleState.make(), disturbance=paper_disturbance)
    b = Plant(IDEAL, VehicleState.make(), disturbance=as_function)
    sa = run(a, 3.0, thrust_n=3.5 * G, torque_nm=np.zeros(3))
    sb = run(b, 3.0, thrust_n=3.5 * G, torque_nm=np.zeros(3))
    np.testing.assert_allclose(sa.p, sb.p, atol=1e-12)
    # and it matches the closed form of x'' = 0.5 sin(0.5 t) / m: x = (t - 2 sin(0.5 t)) / m
    assert sa.p[0] == pytest.approx((3.0 - 2.0 * np.sin(1.5)) / 3.5, abs=1e-9)


def test_motor_lag_time_constant_from_a_step():
    params = IDEAL.with_changes(motors=MOTORS)
    pl = Plant(params, VehicleState.make(), motor_thrust_n=np.zeros(4))
    t, f = [0.0], [0.0]
    for _ in range(150):
        pl.step(0.0005, motor_cmd_n=np.full(4, 10.0))
        t.append(pl.t)
        f.append(pl.motor_thrust_n[0])
    f = np.array(f) / 10.0
    tau = np.interp(1.0 - np.exp(-1.0), f, t)
    assert tau == pytest.approx(MOTORS.time_constant_s, rel=1e-3)
    assert pl.applied_thrust_n == pytest.approx(4 * 10.0 * f[-1])
    # commands are clipped to the motor's range and scaled by its efficiency
    pl = Plant(params.with_changes(motors=MotorParams(0.3, 25.0, 0.0, 0.016, efficiency=(1, 1, 1, 0.5))),
               VehicleState.make())
    pl.step(0.001, motor_cmd_n=[40.0, -3.0, 10.0, 10.0])
    np.testing.assert_allclose(pl.motor_thrust_n, [25.0, 0.0, 10.0, 5.0])


def test_commands_must_match_the_plant_kind():
    with pytest.raises(ValueError):
        Plant(IDEAL, VehicleState.make()).step(0.001, motor_cmd_n=np.zeros(4))
    with pytest.raises(ValueError):
        Plant(IDEAL.with_changes(motors=MOTORS), VehicleState.make()).step(0.001, thrust_n=1.0)


def test_uncommanded_airborne_start_is_in_equilibrium():
    pl = Plant(IDEAL.with_changes(motors=MOTORS), VehicleState.make())
    s = run(pl, 1.0)
    assert np.linalg.norm(s.p) < 1e-9


def test_wind_gusts_are_seeded_and_stationary():
    def trajectory(seed, dt=0.001, n=3000):
        pl = Plant(VehicleParams("w", 1.0, (0.01,) * 3, G, drag_n_s_m=(0.5, 0.5, 0.5)), VehicleState.make(),
                   wind=Wind((1.0, 0.0, 0.0), (0.8, 0.8, 0.3), 0.5, seed=seed))
        for _ in range(n):
            pl.step(dt, thrust_n=G, torque_nm=np.zeros(3))
        return pl.state.v

    np.testing.assert_array_equal(trajectory(3), trajectory(3))
    assert np.linalg.norm(trajectory(3) - trajectory(4)) > 1e-3
    # gust statistics: stationary std and mean
    wind = Wind((1.0, 0.0, 0.0), (0.8, 0.8, 0.3), 0.2, seed=1)
    pl = Plant(VehicleParams("w", 1.0, (0.01,) * 3, G), VehicleState.make(), wind=wind)
    samples = []
    for _ in range(60_000):
        pl.step(0.001, thrust_n=G, torque_nm=np.zeros(3))
        samples.append(wind.velocity())
    samples = np.array(samples)
    np.testing.assert_allclose(samples.std(axis=0), [0.8, 0.8, 0.3], rtol=0.2)
    np.testing.assert_allclose(samples.mean(axis=0), [1.0, 0.0, 0.0], atol=0.15)
    with pytest.raises(ValueError):
        Plant(IDEAL, VehicleState.make(), wind=wind)  # one wind per plant


def test_sensor_noise_is_seeded_and_has_the_stated_spread():
    truth = VehicleState.make(p=(1, 2, 3), q=quat_from_euler(0.1, 0.2, 0.3))
    noise = SensorNoise(0.1, 0.05, 0.01, 0.02, gyro_bias_rad_s=(0.01, 0.0, -0.01), seed=7)
    again = SensorNoise(0.1, 0.05, 0.01, 0.02, gyro_bias_rad_s=(0.01, 0.0, -0.01), seed=7)
    a, b = noise.measure(truth), again.measure(truth)
    np.testing.assert_array_equal(a.p, b.p)
    ms = [noise.measure(truth) for _ in range(4000)]
    p = np.array([m.p for m in ms])
    w = np.array([m.w for m in ms])
    np.testing.assert_allclose(p.std(axis=0), 0.1, rtol=0.1)
    np.testing.assert_allclose(w.mean(axis=0), [0.01, 0.0, -0.01], atol=0.002)
    np.testing.assert_allclose(w.std(axis=0), 0.02, rtol=0.1)
    q = np.array([m.q for m in ms])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    ang = 2 * np.arccos(np.clip(np.abs(q @ truth.q), 0, 1))
    assert 0.01 < np.sqrt(np.mean(ang**2)) < 0.03  # 3-D error of 0.01 rad per axis: ~0.017 rad rms
    assert Plant(IDEAL, truth).measure(None).p.tolist() == [1, 2, 3]


def test_paper_table1_config_is_the_ideal_plant():
    p = load_vehicle("configs/vehicles/paper_table1.yaml")
    assert p.ideal and p.mass_kg == 3.5 and p.inertia_kg_m2 == (0.045,) * 3 and p.gravity_m_s2 == 9.8
    assert p.ground_z_m is None and p.drag_n_s_m == (0.0, 0.0, 0.0) and p.physics_hz == 1000


