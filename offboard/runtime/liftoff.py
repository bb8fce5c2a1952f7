"""Lift-off: level attitude and a thrust ramp until the vehicle is off the ground (pure, no I/O).

On the ground a position controller acts on a vehicle that cannot move: its attitude loop commands body
rates (1-2 rad/s measured on PX4 SIH), and with little thrust margin (a vehicle heavier than its hover
throttle says) the autopilot's allocator keeps the torque and cuts the collective, so it never leaves the
ground.  Before the plan starts, the sequence therefore flies this phase:

* body rates hold the attitude level: w_cmd = -k_level * (roll, pitch) [rad/s], |w_cmd| <= rate_max, yaw rate 0;
* thrust T(t) = T_start + ramp * t, clipped to T_max, with T_start = start_fraction * m g and ramp =
  ramp_per_s * m g [N/s] (m: the controller's mass guess, g [m/s^2]);
* airborne once the estimate is `height_m` above where the phase started (NED: z decreased) *and* climbing at
  `climb_m_s` or faster — then the thrust that lifted it is an estimate of the weight (`thrust_at_liftoff`).
  Both, and not small: PX4 SIH's EKF2 drifted 0.20 m up at 0.19 m/s on the ground (SIH_MASS 1.6, thrust below
  the weight), which a 0.15 m height test alone took for a lift-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from offboard.math.rotations import quat_to_euler
from offboard.state import VehicleState


@dataclass(frozen=True)
class LiftoffOptions:
    """start_fraction, ramp_per_s: of the hover thrust guess (-, 1/s); height_m [m]; climb_m_s [m/s]; k_level [1/s];
    rate_max [rad/s]; timeout_s [s] (vehicle time)."""

    start_fraction: float = 0.7
    ramp_per_s: float = 0.4
    height_m: float = 0.3
    climb_m_s: float = 0.3
    k_level: float = 2.0
    rate_max: float = 0.5
    timeout_s: float = 10.0

    def __post_init__(self):
        for name in ("ramp_per_s", "height_m", "climb_m_s", "k_level", "rate_max", "timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"liftoff {name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.start_fraction <= 1.0:
            raise ValueError(f"liftoff start_fraction must be in [0, 1], got {self.start_fraction}")


class Liftoff:
    """One lift-off from `t0` [s] and the ground state `p0` (NED [m]); hover_n = m_guess g [N]; thrust_max_n [N]."""

    def __init__(self, t0: float, p0, hover_n: float, thrust_max_n: float, options: LiftoffOptions | None = None):
        if not (hover_n > 0 and thrust_max_n > 0):
            raise ValueError(f"liftoff needs hover and max thrust > 0, got {hover_n}, {thrust_max_n}")
        self.opt = options or LiftoffOptions()
        self.t0 = float(t0)
        self.z0 = float(np.asarray(p0, dtype=float)[2])
        self.hover_n = float(hover_n)
        self.thrust_max_n = float(thrust_max_n)
        self.airborne = False
        self.thrust_at_liftoff: float | None = None
        self.t_liftoff: float | None = None
        self.last_thrust_n = 0.0

    def thrust(self, t: float) -> float:
        """The ramp at time t [s] [N]."""
        o = self.opt
        return min(self.thrust_max_n, self.hover_n * (o.start_fraction + o.ramp_per_s * max(0.0, t - self.t0)))

    def timed_out(self, t: float) -> bool:
        return not self.airborne and t - self.t0 > self.opt.timeout_s

    def step(self, t: float, state: VehicleState) -> tuple[np.ndarray, float]:
        """(body rates [rad/s, FRD], collective thrust [N]) for this step; updates `airborne`."""
        o = self.opt
        roll, pitch, _ = quat_to_euler(state.q)
        rates = np.clip(-o.k_level * np.array((roll, pitch, 0.0)), -o.rate_max, o.rate_max)
        if not self.airborne and self.z0 - float(state.p[2]) >= o.height_m and -float(state.v[2]) >= o.climb_m_s:
            self.airborne = True
            self.t_liftoff = t
            self.thrust_at_liftoff = self.last_thrust_n
        thrust = self.last_thrust_n if self.airborne else self.thrust(t)
        self.last_thrust_n = thrust
        return rates, thrust
