"""The PX4 personality: commander + navigator + mavlink module behaviour as /work/shared/reference/protocol.md
describes it (sections cited in the comments; the full list with PX4 source files is in docs/mock.md).

Modes (nav states) and what flies them here:

  MANUAL, STAB (Stabilized)  level attitude, MPC_THR_HOVER collective (centred sticks)
  ALTCTL                     level attitude, altitude hold (VerticalController)
  POSCTL, AUTO_LOITER        position hold (Navigator)
  ACRO                       zero body rates, MPC_THR_HOVER collective
  AUTO_TAKEOFF               climb to MIS_TAKEOFF_ALT above home at MPC_TKO_SPEED, then AUTO_LOITER
  AUTO_LAND                  descend at MPC_LAND_SPEED, land detection, auto-disarm after COM_DISARM_LAND
  AUTO_RTL                   climb to RTL_RETURN_ALT, return at MPC_XY_CRUISE, descend to RTL_DESCEND_ALT, land
  OFFBOARD                   SET_ATTITUDE_TARGET (body rates / attitude) or SET_POSITION_TARGET_LOCAL_NED
  TERMINATION                motors off (flight termination, latched)

"Manual control" (RC / joystick) is modelled as present with centred sticks unless ``manual_control=False``
or COM_RC_IN_MODE = 4: without it PX4 refuses the manual modes and its failsafe framework turns the
offboard-loss fallbacks Position / Altitude / Stabilized into Hold (failsafe.cpp, checkModeFallback +
framework.cpp fallthrough), which the mock then emulates.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl_mock.frames import quat_from_wire as from_mavlink_quat
from sitl_mock.autopilot._common import (
    ACCEPTED, AUTOPILOT_VERSION, ATTITUDE, ATTITUDE_QUATERNION, ATTITUDE_TARGET, BATTERY_STATUS, CRITICAL, DENIED,
    EXTENDED_SYS_STATE, GLOBAL_POSITION_INT, GPS_RAW_INT, HEARTBEAT, HIGHRES_IMU, HOME_POSITION, INFO,
    LOCAL_POSITION_NED, MULTICOPTER_TYPES, ODOMETRY, PREARM, PROTOCOL_VERSION, SENSORS, SYS_STATUS,
    TEMPORARILY_REJECTED, TIMESYNC, UNSUPPORTED, VFR_HUD, Cmd, MessageIntervals, command_ack,
    finite, lround, tilt_deg,
)
from sitl_mock.autopilot._core import CoreAutopilot
from sitl_mock.autopilot.base import Outcome, Reply, Source
from sitl_mock.autopilot.navigator import (
    NavConfig, Navigator, VerticalController, attitude_rates, default_px4_gains, level_quat, yaw_of,
)
from sitl_mock.autopilot.params import RATE_LOOP_PARAMS, ParamTable, apply_rate_loop, px4_param_defs

# PX4_CUSTOM_MAIN_MODE / SUB_MODE (protocol.md section 4)
MODES = {
    "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "AUTO_TAKEOFF": (4, 2), "AUTO_LOITER": (4, 3),
    "AUTO_MISSION": (4, 4), "AUTO_RTL": (4, 5), "AUTO_LAND": (4, 6), "ACRO": (5, 0), "OFFBOARD": (6, 0),
    "STAB": (7, 0), "TERMINATION": (1, 0),  # get_px4_custom_mode: TERMINATION reports MANUAL
}
MODE_NAMES = {"MANUAL": "Manual", "ALTCTL": "Altitude", "POSCTL": "Position", "AUTO_MISSION": "Mission",
              "AUTO_LOITER": "Hold", "AUTO_TAKEOFF": "Takeoff", "AUTO_LAND": "Land", "AUTO_RTL": "Return",
              "ACRO": "Acro", "OFFBOARD": "Offboard", "STAB": "Stabilized", "TERMINATION": "Termination",
              "ORBIT": "Orbit", "AUTO_FOLLOW_TARGET": "Follow Target", "AUTO_PRECLAND": "Precision Land",
              "AUTO_VTOL_TAKEOFF": "VTOL Takeoff", "EXTERNAL": "External Mode"}
MANUAL_MODES = ("MANUAL", "ALTCTL", "POSCTL", "ACRO", "STAB")
AUTO_MODES = ("AUTO_TAKEOFF", "AUTO_LOITER", "AUTO_MISSION", "AUTO_RTL", "AUTO_LAND")
NO_ARM_MODES = ("AUTO_LAND", "AUTO_RTL", "TERMINATION")  # mode_req_prevent_arming
_AUTO_SUB = {0: "AUTO_MISSION", 2: "AUTO_TAKEOFF", 3: "AUTO_LOITER", 4: "AUTO_MISSION", 5: "AUTO_RTL",
             6: "AUTO_LAND", 8: "AUTO_FOLLOW_TARGET", 9: "AUTO_PRECLAND", 10: "AUTO_VTOL_TAKEOFF",
             **{k: "EXTERNAL" for k in range(11, 19)}}
_UNRUNNABLE = ("AUTO_MISSION", "AUTO_FOLLOW_TARGET", "AUTO_PRECLAND", "AUTO_VTOL_TAKEOFF", "EXTERNAL", "ORBIT")
OFFBOARD_LOSS = {0: "POSCTL", 1: "ALTCTL", 2: "STAB", 3: "AUTO_RTL", 4: "AUTO_LAND", 5: "AUTO_LOITER",
                 6: "TERMINATION", 7: "DISARM"}

# MAV_CMD
CMD_NAV_RTL = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_REPOSITION = 192
CMD_DO_SET_MODE = 176
CMD_ARM_DISARM = 400
CMD_GET_HOME_POSITION = 410
CMD_GET_MESSAGE_INTERVAL = 510
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_PROTOCOL_VERSION = 519
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
FORCE_MAGIC = 21196

# PX4 SITL's default home (PX4_HOME_LAT / LON / ALT)
PX4_HOME = (47.397742, 8.545594, 488.0)

# default stream rates [Hz] (PX4 mavlink_main.cpp configure_streams_to_default, MAVLINK_MODE_ONBOARD; -1
# "unlimited" streams given a finite rate here); HEARTBEAT at 1 Hz as every MAVLink instance sends it
ONBOARD_STREAMS = {
    HEARTBEAT: 1.0, TIMESYNC: 10.0, HIGHRES_IMU: 50.0, LOCAL_POSITION_NED: 30.0, ATTITUDE: 100.0, ODOMETRY: 30.0,
    ATTITUDE_QUATERNION: 50.0, ATTITUDE_TARGET: 10.0, BATTERY_STATUS: 0.5, EXTENDED_SYS_STATE: 5.0,
    GLOBAL_POSITION_INT: 50.0, GPS_RAW_INT: 5.0, HOME_POSITION: 0.5, SYS_STATUS: 5.0, VFR_HUD: 10.0,
}
# MAVLINK_MODE_NORMAL (the GCS link, e.g. QGC on 14550)
NORMAL_STREAMS = {
    HEARTBEAT: 1.0, ATTITUDE: 15.0, ATTITUDE_QUATERNION: 10.0, ATTITUDE_TARGET: 2.0, BATTERY_STATUS: 0.5,
    EXTENDED_SYS_STATE: 1.0, GLOBAL_POSITION_INT: 5.0, GPS_RAW_INT: 1.0, HOME_POSITION: 0.5,
    LOCAL_POSITION_NED: 1.0, SYS_STATUS: 1.0, VFR_HUD: 4.0,
}

_NAV_PARAMS = ("MPC_THR_HOVER", "MPC_THR_MIN", "MPC_TILTMAX_AIR", "MPC_XY_CRUISE", "MPC_XY_P", "MPC_XY_VEL_D_ACC",
               "MPC_XY_VEL_I_ACC", "MPC_XY_VEL_P_ACC", "MPC_Z_P", "MPC_Z_VEL_I_ACC", "MPC_Z_VEL_MAX_DN",
               "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_P_ACC", "MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P", "MC_ROLLRATE_MAX",
               "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX", "MPC_XY_VEL_MAX", "MPC_ACC_HOR", "MPC_ACC_UP_MAX",
               "MPC_ACC_DOWN_MAX")


class PX4Autopilot(CoreAutopilot):
    """PX4 (v1.15-like) on a SimVehicle.  See the module docstring and docs/mock.md.

    params: overrides name -> value (checked like a PARAM_SET; ValueError on unknown names or bad values).
    manual_control: whether an RC / joystick with centred sticks is "connected" (default True).
    profile: which PX4 stream profile default_streams() returns, "onboard" (14540) or "normal" (14550).
    """

    name = "px4"

    def __init__(self, vehicle, *, sysid: int = 1, compid: int = 1, params: dict | None = None,
                 manual_control: bool = True, profile: str = "onboard", nav_rate_hz: float = 250.0,
                 home=PX4_HOME, version=(1, 15, 0), estimator=None):
        if profile not in ("onboard", "normal"):
            raise ValueError(f"profile must be 'onboard' or 'normal', got {profile!r}")
        self._core_init(vehicle, sysid, compid, home, estimator)
        self.profile = profile
        self.manual_control_connected = bool(manual_control)
        self.capabilities = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                             | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                             | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                             | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                             | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                             | mav.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION)
        self.flight_sw_version = (version[0] << 24) | (version[1] << 16) | (version[2] << 8) | 255
        self.params = ParamTable(px4_param_defs(vehicle), params, encoding="bytewise", strict_types=True,
                                 accept_broadcast=False, on_change=self._param_changed)
        for name, value in (("MAV_SYS_ID", self.sysid), ("MAV_COMP_ID", self.compid)):
            if name not in (params or {}):
                self.params.set_default(name, value)  # the table shows the ids in use
        self._nav_rate_hz = self._nav_rate_target = float(nav_rate_hz)
        self.nav = Navigator(vehicle, self._nav_config())
        self.vctl = VerticalController(self.nav.mass_kg, self.nav.gravity, self.nav.thrust_model,
                                       pos_p=self.params["MPC_Z_P"], vel_p=self.params["MPC_Z_VEL_P_ACC"],
                                       vel_i=self.params["MPC_Z_VEL_I_ACC"], thr_min=self.params["MPC_THR_MIN"])
        self.intervals = MessageIntervals(self.telem, self.default_streams(), heartbeat_settable=False)
        self._configure_battery()
        apply_rate_loop(vehicle, self.params)
        # mode machine
        self.user_mode = "AUTO_LOITER"  # PX4 SITL without RC boots in Hold
        # PX4 v1.15 Commander (UserModeIntention): the last user-selected mode that does not prevent arming;
        # disarming returns to it, so a vehicle landed by AUTO.LAND shows the mode it was handed back from
        # (measured on the real SIH: OFFBOARD again after the app's hand-back) and can arm at once
        self._mode_after_disarm = "AUTO_LOITER"
        self.failsafe: dict | None = None  # {"cause", "action", "mode"} while a failsafe action is active
        self.terminated = False
        self._active: str | None = None
        self._reenter = True
        self._takeoff_alt = float(self.params["MIS_TAKEOFF_ALT"])
        self._rtl_phase = None
        self._level_yaw = 0.0
        # offboard signal (protocol.md section 2/5)
        self._ob_last: float | None = None
        self._ob_start: float | None = None
        self._ob_sp: dict | None = None
        self._ob_new = False
        self._reposition = None
        if self.airborne_start:
            self._set_armed(0.0, True)
            self._has_flown = True
            self.ld.reset(False)

    # =============================================================================================
    # parameters
    # =============================================================================================
    def _nav_config(self) -> NavConfig:
        p = self.params
        gains = default_px4_gains(att_p=(p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"]), xy_p=p["MPC_XY_P"],
                                  z_p=p["MPC_Z_P"],
                                  xy_vel=(p["MPC_XY_VEL_P_ACC"], p["MPC_XY_VEL_I_ACC"], p["MPC_XY_VEL_D_ACC"]),
                                  z_vel=(p["MPC_Z_VEL_P_ACC"], p["MPC_Z_VEL_I_ACC"], 0.0))
        return NavConfig(hover_throttle=p["MPC_THR_HOVER"], gains=gains, rate_hz=self._nav_rate_hz,
                         thr_min=p["MPC_THR_MIN"], thr_max=1.0, tilt_max_rad=math.radians(p["MPC_TILTMAX_AIR"]),
                         rate_max_rad_s=self._rate_max(), xy_speed=p["MPC_XY_CRUISE"],
                         up_speed=p["MPC_Z_VEL_MAX_UP"], down_speed=p["MPC_Z_VEL_MAX_DN"],
                         xy_vel_max=p["MPC_XY_VEL_MAX"], up_vel_max=p["MPC_Z_VEL_MAX_UP"],
                         down_vel_max=p["MPC_Z_VEL_MAX_DN"], xy_accel=p["MPC_ACC_HOR"],
                         z_accel=min(p["MPC_ACC_UP_MAX"], p["MPC_ACC_DOWN_MAX"]))

    def _rate_max(self):
        p = self.params
        return tuple(math.radians(p[n]) for n in ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX"))

    def _att_gains(self):
        p = self.params
        return (p["MC_ROLL_P"], p["MC_PITCH_P"], p["MC_YAW_P"])

    def _configure_battery(self) -> None:
        p, b = self.params, self.battery
        b.n_cells = int(p["BAT1_N_CELLS"])
        b.capacity_mah = float(p["BAT1_CAPACITY"])
        b.v_charged, b.v_empty = float(p["BAT1_V_CHARGED"]), float(p["BAT1_V_EMPTY"])
        b.r_internal = max(0.0, float(p["BAT1_R_INTERNAL"]))

    def _param_changed(self, name: str, value) -> None:
        if name in RATE_LOOP_PARAMS:
            apply_rate_loop(self.vehicle, self.params)
        if name in _NAV_PARAMS:
            self.nav.configure(self._nav_config())
            v = self.vctl
            v.thrust_model = self.nav.thrust_model
            v.pos_p, v.vel_p, v.vel_i = self.params["MPC_Z_P"], self.params["MPC_Z_VEL_P_ACC"], \
                self.params["MPC_Z_VEL_I_ACC"]
            v.thr_min = self.params["MPC_THR_MIN"]
        if name.startswith("BAT1_"):
            self._configure_battery()

    @property
    def manual_control(self) -> bool:
        return self.manual_control_connected and int(self.params["COM_RC_IN_MODE"]) != 4

    # =============================================================================================
    # state
    # =============================================================================================
    @property
    def nav_state(self) -> str:
        if self.terminated:
            return "TERMINATION"
        if self.failsafe is not None and self.failsafe.get("mode"):
            return self.failsafe["mode"]
        return self.user_mode

    @property
    def custom_mode(self) -> int:
        main, sub = MODES[self.nav_state]
        return (main << 16) | (sub << 24)

    def _low_thrust(self) -> float:
        p = self.params
        return p["MPC_THR_MIN"] + 0.3 * (p["MPC_THR_HOVER"] - p["MPC_THR_MIN"])

    @property
    def landed(self) -> bool:
        return self.ld.landed if self.armed else self.vehicle.on_ground

    def landed_state(self) -> int:
        if self.landed:
            return mav.MAV_LANDED_STATE_ON_GROUND
        mode = self.nav_state
        if self.armed and mode == "AUTO_TAKEOFF":
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.armed and (mode == "AUTO_LAND" or (mode == "AUTO_RTL" and self._rtl_phase == "land")):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def heartbeat(self, now: float):
        mode = self.nav_state
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if mode in ("MANUAL", "ALTCTL", "POSCTL", "STAB"):
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif mode == "ACRO":
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif mode in AUTO_MODES:
            base |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED | \
                mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        elif mode == "OFFBOARD" and self._ob_sp is not None and self._ob_sp["kind"] != "rates":
            base |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED  # attitude (or position) control enabled
        if self.terminated:
            status = mav.MAV_STATE_FLIGHT_TERMINATION
        elif self.armed:
            status = mav.MAV_STATE_CRITICAL if self.failsafe is not None else mav.MAV_STATE_ACTIVE
        else:
            status = mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(int(self.params["MAV_TYPE"]), mav.MAV_AUTOPILOT_PX4, base,
                                             self.custom_mode, status, 3)

    def default_streams(self, profile: str | None = None) -> dict[int, float]:
        """PX4's default rates on an onboard link (profile "onboard") or a GCS link ("normal")."""
        prof = self.profile if profile is None else profile
        return dict(ONBOARD_STREAMS if prof == "onboard" else NORMAL_STREAMS)

    def sensors_health(self):
        present = SENSORS | PREARM
        health = SENSORS | (PREARM if self._arm_check(None) is None else 0)
        return present, present, health

    # =============================================================================================
    # offboard signal
    # =============================================================================================
    def _ob_refresh(self, now: float) -> None:
        if self._ob_last is None or now - self._ob_last > 0.5:  # a gap means < 2 Hz: the stream restarts
            self._ob_start = now
        self._ob_last = now

    def offboard_signal_present(self, now: float) -> bool:
        return self._ob_last is not None and now - self._ob_last < float(self.params["COM_OF_LOSS_T"])

    def offboard_signal_established(self, now: float) -> bool:
        """What PX4 v1.15's offboard check asks for a switch to Offboard (offboardCheck.cpp): a setpoint younger
        than COM_OF_LOSS_T -- one is enough, no 1 s stream (measured on the real SIH, protocol.md section 5)."""
        return self.offboard_signal_present(now)

    # =============================================================================================
    # messages
    # =============================================================================================
    def handle(self, msg, now: float, source: Source) -> Outcome:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            return self._handle_command(Cmd.from_msg(msg), now, source)
        if kind == "SET_ATTITUDE_TARGET":
            return self._handle_attitude_target(msg, now)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return self._handle_position_target(msg, now)
        if kind == "SET_MODE":
            if int(msg.target_system) != self.sysid:
                return Outcome(rejected=f"SET_MODE for system {msg.target_system}")
            cm = int(msg.custom_mode)
            cmd = Cmd(CMD_DO_SET_MODE, [0.0, float(msg.base_mode), float((cm >> 16) & 0xFF),
                                        float((cm >> 24) & 0xFF), 0.0, 0.0, 0.0, 0.0], self.sysid, self.compid)
            return self._handle_command(cmd, now, source)
        if kind == "SET_ACTUATOR_CONTROL_TARGET":
            return Outcome(rejected="SET_ACTUATOR_CONTROL_TARGET ignored (removed in PX4 v1.14)")
        out = self.params.handle(msg, source, self.sysid, self.compid, self._statustext_reply)
        if out is not None:
            return out
        out = self._common_message(msg, now, source)
        if out is not None:
            return out
        return Outcome(rejected=f"{kind} not handled by the PX4 personality")

    # -- setpoints ------------------------------------------------------------------------------------
    def _setpoint_target_ok(self, msg) -> str | None:
        if int(self.params["MAV_FWDEXTSP"]) == 0:
            return "MAV_FWDEXTSP = 0: external setpoints not forwarded"
        if int(msg.target_system) not in (0, self.sysid) or int(msg.target_component) not in (0, self.compid):
            return f"setpoint for {msg.target_system}/{msg.target_component}, not us"
        return None

    def _thrust_scalar(self, thrust: float, ignore: bool) -> float:
        """fill_thrust(): multicopter collective = thrust; THROTTLE_IGNORE or a non-multicopter MAV_TYPE: 0."""
        if ignore or int(self.params["MAV_TYPE"]) not in MULTICOPTER_TYPES:
            return 0.0
        return float(thrust)

    def _handle_attitude_target(self, msg, now: float) -> Outcome:
        why = self._setpoint_target_ok(msg)
        if why:
            return Outcome(rejected=why)
        mask = int(msg.type_mask)
        attitude = not (mask & 128)
        body_rates = not (mask & 1) and not (mask & 2)
        if not (attitude or body_rates):
            return Outcome(rejected=f"SET_ATTITUDE_TARGET type_mask {mask}: neither attitude nor roll+pitch rates")
        ignore_thrust = bool(mask & 64)
        thrust_body = getattr(msg, "thrust_body", None)
        use_thrust_body = attitude and bool(mask & 32) and thrust_body is not None
        # NaN / inf in a used field: refuse the whole message (the vehicle is not touched)
        if not ignore_thrust and not use_thrust_body and not finite(float(msg.thrust)):
            return Outcome(rejected="SET_ATTITUDE_TARGET: non-finite thrust")
        if use_thrust_body and not finite(*(float(x) for x in thrust_body)):
            return Outcome(rejected="SET_ATTITUDE_TARGET: non-finite thrust_body")
        if attitude:
            try:
                q = from_mavlink_quat(msg.q)
            except ValueError:
                return Outcome(rejected=f"SET_ATTITUDE_TARGET: invalid quaternion {list(msg.q)}")
            thrust = (-float(thrust_body[2]) if use_thrust_body and not ignore_thrust
                      else self._thrust_scalar(float(msg.thrust), ignore_thrust))
            sp = {"kind": "attitude", "q": q, "thrust": thrust, "mask": mask}
        else:
            r, p, y = float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate)
            if not finite(r, p) or (not (mask & 4) and not finite(y)):
                return Outcome(rejected="SET_ATTITUDE_TARGET: non-finite body rate")
            rates = np.array([r, p, float("nan") if mask & 4 else y])
            sp = {"kind": "rates", "rates": rates, "thrust": self._thrust_scalar(float(msg.thrust), ignore_thrust),
                  "mask": mask}
        self._ob_refresh(now)
        self._ob_sp = sp
        self._ob_new = True
        return Outcome()

    def _handle_position_target(self, msg, now: float) -> Outcome:
        why = self._setpoint_target_ok(msg)
        if why:
            return Outcome(rejected=why)
        if int(msg.coordinate_frame) != mav.MAV_FRAME_LOCAL_NED:
            return Outcome(rejected=f"SET_POSITION_TARGET_LOCAL_NED: frame {msg.coordinate_frame} not emulated "
                                    "(LOCAL_NED only)")
        mask = int(msg.type_mask)
        pos = [float(msg.x), float(msg.y), float(msg.z)]
        vel = [float(msg.vx), float(msg.vy), float(msg.vz)]
        pos_used = [not (mask & b) for b in (1, 2, 4)]
        vel_used = [not (mask & b) for b in (8, 16, 32)]
        acc_used = any(not (mask & b) for b in (64, 128, 256))
        acc = [float(msg.afx), float(msg.afy), float(msg.afz)]
        if not (any(pos_used) or any(vel_used) or acc_used):
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED: no position, velocity or acceleration")
        if acc_used and mask & 512:
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED: force setpoints (bit 512) not supported")
        used = [x for x, u in zip(pos, pos_used) if u] + [x for x, u in zip(vel, vel_used) if u] + \
            ([x for x in acc] if acc_used and not (any(pos_used) or any(vel_used)) else [])
        yaw = None if mask & 1024 else float(msg.yaw)
        yaw_rate = None if mask & 2048 else float(msg.yaw_rate)
        extra = [v for v in (yaw, yaw_rate) if v is not None]
        if not finite(*used, *extra):
            return Outcome(rejected="SET_POSITION_TARGET_LOCAL_NED: non-finite field")
        s = self._estimate(now)
        if any(pos_used):
            p = np.array([x if u else float(s.p[i]) for i, (x, u) in enumerate(zip(pos, pos_used))])
            sp = {"kind": "position", "p": p, "yaw": yaw, "yaw_rate": yaw_rate, "mask": mask}
        elif not any(vel_used):  # acceleration only (PX4 control_mode: acceleration, mc_pos_control feed-forward)
            sp = {"kind": "acceleration", "a": np.array(acc), "yaw": yaw, "yaw_rate": yaw_rate, "mask": mask}
        else:
            v = np.array([x if u else 0.0 for x, u in zip(vel, vel_used)])
            sp = {"kind": "velocity", "v": v, "yaw": yaw, "yaw_rate": yaw_rate, "mask": mask}
        self._ob_refresh(now)
        self._ob_sp = sp
        self._ob_new = True
        return Outcome()

    # -- commands -------------------------------------------------------------------------------------
    def _handle_command(self, cmd: Cmd, now: float, source: Source) -> Outcome:
        if source.sysid == self.sysid and source.compid == self.compid:
            return Outcome(rejected="ignoring command with our own SYS/COMP id")
        if cmd.command in (CMD_REQUEST_AUTOPILOT_CAPABILITIES, CMD_REQUEST_PROTOCOL_VERSION):
            target_ok = cmd.target_system in (0, self.sysid)
        else:
            target_ok = cmd.target_system == self.sysid and cmd.target_component in (0, self.compid)
        if not target_ok:
            return Outcome(rejected=f"command {cmd.command} for {cmd.target_system}/{cmd.target_component}, "
                                    "not us (no ACK)")
        out = Outcome()
        handler = {
            CMD_ARM_DISARM: self._cmd_arm, CMD_DO_SET_MODE: self._cmd_set_mode, CMD_NAV_TAKEOFF: self._cmd_takeoff,
            CMD_NAV_LAND: self._cmd_land, CMD_NAV_RTL: self._cmd_rtl, CMD_DO_REPOSITION: self._cmd_reposition,
            CMD_SET_MESSAGE_INTERVAL: self._cmd_set_interval, CMD_GET_MESSAGE_INTERVAL: self._cmd_get_interval,
            CMD_REQUEST_MESSAGE: self._cmd_request_message,
            CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda c, n, s, o: self._send_once(AUTOPILOT_VERSION, n, s, o),
            CMD_REQUEST_PROTOCOL_VERSION: lambda c, n, s, o: self._send_once(PROTOCOL_VERSION, n, s, o),
            CMD_GET_HOME_POSITION: lambda c, n, s, o: self._send_once(HOME_POSITION, n, s, o),
        }.get(cmd.command)
        if handler is None:
            result = UNSUPPORTED
            out.rejected = f"command {cmd.command} not supported"
        else:
            result = handler(cmd, now, source, out)
            if result != ACCEPTED and out.rejected is None:
                out.rejected = f"command {cmd.command} refused (MAV_RESULT {result})"
        out.replies.append(Reply(command_ack(cmd.command, result, source), source.link))
        return out

    def _send_once(self, msg_id: int, now: float, source: Source, out: Outcome) -> int:
        out.replies.append(Reply(self.telemetry(msg_id, now), source.link))
        return ACCEPTED

    def _cmd_set_interval(self, cmd, now, source, out):
        result, intervals, why = self.intervals.set_interval(cmd, source, px4_strict=True)
        out.intervals.extend(intervals)
        if why:
            out.rejected = why
        return result

    def _cmd_get_interval(self, cmd, now, source, out):
        result, replies = self.intervals.get_interval(cmd, source)
        out.replies.extend(replies)
        return result

    def _cmd_request_message(self, cmd, now, source, out):
        result, replies = self.intervals.request_message(cmd, now, source)
        out.replies.extend(replies)
        if result != ACCEPTED:
            out.rejected = f"REQUEST_MESSAGE {cmd.p[1]}: not available"
        return result

    # arm / disarm (protocol.md section 5)
    def _arm_check(self, now) -> str | None:
        """None if arming is possible now, else PX4-style refusal text."""
        mode = self.nav_state
        if self.terminated:
            return "Arming denied: flight termination active"
        if mode in NO_ARM_MODES:
            return f"Arming denied: not possible in {MODE_NAMES[mode]} mode"
        if mode == "OFFBOARD" and not (now is None or self.offboard_signal_present(now)):
            return "Arming denied: no offboard signal"
        if not self.vehicle.on_ground:
            return "Arming denied: vehicle not landed"
        if now is not None and not self.position_valid(now):
            # COM_ARM_WO_GPS 0: no arming before the GPS fusion (the real SIH ACKs TEMPORARILY_REJECTED and sent
            # no STATUSTEXT on the offboard link; the text is the mock's)
            return "Arming denied: no valid position estimate yet (GPS not fused)"
        if tilt_deg(self._estimate().q) > 45.0:
            return "Arming denied: vehicle not level"
        return None

    def _cmd_arm(self, cmd, now, source, out):
        p1 = cmd.p[1]
        if not math.isfinite(p1):
            out.rejected = "ARM_DISARM: non-finite param1"
            return DENIED
        forced = math.isfinite(cmd.p[2]) and lround(cmd.p[2]) == FORCE_MAGIC
        action = lround(p1)
        if action == 1:
            if self.armed:
                return ACCEPTED
            why = self._arm_check(now)  # over MAVLink the checks always run (21196 does not skip them)
            if why:
                self._say(out, CRITICAL, why, now)
                out.rejected = why
                return TEMPORARILY_REJECTED
            self._arm(now)
            self._say(out, INFO, "Armed by external command", now)
            return ACCEPTED
        if action == 0:
            if not self.armed:
                return ACCEPTED
            if not forced and not self.landed:
                self._say(out, CRITICAL, "Disarming denied: not landed", now)
                out.rejected = "disarm refused in the air (not forced)"
                return TEMPORARILY_REJECTED
            self._disarm(now)
            self._say(out, INFO, "Disarmed by external command", now)
            return ACCEPTED
        self._say(out, CRITICAL, f"Unsupported ARM_DISARM param: {p1:.3f}", now)
        return UNSUPPORTED

    def _arm(self, now: float) -> None:
        self._set_armed(now, True)
        s = self._estimate(now)
        self.home = self._ground_below(s.p) if self.vehicle.on_ground else s.p.copy()
        self.home_q = level_quat(yaw_of(s.q))
        self.nav.reset(s)
        self._reenter = True

    def _disarm(self, now: float) -> None:
        self._set_armed(now, False)
        self.failsafe = None
        if not self.terminated:
            self.user_mode = self._mode_after_disarm
        self._reenter = True

    # mode changes (protocol.md section 5, DO_SET_MODE)
    def _mode_can_run(self, mode: str, now: float) -> bool:
        if mode == "OFFBOARD":
            # PX4 v1.15 (measured): disarmed, the switch is ACCEPTED without a signal (the user's intention;
            # arming is then refused); armed, it needs a setpoint younger than COM_OF_LOSS_T
            return not self.armed or self.offboard_signal_established(now)
        if mode in _UNRUNNABLE:
            return False
        if mode in MANUAL_MODES:
            return self.manual_control
        return True

    def _cmd_set_mode(self, cmd, now, source, out):
        p = cmd.p
        if not finite(p[1], p[2]):
            out.rejected = "DO_SET_MODE: non-finite base or main mode"
            return DENIED
        base = int(p[1]) & 0xFF
        main = int(p[2]) & 0xFF  # a C cast to uint8: the packed word 0x00060000 becomes 0
        sub = (int(p[3]) & 0xFF) if finite(p[3]) else 0
        desired = None
        if base & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            if main == 4:
                desired = _AUTO_SUB.get(sub)
                if desired is None:
                    self._say(out, CRITICAL, "Unsupported auto mode", now)
                    return TEMPORARILY_REJECTED
            elif main == 3 and sub == 1:
                desired = "ORBIT"
            else:
                desired = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 5: "ACRO", 6: "OFFBOARD", 7: "STAB"}.get(main)
        else:  # legacy base-mode flags
            if base & mav.MAV_MODE_FLAG_AUTO_ENABLED:
                desired = "AUTO_MISSION"
            elif base & mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED:
                if base & mav.MAV_MODE_FLAG_GUIDED_ENABLED:
                    desired = "POSCTL"
                elif base & mav.MAV_MODE_FLAG_STABILIZE_ENABLED:
                    desired = "STAB"
                else:
                    desired = "MANUAL"
        if desired is None:
            return ACCEPTED  # no mode matched: nothing changes, ACCEPTED (protocol.md section 5)
        if desired != "AUTO_LAND" and not self._mode_can_run(desired, now):  # AUTO_LAND is always allowed
            text = f"Switching to {MODE_NAMES[desired]} is currently not possible"
            self._say(out, CRITICAL, text, now)
            out.rejected = text
            return TEMPORARILY_REJECTED
        self._set_user_mode(desired, now)
        return ACCEPTED

    def _set_user_mode(self, mode: str, now: float) -> None:
        before = self.nav_state
        if mode == "AUTO_TAKEOFF" and self.user_mode != "AUTO_TAKEOFF":
            self._takeoff_alt = float(self.params["MIS_TAKEOFF_ALT"])
        self.user_mode = mode
        if mode not in NO_ARM_MODES:
            self._mode_after_disarm = mode
        if not self.terminated:
            self.failsafe = None
        if self.nav_state != before:
            self._reenter = True

    def _cmd_takeoff(self, cmd, now, source, out):
        alt_amsl = cmd.p[7]
        if math.isinf(alt_amsl):
            out.rejected = "NAV_TAKEOFF: infinite altitude"
            return DENIED
        minimum = float(self.params["MIS_TAKEOFF_ALT"])
        rel = minimum
        if math.isfinite(alt_amsl):
            rel = alt_amsl - self.geo.alt(self.home)
            if rel < minimum:
                self._say(out, INFO, f"Using minimum takeoff altitude: {minimum:.2f} m", now)
                rel = minimum
        self._set_user_mode("AUTO_TAKEOFF", now)
        self._takeoff_alt = rel
        self._reenter = True
        return ACCEPTED

    def _cmd_reposition(self, cmd, now, source, out):
        """DO_REPOSITION: PX4 Commander switches to Hold (flag MAV_DO_REPOSITION_FLAGS_CHANGE_MODE) only when
        armed -- disarmed with the flag it is TEMPORARILY_REJECTED -- and the navigator flies Hold to the
        target (lat/lon/alt, NaN = keep).  Without the flag: ACCEPTED, the target is used if in Hold."""
        change = math.isfinite(cmd.p[2]) and (int(cmd.p[2]) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        if change and not self.armed:
            out.rejected = "DO_REPOSITION: not armed"
            return TEMPORARILY_REJECTED
        s = self._estimate(now)
        tgt = self.reposition_target(cmd, s)
        if change and self.nav_state != "AUTO_LOITER":
            self._set_user_mode("AUTO_LOITER", now)
        if self.nav_state == "AUTO_LOITER" and self.armed:
            self._reposition = tgt
            self._reenter = True
        return ACCEPTED

    def _cmd_land(self, cmd, now, source, out):
        self._set_user_mode("AUTO_LAND", now)
        return ACCEPTED

    def _cmd_rtl(self, cmd, now, source, out):
        self._set_user_mode("AUTO_RTL", now)
        return ACCEPTED

    # =============================================================================================
    # the step
    # =============================================================================================
    def step(self, now: float) -> Outcome:
        out = Outcome()
        dt = 0.0 if self._last_step is None else max(0.0, now - self._last_step)
        self._last_step = now
        self._track_step_rate(dt)
        s = self._estimate(now)
        self.battery.update(dt, self.vehicle.motor_thrust_n)
        landed = self._update_land_detector(now, s, self._low_thrust(), 0.9 * self.params["MPC_THR_HOVER"])
        self._check_offboard_loss(now, out)
        if self.armed and landed and not self.terminated:
            if self._has_flown:
                t_land = float(self.params["COM_DISARM_LAND"])
                if t_land > 0 and now - self._landed_since >= t_land - 1e-9:
                    self._disarm(now)
                    self._say(out, INFO, "Disarmed by landing", now)
            else:
                t_pre = float(self.params["COM_DISARM_PRFLT"])
                if t_pre > 0 and now - self._armed_at >= t_pre - 1e-9:
                    self._disarm(now)
                    self._say(out, INFO, "Disarmed by auto preflight disarming", now)
        if self.terminated and self.armed and landed and now - (self._landed_since or now) >= 1.0:
            self._disarm(now)
        self._control(now, s)
        return out

    def _check_offboard_loss(self, now: float, out: Outcome) -> None:
        if not self.armed or self.terminated or self.user_mode != "OFFBOARD":
            return
        lost = not self.offboard_signal_present(now)
        if lost and self.failsafe is None:
            action = int(self.params["COM_OBL_RC_ACT"])
            mode = OFFBOARD_LOSS.get(action, "POSCTL")
            if mode in ("POSCTL", "ALTCTL", "STAB") and not self.manual_control:
                mode = "AUTO_LOITER"  # the manual fallbacks cannot run without manual control
            label = {"DISARM": "Disarm", "TERMINATION": "Terminate"}.get(mode, MODE_NAMES.get(mode, mode))
            self._say(out, CRITICAL, f"Failsafe: offboard control lost -> {label}", now)
            if mode == "DISARM":
                self._disarm(now)
            elif mode == "TERMINATION":
                self.terminated = True
                self.failsafe = {"cause": "offboard", "mode": None}
                self._motors_off()
            else:
                self.failsafe = {"cause": "offboard", "mode": mode}
                self._reenter = True
        elif (not lost and self.failsafe is not None and self.failsafe.get("cause") == "offboard"
              and self.offboard_signal_established(now)):
            self.failsafe = None  # the condition cleared: back to the user's mode (Offboard)
            self._reenter = True
            self._say(out, INFO, "Offboard control regained", now)

    def _enter(self, mode: str, now: float, s) -> None:
        nav = self.nav
        if mode in ("POSCTL", "AUTO_LOITER"):
            nav.hold(s)
            if mode == "AUTO_LOITER" and self._reposition is not None:
                nav.goto(self._reposition, xy_speed=float(self.params["MPC_XY_CRUISE"]))
                self._reposition = None
        elif mode in ("ALTCTL", "MANUAL", "STAB"):
            self._level_yaw = yaw_of(s.q)
            self.vctl.reset(s)
        elif mode == "AUTO_TAKEOFF":
            z_t = self.home[2] - self._takeoff_alt
            if self.landed:
                nav.takeoff(s, z_t, float(self.params["MPC_TKO_SPEED"]))
            else:
                nav.hold(s)
                nav.goto([s.p[0], s.p[1], min(z_t, s.p[2])], up_speed=float(self.params["MPC_TKO_SPEED"]))
        elif mode == "AUTO_LAND":
            nav.hold(s)
            nav.land(s, float(self.params["MPC_LAND_SPEED"]))
        elif mode == "AUTO_RTL":
            nav.hold(s)
            self._rtl_phase = "climb"
            z_ret = min(s.p[2], self.home[2] - float(self.params["RTL_RETURN_ALT"]))
            nav.goto([s.p[0], s.p[1], z_ret])
        elif mode == "OFFBOARD":
            self._ob_new = self._ob_sp is not None
            if self._ob_sp is not None and self._ob_sp["kind"] in ("position", "velocity"):
                nav.hold(s)

    def _control(self, now: float, s) -> None:
        if not self.armed or self.terminated:
            self._motors_off()
            self._active = None
            return
        mode = self.nav_state
        if mode != self._active or self._reenter:
            self._enter(mode, now, s)
            self._active = mode
            self._reenter = False
        if mode == "OFFBOARD":
            self._fly_offboard(now, s)
            return
        if not self._nav_due(now, self.nav):
            return
        on_ground_idle = self.landed and mode != "AUTO_TAKEOFF"
        if on_ground_idle:
            self._idle()
            self.nav.reset(s)
            return
        if mode in ("POSCTL", "AUTO_LOITER"):
            self._fly_nav(now, s, self.nav)
        elif mode == "ALTCTL":
            q_sp = level_quat(self._level_yaw)
            rates = attitude_rates(s.q, q_sp, self._att_gains(), self._rate_max())
            self._command(rates, self.vctl.update(0.0, s, self.nav.dt), q_sp, 0)
        elif mode in ("MANUAL", "STAB"):
            q_sp = level_quat(self._level_yaw)
            rates = attitude_rates(s.q, q_sp, self._att_gains(), self._rate_max())
            self._command(rates, float(self.params["MPC_THR_HOVER"]), q_sp, 0)
        elif mode == "ACRO":
            self._command(np.zeros(3), float(self.params["MPC_THR_HOVER"]), None, 128)
        elif mode == "AUTO_TAKEOFF":
            self._fly_nav(now, s, self.nav)
            if self.nav.goal_reached(s, 0.3):
                self.user_mode = "AUTO_LOITER"  # PX4: take-off complete, continue in Hold
                self._mode_after_disarm = "AUTO_LOITER"  # the navigator's switch is a user-intention change
                self._reenter = True
        elif mode == "AUTO_LAND":
            self._fly_nav(now, s, self.nav)
        elif mode == "AUTO_RTL":
            self._rtl_tick(s)
            self._fly_nav(now, s, self.nav)

    def _rtl_tick(self, s) -> None:
        nav, p = self.nav, self.params
        if self._rtl_phase == "climb" and nav.goal_reached(s, 0.5):
            self._rtl_phase = "return"
            nav.goto([self.home[0], self.home[1], nav.goal[2]], xy_speed=float(p["MPC_XY_CRUISE"]))
        elif self._rtl_phase == "return" and nav.goal_reached(s, 0.5):
            self._rtl_phase = "descend"
            z_d = max(nav.goal[2], self.home[2] - float(p["RTL_DESCEND_ALT"]))
            nav.goto([self.home[0], self.home[1], z_d])
        elif self._rtl_phase == "descend" and nav.goal_reached(s, 0.5):
            self._rtl_phase = "land"
            nav.land(s, float(p["MPC_LAND_SPEED"]), xy=self.home[:2])

    def _fly_offboard(self, now: float, s) -> None:
        sp = self._ob_sp
        if sp is None:
            return
        kind = sp["kind"]
        if kind == "rates":
            if self._ob_new:  # PX4 publishes each setpoint once; NaN yaw = the rate at that moment
                self._command(sp["rates"], sp["thrust"], None, sp["mask"])
                self._ob_new = False
            return
        if not self._nav_due(now, self.nav):
            return
        if kind == "attitude":
            rates = attitude_rates(s.q, sp["q"], self._att_gains(), self._rate_max())
            self._command(rates, sp["thrust"], sp["q"], sp["mask"])
            self._ob_new = False
            return
        if kind == "acceleration":
            if sp["yaw"] is not None:
                self._level_yaw = float(sp["yaw"])
            elif sp["yaw_rate"] is not None:
                self._level_yaw = math.remainder(self._level_yaw + float(sp["yaw_rate"]) * self.nav.dt, 2 * math.pi)
            rates, thrust, q_sp = self.nav.ctl.acceleration(s, sp["a"], self._level_yaw,
                                                            float(sp["yaw_rate"] or 0.0))
            self._command(rates, thrust, q_sp, 128)
            self._ob_new = False
            return
        if self._ob_new:
            if kind == "position":
                self.nav.goto(sp["p"], xy_speed=float(self.params["MPC_XY_VEL_MAX"]), yaw=sp["yaw"])
                if sp["yaw"] is None and sp["yaw_rate"] is not None:
                    self.nav.set_yaw(None, sp["yaw_rate"])
            else:
                self.nav.set_velocity(s, sp["v"], sp["yaw"], sp["yaw_rate"])
            self._ob_new = False
        self._fly_nav(now, s, self.nav)


__all__ = ["PX4Autopilot", "MODES", "ONBOARD_STREAMS", "NORMAL_STREAMS", "PX4_HOME"]
