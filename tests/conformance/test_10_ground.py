"""On the ground, ready to arm: the local frame and home, arming and disarming, the take-off command's
preconditions, offboard/GUIDED entry.  The first test here spends the boot wait (``vehicle`` fixture)."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav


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


def test_px4_offboard_without_setpoints_cannot_arm(vehicle):
    """PX4 v1.15, disarmed, no setpoint for longer than COM_OF_LOSS_T: DO_SET_MODE(OFFBOARD) is ACCEPTED
    (a disarmed PX4 takes the mode as the user's intention), but arming there is refused
    (TEMPORARILY_REJECTED) until setpoints arrive: the client's check is the arm, not the mode ACK."""
    if not vehicle.px4:
        pytest.skip("PX4 offboard entry")
    time.sleep(1.2)  # older than COM_OF_LOSS_T: whatever an earlier test streamed
    try:
        ack = vehicle.set_mode("offboard")
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, ack
        vehicle.notes["px4_offboard_no_signal_hb"] = hex(vehicle.custom_mode())
        ack = vehicle.arm()
        assert ack is not None and ack.result == mav.MAV_RESULT_TEMPORARILY_REJECTED, ack
        assert not vehicle.wait_armed(True, 1.0)
    finally:
        vehicle.set_mode("hold")
        vehicle.wait_mode(vehicle.mode_value("hold"), 2.0)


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
