"""Command ACK codes and targeting, TIMESYNC.  Runs during the real
autopilots' boot (nothing here needs a vehicle ready to arm)."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mav

AV = mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION


def test_ack_is_addressed_to_the_sender(boot):
    ack = boot.link.command(mav.MAV_CMD_REQUEST_MESSAGE, AV)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert ack.get_srcSystem() == boot.link.target_system and ack.get_srcComponent() == 1
    assert (ack.target_system, ack.target_component) == (boot.link.sysid, boot.link.compid)


def test_unknown_command_unsupported(boot):
    """A command the autopilot does not implement: UNSUPPORTED (MAV_CMD_USER_1)."""
    assert boot.link.result(mav.MAV_CMD_USER_1) == mav.MAV_RESULT_UNSUPPORTED


def test_arm_param_not_0_or_1(boot):
    """ARM_DISARM with param1 = 3 is neither arm nor disarm: not ACCEPTED, and the vehicle stays disarmed."""
    r = boot.link.result(mav.MAV_CMD_COMPONENT_ARM_DISARM, 3)
    assert r != mav.MAV_RESULT_ACCEPTED, r  # (real PX4 v1.15 sent no ACK at all here; either is fine)
    assert not boot.armed()


def test_command_for_another_system_is_not_executed(boot):
    """A command addressed to another system id is not ACCEPTED (PX4 and ArduPilot ignore it)."""
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_command_long_message(42, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, AV, 0, 0, 0, 0, 0, 0))
    time.sleep(1.0)
    acks = boot.link.messages("COMMAND_ACK", m0, cond=lambda a: a.command == mav.MAV_CMD_REQUEST_MESSAGE)
    assert all(a.result != mav.MAV_RESULT_ACCEPTED for a in acks), acks
    assert not boot.link.messages("AUTOPILOT_VERSION", m0)


def test_broadcast_target_system(boot):
    """target_system 0: PX4 ignores commands so addressed (no ACK, not executed); ArduPilot's routing takes 0 as
    broadcast and executes them."""
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_command_long_message(0, 0, mav.MAV_CMD_REQUEST_MESSAGE, 0, AV, 0, 0, 0, 0, 0, 0))
    time.sleep(1.0)
    acks = boot.link.messages("COMMAND_ACK", m0, cond=lambda a: a.command == mav.MAV_CMD_REQUEST_MESSAGE)
    if boot.px4:
        assert not any(a.result == mav.MAV_RESULT_ACCEPTED for a in acks), acks
    else:
        assert [a.result for a in acks] == [mav.MAV_RESULT_ACCEPTED]
        assert boot.link.messages("AUTOPILOT_VERSION", m0)


def test_timesync(boot):
    """TIMESYNC tc1 = 0 is answered with tc1 = the autopilot's boot time in ns and ts1 echoed."""
    ts1 = 123456789012345
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_timesync_message(0, ts1))
    reply = boot.link.wait("TIMESYNC", 2.0, since=m0, cond=lambda m: m.ts1 == ts1 and m.tc1 != 0)
    assert reply is not None
    att = boot.link.wait("ATTITUDE", 2.0, cond=boot.link.from_vehicle)
    assert att is not None
    # tc1 is ns since the autopilot's boot: same clock as time_boot_ms, to within the link's latency
    assert abs(reply.tc1 / 1e6 - att.time_boot_ms) < 1000.0, (reply.tc1, att.time_boot_ms)
