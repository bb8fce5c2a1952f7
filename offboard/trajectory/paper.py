"""The paper's reference trajectory, exactly as printed.

    P_d(t) = [-5 sin(pi t / 2),  2.5 sin(pi t / 2),  -0.5 t]  [m]   (NED)

Note: as printed this is NOT a helix. Both horizontal components share the same sine, so the horizontal
track is the straight segment from (5, -2.5) to (-5, 2.5) m (through the origin, direction (-2, 1)), flown
back and forth with period 4 s, while the vehicle climbs steadily at 0.5 m/s (NED down = -0.5 t). A helix
would need a cosine in one horizontal component; use :class:`offboard.trajectory.shapes.Helix` for that.

At t = 0 the reference is at the origin but already moving at |v| = sqrt((5 w)^2 + (2.5 w)^2 + 0.5^2)
~= 8.8 m/s (w = pi/2), so a vehicle starting at rest needs a join (:mod:`offboard.trajectory.join`).
Peak acceleration is 5.59 w^2 ~= 13.8 m/s^2. Yaw is 0 throughout.
"""

from __future__ import annotations

import math

import numpy as np

from offboard.state import Reference
from offboard.trajectory.base import Trajectory, check_duration

_W = 0.5 * math.pi  # rad/s
_AN, _AE, _CLIMB = -5.0, 2.5, 0.5  # m, m, m/s (NED down rate is -_CLIMB)


class PaperTrajectory(Trajectory):
    """The printed reference P_d(t) = [-5 sin(pi t/2), 2.5 sin(pi t/2), -0.5 t] m, yaw 0.

    ``duration`` [s] defaults to ``math.inf`` (the formula is unbounded); after a finite duration the final
    point is held.
    """

    def __init__(self, duration: float = math.inf):
        self.duration = check_duration(duration)

    def _eval(self, t: float) -> Reference:
        w = _W
        s = math.sin(w * t)
        c = math.cos(w * t)
        w2 = w * w
        k1, k2, k3, k4 = w * c, -w2 * s, -w2 * w * c, w2 * w2 * s  # derivatives 1..4 of sin(w t)
        d = np.empty((5, 3))
        d[0, 0], d[0, 1], d[0, 2] = _AN * s, _AE * s, -_CLIMB * t
        d[1, 0], d[1, 1], d[1, 2] = _AN * k1, _AE * k1, -_CLIMB
        d[2, 0], d[2, 1], d[2, 2] = _AN * k2, _AE * k2, 0.0
        d[3, 0], d[3, 1], d[3, 2] = _AN * k3, _AE * k3, 0.0
        d[4, 0], d[4, 1], d[4, 2] = _AN * k4, _AE * k4, 0.0
        return Reference.from_array(d)
