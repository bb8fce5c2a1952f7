"""Sampled trajectories in the CSV layout of MAVSDK's ``offboard_from_csv`` example -> a smooth Trajectory.

Columns (header line required, order free, comma-separated)::

    t,px,py,pz,vx,vy,vz,ax,ay,az,yaw[,mode]

t [s] strictly increasing; px, py, pz [m] NED position (MAVSDK ``PositionNedYaw``: the vehicle's local NED
frame, so the result has ``frame = "local"``); vx, vy, vz [m/s] and ax, ay, az [m/s^2] NED; yaw [deg]
(MAVSDK's ``yaw_deg``, 0 = north, clockwise positive), unwrapped across +-180. ``mode`` (the example's
integer phase code) is accepted and ignored; any other column is rejected (a misspelt name must not be
dropped silently). Mission time 0 is the first sample (t is shifted if it does not start at 0).

Between samples k and k+1 each axis is the quintic Hermite polynomial matching p, v and a at both ends, so
p is C2 and v, a, j, s are the polynomial's analytic derivatives (j and s jump at samples). Yaw uses the same
interpolation with yaw rate and acceleration estimated from the samples (central differences on the
non-uniform grid, one-sided at the ends). After the last sample the base class holds the last p and yaw with
zero derivatives (a step if the file ends moving).
"""

from __future__ import annotations

import bisect
import csv
import io
import math
from pathlib import Path

import numpy as np

from offboard.config import ConfigError, read_text
from offboard.mission.common import MissionFile
from offboard.state import Reference
from offboard.trajectory.base import Trajectory

COLUMNS = ("t", "px", "py", "pz", "vx", "vy", "vz", "ax", "ay", "az", "yaw")
OPTIONAL = ("mode",)


def _quintic(p0, v0, a0, p1, v1, a1, h):
    """Coefficients c0..c5 (in u = tau / h, each of shape like p0) of the quintic Hermite segment."""
    P = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    V = (v1 - v0 - a0 * h) * h
    A = (a1 - a0) * h * h
    return np.stack([p0, v0 * h, 0.5 * a0 * h * h, 10 * P - 4 * V + 0.5 * A, -15 * P + 7 * V - A,
                     6 * P - 3 * V + 0.5 * A])


def _fd(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """First derivative of samples y(t) (non-uniform, second-order central inside, one-sided at ends)."""
    if len(t) < 2:
        return np.zeros_like(y)
    return np.gradient(y, t, edge_order=1)


class SampledTrajectory(Trajectory):
    """Piecewise quintic Hermite through samples ``t`` (n), ``p``, ``v``, ``a`` (n x 3), ``yaw`` (n, rad,
    continuous); ``t`` strictly increasing, shifted so that t[0] = 0."""

    continuous_derivatives = 2

    def __init__(self, t, p, v, a, yaw):
        t = np.asarray(t, float)
        if t.ndim != 1 or len(t) < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("need >= 2 samples with strictly increasing t")
        self.t = t - t[0]
        self.p, self.v, self.a = (np.asarray(x, float).reshape(len(t), 3) for x in (p, v, a))
        self.yaw = np.asarray(yaw, float).reshape(len(t))
        yr = _fd(self.t, self.yaw)
        ya = _fd(self.t, yr)
        h = np.diff(self.t)
        # coefficients: (6, n-1, 4) = position axes + yaw
        P = np.column_stack([self.p, self.yaw])
        V = np.column_stack([self.v, yr])
        A = np.column_stack([self.a, ya])
        self._c = _quintic(P[:-1], V[:-1], A[:-1], P[1:], V[1:], A[1:], h[:, None])
        self._h = h
        self._starts = self.t[:-1].tolist()
        self.duration = float(self.t[-1])
        self._end = (self.p[-1].copy(), float(self.yaw[-1]))

    def _eval(self, t: float) -> Reference:
        i = min(max(bisect.bisect_right(self._starts, t) - 1, 0), len(self._h) - 1)
        h = self._h[i]
        u = (t - self._starts[i]) / h
        c0, c1, c2, c3, c4, c5 = self._c[:, i]
        d0 = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
        d1 = c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))
        d2 = 2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))
        d3 = 6 * c3 + u * (24 * c4 + u * 60 * c5)
        d4 = 24 * c4 + u * 120 * c5
        r = 1.0 / h
        d = np.empty((5, 3))
        d[0], d[1], d[2], d[3], d[4] = d0[:3], d1[:3] * r, d2[:3] * r * r, d3[:3] * r ** 3, d4[:3] * r ** 4
        return Reference.from_array(d, float(d0[3]), float(d1[3] * r), float(d2[3] * r * r))


def parse_csv(text: str, source: str) -> SampledTrajectory:
    """Parse the CSV text (see the module docstring) into a SampledTrajectory."""
    rows = list(csv.reader(io.StringIO(text)))
    first = next((k for k, r in enumerate(rows) if any(c.strip() for c in r)), None)
    if first is None:
        raise ConfigError(f"{source}: line 1: header: empty file (expected {','.join(COLUMNS)})")
    header = [c.strip() for c in rows[first]]
    for c in header:
        if c not in COLUMNS and c not in OPTIONAL:
            raise ConfigError(f"{source}: line {first + 1}: header: unknown column {c!r} "
                              f"(expected {','.join(COLUMNS)}[,{','.join(OPTIONAL)}])")
    if len(set(header)) != len(header):
        raise ConfigError(f"{source}: line {first + 1}: header: duplicate column in {header}")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"{source}: line {first + 1}: header: missing column(s) {', '.join(missing)}")
    col = {c: header.index(c) for c in COLUMNS}
    data, t_prev = [], None
    for k in range(first + 1, len(rows)):
        r = rows[k]
        if not any(c.strip() for c in r):
            continue
        line = k + 1
        if len(r) != len(header):
            raise ConfigError(f"{source}: line {line}: expected {len(header)} fields, got {len(r)}")
        vals = []
        for c in COLUMNS:
            s = r[col[c]].strip()
            try:
                v = float(s)
            except ValueError:
                raise ConfigError(f"{source}: line {line}: {c}: expected a number, got {s!r}") from None
            if not math.isfinite(v):
                raise ConfigError(f"{source}: line {line}: {c}: must be finite, got {s!r}")
            vals.append(v)
        if t_prev is not None and not vals[0] > t_prev:
            raise ConfigError(f"{source}: line {line}: t: must increase strictly, got {vals[0]:g} after {t_prev:g}")
        t_prev = vals[0]
        data.append(vals)
    if len(data) < 2:
        raise ConfigError(f"{source}: line {len(rows) + 1}: need at least 2 samples, got {len(data)}")
    a = np.array(data)
    yaw = np.unwrap(np.radians(a[:, 10]))
    return SampledTrajectory(a[:, 0], a[:, 1:4], a[:, 4:7], a[:, 7:10], yaw)


def load_csv(path) -> MissionFile:
    """Load a MAVSDK offboard_from_csv style trajectory (see the module docstring); frame "local"."""
    text = read_text(path)
    traj = parse_csv(text, str(path))
    return MissionFile(Path(path).stem, "local", traj, [], str(path))
