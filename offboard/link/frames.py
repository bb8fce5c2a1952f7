"""The single conversion between our scalar-last quaternions and MAVLink's scalar-first ones.

MAVLink (ATTITUDE_QUATERNION q1..q4, ODOMETRY.q, SET_ATTITUDE_TARGET.q) orders a quaternion w, x, y, z and
describes the same body FRD -> local NED rotation we use; only the order differs.  Nothing else in the
project reorders quaternion components.
"""

from __future__ import annotations

import numpy as np


def to_mavlink_quat(q_xyzw) -> list[float]:
    """[x, y, z, w] (ours) -> [w, x, y, z] (MAVLink), as plain floats for the encoder."""
    x, y, z, w = (float(c) for c in q_xyzw)
    return [w, x, y, z]


def from_mavlink_quat(q_wxyz) -> np.ndarray:
    """[w, x, y, z] (MAVLink) -> [x, y, z, w] (ours), normalized; raises ValueError if not a rotation."""
    w, x, y, z = (float(c) for c in q_wxyz)
    q = np.array([x, y, z, w])
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 0.5:
        raise ValueError(f"not a unit quaternion (w, x, y, z) = {tuple(q_wxyz)!r}")
    return q / n
