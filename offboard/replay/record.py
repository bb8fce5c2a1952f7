"""A recorded flight, whatever wrote it: the vehicle's state stream, the commands that were sent, the reference
(when the log has one) and what the log was missing.

Every log reader (tlog.py, ulog.py) produces a :class:`FlightRecord`; the open-loop replay and ``--refly`` only
read this record, so a new log format needs a reader and nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from offboard.state import VehicleState


@dataclass
class Commands:
    """Body-rate + thrust setpoints as logged: ``t`` [s] vehicle time (or the log's time base, see
    ``FlightRecord.time_base``), ``rates`` (n, 3) [rad/s] FRD, ``thrust`` (n,) normalized [0, 1],
    ``state_index`` (n,) the index in ``FlightRecord.states`` of the newest state logged before each command
    (-1: none yet), ``source`` which stream they came from."""

    t: np.ndarray
    rates: np.ndarray
    thrust: np.ndarray
    state_index: np.ndarray
    source: str


@dataclass
class LoggedReference:
    """A reference stream from the log (e.g. POSITION_TARGET_LOCAL_NED, PX4's trajectory_setpoint): ``t`` [s],
    ``p``, ``v``, ``a`` (n, 3) NED (NaN where the log leaves a field out), ``yaw`` (n,) [rad]."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    yaw: np.ndarray
    source: str


@dataclass
class FlightRecord:
    """What a log holds for a replay.

    states: the vehicle's states in log order, each with vehicle time ``t`` [s] (scalar-last q, NED, FRD);
    state_source: the stream(s) they were assembled from; commands / reference: None when the log has none;
    streams: message or topic name -> count (everything in the log, for the user); notes: what is missing
    and what the replay uses instead; modes: (t, mode name) changes; run_dir: the ``offboard fly`` run folder the
    log came from, if any (its controller.csv holds the exact reference and step timing).
    """

    source: str
    kind: str  # "tlog" | "ulg"
    states: list[VehicleState]
    state_source: str
    commands: Commands | None = None
    reference: LoggedReference | None = None
    streams: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    modes: list = field(default_factory=list)
    vehicle: str = ""
    rejected: dict = field(default_factory=dict)

    def state_times(self) -> np.ndarray:
        return np.array([s.t for s in self.states], dtype=float)

    def positions(self) -> np.ndarray:
        return np.array([s.p for s in self.states], dtype=float).reshape(-1, 3)

    def velocities(self) -> np.ndarray:
        return np.array([s.v for s in self.states], dtype=float).reshape(-1, 3)

    def state_rate_hz(self) -> float:
        t = self.state_times()
        if len(t) < 2:
            return 0.0
        dt = np.diff(t)
        dt = dt[dt > 0]
        return float(1.0 / np.median(dt)) if len(dt) else 0.0


__all__ = ["FlightRecord", "Commands", "LoggedReference"]
