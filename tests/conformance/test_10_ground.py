"""On the ground, ready to arm: the local frame and home, arming and disarming, the take-off command's
preconditions, offboard/GUIDED entry.  The first test here spends the boot wait (``vehicle`` fixture)."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav


def test_local_frame_zero_on_the_ground(vehicle):
    """LOCAL_POSITION_NED is about the EKF origin / home: z ~ 0 on the ground (not a simulation frame)."""
    lp = vehicle.local()
    assert abs(lp.z) < 0.5, f"z = {lp.z:.2f} m on the ground"
    assert abs(lp.x) < 1.0 and abs(lp.y) < 1.0, (lp.x, lp.y)
    assert abs(lp.vz) < 0.2
    gp = vehicle.link.wait("GLOBAL_POSITION_INT", 3.0, cond=vehicle.link.from_vehicle)
    assert abs(gp.relative_alt) < 500, f"relative_alt {gp.relative_alt} mm on the ground"


def test_home_position(vehicle):
    """HOME_POSITION on request: ACCEPTED, at the vehicle (local x, y, z within 1 m), lat/lon = GLOBAL's."""
    link = vehicle.link
    m0 = link.mark()
    ack = link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    hp = link.wait("HOME_POSITION", 3.0, since=m0, cond=link.from_vehicle)
    assert hp is not None
    lp = vehicle.local()
    assert abs(hp.z - lp.z) < 1.0 and abs(hp.x - lp.x) < 1.0 and abs(hp.y - lp.y) < 1.0, (hp, lp)
    gp = link.wait("GLOBAL_POSITION_INT", 3.0, cond=link.from_vehicle)
    assert abs(hp.latitude - gp.lat) < 100 and abs(hp.longitude - gp.lon) < 100  # 1e-7 deg: ~1 m
    assert abs(hp.altitude - gp.alt) < 1500, (hp.altitude, gp.alt)


def test_arm_then_disarm(vehicle):
    """Arm in the mode a companion computer uses (PX4 Hold, ArduCopter GUIDED): ACCEPTED and the HEARTBEAT
    shows SAFETY_ARMED; a disarm on the ground: ACCEPTED and disarmed."""
    if vehicle.ardupilot:
        assert vehicle.set_mode("offboard").result == mav.MAV_RESULT_ACCEPTED
        assert vehicle.wait_mode(4, 3.0), "GUIDED not shown in HEARTBEAT"
    ack = vehicle.arm()
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
    assert vehicle.wait_armed(True, 3.0)
    ack = vehicle.disarm()
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert vehicle.wait_armed(False, 3.0)


def test_ardupilot_takeoff_needs_guided_and_armed(vehicle):
    """ArduCopter: NAV_TAKEOFF disarmed is FAILED and nothing moves."""
    if not vehicle.ardupilot:
        pytest.skip("ArduCopter take-off preconditions")
    vehicle.set_mode("offboard")
    assert vehicle.takeoff(3.0).result == mav.MAV_RESULT_FAILED
    assert not vehicle.armed()


def test_px4_offboard_refused_without_setpoints(vehicle):
    """PX4: DO_SET_MODE(OFFBOARD) with no setpoint for longer than COM_OF_LOSS_T: TEMPORARILY_REJECTED."""
    if not vehicle.px4:
        pytest.skip("PX4 offboard entry")
    time.sleep(1.2)  # older than COM_OF_LOSS_T (1 s): whatever an earlier test streamed
    ack = vehicle.set_mode("offboard")
    assert ack is not None and ack.result == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert not vehicle.wait_mode(vehicle.mode_value("offboard"), 1.5)


def test_px4_offboard_after_one_setpoint(vehicle):
    """PX4 v1.15 enters OFFBOARD as soon as ONE setpoint younger than COM_OF_LOSS_T has arrived (MAVSDK's
    usual flow: set one setpoint, offboard.start()); no 1 s stream is needed."""
    if not vehicle.px4:
        pytest.skip("PX4 offboard entry")
    link = vehicle.link
    lp = vehicle.local()
    link.send(link.local_sp(link.POS_MASK, pos=(lp.x, lp.y, lp.z)))
    time.sleep(0.05)
    ack = vehicle.set_mode("offboard")
    try:
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        assert vehicle.wait_mode(vehicle.mode_value("offboard"), 2.0)
    finally:
        vehicle.set_mode("hold")
        vehicle.wait_mode(vehicle.mode_value("hold"), 2.0)


def test_ardupilot_guided_entry_on_the_ground(vehicle):
    """ArduCopter: DO_SET_MODE(GUIDED) with a position estimate: ACCEPTED and shown in HEARTBEAT."""
    if not vehicle.ardupilot:
        pytest.skip("ArduCopter GUIDED entry")
    ack = vehicle.set_mode("offboard")
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert vehicle.wait_mode(4, 3.0)
