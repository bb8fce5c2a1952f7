"""The flight plan: take-off, mission, brake, return -- one reference in plan time, built before the flight.

Segments (each a :class:`~offboard.trajectory.Trajectory` sampled at its own local time):

  climb     vertical, from where the vehicle stands to the start altitude (only from the ground)
  transfer  horizontal to the mission's start point (when it is not above the take-off point)
  settle    hover at the start point (the controller's estimates settle, the vehicle comes to rest)
  run-up    only before a mission that starts moving and asks for no join (a sampled CSV trajectory): from
            rest behind its start to its first sample with every derivative (braking played backwards)
  mission   the scenario's trajectory, joined smoothly from the start point (or from where the vehicle is,
            when it is already flying there), for the mission's duration
  brake     from the mission's last reference (position .. snap, yaw .. yaw acceleration) to rest, a
            degree-9 polynomial per axis matching all of them (no jump in any derivative)
  return    to a point above the take-off point (optional), then a short hover: the hand-back point

Every join is the 9th-order smoothstep of offboard/trajectory/join.py, so the reference stays smooth up to snap
from the ground to the hand-back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.state import Reference
from offboard.trajectory import Hover, Joined, Trajectory, default_join_time, with_join


@dataclass(frozen=True)
class Segment:
    name: str
    traj: Trajectory
    start: float  # plan time [s]
    duration: float


class BrakeToRest(Trajectory):
    """From ``ref0`` (all derivatives) to rest at a point ahead, over ``duration`` [s]; yaw likewise."""

    def __init__(self, ref0: Reference, duration: float):
        T = float(duration)
        self.duration = T
        d0 = np.asarray(ref0.d, dtype=float)  # rows p, v, a, j, s
        y0 = np.array([ref0.yaw, ref0.yaw_rate, ref0.yaw_acc, 0.0, 0.0])
        cols = [self._best(d0[:, i], T) for i in range(3)]
        cols.append(self._best(y0, T))
        self.c = np.array(cols)  # (4, 10) coefficients, ascending powers
        self.dc = [self.c]
        for _ in range(4):
            prev = self.dc[-1]
            self.dc.append(prev[:, 1:] * np.arange(1, prev.shape[1]))

    @classmethod
    def _best(cls, start, T):
        """The rest point is free: the one minimising the integral of the squared acceleration (the solution
        is affine in it, so two solves and a 1-D least squares)."""
        c0 = cls._solve(start, start[0], T)
        c1 = cls._solve(start, start[0] + 1.0, T)
        dc = c1 - c0
        tt = np.linspace(0.0, T, 101)
        acc = np.arange(2, 10) * np.arange(1, 9)
        a0 = np.polynomial.polynomial.polyval(tt, c0[2:] * acc)
        ab = np.polynomial.polynomial.polyval(tt, dc[2:] * acc)
        den = float(ab @ ab)
        g = -float(a0 @ ab) / den if den > 0 else 0.0
        return c0 + g * dc

    @staticmethod
    def _solve(start, end_value, T):
        c = np.zeros(10)
        fact = [1.0, 1.0, 2.0, 6.0, 24.0]
        for n in range(5):
            c[n] = start[n] / fact[n]
        A = np.zeros((5, 5))
        b = np.zeros(5)
        for n in range(5):  # n-th derivative at T
            for j, k in enumerate(range(5, 10)):
                A[n, j] = math.perm(k, n) * T ** (k - n)
            known = sum(math.perm(k, n) * c[k] * T ** (k - n) for k in range(n, 5))
            b[n] = (end_value if n == 0 else 0.0) - known
        c[5:] = np.linalg.solve(A, b)
        return c

    def _eval(self, t: float) -> Reference:
        vals = [np.polynomial.polynomial.polyval(t, dc.T) for dc in self.dc]
        d = np.array([v[:3] for v in vals])
        return Reference(d[0], d[1], d[2], d[3], d[4], float(vals[0][3]), float(vals[1][3]), float(vals[2][3]))


def _reversed(r: Reference) -> Reference:
    """``r`` with time reversed: the odd derivatives (v, j, yaw rate) change sign."""
    d = np.array(r.d, dtype=float)
    d[1] *= -1.0
    d[3] *= -1.0
    return Reference.from_array(d, r.yaw, -r.yaw_rate, r.yaw_acc)


class RunUp(Trajectory):
    """From rest (at a point behind) to ``ref0`` with all its derivatives, over ``duration`` [s]: braking from
    ``ref0`` played backwards. It leads into a mission that starts moving (a sampled CSV trajectory) without
    cutting its beginning, as a join onto the moving trajectory would."""

    def __init__(self, ref0: Reference, duration: float):
        self.brake = BrakeToRest(_reversed(ref0), duration)
        self.duration = self.brake.duration

    def _eval(self, t: float) -> Reference:
        return _reversed(self.brake.sample(self.duration - t))


def brake_time(ref0: Reference, max_acc: float = 6.0, t_min: float = 1.0, t_max: float = 12.0) -> float:
    """The shortest braking time (t_min, 1.1 t_min, ...) keeping |a| within max(max_acc, 1.05 |a0|), or the
    one with the lowest peak |a| if none does (a large initial jerk can make any brake exceed the limit)."""
    a_lim = max(max_acc, 1.05 * float(np.linalg.norm(ref0.a)))
    best, best_peak = t_min, math.inf
    T = t_min
    while T <= t_max:
        b = BrakeToRest(ref0, T)
        peak = max(float(np.linalg.norm(b._eval(t).a)) for t in np.linspace(0.0, T, 60))
        if peak <= a_lim:
            return T
        if peak < best_peak:
            best, best_peak = T, peak
        T *= 1.1
    return best


class FlightPlan(Trajectory):
    """Segments back to back in plan time; after the last one the final point is held.

    ``offset`` [m, NED] is added to every position: when the autopilot's estimator resets its local frame (the
    reported position jumps while the vehicle does not move), :meth:`shift` moves the whole reference with the
    frame, so the vehicle keeps flying the same path in the world (re-anchoring, offboard/runtime/sequence.py).
    """

    def __init__(self, segments: list[Segment]):
        if not segments:
            raise ValueError("empty flight plan")
        self.segments = segments
        self.duration = segments[-1].start + segments[-1].duration
        self._names = [s.name for s in segments]
        self.offset = np.zeros(3)

    def shift(self, delta) -> None:
        """Move the reference by ``delta`` [m, NED] (the local frame's jump: new frame - old frame)."""
        d = np.asarray(delta, dtype=float).reshape(3)
        if not np.all(np.isfinite(d)):
            raise ValueError(f"flight plan shift must be finite, got {d.tolist()}")
        self.offset = self.offset + d

    def segment_index(self, t: float) -> int:
        for i in range(len(self.segments) - 1, -1, -1):
            if t >= self.segments[i].start:
                return i
        return 0

    def segment(self, name: str) -> Segment | None:
        for s in self.segments:
            if s.name == name:
                return s
        return None

    def sample(self, t: float) -> Reference:
        if t != t:
            raise ValueError("flight plan sampled at t = NaN")
        seg = self.segments[self.segment_index(t)]
        r = seg.traj.sample(min(max(t - seg.start, 0.0), seg.duration))
        if self.offset.any():
            d = np.array(r.d, dtype=float)
            d[0] += self.offset
            r = Reference.from_array(d, r.yaw, r.yaw_rate, r.yaw_acc)
        return r

    def _eval(self, t: float) -> Reference:
        return self.sample(t)

    def points(self, dt: float = 0.05) -> np.ndarray:
        """Positions along the whole plan every dt [s] (for the geofence check)."""
        n = int(math.ceil(self.duration / dt)) + 1
        return np.array([self.sample(min(k * dt, self.duration)).p for k in range(n)])


def _matchable(traj: Trajectory, r: Reference) -> Reference:
    """``r`` without the derivatives ``traj`` does not keep continuous (a sampled trajectory's jerk and snap
    are artefacts of its interpolation: a run-up or a brake matching them would swing far out)."""
    n = traj.continuous_derivatives
    if n >= 4:
        return r
    d = np.array(r.d, dtype=float)
    d[n + 1:] = 0.0
    return Reference.from_array(d, r.yaw, r.yaw_rate, r.yaw_acc)


def _go(p_from, yaw, p_to, max_speed: float, max_acc: float) -> tuple[Trajectory, float]:
    target = Hover(np.asarray(p_to, dtype=float), yaw)
    T = default_join_time(target, p_from, max_speed, max_acc, t_min=1.0)
    return Joined(target, p_from, yaw, T), T


def build_plan(mission: Trajectory, mission_duration: float, p_now, yaw_now: float, *, on_ground: bool,
               start=None, join=None, home=None, climb_speed: float = 1.5, transfer_speed: float = 2.0,
               settle_s: float = 1.5, return_alt_m: float | None = 2.5, return_speed: float = 4.0,
               brake_acc: float = 6.0, hover_end_s: float = 1.0) -> FlightPlan:
    """The plan from where the vehicle is now (see the module docstring).

    mission: the trajectory (mission time 0 = its start); start: where the mission begins (default: the
    trajectory's position at 0; with a join, the scenario's initial position); join: the mission's join spec
    (offboard/trajectory/join.py) from the start point; home: the take-off point (for the return).
    """
    p_now = np.asarray(p_now, dtype=float)
    run_up = None
    ref0 = _matchable(mission, mission.sample(0.0))
    if join is None and start is None and float(np.linalg.norm(ref0.v)) > 0.05:
        run_up = RunUp(ref0, brake_time(_reversed(ref0), brake_acc / 3.0))
        start = run_up.sample(0.0).p.copy()
    start = ref0.p.copy() if start is None else np.asarray(start, dtype=float)
    home = p_now.copy() if home is None else np.asarray(home, dtype=float)
    segs: list[Segment] = []
    t = 0.0

    def add(name, traj, dur):
        nonlocal t
        segs.append(Segment(name, traj, t, dur))
        t += dur

    p = p_now
    far = float(np.linalg.norm(start - p_now)) > 0.2
    if far:
        if on_ground or abs(start[2] - p[2]) > 0.3:
            top = np.array([p[0], p[1], start[2]])
            tr, T = _go(p, yaw_now, top, climb_speed, 1.0)
            add("climb", tr, T)
            p = top
        if float(np.linalg.norm(start[:2] - p[:2])) > 0.05:
            tr, T = _go(p, yaw_now, start, transfer_speed, 1.5)
            add("transfer", tr, T)
            p = start
        add("settle", Hover(start, yaw_now), settle_s)
        p = start
    if run_up is not None:
        add("run-up", run_up, run_up.duration)
    mtraj = with_join(mission, p, yaw_now, join) if join is not None else mission
    add("mission", mtraj, float(mission_duration))
    # the state just before the end (a sampled trajectory that ends moving holds its last point from its
    # duration on: the brake must start from the motion, not from that hold)
    end_ref = _matchable(mission, mtraj.sample(math.nextafter(float(mission_duration), 0.0)))
    if float(np.linalg.norm(end_ref.v)) > 0.02 or float(np.linalg.norm(end_ref.a)) > 0.05:
        Tb = brake_time(end_ref, brake_acc)
        br = BrakeToRest(end_ref, Tb)
        add("brake", br, Tb)
        end_ref = br.sample(Tb)
    p_end = end_ref.p.copy()
    yaw_end = float(end_ref.yaw)
    if return_alt_m is not None:
        target = np.array([home[0], home[1], home[2] - return_alt_m])
        if float(np.linalg.norm(target - p_end)) > 0.2:
            tr, T = _go(p_end, yaw_end, target, return_speed, 2.0)
            add("return", tr, T)
            p_end = target
    add("hover", Hover(p_end, yaw_end), hover_end_s)
    return FlightPlan(segs)


__all__ = ["FlightPlan", "Segment", "BrakeToRest", "RunUp", "brake_time", "build_plan"]
