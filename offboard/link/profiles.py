"""Autopilot profiles: what PX4 and ArduPilot call their modes, how to ask for one and how to read it back.

Only knowledge of the autopilots lives here (numbers from /work/shared/reference/protocol.md sections 3-5);
the flight sequence that uses it is :mod:`offboard.runtime.sequence`.

* PX4: HEARTBEAT.custom_mode = main << 16 | sub << 24; DO_SET_MODE takes param1 = 1 (custom mode enabled),
  param2 = main, param3 = sub (never the packed word).  We fly in OFFBOARD and hand back to AUTO.LAND or
  AUTO.LOITER.  The setpoint stream must run (> 2 Hz) for more than a second before OFFBOARD is accepted.
* ArduPilot Copter: custom_mode is the plain mode number; we fly in GUIDED (4) or GUIDED_NOGPS (20) and hand
  back to LAND (9) or LOITER (5).  SET_ATTITUDE_TARGET thrust is a climb rate unless GUID_OPTIONS bit 3 is set.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink2

MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511

ODOMETRY = mavlink2.MAVLINK_MSG_ID_ODOMETRY
ATTITUDE = mavlink2.MAVLINK_MSG_ID_ATTITUDE
ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
EXTENDED_SYS_STATE = mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
#: every message the mock (and a lockstep simulator) treats as "state"
STATE_MESSAGES = (ODOMETRY, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED)

GUID_OPTIONS_THRUST_AS_THRUST = 8  # ArduPilot GUID_OPTIONS bit 3


@dataclass(frozen=True)
class AutopilotProfile:
    """What the flight sequence needs to know about one autopilot family.

    modes: name -> DO_SET_MODE (param1, param2, param3); control_modes: the modes in which our setpoints fly
    the vehicle; handback: what "land" and "hold" mean here; state_streams: the state messages to request at
    the control rate (the StateAssembler takes ODOMETRY or ATTITUDE_QUATERNION + LOCAL_POSITION_NED);
    prestream_s: how long to stream setpoints before asking for the control mode.
    """

    name: str
    autopilot_id: int
    modes: dict
    control_mode: str
    control_modes: tuple
    handback: dict
    state_streams: tuple
    other_state_streams: tuple
    prestream_s: float
    thrust_param: str | None = None  # a parameter that must be checked before flying (ArduPilot: GUID_OPTIONS)
    mode_numbers: dict = field(default_factory=dict)

    def set_mode_params(self, mode: str) -> tuple[float, float, float]:
        try:
            return self.modes[mode]
        except KeyError:
            raise ValueError(f"{self.name}: unknown mode {mode!r} (known: {', '.join(self.modes)})") from None

    def mode_name(self, custom_mode: int, base_mode: int = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) -> str:
        raise NotImplementedError

    def in_control(self, mode: str) -> bool:
        """Whether our setpoints fly the vehicle in `mode`."""
        return mode in self.control_modes


class Px4Profile(AutopilotProfile):
    def mode_name(self, custom_mode: int, base_mode: int = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) -> str:
        if not base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return f"base_mode {base_mode:#x}"
        main = (int(custom_mode) >> 16) & 0xFF
        sub = (int(custom_mode) >> 24) & 0xFF
        for name, (_, m, s) in self.modes.items():
            if (m, s) == (main, sub):
                return name
        if main == 4:
            return f"AUTO.{sub}"
        return f"main {main} sub {sub}"


class ArduPilotProfile(AutopilotProfile):
    def mode_name(self, custom_mode: int, base_mode: int = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) -> str:
        return self.mode_numbers.get(int(custom_mode), f"mode {int(custom_mode)}")


_PX4_MAIN_SUB = {
    "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "AUTO.MISSION": (4, 4), "AUTO.TAKEOFF": (4, 2),
    "AUTO.LOITER": (4, 3), "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6), "AUTO.READY": (4, 1), "ACRO": (5, 0),
    "OFFBOARD": (6, 0), "STABILIZED": (7, 0),
}

PX4 = Px4Profile(
    name="px4", autopilot_id=MAV_AUTOPILOT_PX4,
    modes={k: (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(m), float(s)) for k, (m, s) in _PX4_MAIN_SUB.items()},
    control_mode="OFFBOARD", control_modes=("OFFBOARD",),
    handback={"land": "AUTO.LAND", "hold": "AUTO.LOITER"},
    state_streams=(ODOMETRY,), other_state_streams=(ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED),
    prestream_s=1.2,  # PX4: "> 2 Hz for more than a second" before OFFBOARD is accepted
)

_COPTER_MODES = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL", 7: "CIRCLE",
    9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW",
    19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
    25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE",
}

ARDUPILOT = ArduPilotProfile(
    name="ardupilot", autopilot_id=MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={name: (float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(n), 0.0) for n, name in _COPTER_MODES.items()},
    control_mode="GUIDED", control_modes=("GUIDED", "GUIDED_NOGPS"),
    handback={"land": "LAND", "hold": "LOITER"},
    state_streams=(ATTITUDE_QUATERNION, LOCAL_POSITION_NED), other_state_streams=(ATTITUDE, ODOMETRY),
    prestream_s=0.5,  # GUIDED needs no proof of life; a short stream makes the first setpoint a known one
    thrust_param="GUID_OPTIONS",
    mode_numbers=dict(_COPTER_MODES),
)

PROFILES = {"px4": PX4, "ardupilot": ARDUPILOT}


def profile_for_autopilot(autopilot_id: int) -> AutopilotProfile | None:
    """The profile for HEARTBEAT.autopilot (12 PX4, 3 ArduPilot), None for anything else."""
    for p in PROFILES.values():
        if p.autopilot_id == int(autopilot_id):
            return p
    return None


__all__ = ["AutopilotProfile", "PX4", "ARDUPILOT", "PROFILES", "profile_for_autopilot", "STATE_MESSAGES",
           "GUID_OPTIONS_THRUST_AS_THRUST", "MAV_CMD_DO_SET_MODE", "MAV_CMD_COMPONENT_ARM_DISARM",
           "MAV_CMD_SET_MESSAGE_INTERVAL", "MAV_MODE_FLAG_SAFETY_ARMED"]
