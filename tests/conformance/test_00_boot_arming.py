"""Arming while the autopilot is still booting (EKF without a position): refused with a reason in a
STATUSTEXT, not ACCEPTED and then something else.  The first module, so that on the real autopilots it falls
inside their boot phase (a real PX4 starts its state streams 30-60 s after its first HEARTBEAT, about when it is
ready: test_01, which waits for them, used to take the whole boot); skipped when the target is already ready
(e.g. the mock's 1 s boot phase).  It asks for no stream (fixture ``unasked``): test_01 then still sees the
autopilot's defaults."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav


def test_arm_refused_before_position_estimate(unasked):
    boot = unasked
    if boot.ready():
        pytest.skip(f"{boot.name} is already ready to arm ({boot.since_start():.0f} s after start)")
    if boot.ardupilot:  # GUIDED needs a position estimate: what a companion computer arms in
        ack = boot.set_mode("offboard")
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    m0 = boot.link.mark()
    ack = boot.arm()
    assert ack is not None, "arming unanswered"
    expected = mav.MAV_RESULT_TEMPORARILY_REJECTED if boot.px4 else mav.MAV_RESULT_FAILED
    assert ack.result == expected, f"result {ack.result} before the EKF has a position"
    assert not boot.wait_armed(True, 1.0), "armed although the arm command was refused"
    texts = boot.link.statustexts(m0)
    boot.link.wait("STATUSTEXT", 1.0, since=m0)
    texts = boot.link.statustexts(m0)
    assert texts, "no STATUSTEXT explains the refusal"
    if boot.ardupilot:
        assert any(t.startswith(("PreArm:", "Arm:")) for t in texts), texts
        # back to the boot mode (STABILIZE): later modules read the mode the autopilot boots in
        ack = boot.set_mode("stabilize")
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
        assert boot.wait_mode(0, 3.0), "did not return to STABILIZE"
