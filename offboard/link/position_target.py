"""SET_POSITION_TARGET_LOCAL_NED (#84) from a reference sample: the setpoint of the autopilot's own position
controller (the baseline ``--controller px4`` / ``--controller ardupilot``, offboard/control/autopilot_position.py).

One message carries the whole sample the ASMC is given: position [m], velocity [m/s] and acceleration [m/s^2]
in MAV_FRAME_LOCAL_NED, yaw [rad] and yaw rate [rad/s]; type_mask 0 = use every field (POSITION_TARGET_TYPEMASK:
bits 0-8 ignore x..az, bit 9 FORCE_SET, bit 10 YAW_IGNORE, bit 11 YAW_RATE_IGNORE).  PX4 feeds them to its
trajectory setpoint (position + velocity/acceleration feed-forward, yaw + yawspeed); ArduCopter GUIDED takes
pos + vel + accel as ``set_destination_posvelaccel``.  Jerk and snap have no field: the autopilot's controller
does not use them.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink2

MAV_FRAME_LOCAL_NED = 1
TYPE_MASK_ALL = 0  # position, velocity, acceleration, yaw, yaw rate
POS_IGNORE, VEL_IGNORE, ACC_IGNORE = 0b111, 0b111000, 0b111000000
YAW_IGNORE, YAW_RATE_IGNORE = 1024, 2048


IGNORE_ALL = POS_IGNORE | VEL_IGNORE | ACC_IGNORE | YAW_IGNORE | YAW_RATE_IGNORE


def position_target(ref, *, time_boot_ms: int, target_system: int, target_component: int = 0):
    """The message for a :class:`~offboard.state.Reference`; ValueError on a non-finite field (never sent).
    ``ref=None``: a target that asks for nothing (every field ignored) -- only the answer a lockstep simulator
    waits for while the autopilot flies on its own (a real ArduCopter would take it as "stop")."""
    if ref is None:
        return mavlink2.MAVLink_set_position_target_local_ned_message(
            int(time_boot_ms) & 0xFFFFFFFF, target_system, target_component, MAV_FRAME_LOCAL_NED, IGNORE_ALL,
            *([0.0] * 11))
    p, v, a = ref.p, ref.v, ref.a
    vals = [float(x) for x in (*p, *v, *a, ref.yaw, ref.yaw_rate)]
    if not all(math.isfinite(x) for x in vals):
        raise ValueError(f"refusing to encode a non-finite position target: {vals}")
    return mavlink2.MAVLink_set_position_target_local_ned_message(
        int(time_boot_ms) & 0xFFFFFFFF, target_system, target_component, MAV_FRAME_LOCAL_NED, TYPE_MASK_ALL,
        *vals)


def decode_position_target(msg) -> dict:
    """The fields a receiver uses (None where type_mask says ignore): p, v, a (lists), yaw, yaw_rate."""
    m = int(msg.type_mask)
    return {"frame": int(msg.coordinate_frame),
            "p": None if m & POS_IGNORE == POS_IGNORE else [msg.x, msg.y, msg.z],
            "v": None if m & VEL_IGNORE == VEL_IGNORE else [msg.vx, msg.vy, msg.vz],
            "a": None if m & ACC_IGNORE == ACC_IGNORE else [msg.afx, msg.afy, msg.afz],
            "yaw": None if m & YAW_IGNORE else float(msg.yaw),
            "yaw_rate": None if m & YAW_RATE_IGNORE else float(msg.yaw_rate)}


__all__ = ["position_target", "decode_position_target", "TYPE_MASK_ALL"]
