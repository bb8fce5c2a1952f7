"""PX4 personality: SET_ATTITUDE_TARGET per protocol.md section 2, offboard-loss failsafes (COM_OBL_RC_ACT)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import Sim, ack_of, attitude_setpoint, enter_offboard, rates_setpoint

ACCEPTED, TEMP_REJ = 0, 1
OFFBOARD, POSCTL, HOLD, LAND = 393216, 196608, 50593792, (4 << 16) | (6 << 24)


def test_body_rates_roll_at_the_commanded_rate_and_thrust_above_hover_climbs():
    sim = Sim()
    h = enter_offboard(sim)
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(thrust=h + 0.08), 50.0)
    sim.run(1.5)
    assert sim.height > 0.5 and sim.state.v[2] < -0.5  # climbing (NED z decreasing)
    z0 = sim.state.p[2]
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(roll=0.5, thrust=h + 0.05), 50.0)
    sim.run(0.5)
    assert sim.state.w[0] == pytest.approx(0.5, abs=0.06)
    assert abs(sim.state.w[1]) < 0.05
    assert sim.euler[0] > 0.12  # rolled right
    assert sim.state.p[2] < z0


def test_yaw_rate_ignored_holds_and_roll_pitch_must_both_be_used():
    sim = Sim()
    h = enter_offboard(sim)
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(pitch=0.3, yaw=5.0, thrust=h + 0.05, mask=128 | 4), 50.0)
    sim.run(0.5)
    assert sim.state.w[1] == pytest.approx(0.3, abs=0.05)
    assert abs(sim.state.w[2]) < 0.1  # the yaw value is ignored: NaN -> hold the current rate
    out = sim.send(rates_setpoint(roll=1.0, mask=128 | 2))  # pitch ignored: not a rate setpoint
    assert out.rejected and "neither" in out.rejected


def test_setpoints_outside_offboard_do_not_drive_the_vehicle_but_feed_the_signal():
    sim = Sim(airborne=True)  # boots armed in Hold
    p0 = sim.state.p.copy()
    sim.stream(lambda s: rates_setpoint(roll=1.0, thrust=0.9), 20.0)
    sim.run(1.5)
    assert sim.heartbeat().custom_mode == HOLD
    assert np.linalg.norm(sim.state.p - p0) < 0.1 and sim.tilt_deg < 2.0
    assert sim.ap.offboard_signal_established(sim.t)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED  # ... so the switch is possible
    sim.run(0.3)
    assert sim.state.w[0] > 0.7  # and now the setpoints fly


def test_type_mask_without_128_is_flown_as_attitude():
    sim = Sim()
    h = enter_offboard(sim)
    sim.run(0.5)
    sim.stop_streams()
    sim.stream(lambda s: attitude_setpoint(roll=math.radians(10.0), thrust=h / math.cos(math.radians(10.0)),
                                           mask=0), 50.0)  # rates "used" too: attitude wins
    sim.run(2.0)
    assert math.degrees(sim.euler[0]) == pytest.approx(10.0, abs=1.0)
    assert abs(math.degrees(sim.euler[1])) < 1.0
    assert sim.heartbeat().base_mode & mav.MAV_MODE_FLAG_STABILIZE_ENABLED


@pytest.mark.parametrize("bad", [
    dict(roll=float("nan")), dict(pitch=float("inf")), dict(thrust=float("nan")), dict(yaw=float("-inf")),
])
def test_non_finite_rate_setpoint_is_rejected(bad):
    sim = Sim()
    h = enter_offboard(sim)
    sim.stop_streams()
    sim.run(0.2)
    before = sim.ap._ob_last
    out = sim.send(rates_setpoint(**{"thrust": h, **bad}))
    assert out.rejected and "non-finite" in out.rejected
    assert sim.ap._ob_last == before  # not a proof of life
    sim.run(0.2)
    assert sim.state.is_finite() and np.all(np.isfinite(sim.vehicle.plant._u))


def test_non_finite_quaternion_is_rejected():
    sim = Sim()
    out = sim.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, 0, [float("nan"), 0, 0, 0], 0, 0, 0, 0.5))
    assert out.rejected and sim.ap._ob_last is None
    out = sim.send(mav.MAVLink_set_attitude_target_message(0, 1, 1, 0, [0, 0, 0, 0], 0, 0, 0, 0.5))
    assert out.rejected


def test_setpoint_targeting_throttle_ignore_and_fwdextsp():
    sim = Sim()
    assert sim.send(rates_setpoint(target=(0, 0))).rejected is None  # broadcast is fine for setpoints
    assert sim.send(rates_setpoint(target=(2, 1))).rejected
    off = Sim(params={"MAV_FWDEXTSP": 0})
    assert off.send(rates_setpoint()).rejected and off.ap._ob_last is None
    sim = Sim()
    enter_offboard(sim)
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(thrust=0.9, mask=128 | 64), 20.0)  # THROTTLE_IGNORE: thrust_body 0
    sim.run(0.3)
    assert sim.ap.last_thrust == 0.0
    assert sim.send(mav.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [0.5] * 8)).rejected


def _loss(action, **kw):
    sim = Sim(airborne=True, params={"COM_OBL_RC_ACT": action}, **kw)
    enter_offboard(sim)
    sim.run(0.5)
    sim.stop_streams()
    t_stop = sim.t
    sim.run(0.4)
    assert sim.heartbeat().custom_mode == OFFBOARD  # not yet: COM_OF_LOSS_T = 0.5 s (the real SIH's value)
    sim.run(0.2)
    return sim, t_stop


def test_offboard_loss_position_mode():
    sim, _ = _loss(0)
    hb = sim.heartbeat()
    assert hb.custom_mode == POSCTL and hb.system_status == mav.MAV_STATE_CRITICAL
    assert "Failsafe: offboard control lost -> Position" in sim.statustexts()
    p = sim.state.p.copy()
    sim.run(2.0)
    assert np.linalg.norm(sim.state.p - p) < 0.3 and sim.ap.armed  # holds
    # the signal comes back: the failsafe clears and the vehicle is in Offboard again (PX4 >= 1.14)
    sim.stream(lambda s: rates_setpoint(thrust=s.vehicle.hover_throttle()), 20.0)
    sim.run(1.2)
    assert sim.heartbeat().custom_mode == OFFBOARD and sim.heartbeat().system_status == mav.MAV_STATE_ACTIVE


def test_offboard_loss_position_without_manual_control_is_hold():
    sim, _ = _loss(0, manual_control=False)
    assert sim.heartbeat().custom_mode == HOLD


def test_offboard_loss_land_lands_and_disarms():
    sim, _ = _loss(4)
    assert sim.heartbeat().custom_mode == LAND
    assert "Failsafe: offboard control lost -> Land" in sim.statustexts()
    assert sim.run(12.0, until=lambda s: not s.ap.armed)
    assert sim.height < 0.02 and not sim.vehicle.crashed
    assert sim.vehicle.plant.last_impact_speed_m_s < 1.0


def test_offboard_loss_disarm():
    sim, _ = _loss(7)
    assert not sim.ap.armed
    assert "Failsafe: offboard control lost -> Disarm" in sim.statustexts()
    sim.run(0.2)
    assert np.all(sim.vehicle.motor_command_n == 0.0)


def test_offboard_loss_terminate():
    sim, _ = _loss(6)
    hb = sim.heartbeat()
    assert hb.system_status == mav.MAV_STATE_FLIGHT_TERMINATION and hb.custom_mode == 65536
    sim.run(0.1)
    assert np.all(sim.vehicle.motor_command_n == 0.0)


def test_user_mode_change_clears_the_failsafe():
    sim, _ = _loss(5)
    assert sim.heartbeat().custom_mode == HOLD and sim.heartbeat().system_status == mav.MAV_STATE_CRITICAL
    assert ack_of(sim.command(176, 1, 3, 0)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == POSCTL and sim.heartbeat().system_status == mav.MAV_STATE_ACTIVE


def test_position_setpoints_in_offboard():
    sim = Sim(airborne=True)
    p0 = sim.state.p.copy()
    target = p0 + np.array([1.5, -1.0, -0.5])
    sp = lambda s: mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, *target, 0, 0, 0, 0, 0, 0, 0, 0)
    sim.stream(sp, 20.0)
    sim.run(1.2)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    sim.run(5.0)
    assert np.linalg.norm(sim.state.p - target) < 0.15
    assert sim.send(mav.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1000, float("nan"), 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)).rejected


def _pos_target(mask, p=(0, 0, 0), v=(0, 0, 0), a=(0, 0, 0), yaw=0.0):
    return mav.MAVLink_set_position_target_local_ned_message(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, mask, *p, *v, *a,
                                                             yaw, 0.0)


VEL_ONLY = 0b0000_1111_1100_0111  # velocity used, yaw ignored
ACC_ONLY = 0b0000_1100_0011_1111 | 1024  # acceleration used, yaw ignored


def test_velocity_setpoints_are_held_to_px4_speed_limits_and_hold_stops_the_vehicle():
    """The issue-12 crash: a 7.7 m/s descent setpoint; PX4 flies MPC_Z_VEL_MAX_DN (1.5 m/s), and Hold stops."""
    sim = Sim(airborne=True)
    sim.run(0.5)
    sim.command(400, 1)
    fast = (14.0, 0.0, 7.7)  # far beyond MPC_XY_VEL_MAX 12 and MPC_Z_VEL_MAX_DN 1.5
    sim.stream(lambda s: _pos_target(VEL_ONLY, v=fast), 20.0)
    sim.run(0.2)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    vz_max = vx_max = 0.0
    for _ in range(40):
        sim.run(0.05)
        vz_max, vx_max = max(vz_max, sim.state.v[2]), max(vx_max, sim.state.v[0])
        if sim.height < 1.2:
            break
    assert vz_max < 1.5 * 1.15  # MPC_Z_VEL_MAX_DN, with the velocity loop's overshoot
    assert ack_of(sim.command(176, 1, 4, 3)).result == ACCEPTED  # Hold
    sim.stop_streams()
    sim.run(4.0)
    assert np.linalg.norm(sim.state.v) < 0.2 and not sim.vehicle.crashed and sim.height > 0.3


def test_climb_setpoint_is_held_to_mpc_z_vel_max_up():
    sim = Sim(airborne=True)
    sim.run(0.2)
    sim.stream(lambda s: _pos_target(VEL_ONLY, v=(0.0, 0.0, -8.0)), 20.0)
    sim.run(0.1)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    sim.run(3.0)
    assert sim.state.v[2] == pytest.approx(-3.0, abs=0.3)  # MPC_Z_VEL_MAX_UP


def test_acceleration_setpoints_in_offboard():
    sim = Sim(airborne=True)
    sim.run(0.2)
    sim.stream(lambda s: _pos_target(ACC_ONLY, a=(1.0, 0.0, 0.0)), 20.0)
    sim.run(0.1)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    sim.run(1.0)
    v1 = sim.state.v.copy()
    sim.run(1.0)
    ax = (sim.state.v[0] - v1[0]) / 1.0
    # 1 m/s^2 forward asked; the airframe's linear drag (0.15 N/(m/s) on 3.5 kg) takes a little of it
    assert ax == pytest.approx(1.0, abs=0.15)
    assert abs(sim.state.v[2]) < 0.2  # the vertical acceleration 0 holds the climb rate
    assert math.degrees(sim.euler[1]) == pytest.approx(-math.degrees(math.atan(1.0 / 9.8)), abs=1.5)  # nose down
    sim.stop_streams()
    sim.stream(lambda s: _pos_target(ACC_ONLY, a=(60.0, 0.0, 0.0)), 20.0)
    sim.run(1.0)
    assert sim.tilt_deg < 45.0 + 2.0  # MPC_TILTMAX_AIR
