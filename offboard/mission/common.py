"""What every mission-file loader shares: the result record, MAVLink mission items and their conversion
into a :class:`~offboard.trajectory.WaypointPath` in home-relative NED.

Geodesy: global positions are mapped to NED about the planned home (lat0, lon0, alt0) with the
equirectangular (flat-earth) approximation on the WGS-84 ellipsoid::

    north = (lat - lat0) * R_M(lat0),   east = (lon - lon0) * R_N(lat0) * cos(lat0),   down = -(alt - alt0)

with R_M, R_N the meridional and prime-vertical radii of curvature at lat0. The horizontal error against
the exact local tangent plane grows like d^2 / R: below ~0.2 m at 1 km from home at mid latitudes
(|error| <~ d^2 tan(lat0) / R_E), ~4 m at 5 km. ``down`` is height difference (not the tangent-plane
coordinate, which would drop d^2 / 2R = 8 cm at 1 km): for flying, height above home is what matters.

Command subset (MAVLink ``MAV_CMD``), parameters p1..p7 (p5..p7 = x/lat, y/lon, z/alt):

* 16 NAV_WAYPOINT: p1 hold [s], p4 yaw [deg] (NaN: keep the previous yaw); p2, p3 (acceptance / pass
  radius) are ignored: every waypoint is reached at rest.
* 22 NAV_TAKEOFF: p4 yaw [deg]; climbs vertically above the current horizontal position (home for the first
  item), then flies to p5/p6 if they are given (not NaN and not both 0). The climb from the ground itself is
  the flight sequence's business: the path starts at the first item's point.
* 19 NAV_LOITER_TIME: p1 hold [s] at p5/p6/p7 (NaN / 0,0 horizontal: the current position); the loiter
  radius p3 is ignored (we hold at the point).
* 21 NAV_LAND: flies to p5/p6 (NaN / 0,0: stays) at the current height, then descends to p7 (in the item's
  frame; 0 relative = home height). p4 yaw. Ends the mission.
* 20 NAV_RETURN_TO_LAUNCH: back above home at the current height, then down to home height. Ends the
  mission (items after LAND / RTL are reported as skipped).
* 178 DO_CHANGE_SPEED: p2 speed [m/s] for the following legs (-1: no change, -2: back to the default),
  clamped to max_speed with a warning.

Frames (``MAV_FRAME``) of positional items: 0 GLOBAL and 5 GLOBAL_INT (alt AMSL), 3 GLOBAL_RELATIVE_ALT and
6 GLOBAL_RELATIVE_ALT_INT (alt above home), 1 LOCAL_NED (x north, y east, z down [m], taken relative to
home). The _INT frames are stored in degrees in .plan and WPL files, like the others. Other frames
(e.g. 10 GLOBAL_TERRAIN_ALT) are rejected. Commands outside the subset are never dropped silently: they are
listed in ``MissionFile.skipped`` with their index, command number and the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from offboard.config import ConfigError
from offboard.trajectory.base import Trajectory
from offboard.trajectory.waypoints import Waypoint, WaypointPath

NAV_WAYPOINT, NAV_LOITER_TIME, NAV_RTL, NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED = 16, 19, 20, 21, 22, 178
SUPPORTED = {NAV_WAYPOINT: "NAV_WAYPOINT", NAV_LOITER_TIME: "NAV_LOITER_TIME", NAV_RTL: "NAV_RETURN_TO_LAUNCH",
             NAV_LAND: "NAV_LAND", NAV_TAKEOFF: "NAV_TAKEOFF", DO_CHANGE_SPEED: "DO_CHANGE_SPEED"}
POSITIONAL = {NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF}
FRAME_GLOBAL, FRAME_LOCAL_NED, FRAME_GLOBAL_REL, FRAME_GLOBAL_INT, FRAME_GLOBAL_REL_INT = 0, 1, 3, 5, 6
FRAMES = {FRAME_GLOBAL: "GLOBAL", FRAME_LOCAL_NED: "LOCAL_NED", FRAME_GLOBAL_REL: "GLOBAL_RELATIVE_ALT",
          FRAME_GLOBAL_INT: "GLOBAL_INT", FRAME_GLOBAL_REL_INT: "GLOBAL_RELATIVE_ALT_INT"}

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class SkippedItem:
    """A mission item that is not flown: ``index`` (as the file numbers it), ``command`` (MAV_CMD, None
    for a non-command item such as a QGC ComplexItem) and ``reason``."""

    index: int
    command: int | None
    reason: str


@dataclass
class MissionFile:
    """A loaded mission: ``frame`` "home" (positions relative to the take-off point, NED) or "local" (the
    vehicle's local NED frame), ``trajectory`` in that frame, ``skipped`` items, ``source`` file path,
    ``warnings`` (things that were flown differently from the file, e.g. a clamped speed), ``home``
    (lat [deg], lon [deg], alt AMSL [m]) for geographic missions, else None; ``duration_s`` a YAML
    mission's own segment length (None: the trajectory's duration)."""

    name: str
    frame: str
    trajectory: Trajectory
    skipped: list[SkippedItem]
    source: str
    warnings: list[str] = field(default_factory=list)
    home: tuple | None = None
    duration_s: float | None = None  # a YAML mission's own duration_s, if it gives one
    end: str | None = None  # "land" (NAV_LAND) or "rtl" (NAV_RETURN_TO_LAUNCH): the mission ends on the ground
    descent_start_s: float | None = None  # with `end`: when the final descent begins (the path is at rest)
    join: object = None  # a YAML mission's join spec (offboard/trajectory/join.py), None: no join
    start: object = None  # a scenario's mission: where its join begins (the initial position, NED [m])

    def flown(self) -> tuple[Trajectory, float | None]:
        """(trajectory, duration [s] or None if unbounded) of the part that offboard flies: a mission that ends
        in NAV_LAND / NAV_RETURN_TO_LAUNCH stops where the final descent begins (the vehicle is at rest
        there); the landing itself is the autopilot's (``offboard fly`` hands back to AUTO.LAND / LAND)."""
        from offboard.trajectory.transform import Truncated

        if self.end is not None and self.descent_start_s is not None:
            return Truncated(self.trajectory, self.descent_start_s), float(self.descent_start_s)
        if self.duration_s is not None:
            return self.trajectory, float(self.duration_s)
        d = self.trajectory.duration
        return self.trajectory, (float(d) if math.isfinite(d) else None)


@dataclass(frozen=True)
class MissionItem:
    """One MAVLink mission item as read from a file; ``where`` names it in errors (file and item/line)."""

    index: int
    command: int
    frame: int
    params: tuple  # p1..p7 (NaN where the file has none)
    autocontinue: bool
    where: str


def geodetic_to_ned(lat: float, lon: float, alt: float, home) -> np.ndarray:
    """Equirectangular NED [m] of (lat, lon [deg], alt [m]) about home (lat0, lon0, alt0) (same altitude
    reference as home); see the module docstring for the error."""
    lat0, lon0, alt0 = home
    phi = math.radians(lat0)
    s2 = math.sin(phi) ** 2
    r_n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
    r_m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    dlon = (lon - lon0 + 180.0) % 360.0 - 180.0
    return np.array([math.radians(lat - lat0) * r_m, math.radians(dlon) * r_n * math.cos(phi), -(alt - alt0)])


def ned_to_geodetic(ned, home) -> tuple[float, float, float]:
    """Inverse of :func:`geodetic_to_ned` (exact inverse of the same approximation)."""
    lat0, lon0, alt0 = home
    phi = math.radians(lat0)
    s2 = math.sin(phi) ** 2
    r_n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)
    r_m = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    return (lat0 + math.degrees(ned[0] / r_m), lon0 + math.degrees(ned[1] / (r_n * math.cos(phi))),
            alt0 - ned[2])


def _nan(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def _position(item: MissionItem, home, current: np.ndarray, allow_keep: bool, land: bool = False) -> np.ndarray:
    """The item's point in home-relative NED. With ``allow_keep``, NaN (or 0, 0) lat/lon keeps the current
    horizontal position and a NaN altitude the current height."""
    x, y, z = item.params[4:7]
    f = item.frame
    if f not in FRAMES:
        raise ConfigError(f"{item.where}: frame: unsupported MAV_FRAME {f} for command {item.command} "
                          f"(supported: {', '.join(f'{k} {v}' for k, v in FRAMES.items())})")
    keep_h = allow_keep and (_nan(x) or _nan(y) or (f != FRAME_LOCAL_NED and x == 0 and y == 0))
    keep_v = allow_keep and _nan(z)
    for name, val, kept in (("param5 (x/lat)", x, keep_h), ("param6 (y/lon)", y, keep_h),
                            ("param7 (z/alt)", z, keep_v)):
        if not kept and (_nan(val) or not math.isfinite(val)):
            raise ConfigError(f"{item.where}: {name}: expected a finite number, got {val}")
    if f == FRAME_LOCAL_NED:
        p = np.array([x if not keep_h else 0.0, y if not keep_h else 0.0, z if not keep_v else 0.0], float)
    else:
        if not keep_h and not (-90.0 <= x <= 90.0 and -180.0 <= y <= 360.0):
            raise ConfigError(f"{item.where}: param5/param6 (lat/lon): not a position in degrees: {x}, {y}")
        alt = 0.0 if keep_v else (z if f in (FRAME_GLOBAL_REL, FRAME_GLOBAL_REL_INT) else z - home[2])
        p = geodetic_to_ned(home[0], home[1], home[2], home) if keep_h else geodetic_to_ned(x, y, home[2], home)
        p[2] = -alt
    if keep_h:
        p[0], p[1] = current[0], current[1]
    if keep_v:
        p[2] = current[2]
    return p


def _yaw(item: MissionItem, k: int = 3):
    v = item.params[k]
    if _nan(v):
        return None
    if not math.isfinite(v):
        raise ConfigError(f"{item.where}: param{k + 1} (yaw): expected a finite number or NaN, got {v}")
    return math.radians(v)


def _hold(item: MissionItem) -> float:
    v = item.params[0]
    if _nan(v):
        return 0.0
    if not (math.isfinite(v) and v >= 0.0):
        raise ConfigError(f"{item.where}: param1 (hold time): must be >= 0 s, got {v}")
    return float(v)


def build_path(items, home, source: str, *, max_speed_m_s: float, max_acc_m_s2: float, skipped=None):
    """WaypointPath (home-relative NED) through the flyable ``items`` (see the module docstring); returns
    (path, skipped, warnings, end) with end = (kind "land" | "rtl", descent start [s]) when a NAV_LAND or
    NAV_RETURN_TO_LAUNCH ends the mission, else None. ``home`` = (lat, lon, alt AMSL) or None (then only
    LOCAL_NED is allowed)."""
    skipped = list(skipped or [])
    warnings: list[str] = []
    wps: list[Waypoint] = []
    cur = np.zeros(3)
    speed = None  # None: the path default
    ended = None

    def add(p, yaw=None, hold=0.0):
        nonlocal cur
        wps.append(Waypoint(tuple(float(c) for c in p), yaw, hold, speed if wps else None))
        cur = np.asarray(p, float)

    for it in items:
        if ended is not None:
            skipped.append(SkippedItem(it.index, it.command, f"after {ended}, which ends the mission"))
            continue
        if it.command not in SUPPORTED:
            skipped.append(SkippedItem(it.index, it.command, f"MAV_CMD {it.command} is not flown by offboard"))
            continue
        if it.command in POSITIONAL and it.frame != FRAME_LOCAL_NED and home is None:
            raise ConfigError(f"{it.where}: frame: global frame {it.frame} but the file has no home position")
        if not it.autocontinue and it.command in POSITIONAL:
            warnings.append(f"{it.where}: autocontinue is 0; offboard continues anyway")
        if it.command == NAV_WAYPOINT:
            add(_position(it, home, cur, False), _yaw(it), _hold(it))
        elif it.command == NAV_LOITER_TIME:
            add(_position(it, home, cur, True), None, _hold(it))
        elif it.command == NAV_TAKEOFF:
            target = _position(it, home, cur, True)
            yaw = _yaw(it)
            add([cur[0], cur[1], target[2]], yaw)
            if np.linalg.norm(target[:2] - cur[:2]) > 1e-3:
                add(target, yaw)
        elif it.command == NAV_LAND:
            target = _position(it, home, cur, True)
            yaw = _yaw(it)
            if np.linalg.norm(target[:2] - cur[:2]) > 1e-3:
                add([target[0], target[1], cur[2]], yaw)
            add(target, yaw)
            ended = "NAV_LAND"
        elif it.command == NAV_RTL:
            if np.linalg.norm(cur[:2]) > 1e-3:
                add([0.0, 0.0, cur[2]])
            add([0.0, 0.0, 0.0])
            ended = "NAV_RETURN_TO_LAUNCH"
        elif it.command == DO_CHANGE_SPEED:
            v = it.params[1]
            if _nan(v) or not math.isfinite(v):
                raise ConfigError(f"{it.where}: param2 (speed): expected a number [m/s], got {v}")
            if v == -2.0:
                speed = None
            elif v > 0.0:
                if v > max_speed_m_s:
                    warnings.append(f"{it.where}: param2 (speed): {v:g} m/s clamped to max_speed {max_speed_m_s:g}")
                    v = max_speed_m_s
                speed = float(v)
            elif v != -1.0:
                raise ConfigError(f"{it.where}: param2 (speed): must be > 0, -1 (no change) or -2 (default), got {v}")
    if not wps:
        raise ConfigError(f"{source}: mission items: no flyable position item "
                          f"(NAV_WAYPOINT / TAKEOFF / LOITER_TIME / LAND)")
    path = WaypointPath(wps, max_speed_m_s, max_acc_m_s2)
    end = None
    if ended is not None:
        # the final descent is the last leg (from the point above the landing spot); with a single
        # waypoint there is nothing before it
        t0 = path.departure_times[-2] if len(wps) > 1 else 0.0
        end = ("land" if ended == "NAV_LAND" else "rtl", float(t0))
    return path, skipped, warnings, end
