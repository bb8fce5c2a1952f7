"""ArduPilot personality: identity, arming gate on the position estimate, GUIDED NAV_TAKEOFF,
SET_ATTITUDE_TARGET per protocol.md section 3 (climb rate vs thrust, partial masks, GUID_TIMEOUT), LAND."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import Sim, ack_of, rates_setpoint

ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
STABILIZE, GUIDED, LOITER, LAND = 0, 4, 5, 9


def ap_sim(**kw):
    return Sim("ardupilot", **kw)


def test_identity():
    sim = ap_sim()
    hb = sim.heartbeat()
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == STABILIZE and hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert ack_of(sim.command(176, 1, GUIDED)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == GUIDED and sim.heartbeat().base_mode & mav.MAV_MODE_FLAG_GUIDED_ENABLED
    assert ack_of(sim.command(176, 1, 17)).result == FAILED  # a mode the mock does not fly
    out = sim.send(mav.MAVLink_set_mode_message(1, 1, LOITER))
    assert ack_of(out).command == 11 and ack_of(out).result == ACCEPTED  # ArduPilot ACKs SET_MODE as "11"
    assert ack_of(sim.command(31000)).result == UNSUPPORTED
    # parameters are C-cast: an INT16 value travels as its float value
    (pv,) = [r.msg for r in sim.send(mav.MAVLink_param_request_read_message(1, 1, b"DISARM_DELAY", -1)).replies]
    assert pv.param_value == 10.0 and pv.param_type == mav.MAV_PARAM_TYPE_INT16


def test_arming_refused_until_position_estimate():
    sim = ap_sim(position_ready_s=3.0)
    assert ack_of(sim.command(176, 1, GUIDED)).result == ACCEPTED
    out = sim.command(400, 1)
    assert ack_of(out).result == FAILED and not sim.ap.armed
    assert "Arm: Need Position Estimate" in sim.statustexts()  # the real ArduCopter's text (CRITICAL)
    sim.run(3.1)
    assert "EKF3 IMU0 is using GPS" in sim.statustexts()
    assert ack_of(sim.command(400, 1)).result == ACCEPTED and sim.ap.armed


def test_stabilize_arms_without_position_and_land_is_not_armable():
    sim = ap_sim()
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    assert ack_of(sim.command(400, 0)).result == ACCEPTED
    assert ack_of(sim.command(176, 1, LAND)).result == ACCEPTED
    assert ack_of(sim.command(400, 1)).result == FAILED
    assert "Arm: Mode not armable" in sim.statustexts()


def _guided_flying(**kw):
    sim = ap_sim(position_ready_s=0.0, **kw)
    sim.run(0.05)
    assert ack_of(sim.command(176, 1, GUIDED)).result == ACCEPTED
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, 3.0)).result == ACCEPTED
    assert sim.run(8.0, until=lambda s: abs(s.height - 3.0) < 0.1 and abs(s.state.v[2]) < 0.05)
    return sim


def test_nav_takeoff_only_in_guided_and_armed():
    sim = ap_sim(position_ready_s=0.0)
    sim.run(0.05)
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, 3.0)).result == FAILED  # STABILIZE, disarmed
    assert ack_of(sim.command(176, 1, LOITER)).result == ACCEPTED
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, 3.0)).result == FAILED  # LOITER
    assert ack_of(sim.command(176, 1, GUIDED)).result == ACCEPTED
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, float("nan"))).result == FAILED
    assert ack_of(sim.command(22, 0, 0, 0, 0, 0, 0, 8.0)).result == ACCEPTED
    sim.run(2.3)
    assert sim.state.v[2] == pytest.approx(-2.5, abs=0.25)  # WPNAV_SPEED_UP 250 cm/s
    assert sim.run(6.0, until=lambda s: abs(s.height - 8.0) < 0.1)
    assert sim.heartbeat().custom_mode == GUIDED


def _fly(sim, thrust, seconds, mask=128, **rates):
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(thrust=thrust, mask=mask, **rates), 20.0)
    sim.run(seconds)


def test_thrust_is_a_climb_rate_by_default():
    sim = _guided_flying()
    z0 = sim.state.p[2]
    _fly(sim, 0.5, 3.0)
    assert abs(sim.state.p[2] - z0) < 0.15  # 0.5 = hold altitude
    _fly(sim, 0.8, 2.0)
    assert -sim.state.v[2] == pytest.approx(1.5, abs=0.2)  # (0.8 - 0.5) * 2 * 2.5 m/s
    _fly(sim, 0.2, 2.0)
    assert sim.state.v[2] == pytest.approx(0.9, abs=0.2)  # (0.5 - 0.2) * 2 * 1.5 m/s down


def test_thrust_is_thrust_with_guid_options_bit_3():
    sim = _guided_flying(params={"GUID_OPTIONS": 8})
    h = sim.vehicle.hover_throttle()
    _fly(sim, h, 2.0)
    assert abs(sim.state.v[2]) < 0.3  # hover thrust: roughly holds, nobody holds the altitude
    _fly(sim, h + 0.1, 1.5)
    assert sim.state.v[2] < -1.0  # more than hover climbs
    _fly(sim, 0.5, 0.5)
    assert sim.state.v[2] < -2.0  # and 0.5 is far above hover here: no altitude hold


def test_body_rates_integrate_and_zero_rates_hold_the_tilt():
    sim = _guided_flying()
    _fly(sim, 0.5, 1.0, roll=0.3, mask=128)
    _fly(sim, 0.5, 1.0, mask=128)  # zero rates: the shaped rate target decays (ATC_INPUT_TC), then ...
    roll = math.degrees(sim.euler[0])
    assert roll == pytest.approx(17.2, abs=2.0)  # 0.3 rad/s for 1 s (the real ArduCopter: 17.1 deg)
    _fly(sim, 0.5, 1.0, mask=128)
    assert math.degrees(sim.euler[0]) == pytest.approx(roll, abs=1.0)  # ... the tilt stays: no levelling


def test_partial_rate_mask_is_rejected_and_guided_holds():
    sim = _guided_flying()
    p0 = sim.state.p.copy()
    out = sim.send(rates_setpoint(roll=1.0, thrust=0.9, mask=128 | 4))
    assert out.rejected and "partial" in out.rejected
    _fly(sim, 0.9, 1.5, roll=1.0, mask=128 | 4)
    assert sim.tilt_deg < 3.0 and np.linalg.norm(sim.state.p - p0) < 0.2
    assert sim.send(rates_setpoint(thrust=0.9, mask=128 | 64)).rejected  # THROTTLE_IGNORE: rejected too


def test_guid_timeout_levels_and_stays_guided():
    sim = _guided_flying()
    _fly(sim, 0.5, 0.8, roll=0.3)
    sim.stop_streams()
    sim.run(1.0)
    assert sim.tilt_deg > 10.0  # within GUID_TIMEOUT the last target (tilted) is kept
    sim.run(3.0)
    assert sim.tilt_deg < 3.0
    assert abs(sim.state.v[2]) < 0.3
    assert sim.heartbeat().custom_mode == GUIDED


def test_setpoints_ignored_outside_guided():
    sim = ap_sim(airborne=True)  # boots armed in LOITER
    assert sim.heartbeat().custom_mode == LOITER
    out = sim.send(rates_setpoint(roll=1.0, thrust=0.9))
    assert out.rejected
    sim.run(0.5)
    assert sim.tilt_deg < 2.0


def test_land_descends_and_disarms():
    sim = ap_sim(airborne=True)
    assert ack_of(sim.command(176, 1, LAND)).result == ACCEPTED
    sim.run(1.5)
    assert sim.state.v[2] == pytest.approx(0.5, abs=0.1)  # LAND_SPEED 50 cm/s
    assert sim.run(10.0, until=lambda s: not s.ap.armed)
    assert sim.vehicle.on_ground and not sim.vehicle.crashed


def test_armed_vehicle_that_does_not_take_off_disarms():
    sim = ap_sim(position_ready_s=0.0, params={"DISARM_DELAY": 2})
    sim.run(0.05)
    sim.command(176, 1, GUIDED)
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    sim.run(1.8)
    assert sim.ap.armed
    sim.run(0.4)
    assert not sim.ap.armed


def test_nan_in_setpoint_rejected_without_effect():
    sim = _guided_flying()
    before = dict(sim.ap._g)
    out = sim.send(rates_setpoint(roll=float("nan"), thrust=0.5))
    assert out.rejected and sim.ap._g.get("sub") == before.get("sub")
    sim.run(0.5)
    assert sim.state.is_finite()


def test_body_rate_commands_are_shaped_by_atc_accel_max_and_input_tc():
    """ArduCopter shapes GUIDED body-rate inputs: the rate target follows the command with ATC_INPUT_TC and at
    most ATC_ACCEL_Y_MAX (27000 cdeg/s^2 = 4.7 rad/s^2, the real SITL's default): a 2 rad/s yaw step needs
    > 0.4 s, where the rate loop alone would follow in < 0.1 s."""
    sim = _guided_flying()
    assert sim.ap.params["ATC_ACCEL_Y_MAX"] == 27000.0 and sim.ap.params["ATC_INPUT_TC"] == pytest.approx(0.15)
    _fly(sim, 0.5, 0.2, yaw=2.0)
    r_02 = sim.state.w[2]
    assert r_02 < math.radians(270.0) * 0.2 + 0.1  # acceleration-limited ramp
    _fly(sim, 0.5, 1.5, yaw=2.0)
    assert sim.state.w[2] == pytest.approx(2.0, abs=0.15)  # ... that reaches the command
    # the limit off (0): only the input time constant shapes the step, which is then much faster
    fast = _guided_flying()
    assert fast.ap.params.set("ATC_ACCEL_Y_MAX", 0.0)[0]
    _fly(fast, 0.5, 0.2, yaw=2.0)
    assert fast.state.w[2] > r_02 + 0.3
