"""What the autopilot sends on a fresh client link before the client asks for anything.  First module, so
that nothing has been requested on the link yet (the ``boot`` fixture of later modules asks for the
streams a client needs)."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("msg", ["ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS", "LOCAL_POSITION_NED",
                                 "GPS_RAW_INT", "VFR_HUD"])
def test_default_streams(target, msg):
    """PX4 sends these unasked on its offboard link; ArduCopter SITL's SERIAL0 (TCP 5760) sends none of
    them until asked (SRx stream rates 0): a client must ask (SET_MESSAGE_INTERVAL, test_03)."""
    if target.notes.get("streams_requested"):
        pytest.skip("streams were already requested on this link")
    if target.ardupilot:
        m0 = target.link.mark()
        target.link.wait(msg, 3.0, since=m0, cond=target.link.from_vehicle)
        assert not target.link.messages(msg, m0, cond=target.link.from_vehicle), f"{msg} sent unasked"
        return
    m = target.link.wait(msg, 30.0 if target.real else 5.0, cond=target.link.from_vehicle)  # real: boot
    assert m is not None, f"{target.name}: no {msg} without asking"


@pytest.mark.parametrize("msg", ["ATTITUDE_QUATERNION", "ODOMETRY", "HIGHRES_IMU", "EXTENDED_SYS_STATE"])
def test_px4_onboard_streams(target, msg):
    """PX4's onboard link (14540) streams these unasked."""
    if not target.px4:
        pytest.skip("PX4 onboard-link default streams")
    if target.notes.get("streams_requested"):
        pytest.skip("streams were already requested on this link")
    assert target.link.wait(msg, 30.0 if target.real else 5.0, cond=target.link.from_vehicle) is not None
