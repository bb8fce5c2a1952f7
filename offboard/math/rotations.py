"""Unit-quaternion and rotation-matrix utilities.

Convention (docs/conventions.md): a quaternion is ``Q = [q1, q2, q3, eta]`` -- scalar LAST, Hamilton product --
and describes the rotation from the body frame (FRD) to the world frame (NED).  ``rot_bi(Q)`` is the
body->inertial matrix, identical to ``scipy.spatial.transform.Rotation.from_quat(Q).as_matrix()``.

All functions are numba ``njit`` kernels so that they can be called both from Python and from the other
compiled kernels (controller, plant).  They take and return float64 numpy arrays and never mutate inputs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

E3 = np.array([0.0, 0.0, 1.0])


@njit(cache=True)
def skew(x):
    """S(x): the cross-product matrix, S(x) @ y == cross(x, y)."""
    out = np.zeros((3, 3))
    out[0, 1] = -x[2]
    out[0, 2] = x[1]
    out[1, 0] = x[2]
    out[1, 2] = -x[0]
    out[2, 0] = -x[1]
    out[2, 1] = x[0]
    return out


@njit(cache=True)
def cross(a, b):
    """Cross product of two 3-vectors (faster than np.cross for tiny arrays)."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def quat_mul(a, b):
    """Hamilton product a (x) b of scalar-last quaternions."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = aw * bx + ax * bw + ay * bz - az * by
    out[1] = aw * by - ax * bz + ay * bw + az * bx
    out[2] = aw * bz + ax * by - ay * bx + az * bw
    out[3] = aw * bw - ax * bx - ay * by - az * bz
    return out


@njit(cache=True)
def quat_conj(q):
    """Conjugate = inverse of a unit quaternion."""
    out = np.empty(4)
    out[0] = -q[0]
    out[1] = -q[1]
    out[2] = -q[2]
    out[3] = q[3]
    return out


@njit(cache=True)
def quat_normalize(q):
    """q / |q|; the identity for a zero (or non-finite-norm) input."""
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    out = np.empty(4)
    if not (n > 1e-12) or not np.isfinite(n):
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 1.0
        return out
    for i in range(4):
        out[i] = q[i] / n
    return out


@njit(cache=True)
def quat_shortest(q):
    """The same rotation with eta >= 0 (the shorter way round): Q and -Q are one attitude."""
    if q[3] < 0.0:
        return -q
    return q.copy()


@njit(cache=True)
def rot_bi(q):
    """R_bi(Q): body->inertial rotation matrix of a unit quaternion [x, y, z, w]."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - z * w)
    r[0, 2] = 2.0 * (x * z + y * w)
    r[1, 0] = 2.0 * (x * y + z * w)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - x * w)
    r[2, 0] = 2.0 * (x * z - y * w)
    r[2, 1] = 2.0 * (y * z + x * w)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return r


@njit(cache=True)
def xi(q):
    """Xi(Q) = [eta I + S(q); -q^T] (4x3), so that Q_dot = 0.5 Xi(Q) Omega (paper, eq. for Q_dot)."""
    out = np.zeros((4, 3))
    s = skew(q[:3])
    for i in range(3):
        for j in range(3):
            out[i, j] = s[i, j]
        out[i, i] += q[3]
        out[3, i] = -q[i]
    return out


@njit(cache=True)
def quat_derivative(q, omega_body):
    """Q_dot = 0.5 Q (x) [Omega; 0] for a body-frame angular velocity Omega [rad/s]."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    a, b, c = omega_body[0], omega_body[1], omega_body[2]
    out = np.empty(4)
    out[0] = 0.5 * (w * a - z * b + y * c)
    out[1] = 0.5 * (z * a + w * b - x * c)
    out[2] = 0.5 * (-y * a + x * b + w * c)
    out[3] = -0.5 * (x * a + y * b + z * c)
    return out


@njit(cache=True)
def quat_from_rot(r):
    """Unit quaternion [x, y, z, w] (eta >= 0) of a rotation matrix (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    q = np.empty(4)
    if tr > 0.0:
        s = np.sqrt(tr + 1.0) * 2.0
        q[3] = 0.25 * s
        q[0] = (r[2, 1] - r[1, 2]) / s
        q[1] = (r[0, 2] - r[2, 0]) / s
        q[2] = (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q[3] = (r[2, 1] - r[1, 2]) / s
        q[0] = 0.25 * s
        q[1] = (r[0, 1] + r[1, 0]) / s
        q[2] = (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q[3] = (r[0, 2] - r[2, 0]) / s
        q[0] = (r[0, 1] + r[1, 0]) / s
        q[1] = 0.25 * s
        q[2] = (r[1, 2] + r[2, 1]) / s
    else:
        s = np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q[3] = (r[1, 0] - r[0, 1]) / s
        q[0] = (r[0, 2] + r[2, 0]) / s
        q[1] = (r[1, 2] + r[2, 1]) / s
        q[2] = 0.25 * s
    return quat_shortest(quat_normalize(q))


@njit(cache=True)
def quat_from_axis_angle(axis, angle):
    """Rotation of `angle` [rad] about the unit vector `axis`."""
    n = np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    out = np.empty(4)
    if n < 1e-15:
        out[:] = 0.0
        out[3] = 1.0
        return out
    s = np.sin(0.5 * angle) / n
    out[0] = axis[0] * s
    out[1] = axis[1] * s
    out[2] = axis[2] * s
    out[3] = np.cos(0.5 * angle)
    return out


@njit(cache=True)
def quat_from_yaw(yaw):
    """Rotation about the NED down axis by `yaw` [rad] (heading, clockwise seen from above)."""
    out = np.zeros(4)
    out[2] = np.sin(0.5 * yaw)
    out[3] = np.cos(0.5 * yaw)
    return out


@njit(cache=True)
def quat_to_euler(q):
    """Aerospace ZYX Euler angles (roll, pitch, yaw) [rad] of a body->NED quaternion (MAVLink ATTITUDE)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    out = np.empty(3)
    out[0] = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    out[1] = np.arcsin(s)
    out[2] = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return out


@njit(cache=True)
def quat_from_euler(roll, pitch, yaw):
    """Body->NED quaternion from aerospace ZYX Euler angles [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    out = np.empty(4)
    out[0] = sr * cp * cy - cr * sp * sy
    out[1] = cr * sp * cy + sr * cp * sy
    out[2] = cr * cp * sy - sr * sp * cy
    out[3] = cr * cp * cy + sr * sp * sy
    return out


@njit(cache=True)
def tilt_angle(q):
    """Angle [rad] between the body down axis and the world down axis."""
    c = 1.0 - 2.0 * (q[0] * q[0] + q[1] * q[1])
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    return np.arccos(c)
