"""Smooth rest-to-rest waypoint paths with segment times chosen from the vehicle's speed/acceleration limits.

Each leg from waypoint P_i to P_{i+1} is the straight line

    p(t) = P_i + (P_{i+1} - P_i) sigma7(tau / T_i),   sigma7(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7,

the minimum-snap polynomial for a single segment whose velocity, acceleration and jerk vanish at both ends
(so the vehicle is at rest at every waypoint; snap jumps there, from 0 during a hold to +-840 L / T^4).
Yaw uses the same timing: yaw(t) = Y_i + dY_i sigma7(tau / T_i), dY_i the shortest turn to the next yaw.

Peak factors (with w = u (1 - u)):
    sigma7'  = 140 w^3                -> max 140 / 64 = 35/16 at u = 1/2              (V_PEAK)
    sigma7'' = 420 w^2 (1 - 2u)       -> |.| = 420 w^2 sqrt(1 - 4w), max at w = 1/5:
                                          420 / (25 sqrt 5) = 84 / (5 sqrt 5) ~= 7.513  (A_PEAK)
so a leg of length L and duration T peaks at |v| = V_PEAK L / T and |a| = A_PEAK L / T^2. The leg time is

    T_i = max(V_PEAK L / v_leg,  sqrt(A_PEAK L / a_max),  V_PEAK |dY| / yaw_rate_max,  min_leg_time)

which respects the limits exactly (the speed limit is attained when it is the binding term).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from offboard.state import Reference
from offboard.trajectory.base import Trajectory, wrap_angle

V_PEAK = 35.0 / 16.0
A_PEAK = 84.0 / (5.0 * math.sqrt(5.0))


def smoothstep7(u: float) -> tuple[float, float, float, float, float]:
    """sigma7 and its derivatives 1..4 with respect to u (u in [0, 1])."""
    w = u * (1.0 - u)
    d = 1.0 - 2.0 * u
    return (u ** 4 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u))), 140.0 * w ** 3, 420.0 * w * w * d,
            840.0 * w * (1.0 - 5.0 * w), 840.0 * (1.0 - 10.0 * w) * d)


@dataclass(frozen=True)
class Waypoint:
    """A waypoint: ``position`` [m] NED; ``yaw`` [rad] (None: keep the previous waypoint's yaw, 0 for the
    first); ``hold`` [s] at rest after arriving (for the first waypoint: before leaving); ``speed`` [m/s]
    peak speed of the leg *arriving* here (None: the path's default)."""

    position: tuple
    yaw: float | None = None
    hold: float = 0.0
    speed: float | None = None


def leg_duration(length: float, speed: float, max_acc: float, yaw_change: float = 0.0,
                 max_yaw_rate: float = math.inf, min_time: float = 0.0) -> float:
    """Duration [s] of a rest-to-rest sigma7 leg of ``length`` [m] peaking at <= speed and <= max_acc.

    0 when there is neither motion nor a yaw change.
    """
    if length <= 0.0 and yaw_change == 0.0:
        return 0.0
    t = max(V_PEAK * length / speed, math.sqrt(A_PEAK * length / max_acc), min_time)
    if yaw_change:
        t = max(t, V_PEAK * abs(yaw_change) / max_yaw_rate)
    return t


class WaypointPath(Trajectory):
    """Rest-to-rest minimum-snap path through ``waypoints`` (see the module docstring).

    max_speed [m/s], max_acc [m/s^2]: vehicle limits, respected everywhere; speed [m/s]: default leg speed
    (<= max_speed, default max_speed); max_yaw_rate [rad/s]: limits the yaw turn per leg;
    min_leg_time [s]: lower bound on a leg with motion (avoids huge jerk/snap on very short legs).

    Attributes after construction: ``arrival_times`` (time each waypoint is reached, at rest),
    ``departure_times`` (time it is left), ``leg_times``, ``positions`` (n x 3), ``yaws`` (continuous,
    unwrapped, rad), ``duration``.
    """

    def __init__(self, waypoints, max_speed: float, max_acc: float, *, speed: float | None = None,
                 max_yaw_rate: float = math.radians(60.0), min_leg_time: float = 0.5):
        wps = [w if isinstance(w, Waypoint) else Waypoint(**w) for w in waypoints]
        if not wps:
            raise ValueError("a waypoint path needs at least one waypoint")
        for name, x in (("max_speed", max_speed), ("max_acc", max_acc), ("max_yaw_rate", max_yaw_rate)):
            if not float(x) > 0.0:
                raise ValueError(f"{name} must be > 0, got {x}")
        self.max_speed, self.max_acc = float(max_speed), float(max_acc)
        self.max_yaw_rate = float(max_yaw_rate)
        default_speed = self.max_speed if speed is None else float(speed)
        if not 0.0 < default_speed <= self.max_speed:
            raise ValueError(f"speed must be in (0, max_speed={self.max_speed}], got {speed}")

        pos = np.array([[float(x) for x in w.position] for w in wps], dtype=float)
        if pos.shape != (len(wps), 3) or not np.all(np.isfinite(pos)):
            raise ValueError("every waypoint position must be 3 finite numbers")
        yaws = []
        prev = 0.0
        for w in wps:
            if w.yaw is not None:
                prev = prev + wrap_angle(float(w.yaw) - prev)  # shortest way round, continuous
            yaws.append(prev)
        if wps[0].speed is not None:
            raise ValueError("waypoint 0: speed applies to the leg arriving at a waypoint; the first has none")
        self.positions, self.yaws = pos, yaws

        # pieces: (start time, duration, P_from, dP, yaw_from, dyaw); a hold has dP = 0, dyaw = 0
        starts, pieces = [], []
        t = 0.0
        arrivals, departures, legs = [], [], []
        zero = np.zeros(3)
        for i, w in enumerate(wps):
            hold = float(w.hold)
            if not hold >= 0.0 or not math.isfinite(hold):
                raise ValueError(f"waypoint {i}: hold must be >= 0, got {w.hold}")
            if i > 0:
                v_leg = default_speed if w.speed is None else float(w.speed)
                if not 0.0 < v_leg <= self.max_speed:
                    raise ValueError(f"waypoint {i}: speed must be in (0, max_speed={self.max_speed}], got {w.speed}")
                d = pos[i] - pos[i - 1]
                dy = yaws[i] - yaws[i - 1]
                T = leg_duration(float(np.linalg.norm(d)), v_leg, self.max_acc, dy, self.max_yaw_rate,
                                 min_leg_time)
                legs.append(T)
                if T > 0.0:
                    starts.append(t)
                    pieces.append((T, pos[i - 1], d, yaws[i - 1], dy))
                    t += T
            arrivals.append(t)
            if hold > 0.0 or (i == len(wps) - 1 and not pieces):
                starts.append(t)
                pieces.append((hold, pos[i], zero, yaws[i], 0.0))
                t += hold
            departures.append(t)
        self._starts, self._pieces = starts, pieces
        self.arrival_times, self.departure_times, self.leg_times = arrivals, departures, legs
        self.duration = t
        self._end = (pos[-1].copy(), yaws[-1])

    def _eval(self, t: float) -> Reference:
        i = bisect.bisect_right(self._starts, t) - 1
        T, p0, d, y0, dy = self._pieces[i]
        if dy == 0.0 and not d.any():
            return Reference(p0.copy(), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), y0, 0.0, 0.0)
        u = (t - self._starts[i]) / T
        if u > 1.0:
            u = 1.0
        s0, s1, s2, s3, s4 = smoothstep7(u)
        r1 = 1.0 / T
        s1 *= r1
        s2 *= r1 * r1
        s3 *= r1 * r1 * r1
        s4 *= (r1 * r1) * (r1 * r1)
        return Reference(p0 + s0 * d, s1 * d, s2 * d, s3 * d, s4 * d, y0 + s0 * dy, s1 * dy, s2 * dy)
