"""The velocity the position loop uses, made consistent with the position it tracks (docs/theory.md, A17).

The law's sliding surface S = c e + e_dot (A1) takes e_dot = v - v_d from the estimator's velocity.  The proof
needs that velocity to be the derivative of the estimator's position.  A navigation filter does not promise
that: PX4's EKF2 corrects its position at each GPS fusion, and between the fusions its position and its
velocity disagree.  Measured on PX4 v1.15 SIH: d/dt(ODOMETRY position) - ODOMETRY velocity, averaged over
1 s, is 0.06-0.11 m/s RMS per axis, 0.2 m/s at its peak.  With S held at zero, such a bias b leaves a position
error of b / c.

So the loop uses  v_c = v + b_hat, where b_hat is the discrepancy between the position's increments and
the velocity's integral, low-passed with time constant tau [s]:

    r_k   = ((p_k - p_{k-1}) - (v_k + v_{k-1}) / 2 * dt_k) / dt_k     (trapezoidal: exact for a consistent pair)
    b_hat <- b_hat + (dt_k / tau) (r_k - b_hat)                          (first-order low-pass, dt_k << tau)

Above 1 / (2 pi tau) the estimator's velocity is used as it is (its dynamics are the IMU's); below, the
position's derivative.  Samples are taken at the state's own time stamp: a repeated state (dt <= 0) is
skipped, a gap longer than ``gap_s`` or an increment that disagrees by more than ``jump_m`` (an estimator
reset, a GPS jump) restarts the differences without feeding them in, and |b_hat| is bounded by ``max_bias``
[m/s] per axis.  A state predicted forward at constant velocity (offboard/runtime/loop.py, predict_state)
adds only second-order terms.  Pure: no clock, no I/O; world NED, SI units.
"""

from __future__ import annotations

import math

import numpy as np


class ConsistentVelocity:
    """``v_c = v + b_hat`` (see the module docstring).  ``tau_s`` <= 0 or inf: off (v_c = v, b_hat = 0)."""

    def __init__(self, tau_s: float, *, max_bias_m_s: float = 1.0, jump_m: float = 0.2, gap_s: float = 0.5):
        self.tau_s = float(tau_s)
        self.on = 0.0 < self.tau_s < math.inf
        self.max_bias = float(max_bias_m_s)
        self.jump_m = float(jump_m)
        self.gap_s = float(gap_s)
        self.bias = np.zeros(3)
        self.resets = 0  # samples that restarted the differences (gaps, jumps)
        self._t = math.nan
        self._p = np.zeros(3)
        self._v = np.zeros(3)

    def reset(self) -> None:
        """Forget the history and the bias (a new flight)."""
        self.bias[:] = 0.0
        self._t = math.nan

    def __call__(self, t: float, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The velocity to use [m/s, NED] for the state (t [s], p [m], v [m/s]); a new array."""
        if not self.on:
            return np.array(v, dtype=float)
        dt = t - self._t
        if not dt > 0.0:  # the same state again (or the first, t_prev NaN): nothing new to learn
            if self._t != self._t:
                self._remember(t, p, v)
            return v + self.bias
        b = self.bias
        if dt > self.gap_s:
            self.resets += 1
        else:
            px, py, pz = float(p[0]), float(p[1]), float(p[2])
            vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
            h = 0.5 * dt
            dx = (px - self._p[0]) - (vx + self._v[0]) * h
            dy = (py - self._p[1]) - (vy + self._v[1]) * h
            dz = (pz - self._p[2]) - (vz + self._v[2]) * h
            if not (abs(dx) <= self.jump_m and abs(dy) <= self.jump_m and abs(dz) <= self.jump_m):
                self.resets += 1  # a reset, a GPS jump, or a non-finite sample: not learned
            else:
                k = min(dt / self.tau_s, 1.0)
                lim = self.max_bias
                b[0] = min(max(b[0] + k * (dx / dt - b[0]), -lim), lim)
                b[1] = min(max(b[1] + k * (dy / dt - b[1]), -lim), lim)
                b[2] = min(max(b[2] + k * (dz / dt - b[2]), -lim), lim)
        self._remember(t, p, v)
        return v + b

    def _remember(self, t, p, v) -> None:
        self._t = float(t)
        self._p[:] = p
        self._v[:] = v
