"""The interface between the mock's autopilot personalities (pure state machines) and its MAVLink server.

An :class:`Autopilot` owns the emulated flight-control logic of one vehicle: modes, arming, failsafes,
parameters, command handling, the navigation controller of the autopilot's own modes (hold, take-off, land),
and the telemetry it publishes.  It never touches a socket or a clock: the server passes every decoded message
in with the current *vehicle* time, calls :meth:`Autopilot.step` before each physics step, and sends what the
autopilot returns.  That keeps every behaviour testable without networking and the whole mock deterministic.

Message objects are pymavlink's (``pymavlink.dialects.v20.common``); outgoing ones are built unpacked (for
example ``common.MAVLink_command_ack_message(...)``) and the server packs them with the vehicle's own
sysid/compid on the link they are addressed to.

Time: ``now`` is vehicle time in seconds since boot (the simulation clock; with --speed or lockstep it is not
wall time).  ``time_boot_ms`` fields are ``int(now * 1000)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol


@dataclass(frozen=True)
class Source:
    """Where a message came from: the server's link index and the sender's MAVLink ids."""

    link: int
    sysid: int
    compid: int


@dataclass(frozen=True)
class Reply:
    """A message to send.  ``link``: the link index, or None for every link (broadcast, e.g. STATUSTEXT)."""

    msg: object
    link: int | None = None


@dataclass(frozen=True)
class SetInterval:
    """An effect of SET_MESSAGE_INTERVAL / REQUEST_MESSAGE on the server's per-link stream table.

    interval_us: > 0 the new period; 0 back to the personality's default rate; -1 stop the stream.
    """

    link: int
    msg_id: int
    interval_us: float


@dataclass
class Outcome:
    """What handling one message or one step produced: replies to send and stream-table changes."""

    replies: list[Reply] = field(default_factory=list)
    intervals: list[SetInterval] = field(default_factory=list)
    rejected: str | None = None  # why the message was dropped, for the server's log (None: accepted)


class Autopilot(Protocol):
    """What the server needs from a personality (sitl_mock/autopilot/px4.py, ardupilot.py)."""

    sysid: int
    compid: int
    name: str  # "px4" | "ardupilot"

    def handle(self, msg, now: float, source: Source) -> Outcome:
        """React to one decoded, CRC-valid message.  Messages for another system are ignored (Outcome with
        ``rejected`` set), NaN/inf fields in setpoints or commands are refused without touching the vehicle."""

    def step(self, now: float) -> Outcome:
        """Advance the autopilot's logic to ``now`` (mode machine, failsafes, land detector, its own
        navigation controller) and set the vehicle's commands for the next physics step."""

    def heartbeat(self, now: float):
        """The HEARTBEAT this autopilot sends now (type, autopilot, base_mode, custom_mode, system_status)."""

    def default_streams(self) -> dict[int, float]:
        """Message id -> default rate [Hz] on a link of this personality (0 = not streamed by default)."""

    def telemetry(self, msg_id: int, now: float):
        """Build message ``msg_id`` from the current vehicle state, or None if this autopilot cannot."""
