"""Read a PX4 ULog (``.ulg``, what PX4's logger writes to the SD card or the SITL's log folder) into a
:class:`FlightRecord`.

The file is parsed by pyulog's ``ULog`` class: PX4's own ULog parser (the one behind Flight Review and
``ulog2csv``), not a hand-written one. pyulog reports a corrupt stretch by printing and skipping it; that output
is captured and becomes a note, so ``--json`` keeps stdout clean. Only instance 0 (``multi_id`` 0) of each topic
is used; every topic and instance is counted in ``streams``.

Topics used, in order of preference (each is named in the record, with what was missing):

* state: ``vehicle_odometry`` (position and velocity NED -- ``pose_frame`` / ``velocity_frame`` are checked
  where the log has them: pose 1 = NED, velocity 1 = NED or 3 = body FRD, rotated to NED; the layout of PX4
  <= 1.13, ``x..z`` / ``vx..vz`` / ``rollspeed..`` with ``local_frame`` 0 = NED, is read too), else
  ``vehicle_local_position`` + ``vehicle_attitude`` + ``vehicle_angular_velocity`` merged on the timestamps of
  the slower of position and attitude, each with its newest sample at or before (and not stale, see
  :func:`_hold_limit`). Without ``vehicle_angular_velocity`` the body rates are differentiated from the attitude
  quaternion. Rows with a non-finite field, a non-unit quaternion, a zero timestamp, an unknown frame or
  (local position) a cleared ``*_valid`` flag are dropped and counted in ``rejected``.
* commands: ``vehicle_rates_setpoint`` -- the setpoint of PX4's rate controller (in OFFBOARD with body rates
  that is what the companion sent, as PX4 took it); thrust = -``thrust_body[2]`` (FRD: negative is up).
* reference: ``trajectory_setpoint`` (``position``, ``velocity``, ``acceleration``, ``yaw``; NaN fields stay
  NaN).
* modes: ``vehicle_status.nav_state`` changes.

Times: every topic's ``timestamp`` [us since PX4 boot] / 1e6, so states, commands, reference and modes share one
clock. PX4 orders q as [w, x, y, z] (FRD body -> NED), like MAVLink: it is reordered to scalar-last by
:func:`offboard.link.frames.from_mavlink_quat`, the project's one quaternion reordering.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np

from offboard.config import ConfigError
from offboard.link.frames import from_mavlink_quat
from offboard.math.rotations import rot_bi
from offboard.replay.record import Commands, FlightRecord, LoggedReference
from offboard.state import VehicleState

ODOMETRY = "vehicle_odometry"
LOCAL_POSITION = "vehicle_local_position"
ATTITUDE = "vehicle_attitude"
ANGULAR_VELOCITY = "vehicle_angular_velocity"
RATES_SETPOINT = "vehicle_rates_setpoint"
TRAJECTORY_SETPOINT = "trajectory_setpoint"
STATUS = "vehicle_status"

POSE_FRAME_NED = 1  # vehicle_odometry.pose_frame (PX4 >= 1.14)
VELOCITY_FRAME_NED = 1
VELOCITY_FRAME_BODY_FRD = 3
LEGACY_LOCAL_FRAME_NED = 0  # vehicle_odometry.local_frame / velocity_frame (PX4 <= 1.13)
LEGACY_BODY_FRAME_FRD = 3

NAV_STATES = {0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO.MISSION", 4: "AUTO.LOITER", 5: "AUTO.RTL",
              10: "ACRO", 12: "DESCEND", 13: "TERMINATION", 14: "OFFBOARD", 15: "STABILIZED",
              17: "AUTO.TAKEOFF", 18: "AUTO.LAND", 19: "AUTO.FOLLOW_TARGET", 20: "AUTO.PRECLAND", 21: "ORBIT"}

MIN_HOLD_S = 0.2  # a merged sample may be this old, or 3 of its topic's periods if longer
REFERENCE_GAP_S = 1.0  # a longer gap in trajectory_setpoint is pointed out in the notes


# ------------------------------------------------------------------------------------------------------------
# the file
# ------------------------------------------------------------------------------------------------------------
def _load(path: Path):
    """(pyulog ULog, lines pyulog printed while parsing)."""
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - pyulog is a dependency of the package
        raise ConfigError(f"{path}: reading a .ulg needs pyulog (pip install pyulog)") from None
    printed = io.StringIO()
    try:
        with open(path, "rb") as fh, contextlib.redirect_stdout(printed):
            ulog = ULog(fh)
    except Exception as exc:  # noqa: BLE001 - pyulog raises many kinds for a file that is not a ULog
        raise ConfigError(f"{path}: cannot read as a PX4 ULog ({type(exc).__name__}: {exc})") from None
    lines = []
    for line in printed.getvalue().splitlines():
        line = line.strip()
        if line and line not in lines:
            lines.append(line)
    return ulog, lines


def _topics(ulog) -> dict:
    """name -> field dict of instance 0 (only topics with data)."""
    return {d.name: d.data for d in ulog.data_list if d.multi_id == 0}


def _stream_counts(ulog) -> dict:
    out = {}
    for d in ulog.data_list:
        key = d.name if d.multi_id == 0 else f"{d.name} (instance {d.multi_id})"
        out[key] = len(d.data.get("timestamp", ()))
    return dict(sorted(out.items()))


def _vehicle(ulog) -> str:
    info = ulog.msg_info_dict
    parts = []
    for key, label in (("sys_name", ""), ("ver_hw", "hw "), ("ver_sw", "sw ")):
        val = info.get(key)
        if isinstance(val, str) and val.strip():
            parts.append(label + val.strip())
    return "PX4" + (f" ({', '.join(parts)})" if parts else "")


# ------------------------------------------------------------------------------------------------------------
# fields
# ------------------------------------------------------------------------------------------------------------
def _has(d: dict, *names) -> bool:
    return all(n in d for n in names)


def _col(d: dict, name: str) -> np.ndarray:
    return np.asarray(d[name], dtype=np.float64)


def _cols(d: dict, names) -> np.ndarray:
    return np.column_stack([_col(d, n) for n in names])


def _arr(base: str, n: int) -> tuple:
    return tuple(f"{base}[{i}]" for i in range(n))


def _times(d: dict) -> np.ndarray:
    return np.asarray(d["timestamp"], dtype=np.float64) * 1e-6


class _Rows:
    """Row filter of one topic: the first reason each row fails is counted in ``rejected``."""

    def __init__(self, topic: str, n: int, rejected: dict):
        self.topic, self.ok, self.rejected = topic, np.ones(n, dtype=bool), rejected

    def require(self, good: np.ndarray, why: str) -> None:
        bad = self.ok & ~np.asarray(good, dtype=bool)
        k = int(bad.sum())
        if k:
            key = f"{self.topic}: {why}"
            self.rejected[key] = self.rejected.get(key, 0) + k
            self.ok &= ~bad


def _finite_rows(*arrays) -> np.ndarray:
    return np.all(np.column_stack([np.isfinite(a).reshape(len(a), -1) for a in arrays]), axis=1)


def _quats(q_wxyz: np.ndarray, rows: _Rows) -> np.ndarray:
    """(n, 4) PX4 [w, x, y, z] -> scalar-last, unit; rows that are no rotation are rejected (left NaN)."""
    out = np.full((len(q_wxyz), 4), np.nan)
    good = np.zeros(len(q_wxyz), dtype=bool)
    for k in np.flatnonzero(rows.ok):
        try:
            out[k] = from_mavlink_quat(q_wxyz[k])
            good[k] = True
        except ValueError:
            pass
    rows.require(good, "not a unit quaternion")
    return out


# ------------------------------------------------------------------------------------------------------------
# state
# ------------------------------------------------------------------------------------------------------------
def _odometry(d: dict, rejected: dict) -> list[VehicleState] | None:
    """States from vehicle_odometry; None when its layout is not one we know."""
    if _has(d, "timestamp", *_arr("position", 3), *_arr("q", 4), *_arr("velocity", 3),
            *_arr("angular_velocity", 3)):
        p, v, w = _cols(d, _arr("position", 3)), _cols(d, _arr("velocity", 3)), _cols(d, _arr("angular_velocity", 3))
        pose_f, vel_f = d.get("pose_frame"), d.get("velocity_frame")
        pose_ok, vel_ned, vel_body = (POSE_FRAME_NED,), VELOCITY_FRAME_NED, VELOCITY_FRAME_BODY_FRD
        pose_name = "pose_frame"
    elif _has(d, "timestamp", "x", "y", "z", *_arr("q", 4), "vx", "vy", "vz", "rollspeed", "pitchspeed", "yawspeed"):
        p, v = _cols(d, ("x", "y", "z")), _cols(d, ("vx", "vy", "vz"))
        w = _cols(d, ("rollspeed", "pitchspeed", "yawspeed"))
        pose_f, vel_f = d.get("local_frame"), d.get("velocity_frame")
        pose_ok, vel_ned, vel_body = (LEGACY_LOCAL_FRAME_NED,), LEGACY_LOCAL_FRAME_NED, LEGACY_BODY_FRAME_FRD
        pose_name = "local_frame"
    else:
        return None
    t = _times(d)
    qw = _cols(d, _arr("q", 4))
    rows = _Rows(ODOMETRY, len(t), rejected)
    rows.require(t > 0, "timestamp 0")
    rows.require(_finite_rows(p, v, qw, w), "non-finite field")
    if pose_f is not None:
        pf = np.asarray(pose_f, dtype=int)
        for f in sorted(set(pf[rows.ok].tolist()) - set(pose_ok)):
            rows.require(pf != f, f"{pose_name} {f} (need {pose_ok[0]} = NED)")
    body = np.zeros(len(t), dtype=bool)
    if vel_f is not None:
        vf = np.asarray(vel_f, dtype=int)
        for f in sorted(set(vf[rows.ok].tolist()) - {vel_ned, vel_body}):
            rows.require(vf != f, f"velocity_frame {f} (need {vel_ned} = NED or {vel_body} = body FRD)")
        body = vf == vel_body
    q = _quats(qw, rows)
    states = []
    for k in np.flatnonzero(rows.ok):
        vk = rot_bi(q[k]) @ v[k] if body[k] else v[k]  # a body-frame velocity -> NED
        states.append(VehicleState(float(t[k]), p[k].copy(), np.array(vk, dtype=float), q[k].copy(), w[k].copy()))
    return states


def _sorted(t: np.ndarray, *xs):
    order = np.argsort(t, kind="stable")
    return (t[order],) + tuple(x[order] for x in xs)


def _period(t: np.ndarray) -> float:
    """Median time between a topic's samples [s] (inf for fewer than two distinct times)."""
    dt = np.diff(t)
    dt = dt[dt > 0]
    return float(np.median(dt)) if len(dt) else math.inf


def _hold_limit(t: np.ndarray) -> float:
    """How old the newest sample of a topic may be at a merged state: 3 of its periods, at least MIN_HOLD_S --
    older means the topic stopped, and the state is not assembled."""
    period = _period(t)
    return max(MIN_HOLD_S, 3.0 * period) if math.isfinite(period) else MIN_HOLD_S


def _body_rates_from_attitude(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Body FRD rates [rad/s] at each attitude sample from the quaternion (scalar-last, body -> NED): the
    rotation between the neighbouring samples (central, one-sided at the ends) over their time apart; NaN where
    the neighbours share a timestamp."""
    n = len(t)
    if n < 2:
        return np.full((n, 3), np.nan)
    i0 = np.concatenate(([0], np.arange(n - 2), [n - 2]))
    i1 = np.concatenate(([1], np.arange(2, n), [n - 1]))
    a, b = q[i0], q[i1]
    ax, ay, az, aw = -a[:, 0], -a[:, 1], -a[:, 2], a[:, 3]  # conj(a)
    bx, by, bz, bw = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    dq = np.column_stack((aw * bx + ax * bw + ay * bz - az * by,
                          aw * by - ax * bz + ay * bw + az * bx,
                          aw * bz + ax * by - ay * bx + az * bw,
                          aw * bw - ax * bx - ay * by - az * bz))  # conj(a) (x) b: the step in a's body frame
    dq[dq[:, 3] < 0] *= -1.0
    s = np.linalg.norm(dq[:, :3], axis=1)
    angle = 2.0 * np.arctan2(s, dq[:, 3])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    dt = t[i1] - t[i0]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = dq[:, :3] * (scale / np.where(dt > 0, dt, np.nan))[:, None]
    return w


def _merged(topics: dict, rejected: dict, notes: list) -> tuple[list[VehicleState], str] | None:
    """States from vehicle_local_position + vehicle_attitude (+ vehicle_angular_velocity); None if a topic is
    missing or not in a layout we know."""
    lp, att = topics.get(LOCAL_POSITION), topics.get(ATTITUDE)
    if lp is None or att is None or not _has(lp, "timestamp", "x", "y", "z", "vx", "vy", "vz") \
            or not _has(att, "timestamp", *_arr("q", 4)):
        return None
    # position
    tp, p, v = _times(lp), _cols(lp, ("x", "y", "z")), _cols(lp, ("vx", "vy", "vz"))
    rows = _Rows(LOCAL_POSITION, len(tp), rejected)
    rows.require(tp > 0, "timestamp 0")
    for flag in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid"):
        if flag in lp:
            rows.require(np.asarray(lp[flag]) != 0, f"{flag} false")
    rows.require(_finite_rows(p, v), "non-finite field")
    tp, p, v = _sorted(tp[rows.ok], p[rows.ok], v[rows.ok])
    # attitude
    ta, qw = _times(att), _cols(att, _arr("q", 4))
    rows = _Rows(ATTITUDE, len(ta), rejected)
    rows.require(ta > 0, "timestamp 0")
    rows.require(_finite_rows(qw), "non-finite field")
    q = _quats(qw, rows)
    ta, q = _sorted(ta[rows.ok], q[rows.ok])
    # body rates
    av = topics.get(ANGULAR_VELOCITY)
    tw = w = None
    if av is not None and _has(av, "timestamp", *_arr("xyz", 3)):
        tw, w = _times(av), _cols(av, _arr("xyz", 3))
        rows = _Rows(ANGULAR_VELOCITY, len(tw), rejected)
        rows.require(tw > 0, "timestamp 0")
        rows.require(_finite_rows(w), "non-finite field")
        tw, w = _sorted(tw[rows.ok], w[rows.ok])
    if tw is not None and len(tw):
        rate_src, source = ANGULAR_VELOCITY, f"{LOCAL_POSITION}+{ATTITUDE}+{ANGULAR_VELOCITY}"
    else:
        tw, w = ta, _body_rates_from_attitude(ta, q)
        rate_src, source = f"{ATTITUDE} rates", f"{LOCAL_POSITION}+{ATTITUDE} (body rates from the attitude)"
        why = "no vehicle_angular_velocity" if av is None else "no valid vehicle_angular_velocity sample"
        notes.append(f"{why}: the body rates are differentiated from the vehicle_attitude quaternion (central "
                     "differences between neighbouring samples)")
    if not len(tp) or not len(ta):
        return [], source
    # merge on the timestamps of the slower of position and attitude (the faster one then is always fresh)
    base_is_att = _period(ta) >= 0.99 * _period(tp)
    tb = ta if base_is_att else tp
    held = {}
    ok = np.ones(len(tb), dtype=bool)
    for name, ts in ((LOCAL_POSITION, tp), (ATTITUDE, ta), (rate_src, tw)):
        idx = np.searchsorted(ts, tb, side="right") - 1
        ok_k = idx >= 0
        age = tb - ts[np.maximum(idx, 0)]
        limit = _hold_limit(ts)
        fresh = ok_k & (age <= limit)
        for mask, why in ((ok & ~ok_k, f"state before the first {name} sample"),
                          (ok & ok_k & ~fresh, f"{name} older than {limit:.2f} s")):
            k = int(mask.sum())
            if k:
                rejected[f"merge: {why}"] = rejected.get(f"merge: {why}", 0) + k
        ok &= fresh
        held[name] = np.maximum(idx, 0)
    wk = w[held[rate_src]]
    bad_w = ok & ~np.all(np.isfinite(wk), axis=1)
    if bad_w.any():
        rejected[f"{rate_src}: no rate (repeated timestamp)"] = int(bad_w.sum())
        ok &= ~bad_w
    ip, ia = held[LOCAL_POSITION], held[ATTITUDE]
    states = [VehicleState(float(tb[k]), p[ip[k]].copy(), v[ip[k]].copy(), q[ia[k]].copy(), wk[k].copy())
              for k in np.flatnonzero(ok)]
    notes.append(f"no usable {ODOMETRY}: the states are {' + '.join(source.split(' ')[0].split('+'))} merged on "
                 f"the {ATTITUDE if base_is_att else LOCAL_POSITION} timestamps (each other topic's newest sample at "
                 "or before)")
    return states, source


def _states(path: Path, topics: dict, rec: FlightRecord) -> None:
    rejected: dict = {}
    states, source = None, ""
    odo = topics.get(ODOMETRY)
    if odo is not None:
        states = _odometry(odo, rejected)
        source = ODOMETRY
        if states is None:
            rec.notes.append(f"{ODOMETRY} is in a layout this reader does not know (fields: "
                             f"{', '.join(sorted(odo))}): not used")
        elif not states:
            rec.notes.append(f"{ODOMETRY} holds no valid state (rejected: {_fmt(rejected)}): trying "
                             f"{LOCAL_POSITION} + {ATTITUDE}")
    if not states:
        notes: list = []
        merged = _merged(topics, rejected, notes)
        if merged is not None:
            states, source = merged
            rec.notes.extend(notes)
    rec.rejected = rejected  # the replay's summary names them ("state samples rejected: ...")
    if states is None or (not states and not rejected):
        have = ", ".join(sorted(topics)) or "no topic with data"
        raise ConfigError(
            f"{path}: no usable vehicle state: the replay needs {ODOMETRY}, or {LOCAL_POSITION} + {ATTITUDE} "
            f"(+ {ANGULAR_VELOCITY}, else the body rates are differentiated from the attitude), instance 0; "
            f"the log has {have}")
    if not states:
        raise ConfigError(f"{path}: {source} present but no complete, valid state (rejected: {_fmt(rejected)})")
    order = sorted(range(len(states)), key=lambda k: states[k].t)
    rec.states = [states[k] for k in order]
    rec.state_source = source


def _fmt(rejected: dict) -> str:
    return "; ".join(f"{k}: {v}" for k, v in rejected.items()) or "none"


# ------------------------------------------------------------------------------------------------------------
# commands, reference, modes
# ------------------------------------------------------------------------------------------------------------
def _commands(topics: dict, rec: FlightRecord) -> Commands | None:
    d = topics.get(RATES_SETPOINT)
    if d is None:
        rec.notes.append(f"no {RATES_SETPOINT}: nothing to compare the replayed commands with")
        return None
    if not _has(d, "timestamp", "roll", "pitch", "yaw") or not (_has(d, "thrust_body[2]") or "thrust" in d):
        rec.notes.append(f"{RATES_SETPOINT} without roll/pitch/yaw/thrust_body fields (fields: "
                         f"{', '.join(sorted(d))}): nothing to compare the replayed commands with")
        return None
    t = _times(d)
    rates = _cols(d, ("roll", "pitch", "yaw"))
    if "thrust_body[2]" in d:
        thrust = -_col(d, "thrust_body[2]")  # FRD: the collective thrust points up, along -z
        how = "thrust = -thrust_body[2]"
    else:  # older PX4: a positive scalar
        thrust = _col(d, "thrust")
        how = "thrust from its scalar thrust field"
    keep = t > 0
    if not keep.all():
        rec.rejected[f"{RATES_SETPOINT}: timestamp 0"] = int((~keep).sum())
    t, rates, thrust = _sorted(t[keep], rates[keep], thrust[keep])
    idx = np.searchsorted(rec.state_times(), t, side="right") - 1
    source = (f"{RATES_SETPOINT} (the setpoint of PX4's rate controller: in OFFBOARD with body rates, what the "
              f"companion sent; {how})")
    return Commands(t, rates, thrust, idx.astype(int), source)


def _vec_fields(d: dict, arr: str, names: tuple) -> np.ndarray | None:
    if _has(d, *_arr(arr, 3)):
        return _cols(d, _arr(arr, 3))
    if _has(d, *names):
        return _cols(d, names)
    return None


def _reference(topics: dict, rec: FlightRecord) -> LoggedReference | None:
    d = topics.get(TRAJECTORY_SETPOINT)
    if d is None or "timestamp" not in d:
        return None
    t = _times(d)
    n = len(t)
    nan3 = np.full((n, 3), np.nan)
    p = _vec_fields(d, "position", ("x", "y", "z"))
    v = _vec_fields(d, "velocity", ("vx", "vy", "vz"))
    a = _vec_fields(d, "acceleration", ("ax", "ay", "az"))
    yaw = _col(d, "yaw") if "yaw" in d else np.full(n, np.nan)
    p, v, a = (x if x is not None else nan3 for x in (p, v, a))
    keep = t > 0
    t, p, v, a, yaw = _sorted(t[keep], p[keep], v[keep], a[keep], yaw[keep])
    with_p = np.all(np.isfinite(p), axis=1)
    if with_p.sum() < 3:
        rec.notes.append(f"{TRAJECTORY_SETPOINT} has {int(with_p.sum())} position setpoints (of {len(t)}): too few "
                         "for a reference, not used")
        return None
    tp = t[with_p]
    gaps = np.diff(tp)
    if len(gaps) and gaps.max() > REFERENCE_GAP_S:
        k = int(np.argmax(gaps))
        rec.notes.append(f"{TRAJECTORY_SETPOINT}: position setpoints stop for {gaps[k]:.1f} s at t = {tp[k]:.1f} s "
                         "(e.g. while PX4 takes body rates in OFFBOARD): the reference is interpolated across")
    return LoggedReference(t, p, v, a, yaw, TRAJECTORY_SETPOINT)


def _modes(topics: dict) -> list:
    d = topics.get(STATUS)
    if d is None or not _has(d, "timestamp", "nav_state"):
        return []
    t, nav = _times(d), np.asarray(d["nav_state"], dtype=int)
    t, nav = _sorted(t[t > 0], nav[t > 0])
    out, last = [], None
    for tk, s in zip(t, nav):
        if s != last:
            out.append((float(tk), NAV_STATES.get(int(s), f"nav_state {int(s)}")))
            last = s
    return out


# ------------------------------------------------------------------------------------------------------------
def read_ulog(path) -> FlightRecord:
    """The flight in the .ulg at ``path`` (see the module docstring); ConfigError if the file cannot be read as a
    ULog or holds no vehicle state (naming the topics the replay needs and those the log has)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such log file")
    ulog, printed = _load(path)
    rec = FlightRecord(str(path), "ulg", [], "", streams=_stream_counts(ulog), vehicle=_vehicle(ulog))
    if ulog.file_corruption or printed:
        rec.notes.append("pyulog found corrupt data and skipped it" + (f" ({'; '.join(printed)})" if printed else ""))
    if ulog.dropouts:
        total = sum(int(getattr(d, "duration", 0)) for d in ulog.dropouts)
        rec.notes.append(f"{len(ulog.dropouts)} logger dropouts ({total} ms in total): every topic has gaps there")
    topics = _topics(ulog)
    _states(path, topics, rec)
    used = [ODOMETRY] if rec.state_source == ODOMETRY else [LOCAL_POSITION, ATTITUDE, ANGULAR_VELOCITY]
    for name in used + [RATES_SETPOINT, TRAJECTORY_SETPOINT]:
        others = sorted(k for k in rec.streams if k.startswith(f"{name} (instance "))
        if others and name in topics:
            rec.notes.append(f"{name}: {len(others) + 1} instances in the log, instance 0 used")
    rec.commands = _commands(topics, rec)
    rec.reference = _reference(topics, rec)
    rec.modes = _modes(topics)
    return rec


__all__ = ["read_ulog", "NAV_STATES"]
