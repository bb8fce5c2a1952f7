"""Backstepping position + attitude control of a quadrotor on the quaternion model (non-adaptive baseline).

Model (NED/FRD, R = R_bi(Q)):  m v_dot = m g e3 - T R e3,   Q_dot = 0.5 Q (x) [Omega; 0],
I Omega_dot = M - Omega x I Omega.  The controller knows only the nominal m and I (``m`` and ``I`` below are
the nominal values of the setup; they are never adapted).  The design is the usual two-stage (cascade)
backstepping with optional integral action (integral backstepping, as in Bouabdallah & Siegwart 2007).

Position (translational) loop, with F the virtual force, F = T R(Q_d) e3:

  step 1  z1 = e = P - P_d,  chi = int e dt.   V1 = 1/2 |z1|^2 + lam/2 |chi|^2
          virtual velocity  alpha1 = v_d - c1 z1 - lam chi,   z2 = v - alpha1 = e_dot + c1 e + lam chi
          V1_dot = z1^T z2 - c1 |z1|^2
  step 2  V2 = V1 + 1/2 |z2|^2.  With F applied exactly (R e3 = R_d e3):
          z2_dot = g e3 - F/m - a_d + c1 e_dot + lam e
          F = m (g e3 - a_d + c1 e_dot + lam e + z1 + c2 z2)            (the "+ z1" has unit weight [1/s^2])
            = m (g e3 - a_d + (c1 + c2) e_dot + (1 + c1 c2 + lam) e + c2 lam chi)
          gives z2_dot = -z1 - c2 z2 and V2_dot = -c1 |z1|^2 - c2 |z2|^2.
          lam = 0 is the textbook controller; lam > 0 removes the steady offset the wrong nominal mass leaves.
          The integral term c2 lam chi is clamped per axis to i_max [m/s^2] and frozen while the thrust or tilt
          limit (or the inner-loop limit) acts (anti-windup).

Attitude (rotational) loop, Q~ = Q_d^-1 (x) Q with eta~ >= 0, q~ its vector part, Omega~ = Omega - R(Q~)^T Omega_d:

  step 3  V3 = 2 k_q (1 - eta~)  (= k_q (|q~|^2 + (1 - eta~)^2));  q~_dot = 1/2 (eta~ I + S(q~)) Omega~,
          eta~_dot = -1/2 q~^T Omega~, so V3_dot = k_q q~^T Omega~.
          virtual body rate  alpha3 = R(Q~)^T Omega_d - c3 q~,   z4 = Omega - alpha3 = Omega~ + c3 q~
          V3_dot = k_q q~^T z4 - k_q c3 |q~|^2
  step 4  V4 = V3 + 1/2 |z4|^2,  z4_dot = I^-1 (M - Omega x I Omega) - alpha3_dot,
          alpha3_dot = -S(Omega~) R(Q~)^T Omega_d + R(Q~)^T Omega_d_dot - c3 q~_dot
          M = Omega x I Omega + I (alpha3_dot - k_q q~ - c4 z4)
          gives z4_dot = -k_q q~ - c4 z4 and V4_dot = -k_q c3 |q~|^2 - c4 |z4|^2.
  rates output:  Omega_c = alpha3 (the rate that makes z4 = 0; the autopilot's rate loop does step 4).

The two stages are joined as a cascade: the position loop sees T R e3 = F + T (R - R_d) e3, a perturbation
that vanishes with q~ (no cross-term cancellation, unlike the ASMC's coupling term).  ``Diagnostics.lyapunov``
reports V2 + V4 with the nominal parameters (the sum of the stage functions, not a certificate for the cascade).

Q_d, Omega_d and Omega_d_dot come from ``force_to_attitude`` (yaw composition, limits, exact jets).  F_dot and
F_ddot are the analytic derivatives of the F law along the nominal model v_dot = g e3 - T R e3 / m, with the
disturbance taken as zero (the same certainty-equivalence treatment as asmc.py); they use the reference jerk
and snap.

Diagnostics: S = z2 [m/s] (the position "sliding" analogue, e_dot + c1 e + lam chi), X = z4 [rad/s] in torque
mode and Omega - Omega_c in rates mode (the same vector: Omega_c = alpha3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from offboard.config import Section
from offboard.control.base import Command, Controller, ControllerSetup, checked_record_length
from offboard.control.record import write_status
from offboard.control.saturation import clamp_body_rates, clamp_each
from offboard.control.thrust_attitude import force_to_attitude, limit_force
from offboard.math.small import mtv3
from offboard.math.rotations import cross, quat_conj, quat_mul, rot_bi
from offboard.state import Reference, VehicleState

# layout of the kernel's flat output array (same order as asmc.py, plus the Lyapunov value)
_O_LEN = checked_record_length(55, __name__)  # the diagnostics record (base.py REC_*), a literal for numba's cache
# 0 T | 1:4 rates | 4:7 torque | 7:11 q_d | 11:14 e | 14:17 S | 17:20 X | 20:24 q_err | 24:27 F
# 27 m | 28:31 I | 31 thrust_sat | 32 tilt_sat | 33 rate_sat | 34 torque_sat | 35 adapting | 36 lyapunov

_KEYS = ("c1", "c2", "lam", "i_max", "c3", "k_q", "c4")


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of the backstepping controller (mass/inertia normalised, so they do not depend on the vehicle).

    c1 [1/s], c2 [1/s]: position steps 1 and 2; lam [1/s^2]: integral gain (0 = textbook backstepping);
    i_max [m/s^2]: per-axis bound on the integral's contribution c2 lam chi to F/m;
    c3 [1/s]: attitude step 3 (virtual rate -c3 q~); k_q [1/s^2]: weight of V3 (the -k_q q~ term of M / I);
    c4 [1/s]: attitude-rate step 4 (torque output only).
    """

    c1: float = 6.0
    c2: float = 10.0
    lam: float = 9.0
    i_max: float = 10.0
    c3: float = 20.0
    k_q: float = 200.0
    c4: float = 100.0

    @staticmethod
    def from_section(sec: Section | None) -> "BacksteppingGains":
        d = BacksteppingGains()
        if sec is None:
            return d
        sec.check_keys(_KEYS)
        return BacksteppingGains(
            c1=sec.positive("c1", d.c1),
            c2=sec.positive("c2", d.c2),
            lam=sec.number("lam", d.lam, lo=0.0),
            i_max=sec.number("i_max", d.i_max, lo=0.0),
            c3=sec.positive("c3", d.c3),
            k_q=sec.positive("k_q", d.k_q),
            c4=sec.positive("c4", d.c4),
        )


@njit(cache=True)
def _backstepping_kernel(p, v, q, w, rp, rv, ra, rj, rs, yaw3, xs, par, lim, torque_mode, dt):
    """One backstepping update.  par = [c1, c2, lam, i_max, c3, k_q, c4, g, m, I1, I2, I3];
    lim = [t_min, t_max, tilt_max, rate_max x3, torque_max x3]; xs = [chi x3] is updated in place."""
    c1, c2, lam, i_max, c3, k_q, c4, g, m = par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7], par[8]
    I = par[9:12]
    K1 = c1 + c2
    K0 = 1.0 + c1 * c2 + lam
    Kc = c2 * lam
    out = np.empty(_O_LEN)

    # ---- position loop: F and its first two derivatives along the nominal model
    e = p - rp
    ed = v - rv
    chi = xs[0:3]
    Fj = np.zeros((3, 3))
    for i in range(3):
        Fj[0, i] = m * (-ra[i] + K1 * ed[i] + K0 * e[i] + Kc * chi[i])
    Fj[0, 2] += m * g
    _, T0j, _, _ = limit_force(Fj, lim[2], lim[0], lim[1])
    R = rot_bi(q)
    b3 = R[:, 2].copy()
    T0 = T0j[0]
    edd = np.empty(3)
    for i in range(3):
        edd[i] = -T0 * b3[i] / m - ra[i]
    edd[2] += g
    for i in range(3):
        Fj[1, i] = m * (-rj[i] + K1 * edd[i] + K0 * ed[i] + Kc * e[i])
    _, T1j, _, _ = limit_force(Fj, lim[2], lim[0], lim[1])
    # d(b3)/dt = R S(Omega) e3 = R [w1, -w0, 0]
    db3 = np.empty(3)
    for i in range(3):
        db3[i] = R[i, 0] * w[1] - R[i, 1] * w[0]
    for i in range(3):
        eddd = -(T1j[1] * b3[i] + T0 * db3[i]) / m - rj[i]
        Fj[2, i] = m * (-rs[i] + K1 * eddd + K0 * edd[i] + Kc * ed[i])
    T, qd, wd, dwd, Fl, tilt_sat, thrust_sat = force_to_attitude(Fj, yaw3, lim[2], lim[0], lim[1])

    # ---- attitude loop
    qe = quat_mul(quat_conj(qd), q)
    if qe[3] < 0.0:
        for i in range(4):
            qe[i] = -qe[i]
    qv = qe[0:3]
    eta = qe[3]
    Re = rot_bi(qe)
    wd_b = mtv3(Re, wd)  # R(Q~)^T Omega_d
    dwd_b = mtv3(Re, dwd)
    we = w - wd_b
    qxw = cross(qv, we)
    wexwd = cross(we, wd_b)
    Iw = I * w
    wxIw = cross(w, Iw)
    alpha3 = np.empty(3)
    z4 = np.empty(3)
    M = np.empty(3)
    for i in range(3):
        qv_dot = 0.5 * (eta * we[i] + qxw[i])
        alpha3[i] = wd_b[i] - c3 * qv[i]
        z4[i] = w[i] - alpha3[i]
        alpha3_dot = -wexwd[i] + dwd_b[i] - c3 * qv_dot
        M[i] = wxIw[i] + I[i] * (alpha3_dot - k_q * qv[i] - c4 * z4[i])

    rate_sat = False
    torque_sat = False
    if torque_mode:
        torque_sat = clamp_each(M, lim, 6)
    else:
        rate_sat = clamp_body_rates(alpha3, lim[3], lim[4], lim[5])

    # ---- diagnostics (before the integrator step: values used by this update)
    V = 0.0
    for i in range(3):
        z2 = ed[i] + c1 * e[i] + lam * chi[i]
        out[14 + i] = z2
        out[17 + i] = z4[i] if torque_mode else w[i] - alpha3[i]
        V += 0.5 * (e[i] * e[i] + lam * chi[i] * chi[i] + z2 * z2 + z4[i] * z4[i])
    V += 2.0 * k_q * (1.0 - eta)

    # ---- integrator with clamp and anti-windup (frozen while any used limit acts)
    inner_sat = torque_sat if torque_mode else rate_sat
    if lam > 0.0 and not (thrust_sat or tilt_sat or inner_sat):
        cmax = i_max / Kc
        for i in range(3):
            c = chi[i] + dt * e[i]
            if c > cmax:
                c = cmax
            elif c < -cmax:
                c = -cmax
            xs[i] = c

    out[0] = T[0]
    out[1:4] = alpha3  # clamped only in rates mode (the output actually sent)
    out[4:7] = M  # clamped only in torque mode
    out[7:11] = qd
    out[11:14] = e
    write_status(out, qe, Fl, m, I, thrust_sat, tilt_sat, rate_sat, torque_sat, False, V)  # never adapts
    return out


class Backstepping(Controller):
    """Backstepping position + attitude controller (see the module docstring), nominal parameters, no adaptation.

    Output: thrust + body torque (``setup.output == "torque"``) or thrust + body rates (``"rates"``).
    Internal state: the position integral chi [m s] (``reset`` zeroes it).
    """

    name = "backstepping"

    def __init__(self, setup: ControllerSetup, gains: Section | BacksteppingGains | None = None):
        super().__init__(setup)
        self.gains = gains if isinstance(gains, BacksteppingGains) else BacksteppingGains.from_section(gains)
        gn = self.gains
        lim = setup.limits
        self._par = np.array([gn.c1, gn.c2, gn.lam, gn.i_max, gn.c3, gn.k_q, gn.c4, setup.gravity_m_s2,
                              setup.nominal_mass_kg, *setup.nominal_inertia_kg_m2], dtype=np.float64)
        self._lim = np.array([lim.thrust_n[0], lim.thrust_n[1], lim.tilt_max_rad, *lim.rate_max_rad_s,
                              *lim.torque_max_nm], dtype=np.float64)
        self._torque_mode = setup.output == "torque"
        self._dt = setup.dt
        self._xs = np.zeros(3)
        self._yaw = np.zeros(3)

    @property
    def integral(self) -> np.ndarray:
        """chi = int (P - P_d) dt [m s]."""
        return self._xs.copy()

    def reset(self, state: VehicleState | None) -> None:
        self._xs[:] = 0.0

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        y = self._yaw
        y[0] = ref.yaw
        y[1] = ref.yaw_rate
        y[2] = ref.yaw_acc
        out = _backstepping_kernel(state.p, state.v, state.q, state.w, ref.p, ref.v, ref.a, ref.j, ref.s, y,
                                   self._xs, self._par, self._lim, self._torque_mode, self._dt)
        return Command(t, out, self._torque_mode)
