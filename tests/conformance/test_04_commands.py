"""Command ACK codes and targeting, TIMESYNC, the mission protocol's answers.  Runs during the real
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
    assert r is not None and r != mav.MAV_RESULT_ACCEPTED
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


# ---- mission protocol ------------------------------------------------------------------------------
def _mission_ack(t, m0, timeout=2.0):
    return t.link.wait("MISSION_ACK", timeout, since=m0, cond=t.link.from_vehicle)


def test_mission_request_list(boot):
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_mission_request_list_message(boot.link.target_system, boot.link.target_component,
                                                            mav.MAV_MISSION_TYPE_MISSION))
    mc = boot.link.wait("MISSION_COUNT", 2.0, since=m0, cond=boot.link.from_vehicle)
    assert mc is not None, "MISSION_REQUEST_LIST unanswered"
    # PX4 has no mission after boot; ArduPilot's mission always holds home as item 0
    assert mc.count == (0 if boot.px4 else 1)


def test_mission_clear_all_acked(boot):
    m0 = boot.link.mark()
    boot.link.send(mav.MAVLink_mission_clear_all_message(boot.link.target_system, boot.link.target_component,
                                                         mav.MAV_MISSION_TYPE_MISSION))
    ack = _mission_ack(boot, m0)
    assert ack is not None, "MISSION_CLEAR_ALL unanswered (QGC times out)"
    assert ack.type == mav.MAV_MISSION_ACCEPTED


def test_mission_upload_one_waypoint(boot):
    """MISSION_COUNT 1 -> the vehicle requests item 0 -> MISSION_ITEM_INT -> MISSION_ACK ACCEPTED."""
    link = boot.link
    hp = link.messages("GLOBAL_POSITION_INT", cond=link.from_vehicle)
    lat, lon = (hp[-1].lat, hp[-1].lon) if hp and hp[-1].lat else (int(47.397742e7), int(8.545594e7))
    try:
        m0 = link.mark()
        link.send(mav.MAVLink_mission_count_message(link.target_system, link.target_component, 1,
                                                    mav.MAV_MISSION_TYPE_MISSION))
        req = link.wait(("MISSION_REQUEST_INT", "MISSION_REQUEST"), 2.0, since=m0, cond=link.from_vehicle)
        assert req is not None, "MISSION_COUNT unanswered"
        assert req.seq == 0
        m1 = link.mark()
        link.send(mav.MAVLink_mission_item_int_message(link.target_system, link.target_component, 0,
                                                       mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_NAV_WAYPOINT,
                                                       0, 1, 0, 0, 0, float("nan"), lat + 100, lon, 10.0,
                                                       mav.MAV_MISSION_TYPE_MISSION))
        ack = _mission_ack(boot, m1)
        assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    finally:
        m2 = link.mark()
        link.send(mav.MAVLink_mission_clear_all_message(link.target_system, link.target_component,
                                                        mav.MAV_MISSION_TYPE_MISSION))
        _mission_ack(boot, m2)


def test_do_reposition_is_implemented(boot):
    """DO_REPOSITION (COMMAND_INT, global) is a command both autopilots implement: never UNSUPPORTED.  On the
    ground before take-off they may refuse it (PX4 TEMPORARILY_REJECTED/ACCEPTED, ArduCopter FAILED)."""
    link = boot.link
    gp = link.wait("GLOBAL_POSITION_INT", 3.0, cond=link.from_vehicle)
    ack = link.command(mav.MAV_CMD_DO_REPOSITION, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, float("nan"),
                       gp.lat, gp.lon, 10.0, use_int=True)
    assert ack is not None, "DO_REPOSITION unanswered"
    assert ack.result != mav.MAV_RESULT_UNSUPPORTED
    assert not boot.armed()
