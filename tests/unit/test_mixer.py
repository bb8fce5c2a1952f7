"""Quad-X mixer: geometry, physical signs, exact inversion when feasible, saturation priorities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.math.rotations import quat_to_euler
from offboard.state import VehicleState
from sitl_mock.mixer import SPIN, Mixer, allocate, effectiveness_matrix, motor_positions, thrust_torque
from sitl_mock.params import MotorParams, VehicleParams
from sitl_mock.plant import Plant

ARM, KM, FMAX = 0.30, 0.016, 25.0
MIX = Mixer(ARM, KM, FMAX)

thrusts = st.lists(st.floats(0.0, FMAX), min_size=4, max_size=4)


def test_px4_quad_x_layout():
    r = motor_positions(ARM)
    d = ARM / np.sqrt(2.0)
    # 1 front-right, 2 rear-left, 3 front-left, 4 rear-right (FRD: x forward, y right)
    np.testing.assert_allclose(r[:, :2], [[d, d], [-d, -d], [d, -d], [-d, d]])
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), ARM)
    np.testing.assert_array_equal(SPIN, [1, 1, -1, -1])  # 1, 2 CCW; 3, 4 CW
    # PX4 quad_x normalised mixer: roll/pitch scales of +-0.707, yaw +1 for CCW motors
    b = effectiveness_matrix(ARM, KM)
    np.testing.assert_allclose(b[1] / ARM, [-0.7071068, 0.7071068, 0.7071068, -0.7071068], atol=1e-7)
    np.testing.assert_allclose(b[2] / ARM, [0.7071068, -0.7071068, 0.7071068, -0.7071068], atol=1e-7)
    np.testing.assert_allclose(b[3] / KM, [1, 1, -1, -1])


def test_torque_is_r_cross_f():
    """Each rotor pushes along body -z at its hub: tau_xy = r x F, summed."""
    f = np.array([3.0, 5.0, 7.0, 11.0])
    r = motor_positions(ARM)
    tau = sum(np.cross(r[i], [0.0, 0.0, -f[i]]) for i in range(4))
    t, m = thrust_torque(f, ARM, KM)
    assert t == pytest.approx(f.sum())
    np.testing.assert_allclose(m[:2], tau[:2], atol=1e-12)


def _spin_vector_seen_from_above(clockwise: bool) -> np.ndarray:
    """Spin axis (FRD) of a rotor turning CW/CCW in a map view looking down NED z, north up, east right.

    On the map a point at north (screen up) turning clockwise moves towards east (screen right): the blade at
    body +x moves towards body +y.  omega = r x v / |r|^2.
    """
    r = np.array([1.0, 0.0, 0.0])  # blade tip towards north / forward
    v = np.array([0.0, 1.0, 0.0]) if clockwise else np.array([0.0, -1.0, 0.0])
    return np.cross(r, v)


def test_yaw_sign_from_rotor_physics():
    # drag on the blades opposes spin; the motor drives the rotor along its spin vector and the airframe gets
    # the opposite reaction torque.
    b = effectiveness_matrix(ARM, KM)
    for i, name in enumerate(["1 CCW", "2 CCW", "3 CW", "4 CW"]):
        cw = SPIN[i] < 0
        reaction = -_spin_vector_seen_from_above(cw)
        assert np.sign(b[3, i]) == np.sign(reaction[2]), name
    # explicitly: a CW rotor yaws the body CCW seen from above, i.e. a negative torque about FRD z
    assert -_spin_vector_seen_from_above(True)[2] < 0
    assert b[3, 2] < 0 and b[3, 3] < 0 and b[3, 0] > 0 and b[3, 1] > 0


def _fly_open_loop(f, seconds=0.5):
    p = VehicleParams("mix", 1.0, (0.01, 0.01, 0.02), 9.8, motors=MotorParams(ARM, FMAX, 0.0, KM))
    pl = Plant(p, VehicleState.make())
    for _ in range(int(seconds / 0.001)):
        pl.step(0.001, motor_cmd_n=f)
    return quat_to_euler(pl.state.q)


def test_signs_through_the_plant():
    base = 2.45
    roll, pitch, yaw = _fly_open_loop(np.array([base, base, base + 0.05, base + 0.05]))  # CW motors harder
    assert yaw < -1e-3 and abs(roll) < 1e-9 and abs(pitch) < 1e-9  # heading decreases: CCW seen from above
    roll, pitch, yaw = _fly_open_loop(np.array([base + 0.02, base, base, base + 0.02]))  # right motors harder
    assert roll < -1e-3  # right side rises: left wing down = negative roll
    roll, pitch, yaw = _fly_open_loop(np.array([base + 0.02, base, base + 0.02, base]))  # front motors harder
    assert pitch > 1e-3  # nose up = positive pitch


@given(thrusts)
@settings(max_examples=300, deadline=None)
def test_allocation_inverts_effectiveness_when_feasible(f):
    f = np.array(f)
    t, tau = MIX.wrench(f)
    a = MIX.allocate(t, tau)
    np.testing.assert_allclose(a.motor_thrust_n, f, atol=1e-9)
    assert not a.saturated
    assert a.roll_pitch_scale == 1.0


@given(st.floats(-20.0, 150.0), st.floats(-15.0, 15.0), st.floats(-15.0, 15.0), st.floats(-2.0, 2.0),
       st.booleans())
@settings(max_examples=400, deadline=None)
def test_allocation_respects_limits_and_reports_what_it_drops(t, tx, ty, tz, airmode):
    a = MIX.allocate(t, [tx, ty, tz], airmode=airmode)
    f = a.motor_thrust_n
    assert np.all(f >= 0.0) and np.all(f <= FMAX)
    got_t, got_tau = MIX.wrench(f)
    assert got_t == pytest.approx(a.thrust_n) and np.allclose(got_tau, a.torque_nm)
    # roll/pitch are only ever scaled, never turned
    want = np.array([tx, ty])
    np.testing.assert_allclose(a.torque_nm[:2], a.roll_pitch_scale * want, atol=1e-6)
    # yaw is never reversed or amplified
    assert a.torque_nm[2] * tz >= -1e-9 and abs(a.torque_nm[2]) <= abs(tz) + 1e-9
    # the flags say which axes fell short, and in which direction
    for j, w in enumerate([tx, ty, tz]):
        short = w - a.torque_nm[j]
        assert a.saturated_positive[j] == (short > 1e-6 * (1 + abs(w)))
        assert a.saturated_negative[j] == (short < -1e-6 * (1 + abs(w)))
    if not airmode:
        assert a.thrust_n <= max(0.0, t) + 1e-9  # without airmode the collective is never raised


def test_priority_yaw_goes_first():
    hover = 34.3
    a = MIX.allocate(hover, [1.0, -0.5, 3.0])  # far more yaw than the rotors' drag can give
    np.testing.assert_allclose(a.torque_nm[:2], [1.0, -0.5], atol=1e-9)  # roll/pitch whole
    assert a.thrust_n == pytest.approx(hover)  # collective whole
    assert 0.0 < a.torque_nm[2] < 3.0 and a.saturated_positive[2] and not a.saturated_negative[2]
    assert not a.saturated_positive[:2].any()


def test_priority_collective_before_roll_pitch():
    a = MIX.allocate(98.0, [2.0, 1.0, 0.2])  # near full thrust: no room at the top for the roll/pitch spread
    np.testing.assert_allclose(a.torque_nm[:2], [2.0, 1.0], atol=1e-9)
    assert a.thrust_n < 98.0 and a.thrust_saturated
    assert a.motor_thrust_n.max() == pytest.approx(FMAX)


def test_priority_roll_pitch_scaled_keeping_direction():
    a = MIX.allocate(50.0, [20.0, -10.0, 0.0])  # beyond the differential authority
    assert 0.0 < a.roll_pitch_scale < 1.0
    assert a.torque_nm[0] / a.torque_nm[1] == pytest.approx(-2.0)
    assert a.saturated_positive[0] and a.saturated_negative[1]


def test_low_thrust_without_and_with_airmode():
    a = MIX.allocate(2.0, [3.0, 0.0, 0.0])
    assert a.roll_pitch_scale < 1.0 and a.thrust_n == pytest.approx(2.0)  # PX4 without airmode
    b = MIX.allocate(2.0, [3.0, 0.0, 0.0], airmode=True)
    assert b.roll_pitch_scale == 1.0 and b.thrust_n > 2.0


def test_allocation_is_continuous_in_the_demand():
    """Sweeping the yaw (and then roll) demand through saturation never makes the motors jump."""
    prev = None
    for tz in np.linspace(0.0, 3.0, 3001):
        f = MIX.allocate(40.0, [1.5, 0.5, tz]).motor_thrust_n
        if prev is not None:
            assert np.max(np.abs(f - prev)) < 0.05
        prev = f
    prev = None
    for tx in np.linspace(-12.0, 12.0, 4001):
        f = MIX.allocate(10.0, [tx, 0.3, 0.4]).motor_thrust_n
        if prev is not None:
            assert np.max(np.abs(f - prev)) < 0.05
        prev = f


def test_functional_allocate_matches_mixer():
    a = allocate(30.0, [0.5, 0.2, 0.1], ARM, KM, FMAX)
    np.testing.assert_allclose(a.motor_thrust_n, MIX.allocate(30.0, [0.5, 0.2, 0.1]).motor_thrust_n)
