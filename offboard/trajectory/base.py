"""The interface every reference generator implements, and small helpers they share.

A trajectory is a pure function of mission time ``t`` [s] (t = 0 at the start of the mission) returning a
:class:`~offboard.state.Reference`: position and its derivatives up to snap, analytically (the controller
differentiates the virtual force twice, so it needs jerk and snap), and yaw with two derivatives.

Conventions (NED world frame, SI units):

* ``sample(t)`` for ``t < 0`` returns the ``t = 0`` sample (with its derivatives).
* ``sample(t)`` for ``t >= duration`` holds the final point (p and yaw) with all derivatives zero. Periodic or
  unbounded trajectories have ``duration = math.inf``.
* Yaw [rad] is about NED down (0 = north, positive = clockwise seen from above). It is *continuous*, not
  wrapped: a trajectory that keeps turning (tangent yaw on a circle) returns an ever-growing yaw. Consumers
  that compare yaws must wrap the difference (see :func:`wrap_angle`).

``sample`` is called at 1 kHz in simulation, so implementations use scalar ``math`` and build one small numpy
array per field; nothing expensive happens per call.
"""

from __future__ import annotations

import math

import numpy as np

from offboard.state import Reference

TWO_PI = 2.0 * math.pi


def wrap_angle(x: float) -> float:
    """``x`` [rad] wrapped into [-pi, pi)."""
    return (x + math.pi) % TWO_PI - math.pi


class Trajectory:
    """Base class of every reference generator.

    Subclasses set ``duration`` [s] (``math.inf`` when periodic/unbounded) and implement ``_eval(t)`` for
    ``0 <= t < duration`` (it is also called once with ``t = duration`` to find the final point).
    """

    duration: float = math.inf
    # the highest derivative of p that is continuous (4: snap, every analytic trajectory here); a sampled one
    # is C2 and its jerk and snap jump at every sample, so a segment joined onto it matches p, v, a only
    continuous_derivatives: int = 4

    def sample(self, t: float) -> Reference:
        """The reference at mission time ``t`` [s] (see the module docstring for t < 0 and t >= duration)."""
        if not t < self.duration:
            if t != t:
                raise ValueError("trajectory sampled at t = NaN")
            return self._hold()
        return self._eval(t if t > 0.0 else 0.0)

    def initial_position(self) -> np.ndarray:
        """Position [m] NED at t = 0."""
        return self.sample(0.0).p

    # -- for subclasses ---------------------------------------------------------------------------------
    def _eval(self, t: float) -> Reference:  # pragma: no cover - abstract
        raise NotImplementedError

    def _hold(self) -> Reference:
        end = getattr(self, "_end", None)
        if end is None:
            r = self._eval(self.duration)
            end = self._end = (r.p.copy(), float(r.yaw))
        return Reference(end[0].copy(), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), end[1], 0.0, 0.0)


def check_duration(duration: float) -> float:
    d = float(duration)
    if not d > 0.0:
        raise ValueError(f"duration must be > 0 (math.inf for unbounded), got {duration}")
    return d


def yaw_mode(yaw) -> tuple[bool, float]:
    """Parse a ``yaw`` argument: the string ``"tangent"`` or a fixed yaw [rad]. Returns (tangent, fixed_yaw)."""
    if isinstance(yaw, str):
        if yaw != "tangent":
            raise ValueError(f"yaw must be a number [rad] or 'tangent', got {yaw!r}")
        return True, 0.0
    y = float(yaw)
    if not math.isfinite(y):
        raise ValueError(f"yaw must be finite, got {yaw}")
    return False, y


def tangent_yaw_rates(vn, ve, an, ae, jn, je) -> tuple[float, float]:
    """Rate and acceleration [rad/s, rad/s^2] of the heading atan2(ve, vn) of a horizontal velocity.

    With D = vn^2 + ve^2 and N = vn ae - ve an: yaw' = N / D, yaw'' = (N' D - N D') / D^2 where
    N' = vn je - ve jn and D' = 2 (vn an + ve ae). Undefined (division by zero) when the horizontal speed is 0;
    callers only use it on curves whose horizontal speed never vanishes.
    """
    d = vn * vn + ve * ve
    n = vn * ae - ve * an
    dn = vn * je - ve * jn
    dd = 2.0 * (vn * an + ve * ae)
    return n / d, (dn * d - n * dd) / (d * d)
