"""Geometric tracking control on SE(3) (Lee, Leok & McClamroch, CDC 2010), non-adaptive baseline, NED/FRD.

Lee et al. already use gravity along +e3 and thrust along -b3 (m x_ddot = m g e3 - f R e3), i.e. the NED/FRD
convention of this project, so their law carries over with one sign flip: their F_lee = -k_x e_x - k_v e_v
- m g e3 + m x_d_ddot is the force the thrust must PRODUCE, and our virtual force is the thrust vector
F = T R(Q_d) e3 = -F_lee (the convention of thrust_attitude.py).  With nominal m, J (never adapted):

  e_x = P - P_d,  e_v = v - v_d,  e_i = int e_x dt (optional integral, k_i = 0 is Lee's controller)
  F   = k_x e_x + k_v e_v + k_i e_i + m (g e3 - a_d)
  f   = F . R e3                          thrust = projection on the CURRENT body axis (Lee's f), clamped
  b3_d = F / |F|,  R_d = R(Q_d)            desired attitude from force_to_attitude (see below)
  e_R = 1/2 vee(R_d^T R - R^T R_d),  e_Omega = Omega - R^T R_d Omega_d
  M   = -k_R e_R - k_Omega e_Omega + Omega x J Omega - J (hat(Omega) R^T R_d Omega_d - R^T R_d Omega_d_dot)
  rates output:  Omega_c = R^T R_d Omega_d - k_R_rates e_R     (a first-order attitude loop on e_R; the
                 autopilot's rate loop replaces the k_Omega / feed-forward part of M)

Desired attitude.  Lee builds b1_d from a heading vector b1_c by b2_d = b3_d x b1_c / |b3_d x b1_c|,
b1_d = b2_d x b3_d.  Here R_d comes from ``force_to_attitude``: Q_d = Q_z(psi) (x) Q_tilt(R_z(psi)^T b3_d),
which gives the same b3_d (so the same f, e_R dynamics and stability argument) and differs from Lee's
construction only in how the yaw is parameterised (the heading of b1_d projected on the horizontal plane is
not exactly psi once tilted; both coincide at zero tilt).  It also applies the tilt/thrust limits and returns
Omega_d, Omega_d_dot exactly (second-order jets).  F_dot and F_ddot, needed by those jets, are the analytic
derivatives of F along the nominal model v_dot = g e3 - f R e3 / m (disturbance taken as zero), as asmc.py
does; they use the reference jerk and snap, and f_dot = F_dot . b3 + F . R hat(Omega) e3.

Diagnostics: S = e_v + (k_x / k_v) e_x [m/s] (so that k_v S is the PD part of F); X = e_Omega [rad/s] in
torque mode, Omega - Omega_c in rates mode; F = the (limited) F above; lyapunov is not reported.
The integral (if k_i > 0) has its contribution k_i e_i clamped per axis to i_max [N] and is frozen while the
thrust, tilt or inner-loop limit acts (anti-windup).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from offboard.config import Section
from offboard.control.base import Command, Controller, ControllerSetup, checked_record_length
from offboard.control.record import write_status
from offboard.control.saturation import clamp_body_rates, clamp_each, clamp_scalar
from offboard.control.thrust_attitude import force_to_attitude, limit_force
from offboard.math.small import dot3, mtv3
from offboard.math.rotations import cross, quat_conj, quat_mul, rot_bi
from offboard.state import Reference, VehicleState

_O_LEN = checked_record_length(55, __name__)  # the diagnostics record (base.py REC_*), a literal for numba's cache
# 0 T | 1:4 rates | 4:7 torque | 7:11 q_d | 11:14 e | 14:17 S | 17:20 X | 20:24 q_err | 24:27 F
# 27 m | 28:31 I | 31 thrust_sat | 32 tilt_sat | 33 rate_sat | 34 torque_sat

_KEYS = ("k_x", "k_v", "k_i", "i_max", "k_R", "k_Omega", "k_R_rates")


@dataclass(frozen=True)
class GeometricGains:
    """Gains in Lee et al.'s units (they scale with the vehicle; defaults are for the 3 kg / 0.039 kg m^2 one).

    k_x [N/m], k_v [N s/m]: position and velocity; k_i [N/(m s)]: integral of e_x (0 = Lee's law);
    i_max [N]: per-axis bound on k_i e_i; k_R [N m/rad], k_Omega [N m s/rad]: attitude and rate (torque
    output); k_R_rates [1/s]: attitude gain of the rates output.
    """

    k_x: float = 207.0
    k_v: float = 48.0
    k_i: float = 270.0
    i_max: float = 30.0
    k_R: float = 39.0
    k_Omega: float = 4.3
    k_R_rates: float = 10.0

    @staticmethod
    def from_section(sec: Section | None) -> "GeometricGains":
        d = GeometricGains()
        if sec is None:
            return d
        sec.check_keys(_KEYS)
        return GeometricGains(
            k_x=sec.positive("k_x", d.k_x),
            k_v=sec.positive("k_v", d.k_v),
            k_i=sec.number("k_i", d.k_i, lo=0.0),
            i_max=sec.number("i_max", d.i_max, lo=0.0),
            k_R=sec.positive("k_R", d.k_R),
            k_Omega=sec.positive("k_Omega", d.k_Omega),
            k_R_rates=sec.positive("k_R_rates", d.k_R_rates),
        )


@njit(cache=True)
def _geometric_kernel(p, v, q, w, rp, rv, ra, rj, rs, yaw3, xs, par, lim, torque_mode, dt):
    """One update.  par = [k_x, k_v, k_i, i_max, k_R, k_Omega, k_R_rates, g, m, J1, J2, J3];
    lim = [t_min, t_max, tilt_max, rate_max x3, torque_max x3]; xs = [e_i x3] is updated in place."""
    k_x, k_v, k_i, i_max, k_R, k_W, k_Rr, g, m = par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7], par[8]
    J = par[9:12]
    out = np.empty(_O_LEN)
    t_min = max(lim[0], 0.0)
    t_max = lim[1]

    # ---- translational loop: F, F_dot, F_ddot along the nominal model
    ex = p - rp
    ev = v - rv
    ei = xs[0:3]
    R = rot_bi(q)
    b3 = R[:, 2].copy()
    db3 = np.empty(3)  # d(R e3)/dt = R hat(Omega) e3
    for i in range(3):
        db3[i] = R[i, 0] * w[1] - R[i, 1] * w[0]
    Fj = np.zeros((3, 3))
    for i in range(3):
        Fj[0, i] = k_x * ex[i] + k_v * ev[i] + k_i * ei[i] - m * ra[i]
    Fj[0, 2] += m * g
    Fl0, _, _, _ = limit_force(Fj, lim[2], t_min, t_max)
    f0, _ = clamp_scalar(dot3(Fl0[0], b3), t_min, t_max)
    ea = np.empty(3)
    for i in range(3):
        ea[i] = -f0 * b3[i] / m - ra[i]
    ea[2] += g
    for i in range(3):
        Fj[1, i] = k_x * ev[i] + k_v * ea[i] + k_i * ex[i] - m * rj[i]
    Fl1, _, _, _ = limit_force(Fj, lim[2], t_min, t_max)
    f_raw = dot3(Fl1[0], b3)
    f1 = 0.0 if (f_raw > t_max or f_raw < t_min) else dot3(Fl1[1], b3) + dot3(Fl1[0], db3)
    for i in range(3):
        ej = -(f1 * b3[i] + f0 * db3[i]) / m - rj[i]
        Fj[2, i] = k_x * ea[i] + k_v * ej + k_i * ev[i] - m * rs[i]
    Tn, qd, wd, dwd, Fl, tilt_sat, thrust_sat = force_to_attitude(Fj, yaw3, lim[2], t_min, t_max)
    f, f_sat = clamp_scalar(dot3(Fl, b3), t_min, t_max)
    thrust_sat = thrust_sat or f_sat

    # ---- rotational loop
    qe = quat_mul(quat_conj(qd), q)  # R(Q~) = R_d^T R
    if qe[3] < 0.0:
        for i in range(4):
            qe[i] = -qe[i]
    Rt = rot_bi(qe)
    eR = np.empty(3)  # 1/2 vee(R_d^T R - R^T R_d)  (= 2 eta~ q~)
    eR[0] = 0.5 * (Rt[2, 1] - Rt[1, 2])
    eR[1] = 0.5 * (Rt[0, 2] - Rt[2, 0])
    eR[2] = 0.5 * (Rt[1, 0] - Rt[0, 1])
    wd_b = mtv3(Rt, wd)  # R^T R_d Omega_d
    dwd_b = mtv3(Rt, dwd)
    Jw = J * w
    wxJw = cross(w, Jw)
    wxwd = cross(w, wd_b)
    M = np.empty(3)
    rates = np.empty(3)
    X = np.empty(3)
    rate_sat = False
    torque_sat = False
    for i in range(3):
        M[i] = -k_R * eR[i] - k_W * (w[i] - wd_b[i]) + wxJw[i] - J[i] * (wxwd[i] - dwd_b[i])
        rates[i] = wd_b[i] - k_Rr * eR[i]
    if torque_mode:
        torque_sat = clamp_each(M, lim, 6)
        for i in range(3):
            X[i] = w[i] - wd_b[i]
    else:
        rate_sat = clamp_body_rates(rates, lim[3], lim[4], lim[5])
        for i in range(3):
            X[i] = w[i] - rates[i]

    # ---- integral with clamp and anti-windup
    inner_sat = torque_sat if torque_mode else rate_sat
    if k_i > 0.0 and not (thrust_sat or tilt_sat or inner_sat):
        cmax = i_max / k_i
        for i in range(3):
            xs[i], _ = clamp_scalar(ei[i] + dt * ex[i], -cmax, cmax)

    out[0] = f
    out[1:4] = rates
    out[4:7] = M
    out[7:11] = qd
    out[11:14] = ex
    for i in range(3):
        out[14 + i] = ev[i] + (k_x / k_v) * ex[i]
    out[17:20] = X
    write_status(out, qe, Fl, m, J, thrust_sat, tilt_sat, rate_sat, torque_sat, False, np.nan)  # never adapts
    return out


class Geometric(Controller):
    """Lee-Leok-McClamroch SE(3) tracking controller (see the module docstring), nominal m and J.

    Output: thrust + body torque (``setup.output == "torque"``) or thrust + body rates (``"rates"``).
    Internal state: the optional position integral e_i [m s] (``reset`` zeroes it).
    """

    name = "geometric"

    def __init__(self, setup: ControllerSetup, gains: Section | GeometricGains | None = None):
        super().__init__(setup)
        self.gains = gains if isinstance(gains, GeometricGains) else GeometricGains.from_section(gains)
        gn = self.gains
        lim = setup.limits
        self._par = np.array([gn.k_x, gn.k_v, gn.k_i, gn.i_max, gn.k_R, gn.k_Omega, gn.k_R_rates,
                              setup.gravity_m_s2, setup.nominal_mass_kg, *setup.nominal_inertia_kg_m2],
                             dtype=np.float64)
        self._lim = np.array([lim.thrust_n[0], lim.thrust_n[1], lim.tilt_max_rad, *lim.rate_max_rad_s,
                              *lim.torque_max_nm], dtype=np.float64)
        self._torque_mode = setup.output == "torque"
        self._dt = setup.dt
        self._xs = np.zeros(3)
        self._yaw = np.zeros(3)

    @property
    def integral(self) -> np.ndarray:
        """e_i = int (P - P_d) dt [m s]."""
        return self._xs.copy()

    def reset(self, state: VehicleState | None) -> None:
        self._xs[:] = 0.0

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        y = self._yaw
        y[0] = ref.yaw
        y[1] = ref.yaw_rate
        y[2] = ref.yaw_acc
        out = _geometric_kernel(state.p, state.v, state.q, state.w, ref.p, ref.v, ref.a, ref.j, ref.s, y,
                                self._xs, self._par, self._lim, self._torque_mode, self._dt)
        return Command(t, out, self._torque_mode)
