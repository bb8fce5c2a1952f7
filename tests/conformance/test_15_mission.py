"""The mission protocol's answers a ground station relies on (download, clear, a one-item upload) and
DO_REPOSITION, on a vehicle ready to arm (real PX4's mission manager answers only once it has booted)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav


# ---- mission protocol ------------------------------------------------------------------------------
def _mission_ack(t, m0, timeout=2.0):
    return t.link.wait("MISSION_ACK", timeout, since=m0, cond=t.link.from_vehicle)


def test_mission_request_list(vehicle):
    m0 = vehicle.link.mark()
    vehicle.link.send(mav.MAVLink_mission_request_list_message(vehicle.link.target_system, vehicle.link.target_component,
                                                            mav.MAV_MISSION_TYPE_MISSION))
    mc = vehicle.link.wait("MISSION_COUNT", 2.0, since=m0, cond=vehicle.link.from_vehicle)
    assert mc is not None, "MISSION_REQUEST_LIST unanswered"
    if mc.count == 0:  # the download is complete; acknowledge it as QGC does, so no transfer stays open
        vehicle.link.send(mav.MAVLink_mission_ack_message(vehicle.link.target_system, vehicle.link.target_component,
                                                          mav.MAV_MISSION_ACCEPTED, mav.MAV_MISSION_TYPE_MISSION))
    # PX4 has no mission after boot; ArduPilot's mission always holds home as item 0
    assert mc.count == (0 if vehicle.px4 else 1)


def test_mission_clear_all_acked(vehicle):
    m0 = vehicle.link.mark()
    vehicle.link.send(mav.MAVLink_mission_clear_all_message(vehicle.link.target_system, vehicle.link.target_component,
                                                         mav.MAV_MISSION_TYPE_MISSION))
    ack = _mission_ack(vehicle, m0)
    assert ack is not None, "MISSION_CLEAR_ALL unanswered (QGC times out)"
    assert ack.type == mav.MAV_MISSION_ACCEPTED


def test_mission_upload_one_waypoint(vehicle):
    """MISSION_COUNT 1 -> the vehicle requests item 0 -> MISSION_ITEM_INT -> MISSION_ACK ACCEPTED."""
    link = vehicle.link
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
        ack = _mission_ack(vehicle, m1)
        assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED
    finally:
        m2 = link.mark()
        link.send(mav.MAVLink_mission_clear_all_message(link.target_system, link.target_component,
                                                        mav.MAV_MISSION_TYPE_MISSION))
        _mission_ack(vehicle, m2)


def test_do_reposition_is_implemented(vehicle):
    """DO_REPOSITION (COMMAND_INT, global) is a command both autopilots implement: never UNSUPPORTED.  On the
    ground before take-off they may refuse it (PX4 TEMPORARILY_REJECTED/ACCEPTED, ArduCopter FAILED)."""
    link = vehicle.link
    gp = link.wait("GLOBAL_POSITION_INT", 3.0, cond=link.from_vehicle)
    ack = link.command(mav.MAV_CMD_DO_REPOSITION, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, float("nan"),
                       gp.lat, gp.lon, 10.0, use_int=True)
    assert ack is not None, "DO_REPOSITION unanswered"
    assert ack.result != mav.MAV_RESULT_UNSUPPORTED
    assert not vehicle.armed()
