"""The mock's link boundary: MAVLink's scalar-first quaternions <-> the mock's scalar-last ones.

MAVLink (ATTITUDE_QUATERNION q1..q4, ODOMETRY.q, SET_ATTITUDE_TARGET.q, HOME_POSITION.q) orders a quaternion
w, x, y, z, body FRD -> local NED (common.xml).  The mock keeps its own copy of this conversion (the app has its
own in offboard/link/frames.py): the two are tested separately against the message definition.
"""

from __future__ import annotations

import math

import numpy as np


def quat_to_wire(q_xyzw) -> list[float]:
    """[x, y, z, w] (mock) -> [w, x, y, z] (MAVLink) as plain floats for the encoder."""
    return [float(q_xyzw[3]), float(q_xyzw[0]), float(q_xyzw[1]), float(q_xyzw[2])]


def quat_from_wire(q_wxyz) -> np.ndarray:
    """[w, x, y, z] (MAVLink) -> [x, y, z, w], normalized; ValueError if it is not a rotation (|q| < 0.5 or NaN)."""
    w, x, y, z = (float(c) for c in q_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n < 0.5:
        raise ValueError(f"not a unit quaternion (w, x, y, z) = {tuple(q_wxyz)!r}")
    return np.array([x, y, z, w]) / n


__all__ = ["quat_to_wire", "quat_from_wire"]
