"""MAVLink messages <-> our records: the only place that knows MAVLink field order, w-first quaternions and
normalized thrust.

In: ``StateAssembler`` builds a :class:`~offboard.state.VehicleState` (scalar-last, NED/FRD, vehicle time) from
ODOMETRY, or from ATTITUDE_QUATERNION + LOCAL_POSITION_NED, rejecting (and counting, by reason) samples with
non-finite fields, a non-unit quaternion or a frame we do not understand.
Out: ``attitude_target`` encodes a body-rate + thrust command as SET_ATTITUDE_TARGET with type_mask 128
(ATTITUDE_IGNORE: PX4 then runs only its rate loop; protocol.md section 2) and thrust in [0, 1] through the
explicit thrust model.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from offboard.control.thrust_model import ThrustModel
from offboard.link.frames import from_mavlink_quat, to_mavlink_quat
from offboard.state import VehicleState

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_FRD = 12
MAV_FRAME_LOCAL_FRD = 20
ATTITUDE_IGNORE = 128
THROTTLE_IGNORE = 64
IDENTITY_WXYZ = (1.0, 0.0, 0.0, 0.0)

# ODOMETRY straight from its frame (StateAssembler.odometry_frame): the wire layout is pymavlink's own for the
# message (fields sorted by size: time_usec, x y z, q[4] w-first, vx vy vz, rates, 2 x 21 covariances, then the
# uint8 frame ids), the CRC is MAVLink's X.25 with the message's CRC_EXTRA (fastcrc, as pymavlink uses it)
_ODO = mavlink2.MAVLink_odometry_message
_ODO_PREFIX = "<Qfff4fffffff21f21f"
try:
    from fastcrc import crc16 as _crc16

    _MCRF4XX = _crc16.mcrf4xx
except Exception:  # noqa: BLE001 - no fastcrc: the generic decode does it
    _MCRF4XX = None
if _MCRF4XX is None or not _ODO.unpacker.format.startswith(_ODO_PREFIX + "BB"):
    _ODO_FAST = False
else:
    _ODO_FAST = True
    _ODO_HEAD = struct.Struct("<Q13f")  # time_usec, x, y, z, q (w, x, y, z), vx, vy, vz, roll/pitch/yaw speed
    _ODO_FRAME_ID = struct.calcsize(_ODO_PREFIX)  # offset of frame_id; child_frame_id follows
    _ODO_NEED = _ODO_FRAME_ID + 5  # frame_id, child_frame_id, reset_counter, estimator_type, quality (int8)
    _ODO_COV = struct.Struct("<7f")  # pose_covariance[0:7]: [0] var x, [6] var y [m^2]
    _ODO_CRC_EXTRA = bytes((_ODO.crc_extra,))
#: odometry_frame's answers besides a state: not for this decoder (use the generic one), and a bad CRC
NOT_HANDLED, BAD_CRC = "not handled", "bad crc"


def _finite(*xs) -> bool:
    isf = math.isfinite
    for x in xs:
        if not isf(x):
            return False
    return True


@dataclass
class StateAssembler:
    """Vehicle state from the autopilot's telemetry (see the module docstring).

    max_skew_s: attitude and position older than each other by more than this are not combined.
    ``latest``/``latest_rx``: the newest complete state and its receive time (the caller's clock).
    """

    max_skew_s: float = 0.05
    latest: VehicleState | None = None
    latest_rx: float = -math.inf
    source: str = ""
    rejected: dict = field(default_factory=dict)
    _att: tuple | None = None  # (t, q, w)
    _pos: tuple | None = None  # (t, p, v)

    def _reject(self, why: str) -> None:
        self.rejected[why] = self.rejected.get(why, 0) + 1

    def handle(self, msg, t_rx: float) -> VehicleState | None:
        """Feed one message; returns the new state when this message completed one, else None."""
        kind = msg.get_type()
        if kind == "ODOMETRY":
            return self._odometry(msg, t_rx)
        if kind == "ATTITUDE_QUATERNION":
            vals = (msg.q1, msg.q2, msg.q3, msg.q4, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            if not _finite(*vals):
                self._reject("ATTITUDE_QUATERNION: non-finite field")
                return None
            try:
                q = from_mavlink_quat(vals[:4])
            except ValueError:
                self._reject("ATTITUDE_QUATERNION: not a unit quaternion")
                return None
            self._att = (msg.time_boot_ms * 1e-3, q, np.array(vals[4:7], dtype=float))
        elif kind == "LOCAL_POSITION_NED":
            vals = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
            if not _finite(*vals):
                self._reject("LOCAL_POSITION_NED: non-finite field")
                return None
            self._pos = (msg.time_boot_ms * 1e-3, np.array(vals[:3], dtype=float), np.array(vals[3:], dtype=float))
        else:
            return None
        if self._att is None or self._pos is None:
            return None
        if abs(self._att[0] - self._pos[0]) > self.max_skew_s:
            return None  # wait for the other half of a consistent pair
        t = max(self._att[0], self._pos[0])
        st = VehicleState(t, self._pos[1].copy(), self._pos[2].copy(), self._att[1].copy(), self._att[2].copy())
        return self._publish(st, t_rx, "ATTITUDE_QUATERNION+LOCAL_POSITION_NED")

    def _odometry(self, msg, t_rx: float) -> VehicleState | None:
        vals = (msg.time_usec, msg.x, msg.y, msg.z, *msg.q, msg.vx, msg.vy, msg.vz, msg.rollspeed, msg.pitchspeed,
                msg.yawspeed)
        return self._odometry_values(vals, msg.frame_id, msg.child_frame_id, t_rx)

    def odometry_frame(self, frame: bytes, t_rx: float):
        """ODOMETRY from its raw MAVLink 2 frame, without the generic decode (~10x faster: struct on the
        payload's first 60 bytes and the two frame ids); the same checks as the decoded message.  Returns the
        new state, None (rejected, counted), BAD_CRC, or NOT_HANDLED (a signed frame, or no fastcrc: decode it
        the generic way)."""
        if not _ODO_FAST or frame[0] != 0xFD or frame[2] & 1:
            return NOT_HANDLED
        n = frame[1]
        if len(frame) != n + 12:
            return NOT_HANDLED
        crc = _MCRF4XX(_ODO_CRC_EXTRA, _MCRF4XX(frame[1:10 + n]))
        if crc != frame[10 + n] | frame[11 + n] << 8:
            return BAD_CRC
        payload = frame[10:10 + n]
        if n < _ODO_NEED:
            payload = payload + bytes(_ODO_NEED - n)  # MAVLink 2 drops the payload's trailing zeros
        vals = _ODO_HEAD.unpack_from(payload, 0)
        cov = _ODO_COV.unpack_from(payload, _ODO_HEAD.size)
        q8 = payload[_ODO_FRAME_ID + 4]
        # quality, var x, var y, reset_counter: what the link's estimator watch needs (vehicle._watch_frame)
        self.odometry_extra = (q8 - 256 if q8 > 127 else q8, cov[0], cov[6], payload[_ODO_FRAME_ID + 2])
        return self._odometry_values(vals, payload[_ODO_FRAME_ID], payload[_ODO_FRAME_ID + 1], t_rx)

    def _odometry_values(self, vals, frame_id: int, child_frame_id: int, t_rx: float) -> VehicleState | None:
        """vals: time_usec, x, y, z, q (w, x, y, z), vx, vy, vz, rollspeed, pitchspeed, yawspeed."""
        if not _finite(*vals[1:]):
            self._reject("ODOMETRY: non-finite field")
            return None
        if frame_id not in (MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_FRD):
            self._reject(f"ODOMETRY: pose frame_id {frame_id} (need LOCAL_NED)")
            return None
        try:
            q = from_mavlink_quat(vals[4:8])
        except ValueError:
            self._reject("ODOMETRY: not a unit quaternion")
            return None
        v = np.array(vals[8:11], dtype=float)
        if child_frame_id in (MAV_FRAME_BODY_FRD, MAV_FRAME_BODY_NED):
            from offboard.math.rotations import rot_bi

            v = rot_bi(q) @ v  # body-frame twist -> NED
        elif child_frame_id not in (MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_FRD):
            self._reject(f"ODOMETRY: child_frame_id {child_frame_id} (need LOCAL_NED or BODY_FRD)")
            return None
        st = VehicleState(vals[0] * 1e-6, np.array(vals[1:4], dtype=float), v, q, np.array(vals[11:14], dtype=float))
        return self._publish(st, t_rx, "ODOMETRY")

    def _publish(self, st: VehicleState, t_rx: float, source: str) -> VehicleState:
        self.latest, self.latest_rx, self.source = st, t_rx, source
        return st

    def age(self, now: float) -> float:
        """Seconds (caller's clock) since the newest complete state arrived (inf if none yet)."""
        return now - self.latest_rx


def attitude_target(rates_rad_s, thrust_n: float, thrust_model: ThrustModel, *, time_boot_ms: int,
                    target_system: int, target_component: int = 0):
    """SET_ATTITUDE_TARGET for body rates [rad/s, FRD] + collective thrust [N]; raises ValueError on non-finite
    input (a NaN must never reach the autopilot: the caller falls back to a safe command)."""
    r = [float(x) for x in rates_rad_s]
    if not _finite(*r, thrust_n):
        raise ValueError(f"refusing to encode a non-finite setpoint: rates {r}, thrust {thrust_n} N")
    u = thrust_model.to_normalized(thrust_n)
    return mavlink2.MAVLink_set_attitude_target_message(
        int(time_boot_ms) & 0xFFFFFFFF, target_system, target_component, ATTITUDE_IGNORE, list(IDENTITY_WXYZ),
        r[0], r[1], r[2], u)


def decode_attitude_target(msg) -> tuple[np.ndarray | None, np.ndarray | None, float | None]:
    """(q scalar-last or None if ignored, body rates or None if roll/pitch ignored, thrust or None)."""
    q = None if msg.type_mask & ATTITUDE_IGNORE else from_mavlink_quat(msg.q)
    rates = None if (msg.type_mask & 0b11) else np.array((msg.body_roll_rate, msg.body_pitch_rate,
                                                            msg.body_yaw_rate if not msg.type_mask & 4 else math.nan))
    thrust = None if msg.type_mask & THROTTLE_IGNORE else float(msg.thrust)
    return q, rates, thrust



# MAV_PARAM_TYPE values of the integer types (common.xml)
INTEGER_PARAM_TYPES = frozenset((1, 2, 3, 4, 5, 6, 7, 8))


def decode_param_value(value: float, param_type: int, *, bytewise: bool) -> float:
    """PARAM_VALUE.param_value as a number.  PX4 sends integer parameters bytewise (the int's four bytes in the
    float field, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot casts them (C cast)."""
    if bytewise and int(param_type) in INTEGER_PARAM_TYPES:
        raw = struct.pack("<f", float(value))
        if int(param_type) in (1, 3, 5, 7):  # unsigned
            return float(struct.unpack("<I", raw)[0])
        return float(struct.unpack("<i", raw)[0])
    return float(value)


__all__ = ["StateAssembler", "attitude_target", "decode_attitude_target", "decode_param_value", "to_mavlink_quat"]
