"""Ideal rigid-body quadrotor for closed-loop controller tests (no motors, no drag, no delay), RK4 in numba.

    m v_dot = m g e3 - T R_bi(Q) e3 + d(t),   Q_dot = 0.5 Q (x) [Omega; 0]
    torque input:  I Omega_dot = M - Omega x I Omega
    rates input:   Omega_dot = (Omega_c - Omega) / tau      (an ideal first-order rate loop standing in for the
                                                            autopilot's; tau = 0.03 s by default)

d(t) = [a0 sin(wd t), a1 cos(wd t), a2] N (the paper's disturbance with a0 = a1 = 0.5, a2 = 0.3, wd = 0.5);
zero by default.  The command is held constant over a step (zero-order hold), the quaternion is renormalised.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from offboard.math.rotations import quat_derivative, quat_normalize, rot_bi
from offboard.state import VehicleState


@njit(cache=True)
def _deriv(x, t, T, u, rates_mode, m, I, g, tau, dpar):
    q = x[6:10]
    w = x[10:13]
    R = rot_bi(q)
    out = np.empty(13)
    d0 = dpar[0] * math.sin(dpar[3] * t)
    d1 = dpar[1] * math.cos(dpar[3] * t)
    d2 = dpar[2]
    out[0:3] = x[3:6]
    out[3] = -T * R[0, 2] / m + d0 / m
    out[4] = -T * R[1, 2] / m + d1 / m
    out[5] = g - T * R[2, 2] / m + d2 / m
    out[6:10] = quat_derivative(q, w)
    if rates_mode:
        for i in range(3):
            out[10 + i] = (u[i] - w[i]) / tau
    else:
        Iw = I * w
        out[10] = (u[0] - (w[1] * Iw[2] - w[2] * Iw[1])) / I[0]
        out[11] = (u[1] - (w[2] * Iw[0] - w[0] * Iw[2])) / I[1]
        out[12] = (u[2] - (w[0] * Iw[1] - w[1] * Iw[0])) / I[2]
    return out


@njit(cache=True)
def rk4_step(x, t, dt, T, u, rates_mode, m, I, g, tau, dpar):
    """One RK4 step of length dt [s] from time t with the command (T [N], u = torque or rates) held."""
    k1 = _deriv(x, t, T, u, rates_mode, m, I, g, tau, dpar)
    k2 = _deriv(x + 0.5 * dt * k1, t + 0.5 * dt, T, u, rates_mode, m, I, g, tau, dpar)
    k3 = _deriv(x + 0.5 * dt * k2, t + 0.5 * dt, T, u, rates_mode, m, I, g, tau, dpar)
    k4 = _deriv(x + dt * k3, t + dt, T, u, rates_mode, m, I, g, tau, dpar)
    xn = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    xn[6:10] = quat_normalize(xn[6:10])
    return xn


class IdealPlant:
    """The model above with the TRUE parameters; ``step(cmd, dt)`` applies a controller Command."""

    def __init__(self, m=3.5, inertia=(0.045, 0.045, 0.045), g=9.8, tau_rate=0.03, p0=(0, 0, 0), v0=(0, 0, 0),
                 q0=(0, 0, 0, 1), w0=(0, 0, 0), disturbance=(0.0, 0.0, 0.0, 0.0)):
        self.m = float(m)
        self.I = np.asarray(inertia, dtype=np.float64)
        self.g = float(g)
        self.tau = float(tau_rate)
        self.dpar = np.asarray(disturbance, dtype=np.float64)
        self.t = 0.0
        self.x = np.concatenate([p0, v0, q0, w0]).astype(np.float64)

    def state(self) -> VehicleState:
        x = self.x
        return VehicleState(self.t, x[0:3].copy(), x[3:6].copy(), x[6:10].copy(), x[10:13].copy())

    def step(self, cmd, dt: float) -> None:
        rates_mode = cmd.torque is None
        u = np.asarray(cmd.rates if rates_mode else cmd.torque, dtype=np.float64)
        self.x = rk4_step(self.x, self.t, dt, float(cmd.thrust_n), u, rates_mode, self.m, self.I, self.g,
                          self.tau, self.dpar)
        self.t += dt


def simulate(ctl, plant: IdealPlant, ref_fn, t_end: float, dt: float):
    """Closed loop at the controller rate 1/dt.  Returns (t, |e|, states list, commands list) per update."""
    n = int(round(t_end / dt))
    ts = np.empty(n)
    err = np.empty(n)
    states = []
    cmds = []
    for k in range(n):
        t = k * dt
        st = plant.state()
        cmd = ctl.update(t, st, ref_fn(t))
        ts[k] = t
        err[k] = float(np.linalg.norm(cmd.diag.e))
        states.append(st)
        cmds.append(cmd)
        plant.step(cmd, dt)
        if not np.all(np.isfinite(plant.x)):
            raise AssertionError(f"plant state diverged at t = {t:.3f} s")
    return ts, err, states, cmds
