"""The mock's own rotation kernels (it shares no code with the app, so a sign error cannot cancel out).

Convention (the project's, docs/conventions.md): quaternion ``[x, y, z, w]`` -- scalar last, Hamilton product --
rotating body FRD vectors into world NED.  ``rot_bi(q) @ v_body = v_ned``.  Checked against
``scipy.spatial.transform.Rotation`` in tests/unit/test_mock_rotations.py (an implementation neither package owns).

numba ``njit`` kernels: callable from Python and from the plant's compiled step.  Inputs are never mutated.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def cross(a, b):
    """a x b for 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def quat_mul(p, q):
    """Hamilton product p (x) q, both [x, y, z, w]: rotating by q first, then by p."""
    pv = p[:3]
    qv = q[:3]
    w = p[3] * q[3] - (pv[0] * qv[0] + pv[1] * qv[1] + pv[2] * qv[2])
    c = cross(pv, qv)
    out = np.empty(4)
    for i in range(3):
        out[i] = p[3] * qv[i] + q[3] * pv[i] + c[i]
    out[3] = w
    return out


@njit(cache=True)
def quat_conj(q):
    """The inverse rotation of a unit quaternion."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


@njit(cache=True)
def quat_normalize(q):
    """q / |q|; identity if |q| is zero or not finite."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not (n > 1e-12) or not math.isfinite(n):
        return np.array([0.0, 0.0, 0.0, 1.0])
    return q / n


@njit(cache=True)
def rot_bi(q):
    """Body -> NED rotation matrix of q = [x, y, z, w] (R = (w^2 - v.v) I + 2 v v^T + 2 w [v]x)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    s = w * w - (x * x + y * y + z * z)
    r = np.empty((3, 3))
    v = np.array([x, y, z])
    for i in range(3):
        for j in range(3):
            r[i, j] = 2.0 * v[i] * v[j]
        r[i, i] += s
    r[0, 1] -= 2.0 * w * z
    r[1, 0] += 2.0 * w * z
    r[0, 2] += 2.0 * w * y
    r[2, 0] -= 2.0 * w * y
    r[1, 2] -= 2.0 * w * x
    r[2, 1] += 2.0 * w * x
    return r


@njit(cache=True)
def quat_from_axis_angle(axis, angle):
    """Rotation by ``angle`` [rad] about ``axis`` (normalized here; identity for a zero axis)."""
    n = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    if n < 1e-15:
        return np.array([0.0, 0.0, 0.0, 1.0])
    s = math.sin(0.5 * angle) / n
    return np.array([axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle)])


@njit(cache=True)
def quat_from_euler(roll, pitch, yaw):
    """ZYX (yaw, then pitch, then roll; aeronautical, body FRD -> NED) Euler angles [rad] -> quaternion."""
    qz = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    qy = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch)
    qx = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), roll)
    return quat_mul(quat_mul(qz, qy), qx)


@njit(cache=True)
def quat_from_yaw(yaw):
    """Level attitude with heading ``yaw`` [rad] (about NED down)."""
    return np.array([0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)])


@njit(cache=True)
def quat_to_euler(q):
    """[roll, pitch, yaw] [rad] (ZYX) of q, read off the rotation matrix."""
    r = rot_bi(q)
    pitch = math.asin(min(1.0, max(-1.0, -r[2, 0])))
    roll = math.atan2(r[2, 1], r[2, 2])
    yaw = math.atan2(r[1, 0], r[0, 0])
    return np.array([roll, pitch, yaw])


@njit(cache=True)
def tilt_angle(q):
    """Angle [rad] between body z (down) and NED down: acos(R[2, 2])."""
    x, y = q[0], q[1]
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    c = 1.0 - 2.0 * (x * x + y * y) / n2
    return math.acos(min(1.0, max(-1.0, c)))


__all__ = ["cross", "quat_mul", "quat_conj", "quat_normalize", "rot_bi", "quat_from_axis_angle",
           "quat_from_euler", "quat_from_yaw", "quat_to_euler", "tilt_angle"]
