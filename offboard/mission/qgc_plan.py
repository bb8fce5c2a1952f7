"""QGroundControl ``.plan`` files (JSON) -> :class:`MissionFile` with a home-relative WaypointPath.

The parts read (QGC's plan file format)::

    {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
     "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                 "plannedHomePosition": [lat_deg, lon_deg, alt_amsl_m],
                 "items": [{"type": "SimpleItem", "command": 16, "frame": 3, "params": [p1, ..., p7],
                            "autoContinue": true, "doJumpId": 1}, {"type": "ComplexItem", ...}, ...]},
     "geoFence": {...}, "rallyPoints": {...}}

QGC writes NaN parameters as ``null``; both ``null`` and a bare ``NaN`` are accepted. ``ComplexItem`` entries
(surveys, corridor scans, structure scans) are not expanded: they are reported in ``skipped`` by their index
in ``mission.items``. Item indices in errors and in ``skipped`` are 0-based positions in ``mission.items``
(which has no home item, unlike a WPL file). Commands and frames: see :mod:`offboard.mission.common`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from offboard.config import ConfigError, read_text
from offboard.mission.common import MissionFile, MissionItem, SkippedItem, build_path


def _num(v, where: str, name: str, *, nan_ok: bool = True) -> float:
    if v is None and nan_ok:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{where}: {name}: expected a number, got {v!r}")
    return float(v)


def _int(d: dict, key: str, where: str) -> int:
    if key not in d:
        raise ConfigError(f"{where}: {key}: missing (required)")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(f"{where}: {key}: expected an integer, got {v!r}")
    return v


def parse_plan(text: str, source: str):
    """Parse .plan JSON text: returns (home (lat, lon, alt) or None, [MissionItem], [SkippedItem])."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{source}: line {exc.lineno}, column {exc.colno}: invalid JSON: {exc.msg}") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{source}: <top>: expected a JSON object, got {type(doc).__name__}")
    if doc.get("fileType") != "Plan":
        raise ConfigError(f"{source}: fileType: expected \"Plan\", got {doc.get('fileType')!r}")
    mission = doc.get("mission")
    if not isinstance(mission, dict):
        raise ConfigError(f"{source}: mission: missing or not an object")
    home = None
    if mission.get("plannedHomePosition") is not None:
        h = mission["plannedHomePosition"]
        if not isinstance(h, list) or len(h) != 3:
            raise ConfigError(f"{source}: mission.plannedHomePosition: expected [lat, lon, alt], got {h!r}")
        home = tuple(_num(x, f"{source}: mission", f"plannedHomePosition[{i}]", nan_ok=False)
                     for i, x in enumerate(h))
        if not all(math.isfinite(x) for x in home):
            raise ConfigError(f"{source}: mission.plannedHomePosition: must be finite, got {h!r}")
    raw = mission.get("items")
    if not isinstance(raw, list):
        raise ConfigError(f"{source}: mission.items: missing or not a list")
    items, skipped = [], []
    for i, it in enumerate(raw):
        where = f"{source}: mission.items[{i}]"
        if not isinstance(it, dict):
            raise ConfigError(f"{where}: expected an object, got {type(it).__name__}")
        kind = it.get("type")
        if kind == "ComplexItem":
            skipped.append(SkippedItem(i, None, f"ComplexItem {it.get('complexItemType', '?')!r} is not expanded"))
            continue
        if kind != "SimpleItem":
            raise ConfigError(f"{where}: type: expected \"SimpleItem\" or \"ComplexItem\", got {kind!r}")
        command = _int(it, "command", where)
        frame = _int(it, "frame", where)
        if "params" not in it:
            raise ConfigError(f"{where}: params: missing (required, 7 numbers)")
        params = it["params"]
        if not isinstance(params, list) or len(params) != 7:
            raise ConfigError(f"{where}: params: expected a list of 7 numbers, got {params!r}")
        ps = tuple(_num(p, where, f"params[{k}]") for k, p in enumerate(params))
        auto = it.get("autoContinue", True)
        if not isinstance(auto, bool):
            raise ConfigError(f"{where}: autoContinue: expected true or false, got {auto!r}")
        items.append(MissionItem(i, command, frame, ps, auto, where))
    return home, items, skipped


def load_plan(path, *, max_speed_m_s: float = 3.0, max_acc_m_s2: float = 2.0) -> MissionFile:
    """Load a QGroundControl .plan file (see the module docstring)."""
    text = read_text(path)
    home, items, skipped = parse_plan(text, str(path))
    traj, skipped, warnings, end = build_path(items, home, str(path), max_speed_m_s=max_speed_m_s,
                                         max_acc_m_s2=max_acc_m_s2, skipped=skipped)
    skipped.sort(key=lambda s: s.index)
    return MissionFile(Path(path).stem, "home", traj, skipped, str(path), warnings, home,
                       end=end[0] if end else None, descent_start_s=end[1] if end else None)
