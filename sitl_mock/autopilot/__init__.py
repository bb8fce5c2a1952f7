"""Autopilot personalities of the mock: pure state machines behind the interface in ``base.py``.

    ap = make_autopilot("px4", vehicle, sysid=1, compid=1, params={"COM_OF_LOSS_T": 0.5})
    out = ap.handle(msg, now, Source(link, sysid, compid))   # every decoded message
    out = ap.step(now)                                        # before each physics step, then vehicle.advance()
    ap.heartbeat(now); ap.telemetry(msg_id, now); ap.default_streams()

See docs/mock.md ("Autopilot behaviour") for what each personality emulates and where it comes from.
"""

from __future__ import annotations

from sitl_mock.autopilot.base import Autopilot, Outcome, Reply, SetInterval, Source

PERSONALITIES = ("px4", "ardupilot")


def make_autopilot(personality: str, vehicle, **kw):
    """A PX4Autopilot or ArduPilotAutopilot for vehicle; kw go to its constructor (sysid, compid, params, ...)."""
    if personality == "px4":
        from sitl_mock.autopilot.px4 import PX4Autopilot
        return PX4Autopilot(vehicle, **kw)
    if personality == "ardupilot":
        from sitl_mock.autopilot.ardupilot import ArduPilotAutopilot
        return ArduPilotAutopilot(vehicle, **kw)
    raise ValueError(f"unknown autopilot personality {personality!r} (choose from: {', '.join(PERSONALITIES)})")


__all__ = ["make_autopilot", "PERSONALITIES", "Autopilot", "Outcome", "Reply", "SetInterval", "Source"]
