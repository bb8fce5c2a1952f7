"""What both personalities share: telemetry builders, the battery model, local->geodetic conversion, command
decoding, TIMESYNC and the message-interval commands.  Personality-specific behaviour lives in px4.py and
ardupilot.py; this module only holds the mechanics (sources in docs/mock.md, "Autopilot behaviour").
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock.frames import quat_to_wire as to_mavlink_quat
from sitl_mock.rotations import quat_to_euler, rot_bi, tilt_angle
from flightdata.state import VehicleState
from sitl_mock.autopilot.base import Outcome, Reply, SetInterval, Source

# MAV_RESULT
ACCEPTED = mav.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mav.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mav.MAV_RESULT_DENIED
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED
FAILED = mav.MAV_RESULT_FAILED

# MAV_SEVERITY
EMERGENCY, ALERT, CRITICAL, ERROR, WARNING, NOTICE, INFO = 0, 1, 2, 3, 4, 5, 6

# message ids used here
HEARTBEAT = 0
SYS_STATUS = 1
GPS_RAW_INT = 24
ATTITUDE = 30
ATTITUDE_QUATERNION = 31
LOCAL_POSITION_NED = 32
GLOBAL_POSITION_INT = 33
VFR_HUD = 74
ATTITUDE_TARGET = 83
HIGHRES_IMU = 105
TIMESYNC = 111
BATTERY_STATUS = 147
AUTOPILOT_VERSION = 148
HOME_POSITION = 242
GPS_GLOBAL_ORIGIN = 49
EKF_STATUS_REPORT = 193  # ardupilotmega
ESTIMATOR_STATUS = 230
MESSAGE_INTERVAL = 244
EXTENDED_SYS_STATE = 245
PROTOCOL_VERSION = 300
ODOMETRY = 331

MULTICOPTER_TYPES = (mav.MAV_TYPE_QUADROTOR, mav.MAV_TYPE_COAXIAL, mav.MAV_TYPE_HELICOPTER,
                     mav.MAV_TYPE_HEXAROTOR, mav.MAV_TYPE_OCTOROTOR, mav.MAV_TYPE_TRICOPTER)

EARTH_RADIUS_M = 6378137.0
MAG_FIELD_NED_GAUSS = np.array([0.21, 0.015, 0.43])  # roughly Zurich (PX4 SITL's default location)


class MAVLink_protocol_version_message(mav.MAVLink_message):
    """PROTOCOL_VERSION (#300) -- missing from pymavlink 2.4.50's common dialect; same wire format as
    common.xml (version, min_version, max_version uint16; spec/library hashes uint8[8]; CRC extra 217)."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    ordered_fieldnames = ["version", "min_version", "max_version", "spec_version_hash", "library_version_hash"]
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int, spec_version_hash, library_version_hash):
        mav.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav_obj, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav_obj, self.crc_extra,
                          self.unpacker.pack(self.version, self.min_version, self.max_version,
                                             *self.spec_version_hash, *self.library_version_hash),
                          force_mavlink1=force_mavlink1)


def statustext(severity: int, text: str) -> Reply:
    """A STATUSTEXT for every link (MAVLink limits the text to 50 characters)."""
    return Reply(mav.MAVLink_statustext_message(int(severity), text.encode("ascii", "replace")[:50]), None)


def lround(x: float) -> int:
    """C lroundf: half away from zero (Python's round() is half-to-even)."""
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


def finite(*xs) -> bool:
    return all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)


@dataclass
class Cmd:
    """COMMAND_LONG / COMMAND_INT decoded alike: p[1..7] (p[0] unused); for COMMAND_INT p5/p6 are x/y
    (degrees for global frames: x / 1e7) and p7 = z."""

    command: int
    p: list
    target_system: int
    target_component: int
    is_int: bool = False
    frame: int = 0

    @staticmethod
    def from_msg(msg) -> "Cmd":
        if msg.get_type() == "COMMAND_INT":
            frame = int(msg.frame)
            global_frame = frame in (0, 3, 5, 6, 10, 11)
            scale = 1e-7 if global_frame else 1e-4
            p = [0.0, float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                 float(msg.x) * scale, float(msg.y) * scale, float(msg.z)]
            return Cmd(int(msg.command), p, int(msg.target_system), int(msg.target_component), True, frame)
        p = [0.0, float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4), float(msg.param5),
             float(msg.param6), float(msg.param7)]
        return Cmd(int(msg.command), p, int(msg.target_system), int(msg.target_component))


def command_ack(command: int, result: int, source: Source):
    return mav.MAVLink_command_ack_message(int(command), int(result), 0, 0, int(source.sysid), int(source.compid))


# =================================================================================================
# battery
# =================================================================================================
class Battery:
    """A LiPo pack: open-circuit voltage linear in state of charge between n*v_empty and n*v_charged, minus
    I R sag, minus an injectable extra sag (``sag_v``, the ``battery_sag`` fault hook).  The current is the
    electrical power of the rotors by momentum theory, P_i = T_i^1.5 / (sqrt(2 rho A) eta), plus avionics."""

    def __init__(self, n_cells: int = 4, capacity_mah: float = 10000.0, v_charged: float = 4.2,
                 v_empty: float = 3.5, r_internal: float = 0.015, prop_radius_m: float = 0.12,
                 efficiency: float = 0.55, avionics_a: float = 0.8):
        self.n_cells = n_cells
        self.capacity_mah = capacity_mah
        self.v_charged = v_charged
        self.v_empty = v_empty
        self.r_internal = r_internal
        self.k_power = 1.0 / (math.sqrt(2.0 * 1.225 * math.pi * prop_radius_m ** 2) * efficiency)
        self.avionics_a = avionics_a
        self.soc = 1.0
        self.consumed_mah = 0.0
        self.energy_j = 0.0
        self.current_a = avionics_a
        self.sag_v = 0.0
        self.voltage_v = self.open_circuit_v()

    def open_circuit_v(self) -> float:
        return self.n_cells * (self.v_empty + (self.v_charged - self.v_empty) * min(1.0, max(0.0, self.soc)))

    def update(self, dt: float, motor_thrusts_n) -> None:
        t = np.clip(np.asarray(motor_thrusts_n, dtype=float), 0.0, None)
        power = float(np.sum(t ** 1.5)) * self.k_power
        v = max(self.voltage_v, 0.5 * self.n_cells * self.v_empty)
        self.current_a = self.avionics_a + power / v
        if dt > 0:
            used = self.current_a * dt / 3.6  # mAh
            self.consumed_mah += used
            self.energy_j += self.current_a * v * dt
            if self.capacity_mah > 0:
                self.soc = max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)
        self.voltage_v = max(0.0, self.open_circuit_v() - self.current_a * self.r_internal - self.sag_v)

    @property
    def remaining_pct(self) -> int:
        return int(round(100.0 * self.soc))


# =================================================================================================
# geodesy: the simulation's NED frame at a fixed geodetic origin
# =================================================================================================
class Geo:
    """Flat-earth conversion of the simulation's NED positions to WGS84; ``alt_ground`` is the AMSL altitude
    of the plant's ground plane (or of NED z = 0 without ground)."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_ground_m: float, ground_z_m: float | None):
        self.lat0, self.lon0 = lat_deg, lon_deg
        self.alt_ref = alt_ground_m + (ground_z_m or 0.0)  # AMSL of NED z = 0

    def lat_lon(self, p) -> tuple[float, float]:
        lat = self.lat0 + math.degrees(float(p[0]) / EARTH_RADIUS_M)
        lon = self.lon0 + math.degrees(float(p[1]) / (EARTH_RADIUS_M * math.cos(math.radians(self.lat0))))
        return lat, lon

    def alt(self, p) -> float:
        return self.alt_ref - float(p[2])

    def local(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """The inverse of lat_lon / alt: NED [m] of a WGS84 point (flat earth about the origin)."""
        x = math.radians(lat_deg - self.lat0) * EARTH_RADIUS_M
        y = math.radians(lon_deg - self.lon0) * EARTH_RADIUS_M * math.cos(math.radians(self.lat0))
        return np.array([x, y, self.alt_ref - alt_amsl_m])


# =================================================================================================
# the telemetry every personality can send
# =================================================================================================
class Telemetry:
    """Builders from the autopilot's estimate (``ap._estimate(now)``) and state.  ``ap`` provides: vehicle,
    battery, geo, home (NED), landed_state(), sensors_health(), last_cmd (rates, thrust, q_d, type_mask),
    capabilities, versions and ``heartbeat(now)``."""

    def __init__(self, ap):
        self.ap = ap

    def build(self, msg_id: int, now: float):
        f = self._builders().get(int(msg_id))
        return None if f is None else f(now)

    def ids(self) -> set[int]:
        return set(self._builders())

    def _builders(self):
        return {
            HEARTBEAT: self.ap.heartbeat, SYS_STATUS: self.sys_status, GPS_RAW_INT: self.gps_raw_int,
            ATTITUDE: self.attitude, ATTITUDE_QUATERNION: self.attitude_quaternion,
            LOCAL_POSITION_NED: self.local_position_ned, GLOBAL_POSITION_INT: self.global_position_int,
            VFR_HUD: self.vfr_hud, ATTITUDE_TARGET: self.attitude_target, HIGHRES_IMU: self.highres_imu,
            TIMESYNC: self.timesync_request, BATTERY_STATUS: self.battery_status,
            AUTOPILOT_VERSION: self.autopilot_version, HOME_POSITION: self.home_position,
            EXTENDED_SYS_STATE: self.extended_sys_state, PROTOCOL_VERSION: self.protocol_version,
            ODOMETRY: self.odometry, ESTIMATOR_STATUS: self.estimator_status,
            GPS_GLOBAL_ORIGIN: self.gps_global_origin, EKF_STATUS_REPORT: self.ekf_status_report,
        }

    # -- state --------------------------------------------------------------------------------------
    def _s(self, now) -> VehicleState:
        return self.ap._estimate(now)

    def attitude(self, now):
        s = self._s(now)
        r, p, y = quat_to_euler(s.q)
        return mav.MAVLink_attitude_message(int(now * 1000), float(r), float(p), float(y), float(s.w[0]),
                                            float(s.w[1]), float(s.w[2]))

    def attitude_quaternion(self, now):
        s = self._s(now)
        w, x, y, z = to_mavlink_quat(s.q)
        return mav.MAVLink_attitude_quaternion_message(int(now * 1000), w, x, y, z, float(s.w[0]), float(s.w[1]),
                                                       float(s.w[2]), [0.0, 0.0, 0.0, 0.0])

    def local_position_ned(self, now):
        s = self._s(now)
        return mav.MAVLink_local_position_ned_message(int(now * 1000), *(float(c) for c in s.p),
                                                      *(float(c) for c in s.v))

    def odometry(self, now):
        s = self._s(now)
        cov = [float("nan")] * 21
        for i, var in zip((0, 6, 11, 15, 18, 20), self.ap.pose_variances()):
            cov[i] = var
        vcov = [float("nan")] * 21
        for i, var in zip((0, 6, 11, 15, 18, 20), self.ap.velocity_variances()):
            vcov[i] = var
        # time_usec: the estimate's sample time (PX4: timestamp_sample); reset_counter steps at the GPS fusion
        return mav.MAVLink_odometry_message(
            int(round(min(s.t, now) * 1e6)), mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_LOCAL_NED,
            *(float(c) for c in s.p), to_mavlink_quat(s.q), *(float(c) for c in s.v), float(s.w[0]), float(s.w[1]),
            float(s.w[2]), cov, vcov, int(self.ap.estimator.reset_counter) % 256, self.ap.estimator_type, 0)

    # -- estimator health ------------------------------------------------------------------------------
    def estimator_status(self, now):
        """PX4 ESTIMATOR_STATUS: flags as the real SIH sends them -- 228 before the GPS fusion (vertical only,
        constant-position mode), 895 after (attitude, velocity, horizontal rel/abs position, predicted)."""
        ok = self.ap.position_valid(now)
        return mav.MAVLink_estimator_status_message(int(now * 1e6), 895 if ok else 228, 0.02, 0.02 if ok else
                                                    float("nan"), 0.05, 0.0, 0.0, 0.0, 0.5 if ok else 0.0,
                                                    0.8, )

    def gps_global_origin(self, now):
        ap = self.ap
        lat, lon = ap.geo.lat_lon(np.zeros(3))
        return mav.MAVLink_gps_global_origin_message(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                     int(round(ap.geo.alt(np.zeros(3)) * 1000)), int(now * 1e6))

    def ekf_status_report(self, now):
        """ArduPilot EKF_STATUS_REPORT (ardupilotmega #193): flags 167 while aligned without GPS (attitude,
        velocities, vertical position, constant-position mode), 831 with it (horizontal rel/abs, predicted)."""
        from pymavlink.dialects.v20 import ardupilotmega as apm
        ok = self.ap.position_valid(now)
        flags = 831 if ok else 167
        return apm.MAVLink_ekf_status_report_message(flags, 0.02, 0.02 if ok else 0.0, 0.02, 0.02, 0.0)

    def highres_imu(self, now):
        ap = self.ap
        s = self._s(now)
        R = rot_bi(np.asarray(s.q, dtype=float))
        g = float(ap.vehicle.params.gravity_m_s2)
        acc = ap.vehicle.plant.acceleration if ap.vehicle.plant.steps > 0 else np.zeros(3)
        f_body = R.T @ (np.asarray(acc, dtype=float) - np.array([0.0, 0.0, g]))
        m_body = R.T @ MAG_FIELD_NED_GAUSS
        alt = ap.geo.alt(s.p)
        press = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
        fields = 0x1FFF & ~(1 << 10)  # acc, gyro, mag, abs pressure, pressure alt, temperature (no diff pressure)
        return mav.MAVLink_highres_imu_message(int(now * 1e6), *(float(c) for c in f_body), float(s.w[0]),
                                               float(s.w[1]), float(s.w[2]), *(float(c) for c in m_body),
                                               float(press), 0.0, float(alt), 25.0, fields, 0)

    def global_position_int(self, now):
        ap = self.ap
        s = self._s(now)
        lat, lon = ap.geo.lat_lon(s.p)
        hdg = int(round(math.degrees(float(quat_to_euler(s.q)[2])) * 100.0)) % 36000
        return mav.MAVLink_global_position_int_message(
            int(now * 1000), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(ap.geo.alt(s.p) * 1000)),
            int(round((ap.home[2] - s.p[2]) * 1000)), *(int(round(float(c) * 100)) for c in s.v), hdg)

    def gps_raw_int(self, now):
        ap = self.ap
        s = self._s(now)
        lat, lon = ap.geo.lat_lon(s.p)
        vel = int(round(float(np.linalg.norm(s.v[:2])) * 100))
        cog = int(round(math.degrees(math.atan2(s.v[1], s.v[0])) * 100)) % 36000 if vel > 0 else 65535
        alt_mm = int(round(ap.geo.alt(s.p) * 1000))
        return mav.MAVLink_gps_raw_int_message(int(now * 1e6), 3, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                               alt_mm, 80, 120, vel, cog, 12, alt_mm, 500, 800, 200, 0, 0)

    def vfr_hud(self, now):
        ap = self.ap
        s = self._s(now)
        gs = float(np.linalg.norm(s.v[:2]))
        hdg = int(round(math.degrees(float(quat_to_euler(s.q)[2])))) % 360
        thr = int(round(100.0 * min(1.0, max(0.0, ap.last_thrust))))
        return mav.MAVLink_vfr_hud_message(gs, gs, hdg, thr, float(ap.geo.alt(s.p)), float(-s.v[2]))

    def attitude_target(self, now):
        ap = self.ap
        q = ap.last_q_target
        r = ap.last_rates
        return mav.MAVLink_attitude_target_message(int(now * 1000), int(ap.last_type_mask), to_mavlink_quat(q),
                                                   float(r[0]), float(r[1]), float(r[2]), float(ap.last_thrust))

    def timesync_request(self, now):
        return mav.MAVLink_timesync_message(0, int(now * 1e9))

    # -- status ---------------------------------------------------------------------------------------
    def sys_status(self, now):
        ap = self.ap
        b = ap.battery
        present, enabled, health = ap.sensors_health()
        return mav.MAVLink_sys_status_message(present, enabled, health, 200, int(round(b.voltage_v * 1000)),
                                              int(round(b.current_a * 100)), b.remaining_pct, 0, 0, 0, 0, 0, 0)

    def battery_status(self, now):
        b = self.ap.battery
        n = b.n_cells
        cell_mv = int(round(1000.0 * b.voltage_v / n))
        cells = [min(cell_mv, 65534) if i < n else 65535 for i in range(10)]
        pct = b.remaining_pct
        state = (mav.MAV_BATTERY_CHARGE_STATE_OK if pct > 15 else
                 mav.MAV_BATTERY_CHARGE_STATE_LOW if pct > 7 else mav.MAV_BATTERY_CHARGE_STATE_CRITICAL)
        t_rem = int(3.6 * (b.capacity_mah - b.consumed_mah) / max(b.current_a, 0.1)) if b.capacity_mah > 0 else 0
        return mav.MAVLink_battery_status_message(
            0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells, int(round(b.current_a * 100)),
            int(round(b.consumed_mah)), int(round(b.energy_j / 100.0)), pct, max(0, t_rem), state)

    def extended_sys_state(self, now):
        return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state())

    def home_position(self, now):
        ap = self.ap
        h = ap.home
        lat, lon = ap.geo.lat_lon(h)
        w, x, y, z = to_mavlink_quat(ap.home_q)
        return mav.MAVLink_home_position_message(int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                 int(round(ap.geo.alt(h) * 1000)), float(h[0]), float(h[1]),
                                                 float(h[2]), [w, x, y, z], 0.0, 0.0, 0.0, int(now * 1e6))

    def autopilot_version(self, now):
        ap = self.ap
        return mav.MAVLink_autopilot_version_message(
            ap.capabilities, ap.flight_sw_version, ap.flight_sw_version, 0, 0, list(b"mocksitl"),
            list(b"mocksitl"), [0] * 8, 0, 0, 0x4D4F434B00000000 + ap.sysid, [0] * 18)

    def protocol_version(self, now):
        return MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)


# =================================================================================================
# the shared command mechanics
# =================================================================================================
class MessageIntervals:
    """SET/GET_MESSAGE_INTERVAL and REQUEST_MESSAGE (MAV_CMD 511 / 510 / 512) over a Telemetry.

    The autopilot does not own the server's stream table; it remembers what it asked for per link, which is
    what GET_MESSAGE_INTERVAL reports (default rate otherwise)."""

    def __init__(self, telemetry: Telemetry, defaults: dict[int, float], *, heartbeat_settable: bool,
                 denied: frozenset = frozenset()):
        """denied: messages this autopilot has no stream for and answers DENIED (to SET_MESSAGE_INTERVAL and
        REQUEST_MESSAGE): ArduCopter without visual odometry, ODOMETRY."""
        self.telemetry = telemetry
        self.defaults = defaults
        self.heartbeat_settable = heartbeat_settable
        self.denied = frozenset(int(m) for m in denied)
        self.requested: dict[tuple[int, int], float] = {}

    def streamable(self, msg_id: int) -> bool:
        return msg_id in self.telemetry.ids() and msg_id not in (AUTOPILOT_VERSION, PROTOCOL_VERSION) \
            and msg_id not in self.denied

    def set_interval(self, cmd: Cmd, source: Source, px4_strict: bool):
        """-> (result, intervals, reason)."""
        p = cmd.p
        if not finite(p[1], p[2]):
            return DENIED, [], "SET_MESSAGE_INTERVAL: non-finite message id or interval"
        if px4_strict:
            for k in (3, 4, 7):
                if math.isfinite(p[k]) and p[k] != 0.0:
                    return FAILED, [], f"SET_MESSAGE_INTERVAL requested param{k} not supported"
        msg_id = int(p[1])
        if msg_id == HEARTBEAT and not self.heartbeat_settable:
            return FAILED, [], "SET_MESSAGE_INTERVAL: HEARTBEAT interval cannot be changed"
        if msg_id in self.denied:
            return DENIED, [], f"SET_MESSAGE_INTERVAL: message {msg_id} is not available here"
        if not self.streamable(msg_id):
            return FAILED, [], f"SET_MESSAGE_INTERVAL: no stream for message {msg_id}"
        iv = float(p[2])
        if iv < 0:
            iv = -1.0
        self.requested[(source.link, msg_id)] = iv
        return ACCEPTED, [SetInterval(source.link, msg_id, iv)], None

    def get_interval(self, cmd: Cmd, source: Source):
        """-> (result, replies)."""
        if not finite(cmd.p[1]):
            return DENIED, []
        msg_id = int(cmd.p[1])
        if not self.streamable(msg_id):
            iv = 0  # "not available"
        else:
            req = self.requested.get((source.link, msg_id), 0.0)
            if req > 0:
                iv = int(round(req))
            elif req < 0:
                iv = -1
            else:
                rate = self.defaults.get(msg_id, 0.0)
                iv = int(round(1e6 / rate)) if rate > 0 else -1
        return ACCEPTED, [Reply(mav.MAVLink_message_interval_message(msg_id, iv), source.link)]

    def request_message(self, cmd: Cmd, now: float, source: Source):
        """-> (result, replies)."""
        if not finite(cmd.p[1]) or int(cmd.p[1]) in self.denied:
            return DENIED, []
        msg = self.telemetry.build(int(cmd.p[1]), now)
        if msg is None:
            return DENIED, []
        target = cmd.p[7]
        link = None if (math.isfinite(target) and int(target) == 2) else source.link
        return ACCEPTED, [Reply(msg, link)]


def timesync_reply(msg, now: float, source: Source) -> Outcome:
    """Answer a TIMESYNC request (tc1 == 0) with tc1 = our time since boot [ns] and ts1 echoed; replies to
    our own requests (tc1 != 0) are ignored."""
    if int(msg.tc1) != 0:
        return Outcome()  # a reply to our own request: PX4 uses it for its offset estimate, the mock needs none
    reply = mav.MAVLink_timesync_message(int(now * 1e9), int(msg.ts1))
    # the current spec's target_system/target_component extensions, where the dialect has them
    if "target_system" in getattr(reply, "fieldnames", ()):
        reply.target_system = int(source.sysid)
        reply.target_component = int(source.compid)
    return Outcome(replies=[Reply(reply, source.link)])


def tilt_deg(q) -> float:
    return math.degrees(float(tilt_angle(np.asarray(q, dtype=float))))


SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
           | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | mav.MAV_SYS_STATUS_SENSOR_GPS
           | mav.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | mav.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | mav.MAV_SYS_STATUS_SENSOR_YAW_POSITION | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | mav.MAV_SYS_STATUS_AHRS | mav.MAV_SYS_STATUS_SENSOR_BATTERY)
PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK


__all__ = ["Telemetry", "MessageIntervals", "Battery", "Geo", "Cmd", "command_ack", "statustext", "timesync_reply",
           "lround", "finite", "MAVLink_protocol_version_message"]
