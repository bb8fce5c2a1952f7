"""Read a MAVLink ``.tlog`` (ours, QGroundControl's, MAVProxy's, a SITL's) into a :class:`FlightRecord`.

Frames are parsed by pymavlink (``mavutil``, robust parsing: a corrupt frame is skipped and counted, as on a
real link). The vehicle is the first component whose HEARTBEAT says it is an autopilot (not a GCS, not an
onboard controller); only its messages become states, modes and the autopilot's own setpoints.

Streams used, in order of preference (each is named in the record, with what was missing):

* state: the autopilot profile's own state stream when the log has it (PX4: ODOMETRY; ArduPilot:
  ATTITUDE_QUATERNION + LOCAL_POSITION_NED), then whichever of those the log has, then ATTITUDE (Euler) +
  LOCAL_POSITION_NED. They go through the same :class:`~offboard.link.convert.StateAssembler` as a live flight,
  so our own flight is replayed on exactly the states it flew on.
* commands: SET_ATTITUDE_TARGET sent to the vehicle by another component (the companion computer: what was
  commanded), else the vehicle's ATTITUDE_TARGET (its current setpoint, as a GCS sees it).
* reference: the vehicle's POSITION_TARGET_LOCAL_NED (ignored fields per its type_mask are NaN).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from offboard.config import ConfigError
from offboard.link.convert import StateAssembler, decode_attitude_target
from offboard.link.frames import to_mavlink_quat
from offboard.link.profiles import profile_for_autopilot
from offboard.math.rotations import quat_from_euler
from offboard.replay.record import Commands, FlightRecord, LoggedReference

MAV_AUTOPILOT_INVALID = 8
NOT_AUTOPILOT_TYPES = (6, 18, 26, 27, 30)  # GCS, onboard controller, gimbal, ADS-B, camera
STATE_TYPES = ("ODOMETRY", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE")
MSG_IDS = {"ODOMETRY": 331, "ATTITUDE_QUATERNION": 31, "LOCAL_POSITION_NED": 32}


class _AttitudeAsQuaternion:
    """An ATTITUDE (Euler) message seen as ATTITUDE_QUATERNION, for logs that carry only the Euler form."""

    def __init__(self, msg):
        self.q1, self.q2, self.q3, self.q4 = to_mavlink_quat(quat_from_euler(msg.roll, msg.pitch, msg.yaw))
        self.rollspeed, self.pitchspeed, self.yawspeed = msg.rollspeed, msg.pitchspeed, msg.yawspeed
        self.time_boot_ms = msg.time_boot_ms

    @staticmethod
    def get_type() -> str:
        return "ATTITUDE_QUATERNION"


def _messages(path: Path):
    from pymavlink import mavutil

    try:
        mlog = mavutil.mavlink_connection(str(path), dialect="common", robust_parsing=True)
    except Exception as exc:  # noqa: BLE001 - pymavlink raises many kinds for an unreadable file
        raise ConfigError(f"{path}: cannot open as a MAVLink log ({exc})") from None
    while True:
        try:
            m = mlog.recv_match()
        except Exception:  # noqa: BLE001 - a frame pymavlink cannot decode: skip it like a corrupt one
            continue
        if m is None:
            return
        if m.get_type() == "BAD_DATA":
            yield None, None
            continue
        yield m, float(getattr(m, "_timestamp", 0.0))


def read_tlog(path) -> FlightRecord:
    """The flight in the .tlog at ``path`` (see the module docstring); ConfigError if the file cannot be read
    or holds no vehicle state (naming what the replay needs)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such log file")
    msgs = []
    streams: dict = {}
    bad = 0
    vehicle = None
    autopilot = None
    for m, ts in _messages(path):
        if m is None:
            bad += 1
            continue
        kind = m.get_type()
        streams[kind] = streams.get(kind, 0) + 1
        src = (m.get_srcSystem(), m.get_srcComponent())
        if (vehicle is None and kind == "HEARTBEAT" and m.autopilot != MAV_AUTOPILOT_INVALID
                and m.type not in NOT_AUTOPILOT_TYPES):
            vehicle, autopilot = src, m.autopilot
        msgs.append((m, ts, src))
    if not msgs:
        raise ConfigError(f"{path}: no MAVLink messages (not a .tlog?)")
    if vehicle is None:  # no autopilot heartbeat: the source of the state messages
        srcs = [s for m, _, s in msgs if m.get_type() in STATE_TYPES]
        if srcs:
            vehicle = max(set(srcs), key=srcs.count)
    profile = profile_for_autopilot(autopilot) if autopilot is not None else None
    rec = FlightRecord(str(path), "tlog", [], "", streams=dict(sorted(streams.items())))
    if bad:
        rec.notes.append(f"{bad} corrupt or undecodable frames skipped")
    rec.vehicle = (f"system {vehicle[0]} component {vehicle[1]}" if vehicle else "none found") + (
        f", {profile.name}" if profile else (f", autopilot {autopilot}" if autopilot is not None else ""))
    from_vehicle = [(m, ts) for m, ts, s in msgs if s == vehicle]
    have = {m.get_type() for m, _ in from_vehicle}
    # which state streams: the profile's own first (one source only, as in flight)
    if profile is not None and all(t in have for t in _names(profile.state_streams)):
        use = set(_names(profile.state_streams))
    elif "ODOMETRY" in have:
        use = {"ODOMETRY"}
    elif {"ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"} <= have:
        use = {"ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"}
    elif {"ATTITUDE", "LOCAL_POSITION_NED"} <= have:
        use = {"ATTITUDE", "LOCAL_POSITION_NED"}
        rec.notes.append("state from ATTITUDE (Euler angles) + LOCAL_POSITION_NED: the log has neither ODOMETRY nor "
                         "ATTITUDE_QUATERNION")
    else:
        raise ConfigError(
            f"{path}: no usable vehicle state: the replay needs ODOMETRY, or ATTITUDE_QUATERNION (or ATTITUDE) + "
            f"LOCAL_POSITION_NED from the autopilot ({rec.vehicle}); the log has "
            f"{', '.join(sorted(have)) or 'no messages from it'} (GLOBAL_POSITION_INT alone is not enough: "
            f"ask the autopilot for LOCAL_POSITION_NED, e.g. with MAV_CMD_SET_MESSAGE_INTERVAL)")
    asm = StateAssembler()
    state_ts: list[float] = []  # the log's timestamp of each state, to place the commands
    # With an attitude + position pair, a step is taken on each attitude message, the newest position riding
    # along: the two streams are stamped apart (PX4: vehicle_attitude vs vehicle_local_position samples), and
    # a step per message of either would double the rate with an uneven period.
    step_on = use - {"LOCAL_POSITION_NED"} or use
    merged = 0
    for m, ts in from_vehicle:
        kind = m.get_type()
        if kind not in use:
            continue
        st = asm.handle(_AttitudeAsQuaternion(m) if kind == "ATTITUDE" else m, ts)
        if st is None:
            continue
        if kind not in step_on:
            merged += 1
            continue
        rec.states.append(st)
        state_ts.append(ts)
    if merged:
        rec.notes.append(f"one step per {'/'.join(sorted(step_on))} message, each with the newest "
                         f"LOCAL_POSITION_NED ({merged} position messages merged into the next attitude)")
    rec.rejected = dict(asm.rejected)
    rec.state_source = f"{asm.source or '+'.join(sorted(use))} from {rec.vehicle}"
    if not rec.states:
        raise ConfigError(f"{path}: {'+'.join(sorted(use))} present but no complete, valid state "
                          f"(rejected: {rec.rejected or 'none'})")
    rec.commands = _commands(msgs, vehicle, rec, np.asarray(state_ts))
    rec.reference = _reference(from_vehicle)
    rec.modes = _modes(from_vehicle, profile)
    return rec


def _names(ids) -> list[str]:
    inv = {v: k for k, v in MSG_IDS.items()}
    return [inv.get(int(i), str(i)) for i in ids]


def _vehicle_time(ts: np.ndarray, state_ts: np.ndarray, rec: FlightRecord) -> tuple[np.ndarray, np.ndarray]:
    """Index of the newest state logged at or before each log timestamp, and the vehicle time there."""
    idx = np.searchsorted(state_ts, ts, side="right") - 1
    st = rec.state_times()
    t = np.where(idx >= 0, st[np.maximum(idx, 0)] + (ts - state_ts[np.maximum(idx, 0)]), np.nan)
    return idx, t


def _commands(msgs, vehicle, rec: FlightRecord, state_ts: np.ndarray) -> Commands | None:
    sent = [(m, ts) for m, ts, s in msgs if m.get_type() == "SET_ATTITUDE_TARGET" and s != vehicle]
    source = None
    if sent:
        srcs = sorted({(m.get_srcSystem(), m.get_srcComponent()) for m, _ in sent})
        source = "SET_ATTITUDE_TARGET sent by " + ", ".join(f"system {a} component {b}" for a, b in srcs)
        rows = sent
    else:
        rows = [(m, ts) for m, ts, s in msgs if m.get_type() == "ATTITUDE_TARGET" and s == vehicle]
        if rows:
            source = "ATTITUDE_TARGET (the autopilot's setpoint; no SET_ATTITUDE_TARGET in the log)"
    if not rows:
        rec.notes.append("no SET_ATTITUDE_TARGET or ATTITUDE_TARGET: nothing to compare the replayed commands with")
        return None
    rates, thrust, ts = [], [], []
    for m, t in rows:
        _, r, u = decode_attitude_target(m) if m.get_type() == "SET_ATTITUDE_TARGET" else _decode_target(m)
        rates.append(r if r is not None else (math.nan,) * 3)
        thrust.append(u if u is not None else math.nan)
        ts.append(t)
    ts = np.asarray(ts)
    idx, t_v = _vehicle_time(ts, state_ts, rec)
    return Commands(t_v, np.asarray(rates, float).reshape(-1, 3), np.asarray(thrust, float), idx, source)


def _decode_target(m):
    """ATTITUDE_TARGET (autopilot -> GCS) has the layout of SET_ATTITUDE_TARGET minus the target fields."""
    rates = None if (m.type_mask & 0b11) else np.array((m.body_roll_rate, m.body_pitch_rate,
                                                         m.body_yaw_rate if not m.type_mask & 4 else math.nan))
    thrust = None if m.type_mask & 64 else float(m.thrust)
    return None, rates, thrust


def _reference(from_vehicle) -> LoggedReference | None:
    rows = [m for m, _ in from_vehicle if m.get_type() == "POSITION_TARGET_LOCAL_NED"]
    if not rows:
        return None
    n = len(rows)
    t = np.empty(n)
    p, v, a = (np.full((n, 3), np.nan) for _ in range(3))
    yaw = np.full(n, np.nan)
    for k, m in enumerate(rows):
        t[k] = m.time_boot_ms * 1e-3
        tm = m.type_mask
        if not tm & 0b111:
            p[k] = (m.x, m.y, m.z)
        if not tm & 0b111000:
            v[k] = (m.vx, m.vy, m.vz)
        if not tm & 0b111000000:
            a[k] = (m.afx, m.afy, m.afz)
        if not tm & 1024:
            yaw[k] = m.yaw
    return LoggedReference(t, p, v, a, yaw, "POSITION_TARGET_LOCAL_NED")


def _modes(from_vehicle, profile) -> list:
    out = []
    last = None
    for m, ts in from_vehicle:
        if m.get_type() != "HEARTBEAT":
            continue
        name = profile.mode_name(m.custom_mode, m.base_mode) if profile else f"custom_mode {m.custom_mode}"
        if name != last:
            out.append((ts, name))
            last = name
    return out


__all__ = ["read_tlog"]
