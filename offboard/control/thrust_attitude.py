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

A jet of a scalar is an array (3,), of a vector an array (3, n): rows = value, d/dt, d2/dt2.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from offboard.math.rotations import quat_conj, quat_mul

F3_FLOOR_N = 1e-3  # smallest vertical component of F we accept [N]; below: the demand is "inverted"


@njit(cache=True)
def jet_mul(a, b):
    """Product of two scalar jets."""
    out = np.empty(3)
    out[0] = a[0] * b[0]
    out[1] = a[1] * b[0] + a[0] * b[1]
    out[2] = a[2] * b[0] + 2.0 * a[1] * b[1] + a[0] * b[2]
    return out


@njit(cache=True)
def jet_div(a, b):
    """Quotient a / b of two scalar jets (b[0] != 0)."""
    out = np.empty(3)
    out[0] = a[0] / b[0]
    out[1] = (a[1] - out[0] * b[1]) / b[0]
    out[2] = (a[2] - 2.0 * out[1] * b[1] - out[0] * b[2]) / b[0]
    return out


@njit(cache=True)
def jet_sqrt(a):
    """Square root of a positive scalar jet."""
    out = np.empty(3)
    out[0] = np.sqrt(a[0])
    out[1] = a[1] / (2.0 * out[0])
    out[2] = (a[2] - 2.0 * out[1] * out[1]) / (2.0 * out[0])
    return out


@njit(cache=True)
def jet_norm(v):
    """Euclidean norm of a vector jet v (3, n) with non-zero value."""
    n = v.shape[1]
    sq = np.zeros(3)
    for i in range(n):
        sq[0] += v[0, i] * v[0, i]
        sq[1] += 2.0 * v[0, i] * v[1, i]
        sq[2] += 2.0 * (v[1, i] * v[1, i] + v[0, i] * v[2, i])
    return jet_sqrt(sq)


@njit(cache=True)
def jet_scale(v, s):
    """Vector jet times scalar jet."""
    out = np.empty_like(v)
    for i in range(v.shape[1]):
        out[0, i] = v[0, i] * s[0]
        out[1, i] = v[1, i] * s[0] + v[0, i] * s[1]
        out[2, i] = v[2, i] * s[0] + 2.0 * v[1, i] * s[1] + v[0, i] * s[2]
    return out


@njit(cache=True)
def jet_clip_norm(v, limit):
    """v * min(1, limit/|v|) as a jet (the saturation that bounds S and the coupling term)."""
    n0 = 0.0
    for i in range(v.shape[1]):
        n0 += v[0, i] * v[0, i]
    n0 = np.sqrt(n0)
    if not (n0 > limit):
        return v.copy(), False
    k = jet_div(np.array((limit, 0.0, 0.0)), jet_norm(v))
    return jet_scale(v, k), True


@njit(cache=True)
def jet_quat_mul(a, b):
    """Hamilton product of two quaternion jets (3, 4)."""
    out = np.empty((3, 4))
    p00 = quat_mul(a[0], b[0])
    out[0] = p00
    out[1] = quat_mul(a[1], b[0]) + quat_mul(a[0], b[1])
    out[2] = quat_mul(a[2], b[0]) + 2.0 * quat_mul(a[1], b[1]) + quat_mul(a[0], b[2])
    return out


@njit(cache=True)
def limit_force(Fj, tilt_max, t_min, t_max):
    """Apply the tilt and thrust limits to a force jet.

    Returns (F_lim jet (3,3), T jet (3,), tilt_sat, thrust_sat).  T is |F_lim| clamped to [t_min, t_max];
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
            fh = jet_norm(F[:, 0:2])
            f3 = F[:, 2].copy()
            k = jet_div(f3 * tan_max, fh)
            h = jet_scale(F[:, 0:2].copy(), k)
            F[:, 0] = h[:, 0]
            F[:, 1] = h[:, 1]
        else:
            F[:, 0] = 0.0
            F[:, 1] = 0.0
    T = jet_norm(F)
    if T[0] > t_max:
        T = np.array((t_max, 0.0, 0.0))
        thrust_sat = True
    elif T[0] < t_min:
        T = np.array((t_min, 0.0, 0.0))
        thrust_sat = True
    return F, T, tilt_sat, thrust_sat


@njit(cache=True)
def attitude_jet(Fj, yaw):
    """Q_d jet (3, 4) from a (limited, F3 > 0) force jet and a yaw jet, by eq. T1."""
    b = jet_scale(Fj, jet_div(np.array((1.0, 0.0, 0.0)), jet_norm(Fj)))
    # yaw jets: c = cos(psi), s = sin(psi) and their derivatives
    psi, dpsi, ddpsi = yaw[0], yaw[1], yaw[2]
    c0, s0 = np.cos(psi), np.sin(psi)
    c = np.array((c0, -s0 * dpsi, -c0 * dpsi * dpsi - s0 * ddpsi))
    s = np.array((s0, c0 * dpsi, -s0 * dpsi * dpsi + c0 * ddpsi))
    # b' = R_z(psi)^T b
    bp = np.empty((3, 3))
    bp[:, 0] = jet_mul(c, b[:, 0]) + jet_mul(s, b[:, 1])
    bp[:, 1] = jet_mul(c, b[:, 1]) - jet_mul(s, b[:, 0])
    bp[:, 2] = b[:, 2]
    # Q_tilt = [-b'2, b'1, 0, 1 + b'3] / sqrt(2 (1 + b'3))   (the printed q_d3 = 0 solution)
    u = bp[:, 2].copy()
    u[0] += 1.0
    inv_n = jet_div(np.array((1.0, 0.0, 0.0)), jet_sqrt(2.0 * u))
    qt = np.zeros((3, 4))
    qt[:, 0] = -jet_mul(bp[:, 1].copy(), inv_n)
    qt[:, 1] = jet_mul(bp[:, 0].copy(), inv_n)
    qt[:, 3] = jet_mul(u, inv_n)
    # Q_z(psi) = [0, 0, sin(psi/2), cos(psi/2)]
    h0 = 0.5 * psi
    dh, ddh = 0.5 * dpsi, 0.5 * ddpsi
    qz = np.zeros((3, 4))
    qz[0, 2] = np.sin(h0)
    qz[1, 2] = np.cos(h0) * dh
    qz[2, 2] = -np.sin(h0) * dh * dh + np.cos(h0) * ddh
    qz[0, 3] = np.cos(h0)
    qz[1, 3] = -np.sin(h0) * dh
    qz[2, 3] = -np.cos(h0) * dh * dh - np.sin(h0) * ddh
    return jet_quat_mul(qz, qt)


@njit(cache=True)
def body_rates_from_jet(qj):
    """Omega_d and Omega_d_dot (body of Q_d) from a quaternion jet."""
    qc = quat_conj(qj[0])
    w = 2.0 * quat_mul(qc, qj[1])
    dw = 2.0 * (quat_mul(quat_conj(qj[1]), qj[1]) + quat_mul(qc, qj[2]))
    return w[:3].copy(), dw[:3].copy()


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
