"""``offboard replay FILE.ulg``: PX4 ULog logs through :func:`offboard.replay.ulog.read_ulog`.

No PX4 here, so the logs are written by a small ULog writer below, made from the ULog file format as PX4's
documentation describes it (16-byte header "ULog" 0x01 0x12 0x35, version, start time; a definition section
of FLAG_BITS, FORMAT and INFO messages; a data section of ADD_LOGGED and DATA messages; each message a uint16
size + uint8 type header, fields little-endian) with the topic layouts of PX4 >= 1.14 (fields sorted by size,
trailing ``_padding0``). pyulog reading it back is checked first, so the reader is tested on files PX4's own
parser accepts.

The flight: a quadrotor at 2.5 m altitude, yaw 90 deg, hovering 4 s then flying a 1.5 m circle at up to
1.5 m/s (the angular speed ramps up over 2 s, smooth to its second derivative), 20 s at 100 Hz; the attitude tilts with the circle's
acceleration and the body rates and thrust are the ones that attitude and acceleration need.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest

from offboard.cli import main
from offboard.config import ConfigError
from offboard.math.rotations import quat_from_rot
from offboard.replay.ulog import read_ulog

T0_US = 10_000_000  # the log starts 10 s after boot, as a real one does
DT = 0.01
DURATION = 20.0
RADIUS, SPEED, ALT = 1.5, 1.5, 2.5
HOVER_S, RAMP_S = 4.0, 2.0
YAW = math.pi / 2
MASS, G, MAX_THRUST_N = 3.5, 9.81, 100.0  # configs/paper_realistic.yaml's airframe and thrust model

# ------------------------------------------------------------------------------------------------------------
# a minimal ULog writer
# ------------------------------------------------------------------------------------------------------------
CODES = {"uint64_t": "Q", "int64_t": "q", "uint32_t": "I", "int32_t": "i", "uint16_t": "H", "int16_t": "h",
         "uint8_t": "B", "int8_t": "b", "bool": "B", "char": "c", "float": "f", "double": "d"}

FORMATS = {
    "vehicle_odometry": "uint64_t timestamp;uint64_t timestamp_sample;float[3] position;float[4] q;"
                        "float[3] velocity;float[3] angular_velocity;float[3] position_variance;"
                        "float[3] orientation_variance;float[3] velocity_variance;uint8_t pose_frame;"
                        "uint8_t velocity_frame;uint8_t reset_counter;int8_t quality;uint8_t[4] _padding0;",
    "vehicle_local_position": "uint64_t timestamp;uint64_t timestamp_sample;float x;float y;float z;float vx;"
                              "float vy;float vz;float ax;float ay;float az;float heading;bool xy_valid;"
                              "bool z_valid;bool v_xy_valid;bool v_z_valid;uint8_t[4] _padding0;",
    "vehicle_attitude": "uint64_t timestamp;uint64_t timestamp_sample;float[4] q;float[4] delta_q_reset;"
                        "uint8_t quat_reset_counter;uint8_t[7] _padding0;",
    "vehicle_angular_velocity": "uint64_t timestamp;uint64_t timestamp_sample;float[3] xyz;float[3] xyz_derivative;",
    "vehicle_rates_setpoint": "uint64_t timestamp;float roll;float pitch;float yaw;float[3] thrust_body;"
                              "bool reset_integral;uint8_t[3] _padding0;",
    "trajectory_setpoint": "uint64_t timestamp;float[3] position;float[3] velocity;float[3] acceleration;"
                           "float[3] jerk;float yaw;float yawspeed;",
    "vehicle_status": "uint64_t timestamp;uint8_t nav_state;uint8_t arming_state;uint8_t[6] _padding0;",
    "cpuload": "uint64_t timestamp;float load;float ram_usage;",
}


class ULogWriter:
    """Definitions first (flags, formats, info), then the data section: one ADD_LOGGED per subscription and the
    DATA messages in timestamp order. ``data(msg_id, t_us, field=value, ...)``: array fields take a sequence,
    fields left out are 0; the trailing ``_padding0`` is in the FORMAT only (PX4 writes the data without it)."""

    def __init__(self, start_us: int = T0_US):
        self.start_us = start_us
        self.defs = bytearray()
        self.subs: list[tuple[int, str, int]] = []  # (msg_id, topic, multi_id)
        self.layouts: dict[str, list[tuple[str, str, int]]] = {}  # topic -> [(code, name, array size)]
        self.rows: list[tuple[int, int, bytes]] = []  # (t_us, order, DATA message)
        self.extra: list[tuple[int, bytes]] = []  # (insert before the DATA row with this index, raw bytes)

    @staticmethod
    def message(kind: str, payload: bytes) -> bytes:
        return struct.pack("<HB", len(payload), ord(kind)) + payload

    def format(self, topic: str) -> None:
        spec = FORMATS[topic]
        fields = []
        for item in filter(None, spec.split(";")):
            typ, name = item.split(" ")
            n = int(typ[typ.index("[") + 1:-1]) if "[" in typ else 0
            fields.append((CODES[typ.split("[")[0]], name, n))
        self.layouts[topic] = fields
        self.defs += self.message("F", f"{topic}:{spec}".encode())

    def info(self, key: str, value: str) -> None:
        k = f"char[{len(value)}] {key}".encode()
        self.defs += self.message("I", bytes([len(k)]) + k + value.encode())

    def subscribe(self, topic: str, multi_id: int = 0) -> int:
        if topic not in self.layouts:
            self.format(topic)
        msg_id = len(self.subs)
        self.subs.append((msg_id, topic, multi_id))
        return msg_id

    def data(self, msg_id: int, t_us: int, **values) -> None:
        topic = self.subs[msg_id][1]
        codes, args = "<H", [msg_id]
        values["timestamp"] = t_us
        for code, name, n in self.layouts[topic]:
            if name.startswith("_padding"):  # PX4 leaves the trailing padding out of DATA messages
                continue
            v = values.get(name, 0)
            if n:
                codes += code * n
                args += list(v) if not np.isscalar(v) else [v] * n
            else:
                codes += code
                args.append(v)
        self.rows.append((t_us, len(self.rows), self.message("D", struct.pack(codes, *args))))

    def insert_raw(self, raw: bytes, before_row: int) -> None:
        self.extra.append((before_row, raw))

    def to_bytes(self) -> bytes:
        out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", self.start_us))
        out += self.message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0))  # no compat / incompat flags
        out += self.defs
        for msg_id, topic, multi_id in self.subs:
            out += self.message("A", struct.pack("<BH", multi_id, msg_id) + topic.encode())
        extra = dict(self.extra)
        for k, (_, _, msg) in enumerate(sorted(self.rows)):
            out += extra.get(k, b"")
            out += msg
        return bytes(out)


# ------------------------------------------------------------------------------------------------------------
# the synthetic flight
# ------------------------------------------------------------------------------------------------------------
def _path(t):
    """Position, velocity, acceleration (NED) of the hover + circle at times t [s from the log's start]."""
    om = SPEED / RADIUS
    x = np.clip((t - HOVER_S) / RAMP_S, 0.0, 1.0)
    # angular speed om * smootherstep(x): continuous up to its second derivative, so are the body rates
    theta = np.where(t < HOVER_S + RAMP_S, om * RAMP_S * (x ** 6 - 3 * x ** 5 + 2.5 * x ** 4),
                     om * RAMP_S / 2 + om * (t - HOVER_S - RAMP_S))
    w = om * (6 * x ** 5 - 15 * x ** 4 + 10 * x ** 3)
    wd = om / RAMP_S * 30 * x ** 2 * (1 - x) ** 2
    c, s = np.cos(theta), np.sin(theta)
    p = np.column_stack((RADIUS * c, RADIUS * s, np.full_like(t, -ALT)))
    v = np.column_stack((-RADIUS * w * s, RADIUS * w * c, np.zeros_like(t)))
    a = np.column_stack((-RADIUS * wd * s - RADIUS * w ** 2 * c, RADIUS * wd * c - RADIUS * w ** 2 * s,
                         np.zeros_like(t)))
    return p, v, a


def _rotations(a):
    """Body FRD -> NED rotations that point the thrust (-body z) along the needed force, yaw YAW."""
    f = np.array([0.0, 0.0, G]) - a  # m a = m g e3 - T b3, so the body z axis b3 is along g e3 - a
    b3 = f / np.linalg.norm(f, axis=1, keepdims=True)
    c1 = np.array([math.cos(YAW), math.sin(YAW), 0.0])
    b2 = np.cross(b3, c1)
    b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
    b1 = np.cross(b2, b3)
    return np.stack((b1, b2, b3), axis=2), np.linalg.norm(f, axis=1)


def flight(t):
    """dict of the flight at times t [s]: p, v, a, R, q (scalar-last), w (body rates), u (normalized thrust)."""
    p, v, a = _path(t)
    R, f = _rotations(a)
    h = 1e-4
    Rp, _ = _rotations(_path(t + h)[2])
    Rm, _ = _rotations(_path(t - h)[2])
    Om = np.einsum("nji,njk->nik", R, (Rp - Rm) / (2 * h))  # R^T R_dot = S(omega)
    w = np.column_stack((Om[:, 2, 1], Om[:, 0, 2], Om[:, 1, 0]))
    q = np.array([quat_from_rot(r) for r in R])
    return {"p": p, "v": v, "a": a, "R": R, "q": q, "w": w, "u": MASS * f / MAX_THRUST_N}


def wxyz(q):
    return [q[3], q[0], q[1], q[2]]


STATE_T = np.arange(0.0, DURATION, DT)
BAD_POSITION = (500, 501, 502)  # NaN position: dropped
BAD_FRAME = (700, 701)  # pose_frame 2 (FRD, arbitrary heading): dropped
BODY_VEL = range(800, 900)  # velocity_frame 3: body FRD velocity, rotated to NED by the reader


def us(t) -> int:
    return T0_US + int(round(t * 1e6))


def write_common(w: ULogWriter, fl: dict) -> None:
    """Commands, reference, status and a topic nobody uses."""
    rs = w.subscribe("vehicle_rates_setpoint")
    w.data(rs, us(0.0) - 5000, roll=0.0, pitch=0.0, yaw=0.0, thrust_body=(0, 0, -0.3))  # before any state
    for k, t in enumerate(STATE_T):
        w.data(rs, us(t) + 3000, roll=fl["w"][k, 0], pitch=fl["w"][k, 1], yaw=fl["w"][k, 2],
               thrust_body=(0.0, 0.0, -fl["u"][k]))
    ts = w.subscribe("trajectory_setpoint")
    for k in range(0, len(STATE_T), 2):  # 50 Hz
        t = STATE_T[k]
        acc = fl["a"][k] if t >= HOVER_S else (math.nan,) * 3  # a position-only setpoint while hovering
        w.data(ts, us(t) + 1000, position=fl["p"][k], velocity=fl["v"][k], acceleration=acc,
               jerk=(math.nan,) * 3, yaw=YAW, yawspeed=math.nan)
    vs = w.subscribe("vehicle_status")
    for t in np.arange(0.0, DURATION, 0.2):
        w.data(vs, us(t) + 500, nav_state=2 if t < HOVER_S else 14, arming_state=2)
    cl = w.subscribe("cpuload")
    for t in np.arange(0.0, DURATION, 0.5):
        w.data(cl, us(t) + 700, load=0.3, ram_usage=0.5)


def write_odometry_log(path, corrupt: bool = False) -> dict:
    fl = flight(STATE_T)
    w = ULogWriter()
    for topic in FORMATS:
        w.format(topic)
    w.info("sys_name", "PX4")
    w.info("ver_hw", "PX4_SITL")
    w.info("ver_sw", "0123456789abcdef0123456789abcdef01234567")
    od = w.subscribe("vehicle_odometry")
    for k, t in enumerate(STATE_T):
        pos = fl["p"][k] if k not in BAD_POSITION else (math.nan,) * 3
        vel, vframe = fl["v"][k], 1
        if k in BODY_VEL:
            vel, vframe = fl["R"][k].T @ fl["v"][k], 3
        w.data(od, us(t), timestamp_sample=us(t) - 2000, position=pos, q=wxyz(fl["q"][k]), velocity=vel,
               angular_velocity=fl["w"][k], position_variance=(0.01,) * 3, pose_frame=2 if k in BAD_FRAME else 1,
               velocity_frame=vframe, quality=100)
    od1 = w.subscribe("vehicle_odometry", multi_id=1)  # a second instance (e.g. another estimator): not used
    for t in STATE_T[::10]:
        w.data(od1, us(t) + 100, position=(100.0, 100.0, -50.0), q=(1, 0, 0, 0), pose_frame=1, velocity_frame=1)
    write_common(w, fl)
    if corrupt:  # a DATA message for a topic nobody subscribed: pyulog warns on stdout and skips it
        w.insert_raw(w.message("D", struct.pack("<H", 999) + bytes(12)), before_row=len(w.rows) // 2)
    path.write_bytes(w.to_bytes())
    return fl


def write_fallback_log(path, with_rates: bool = True) -> dict:
    """vehicle_local_position (100 Hz) + vehicle_attitude (100 Hz, each published 2 ms after the position) [+
    vehicle_angular_velocity (200 Hz, 1 ms after)], no vehicle_odometry; the first 10 positions flagged invalid."""
    fl = flight(STATE_T)
    w = ULogWriter()
    lp = w.subscribe("vehicle_local_position")
    at = w.subscribe("vehicle_attitude")
    for k, t in enumerate(STATE_T):
        ok = k >= 10
        p, v, a = fl["p"][k], fl["v"][k], fl["a"][k]
        w.data(lp, us(t), timestamp_sample=us(t), x=p[0], y=p[1], z=p[2], vx=v[0], vy=v[1], vz=v[2], ax=a[0],
               ay=a[1], az=a[2], heading=YAW, xy_valid=ok, z_valid=True, v_xy_valid=ok, v_z_valid=True)
        # the attitude of t, published 2 ms later
        w.data(at, us(t) + 2000, timestamp_sample=us(t), q=wxyz(fl["q"][k]), delta_q_reset=(1, 0, 0, 0))
    if with_rates:
        av = w.subscribe("vehicle_angular_velocity")
        t2 = np.arange(0.0, DURATION, DT / 2) + 0.001
        w2 = flight(t2)["w"]
        for k, t in enumerate(t2):
            w.data(av, us(t), xyz=w2[k], xyz_derivative=(0, 0, 0))
    write_common(w, fl)
    path.write_bytes(w.to_bytes())
    return fl


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("ulog")
    out = {"odometry": d / "odometry.ulg", "fallback": d / "fallback.ulg", "no_rates": d / "no_rates.ulg",
           "corrupt": d / "corrupt.ulg"}
    out["flight"] = write_odometry_log(out["odometry"])
    write_fallback_log(out["fallback"])
    write_fallback_log(out["no_rates"], with_rates=False)
    write_odometry_log(out["corrupt"], corrupt=True)
    return out


# ------------------------------------------------------------------------------------------------------------
def test_pyulog_reads_what_the_writer_writes(logs):
    from pyulog import ULog

    u = ULog(str(logs["odometry"]))
    assert not u.file_corruption
    assert u.msg_info_dict["sys_name"] == "PX4"
    names = {(d.name, d.multi_id): d for d in u.data_list}
    odo = names[("vehicle_odometry", 0)].data
    assert len(odo["timestamp"]) == len(STATE_T)
    assert "_padding0[0]" not in odo and odo["pose_frame"][0] == 1
    assert odo["timestamp"][3] == us(STATE_T[3])
    assert odo["q[0]"][0] == pytest.approx(math.cos(YAW / 2), abs=1e-6)  # PX4 order: w first
    assert odo["position[0]"][42] == pytest.approx(logs["flight"]["p"][42, 0], abs=1e-6)
    assert len(names[("vehicle_odometry", 1)].data["timestamp"]) == len(STATE_T[::10])
    assert len(names[("trajectory_setpoint", 0)].data["timestamp"]) == len(STATE_T) // 2


def test_read_ulog_states_commands_reference_modes(logs):
    fl = logs["flight"]
    rec = read_ulog(logs["odometry"])
    assert rec.kind == "ulg" and rec.state_source == "vehicle_odometry"
    assert rec.vehicle == "PX4 (PX4, hw PX4_SITL, sw 0123456789abcdef0123456789abcdef01234567)"
    assert rec.rejected == {"vehicle_odometry: non-finite field": 3, "vehicle_odometry: pose_frame 2 (need 1 = NED)": 2}
    assert len(rec.states) == len(STATE_T) - 5
    assert rec.state_rate_hz() == pytest.approx(100.0, rel=1e-3)
    kept = np.setdiff1d(np.arange(len(STATE_T)), BAD_POSITION + BAD_FRAME)
    t = rec.state_times()
    assert t[0] == pytest.approx(T0_US * 1e-6) and np.allclose(t, T0_US * 1e-6 + STATE_T[kept], atol=1e-9)
    assert np.allclose(rec.positions(), fl["p"][kept], atol=1e-6)  # instance 0 only (instance 1 sits at 100 m)
    assert np.allclose(rec.velocities(), fl["v"][kept], atol=1e-5)  # body-frame rows rotated back to NED
    q = np.array([s.q for s in rec.states])
    assert np.allclose(q, fl["q"][kept], atol=1e-6)
    assert np.allclose(rec.states[0].q, [0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-6)  # yaw 90, scalar-last
    assert np.allclose(np.array([s.w for s in rec.states]), fl["w"][kept], atol=1e-6)
    # commands: the newest state at or before each, thrust = -thrust_body[2]
    c = rec.commands
    assert c.source.startswith("vehicle_rates_setpoint") and "rate controller" in c.source
    assert len(c.t) == len(STATE_T) + 1 and c.state_index[0] == -1
    assert np.all(t[c.state_index[1:]] <= c.t[1:])
    nxt = c.state_index[1:] + 1
    assert np.all((nxt == len(t)) | (t[np.minimum(nxt, len(t) - 1)] > c.t[1:]))
    assert np.allclose(c.thrust[1:], fl["u"], atol=1e-6) and 0.3 < c.thrust[1] < 0.4  # hover 3.5 kg on 100 N
    assert np.allclose(c.rates[1:], fl["w"], atol=1e-6)
    # reference at 50 Hz, NaN acceleration kept while hovering
    r = rec.reference
    assert r.source == "trajectory_setpoint" and len(r.t) == len(STATE_T) // 2
    hover = r.t < T0_US * 1e-6 + HOVER_S
    assert np.all(np.isnan(r.a[hover])) and np.all(np.isfinite(r.a[~hover]))
    assert np.allclose(r.p, fl["p"][::2], atol=1e-6) and np.allclose(r.yaw, YAW)
    assert rec.modes == [(pytest.approx(T0_US * 1e-6 + 0.0005), "POSCTL"),
                         (pytest.approx(T0_US * 1e-6 + HOVER_S + 0.0005), "OFFBOARD")]
    assert rec.streams["vehicle_odometry"] == len(STATE_T) and rec.streams["cpuload"] == 40
    assert rec.streams["vehicle_odometry (instance 1)"] == len(STATE_T[::10])
    assert any("instance 0 used" in n for n in rec.notes)


def test_replay_cli_on_a_ulg(logs, capsys):
    assert main(["replay", str(logs["odometry"]), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["kind"] == "ulg" and s["vehicle"].startswith("PX4")
    used = s["streams_used"]
    assert used["state"] == "vehicle_odometry"
    assert used["commands"].startswith("vehicle_rates_setpoint")
    assert used["reference"] == "trajectory_setpoint"
    assert s["rate_hz"] == pytest.approx(100.0, rel=1e-3)
    assert s["steps"] == len(STATE_T) - 5 and s["compare"]["steps_compared"] > 0.9 * s["steps"]
    assert np.isfinite(s["mass_estimate"]) and 2.0 <= s["mass_estimate"] <= 5.0
    assert s["streams_in_log"]["vehicle_status"] == 100


def test_fallback_local_position_attitude_angular_velocity(logs, capsys):
    fl = logs["flight"]
    rec = read_ulog(logs["fallback"])
    assert rec.state_source == "vehicle_local_position+vehicle_attitude+vehicle_angular_velocity"
    assert rec.rejected == {"vehicle_local_position: xy_valid false": 10, "merge: state before the first "
                            "vehicle_local_position sample": 10}
    assert len(rec.states) == len(STATE_T) - 10
    t = rec.state_times()  # on the attitude timestamps (ties go to the attitude)
    assert np.allclose(t, T0_US * 1e-6 + STATE_T[10:] + 0.002, atol=1e-9)
    assert np.allclose(rec.positions(), fl["p"][10:], atol=1e-6)  # the position 2 ms before
    assert np.allclose(np.array([s.q for s in rec.states]), fl["q"][10:], atol=1e-6)
    w_true = flight(STATE_T[10:] + 0.001)["w"]  # the newest 200 Hz rate sample, 1 ms before
    assert np.allclose(np.array([s.w for s in rec.states]), w_true, atol=1e-6)
    assert any("no usable vehicle_odometry" in n for n in rec.notes)
    assert main(["replay", str(logs["fallback"]), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    for topic in ("vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity"):
        assert topic in s["streams_used"]["state"]
    assert np.isfinite(s["mass_estimate"]) and s["kind"] == "ulg"


def test_without_angular_velocity_the_rates_come_from_the_attitude(logs):
    rec = read_ulog(logs["no_rates"])
    assert "vehicle_angular_velocity" not in rec.state_source.split(" ")[0]
    assert "body rates from the attitude" in rec.state_source
    assert any("differentiated from the vehicle_attitude quaternion" in n for n in rec.notes)
    w = np.array([s.w for s in rec.states])
    w_true = flight(STATE_T[10:])["w"]  # the attitude samples' own rates
    err = np.max(np.abs(w - w_true), axis=1)
    assert np.max(np.abs(w_true)) > 0.1  # a real signal, recovered
    # central differences: exact to O(dt^2) except at the kinks where the ramp starts and ends and at the
    # one-sided last sample
    assert np.quantile(err, 0.99) < 2e-4 and np.max(err) < 5e-3


def test_an_odometry_in_another_frame_falls_back_to_local_position(tmp_path):
    t = STATE_T[:100]
    fl = flight(t)
    w = ULogWriter()
    od, lp, at = (w.subscribe(n) for n in ("vehicle_odometry", "vehicle_local_position", "vehicle_attitude"))
    for k, tk in enumerate(t):
        p, v = fl["p"][k], fl["v"][k]
        w.data(od, us(tk), position=p, q=wxyz(fl["q"][k]), velocity=v, pose_frame=2, velocity_frame=2)  # FRD
        w.data(lp, us(tk), x=p[0], y=p[1], z=p[2], vx=v[0], vy=v[1], vz=v[2], xy_valid=True, z_valid=True,
               v_xy_valid=True, v_z_valid=True)
        w.data(at, us(tk), q=wxyz(fl["q"][k]))
    path = tmp_path / "frd_odometry.ulg"
    path.write_bytes(w.to_bytes())
    rec = read_ulog(path)
    assert rec.state_source.startswith("vehicle_local_position+vehicle_attitude") and len(rec.states) == 100
    assert rec.rejected["vehicle_odometry: pose_frame 2 (need 1 = NED)"] == 100
    assert any("vehicle_odometry holds no valid state" in n for n in rec.notes)
    assert rec.commands is None and rec.reference is None
    assert any("no vehicle_rates_setpoint" in n for n in rec.notes)


def test_a_ulg_without_state_is_refused_naming_the_topics(tmp_path, capsys):
    w = ULogWriter()
    fl = flight(STATE_T[:50])
    rs = w.subscribe("vehicle_rates_setpoint")
    for k, t in enumerate(STATE_T[:50]):
        w.data(rs, us(t), thrust_body=(0, 0, -fl["u"][k]))
    path = tmp_path / "rates_only.ulg"
    path.write_bytes(w.to_bytes())
    with pytest.raises(ConfigError, match="vehicle_odometry"):
        read_ulog(path)
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert "no usable vehicle state" in err and "vehicle_odometry" in err and "vehicle_local_position" in err
    assert "the log has vehicle_rates_setpoint" in err


def test_garbage_and_truncated_files_are_refused_clearly(logs, tmp_path, capsys):
    garbage = tmp_path / "garbage.ulg"
    garbage.write_bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    head = tmp_path / "head.ulg"
    head.write_bytes(logs["odometry"].read_bytes()[:12])
    for path in (garbage, head):
        assert main(["replay", str(path), "--json"]) == 2
        cap = capsys.readouterr()
        assert "cannot read as a PX4 ULog" in cap.err and "Traceback" not in cap.err and cap.out == ""
    # cut in the middle of the data section (power lost in flight): what was logged is replayed
    data = logs["odometry"].read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) // 2])
    rec = read_ulog(cut)
    assert 0.3 * len(STATE_T) < len(rec.states) < 0.7 * len(STATE_T)
    # cut right after the definitions: no data at all
    defs_only = tmp_path / "defs_only.ulg"
    defs_only.write_bytes(data[: data.index(b"A", 16) - 2])
    assert main(["replay", str(defs_only)]) == 2
    assert "vehicle_odometry" in capsys.readouterr().err


def test_a_corrupt_stretch_is_skipped_and_stdout_stays_json(logs, capsys):
    assert main(["replay", str(logs["corrupt"]), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)  # pyulog's warning did not land on stdout
    assert any("corrupt" in n for n in s["notes"])
    assert s["steps"] == len(STATE_T) - 5
