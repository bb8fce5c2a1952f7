"""The rate at which the estimated heading turns beyond the published yaw rate (docs/theory.md, A18).

The attitude loop's body-rate command (A12) is followed by the autopilot's rate loop, which measures the rate
with its gyro.  The attitude the law tracks is the estimator's, and it need not turn at that rate: PX4's EKF2
corrects its heading from the magnetometer and GNSS.  Measured on PX4 v1.15 SIH (first flights with
``--mass-kg 0.8``): 2-3 s into the circle the estimated heading turned by -0.10 rad in 0.3 s while the gyro
showed +0.02 rad/s, and the vehicle, chasing the estimate through a yaw rate loop with a 0.4 s lag, held a
heading error of up to 0.15 rad for a second.

So the command feeds the discrepancy forward:  Omega_c = R(Q~)^T Omega_d + beta - delta_hat e3, where
delta_hat is the estimate's body-z rotation between two samples minus the gyro's, low-passed with time
constant tau [s]:

    r_k       = (2 vec_z(Q_{k-1}^-1 (x) Q_k) - (w_z,k + w_z,k-1) / 2 * dt_k) / dt_k
    delta_hat <- delta_hat + (dt_k / tau) (r_k - delta_hat)

Only the heading: a roll or pitch correction of the estimate tilts the thrust, which the position loop already
answers through S.  Samples are taken at the state's own time stamp (a repeated state is skipped), a gap
longer than ``gap_s`` or an increment beyond ``jump_rad`` (an estimator's yaw reset) restarts the differences
without feeding them in, and |delta_hat| is bounded by ``max_rate`` [rad/s].  Pure: no clock, no I/O; body
FRD, SI units.
"""

from __future__ import annotations

import math

import numpy as np

from offboard.math.rotations import quat_conj, quat_mul


class ConsistentHeading:
    """``delta_hat`` [rad/s] (see the module docstring).  ``tau_s`` <= 0 or inf: off (always 0)."""

    def __init__(self, tau_s: float, *, max_rate_rad_s: float = 0.5, jump_rad: float = 0.05, gap_s: float = 0.5):
        self.tau_s = float(tau_s)
        self.on = 0.0 < self.tau_s < math.inf
        self.max_rate = float(max_rate_rad_s)
        self.jump_rad = float(jump_rad)
        self.gap_s = float(gap_s)
        self.rate = 0.0
        self.resets = 0  # samples that restarted the differences (gaps, jumps)
        self._t = math.nan
        self._q = np.array([0.0, 0.0, 0.0, 1.0])
        self._wz = 0.0

    def reset(self) -> None:
        """Forget the history and the estimate (a new flight)."""
        self.rate = 0.0
        self._t = math.nan

    def __call__(self, t: float, q: np.ndarray, w: np.ndarray) -> float:
        """delta_hat [rad/s, about body z] after the state (t [s], q [x, y, z, w], w [rad/s, body FRD])."""
        if not self.on:
            return 0.0
        dt = t - self._t
        if not dt > 0.0:  # the same state again (or the first, t_prev NaN): nothing new to learn
            if self._t != self._t:
                self._remember(t, q, w)
            return self.rate
        if dt > self.gap_s:
            self.resets += 1
        else:
            dq = quat_mul(quat_conj(self._q), np.asarray(q, dtype=float))
            turn = 2.0 * float(dq[2]) if dq[3] >= 0.0 else -2.0 * float(dq[2])  # body-z angle, the short way
            d = turn - 0.5 * (float(w[2]) + self._wz) * dt
            if not abs(d) <= self.jump_rad:
                self.resets += 1  # a yaw reset, or a non-finite sample: not learned
            else:
                k = min(dt / self.tau_s, 1.0)
                self.rate = min(max(self.rate + k * (d / dt - self.rate), -self.max_rate), self.max_rate)
        self._remember(t, q, w)
        return self.rate

    def _remember(self, t, q, w) -> None:
        self._t = float(t)
        self._q[:] = q
        self._wz = float(w[2])
