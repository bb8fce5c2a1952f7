"""Message intervals: SET_MESSAGE_INTERVAL is ACKed and the stream then arrives at the asked rate (measured
at the client), -1 stops it, GET_MESSAGE_INTERVAL reports it.  Runs during the real autopilots' boot.

Rates are measured over 2-3 s of wall time on a loaded 2-core machine: the tolerances (+-35 %) cover the
real autopilots' scheduling and the client's own jitter, not a model error of 2x."""

from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import common as mav

ATT_Q = mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION


def _interval(t, msg_id, us):
    return t.link.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us)


@pytest.mark.parametrize("hz", [50.0, 5.0])
def test_set_interval_then_measure(boot, hz):
    ack = _interval(boot, ATT_Q, 1e6 / hz)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    measured = boot.link.rate("ATTITUDE_QUATERNION", 2.5)
    assert 0.65 * hz <= measured <= 1.35 * hz, f"asked {hz} Hz, measured {measured:.1f} Hz"


def test_get_message_interval(boot):
    assert _interval(boot, ATT_Q, 20000).result == mav.MAV_RESULT_ACCEPTED
    m0 = boot.link.mark()
    ack = boot.link.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, ATT_Q)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    mi = boot.link.wait("MESSAGE_INTERVAL", 2.0, since=m0, cond=lambda m: m.message_id == ATT_Q)
    assert mi is not None
    assert abs(mi.interval_us - 20000) <= 2000, mi.interval_us


def test_interval_minus_one_stops(boot):
    assert _interval(boot, ATT_Q, 20000).result == mav.MAV_RESULT_ACCEPTED
    assert boot.link.wait("ATTITUDE_QUATERNION", 2.0, cond=boot.link.from_vehicle) is not None
    ack = _interval(boot, ATT_Q, -1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.5)
    m0 = boot.link.mark()
    time.sleep(1.5)
    assert not boot.link.messages("ATTITUDE_QUATERNION", m0, cond=boot.link.from_vehicle)
    # restore something sensible for the later tests
    assert _interval(boot, ATT_Q, 20000).result == mav.MAV_RESULT_ACCEPTED


def test_local_position_rate(boot):
    """LOCAL_POSITION_NED asked at 30 Hz arrives at 30 Hz: both autopilots run their estimator faster."""
    assert _interval(boot, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / 30).result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    r = boot.link.rate("LOCAL_POSITION_NED", 2.5)
    assert 0.65 * 30 <= r <= 1.35 * 30, f"measured {r:.1f} Hz"


def test_odometry_on_request(boot):
    """PX4: ODOMETRY asked at 30 Hz arrives at >= 20 Hz.  ArduCopter (this build, no visual odometry) has no
    ODOMETRY stream: SET_MESSAGE_INTERVAL is DENIED and nothing comes."""
    ack = _interval(boot, mav.MAVLINK_MSG_ID_ODOMETRY, 1e6 / 30)
    assert ack is not None
    if boot.ardupilot:
        assert ack.result == mav.MAV_RESULT_DENIED, ack.result
        m0 = boot.link.mark()
        boot.link.wait("ODOMETRY", 1.5, since=m0, cond=boot.link.from_vehicle)
        assert not boot.link.messages("ODOMETRY", m0, cond=boot.link.from_vehicle)
        return
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    r = boot.link.rate("ODOMETRY", 2.5)
    assert 20 <= r <= 1.35 * 30, f"measured {r:.1f} Hz"


def test_px4_heartbeat_interval_refused(boot):
    """PX4 refuses to change HEARTBEAT's interval (FAILED); ArduPilot accepts it."""
    ack = _interval(boot, mav.MAVLINK_MSG_ID_HEARTBEAT, 500000)
    assert ack is not None
    if boot.px4:
        assert ack.result == mav.MAV_RESULT_FAILED
    else:
        assert ack.result == mav.MAV_RESULT_ACCEPTED
        assert _interval(boot, mav.MAVLINK_MSG_ID_HEARTBEAT, 1e6).result == mav.MAV_RESULT_ACCEPTED


def test_interval_unknown_message(boot):
    """An id no stream can build (a message the autopilot never sends) is not ACCEPTED."""
    ack = _interval(boot, 12345, 100000)
    assert ack is not None and ack.result != mav.MAV_RESULT_ACCEPTED, ack
