"""Reading YAML configuration with errors that name the file and the field.

Every loader in the project goes through :class:`Section`, so a broken config fails with, for example::

    ConfigError: configs/paper.yaml: controller.gains.k_s: must be > 0, got -1.0
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration or mission file is invalid; the message names the file and the field."""


_MISSING = object()


class Section:
    """A mapping read from YAML, remembering where it came from (file and dotted key path)."""

    def __init__(self, data: Any, source: str, path: str = ""):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: {path or '<top>'}: expected a mapping, got {type(data).__name__}")
        self.data = data
        self.source = source
        self.path = path

    # -- helpers -------------------------------------------------------------------------------
    def where(self, key: str) -> str:
        return f"{self.source}: {self.path + '.' if self.path else ''}{key}"

    def error(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.where(key)}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def keys(self):
        return self.data.keys()

    def check_keys(self, allowed) -> None:
        """Reject unknown keys (a misspelt key must not be silently ignored)."""
        allowed = set(allowed)
        for k in self.data:
            if k not in allowed:
                raise self.error(str(k), f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def section(self, key: str, default: Any = _MISSING) -> "Section":
        if key not in self.data or self.data[key] is None:
            if default is _MISSING:
                raise self.error(key, "missing (required section)")
            return Section(default, self.source, self._sub(key))
        v = self.data[key]
        if not isinstance(v, dict):
            raise self.error(key, f"expected a mapping, got {type(v).__name__}")
        return Section(v, self.source, self._sub(key))

    def _sub(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        if key not in self.data or self.data[key] is None:
            if default is _MISSING:
                raise self.error(key, "missing (required)")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = _MISSING, *, lo=None, hi=None, lo_open=False) -> float:
        v = self.raw(key, default)
        if v is None:
            return None  # type: ignore[return-value]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(key, f"expected a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"must be finite, got {v}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self.error(key, f"must be {'>' if lo_open else '>='} {lo}, got {v}")
        if hi is not None and v > hi:
            raise self.error(key, f"must be <= {hi}, got {v}")
        return v

    def positive(self, key: str, default: Any = _MISSING) -> float:
        return self.number(key, default, lo=0.0, lo_open=True)

    def vector(self, key: str, n: int = 3, default: Any = _MISSING, *, positive=False) -> list[float]:
        v = self.raw(key, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v] * n  # a scalar means "the same on every axis"
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.error(key, f"expected a list of {n} numbers, got {v!r}")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
                raise self.error(f"{key}[{i}]", f"expected a finite number, got {x!r}")
            if positive and float(x) <= 0:
                raise self.error(f"{key}[{i}]", f"must be > 0, got {x}")
            out.append(float(x))
        return out

    def string(self, key: str, default: Any = _MISSING, *, choices=None) -> str:
        v = self.raw(key, default)
        if v is None:
            return None  # type: ignore[return-value]
        if not isinstance(v, str):
            raise self.error(key, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.error(key, f"must be one of {', '.join(choices)}, got {v!r}")
        return v

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {v!r}")
        return v


def read_text(path: str | Path) -> str:
    """A config or mission file's text; an unreadable file is a ConfigError naming it."""
    try:
        return Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None


def load_yaml(path: str | Path) -> Section:
    """Read a YAML file into a :class:`Section`; syntax errors become ConfigError with the line."""
    text = read_text(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}:{where}: invalid YAML: {getattr(exc, 'problem', exc)}") from None
    return Section(data, str(path))


def resolve_include(sec: Section, key: str, base_dir: Path) -> Section:
    """A sub-section given inline or as a path to another YAML file (relative to the including file)."""
    v = sec.raw(key)
    if isinstance(v, str):
        target = (base_dir / v).resolve() if not Path(v).is_absolute() else Path(v)
        if not target.exists():
            # also allow paths relative to the configs/ root
            alt = (base_dir.parent / v).resolve()
            if alt.exists():
                target = alt
            else:
                raise sec.error(key, f"file not found: {v}")
        inc = load_yaml(target)
        return inc
    return sec.section(key)
