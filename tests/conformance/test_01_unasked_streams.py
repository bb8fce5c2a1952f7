"""What the autopilot sends on a fresh client link before the client asks for anything.  Before every module
that asks (the ``boot`` fixture of later modules asks for the streams a client needs; test_00 asks for none),
so that nothing has been requested on the autopilot's link yet."""

from __future__ import annotations

import time

import pytest


# sent unasked on a fresh client link: PX4's onboard link (14540) / ArduCopter SITL's SERIAL0 (TCP 5760)
UNASKED = {"px4": ["GLOBAL_POSITION_INT", "SYS_STATUS", "LOCAL_POSITION_NED", "GPS_RAW_INT", "VFR_HUD",
                   "ATTITUDE_QUATERNION", "ODOMETRY", "HIGHRES_IMU", "EXTENDED_SYS_STATE"],
           "ardupilot": []}
# (ATTITUDE: real PX4 v1.15 sent it unasked in one run and not within 30 s in another: not claimed)
ALL = sorted(UNASKED["px4"])
#: how long a link must have been open, with nothing asked, before "never sent unasked" is concluded [s]
QUIET_S = 3.0


@pytest.mark.parametrize("msg", ALL)
def test_default_streams(target, msg):
    """What arrives before the client asks for anything.  PX4 v1.15's onboard link streams the state
    (ATTITUDE_QUATERNION); ArduCopter SITL's SERIAL0 sends none of these until asked (its SRx
    rates are 0): a client must ask (SET_MESSAGE_INTERVAL, test_03)."""
    if target.notes.get("streams_requested"):
        pytest.skip("streams were already requested on this link")
    link = target.link
    if msg in UNASKED[target.personality]:
        # real PX4 starts its state streams long after its first HEARTBEAT (30-60 s on this loaded machine;
        # SYS_STATUS first, the estimator's later): each waits from the start, so the waits overlap the boot
        assert link.wait(msg, 90.0 if target.real else 5.0, since=0, cond=link.from_vehicle) is not None, \
            f"{target.name}: no {msg} without asking"
    else:
        # absent: nothing of msg since the link opened, over at least QUIET_S (one window for all the
        # parametrized messages of this module's link, not QUIET_S each)
        start = link.opened_at
        if target.px4:  # PX4 streams nothing at first: the window starts when it streams at all
            link.wait("GLOBAL_POSITION_INT", 30.0 if target.real else 5.0, since=0, cond=link.from_vehicle)
            first = link.timed("GLOBAL_POSITION_INT", 0, cond=link.from_vehicle)
            start = first[0].t if first else time.monotonic()
        time.sleep(max(0.0, start + QUIET_S - time.monotonic()))
        assert not link.messages(msg, 0, cond=link.from_vehicle), f"{msg} sent unasked"
