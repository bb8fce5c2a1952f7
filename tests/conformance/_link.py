"""A small MAVLink client for the conformance suite: one pymavlink connection, a reader thread that keeps
every message with its arrival time, a 1 Hz GCS heartbeat, a setpoint streamer and bounded waits.

It speaks to whatever is on the other end (the bundled mock, real PX4, real ArduCopter) in the same way, so
the tests written against it state what a client sees, not how a target is built.  Times are the client's
monotonic clock [s]; the vehicle is addressed by the sysid/compid of its first autopilot HEARTBEAT.
"""

from __future__ import annotations

import math
import os
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # MAVLink 2 from the first frame (ODOMETRY, TIMESYNC extensions)

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402

# PX4 custom_mode = main << 16 | sub << 24 (protocol.md §4)
PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED"}
PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND"}
PX4_OFFBOARD = 6 << 16
PX4_HOLD = (4 << 16) | (3 << 24)
PX4_TAKEOFF = (4 << 16) | (2 << 24)
PX4_LAND = (4 << 16) | (6 << 24)
PX4_POSCTL = 3 << 16
COPTER_MODES = {0: "STABILIZE", 2: "ALT_HOLD", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND", 20: "GUIDED_NOGPS"}
COPTER_GUIDED, COPTER_LAND, COPTER_STABILIZE = 4, 9, 0
PREARM_BIT = 1 << 28  # MAV_SYS_STATUS_PREARM_CHECK

RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                5: "IN_PROGRESS", 6: "CANCELLED"}


def float_to_int32(f: float) -> int:
    """PX4's PARAM_VALUE carries an INT32 bytewise in the float (PARAM_ENCODE_BYTEWISE)."""
    return struct.unpack("<i", struct.pack("<f", f))[0]


def int32_to_float(i: int) -> float:
    return struct.unpack("<f", struct.pack("<i", int(i)))[0]


def text_of(msg) -> str:
    t = msg.text
    return (t.decode(errors="replace") if isinstance(t, (bytes, bytearray)) else str(t)).rstrip("\x00")


@dataclass
class Rx:
    t: float  # client monotonic time of arrival [s]
    msg: object


class Link:
    """One client connection.  ``url``: pymavlink form (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT)."""

    def __init__(self, url: str, *, source_system: int = 255, source_component: int = 190, keep: int = 200000):
        self.url = url
        self.sysid = source_system
        self.compid = source_component
        self.conn = mavutil.mavlink_connection(url, source_system=source_system,
                                               source_component=source_component, dialect="common",
                                               autoreconnect=False)
        self._rx: deque[Rx] = deque(maxlen=keep)
        self._count = 0  # messages ever received (an index that survives the deque's trimming)
        self._cv = threading.Condition()
        self._send_lock = threading.Lock()
        self.sent = 0  # messages sent other than our own GCS HEARTBEAT (commands, setpoints, parameters)
        self.sent_at = 0.0  # client monotonic time of the last of them [s]
        self.opened_at = time.monotonic()
        self._stop = threading.Event()
        self._stream = None  # (factory, period)
        self._stream_lock = threading.Lock()
        self.target_system: int | None = None
        self.target_component: int | None = None
        self.autopilot: int | None = None
        self._threads = [threading.Thread(target=self._read, daemon=True, name="conf-rx"),
                         threading.Thread(target=self._tick, daemon=True, name="conf-tx")]
        for th in self._threads:
            th.start()

    # ---- plumbing ---------------------------------------------------------------------------------------
    def _read(self):
        while not self._stop.is_set():
            try:
                m = self.conn.recv_msg()
            except Exception:  # noqa: BLE001 - a closed socket at shutdown
                if self._stop.is_set():
                    return
                time.sleep(0.01)
                continue
            if m is None:
                time.sleep(0.001)
                continue
            if m.get_type() == "BAD_DATA":
                continue
            if (self.target_system is None and m.get_type() == "HEARTBEAT"
                    and m.autopilot != mav.MAV_AUTOPILOT_INVALID and m.get_srcComponent() == 1):
                self.target_system = m.get_srcSystem()
                self.target_component = m.get_srcComponent()
                self.autopilot = m.autopilot
            with self._cv:
                self._rx.append(Rx(time.monotonic(), m))
                self._count += 1
                self._cv.notify_all()

    def _tick(self):
        """GCS heartbeat at 1 Hz and the setpoint stream at its rate."""
        next_hb = 0.0
        next_sp = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                                                        mav.MAV_STATE_ACTIVE, 3))
                next_hb = now + 1.0
            with self._stream_lock:
                stream = self._stream
            if stream is not None and now >= next_sp:
                factory, period = stream
                try:
                    self.send(factory())
                except Exception:  # noqa: BLE001 - a bad factory must not kill the heartbeat
                    pass
                next_sp = now + period
            time.sleep(0.005)

    def close(self):
        self.stop_stream()
        self._stop.set()
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass
        for th in self._threads:
            th.join(2.0)

    def send(self, msg):
        with self._send_lock:
            self.conn.mav.send(msg)
            if msg.get_msgId() != mav.MAVLINK_MSG_ID_HEARTBEAT:
                self.sent += 1
                self.sent_at = time.monotonic()

    # ---- reception -------------------------------------------------------------------------------------
    def mark(self) -> int:
        """An index: messages received after this call have index >= mark."""
        with self._cv:
            return self._count

    def _since(self, mark: int) -> list[Rx]:
        with self._cv:
            n = len(self._rx)
            first_index = self._count - n
            start = max(0, mark - first_index)
            return list(self._rx)[start:]

    def messages(self, types, since: int = 0, cond=None) -> list:
        types = {types} if isinstance(types, str) else set(types)
        return [r.msg for r in self._since(since)
                if r.msg.get_type() in types and (cond is None or cond(r.msg))]

    def timed(self, types, since: int = 0, cond=None) -> list[Rx]:
        types = {types} if isinstance(types, str) else set(types)
        return [r for r in self._since(since) if r.msg.get_type() in types and (cond is None or cond(r.msg))]

    def wait(self, types, timeout: float, cond=None, since: int | None = None):
        """The first message of ``types`` (received after ``since``, default now) meeting cond, or None."""
        types = {types} if isinstance(types, str) else set(types)
        idx = self.mark() if since is None else since
        deadline = time.monotonic() + timeout
        while True:
            with self._cv:
                n = len(self._rx)
                first = self._count - n
                items = list(self._rx)[max(0, idx - first):]
                idx = self._count
            for r in items:
                if r.msg.get_type() in types and (cond is None or cond(r.msg)):
                    return r.msg
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            with self._cv:
                if self._count == idx:
                    self._cv.wait(min(left, 0.1))

    def from_vehicle(self, m) -> bool:
        return m.get_srcSystem() == self.target_system and m.get_srcComponent() == self.target_component

    def latest(self, msg_type: str, cond=None) -> Rx | None:
        """The newest message of msg_type received so far meeting cond, with its arrival time (None if none)."""
        with self._cv:
            snapshot = list(self._rx)
        for r in reversed(snapshot):
            if r.msg.get_type() == msg_type and (cond is None or cond(r.msg)):
                return r
        return None

    def heartbeat(self, timeout: float = 3.0, since: int | None = None):
        return self.wait("HEARTBEAT", timeout, cond=self.from_vehicle, since=since)

    def statustexts(self, since: int = 0) -> list[str]:
        return [text_of(m) for m in self.messages("STATUSTEXT", since)]

    def rate(self, msg_type: str, seconds: float) -> float:
        """Measured rate [Hz] of msg_type from the vehicle over the next `seconds` (first to last arrival)."""
        m0 = self.mark()
        time.sleep(seconds)
        ts = [r.t for r in self.timed(msg_type, m0, cond=self.from_vehicle)]
        if len(ts) < 2:
            return len(ts) / seconds
        return (len(ts) - 1) / (ts[-1] - ts[0])

    # ---- commands --------------------------------------------------------------------------------------
    def command(self, command: int, *params, target=None, timeout: float = 3.0, retries: int = 2,
                use_int: bool = False, frame: int = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        """COMMAND_LONG (or COMMAND_INT) to the vehicle; the COMMAND_ACK for it, or None after the retries.
        ``target``: (sysid, compid) instead of the vehicle's.  Params: 7 floats (fewer: the rest 0)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        ts, tc = target if target is not None else (self.target_system, self.target_component)
        for attempt in range(retries + 1):
            m0 = self.mark()
            if use_int:
                self.send(mav.MAVLink_command_int_message(ts, tc, frame, command, 0, 0, p[0], p[1], p[2], p[3],
                                                          int(p[4]), int(p[5]), p[6]))
            else:
                self.send(mav.MAVLink_command_long_message(ts, tc, command, attempt, *p))
            ack = self.wait("COMMAND_ACK", timeout / (retries + 1), since=m0,
                            cond=lambda a: a.command == command and a.result != mav.MAV_RESULT_IN_PROGRESS)
            if ack is not None:
                return ack
        return None

    def result(self, command: int, *params, **kw) -> int | None:
        ack = self.command(command, *params, **kw)
        return None if ack is None else ack.result

    # ---- parameters ------------------------------------------------------------------------------------
    def param(self, name: str, timeout: float = 3.0, retries: int = 2):
        """PARAM_VALUE for a PARAM_REQUEST_READ by name, or None."""
        for _ in range(retries + 1):
            m0 = self.mark()
            self.send(mav.MAVLink_param_request_read_message(self.target_system, self.target_component,
                                                             name.encode(), -1))
            pv = self.wait("PARAM_VALUE", timeout / (retries + 1), since=m0, cond=lambda m: _pid(m) == name)
            if pv is not None:
                return pv
        return None

    def set_param(self, name: str, value: float, param_type: int, timeout: float = 3.0, retries: int = 2):
        """PARAM_SET; the PARAM_VALUE echoed for it (the value now held), or None.  INT32 on PX4 is sent
        bytewise; other autopilots take the value as a float (C cast)."""
        if param_type in (mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_UINT32) and self.autopilot == \
                mav.MAV_AUTOPILOT_PX4:
            wire = int32_to_float(int(value))
        else:
            wire = float(value)
        for _ in range(retries + 1):
            m0 = self.mark()
            self.send(mav.MAVLink_param_set_message(self.target_system, self.target_component, name.encode(),
                                                    wire, param_type))
            pv = self.wait("PARAM_VALUE", timeout / (retries + 1), since=m0, cond=lambda m: _pid(m) == name)
            if pv is not None:
                return pv
        return None

    def param_value(self, pv) -> float:
        """The number a PARAM_VALUE carries, decoded the way its autopilot encodes it."""
        if self.autopilot == mav.MAV_AUTOPILOT_PX4 and pv.param_type in (mav.MAV_PARAM_TYPE_INT32,
                                                                         mav.MAV_PARAM_TYPE_UINT32):
            return float(float_to_int32(pv.param_value))
        return float(pv.param_value)

    # ---- setpoint stream -------------------------------------------------------------------------------
    def stream(self, factory, hz: float = 20.0):
        """Send factory() every 1/hz s from the background thread until stop_stream()."""
        with self._stream_lock:
            self._stream = (factory, 1.0 / hz)

    def stop_stream(self):
        with self._stream_lock:
            self._stream = None

    # ---- setpoint builders (MAVLink order: q is w, x, y, z) ---------------------------------------------
    def rates_sp(self, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.5):
        return mav.MAVLink_set_attitude_target_message(0, self.target_system, self.target_component, 128,
                                                       [1.0, 0.0, 0.0, 0.0], roll, pitch, yaw, thrust)

    def attitude_sp(self, roll=0.0, pitch=0.0, yaw=0.0, thrust=0.5):
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
        cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
        q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
             cr * cp * sy - sr * sp * cy]
        return mav.MAVLink_set_attitude_target_message(0, self.target_system, self.target_component, 7, q,
                                                       0.0, 0.0, 0.0, thrust)

    POS_MASK = 0x9F8  # type_mask bits ignore: use x, y, z and yaw (v, a, yaw rate ignored)
    VEL_MASK = 0x9C7  # use vx, vy, vz and yaw
    ACC_MASK = 0x83F  # use ax, ay, az and yaw

    def local_sp(self, mask: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0), yaw=0.0):
        return mav.MAVLink_set_position_target_local_ned_message(0, self.target_system, self.target_component,
                                                                 mav.MAV_FRAME_LOCAL_NED, mask, *pos, *vel, *acc,
                                                                 yaw, 0.0)


def _pid(m) -> str:
    p = m.param_id
    return (p.decode(errors="replace") if isinstance(p, (bytes, bytearray)) else str(p)).rstrip("\x00")


def connect(url: str, timeout: float = 20.0) -> Link:
    deadline = time.monotonic() + timeout
    while True:
        try:
            return Link(url)
        except OSError:  # ArduCopter's TCP port opens a moment after the process starts
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
