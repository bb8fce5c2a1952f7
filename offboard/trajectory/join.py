"""A smooth join from where the vehicle is onto a trajectory.

For t < T (the join time)

    p(t)   = p0   + sigma(t/T) (p_traj(t) - p0)
    yaw(t) = yaw0 + sigma(t/T) (yaw_traj(t) + 2 pi k - yaw0)

with sigma the 9th-order smoothstep sigma(u) = 126u^5 - 420u^6 + 540u^7 - 315u^8 + 70u^9
(sigma(0) = 0, sigma(1) = 1, derivatives 1..4 zero at both ends). Derivatives up to snap follow from the
product rule, p^(n) = sum_k C(n, k) sigma^(k) D^(n-k) with D = p_traj - p0, so:

* at t = 0 the reference is exactly (p0, yaw0) with zero velocity, acceleration, jerk and snap -- whatever
  the trajectory's own velocity at its start (the join absorbs it);
* at t = T position, velocity, acceleration, jerk and snap all equal the trajectory's; from T on the
  trajectory itself is returned.

The integer k (usually 0) is chosen so that the yaw turn at the start is the shortest one
(|yaw_traj(0) + 2 pi k - yaw0| <= pi); after the join the yaw is ``yaw_traj + 2 pi k`` -- the same heading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.config import ConfigError, Section
from offboard.state import Reference
from offboard.trajectory.base import TWO_PI, Trajectory

_arr = np.array

DEFAULT_JOIN_MAX_SPEED_M_S = 2.0
DEFAULT_JOIN_MAX_ACC_M_S2 = 2.0


def smoothstep9(u: float) -> tuple[float, float, float, float, float]:
    """sigma and its derivatives 1..4 with respect to u (u in [0, 1]); w = u (1 - u).

    sigma' = 630 w^4, sigma'' = 2520 w^3 (1-2u), sigma''' = 2520 w^2 (3 - 14 w),
    sigma'''' = 15120 w (1 - 7w)(1 - 2u).
    """
    w = u * (1.0 - u)
    d = 1.0 - 2.0 * u
    w2 = w * w
    return (u ** 5 * (126.0 + u * (-420.0 + u * (540.0 + u * (-315.0 + 70.0 * u)))), 630.0 * w2 * w2,
            2520.0 * w2 * w * d, 2520.0 * w2 * (3.0 - 14.0 * w), 15120.0 * w * (1.0 - 7.0 * w) * d)


class Joined(Trajectory):
    """``traj`` joined smoothly from position ``p0`` [m] NED and yaw ``yaw0`` [rad] over ``t_join`` [s]."""

    def __init__(self, traj: Trajectory, p0, yaw0: float, t_join: float):
        t_join = float(t_join)
        if not (t_join > 0.0 and math.isfinite(t_join)):
            raise ValueError(f"join time must be > 0 and finite, got {t_join}")
        self.traj = traj
        self.p0 = np.array([float(x) for x in p0])
        if self.p0.shape != (3,) or not np.all(np.isfinite(self.p0)):
            raise ValueError(f"p0 must be 3 finite numbers, got {p0!r}")
        self.yaw0 = float(yaw0)
        self.t_join = t_join
        self.duration = max(traj.duration, t_join)
        y_start = traj.sample(0.0).yaw
        self.yaw_shift = TWO_PI * round((self.yaw0 - y_start) / TWO_PI)

    def _eval(self, t: float) -> Reference:
        r = self.traj.sample(t)
        if t >= self.t_join:
            if self.yaw_shift:
                r.yaw += self.yaw_shift
            return r
        T = self.t_join
        s0, s1, s2, s3, s4 = smoothstep9(t / T)
        k = 1.0 / T
        s1 *= k
        s2 *= k * k
        s3 *= k * k * k
        s4 *= (k * k) * (k * k)
        q = self.p0
        d = r.p - q
        dx, dy, dz = d.tolist()
        vx, vy, vz = r.v.tolist()
        ax, ay, az = r.a.tolist()
        jx, jy, jz = r.j.tolist()
        sx, sy, sz = r.s.tolist()
        b1, c1, c2, d1, d2, e1 = 2.0 * s1, 3.0 * s2, 3.0 * s1, 4.0 * s3, 6.0 * s2, 4.0 * s1
        # binomial expansion unrolled per axis (scalar floats are ~2x faster than tiny numpy ops here)
        dyaw = r.yaw + self.yaw_shift - self.yaw0
        return Reference(
            q + s0 * d,
            _arr((s1 * dx + s0 * vx, s1 * dy + s0 * vy, s1 * dz + s0 * vz)),
            _arr((s2 * dx + b1 * vx + s0 * ax, s2 * dy + b1 * vy + s0 * ay, s2 * dz + b1 * vz + s0 * az)),
            _arr((s3 * dx + c1 * vx + c2 * ax + s0 * jx, s3 * dy + c1 * vy + c2 * ay + s0 * jy,
                  s3 * dz + c1 * vz + c2 * az + s0 * jz)),
            _arr((s4 * dx + d1 * vx + d2 * ax + e1 * jx + s0 * sx, s4 * dy + d1 * vy + d2 * ay + e1 * jy + s0 * sy,
                  s4 * dz + d1 * vz + d2 * az + e1 * jz + s0 * sz)),
            self.yaw0 + s0 * dyaw,
            s1 * dyaw + s0 * r.yaw_rate,
            s2 * dyaw + b1 * r.yaw_rate + s0 * r.yaw_acc,
        )


def _smoothstep9_arrays(u: np.ndarray):
    w = u * (1.0 - u)
    return (u ** 5 * (126.0 + u * (-420.0 + u * (540.0 + u * (-315.0 + 70.0 * u)))), 630.0 * w ** 4,
            2520.0 * w ** 3 * (1.0 - 2.0 * u))


def default_join_time(traj: Trajectory, p0, max_speed: float, max_acc: float, *, t_min: float = 0.5,
                      t_max: float = 60.0, growth: float = 1.1, dt: float = 0.005,
                      margin: float = 0.99, overshoot: float = 0.1) -> float:
    """The shortest join time T (from t_min, t_min*growth, ... up to t_max) whose joined reference keeps

        |v(t)| <= max(margin * max_speed, (1 + overshoot) * V_traj)
        |a(t)| <= max(margin * max_acc,   (1 + overshoot) * A_traj)

    for all t in [0, T], checked densely on the grid t = 0, dt, 2 dt, ... (<= T). V_traj and A_traj are the
    trajectory's *own* peak speed and acceleration over [0, T]. For a trajectory within the limits only the
    first terms matter and the limits hold as given (``margin`` < 1 covers the grid's sampling error). When the
    trajectory itself exceeds a limit (the paper's reference starts at 8.8 m/s and peaks at 13.8 m/s^2) no
    join can honour it -- near t = T the join *is* the trajectory -- so the join is only required to stay
    within ``overshoot`` (10 %) of the trajectory's own peaks. Raises ValueError if no T <= t_max works.
    Cost: one trajectory sample per dt up to the returned T plus a few vector operations per candidate
    (milliseconds).
    """
    p0 = np.asarray(p0, dtype=float).reshape(3)
    if not (max_speed > 0 and max_acc > 0 and t_min > 0 and t_max >= t_min and growth > 1 and dt > 0):
        raise ValueError("default_join_time: limits, t_min, dt must be > 0, t_max >= t_min, growth > 1")
    ts: list[float] = []
    P: list[np.ndarray] = []
    V: list[np.ndarray] = []
    A: list[np.ndarray] = []
    T = t_min
    while T <= t_max * (1.0 + 1e-12):
        n = int(math.floor(T / dt + 1e-9)) + 1
        while len(ts) < n:
            t = len(ts) * dt
            r = traj.sample(t)
            ts.append(t)
            P.append(r.p)
            V.append(r.v)
            A.append(r.a)
        t = np.asarray(ts[:n])
        d = np.asarray(P[:n]) - p0
        v, a = np.asarray(V[:n]), np.asarray(A[:n])
        v_lim = max(margin * max_speed, (1.0 + overshoot) * float(np.max(np.linalg.norm(v, axis=1))))
        a_lim = max(margin * max_acc, (1.0 + overshoot) * float(np.max(np.linalg.norm(a, axis=1))))
        s0, s1, s2 = _smoothstep9_arrays(t / T)
        s1 = (s1 / T)[:, None]
        s2 = (s2 / (T * T))[:, None]
        s0 = s0[:, None]
        vj = s1 * d + s0 * v
        aj = s2 * d + 2.0 * s1 * v + s0 * a
        if np.max(np.linalg.norm(vj, axis=1)) <= v_lim and np.max(np.linalg.norm(aj, axis=1)) <= a_lim:
            return T
        T *= growth
    raise ValueError(f"no join time up to {t_max} s keeps the join within {max_speed} m/s and {max_acc} m/s^2 "
                     f"(start {p0.tolist()} is too far from the trajectory start for these limits)")


@dataclass(frozen=True)
class JoinSpec:
    """How to join: a fixed ``time_s`` [s], or ``time_s=None`` for :func:`default_join_time` with the given
    limits (None: taken from :func:`with_join`'s arguments, then the trajectory's own ``max_speed`` /
    ``max_acc`` attributes, then DEFAULT_JOIN_*). ``where`` names the config field for error messages."""

    time_s: float | None = None
    max_speed_m_s: float | None = None
    max_acc_m_s2: float | None = None
    where: str = ""


def with_join(traj: Trajectory, p0, yaw0: float, spec, *, max_speed: float | None = None,
              max_acc: float | None = None) -> Trajectory:
    """``traj`` joined from (p0, yaw0) according to ``spec``: None (no join: ``traj`` itself), a join time
    [s], ``"auto"``, a :class:`JoinSpec` (from :func:`join_section`, whose errors name the config field) or a
    raw mapping ``{time_s: ..., max_speed_m_s: ..., max_acc_m_s2: ...}``."""
    if spec is None:
        return traj
    if isinstance(spec, dict):  # a raw YAML mapping {time_s: ...}: parse it like a config section
        spec = join_section(Section({"join": spec}, "<with_join>"))
    if isinstance(spec, str):
        if spec != "auto":
            raise ValueError(f"join spec must be None, a time [s], 'auto' or a JoinSpec, got {spec!r}")
        spec = JoinSpec()
    elif isinstance(spec, bool):
        raise ValueError(f"join spec must be None, a time [s], 'auto' or a JoinSpec, got {spec!r}")
    elif not isinstance(spec, JoinSpec):
        spec = JoinSpec(time_s=float(spec))
    if spec.time_s is not None:
        return Joined(traj, p0, yaw0, spec.time_s)
    vmax = _first(spec.max_speed_m_s, max_speed, getattr(traj, "max_speed", None), DEFAULT_JOIN_MAX_SPEED_M_S)
    amax = _first(spec.max_acc_m_s2, max_acc, getattr(traj, "max_acc", None), DEFAULT_JOIN_MAX_ACC_M_S2)
    try:
        t_join = default_join_time(traj, p0, vmax, amax)
    except ValueError as exc:
        if spec.where:
            raise ConfigError(f"{spec.where}: {exc}") from None
        raise
    return Joined(traj, p0, yaw0, t_join)


def _first(*xs):
    for x in xs:
        if x is not None:
            return float(x)
    raise AssertionError("unreachable")


def join_section(sec: Section) -> JoinSpec | None:
    """The ``join`` entry of ``sec`` (the trajectory section, or a mission section holding ``join`` next to
    ``trajectory``): absent/null/false -> None (no join); ``auto``;
    a number (join time [s]); or ``{time_s: 3}`` / ``{time_s: auto, max_speed_m_s: 2, max_acc_m_s2: 2}``."""
    if not sec.has("join") or sec.raw("join") is False:
        return None
    v = sec.raw("join")
    where = sec.where("join")
    if isinstance(v, str):
        if v != "auto":
            raise sec.error("join", f"expected 'auto', a time [s] or a mapping {{time_s: ...}}, got {v!r}")
        return JoinSpec(where=where)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return JoinSpec(time_s=sec.positive("join"), where=where)
    j = sec.section("join")
    j.check_keys({"time_s", "max_speed_m_s", "max_acc_m_s2"})
    t = j.raw("time_s", "auto")
    if t == "auto":
        return JoinSpec(None, j.positive("max_speed_m_s", None), j.positive("max_acc_m_s2", None), where)
    for k in ("max_speed_m_s", "max_acc_m_s2"):
        if j.has(k):
            raise j.error(k, "only used with time_s: auto")
    return JoinSpec(time_s=j.positive("time_s"), where=where)
