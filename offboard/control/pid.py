"""Cascaded PID position/attitude control as flown on PX4-like stacks (non-adaptive baseline).

All gains are per axis (a scalar in the config means the same value on every axis); products are elementwise.
The controller believes the nominal mass m and inertia I of the setup and never adapts.

  position P      v_sp  = v_d - pos_p (P - P_d)
  velocity PID    e_v   = v_sp - v
                  a_cmd = a_d + vel_p e_v + i_v - vel_d a_meas            (D on the MEASURED acceleration)
                  i_v  += vel_i e_v dt, clamped to |i_v| <= vel_i_max [m/s^2], frozen while any limit
                          acts (thrust, tilt, rate set-point or torque: conditional anti-windup)
                  a_meas = first-order low-pass (vel_d_cutoff_hz) of the finite difference of v
  force           F = m (g e3 - a_cmd)  ->  force_to_attitude: thrust T, Q_d (with yaw), tilt/thrust limits
  attitude P      Q~ = Q_d^-1 (x) Q with eta~ >= 0 (the shorter way round; "2 sign(eta) q~" of PX4)
                  Omega_sp = R(Q~)^T Omega_ff - att_p * 2 q~,  clamped to rate_max (rate_sat)
                  Omega_ff: the body rate of Q_d obtained from force_to_attitude with the force jet
                  [F, -m j_d, -m s_d], i.e. the differential-flatness feed-forward of the reference (jerk, yaw
                  rate) evaluated at the current F (the feedback part of F is treated as constant).  For a
                  hover reference it is zero.
  rates output    Omega_c = Omega_sp                                    (the autopilot's rate loop does the rest)
  torque output   rate PID, inertia-scaled, D on measurement, plus the gyroscopic term:
                  e_w = Omega_sp - Omega
                  M = I (rate_p e_w + i_w - rate_d Omega_dot_meas) + Omega x I Omega,  clamped (torque_sat)
                  i_w += rate_i e_w dt, |i_w| <= rate_i_max [rad/s^2], frozen while the torque limit acts
                  Omega_dot_meas = low-pass (rate_d_cutoff_hz) finite difference of Omega

Integrators and derivatives use the nominal period setup.dt (the controller is assumed to be called at its
rate); the finite differences start at zero on the first update after ``reset``.

Diagnostics: S = v - v_sp = e_dot + pos_p e [m/s] (the velocity-loop error, the analogue of S = e_dot + c e);
X = Omega - Omega_sp [rad/s] (the rate-loop error); F = the limited desired force; lyapunov not reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from offboard.config import Section
from offboard.control.base import Command, Controller, ControllerSetup, checked_record_length
from offboard.control.record import write_status
from offboard.control.saturation import clamp_body_rates, clamp_scalar
from offboard.control.thrust_attitude import force_to_attitude
from offboard.math.small import mtv3
from offboard.math.rotations import cross, quat_conj, quat_mul, rot_bi
from offboard.state import Reference, VehicleState

_O_LEN = checked_record_length(55, __name__)  # the diagnostics record (base.py REC_*), a literal for numba's cache
# 0 T | 1:4 rates | 4:7 torque | 7:11 q_d | 11:14 e | 14:17 S | 17:20 X | 20:24 q_err | 24:27 F
# 27 m | 28:31 I | 31 thrust_sat | 32 tilt_sat | 33 rate_sat | 34 torque_sat

# internal state layout: i_v(3) i_w(3) v_prev(3) a_meas(3) w_prev(3) wdot_meas(3) initialised(1)
_XS_LEN = 19

_VEC_KEYS = ("pos_p", "vel_p", "vel_i", "vel_d", "att_p", "rate_p", "rate_i", "rate_d")
_KEYS = _VEC_KEYS + ("vel_i_max", "vel_d_cutoff_hz", "rate_i_max", "rate_d_cutoff_hz")


def _vec3(sec: Section, key: str, default, positive: bool):
    v = sec.vector(key, 3, list(default), positive=positive)
    for i, x in enumerate(v):
        if x < 0.0:
            raise sec.error(f"{key}[{i}]", f"must be >= 0, got {x}")
    return tuple(v)


@dataclass(frozen=True)
class PIDGains:
    """Gains of the cascaded PID (per axis x, y, z / roll, pitch, yaw).

    pos_p [1/s]; vel_p [1/s], vel_i [1/s^2], vel_d [-]; vel_i_max [m/s^2]; vel_d_cutoff_hz [Hz];
    att_p [1/s] (on 2 q~, i.e. on the small-angle error); rate_p [1/s], rate_i [1/s^2], rate_d [-]
    (all inertia-scaled: torque = I * gain * error); rate_i_max [rad/s^2]; rate_d_cutoff_hz [Hz].
    """

    pos_p: tuple[float, float, float] = (2.3, 2.3, 2.3)
    vel_p: tuple[float, float, float] = (13.0, 13.0, 13.0)
    vel_i: tuple[float, float, float] = (40.0, 40.0, 40.0)
    vel_d: tuple[float, float, float] = (0.0, 0.0, 0.0)
    vel_i_max: float = 10.0
    vel_d_cutoff_hz: float = 20.0
    att_p: tuple[float, float, float] = (10.0, 10.0, 10.0)
    rate_p: tuple[float, float, float] = (100.0, 100.0, 100.0)
    rate_i: tuple[float, float, float] = (50.0, 50.0, 50.0)
    rate_d: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_i_max: float = 30.0
    rate_d_cutoff_hz: float = 30.0

    @staticmethod
    def from_section(sec: Section | None) -> "PIDGains":
        d = PIDGains()
        if sec is None:
            return d
        sec.check_keys(_KEYS)
        kw = {}
        for k in _VEC_KEYS:
            kw[k] = _vec3(sec, k, getattr(d, k), positive=k in ("pos_p", "vel_p", "att_p", "rate_p"))
        kw["vel_i_max"] = sec.number("vel_i_max", d.vel_i_max, lo=0.0)
        kw["vel_d_cutoff_hz"] = sec.positive("vel_d_cutoff_hz", d.vel_d_cutoff_hz)
        kw["rate_i_max"] = sec.number("rate_i_max", d.rate_i_max, lo=0.0)
        kw["rate_d_cutoff_hz"] = sec.positive("rate_d_cutoff_hz", d.rate_d_cutoff_hz)
        return PIDGains(**kw)


@njit(cache=True)
def _pid_kernel(p, v, q, w, rp, rv, ra, rj, rs, yaw3, xs, par, lim, torque_mode, dt):
    """One cascaded-PID update.  par = [pos_p x3, vel_p x3, vel_i x3, vel_d x3, att_p x3, rate_p x3,
    rate_i x3, rate_d x3, vel_i_max, a_vel (LPF coefficient), rate_i_max, a_rate, g, m, I x3];
    lim = [t_min, t_max, tilt_max, rate_max x3, torque_max x3]; xs (see _XS_LEN) is updated in place."""
    vel_i_max, a_vel, rate_i_max, a_rate, g, m = par[24], par[25], par[26], par[27], par[28], par[29]
    I = par[30:33]
    out = np.empty(_O_LEN)
    init = xs[18] > 0.5

    # ---- position P, velocity PID -> desired force
    e = p - rp
    ev = np.empty(3)
    Fj = np.zeros((3, 3))
    for i in range(3):
        ev[i] = rv[i] - par[i] * e[i] - v[i]
        if init:
            xs[9 + i] += a_vel * ((v[i] - xs[6 + i]) / dt - xs[9 + i])
        a_cmd = ra[i] + par[3 + i] * ev[i] + xs[i] - par[9 + i] * xs[9 + i]
        Fj[0, i] = -m * a_cmd
        Fj[1, i] = -m * rj[i]
        Fj[2, i] = -m * rs[i]
    Fj[0, 2] += m * g
    T, qd, wd, dwd, Fl, tilt_sat, thrust_sat = force_to_attitude(Fj, yaw3, lim[2], lim[0], lim[1])

    # ---- attitude P (+ rate feed-forward) -> rate set-point
    qe = quat_mul(quat_conj(qd), q)
    if qe[3] < 0.0:
        for i in range(4):
            qe[i] = -qe[i]
    Re = rot_bi(qe)
    wff = mtv3(Re, wd)
    rates = np.empty(3)
    for i in range(3):
        rates[i] = wff[i] - par[12 + i] * 2.0 * qe[i]
    rate_sat = clamp_body_rates(rates, lim[3], lim[4], lim[5])

    # ---- rate PID (torque output)
    M = np.zeros(3)
    torque_sat = False
    if torque_mode:
        wxIw = cross(w, I * w)
        for i in range(3):
            if init:
                xs[15 + i] += a_rate * ((w[i] - xs[12 + i]) / dt - xs[15 + i])
            ew = rates[i] - w[i]
            M[i] = I[i] * (par[15 + i] * ew + xs[3 + i] - par[21 + i] * xs[15 + i]) + wxIw[i]
            M[i], s = clamp_scalar(M[i], -lim[6 + i], lim[6 + i])
            torque_sat = torque_sat or s
        if not torque_sat:
            for i in range(3):
                xs[3 + i], _ = clamp_scalar(xs[3 + i] + par[18 + i] * (rates[i] - w[i]) * dt, -rate_i_max, rate_i_max)

    # ---- velocity integrator (conditional anti-windup) and derivative memories
    if not (thrust_sat or tilt_sat or rate_sat or torque_sat):
        for i in range(3):
            xs[i], _ = clamp_scalar(xs[i] + par[6 + i] * ev[i] * dt, -vel_i_max, vel_i_max)
    for i in range(3):
        xs[6 + i] = v[i]
        xs[12 + i] = w[i]
    xs[18] = 1.0

    out[0] = T[0]
    out[1:4] = rates
    out[4:7] = M
    out[7:11] = qd
    out[11:14] = e
    for i in range(3):
        out[14 + i] = v[i] - rv[i] + par[i] * e[i]
        out[17 + i] = w[i] - rates[i]
    write_status(out, qe, Fl, m, I, thrust_sat, tilt_sat, rate_sat, torque_sat, False, np.nan)  # never adapts
    return out


def _lpf_coeff(cutoff_hz: float, dt: float) -> float:
    """Coefficient of y += a (x - y): a first-order low-pass with the given cut-off, discretised at dt."""
    return dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz))


class PID(Controller):
    """Cascaded P / PID / P / PID controller (see the module docstring), nominal m and I, no adaptation.

    Output: thrust + body torque (``setup.output == "torque"``) or thrust + body rates (``"rates"``; the rate
    PID is then the autopilot's and is not run here).  ``reset`` clears integrators and derivative filters.
    """

    name = "pid"

    def __init__(self, setup: ControllerSetup, gains: Section | PIDGains | None = None):
        super().__init__(setup)
        self.gains = gains if isinstance(gains, PIDGains) else PIDGains.from_section(gains)
        gn = self.gains
        lim = setup.limits
        dt = setup.dt
        self._par = np.array([*gn.pos_p, *gn.vel_p, *gn.vel_i, *gn.vel_d, *gn.att_p, *gn.rate_p, *gn.rate_i,
                              *gn.rate_d, gn.vel_i_max, _lpf_coeff(gn.vel_d_cutoff_hz, dt), gn.rate_i_max,
                              _lpf_coeff(gn.rate_d_cutoff_hz, dt), setup.gravity_m_s2, setup.nominal_mass_kg,
                              *setup.nominal_inertia_kg_m2], dtype=np.float64)
        self._lim = np.array([lim.thrust_n[0], lim.thrust_n[1], lim.tilt_max_rad, *lim.rate_max_rad_s,
                              *lim.torque_max_nm], dtype=np.float64)
        self._torque_mode = setup.output == "torque"
        self._dt = dt
        self._xs = np.zeros(_XS_LEN)
        self._yaw = np.zeros(3)

    @property
    def vel_integral(self) -> np.ndarray:
        """i_v [m/s^2], the velocity-loop integrator."""
        return self._xs[0:3].copy()

    @property
    def rate_integral(self) -> np.ndarray:
        """i_w [rad/s^2], the rate-loop integrator (torque output only)."""
        return self._xs[3:6].copy()

    def reset(self, state: VehicleState | None) -> None:
        self._xs[:] = 0.0

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        y = self._yaw
        y[0] = ref.yaw
        y[1] = ref.yaw_rate
        y[2] = ref.yaw_acc
        out = _pid_kernel(state.p, state.v, state.q, state.w, ref.p, ref.v, ref.a, ref.j, ref.s, y, self._xs,
                          self._par, self._lim, self._torque_mode, self._dt)
        return Command(t, out, self._torque_mode)
