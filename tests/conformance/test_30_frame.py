"""After the flights, on the ground again: the local frame and home a client plans in.  Last, so that the
real EKF has settled (real PX4 reported z = +2.1 m on the ground at the moment it was first ready to arm on
this loaded machine, and about 0 after its first flight)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav


def test_local_frame_zero_on_the_ground(vehicle):
    """LOCAL_POSITION_NED is about the EKF origin / home: z ~ 0 on the ground (not a simulation frame)."""
    lp = vehicle.local()
    assert abs(lp.z) < 0.5, f"z = {lp.z:.2f} m on the ground"
    assert abs(lp.vz) < 0.2
    gp = vehicle.link.wait("GLOBAL_POSITION_INT", 3.0, cond=vehicle.link.from_vehicle)
    assert abs(gp.relative_alt) < 500, f"relative_alt {gp.relative_alt} mm on the ground"


def test_home_position(vehicle):
    """HOME_POSITION on request: ACCEPTED and answered; home lies on the ground level of the local frame
    (its z within 1 m of the landed vehicle's) and at the ground's altitude AMSL."""
    link = vehicle.link
    m0 = link.mark()
    ack = link.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    hp = link.wait("HOME_POSITION", 3.0, since=m0, cond=link.from_vehicle)
    assert hp is not None
    lp = vehicle.local()
    assert abs(hp.z - lp.z) < 1.0, (hp.z, lp.z)
    gp = link.wait("GLOBAL_POSITION_INT", 3.0, cond=link.from_vehicle)
    assert abs(hp.altitude - gp.alt) < 1500, (hp.altitude, gp.alt)
