"""``offboard replay``: a recorded flight (.tlog, PX4 .ulg, or an ``offboard fly`` run folder) run through a
controller again, open loop (:mod:`offboard.replay.openloop`), or flown again against the bundled mock
(:mod:`offboard.replay.refly`).

:func:`open_log` reads the log and finds the run folder it belongs to (a folder holding it with
controller.csv and metrics.json); :func:`replay` picks the way to step the controller: as the flight did when
the run folder is there and no ``mission`` is given, else from the log alone.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from offboard.config import ConfigError
from offboard.replay.openloop import ReplayResult, replay_as_flown, replay_from_log
from offboard.replay.record import Commands, FlightRecord, LoggedReference

DEFAULT_CONFIG = "configs/paper_realistic.yaml"


def open_log(path) -> tuple[FlightRecord, Path | None]:
    """(record, run folder or None) for a .tlog, a .ulg or a run folder of ``offboard fly``."""
    p = Path(path)
    if p.is_dir():
        tl = p / "flight.tlog"
        if not tl.is_file():
            raise ConfigError(f"{p}: a folder without flight.tlog (not an `offboard fly` run folder)")
        p = tl
    if not p.is_file():
        raise ConfigError(f"{p}: no such log file")
    if p.suffix.lower() == ".ulg":
        from offboard.replay.ulog import read_ulog

        rec = read_ulog(p)
    else:
        from offboard.replay.tlog import read_tlog

        rec = read_tlog(p)
    run = p.parent  # an `offboard fly` run folder: its own flight.tlog, with controller.csv and metrics.json
    is_run = p.name == "flight.tlog" and (run / "controller.csv").is_file() and (run / "metrics.json").is_file()
    return rec, (run if is_run else None)


def run_metrics(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "metrics.json").read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{run_dir / 'metrics.json'}: unreadable ({exc})") from None


def replay_scenario(run_dir: Path | None, config: str | None, controller: str | None):
    """The scenario to replay with: ``config`` (else the run's own, else the default), the run's controller and
    rate unless ``controller`` overrides."""
    from offboard.runtime.app import _resolve
    from offboard.scenario import load_scenario

    m = run_metrics(run_dir) if run_dir is not None else {}
    cfg = config or m.get("config") or DEFAULT_CONFIG
    sc = load_scenario(_resolve(cfg))
    ctl = controller or m.get("controller")
    if ctl:
        sc = sc.with_overrides(controller=ctl)
    rate = (m.get("fly") or {}).get("loop", {}).get("rate_hz")
    if rate:
        sc = replace(sc, setup=replace(sc.setup, rate_hz=float(rate)))
    if sc.thrust_model is None:
        raise ConfigError(f"{sc.source}: thrust_model: missing (the logged normalized thrust needs it)")
    return sc


def replay(path, *, config: str | None = None, controller: str | None = None, mission: str | None = None,
           from_log: bool = False) -> ReplayResult:
    """Open-loop replay of the log at ``path`` (see the module docstring)."""
    rec, run_dir = open_log(path)
    sc = replay_scenario(run_dir, config, controller)
    if run_dir is not None and mission is None and not from_log:
        from offboard.report.load import read_log_csv

        m = run_metrics(run_dir)
        res = replay_as_flown(rec, read_log_csv(run_dir / "controller.csv"), sc,
                              predict_s=float((m.get("fly") or {}).get("predict_ms") or 0.0) * 1e-3)
        res.summary["streams_used"]["reference"] = f"the reference of every step ({run_dir / 'controller.csv'})"
        res.summary["run_dir"] = str(run_dir)
        return res
    mf = None
    if mission is not None:
        from offboard.mission import load_mission

        mf = load_mission(mission, max_speed_m_s=sc.mission_limits[0], max_acc_m_s2=sc.mission_limits[1])
    return replay_from_log(rec, sc, mission=mf)


def load_for_report(path) -> tuple[dict, dict]:
    """(log, meta) for ``offboard report LOG``: the open-loop replay of the log with its own (or the default)
    config, the logged commands beside the replayed ones."""
    from offboard.report import meta_from_scenario

    res = replay(path)
    sc = replay_scenario(Path(res.summary["run_dir"]) if res.summary.get("run_dir") else None, None, None)
    meta = meta_from_scenario(sc, res.summary, "replay")
    meta["source"] = str(path)
    return res.log, meta


__all__ = ["open_log", "replay", "replay_scenario", "load_for_report", "FlightRecord", "Commands",
           "LoggedReference", "ReplayResult"]
