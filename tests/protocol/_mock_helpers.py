"""Helpers for the mock's protocol tests: a tiny fake autopilot, pymavlink clients, bounded waits."""

from __future__ import annotations

import math
import os
import socket
import time

os.environ.setdefault("MAVLINK20", "1")  # pymavlink clients speak MAVLink 2 from the first frame

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from offboard.link.frames import to_mavlink_quat  # noqa: E402
from sitl_mock.autopilot.base import Outcome, Reply, SetInterval  # noqa: E402


class FakeAutopilot:
    """The smallest personality the server can run: arm/disarm, SET_MESSAGE_INTERVAL, body-rate setpoints,
    two telemetry streams.  Transport tests use it so that they do not depend on the PX4 personality."""

    name = "fake"

    def __init__(self, vehicle, sysid=1, compid=1, params=None):
        self.vehicle = vehicle
        self.sysid = sysid
        self.compid = compid
        self.armed = False
        self.sp = None
        self.steps = 0

    def handle(self, msg, now, source):
        t = msg.get_type()
        if t == "COMMAND_LONG":
            if msg.target_system != self.sysid:
                return Outcome(rejected=f"COMMAND_LONG for system {msg.target_system}")
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                if not math.isfinite(msg.param1):
                    return Outcome(replies=[Reply(self._ack(msg, source, mavlink.MAV_RESULT_DENIED),
                                                  source.link)], rejected="ARM_DISARM param1 not finite")
                self.armed = round(msg.param1) == 1
                return Outcome(replies=[Reply(self._ack(msg, source, 0), source.link)])
            if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                return Outcome(replies=[Reply(self._ack(msg, source, 0), source.link)],
                               intervals=[SetInterval(source.link, int(msg.param1), msg.param2)])
            return Outcome(replies=[Reply(self._ack(msg, source, mavlink.MAV_RESULT_UNSUPPORTED), source.link)])
        if t == "SET_ATTITUDE_TARGET":
            vals = [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate, msg.thrust]
            if not all(math.isfinite(v) for v in vals):
                return Outcome(rejected="SET_ATTITUDE_TARGET with a non-finite rate or thrust")
            self.sp = vals
        return Outcome()

    def _ack(self, msg, source, result):
        return mavlink.MAVLink_command_ack_message(msg.command, result, 0, 0, source.sysid, source.compid)

    def step(self, now):
        self.steps += 1
        if self.armed and self.sp is not None:
            self.vehicle.command_rates(self.sp[:3], self.sp[3])
        else:
            self.vehicle.command_rates([0.0, 0.0, 0.0], 0.0)
        return Outcome()

    def heartbeat(self, now):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base,
                                                 6 << 16, 4 if self.armed else 3, 3)

    def default_streams(self):
        return {mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0}

    def telemetry(self, msg_id, now):
        s = self.vehicle.true_state()
        ms = int(now * 1000)
        if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            w, x, y, z = to_mavlink_quat(s.q)
            return mavlink.MAVLink_attitude_quaternion_message(ms, w, x, y, z, *map(float, s.w))
        if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return mavlink.MAVLink_local_position_ned_message(ms, *map(float, s.p), *map(float, s.v))
        return None


def fake_factory(vehicle, sysid, compid, params):
    return FakeAutopilot(vehicle, sysid, compid, params)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def connect(url: str, source_system: int = 255, source_component: int = 190):
    """A pymavlink connection (MAVLink 2).  Always use conn.mav fresh: mavutil replaces it on upgrade."""
    return mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component,
                                      dialect="common", autoreconnect=False)


def recv(conn, types, timeout: float, cond=None):
    """The next message of the given type(s) within timeout seconds (None if none)."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        m = conn.recv_match(type=types, blocking=True, timeout=min(left, 0.2))
        if m is not None and (cond is None or cond(m)):
            return m


def wait_for(pred, timeout: float, interval: float = 0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(interval)
    return pred()


def autopilot_factory():
    """None (the server's make_autopilot('px4', ...)) once the PX4 personality exists, else the fake."""
    try:
        import sitl_mock.autopilot.px4  # noqa: F401
        from sitl_mock.autopilot import make_autopilot  # noqa: F401
    except ImportError:
        return fake_factory
    return None


def state_vector(srv):
    """The vehicle's true state [p, v, q, w] as one array (call through srv.call for a consistent read)."""
    import numpy as np
    s = srv.vehicle.true_state()
    return np.concatenate([s.p, s.v, s.q, s.w])
