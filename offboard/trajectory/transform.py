"""Trajectories built from other trajectories: shifted by a constant NED offset, or cut short.

A mission written relative to home (``frame: home``) is flown as :class:`Shifted` by the home position; a
mission that ends in a landing is flown up to the start of its final descent as :class:`Truncated` (the
autopilot lands the vehicle, see docs/missions.md).
"""

from __future__ import annotations

import math

import numpy as np

from offboard.state import Reference
from offboard.trajectory.base import Trajectory


class Shifted(Trajectory):
    """``traj`` moved by a constant ``offset`` [m] NED; derivatives and yaw unchanged."""

    def __init__(self, traj: Trajectory, offset):
        self.traj = traj
        self.offset = np.array([float(x) for x in offset])
        if self.offset.shape != (3,) or not np.all(np.isfinite(self.offset)):
            raise ValueError(f"offset must be 3 finite numbers, got {offset!r}")
        self.duration = traj.duration
        self.continuous_derivatives = traj.continuous_derivatives

    def sample(self, t: float) -> Reference:
        r = self.traj.sample(t)
        d = r.d.copy()
        d[0] += self.offset
        return Reference.from_array(d, r.yaw, r.yaw_rate, r.yaw_acc)

    def _eval(self, t: float) -> Reference:
        return self.sample(t)


class Truncated(Trajectory):
    """``traj`` up to ``t_end`` [s], then its point at ``t_end`` held (meant for a ``t_end`` where ``traj`` is
    at rest, e.g. a waypoint's departure time: the hold is then exact, not a step)."""

    def __init__(self, traj: Trajectory, t_end: float):
        t_end = float(t_end)
        if not (t_end >= 0.0 and math.isfinite(t_end)):
            raise ValueError(f"t_end must be >= 0 and finite, got {t_end}")
        self.traj = traj
        self.duration = min(t_end, traj.duration)
        self.continuous_derivatives = traj.continuous_derivatives

    def _eval(self, t: float) -> Reference:
        return self.traj.sample(t)


__all__ = ["Shifted", "Truncated"]
