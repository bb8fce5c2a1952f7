"""``QGC WPL 110`` waypoint text files (Mission Planner / QGC / MAVProxy) -> :class:`MissionFile`.

Layout: the header line ``QGC WPL 110``, then one item per line, tab-separated (any whitespace is
accepted)::

    INDEX  CURRENT_WP  FRAME  COMMAND  P1  P2  P3  P4  X/LAT  Y/LON  Z/ALT  AUTOCONTINUE

Item 0 is the home position (lat, lon, alt AMSL; its frame and command are not checked beyond being
integers); items 1.. are the mission. Blank lines are ignored. ``nan`` is accepted for a parameter.
Indices in errors and ``skipped`` are the file's INDEX column. Commands and frames: see
:mod:`offboard.mission.common`.
"""

from __future__ import annotations

import math
from pathlib import Path

from offboard.config import ConfigError, read_text
from offboard.mission.common import MissionFile, MissionItem, build_path

HEADER = "QGC WPL 110"
_FIELDS = ("index", "current", "frame", "command", "param1", "param2", "param3", "param4", "x/lat",
           "y/lon", "z/alt", "autocontinue")


def parse_wpl(text: str, source: str):
    """Parse WPL 110 text: returns (home (lat, lon, alt AMSL), [MissionItem]) (home item excluded)."""
    lines = text.splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise ConfigError(f"{source}: line 1: header: expected {HEADER!r}, got {lines[0] if lines else ''!r}")
    if lines[0].split() != HEADER.split():
        raise ConfigError(f"{source}: line 1: header: only {HEADER!r} is supported, got {lines[0].strip()!r}")
    home, items = None, []
    expect = 0
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cols = line.split()
        where = f"{source}: line {n}"
        if len(cols) != len(_FIELDS):
            raise ConfigError(f"{where}: expected {len(_FIELDS)} columns ({' '.join(_FIELDS)}), got {len(cols)}")
        vals = []
        for k, (name, c) in enumerate(zip(_FIELDS, cols)):
            try:
                v = float(c)
            except ValueError:
                raise ConfigError(f"{where}: {name}: expected a number, got {c!r}") from None
            if k in (0, 1, 2, 3, 11) and not (math.isfinite(v) and v == int(v)):
                raise ConfigError(f"{where}: {name}: expected an integer, got {c!r}")
            vals.append(v)
        idx = int(vals[0])
        if idx != expect:
            raise ConfigError(f"{where}: index: expected {expect} (items numbered from 0 = home), got {idx}")
        expect += 1
        if idx == 0:
            home = (vals[8], vals[9], vals[10])
            if not all(math.isfinite(x) for x in home):
                raise ConfigError(f"{where} (item 0, home): x/lat, y/lon, z/alt: must be finite, got {home}")
            continue
        items.append(MissionItem(idx, int(vals[3]), int(vals[2]), tuple(vals[4:11]), bool(vals[11]),
                                 f"{where} (item {idx})"))
    if home is None:
        raise ConfigError(f"{source}: line 2: item 0 (home): missing")
    return home, items


def format_wpl(home, items) -> str:
    """WPL 110 text for ``home`` (lat, lon, alt AMSL) and ``items`` (MissionItem or (command, frame,
    params[7], autocontinue)), numbered 1.. after the home item."""
    def fmt(x):
        return "nan" if math.isnan(x) else repr(float(x))

    out = [HEADER, "\t".join(["0", "1", "0", "16", "0", "0", "0", "0", fmt(home[0]), fmt(home[1]),
                              fmt(home[2]), "1"])]
    for i, it in enumerate(items, start=1):
        if isinstance(it, MissionItem):
            cmd, frame, params, auto = it.command, it.frame, it.params, it.autocontinue
        else:
            cmd, frame, params, auto = it
        out.append("\t".join([str(i), "0", str(frame), str(cmd)] + [fmt(p) for p in params] +
                             [str(int(bool(auto)))]))
    return "\n".join(out) + "\n"


def load_wpl(path, *, max_speed_m_s: float = 3.0, max_acc_m_s2: float = 2.0) -> MissionFile:
    """Load a QGC WPL 110 file (see the module docstring)."""
    text = read_text(path)
    home, items = parse_wpl(text, str(path))
    traj, skipped, warnings, end = build_path(items, home, str(path), max_speed_m_s=max_speed_m_s,
                                         max_acc_m_s2=max_acc_m_s2)
    return MissionFile(Path(path).stem, "home", traj, skipped, str(path), warnings, home,
                       end=end[0] if end else None, descent_start_s=end[1] if end else None)
