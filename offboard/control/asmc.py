"""Adaptive sliding-mode control (ASMC) of a quadrotor: position and attitude loops of the paper, corrected.

Equation references are to the paper (../shared/paper) and to docs/theory.md, which gives the corrected
derivation (its eq. numbers, "A1".."A12", are used below).  In short, with R = R_bi:

  position  (A1)  e = P - P_d,  S = c e + e_dot
            (A2)  h = c e_dot + g e3 - P_d_ddot
            (A3)  F = k_s sat(S) + m_hat h                       sat(.) bounds |S| (inactive in Table 1)
            (A4)  m_hat_dot = Proj(gamma S^T h)  onto [m_min, m_max]
            (A5)  T, Q_d from F with yaw and limits                    (offboard/control/thrust_attitude.py)
  attitude  (A6)  Q~ = Q_d^-1 (x) Q (Hamilton), sign chosen so eta~ >= 0 (shorter rotation, no unwinding)
            (A7)  Omega~ = Omega - R(Q~)^T Omega_d
            (A8)  Pi = -2 R(Q_d) (eta~ I + S(q~)) S(e3)   so that (R(Q) - R(Q_d)) e3 = Pi q~
            (A9)  beta = -k_beta q~ + sat((T / k_q) Pi^T sat(S))    X = Omega~ - beta
            (A10) M = S(Omega) I_hat Omega - I_hat S(Omega~) R(Q~)^T Omega_d + I_hat R(Q~)^T Omega_d_dot
                      + I_hat beta_dot - k_Omega X - k_q q~
            (A11) I_hat_dot = Proj(-alpha [diag(Omega) S(Omega)^T X - diag(X) S(Omega~) R(Q~)^T Omega_d
                                        + diag(X) R(Q~)^T Omega_d_dot + diag(X) beta_dot])
            (A12) body-rate output: Omega_c = R(Q~)^T Omega_d + beta   (the rate that makes X = 0)
            (A18) minus delta_hat e3: the rate the estimated heading turns beyond the published yaw rate
                  (offboard/control/heading_consistency.py; zero when off)

Omega_d, Omega_d_dot and beta_dot are analytic (docs/theory.md, "Derivatives"): F_dot and F_ddot follow from
differentiating (A3) along the model  v_dot = g e3 - T R(Q) e3 / m_hat  (certainty equivalence: the unknown
mass is replaced by its estimate; the unknown disturbance by zero), and are pushed through (A5) as jets.

The numerical work is one numba kernel, ``_asmc_kernel``; the class around it holds the parameters and the
estimates (inspectable: ``m_hat``, ``I_hat``) and builds the Command.  No clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from offboard.config import Section
from offboard.control.base import REC_HOFF, REC_VBIAS, Command, Controller, ControllerSetup, checked_record_length
from offboard.control.heading_consistency import ConsistentHeading
from offboard.control.record import write_attitude_terms, write_force_estimates, write_status
from offboard.control.saturation import clamp_body_rates, clamp_each
from offboard.control.velocity_consistency import ConsistentVelocity
from offboard.control.thrust_attitude import force_to_attitude, jet_clip_norm, limit_force
from offboard.math.projection import proj, projected_step
from offboard.math.rotations import cross, quat_conj, quat_mul, rot_bi, skew
from offboard.math.small import dot3, mm3, mtv3, mv3
from offboard.state import Reference, VehicleState

# layout of the kernel's parameter array ``par`` (one place; the class fills it, the kernel reads it)
P_C, P_KS, P_KQ, P_GAMMA, P_ALPHA, P_SMAX, P_CPL, P_G = 0, 1, 2, 3, 4, 5, 6, 7
P_ADAPT_M, P_ADAPT_I, P_M_LO, P_M_HI, P_I_LO, P_I_HI, P_TORQUE, P_DT = 8, 9, 10, 11, 12, 13, 14, 15
P_KOM, P_KB = 16, 19  # per-axis k_omega, k_beta: par[P_KOM:P_KOM + 3], par[P_KB:P_KB + 3]
P_GAMMA_D, P_GAMMA_DRAG, P_D_MAX, P_DRAG_LO, P_DRAG_HI = 22, 23, 24, 27, 28  # d_hat bound: par[P_D_MAX:+3]
P_LEN = 29

# layout of the estimate vector ``est`` (updated in place by the adaptation laws)
E_M, E_I, E_D, E_DRAG = 0, 1, 4, 7  # m_hat; I_hat [E_I:E_I+3]; d_hat [E_D:E_D+3]; D_hat [E_DRAG:E_DRAG+3]
E_LEN = 10

# layout of the kernel's flat output array
# out[0:REC_LEN] is the diagnostics record (offboard/control/base.py REC_*)
# out[O_WD:O_LEN] internals: Omega_d, Omega_d_dot (desired frame), beta, beta_dot, F_dot
O_WD = checked_record_length(55, __name__)  # = REC_LEN, a literal: numba caches this file's kernel with it
O_LEN = O_WD + 15


@dataclass(frozen=True)
class ASMCGains:
    """Gains of the ASMC (paper Table 1 names).

    c [1/s]: sliding-surface slope; k_s [N s/m]: position gain; k_omega [N m s]: attitude-rate gain;
    k_q [N m]: attitude gain; k_beta [1/s]: attitude-error rate gain; gamma: mass adaptation gain;
    k_beta and k_omega are a scalar or per body axis [roll, pitch, yaw] (a diagonal gain keeps the Lyapunov
    terms -q~^T K_beta q~ and -X^T K_omega X negative definite, docs/theory.md); k_q stays scalar: it
    weighs the attitude term k_q [q~^T q~ + (1 - eta~)^2] of V, whose derivative is k_q q~^T Omega~ only
    for a scalar weight;
    alpha: inertia adaptation gain; s_max [m/s]: bound on |S| where it enters F and beta (inf = off);
    coupling_max [rad/s]: bound on |(T/k_q) Pi^T S| (inf = off); adapt: false gives the fixed-parameter SMC
    (no estimate moves).
    gamma_d [N s/m per s = kg/s^2]: adaptation gain of the world-frame force estimate d_hat (A14);
    gamma_drag [kg/m^2]: adaptation gain of the linear-drag estimate D_hat (A15); 0 keeps the estimate at its
    nominal value (docs/theory.md, "Force disturbance and drag").
    velocity_tau_s [s]: time constant of the velocity-consistency correction (A17,
    offboard/control/velocity_consistency.py): below 1/(2 pi tau) the position loop's velocity follows the
    derivative of the estimated position; 0 = off (the estimator's velocity as it is).
    heading_tau_s [s]: time constant of the heading-consistency feed-forward (A18,
    offboard/control/heading_consistency.py): the rate command subtracts the rate at which the estimated
    heading turns beyond the published yaw rate, low-passed with it; 0 = off.
    """

    c: float = 0.2
    k_s: float = 10.0
    k_omega: float | tuple[float, float, float] = 15.0
    k_q: float = 15.0
    k_beta: float | tuple[float, float, float] = 10.0
    gamma: float = 2.0
    alpha: float = 4.0
    s_max: float = math.inf
    coupling_max: float = math.inf
    adapt: bool = True
    gamma_d: float = 5.0
    gamma_drag: float = 1.0
    velocity_tau_s: float = 0.0
    heading_tau_s: float = 0.0

    @staticmethod
    def from_section(sec: Section | None, adapt_default: bool = True) -> "ASMCGains":
        if sec is None:
            return ASMCGains(adapt=adapt_default)
        sec.check_keys({"c", "k_s", "k_omega", "k_q", "k_beta", "gamma", "alpha", "s_max", "coupling_max",
                        "adapt", "gamma_d", "gamma_drag", "velocity_tau_s", "heading_tau_s"})
        d = ASMCGains()

        def opt_inf(key):
            v = sec.raw(key, None)
            if v is None or (isinstance(v, str) and v.lower() in ("inf", "none", "off")):
                return math.inf
            return sec.positive(key)

        def per_axis(key, default):
            """A positive scalar, or a list [roll, pitch, yaw] of positive numbers."""
            v = sec.raw(key, None)
            if v is None:
                return default
            if isinstance(v, (list, tuple)):
                return tuple(sec.vector(key, 3, positive=True))
            return sec.positive(key)

        return ASMCGains(
            c=sec.positive("c", d.c),
            k_s=sec.positive("k_s", d.k_s),
            k_omega=per_axis("k_omega", d.k_omega),
            k_q=sec.positive("k_q", d.k_q),
            k_beta=per_axis("k_beta", d.k_beta),
            gamma=sec.number("gamma", d.gamma, lo=0.0),
            alpha=sec.number("alpha", d.alpha, lo=0.0),
            s_max=opt_inf("s_max"),
            coupling_max=opt_inf("coupling_max"),
            adapt=sec.boolean("adapt", adapt_default),
            gamma_d=sec.number("gamma_d", d.gamma_d, lo=0.0),
            gamma_drag=sec.number("gamma_drag", d.gamma_drag, lo=0.0),
            velocity_tau_s=sec.number("velocity_tau_s", d.velocity_tau_s, lo=0.0, hi=60.0),
            heading_tau_s=sec.number("heading_tau_s", d.heading_tau_s, lo=0.0, hi=60.0),
        )


@njit(cache=True)
def _asmc_kernel(p, v, q, w, rd, yaw, yaw_rate, yaw_acc, est, par, lim, w_off):
    """One ASMC update.  rd: the reference sample [p; v; a; j; s] (5, 3); par: parameters (layout P_* above);
    lim = [t_min, t_max, tilt_max, rate_max x3, torque_max x3]; est: the estimates (layout E_* above), updated
    IN PLACE by the adaptation laws; w_off [rad/s, body]: the rate the estimated attitude turns beyond the
    published one, subtracted from the body-rate command (A18).  Returns the output array (record + internals)."""
    rp, rv, ra, rj, rs = rd[0], rd[1], rd[2], rd[3], rd[4]
    torque_mode = par[P_TORQUE] > 0.5
    dt = par[P_DT]
    c, k_s, k_q, gam, alp, s_max, cpl_max, g = (par[P_C], par[P_KS], par[P_KQ], par[P_GAMMA], par[P_ALPHA],
                                                par[P_SMAX], par[P_CPL], par[P_G])
    k_om = par[P_KOM:P_KOM + 3]  # per body axis
    k_b = par[P_KB:P_KB + 3]
    m_hat = est[E_M]
    I_hat = est[E_I:E_I + 3]
    d_hat = est[E_D:E_D + 3]
    D_hat = est[E_DRAG:E_DRAG + 3]
    adapt_on = par[P_ADAPT_M] > 0.5
    d_max = par[P_D_MAX:P_D_MAX + 3]
    d_lo = -d_max
    D_lo = np.full(3, par[P_DRAG_LO])
    D_hi = np.full(3, par[P_DRAG_HI])
    yaw3 = np.array((yaw, yaw_rate, yaw_acc))
    out = np.zeros(O_LEN)
    e3 = np.array((0.0, 0.0, 1.0))

    # ---- position loop (A1-A4, A13-A15)
    e = p - rp
    ed = v - rv
    S = c * e + ed
    h = c * ed + g * e3 - ra
    mdot = gam * dot3(S, h) if adapt_on else 0.0
    if (m_hat >= par[P_M_HI] and mdot > 0.0) or (m_hat <= par[P_M_LO] and mdot < 0.0):
        mdot = 0.0  # Proj (A4)
    # (A14) d_hat_dot = Proj(gamma_d S), (A15) D_hat_dot = Proj(-gamma_drag S (.) v), as used by the derivatives
    ddot = proj(d_hat, par[P_GAMMA_D] * S, d_lo, d_max) if adapt_on else np.zeros(3)
    Ddot = proj(D_hat, -par[P_GAMMA_DRAG] * S * v, D_lo, D_hi) if adapt_on else np.zeros(3)
    # the estimated non-gravity force besides thrust: d_hat - D_hat (.) v  (A13)
    fd = d_hat - D_hat * v

    # thrust from the value of F (needed by the model acceleration)
    Sj = np.zeros((3, 3))
    Sj[0] = S
    Sb0, s_sat = jet_clip_norm(Sj, s_max)
    if s_sat:  # d_hat and D_hat hold while |S| > s_max (below): their derivatives in the model are zero too
        ddot = np.zeros(3)
        Ddot = np.zeros(3)
    F0 = np.zeros((3, 3))
    F0[0] = k_s * Sb0[0] + m_hat * h + fd  # (A13)
    _, T0, _, _ = limit_force(F0, lim[2], lim[0], lim[1])
    R = rot_bi(q)
    b3 = R[:, 2].copy()
    # model acceleration and its derivative (certainty equivalence: m -> m_hat, d -> d_hat, D -> D_hat)
    acc = g * e3 - (T0[0] / m_hat) * b3 + fd / m_hat
    edd = acc - ra
    Sd = c * ed + edd
    hd = c * edd - rj
    Sj[1] = Sd
    Sb1, _ = jet_clip_norm(Sj, s_max)
    fd1 = ddot - Ddot * v - D_hat * acc  # d/dt (d_hat - D_hat (.) v)
    F1 = F0.copy()
    F1[1] = k_s * Sb1[1] + mdot * h + m_hat * hd + fd1
    _, T1, _, _ = limit_force(F1, lim[2], lim[0], lim[1])
    # jerk of the vehicle: d/dt((fd - T R e3) / m) = (fd_dot - T_dot b3 - T R S(Omega) e3) / m
    wxe3 = np.array((w[1], -w[0], 0.0))  # S(Omega) e3
    jerk = -(T1[1] * b3 + T1[0] * mv3(R, wxe3)) / m_hat + fd1 / m_hat
    eddd = jerk - rj
    Sdd = c * edd + eddd
    hdd = c * eddd - rs
    mddot = gam * (dot3(Sd, h) + dot3(S, hd)) if mdot != 0.0 else 0.0
    dddot = np.zeros(3)
    Dddot = np.zeros(3)
    for i in range(3):
        if ddot[i] != 0.0:
            dddot[i] = par[P_GAMMA_D] * Sd[i]
        if Ddot[i] != 0.0:
            Dddot[i] = -par[P_GAMMA_DRAG] * (Sd[i] * v[i] + S[i] * acc[i])
    fd2 = dddot - Dddot * v - 2.0 * Ddot * acc - D_hat * jerk
    Sj[2] = Sdd
    Sb, _ = jet_clip_norm(Sj, s_max)
    Fj = F1.copy()
    Fj[2] = k_s * Sb[2] + mddot * h + 2.0 * mdot * hd + m_hat * hdd + fd2
    T, qd, wd, dwd, Fl, tilt_sat, thrust_sat = force_to_attitude(Fj, yaw3, lim[2], lim[0], lim[1])

    # ---- attitude loop (A6-A12)
    qe = quat_mul(quat_conj(qd), q)
    if qe[3] < 0.0:
        qe = -qe
    qv = qe[:3].copy()
    eta = qe[3]
    Re = rot_bi(qe)
    wd_b = mtv3(Re, wd)  # Omega_d expressed in the body frame
    dwd_b = mtv3(Re, dwd)
    we = w - wd_b  # (A7)
    A = skew(qv)
    for i in range(3):
        A[i, i] += eta
    Rd = rot_bi(qd)
    Se3 = skew(e3)
    RdA = mm3(Rd, A)
    Pi = -2.0 * mm3(RdA, Se3)  # (A8)
    qv_d = 0.5 * mv3(A, we)
    eta_d = -0.5 * dot3(qv, we)
    Ad = skew(qv_d)
    for i in range(3):
        Ad[i, i] += eta_d
    Pid = -2.0 * mm3(mm3(mm3(Rd, skew(wd)), A) + mm3(Rd, Ad), Se3)
    # coupling term kappa = (T / k_q) Pi^T sat(S) and its derivative
    kap = np.zeros((3, 3))
    PtS = mtv3(Pi, Sb[0])
    kap[0] = (T[0] / k_q) * PtS
    kap[1] = (T[1] * PtS + T[0] * (mtv3(Pid, Sb[0]) + mtv3(Pi, Sb[1]))) / k_q
    kapb, cpl_sat = jet_clip_norm(kap, cpl_max)
    beta = -k_b * qv + kapb[0]  # (A9)
    beta_d = -k_b * qv_d + kapb[1]
    X = we - beta

    Iw = I_hat * w
    wxIw = cross(w, Iw)
    a_t = cross(we, wd_b)  # S(Omega~) R(Q~)^T Omega_d
    M = wxIw - I_hat * a_t + I_hat * dwd_b + I_hat * beta_d - k_om * X - k_q * qv  # (A10)
    rates = wd_b + beta - w_off  # (A12), (A18)

    rate_sat = clamp_body_rates(rates, lim[3], lim[4], lim[5])
    torque_sat = clamp_each(M, lim, 6)

    m_used, I_used = est[E_M], est[E_I:E_I + 3].copy()  # the estimates this update uses (before adapting)
    d_used, D_used = d_hat.copy(), D_hat.copy()

    # ---- adaptation (A4, A11, A14, A15), frozen while any output saturates
    inner_sat = torque_sat if torque_mode else rate_sat
    saturated = thrust_sat or tilt_sat or inner_sat
    new_est = est  # updated in place
    adapting_m = False
    adapting_I = False
    adapting_f = False
    if not saturated and adapt_on:
        lo = np.array((par[P_M_LO],))
        hi = np.array((par[P_M_HI],))
        new_est[E_M:E_M + 1] = projected_step(est[E_M:E_M + 1], np.array((mdot,)), dt, lo, hi)
        adapting_m = mdot != 0.0
    if not saturated and adapt_on and not s_sat:
        # far from the surface (|S| > s_max) d_hat and D_hat hold: a transient is not a force (docs/theory.md)
        new_est[E_D:E_D + 3] = projected_step(d_used, ddot, dt, d_lo, d_max)
        new_est[E_DRAG:E_DRAG + 3] = projected_step(D_used, Ddot, dt, D_lo, D_hi)
        adapting_f = np.any(ddot != 0.0) or np.any(Ddot != 0.0)
    if not saturated and torque_mode and par[P_ADAPT_I] > 0.5:
        wsx = cross(w, X)
        # diag(Omega) S(Omega)^T X = Omega * (X x Omega) = -Omega * (Omega x X)
        Idot = -alp * (-w * wsx - X * a_t + X * dwd_b + X * beta_d)
        lo3 = np.full(3, par[P_I_LO])
        hi3 = np.full(3, par[P_I_HI])
        new_est[E_I:E_I + 3] = projected_step(I_used, Idot, dt, lo3, hi3)
        adapting_I = True

    out[0] = T[0]
    out[1:4] = rates
    out[4:7] = M
    out[7:11] = qd
    out[11:14] = e
    out[14:17] = S
    out[17:20] = X
    # the Lyapunov function needs the true m and I: computed by tests, not here
    write_status(out, qe, Fl, m_used, I_used, thrust_sat, tilt_sat, rate_sat, torque_sat,
                 adapting_m or adapting_I or adapting_f, np.nan)
    write_force_estimates(out, d_used, D_used)
    write_attitude_terms(out, wd_b, kapb[0])
    out[O_WD:O_WD + 3] = wd
    out[O_WD + 3:O_WD + 6] = dwd
    out[O_WD + 6:O_WD + 9] = beta
    out[O_WD + 9:O_WD + 12] = beta_d
    out[O_WD + 12:O_WD + 15] = F1[1]
    return out


class ASMC(Controller):
    """The paper's adaptive sliding-mode controller (position + attitude), corrected per docs/theory.md.

    ``m_hat`` [kg] and ``I_hat`` [kg m^2] (diagonal) are the current estimates; they start at the nominal
    values of the setup and stay inside its bounds.  Output: thrust + torque (``setup.output == "torque"``)
    or thrust + body rates (``"rates"``; inertia adaptation is then not used and I_hat stays nominal).
    """

    name = "asmc"
    adaptive = True

    def __init__(self, setup: ControllerSetup, gains: Section | ASMCGains | None = None):
        super().__init__(setup)
        if isinstance(gains, ASMCGains):
            self.gains = gains
        else:
            self.gains = ASMCGains.from_section(gains, adapt_default=self.adaptive)
        gn = self.gains
        lim = setup.limits
        par = np.zeros(P_LEN)
        par[P_C], par[P_KS], par[P_KQ], par[P_GAMMA], par[P_ALPHA] = gn.c, gn.k_s, gn.k_q, gn.gamma, gn.alpha
        par[P_SMAX], par[P_CPL], par[P_G] = gn.s_max, gn.coupling_max, setup.gravity_m_s2
        par[P_ADAPT_M] = par[P_ADAPT_I] = 1.0 if gn.adapt else 0.0
        par[P_M_LO], par[P_M_HI] = setup.mass_bounds_kg
        par[P_I_LO], par[P_I_HI] = setup.inertia_bounds_kg_m2
        par[P_TORQUE], par[P_DT] = (1.0 if setup.output == "torque" else 0.0), setup.dt
        par[P_KOM:P_KOM + 3] = gn.k_omega  # a scalar broadcasts to the three axes
        par[P_KB:P_KB + 3] = gn.k_beta
        par[P_GAMMA_D], par[P_GAMMA_DRAG] = gn.gamma_d, gn.gamma_drag
        par[P_D_MAX:P_D_MAX + 3] = setup.force_bounds
        par[P_DRAG_LO], par[P_DRAG_HI] = setup.drag_bounds
        self._par = par
        self._lim = np.array([lim.thrust_n[0], lim.thrust_n[1], lim.tilt_max_rad, *lim.rate_max_rad_s,
                              *lim.torque_max_nm], dtype=np.float64)
        self._torque_mode = setup.output == "torque"
        self._dt = setup.dt
        self._est = np.empty(E_LEN)
        self._out = np.zeros(O_LEN)
        self._vel = ConsistentVelocity(gn.velocity_tau_s)
        self._heading = ConsistentHeading(gn.heading_tau_s)
        self._w_off = np.zeros(3)
        self.reset(None)

    # estimates, inspectable
    @property
    def m_hat(self) -> float:
        return float(self._est[0])

    @property
    def I_hat(self) -> np.ndarray:
        return self._est[E_I:E_I + 3].copy()

    @property
    def d_hat(self) -> np.ndarray:
        """World-frame (NED) force-disturbance estimate [N] (A14)."""
        return self._est[E_D:E_D + 3].copy()

    @property
    def drag_hat(self) -> np.ndarray:
        """Linear-drag estimate per world axis [N s/m] (A15): the force model is -drag_hat (.) v."""
        return self._est[E_DRAG:E_DRAG + 3].copy()

    @property
    def internals(self) -> dict:
        """Intermediate signals of the last update (for tests and logs): Omega_d and Omega_d_dot (desired
        body frame) [rad/s, rad/s^2], beta and beta_dot [rad/s, rad/s^2], F_dot [N/s]."""
        o, k = self._out, O_WD
        return {"omega_d": o[k:k + 3].copy(), "omega_d_dot": o[k + 3:k + 6].copy(), "beta": o[k + 6:k + 9].copy(),
                "beta_dot": o[k + 9:k + 12].copy(), "F_dot": o[k + 12:k + 15].copy()}

    def reset(self, state: VehicleState | None) -> None:
        self._est[E_M] = self.setup.nominal_mass_kg
        self._est[E_I:E_I + 3] = self.setup.nominal_inertia_kg_m2
        self._est[E_D:E_D + 3] = self.setup.nominal_force_n
        self._est[E_DRAG:E_DRAG + 3] = self.setup.nominal_drag_n_s_m
        self._vel.reset()
        self._heading.reset()

    @property
    def velocity_bias(self) -> np.ndarray:
        """The velocity correction b_hat [m/s, NED] the position loop adds to the state's velocity (A17)."""
        return self._vel.bias.copy()

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        v = self._vel(state.t, state.p, state.v) if self._vel.on else state.v
        if self._heading.on:
            self._w_off[2] = self._heading(state.t, state.q, state.w)
        out = _asmc_kernel(state.p, v, state.q, state.w, ref.d, ref.yaw, ref.yaw_rate, ref.yaw_acc,
                           self._est, self._par, self._lim, self._w_off)
        if self._vel.on:
            out[REC_VBIAS] = self._vel.bias
        if self._heading.on:
            out[REC_HOFF] = self._w_off
        self._out = out
        return Command(t, out, self._torque_mode)


class SMC(ASMC):
    """Fixed-parameter sliding-mode control: the same law with adaptation off (m_hat, I_hat stay nominal)."""

    name = "smc"
    adaptive = False
