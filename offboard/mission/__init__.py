"""Mission files -> trajectories: QGroundControl ``.plan``, ``QGC WPL 110``, MAVSDK-style CSV, and the
project's own YAML mission format (``{name, description, frame: local|home, duration_s, trajectory}``, or a
scenario file whose mission is taken).

:func:`load_mission` picks the format from the content (not the extension): a JSON object -> .plan, a
``QGC WPL`` first line -> WPL, a first line naming ``t`` and ``px`` columns -> CSV, anything else -> YAML.
Geographic formats come out in the "home" frame (NED metres relative to the planned home); CSV in "local".
"""

from __future__ import annotations

import math
from pathlib import Path

from offboard.config import ConfigError, load_yaml, read_text
from offboard.mission.common import MissionFile, MissionItem, SkippedItem, geodetic_to_ned, ned_to_geodetic
from offboard.mission.csv_traj import SampledTrajectory, load_csv, parse_csv
from offboard.mission.qgc_plan import load_plan, parse_plan
from offboard.mission.wpl import format_wpl, load_wpl, parse_wpl

__all__ = ["MissionFile", "SkippedItem", "MissionItem", "load_mission", "load_plan", "load_wpl", "load_csv",
           "load_yaml_mission", "parse_plan", "parse_wpl", "parse_csv", "format_wpl", "SampledTrajectory",
           "geodetic_to_ned", "ned_to_geodetic", "detect_format", "mission_from_scenario"]


def detect_format(text: str) -> str:
    """"plan", "wpl", "csv" or "yaml" from the file's content."""
    body = text.lstrip("\ufeff \t\r\n")
    if body.startswith("{"):
        return "plan"
    first = body.splitlines()[0] if body else ""
    if first.strip().startswith("QGC WPL"):
        return "wpl"
    cols = [c.strip() for c in first.split(",")]
    if len(cols) > 1 and "t" in cols and "px" in cols:
        return "csv"
    return "yaml"


def load_yaml_mission(path) -> MissionFile:
    """The project's YAML mission (as ``offboard fly --mission``) or a scenario file's mission."""
    from offboard.trajectory import join_section, make_trajectory

    p = Path(path)
    top = load_yaml(p)
    if top.has("vehicle"):
        from offboard.scenario import load_scenario

        return mission_from_scenario(load_scenario(p))
    top.check_keys({"name", "description", "frame", "duration_s", "trajectory"})
    tsec = top.section("trajectory")
    tr = make_trajectory(tsec)
    frame = top.string("frame", "local", choices=("local", "home"))
    dur = top.positive("duration_s") if top.has("duration_s") else None
    return MissionFile(top.string("name", p.stem), frame, tr, [], str(p), duration_s=dur, join=join_section(tsec))


def mission_from_scenario(sc) -> MissionFile:
    """A loaded scenario's own mission (frame "local"; a join starts at the scenario's initial position)."""
    from offboard.trajectory import join_section, make_trajectory

    tsec = sc.mission.section("trajectory")
    join = join_section(tsec)
    return MissionFile(sc.name, "local", make_trajectory(tsec), [], sc.source, duration_s=float(sc.duration_s),
                       join=join, start=sc.initial.p.copy() if join is not None else None)


def load_mission(path, *, max_speed_m_s: float = 3.0, max_acc_m_s2: float = 2.0) -> MissionFile:
    """Load any supported mission file (format from its content); max speed [m/s] / acceleration [m/s^2]
    bound the waypoint paths built from .plan and WPL files (CSV and YAML carry their own timing)."""
    for name, x in (("max_speed_m_s", max_speed_m_s), ("max_acc_m_s2", max_acc_m_s2)):
        if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
            raise ValueError(f"{name} must be > 0, got {x!r}")
    text = read_text(path)
    kind = detect_format(text)
    if kind == "plan":
        return load_plan(path, max_speed_m_s=max_speed_m_s, max_acc_m_s2=max_acc_m_s2)
    if kind == "wpl":
        return load_wpl(path, max_speed_m_s=max_speed_m_s, max_acc_m_s2=max_acc_m_s2)
    if kind == "csv":
        return load_csv(path)
    return load_yaml_mission(path)
