"""The mission protocol answers (upload, download, clear) and DO_REPOSITION, on both personalities."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import GCS, Sim, ack_of


def _replies(out, kind):
    return [r.msg for r in out.replies if r.msg.get_type() == kind]


def _item(seq, x=0, y=0, z=10.0, cmd=mav.MAV_CMD_NAV_WAYPOINT):
    return mav.MAVLink_mission_item_int_message(1, 1, seq, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1,
                                                0, 0, 0, float("nan"), x, y, z, 0)


@pytest.mark.parametrize("personality", ["px4", "ardupilot"])
def test_upload_download_clear(personality):
    sim = Sim(personality)
    out = sim.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    req = _replies(out, "MISSION_REQUEST_INT")
    assert req and req[0].seq == 0 and req[0].target_system == GCS.sysid
    out = sim.send(_item(1))  # out of order: the expected one is asked again
    assert _replies(out, "MISSION_REQUEST_INT")[0].seq == 0
    assert _replies(sim.send(_item(0, 473977420, 85455940)), "MISSION_REQUEST_INT")[0].seq == 1
    ack = _replies(sim.send(_item(1, 473978420, 85455940, 15.0)), "MISSION_ACK")
    assert ack and ack[0].type == mav.MAV_MISSION_ACCEPTED
    cnt = _replies(sim.send(mav.MAVLink_mission_request_list_message(1, 1, 0)), "MISSION_COUNT")
    assert cnt[0].count == 2
    it = _replies(sim.send(mav.MAVLink_mission_request_int_message(1, 1, 1, 0)), "MISSION_ITEM_INT")[0]
    assert (it.seq, it.x, it.y, it.z) == (1, 473978420, 85455940, 15.0)
    bad = _replies(sim.send(mav.MAVLink_mission_request_int_message(1, 1, 5, 0)), "MISSION_ACK")
    assert bad[0].type == mav.MAV_MISSION_INVALID_SEQUENCE
    clr = _replies(sim.send(mav.MAVLink_mission_clear_all_message(1, 1, 0)), "MISSION_ACK")
    assert clr[0].type == mav.MAV_MISSION_ACCEPTED
    assert _replies(sim.send(mav.MAVLink_mission_request_list_message(1, 1, 0)), "MISSION_COUNT")[0].count == 0
    # an item outside an upload, and another system's upload: NACK / nothing
    assert _replies(sim.send(_item(0)), "MISSION_ACK")[0].type == mav.MAV_MISSION_INVALID_SEQUENCE
    assert not sim.send(mav.MAVLink_mission_count_message(42, 1, 2, 0)).replies


def _reposition(sim, north_m, alt_rel):
    """COMMAND_INT in MAV_FRAME_GLOBAL (the harness's frame): degE7, altitude AMSL."""
    lat, lon = sim.ap.geo.lat_lon(np.array([north_m, 0.0, 0.0]))
    alt = sim.ap.geo.alt(sim.ap.home) + alt_rel
    return sim.command(192, -1, mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, float("nan"), round(lat * 1e7),
                       round(lon * 1e7), alt, use_int=True)


def test_px4_do_reposition_flies_hold_to_the_target():
    sim = Sim()
    assert ack_of(_reposition(sim, 5.0, 3.0)).result == mav.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed
    sim = Sim(airborne=True)
    sim.run(0.5)
    assert ack_of(_reposition(sim, 5.0, 4.0)).result == mav.MAV_RESULT_ACCEPTED
    assert sim.run(12.0, until=lambda s: abs(s.state.p[0] - 5.0) < 0.2 and abs(s.height - 4.0) < 0.2)
    assert sim.heartbeat().custom_mode == (4 << 16) | (3 << 24)  # Hold


def test_ardupilot_do_reposition_in_guided():
    sim = Sim("ardupilot", airborne=True, position_ready_s=0.0)
    sim.run(0.5)
    assert ack_of(_reposition(sim, -4.0, 3.0)).result == mav.MAV_RESULT_ACCEPTED
    assert sim.heartbeat().custom_mode == 4  # GUIDED
    assert sim.run(12.0, until=lambda s: abs(s.state.p[0] + 4.0) < 0.2)
