"""The MAVLink mission protocol (upload, download, clear) as a small pure state machine.

Answers what a GCS (QGC, MAVSDK mission_raw, MAVProxy) relies on, per mission type (0 mission, 1 fence,
2 rally; mavlink.io "Mission Protocol"):

* upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) ... each MISSION_ITEM_INT / MISSION_ITEM (seq = the one
  requested) -> the next request ... the last -> MISSION_ACK(ACCEPTED).  An item with another seq is answered
  by requesting the expected one again; an item outside an upload gets MISSION_ACK(INVALID_SEQUENCE); a count
  above ``capacity`` gets MISSION_ACK(NO_SPACE).  COUNT 0 clears the list and is ACKed ACCEPTED.
* download: MISSION_REQUEST_LIST -> MISSION_COUNT(n); MISSION_REQUEST_INT / MISSION_REQUEST(seq) ->
  MISSION_ITEM_INT(seq) (an unknown seq -> MISSION_ACK(INVALID_SEQUENCE)); the GCS's final MISSION_ACK ends it.
* MISSION_CLEAR_ALL -> MISSION_ACK(ACCEPTED).

Not emulated (docs/mock.md): retransmission timers, partial (list) uploads, flying AUTO.MISSION.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mav


@dataclass
class _Upload:
    count: int
    next_seq: int = 0
    items: list = field(default_factory=list)
    sysid: int = 0
    compid: int = 0


class MissionStore:
    """Stored items per mission type and the upload in progress.  ``handle`` returns the replies (message
    objects addressed to the sender) or None if the message is not part of the mission protocol."""

    KINDS = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
             "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK", "MISSION_SET_CURRENT")

    def __init__(self, capacity: int = 500, home_item=None):
        """home_item: ArduPilot keeps home as mission item 0 (a MISSION_ITEM_INT field dict), also after a
        clear; None: PX4 (an empty mission after boot)."""
        self.capacity = capacity
        self.home_item = home_item
        self.items: dict[int, list] = {0: [] if home_item is None else [home_item], 1: [], 2: []}
        self._up: dict[int, _Upload] = {}
        self.current = 0

    def handle(self, msg, sysid: int, compid: int, src_sysid: int, src_compid: int) -> list | None:
        kind = msg.get_type()
        if kind not in self.KINDS:
            return None
        if kind == "MISSION_ACK":
            return []  # the GCS ends a download
        if int(msg.target_system) != sysid or int(msg.target_component) not in (0, compid):
            return []
        mtype = int(getattr(msg, "mission_type", 0))
        ack = lambda t: mav.MAVLink_mission_ack_message(src_sysid, src_compid, t, mtype)  # noqa: E731
        if mtype not in self.items:
            return [ack(mav.MAV_MISSION_UNSUPPORTED)]
        if kind == "MISSION_COUNT":
            n = int(msg.count)
            if n > self.capacity:
                return [ack(mav.MAV_MISSION_NO_SPACE)]
            if n == 0:
                self.items[mtype] = []
                self._up.pop(mtype, None)
                return [ack(mav.MAV_MISSION_ACCEPTED)]
            self._up[mtype] = _Upload(n, sysid=src_sysid, compid=src_compid)
            return [mav.MAVLink_mission_request_int_message(src_sysid, src_compid, 0, mtype)]
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self._up.get(mtype)
            if up is None:
                return [ack(mav.MAV_MISSION_INVALID_SEQUENCE)]
            seq = int(msg.seq)
            if seq != up.next_seq:
                return [mav.MAVLink_mission_request_int_message(src_sysid, src_compid, up.next_seq, mtype)]
            up.items.append(_as_int_item(msg))
            up.next_seq += 1
            if up.next_seq < up.count:
                return [mav.MAVLink_mission_request_int_message(src_sysid, src_compid, up.next_seq, mtype)]
            self.items[mtype] = up.items
            del self._up[mtype]
            if mtype == 0:
                self.current = 0
            return [ack(mav.MAV_MISSION_ACCEPTED)]
        if kind == "MISSION_REQUEST_LIST":
            return [mav.MAVLink_mission_count_message(src_sysid, src_compid, len(self.items[mtype]), mtype)]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            seq = int(msg.seq)
            items = self.items[mtype]
            if not 0 <= seq < len(items):
                return [ack(mav.MAV_MISSION_INVALID_SEQUENCE)]
            it = items[seq]
            return [mav.MAVLink_mission_item_int_message(src_sysid, src_compid, seq, it["frame"], it["command"],
                                                         int(mtype == 0 and seq == self.current),
                                                         it["autocontinue"], *it["params"], it["x"], it["y"],
                                                         it["z"], mtype)]
        if kind == "MISSION_CLEAR_ALL":
            self.items[mtype] = [self.home_item] if (mtype == 0 and self.home_item is not None) else []
            self._up.pop(mtype, None)
            return [ack(mav.MAV_MISSION_ACCEPTED)]
        if kind == "MISSION_SET_CURRENT":
            seq = int(msg.seq)
            if not 0 <= seq < len(self.items[0]):
                return [ack(mav.MAV_MISSION_INVALID_SEQUENCE)]
            self.current = seq
            return [mav.MAVLink_mission_current_message(seq, len(self.items[0]))]
        return []


def _as_int_item(msg) -> dict:
    """An item in MISSION_ITEM_INT form (MISSION_ITEM's float degrees -> degE7 for global frames)."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM" and int(msg.frame) in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                              mav.MAV_FRAME_GLOBAL_TERRAIN_ALT):
        x, y = int(round(float(x) * 1e7)), int(round(float(y) * 1e7))
    elif msg.get_type() == "MISSION_ITEM":
        x, y = int(round(float(x) * 1e4)), int(round(float(y) * 1e4))  # local frames: the INT form's 1e4 scale
    return {"frame": int(msg.frame), "command": int(msg.command), "autocontinue": int(msg.autocontinue),
            "params": (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)),
            "x": int(x), "y": int(y), "z": float(msg.z)}


__all__ = ["MissionStore"]
