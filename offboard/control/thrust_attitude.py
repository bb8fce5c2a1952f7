"""Virtual force F -> collective thrust T and desired attitude Q_d, with limits and analytic derivatives.

Paper: F = T R_bi(Q_d) e3 ("Virtual Control Force Design").  The printed solution (q_d3 = 0)

    T = |F|,  eta_d = sqrt(0.5 + F3 / (2 T)),  q_d1 = -F2 / (2 T eta_d),  q_d2 = F1 / (2 T eta_d)

is the minimal tilt taking the body z axis onto b = F/|F|.  With a desired yaw psi we compose

    Q_d = Q_z(psi) (x) Q_tilt(R_z(psi)^T b)                                     (docs/theory.md, eq. T1)

so that R_bi(Q_d) e3 = b still holds and psi = 0 reduces exactly to the printed formula.

Limits (docs/theory.md, "Saturation"): the thrust axis is kept within ``tilt_max`` of vertical by shrinking
the horizontal part of F (vertical priority, as PX4 does); a demand with F3 below a small floor (the vehicle
would have to point its thrust downwards) is raised to that floor; the magnitude is clamped to
[T_min, T_max].  The outputs report which limit acted, so adaptation can freeze.

The torque law needs Omega_d and Omega_d_dot, the angular velocity of Q_d and its derivative.  We propagate
second-order jets (value, first, second time derivative) of F through every operation above -- including
the limiter -- and recover them exactly from  [Omega_d; 0] = 2 Q_d* (x) Q_d_dot  and
[Omega_d_dot; 0] = 2 (Q_d_dot* (x) Q_d_dot + Q_d* (x) Q_d_ddot).  Tested against finite differences.

A jet of a scalar is a tuple (value, d/dt, d2/dt2); of a vector, an array (3, n) with those rows.
"""

from __future__ import annotations

import numpy as np
from numba import njit


F3_FLOOR_N = 1e-3  # smallest vertical component of F we accept [N]; below: the demand is "inverted"


@njit(cache=True)
def jet_mul(a, b):
    """Product of two scalar jets (tuples)."""
    return (a[0] * b[0], a[1] * b[0] + a[0] * b[1], a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2])


@njit(cache=True)
def jet_div(a, b):
    """Quotient a / b of two scalar jets (b[0] != 0)."""
    q0 = a[0] / b[0]
    q1 = (a[1] - q0 * b[1]) / b[0]
    q2 = (a[2] - 2.0 * q1 * b[1] - q0 * b[2]) / b[0]
    return (q0, q1, q2)


@njit(cache=True)
def jet_sqrt(a):
    """Square root of a positive scalar jet."""
    r0 = np.sqrt(a[0])
    r1 = a[1] / (2.0 * r0)
    return (r0, r1, (a[2] - 2.0 * r1 * r1) / (2.0 * r0))


@njit(cache=True)
def jet_norm(v):
    """Euclidean norm (scalar jet) of a vector jet v (3, n) with non-zero value."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    for i in range(v.shape[1]):
        s0 += v[0, i] * v[0, i]
        s1 += 2.0 * v[0, i] * v[1, i]
        s2 += 2.0 * (v[1, i] * v[1, i] + v[0, i] * v[2, i])
    return jet_sqrt((s0, s1, s2))


@njit(cache=True)
def jet_scale(v, s):
    """Vector jet times scalar jet (a new array)."""
    out = np.empty_like(v)
    for i in range(v.shape[1]):
        out[0, i] = v[0, i] * s[0]
        out[1, i] = v[1, i] * s[0] + v[0, i] * s[1]
        out[2, i] = v[2, i] * s[0] + 2.0 * v[1, i] * s[1] + v[0, i] * s[2]
    return out


@njit(cache=True)
def jet_clip_norm(v, limit):
    """v * min(1, limit/|v|) as a jet (the saturation that bounds S and the coupling term); a new array."""
    n0 = 0.0
    for i in range(v.shape[1]):
        n0 += v[0, i] * v[0, i]
    if not (np.sqrt(n0) > limit):
        return v.copy(), False
    return jet_scale(v, jet_div((limit, 0.0, 0.0), jet_norm(v))), True


@njit(cache=True)
def _qmul_into(out, r, a, b, w):
    """out[r] += w * (a (x) b) for scalar-last quaternions a, b (1-D views)."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    out[r, 0] += w * (aw * bx + ax * bw + ay * bz - az * by)
    out[r, 1] += w * (aw * by - ax * bz + ay * bw + az * bx)
    out[r, 2] += w * (aw * bz + ax * by - ay * bx + az * bw)
    out[r, 3] += w * (aw * bw - ax * bx - ay * by - az * bz)


@njit(cache=True)
def jet_quat_mul(a, b):
    """Hamilton product of two quaternion jets (3, 4)."""
    out = np.zeros((3, 4))
    _qmul_into(out, 0, a[0], b[0], 1.0)
    _qmul_into(out, 1, a[1], b[0], 1.0)
    _qmul_into(out, 1, a[0], b[1], 1.0)
    _qmul_into(out, 2, a[2], b[0], 1.0)
    _qmul_into(out, 2, a[1], b[1], 2.0)
    _qmul_into(out, 2, a[0], b[2], 1.0)
    return out


@njit(cache=True)
def limit_force(Fj, tilt_max, t_min, t_max):
    """Apply the tilt and thrust limits to a force jet.

    Returns (F_lim jet (3,3), T jet (tuple), tilt_sat, thrust_sat).  T is |F_lim| clamped to [t_min, t_max];
    its derivatives are zero while clamped.
    """
    F = Fj.copy()
    tilt_sat = False
    thrust_sat = False
    if F[0, 2] < F3_FLOOR_N:
        F[0, 2] = F3_FLOOR_N
        F[1, 2] = 0.0
        F[2, 2] = 0.0
        tilt_sat = True
    tan_max = np.tan(tilt_max)
    fh0 = np.sqrt(F[0, 0] ** 2 + F[0, 1] ** 2)
    if fh0 > F[0, 2] * tan_max:
        tilt_sat = True
        if fh0 > 1e-12:
            k = jet_div((F[0, 2] * tan_max, F[1, 2] * tan_max, F[2, 2] * tan_max), jet_norm(F[:, 0:2]))
            for i in range(2):
                a0, a1, a2 = F[0, i], F[1, i], F[2, i]
                F[0, i] = a0 * k[0]
                F[1, i] = a1 * k[0] + a0 * k[1]
                F[2, i] = a2 * k[0] + 2.0 * a1 * k[1] + a0 * k[2]
        else:
            F[:, 0] = 0.0
            F[:, 1] = 0.0
    T = jet_norm(F)
    if T[0] > t_max:
        T = (t_max, 0.0, 0.0)
        thrust_sat = True
    elif T[0] < t_min:
        T = (t_min, 0.0, 0.0)
        thrust_sat = True
    return F, T, tilt_sat, thrust_sat


@njit(cache=True)
def attitude_jet(Fj, yaw):
    """Q_d jet (3, 4) from a (limited, F3 > 0) force jet and a yaw jet, by eq. T1."""
    inv = jet_div((1.0, 0.0, 0.0), jet_norm(Fj))
    psi, dpsi, ddpsi = yaw[0], yaw[1], yaw[2]
    c0, s0 = np.cos(psi), np.sin(psi)
    c = (c0, -s0 * dpsi, -c0 * dpsi * dpsi - s0 * ddpsi)
    s = (s0, c0 * dpsi, -s0 * dpsi * dpsi + c0 * ddpsi)
    b0 = jet_mul((Fj[0, 0], Fj[1, 0], Fj[2, 0]), inv)
    b1 = jet_mul((Fj[0, 1], Fj[1, 1], Fj[2, 1]), inv)
    b2 = jet_mul((Fj[0, 2], Fj[1, 2], Fj[2, 2]), inv)
    # b' = R_z(psi)^T b
    cb0, sb1 = jet_mul(c, b0), jet_mul(s, b1)
    cb1, sb0 = jet_mul(c, b1), jet_mul(s, b0)
    bp0 = (cb0[0] + sb1[0], cb0[1] + sb1[1], cb0[2] + sb1[2])
    bp1 = (cb1[0] - sb0[0], cb1[1] - sb0[1], cb1[2] - sb0[2])
    # Q_tilt = [-b'2, b'1, 0, 1 + b'3] / sqrt(2 (1 + b'3))   (the printed q_d3 = 0 solution)
    u = (b2[0] + 1.0, b2[1], b2[2])
    inv_n = jet_div((1.0, 0.0, 0.0), jet_sqrt((2.0 * u[0], 2.0 * u[1], 2.0 * u[2])))
    qx = jet_mul(bp1, inv_n)
    qy = jet_mul(bp0, inv_n)
    qw = jet_mul(u, inv_n)
    qt = np.zeros((3, 4))
    for r in range(3):
        qt[r, 0] = -qx[r]
        qt[r, 1] = qy[r]
        qt[r, 3] = qw[r]
    # Q_z(psi) = [0, 0, sin(psi/2), cos(psi/2)]
    h0 = 0.5 * psi
    dh, ddh = 0.5 * dpsi, 0.5 * ddpsi
    sh, ch = np.sin(h0), np.cos(h0)
    qz = np.zeros((3, 4))
    qz[0, 2] = sh
    qz[1, 2] = ch * dh
    qz[2, 2] = -sh * dh * dh + ch * ddh
    qz[0, 3] = ch
    qz[1, 3] = -sh * dh
    qz[2, 3] = -ch * dh * dh - sh * ddh
    return jet_quat_mul(qz, qt)


@njit(cache=True)
def body_rates_from_jet(qj):
    """Omega_d and Omega_d_dot (body of Q_d) from a quaternion jet:
    [Omega; 0] = 2 Q* (x) Q_dot,  [Omega_dot; 0] = 2 (Q_dot* (x) Q_dot + Q* (x) Q_ddot)."""
    cj = np.empty((3, 4))
    for r in range(3):
        cj[r, 0] = -qj[r, 0]
        cj[r, 1] = -qj[r, 1]
        cj[r, 2] = -qj[r, 2]
        cj[r, 3] = qj[r, 3]
    acc = np.zeros((2, 4))
    _qmul_into(acc, 0, cj[0], qj[1], 2.0)
    _qmul_into(acc, 1, cj[1], qj[1], 2.0)
    _qmul_into(acc, 1, cj[0], qj[2], 2.0)
    return acc[0, :3].copy(), acc[1, :3].copy()


@njit(cache=True)
def force_to_attitude(Fj, yaw, tilt_max, t_min, t_max):
    """Full pipeline: force jet + yaw jet -> (T jet, Q_d, Omega_d, Omega_d_dot, F_lim value, tilt_sat, thrust_sat)."""
    Fl, T, tilt_sat, thrust_sat = limit_force(Fj, tilt_max, t_min, t_max)
    qj = attitude_jet(Fl, yaw)
    w, dw = body_rates_from_jet(qj)
    return T, qj[0].copy(), w, dw, Fl[0].copy(), tilt_sat, thrust_sat


def thrust_and_attitude(F, yaw=0.0, *, tilt_max=np.deg2rad(89.0), t_min=0.0, t_max=np.inf):
    """Value-only convenience wrapper: (T [N], Q_d [x,y,z,w], tilt_sat, thrust_sat) for a force F [N]."""
    Fj = np.zeros((3, 3))
    Fj[0] = np.asarray(F, dtype=np.float64)
    T, q, _, _, _, ts, hs = force_to_attitude(Fj, np.array((float(yaw), 0.0, 0.0)), tilt_max, t_min, t_max)
    return float(T[0]), q, bool(ts), bool(hs)
