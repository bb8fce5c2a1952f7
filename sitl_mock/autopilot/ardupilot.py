"""The ArduCopter personality (protocol.md section 3, ardupilot-observed.md; sources in docs/mock.md).

Identity: HEARTBEAT autopilot MAV_AUTOPILOT_ARDUPILOTMEGA (3), custom_mode = the plain Copter mode number,
boots in STABILIZE.  Modes emulated:

  STABILIZE (0)     level attitude, throttle at the (absent) pilot's zero: idle on the ground, falls if flying
  ALT_HOLD (2)      level attitude, climb rate 0 (altitude hold)
  GUIDED (4)        position hold / NAV_TAKEOFF climb / SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET
  LOITER (5)        position hold
  RTL (6)           climb to RTL_ALT, return at WPNAV_SPEED, land, disarm
  LAND (9)          descend (WPNAV_SPEED_DN above LAND_ALT_LOW, LAND_SPEED below), disarm at touchdown
  GUIDED_NOGPS (20) SET_ATTITUDE_TARGET only

The EKF's position estimate becomes usable ``position_ready_s`` of vehicle time after boot (default 5 s;
ArduCopter SITL needs ~40 s of real time).  Before that, arming in a mode that needs a position (GUIDED,
LOITER, RTL) is refused with "PreArm: Need Position Estimate", and an armed switch into one FAILS.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock.frames import quat_from_wire as from_mavlink_quat
from sitl_mock.autopilot._common import (
    ACCEPTED, AUTOPILOT_VERSION, CRITICAL, DENIED, FAILED,
    HEARTBEAT, HOME_POSITION, INFO, ODOMETRY, PREARM,
    PROTOCOL_VERSION, SENSORS, UNSUPPORTED, WARNING, Cmd, MessageIntervals, command_ack,
    finite, tilt_deg,
)
from sitl_mock.autopilot._core import CoreAutopilot
from sitl_mock.autopilot.base import Outcome, Reply, Source
from sitl_mock.autopilot.navigator import (
    NavConfig, Navigator, VerticalController, attitude_rates, default_px4_gains, integrate_attitude, level_quat,
    yaw_of,
)
from sitl_mock.autopilot.params import ParamTable, ardupilot_param_defs, set_rate_loop

STABILIZE, ALT_HOLD, GUIDED, LOITER, RTL, LAND, GUIDED_NOGPS = 0, 2, 4, 5, 6, 9, 20
MODE_NAMES = {STABILIZE: "STABILIZE", ALT_HOLD: "ALT_HOLD", GUIDED: "GUIDED", LOITER: "LOITER", RTL: "RTL",
              LAND: "LAND", GUIDED_NOGPS: "GUIDED_NOGPS"}
REQUIRES_GPS = (GUIDED, LOITER, RTL)  # Mode::requires_GPS()
ARMABLE = (STABILIZE, ALT_HOLD, GUIDED, LOITER, GUIDED_NOGPS)  # Mode::allows_arming()
GUIDED_MODES = (GUIDED, GUIDED_NOGPS)  # in_guided_mode()
GUIDED_FLAG_MODES = (GUIDED, LOITER, RTL)  # HEARTBEAT base_mode GUIDED_ENABLED
FORCE_MAGIC = (2989, 21196)
OPT_THRUST_AS_THRUST = 8  # GUID_OPTIONS bit 3

ARDUPILOT_HOME = (-35.363261, 149.165230, 584.0)  # ArduPilot SITL's default location (CMAC)

# ArduCopter SITL's SERIAL0 (tcp:5760, the binary started without MAVProxy) sends only HEARTBEAT until a client
# asks: its SR0_* stream rates are 0 (measured: tests/conformance/test_01_unasked_streams.py on the real SITL).
# Every other stream is asked for (SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE), as a GCS does.  ODOMETRY:
# DENIED (no visual odometry in that build).
ARDUPILOT_STREAMS = {HEARTBEAT: 1.0}
ARDUPILOT_DENIED = frozenset({ODOMETRY})

CMD_NAV_RTL, CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_DO_SET_MODE, CMD_ARM_DISARM = 20, 21, 22, 176, 400
CMD_GET_HOME_POSITION, CMD_GET_MESSAGE_INTERVAL, CMD_SET_MESSAGE_INTERVAL, CMD_REQUEST_MESSAGE = 410, 510, 511, 512
CMD_REQUEST_PROTOCOL_VERSION, CMD_REQUEST_AUTOPILOT_CAPABILITIES = 519, 520

_NAV_PARAMS = ("MOT_THST_HOVER", "ANGLE_MAX", "WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "ATC_ANG_RLL_P",
               "ATC_ANG_PIT_P", "ATC_ANG_YAW_P", "PSC_VELZ_P")


class ArduPilotAutopilot(CoreAutopilot):
    """ArduCopter (4.5-like) on a SimVehicle.  See the module docstring and docs/mock.md.

    params: overrides name -> value; position_ready_s: vehicle time after boot at which the EKF has a
    position estimate (arming in GUIDED/LOITER/RTL needs it).
    """

    name = "ardupilot"

    def __init__(self, vehicle, *, sysid: int = 1, compid: int = 1, params: dict | None = None,
                 position_ready_s: float = 5.0, nav_rate_hz: float = 250.0, home=ARDUPILOT_HOME,
                 version=(4, 5, 7), estimator=None):
        if not (math.isfinite(position_ready_s) and position_ready_s >= 0):
            raise ValueError(f"position_ready_s must be >= 0, got {position_ready_s}")
        if estimator is not None:  # one boot phase: the EKF is "using GPS" when the estimator has fused it
            import dataclasses
            estimator = dataclasses.replace(estimator, boot_s=float(position_ready_s))
        self._core_init(vehicle, sysid, compid, home, estimator)
        self.capabilities = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                             | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                             | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
                             | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                             | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                             | mav.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION)
        self.flight_sw_version = (version[0] << 24) | (version[1] << 16) | (version[2] << 8) | 255
        self.params = ParamTable(ardupilot_param_defs(vehicle), params, encoding="c_cast", strict_types=False,
                                 accept_broadcast=True, on_change=self._param_changed)
        if "SYSID_THISMAV" not in (params or {}):
            self.params.set_default("SYSID_THISMAV", self.sysid)
        self._nav_rate_hz = self._nav_rate_target = float(nav_rate_hz)
        self.nav = Navigator(vehicle, self._nav_config())
        self.vctl = VerticalController(self.nav.mass_kg, self.nav.gravity, self.nav.thrust_model,
                                       vel_p=self.params["PSC_VELZ_P"], thr_min=0.0)
        self.intervals = MessageIntervals(self.telem, self.default_streams(), heartbeat_settable=True,
                                          denied=ARDUPILOT_DENIED)
        self.battery.capacity_mah = float(self.params["BATT_CAPACITY"])
        self._apply_curve()
        self.position_ready_s = float(position_ready_s)
        self._pos_announced = False
        self._next_prearm = 30.0
        from sitl_mock.autopilot.mission import MissionStore
        lat, lon = self.geo.lat_lon(self.home)
        self.missions = MissionStore(home_item={  # ArduCopter's mission always holds home as item 0 (measured)
            "frame": mav.MAV_FRAME_GLOBAL, "command": mav.MAV_CMD_NAV_WAYPOINT, "autocontinue": 1,
            "params": (0.0, 0.0, 0.0, 0.0), "x": int(round(lat * 1e7)), "y": int(round(lon * 1e7)),
            "z": float(self.geo.alt(self.home))})
        self.mode = STABILIZE
        self._active: tuple | None = None
        self._reenter = True
        self._level_yaw = 0.0
        self._rtl_phase = None
        self._g: dict = {}  # GUIDED sub-mode state
        if self.airborne_start:
            self.position_ready_s = 0.0
            self.mode = LOITER
            self._set_armed(0.0, True)
            self._has_flown = True
            self.ld.reset(False)

    # -- parameters -----------------------------------------------------------------------------------
    def _att_gains(self):
        p = self.params
        return (p["ATC_ANG_RLL_P"], p["ATC_ANG_PIT_P"], p["ATC_ANG_YAW_P"])

    def _rate_max(self):
        """The attitude controller's body-rate limits [rad/s]: ATC_RATE_R/P/Y_MAX [deg/s], 0 = none (the
        ArduCopter default; AC_AttitudeControl constrains its rate target only when they are set)."""
        p = self.params
        return tuple(math.radians(float(p[n])) if float(p[n]) > 0.0 else math.inf
                     for n in ("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX"))

    def _nav_config(self) -> NavConfig:
        p = self.params
        return NavConfig(hover_throttle=p["MOT_THST_HOVER"], gains=default_px4_gains(att_p=self._att_gains()),
                         rate_hz=self._nav_rate_hz, thr_min=0.05, tilt_max_rad=math.radians(p["ANGLE_MAX"] / 100.0),
                         rate_max_rad_s=self._rate_max(), xy_speed=p["WPNAV_SPEED"] / 100.0,
                         up_speed=p["WPNAV_SPEED_UP"] / 100.0, down_speed=p["WPNAV_SPEED_DN"] / 100.0)

    def _apply_curve(self) -> None:
        import dataclasses
        expo = min(1.0, max(0.0, float(self.params["MOT_THST_EXPO"])))
        rp = self.vehicle.rate_params
        if rp.thr_mdl_fac != expo:
            set_rate_loop(self.vehicle, dataclasses.replace(rp, thr_mdl_fac=expo))

    def _param_changed(self, name: str, value) -> None:
        if name in _NAV_PARAMS:
            self.nav.configure(self._nav_config())
            self.vctl.thrust_model = self.nav.thrust_model
            self.vctl.vel_p = self.params["PSC_VELZ_P"]
        elif name == "MOT_THST_EXPO":
            self._apply_curve()
        elif name == "BATT_CAPACITY":
            self.battery.capacity_mah = float(value)

    # -- state --------------------------------------------------------------------------------------
    def position_ok(self, now: float) -> bool:
        return now >= self.position_ready_s - 1e-9

    def position_valid(self, now: float) -> bool:
        return self.position_ok(now)

    @property
    def landed(self) -> bool:
        return self.ld.landed if self.armed else self.vehicle.on_ground

    def landed_state(self) -> int:
        if self.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.armed and self.mode == LAND:
            return mav.MAV_LANDED_STATE_LANDING
        if self.armed and self.mode == GUIDED and self._g.get("sub") == "takeoff":
            return mav.MAV_LANDED_STATE_TAKEOFF
        return mav.MAV_LANDED_STATE_IN_AIR

    def _low_thrust(self) -> float:
        h = self.params["MOT_THST_HOVER"]
        return 0.05 + 0.3 * (h - 0.05)

    def heartbeat(self, now: float):
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED | \
            mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if self.mode in GUIDED_FLAG_MODES:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.mode,
                                             status, 3)

    def default_streams(self, profile: str | None = None) -> dict[int, float]:
        return dict(ARDUPILOT_STREAMS)

    def sensors_health(self):
        present = SENSORS | PREARM
        health = SENSORS | (PREARM if self._arm_check(self._last_step or 0.0) is None else 0)
        if not self.position_ok(self._last_step or 0.0):
            health &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
        return present, present, health

    # -- messages -------------------------------------------------------------------------------------
    def handle(self, msg, now: float, source: Source) -> Outcome:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._handle_command(Cmd.from_msg(msg), now, source)
        if kind == "SET_ATTITUDE_TARGET":
            return self._handle_attitude_target(msg, now)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return self._handle_position_target(msg, now)
        if kind == "SET_MODE":
            if int(msg.target_system) not in (0, self.sysid):
                return Outcome(rejected=f"SET_MODE for system {msg.target_system}")
            out = Outcome()
            result = self._set_mode_common(int(msg.base_mode), int(msg.custom_mode), now, out)
            # ArduPilot ACKs SET_MODE with command = 11 (the message id), GCS_Common.cpp handle_set_mode
            out.replies.append(Reply(command_ack(11, result, source), source.link))
            return out
        out = self.params.handle(msg, source, self.sysid, self.compid, self._statustext_reply)
        if out is not None:
            return out
        out = self._common_message(msg, now, source)
        if out is not None:
            return out
        return Outcome(rejected=f"{kind} not handled by the ArduPilot personality")

    def _targets_us(self, msg) -> bool:
        return int(msg.target_system) in (0, self.sysid) and int(msg.target_component) in (0, self.compid)

    def _guided_hold(self, now: float) -> None:
        """mode_guided.init(true): back to position control at the current position (angle hold without GPS)."""
        s = self._estimate(now)
        if self.mode == GUIDED:
            self._g = {"sub": "pos"}
            self.nav.hold(s)
        else:
            self._start_angle(s, now)

    def _start_angle(self, s, now: float) -> None:
        self._g = {"sub": "angle", "q": level_quat(yaw_of(s.q)), "w": np.zeros(3), "use_thrust": False,
                   "thrust": 0.0, "climb": 0.0, "last": now, "timed_out": False}
        self.vctl.reset(s)

    def _handle_attitude_target(self, msg, now: float) -> Outcome:
        if not self._targets_us(msg):
            return Outcome(rejected="SET_ATTITUDE_TARGET for another system")
        if self.mode not in GUIDED_MODES:
            return Outcome(rejected=f"SET_ATTITUDE_TARGET ignored in {MODE_NAMES.get(self.mode, self.mode)}")
        mask = int(msg.type_mask)
        if mask & 64:
            self._guided_hold(now)
            return Outcome(rejected="SET_ATTITUDE_TARGET with THROTTLE_IGNORE: guided re-initialised (hold)")
        q = None
        if not (mask & 128):
            raw = [float(x) for x in msg.q]
            if not finite(*raw) or abs(math.sqrt(sum(x * x for x in raw)) - 1.0) > 1e-3:
                self._guided_hold(now)
                return Outcome(rejected="SET_ATTITUDE_TARGET: quaternion not unit length: guided re-initialised")
            q = from_mavlink_quat(raw)
        bits = [bool(mask & b) for b in (1, 2, 4)]
        rates = np.array([float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate)])
        if not any(bits):
            w = rates
        elif all(bits):
            w = np.zeros(3)
        else:
            self._guided_hold(now)
            return Outcome(rejected=f"SET_ATTITUDE_TARGET type_mask {mask}: partial rate mask (body rates "
                                    "ill-defined): guided re-initialised")
        thrust = float(msg.thrust)
        if not finite(*w, thrust):
            return Outcome(rejected="SET_ATTITUDE_TARGET: non-finite rate or thrust")
        use_thrust = bool(int(self.params["GUID_OPTIONS"]) & OPT_THRUST_AS_THRUST)
        s = self._estimate(now)
        if self._g.get("sub") != "angle":
            self._start_angle(s, now)
            self._g["q"] = np.asarray(s.q, dtype=float).copy()  # the rate path starts from the current attitude
        g = self._g
        if q is not None:
            g["q"] = q
        g["w"] = w
        g["use_thrust"] = use_thrust
        if use_thrust:
            g["thrust"] = min(1.0, max(-1.0, thrust))
        else:
            t = min(1.0, max(0.0, thrust))
            up, dn = self.params["WPNAV_SPEED_UP"] / 100.0, self.params["WPNAV_SPEED_DN"] / 100.0
            g["climb"] = (t - 0.5) * 2.0 * up if t >= 0.5 else -(0.5 - t) * 2.0 * dn
        g["last"] = now
        g["timed_out"] = False
        g["att_given"] = q is not None
        return Outcome()

    def _handle_position_target(self, msg, now: float) -> Outcome:
        if not self._targets_us(msg):
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED for another system")
        if self.mode != GUIDED:
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED ignored outside GUIDED")
        if int(msg.coordinate_frame) != mav.MAV_FRAME_LOCAL_NED:
            return Outcome(rejected=f"SET_POSITION_TARGET_LOCAL_NED: frame {msg.coordinate_frame} not emulated")
        mask = int(msg.type_mask)
        pos_ign = (mask & 7) == 7
        vel_ign = (mask & 56) == 56
        acc_ign = (mask & 448) == 448
        if pos_ign and vel_ign and acc_ign:
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED: no position, velocity or acceleration")
        pos = [float(msg.x), float(msg.y), float(msg.z)]
        vel = [float(msg.vx), float(msg.vy), float(msg.vz)]
        acc = [float(msg.afx), float(msg.afy), float(msg.afz)]
        yaw = None if mask & 1024 else float(msg.yaw)
        used = ([] if pos_ign else pos) + ([] if vel_ign else vel) + ([] if yaw is None else [yaw])
        if pos_ign and vel_ign:
            used += acc
        if not finite(*used):
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED: non-finite field")
        s = self._estimate(now)
        if pos_ign and vel_ign:
            # acceleration only (ModeGuided::set_accel): the acceleration is integrated into the velocity
            # target, which the position controller follows; GUID_TIMEOUT without a new one stops the vehicle
            g = self._g if self._g.get("sub") == "accel" else {"sub": "accel", "v": np.array(s.v, dtype=float)}
            g.update(a=np.array(acc), yaw=yaw, last=now)
            self._g = g
        elif not pos_ign:
            self._g = {"sub": "pos", "last": now}
            self.nav.goto(pos, yaw=yaw)
        else:
            self._g = {"sub": "vel", "last": now}
            self.nav.set_velocity(s, vel, yaw)
        return Outcome()

    # -- commands -------------------------------------------------------------------------------------
    def _handle_command(self, cmd: Cmd, now: float, source: Source) -> Outcome:
        if source.sysid == self.sysid and source.compid == self.compid:
            return Outcome(rejected="command from our own SYS/COMP id ignored")
        if cmd.target_system not in (0, self.sysid) or cmd.target_component not in (0, self.compid):
            return Outcome(rejected=f"command {cmd.command} for {cmd.target_system}/{cmd.target_component}")
        out = Outcome()
        c = cmd.command
        if c == CMD_ARM_DISARM:
            result = self._cmd_arm(cmd, now, out)
        elif c == CMD_DO_SET_MODE:
            if not finite(cmd.p[1], cmd.p[2]):
                result = DENIED
            else:
                result = self._set_mode_common(int(cmd.p[1]) & 0xFF, int(cmd.p[2]), now, out)
        elif c == CMD_NAV_TAKEOFF:
            result = self._cmd_takeoff(cmd, now, out)
        elif c == CMD_NAV_LAND:
            result = self._set_mode(LAND, now, out)
        elif c == CMD_NAV_RTL:
            result = self._set_mode(RTL, now, out)
        elif c == 192:  # MAV_CMD_DO_REPOSITION
            result = self._cmd_reposition(cmd, now, out)
        elif c == CMD_SET_MESSAGE_INTERVAL:
            result, intervals, why = self.intervals.set_interval(cmd, source, px4_strict=False)
            out.intervals.extend(intervals)
            out.rejected = why
        elif c == CMD_GET_MESSAGE_INTERVAL:
            result, replies = self.intervals.get_interval(cmd, source)
            out.replies.extend(replies)
        elif c == CMD_REQUEST_MESSAGE:
            result, replies = self.intervals.request_message(cmd, now, source)
            out.replies.extend(replies)
            if result != ACCEPTED:
                result = FAILED
        elif c in (CMD_REQUEST_AUTOPILOT_CAPABILITIES, CMD_REQUEST_PROTOCOL_VERSION, CMD_GET_HOME_POSITION):
            mid = {CMD_REQUEST_AUTOPILOT_CAPABILITIES: AUTOPILOT_VERSION, CMD_REQUEST_PROTOCOL_VERSION:
                   PROTOCOL_VERSION, CMD_GET_HOME_POSITION: HOME_POSITION}[c]
            out.replies.append(Reply(self.telemetry(mid, now), source.link))
            result = ACCEPTED
        else:
            result = UNSUPPORTED
        if result != ACCEPTED and out.rejected is None:
            out.rejected = f"command {c} refused (MAV_RESULT {result})"
        out.replies.append(Reply(command_ack(c, result, source), source.link))
        return out

    def _arm_check(self, now: float, mode: int | None = None) -> str | None:
        mode = self.mode if mode is None else mode
        if int(self.params["ARMING_CHECK"]) != 0 and mode in REQUIRES_GPS and not self.position_ok(now):
            return "Arm: Need Position Estimate"  # the real ArduCopter's text on an arming attempt (ACK FAILED)
        if mode not in ARMABLE:
            return "Arm: Mode not armable"
        if tilt_deg(self._estimate().q) > self.params["ANGLE_MAX"] / 100.0:
            return "Arm: Leaning"
        return None

    def _cmd_arm(self, cmd: Cmd, now: float, out: Outcome) -> int:
        p1 = cmd.p[1]
        if not math.isfinite(p1):
            return DENIED
        forced = math.isfinite(cmd.p[2]) and int(round(cmd.p[2])) in FORCE_MAGIC
        if p1 == 1.0:
            if self.armed:
                return ACCEPTED
            why = None if forced else self._arm_check(now)
            if why:
                self._say(out, CRITICAL, why, now)
                out.rejected = why
                return FAILED
            self._set_armed(now, True)
            self._say(out, INFO, "Arming motors", now)  # as the real ArduCopter announces it
            s = self._estimate(now)
            self.home = self._ground_below(s.p) if self.vehicle.on_ground else s.p.copy()
            self.home_q = level_quat(yaw_of(s.q))
            self.nav.reset(s)
            self._reenter = True
            return ACCEPTED
        if p1 == 0.0:
            if not self.armed:
                return ACCEPTED
            if not forced and not self.landed:
                out.rejected = "disarm refused while flying (not forced)"
                return FAILED
            self._disarm(now)
            return ACCEPTED
        return UNSUPPORTED

    def _disarm(self, now: float) -> None:
        self._set_armed(now, False)
        self._reenter = True

    def _set_mode_common(self, base: int, custom: int, now: float, out: Outcome) -> int:
        if not base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return FAILED
        return self._set_mode(custom, now, out)

    def _set_mode(self, mode: int, now: float, out: Outcome) -> int:
        if mode not in MODE_NAMES:
            self._say(out, WARNING, f"Mode change to {mode} failed: unsupported", now)
            return FAILED
        if self.armed and mode in REQUIRES_GPS and not self.position_ok(now):
            self._say(out, WARNING, f"Mode change failed: {MODE_NAMES[mode]} requires position", now)
            return FAILED
        if mode != self.mode or mode in (LAND, RTL):
            self.mode = mode
            self._g = {}
            self._reenter = True
        return ACCEPTED

    def _cmd_reposition(self, cmd: Cmd, now: float, out: Outcome) -> int:
        """DO_REPOSITION: ArduCopter flies GUIDED to the target (switching to GUIDED with the change-mode flag);
        FAILED when disarmed or without a position estimate (not checked against the real autopilot in flight)."""
        if not self.armed or not self.position_ok(now) or self.landed:
            out.rejected = "DO_REPOSITION: needs an armed, flying vehicle with a position estimate"
            return FAILED
        change = math.isfinite(cmd.p[2]) and (int(cmd.p[2]) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        if self.mode != GUIDED:
            if not change:
                out.rejected = "DO_REPOSITION outside GUIDED without the change-mode flag"
                return FAILED
            if self._set_mode(GUIDED, now, out) != ACCEPTED:
                return FAILED
        s = self._estimate(now)
        tgt = self.reposition_target(cmd, s)
        self._g = {"sub": "pos", "last": now, "reposition": tgt}
        self.nav.goto(tgt)
        return ACCEPTED

    def _cmd_takeoff(self, cmd: Cmd, now: float, out: Outcome) -> int:
        alt = cmd.p[7]
        if not math.isfinite(alt):
            out.rejected = "NAV_TAKEOFF: non-finite altitude"
            return FAILED
        s = self._estimate(now)
        if self.mode != GUIDED or not self.armed or not self.landed or alt <= self.height_above_home(s):
            out.rejected = "NAV_TAKEOFF needs GUIDED, armed, landed and a target above the vehicle"
            return FAILED
        self._g = {"sub": "takeoff"}
        self.nav.takeoff(s, self.home[2] - alt, self.params["WPNAV_SPEED_UP"] / 100.0)
        return ACCEPTED

    # -- the step -------------------------------------------------------------------------------------
    def step(self, now: float) -> Outcome:
        out = Outcome()
        dt = 0.0 if self._last_step is None else max(0.0, now - self._last_step)
        self._last_step = now
        self._track_step_rate(dt)
        s = self._estimate(now)
        self.battery.update(dt, self.vehicle.motor_thrust_n)
        if not self._pos_announced and self.position_ok(now):
            self._pos_announced = True
            self._say(out, INFO, "EKF3 IMU0 is using GPS", now)
        elif not self._pos_announced and now >= self._next_prearm:
            # the periodic pre-arm report (every 30 s while disarmed and failing, as the real ArduCopter)
            self._next_prearm = now + 30.0
            if int(self.params["ARMING_CHECK"]) != 0:
                self._say(out, CRITICAL, "PreArm: Need Position Estimate", now)
        landed = self._update_land_detector(now, s, self._low_thrust(), 0.9 * self.params["MOT_THST_HOVER"])
        if self.armed and landed:
            if self.mode in (LAND, RTL) and self._has_flown:
                self._disarm(now)  # ModeLand: disarm once landed
            else:
                delay = int(self.params["DISARM_DELAY"])
                if delay > 0 and now - self._landed_since >= delay - 1e-9:
                    self._disarm(now)
        self._control(now, s)
        return out

    def _enter(self, now: float, s) -> None:
        m, nav = self.mode, self.nav
        if m in (LOITER,):
            nav.hold(s)
        elif m == GUIDED:
            if self._g.get("sub") not in ("angle", "takeoff", "vel", "accel"):  # keep what arrived before this step
                target = self._g.get("reposition")
                self._g = {"sub": "pos"}
                nav.hold(s)
                if target is not None:  # DO_REPOSITION that switched to GUIDED
                    nav.goto(target)
        elif m == GUIDED_NOGPS:
            if self._g.get("sub") != "angle":
                self._start_angle(s, now)
        elif m in (STABILIZE, ALT_HOLD):
            self._level_yaw = yaw_of(s.q)
            self.vctl.reset(s)
        elif m == LAND:
            nav.hold(s)
            nav.land(s, self._land_speed(s))
        elif m == RTL:
            nav.hold(s)
            self._rtl_phase = "climb"
            nav.goto([s.p[0], s.p[1], min(s.p[2], self.home[2] - self.params["RTL_ALT"] / 100.0)])

    def _land_speed(self, s) -> float:
        p = self.params
        low = p["LAND_ALT_LOW"] / 100.0
        return p["LAND_SPEED"] / 100.0 if self.height_above_home(s) <= low else p["WPNAV_SPEED_DN"] / 100.0

    def _control(self, now: float, s) -> None:
        if not self.armed:
            self._motors_off()
            self._active = None
            return
        if self._active != self.mode or self._reenter:
            self._enter(now, s)
            self._active = self.mode
            self._reenter = False
        if not self._nav_due(now, self.nav):
            return
        m, nav, g = self.mode, self.nav, self._g
        dt = nav.dt
        if m in GUIDED_MODES and g.get("sub") == "angle":
            self._angle_tick(now, s, dt)
            return
        if m == GUIDED and g.get("sub") == "vel" and now - g.get("last", now) > self._guid_timeout():
            nav.set_velocity(s, np.zeros(3))
            g["last"] = float("inf")
        if m == GUIDED and g.get("sub") == "accel":
            if now - g["last"] > self._guid_timeout():
                self._g = g = {"sub": "vel", "last": float("inf")}
                nav.set_velocity(s, np.zeros(3))
            else:
                g["v"] = g["v"] + g["a"] * dt
                nav.set_velocity(s, g["v"], g["yaw"])
        if self.landed and not (m == GUIDED and g.get("sub") == "takeoff"):
            self._idle()
            nav.reset(s)
            return
        if m == GUIDED and g.get("sub") == "takeoff" and nav.goal_reached(s, 0.3):
            g["sub"] = "pos"
        if m in (LOITER, GUIDED, LAND):
            if m == LAND:
                nav.set_land_speed(self._land_speed(s))
            self._fly_nav(now, s, nav)
        elif m == RTL:
            self._rtl_tick(s)
            self._fly_nav(now, s, nav)
        elif m == ALT_HOLD:
            q_sp = level_quat(self._level_yaw)
            self._command(attitude_rates(s.q, q_sp, self._att_gains(), self._rate_max()),
                          self.vctl.update(0.0, s, dt), q_sp, 0)
        elif m == STABILIZE:
            q_sp = level_quat(self._level_yaw)
            self._command(attitude_rates(s.q, q_sp, self._att_gains(), self._rate_max()), 0.0, q_sp, 0)

    def _guid_timeout(self) -> float:
        return max(float(self.params["GUID_TIMEOUT"]), 0.1)

    def _angle_tick(self, now: float, s, dt: float) -> None:
        g = self._g
        if not g["timed_out"] and now - g["last"] > self._guid_timeout():
            # GUID_TIMEOUT: level (keep the target's yaw), zero rates, climb-rate control at 0 m/s
            g.update(q=level_quat(yaw_of(g["q"])), w=np.zeros(3), w_t=np.zeros(3), climb=0.0, use_thrust=False,
                     timed_out=True)
            self.vctl.reset(s)
        demand = g["thrust"] > 0.0 if g["use_thrust"] else g["climb"] > 0.0
        if self.landed and not demand:
            self._idle()
            g["q"] = level_quat(yaw_of(s.q))
            self.vctl.reset(s)
            return
        w_t = self._shape_rates(g, dt)
        g["q"] = integrate_attitude(g["q"], w_t, dt)
        rates = attitude_rates(s.q, g["q"], self._att_gains(), self._rate_max(), w_t)
        thrust = max(0.0, g["thrust"]) if g["use_thrust"] else self.vctl.update(g["climb"], s, dt)
        self._command(rates, thrust, g["q"], 0 if g.get("att_given") else 128)

    def _shape_rates(self, g: dict, dt: float) -> np.ndarray:
        """ArduCopter's rate-input shaping (AC_AttitudeControl input_rate_bf_roll_pitch_yaw with rate
        feed-forward): the body-rate target moves towards the command as fast as ATC_ACCEL_R/P/Y_MAX allow,
        then is limited to ATC_RATE_R/P/Y_MAX (0 = no limit).  The attitude target integrates the shaped rate,
        which is also the attitude loop's feed-forward.  No ATC_INPUT_TC lag on body-rate inputs: real
        ArduCopter rolled 17.1 deg after 1 s of 0.3 rad/s (shared/reference/ardupilot-observed.md), which a
        0.15 s first-order lag would have made 14.6 deg, and a 0.15 s lag made the PX4-tuned paper_realistic
        gains diverge in pitch on the mock while they fly real ArduCopter to 0.027 m (issue 10)."""
        p = self.params
        cmd = np.asarray(g["w"], dtype=float)
        w_t = g.get("w_t")
        if w_t is None:
            w_t = np.zeros(3)
        acc = (cmd - w_t) / dt
        for i, name in enumerate(("ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX", "ATC_ACCEL_Y_MAX")):
            lim = math.radians(float(p[name]) / 100.0)
            if lim > 0.0:
                acc[i] = min(lim, max(-lim, acc[i]))
        step = acc * dt
        over = np.abs(step) > np.abs(cmd - w_t)  # do not overshoot the command within one step
        step[over] = (cmd - w_t)[over]
        w_t = w_t + step
        for i, name in enumerate(("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX")):
            lim = math.radians(float(p[name]))
            if lim > 0.0:
                w_t[i] = min(lim, max(-lim, w_t[i]))
        g["w_t"] = w_t
        return w_t

    def _rtl_tick(self, s) -> None:
        nav, p = self.nav, self.params
        if self._rtl_phase == "climb" and nav.goal_reached(s, 0.5):
            self._rtl_phase = "return"
            nav.goto([self.home[0], self.home[1], nav.goal[2]])
        elif self._rtl_phase == "return" and nav.goal_reached(s, 0.5):
            self._rtl_phase = "land"
            nav.land(s, self._land_speed(s), xy=self.home[:2])
        elif self._rtl_phase == "land":
            nav.set_land_speed(self._land_speed(s))


__all__ = ["ArduPilotAutopilot", "ARDUPILOT_STREAMS", "MODE_NAMES", "STABILIZE", "ALT_HOLD", "GUIDED", "LOITER",
           "RTL", "LAND", "GUIDED_NOGPS"]
