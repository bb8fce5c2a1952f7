"""Parameter files for ``offboard setup --params``: what a ground station saves, read into ``{name: value}``.

Accepted (format from the content):
- JSON: ``{"NAME": value, ...}`` or ``{"params": {"NAME": value, ...}}`` (the test data of tests/unit/data);
- QGroundControl ``.params``: ``# comments`` and tab-separated ``sysid compid NAME value type`` lines;
- ArduPilot / Mission Planner ``.parm``: ``NAME,value`` or ``NAME value`` lines, ``#`` comments.
Errors name the file and the line.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from offboard.config import ConfigError, read_text

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,15}$")


def _number(path, lineno: int, name: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"{path}: line {lineno}: {name}: not a number: {text!r}") from None
    if not math.isfinite(v):
        raise ConfigError(f"{path}: line {lineno}: {name}: must be finite, got {text!r}")
    return v


def parse_param_text(text: str, path: str = "<params>") -> dict:
    """The parameters in ``text`` (any accepted format) as ``{name: float}``."""
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}: line {exc.lineno}: invalid JSON: {exc.msg}") from None
        if isinstance(data, dict) and isinstance(data.get("params"), dict):
            data = data["params"]
        out = {}
        for k, v in data.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ConfigError(f"{path}: {k}: expected a finite number, got {v!r}")
            out[str(k)] = float(v)
        return out
    out = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        cols = line.split("\t") if "\t" in line else re.split(r"[,\s]+", line)
        cols = [c for c in (c.strip() for c in cols) if c]
        if len(cols) >= 4 and cols[0].isdigit() and cols[1].isdigit():  # QGC: sysid compid name value [type]
            name, value = cols[2], cols[3]
        elif len(cols) >= 2:
            name, value = cols[0], cols[1]
        else:
            raise ConfigError(f"{path}: line {lineno}: expected NAME VALUE, got {raw.strip()!r}")
        if not _NAME.match(name):
            raise ConfigError(f"{path}: line {lineno}: not a parameter name: {name!r}")
        out[name] = _number(path, lineno, name, value)
    if not out:
        raise ConfigError(f"{path}: no parameters found")
    return out


def read_param_file(path: str | Path) -> dict:
    return parse_param_text(read_text(path), str(path))


__all__ = ["parse_param_text", "read_param_file"]
