"""After the flights, on the ground again: the local frame and home a client plans in.  Last, so that the
real EKF has settled (real PX4 reported z = +2.1 m on the ground at the moment it was first ready to arm on
this loaded machine, and about 0 after its first flight)."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mav

#: after a landing real PX4's vertical velocity estimate settles for seconds (0.31 m/s read 1 s after a disarm)
REST_WAIT_S = 15.0


def _vz_at_rest(vehicle, window_s: float = 1.0, timeout_s: float = REST_WAIT_S) -> list[float]:
    """The 1 s means of LOCAL_POSITION_NED.vz [m/s] until one is within 0.1 m/s of 0 or timeout_s passes."""
    link = vehicle.link
    means: list[float] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m0 = link.mark()
        time.sleep(window_s)
        vz = [m.vz for m in link.messages("LOCAL_POSITION_NED", since=m0, cond=link.from_vehicle)]
        assert vz, f"{vehicle.name}: no LOCAL_POSITION_NED in {window_s} s"
        means.append(sum(vz) / len(vz))
        if abs(means[-1]) < 0.1:
            break
    return means


def test_local_frame_zero_on_the_ground(on_ground):
    """LOCAL_POSITION_NED is about the EKF origin near the ground, not a simulation frame: z on the ground is
    within 3 m of 0 and within 1 m of HOME_POSITION.z, and the vehicle at rest reads vz within 0.1 m/s of 0 (a
    1 s mean) within 15 s of its landing.  (Real PX4 SIH's z on the ground drifted: +2.3 m when first ready to
    arm, -0.25 m and +1.46 m after landings; the ground is where home is, not at z = 0.  Its vz read 0.31 m/s
    right after a disarm, in one CI run.)"""
    vehicle = on_ground
    lp = vehicle.local()
    assert abs(lp.z) < 3.0, f"z = {lp.z:.2f} m on the ground"
    hp = vehicle.link.messages("HOME_POSITION", cond=vehicle.link.from_vehicle)
    if hp:
        assert abs(hp[-1].z - lp.z) < 1.0, (hp[-1].z, lp.z)
    means = _vz_at_rest(vehicle)
    assert abs(means[-1]) < 0.1, f"vz 1 s means after the landing: {[round(v, 3) for v in means]} m/s"
    gp = vehicle.link.wait("GLOBAL_POSITION_INT", 3.0, cond=vehicle.link.from_vehicle)
    assert abs(gp.relative_alt) < 1000, f"relative_alt {gp.relative_alt} mm on the ground"


def test_home_position(on_ground):
    """HOME_POSITION on request: ACCEPTED and answered; home lies on the ground level of the local frame
    (its z within 1 m of the landed vehicle's) and at the ground's altitude AMSL."""
    vehicle = on_ground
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
