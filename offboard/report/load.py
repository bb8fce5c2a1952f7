"""Read a flight back for the report: a run folder of ``offboard fly``, a CSV of ``offboard sim --csv`` or a
flight log (``.tlog``/``.ulg``, through ``offboard.replay``).

The CSV layout is the one ``offboard/runtime/csvlog.py`` writes: one column per component, named
``name [unit]`` (1-D) or ``name_x [unit]`` .. ``name_z``/``name_w`` (3- and 4-vectors, other widths
``name_0 ..``), the four saturation flags as ``thrust_sat`` .. ``torque_sat``.  :func:`read_log_csv` inverts
it, so ``read_log_csv(write_log_csv(log))`` gives the same dict of arrays (to the digits written).
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from offboard.config import ConfigError
from offboard.report.meta import meta_from_metrics
from offboard.runtime.csvlog import FLAG_NAMES

_COMPONENT_RUNS = (("x", "y", "z", "w"), ("x", "y", "z"))
_UNIT = re.compile(r"^(.*?)\s*\[[^\]]*\]\s*$")
LOG_SUFFIXES = (".tlog", ".ulg")


def _strip_unit(col: str) -> str:
    m = _UNIT.match(col)
    return (m.group(1) if m else col).strip()


def _group_columns(names: list[str]) -> list[tuple[str, list[int]]]:
    """Column names (units stripped) -> [(field, [column indices])] in file order."""
    out: list[tuple[str, list[int]]] = []
    i, n = 0, len(names)
    while i < n:
        if names[i : i + 4] == list(FLAG_NAMES):
            out.append(("flags", list(range(i, i + 4))))
            i += 4
            continue
        base, _, comp = names[i].rpartition("_")
        width = 0
        if base:
            for run in _COMPONENT_RUNS:
                if comp == run[0] and names[i : i + len(run)] == [f"{base}_{c}" for c in run]:
                    width = len(run)
                    break
            if not width and comp == "0":
                while i + width < n and names[i + width] == f"{base}_{width}":
                    width += 1
        if width:
            out.append((base, list(range(i, i + width))))
            i += width
        else:
            out.append((names[i], [i]))
            i += 1
    return out


def read_log_csv(path) -> dict:
    """A CSV written by ``offboard.runtime.csvlog.write_log_csv`` -> the log dict (field -> (n,) or (n, k)).

    Raises ConfigError naming the file when it is missing, empty or not such a CSV.
    """
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the log ({exc.strerror or exc})") from None
    if not rows:
        raise ConfigError(f"{path}: empty file, not a flight log CSV")
    names = [_strip_unit(c) for c in rows[0]]
    if "t" not in names:
        raise ConfigError(f"{path}: not a flight log CSV (no 't [s]' column; header starts {rows[0][:3]})")
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float).reshape(-1, len(names))
    except ValueError as exc:
        raise ConfigError(f"{path}: not a flight log CSV ({exc})") from None
    log = {}
    for name, cols in _group_columns(names):
        log[name] = data[:, cols[0]].copy() if len(cols) == 1 and name != "flags" else data[:, cols].copy()
    return log


def _read_metrics(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable metrics ({exc})") from None


def load_run(path) -> tuple[dict, dict]:
    """``(log, meta)`` from a run folder (controller.csv + metrics.json), a log CSV or a .tlog/.ulg.

    meta: see offboard/report/__init__.py; here title, kind, source, and from metrics.json (when there is one)
    metrics, truth, bounds/limits (when the run recorded them) and the plan's segments.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: no such file or run folder")
    if p.suffix.lower() in LOG_SUFFIXES:
        try:
            from offboard.replay import load_for_report
        except ImportError as exc:
            raise ConfigError(f"{p}: reading {p.suffix} logs needs offboard.replay, which is not available "
                              f"({exc})") from None
        return load_for_report(p)
    if p.is_dir():
        csv_path = p / "controller.csv"
        if not csv_path.is_file():
            raise ConfigError(f"{p}: not a run folder of 'offboard fly' (no controller.csv)")
    else:
        csv_path = p
    log = read_log_csv(csv_path)
    kind = "fly" if "t_plan" in log else "sim"
    metrics = _read_metrics(csv_path.parent / "metrics.json") if csv_path.name == "controller.csv" else None
    meta = meta_from_metrics(metrics or {}, kind)
    if metrics is None:
        meta["title"] = f"{csv_path.stem} ({'flight' if kind == 'fly' else 'simulation'} log)"
    meta["source"] = str(p.resolve())
    return log, meta


def default_out_dir(path) -> Path:
    """Where the report goes without --out: ``<run>/report/`` for a run folder (or its controller.csv), else
    ``<stem>_report/`` next to the input."""
    p = Path(path)
    if p.is_dir():
        return p / "report"
    if p.name == "controller.csv":
        return p.parent / "report"
    return p.parent / f"{p.stem}_report"


__all__ = ["read_log_csv", "load_run", "default_out_dir"]
