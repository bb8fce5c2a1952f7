"""Identity a client relies on before anything else: the autopilot's HEARTBEAT (ids, type,
autopilot, mode encoding, rate), AUTOPILOT_VERSION, the state streams it sends unasked.  Runs during the
real autopilots' boot (no ready wait)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from _link import COPTER_MODES, PX4_AUTO_SUB, PX4_MAIN


def test_heartbeat_identity(boot):
    link = boot.link
    hb = boot.hb()
    assert hb.get_srcComponent() == mav.MAV_COMP_ID_AUTOPILOT1, "the autopilot is component 1 (MAVSDK needs it)"
    assert 1 <= hb.get_srcSystem() <= 250
    assert hb.type == mav.MAV_TYPE_QUADROTOR
    assert hb.autopilot == (mav.MAV_AUTOPILOT_PX4 if boot.px4 else mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, "boots disarmed"
    assert hb.mavlink_version == 3
    assert hb.get_msgbuf()[0] == 0xFD, "MAVLink 2 frames (ODOMETRY and other ids > 255 need them)"
    if boot.px4:
        cm = int(hb.custom_mode)
        assert cm & 0xFFFF == 0, f"PX4 custom_mode low 16 bits are 0, got {cm:#x}"
        main, sub = (cm >> 16) & 0xFF, (cm >> 24) & 0xFF
        assert main in PX4_MAIN, f"PX4 main mode {main}"
        if main == 4:
            assert sub in PX4_AUTO_SUB, f"PX4 AUTO sub mode {sub}"
    else:
        first = link.messages("HEARTBEAT", cond=link.from_vehicle)[0]
        assert int(first.custom_mode) == 0, "ArduCopter boots in STABILIZE (plain mode number 0)"
        assert int(hb.custom_mode) in COPTER_MODES


def test_heartbeat_rate_1hz(boot):
    """HEARTBEAT at 1 Hz: MAVSDK and QGC drop a vehicle after ~3 s of silence."""
    link = boot.link  # every HEARTBEAT since the module's link opened (the earlier tests' wait counts too)
    link.wait("HEARTBEAT", 10.0, since=0,
              cond=lambda m: link.from_vehicle(m) and len(link.messages("HEARTBEAT", 0, cond=link.from_vehicle)) >= 5)
    ts = [r.t for r in link.timed("HEARTBEAT", 0, cond=link.from_vehicle)]
    assert len(ts) >= 5
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    mean = (ts[-1] - ts[0]) / (len(ts) - 1)
    assert 0.8 <= mean <= 1.25, f"mean heartbeat period {mean:.2f} s"
    assert max(gaps) < 2.0, f"heartbeat gap {max(gaps):.2f} s"


def test_autopilot_version(boot):
    """REQUEST_MESSAGE(AUTOPILOT_VERSION) is ACCEPTED and answered; PX4 1.15.x / ArduPilot 4.x, MAVLink 2."""
    link = boot.link
    m0 = link.mark()
    ack = link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    av = link.wait("AUTOPILOT_VERSION", 3.0, since=m0, cond=link.from_vehicle)
    assert av is not None
    major, minor = (av.flight_sw_version >> 24) & 0xFF, (av.flight_sw_version >> 16) & 0xFF
    if boot.px4:
        assert (major, minor) == (1, 15)
    else:
        assert major == 4
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    if boot.px4:
        assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE, "PX4 encodes INT32 bytewise"
    else:  # ArduPilot 4.7 advertises neither encoding bit; what it sends is a C cast (test_04)
        assert not av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
