"""Reference trajectories (NED, SI) with analytic derivatives up to snap, and their YAML factory.

YAML (a ``trajectory:`` mapping; every type also accepts ``join``, see :func:`join_section`)::

    {type: paper, duration_s: 20, offset_m: [0, 0, -5]}         # duration_s optional everywhere (default inf);
                                                                # offset_m: P_d as printed, moved by [n, e, d]
    {type: helix, radius_m: 2, period_s: 10 | angular_rate_rad_s: 0.6, climb_rate_m_s: 0.3,
     center_m: [0, 0, -2] | center_m: [0, 0] + altitude_m: 2, phase_deg: 0, direction: cw | ccw,
     yaw: tangent | fixed, yaw_deg: 0}
    {type: circle, radius_m: 2, speed_m_s: 1 | period_s: 10, center_m / altitude_m, phase_deg, direction,
     yaw, yaw_deg}
    {type: figure_eight, width_m: 6, height_m: 3, period_s: 20, shape: gerono | bernoulli,
     center_m / altitude_m, phase_deg, yaw, yaw_deg}
    {type: hover, position_m: [0, 0, -2], yaw_deg: 0, duration_s: 10}
    {type: waypoints, max_speed_m_s: 5, max_acc_m_s2: 4, speed_m_s: 3, max_yaw_rate_deg_s: 60,
     waypoints: [{position_m: [0, 0, -2], yaw_deg: 0, hold_s: 1, speed_m_s: 2}, ...]}

``yaw_deg`` is only allowed with ``yaw: fixed`` (the default). ``direction: cw`` (default) is clockwise seen
from above. For waypoints, ``speed_m_s`` on a waypoint is the peak speed of the leg arriving there, and a
waypoint without ``yaw_deg`` keeps the previous yaw.
"""

from __future__ import annotations

import math

from offboard.config import Section
from offboard.trajectory.base import Trajectory, wrap_angle
from offboard.trajectory.join import JoinSpec, Joined, default_join_time, join_section, smoothstep9, with_join
from offboard.trajectory.paper import PaperTrajectory
from offboard.trajectory.shapes import Circle, FigureEight, Helix, Hover
from offboard.trajectory.transform import Shifted, Truncated
from offboard.trajectory.waypoints import Waypoint, WaypointPath, smoothstep7

__all__ = [
    "Trajectory", "PaperTrajectory", "Helix", "Circle", "FigureEight", "Hover", "Waypoint", "WaypointPath",
    "Joined", "JoinSpec", "default_join_time", "with_join", "make_trajectory", "join_section", "TYPES",
    "wrap_angle", "smoothstep7", "smoothstep9", "Shifted", "Truncated",
]

TYPES = ("paper", "helix", "circle", "figure_eight", "hover", "waypoints")
_COMMON = {"type", "join", "duration_s"}


def make_trajectory(sec: Section) -> Trajectory:
    """Build the trajectory described by ``sec`` (see the module docstring). The ``join`` key is ignored
    here; read it with :func:`join_section` and apply it with :func:`with_join` once the start is known."""
    kind = sec.string("type", choices=TYPES)
    return _BUILDERS[kind](sec)


# -- builders -----------------------------------------------------------------------------------------------
def _duration(sec: Section) -> float:
    return sec.positive("duration_s") if sec.has("duration_s") else math.inf


def _yaw(sec: Section):
    mode = sec.string("yaw", "fixed", choices=("fixed", "tangent"))
    if mode == "tangent":
        if sec.has("yaw_deg"):
            raise sec.error("yaw_deg", "not allowed with yaw: tangent")
        return "tangent"
    return math.radians(sec.number("yaw_deg", 0.0))


def _center(sec: Section) -> list[float]:
    raw = sec.raw("center_m", [0.0, 0.0])
    if isinstance(raw, (list, tuple)) and len(raw) == 3:
        c = sec.vector("center_m", 3)
        if sec.has("altitude_m"):
            raise sec.error("altitude_m", "give either altitude_m or a 3-component center_m [n, e, d], not both")
        return c
    c = sec.vector("center_m", 2, [0.0, 0.0])
    if not sec.has("altitude_m"):
        raise sec.error("altitude_m", "missing (required unless center_m has 3 components [n, e, d])")
    return c + [-sec.number("altitude_m")]


def _one_of(sec: Section, keys: tuple[str, ...]) -> str:
    given = [k for k in keys if sec.has(k)]
    if not given:
        raise sec.error(keys[0], f"missing (give one of {', '.join(keys)})")
    if len(given) > 1:
        raise sec.error(given[1], f"give only one of {', '.join(keys)}")
    return given[0]


def _clockwise(sec: Section) -> bool:
    return sec.string("direction", "cw", choices=("cw", "ccw")) == "cw"


def _paper(sec: Section) -> Trajectory:
    sec.check_keys(_COMMON | {"offset_m"})
    traj = PaperTrajectory(_duration(sec))
    if sec.has("offset_m"):
        return Shifted(traj, sec.vector("offset_m", 3))  # the printed P_d, placed in the local frame
    return traj


def _helix(sec: Section) -> Trajectory:
    sec.check_keys(_COMMON | {"radius_m", "period_s", "angular_rate_rad_s", "climb_rate_m_s", "center_m",
                              "altitude_m", "phase_deg", "direction", "yaw", "yaw_deg"})
    rate = _one_of(sec, ("period_s", "angular_rate_rad_s"))
    kw = {"period": sec.positive(rate)} if rate == "period_s" else {"angular_rate": sec.positive(rate)}
    return Helix(sec.positive("radius_m"), **kw, climb_rate=sec.number("climb_rate_m_s", 0.0),
                 center=_center(sec), phase=math.radians(sec.number("phase_deg", 0.0)),
                 clockwise=_clockwise(sec), yaw=_yaw(sec), duration=_duration(sec))


def _circle(sec: Section) -> Trajectory:
    sec.check_keys(_COMMON | {"radius_m", "speed_m_s", "period_s", "center_m", "altitude_m", "phase_deg",
                              "direction", "yaw", "yaw_deg"})
    rate = _one_of(sec, ("period_s", "speed_m_s"))
    kw = {"period": sec.positive(rate)} if rate == "period_s" else {"speed": sec.positive(rate)}
    return Circle(sec.positive("radius_m"), **kw, center=_center(sec),
                  phase=math.radians(sec.number("phase_deg", 0.0)), clockwise=_clockwise(sec), yaw=_yaw(sec),
                  duration=_duration(sec))


def _figure_eight(sec: Section) -> Trajectory:
    sec.check_keys(_COMMON | {"width_m", "height_m", "period_s", "shape", "center_m", "altitude_m",
                              "phase_deg", "yaw", "yaw_deg"})
    return FigureEight(sec.positive("width_m"), sec.positive("height_m"), sec.positive("period_s"),
                       shape=sec.string("shape", "gerono", choices=("gerono", "bernoulli")),
                       center=_center(sec), phase=math.radians(sec.number("phase_deg", 0.0)), yaw=_yaw(sec),
                       duration=_duration(sec))


def _hover(sec: Section) -> Trajectory:
    sec.check_keys(_COMMON | {"position_m", "yaw_deg"})
    return Hover(sec.vector("position_m", 3), math.radians(sec.number("yaw_deg", 0.0)), _duration(sec))


def _waypoints(sec: Section) -> Trajectory:
    sec.check_keys({"type", "join", "waypoints", "max_speed_m_s", "max_acc_m_s2", "speed_m_s",
                    "max_yaw_rate_deg_s"})
    vmax = sec.positive("max_speed_m_s")
    amax = sec.positive("max_acc_m_s2")
    speed = sec.positive("speed_m_s", None)
    if speed is not None and speed > vmax:
        raise sec.error("speed_m_s", f"must be <= max_speed_m_s ({vmax}), got {speed}")
    yaw_rate = math.radians(sec.positive("max_yaw_rate_deg_s", 60.0))
    items = sec.raw("waypoints")
    if not isinstance(items, list) or not items:
        raise sec.error("waypoints", f"expected a non-empty list of waypoints, got {items!r}")
    wps = []
    for i, item in enumerate(items):
        w = Section(item, sec.source, f"{sec.path + '.' if sec.path else ''}waypoints[{i}]")
        w.check_keys({"position_m", "yaw_deg", "hold_s", "speed_m_s"})
        leg_speed = w.positive("speed_m_s", None)
        if leg_speed is not None and i == 0:
            raise w.error("speed_m_s", "is the speed of the leg arriving at a waypoint; the first has none")
        if leg_speed is not None and leg_speed > vmax:
            raise w.error("speed_m_s", f"must be <= max_speed_m_s ({vmax}), got {leg_speed}")
        yaw = math.radians(w.number("yaw_deg")) if w.has("yaw_deg") else None
        wps.append(Waypoint(tuple(w.vector("position_m", 3)), yaw, w.number("hold_s", 0.0, lo=0.0), leg_speed))
    return WaypointPath(wps, vmax, amax, speed=speed, max_yaw_rate=yaw_rate)


_BUILDERS = {"paper": _paper, "helix": _helix, "circle": _circle, "figure_eight": _figure_eight,
             "hover": _hover, "waypoints": _waypoints}
