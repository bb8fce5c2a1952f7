"""Parameter tables of the two personalities and the MAVLink parameter protocol over them.

A :class:`ParamTable` holds named, typed parameters (PX4 / ArduPilot names, ``MAV_PARAM_TYPE`` types, defaults,
ranges and a note saying what in the mock reads each one) and answers PARAM_REQUEST_LIST, PARAM_REQUEST_READ
and PARAM_SET.  Values a personality derives from the airframe (MPC_THR_HOVER from ``vehicle.hover_throttle()``,
THR_MDL_FAC and the MC_*RATE_* gains from the vehicle's emulated rate loop) are read from the vehicle when the
table is built; ``overrides`` (the CLI's ``--param NAME=VALUE``) then replace defaults, checked like a set.

Wire encoding of integer parameters (mavlink.io "Parameter Protocol", section "Parameter Encoding"):

* PX4 (``encoding="bytewise"``): the int32's bytes are copied into the float field (PX4
  ``mavlink_parameters.cpp`` memcpy's ``param_get`` into ``param_value``); AUTOPILOT_VERSION advertises
  MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE.  MAVSDK and QGC decode PX4 parameters this way.
* ArduPilot (``encoding="c_cast"``): the value is converted to float; capability PARAM_ENCODE_C_CAST.

PARAM_SET handling -- what the mock does and why (PX4 ``MavlinkParametersManager::handle_message``, 2021+):

* target_system must be ours (PX4: no broadcast 0; ArduPilot: 0 accepted), target_component ours or 0;
* unknown name: no answer at all (PX4 only prints "unknown param" on its console; ArduPilot ignores it);
* PX4 only: ``param_type`` must match the parameter's type (INT32 <-> INT32, REAL32 <-> REAL32), otherwise
  no answer (PX4 prints "invalid param"); ArduPilot ignores the sent type and converts;
* NaN / inf, a non-integral value for an integer parameter, or a value outside the documented range: the
  value is NOT stored, the current value is re-sent in PARAM_VALUE and a STATUSTEXT (WARNING) says why.
  This is a mock choice: PX4's ``param_set`` stores out-of-range values unchecked (QGC enforces the
  metadata ranges); the mock refuses them because they feed the emulated rate loop and navigator directly,
  and answers with the unchanged value as the parameter protocol recommends for a failed write (the sender
  sees its write did not take);
* accepted: the value is stored, ``on_change(name, value)`` is called, and the new value is broadcast in
  PARAM_VALUE (the protocol's "acknowledge by broadcasting PARAM_VALUE").

PARAM_REQUEST_LIST answers with every PARAM_VALUE at once (index 0..count-1, on the requesting link; PX4
sends them in bursts of up to 20 per cycle on UDP -- the order and the count are the same).  PX4's extra
``_HASH_CHECK`` pseudo-parameter (param cache of QGC) is not sent, and a PARAM_SET of ``_HASH_CHECK`` is
ignored.  PARAM_REQUEST_READ: ``param_index >= 0`` reads by index (the name is ignored), -1 by name.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mav

from sitl_mock.autopilot.base import Outcome, Reply, Source

INT8 = mav.MAV_PARAM_TYPE_INT8  # 2
INT16 = mav.MAV_PARAM_TYPE_INT16  # 4
INT32 = mav.MAV_PARAM_TYPE_INT32  # 6
REAL32 = mav.MAV_PARAM_TYPE_REAL32  # 9
_INT_TYPES = (INT8, INT16, INT32)
_TYPE_NAMES = {INT8: "INT8", INT16: "INT16", INT32: "INT32", REAL32: "REAL32"}


@dataclass(frozen=True)
class ParamDef:
    """One parameter: name (<= 16 chars), MAV_PARAM_TYPE, default, inclusive range (None: open), what reads it."""

    name: str
    ptype: int
    default: float
    lo: float | None = None
    hi: float | None = None
    readers: str = ""
    unit: str = ""

    @property
    def is_int(self) -> bool:
        return self.ptype in _INT_TYPES


def _f32(x: float) -> float:
    """Round to float32 (what a PARAM_VALUE can carry)."""
    return struct.unpack("<f", struct.pack("<f", float(x)))[0]


def int_to_bytewise(v: int) -> float:
    """The float whose bytes are the int32 v (PX4's encoding of an INT32 parameter)."""
    return struct.unpack("<f", struct.pack("<i", int(v)))[0]


def bytewise_to_int(f: float) -> int:
    """Inverse of :func:`int_to_bytewise`."""
    return struct.unpack("<i", struct.pack("<f", float(f)))[0]


def _name_of(raw) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = bytes(raw).decode("ascii", "ignore")
    return str(raw).split("\x00", 1)[0]


class ParamTable:
    """Typed parameters in a fixed order with the MAVLink parameter protocol (see the module docstring).

    ``encoding``: "bytewise" (PX4) or "c_cast" (ArduPilot).  ``strict_types``: refuse a PARAM_SET whose
    param_type differs from the parameter's (PX4).  ``accept_broadcast``: accept target_system 0 (ArduPilot).
    ``on_change(name, value)`` is called after every accepted change (also for overrides at construction if
    ``apply_overrides_now``); it may raise ValueError to refuse the value.
    """

    def __init__(self, defs: list[ParamDef], overrides: dict | None = None, *, encoding: str = "bytewise",
                 strict_types: bool = True, accept_broadcast: bool = False,
                 on_change: Callable[[str, float], None] | None = None):
        if encoding not in ("bytewise", "c_cast"):
            raise ValueError(f"encoding must be 'bytewise' or 'c_cast', got {encoding!r}")
        names = [d.name for d in defs]
        if len(set(names)) != len(names):
            raise ValueError("duplicate parameter names")
        for d in defs:
            if len(d.name) > 16:
                raise ValueError(f"parameter name longer than 16 characters: {d.name}")
        self.defs: dict[str, ParamDef] = {d.name: d for d in defs}
        self.names: list[str] = names
        self._index = {n: i for i, n in enumerate(names)}
        self._values: dict[str, float] = {d.name: (int(d.default) if d.is_int else _f32(d.default)) for d in defs}
        self.encoding = encoding
        self.strict_types = strict_types
        self.accept_broadcast = accept_broadcast
        self.on_change = on_change
        for name, value in (overrides or {}).items():
            ok, why = self.set(str(name), value, notify=False)
            if not ok:
                raise ValueError(f"parameter override {name}={value!r}: {why}")

    # -- values ---------------------------------------------------------------------------------------
    def __contains__(self, name: str) -> bool:
        return name in self._values

    def __getitem__(self, name: str):
        return self._values[name]

    def get(self, name: str, default=None):
        return self._values.get(name, default)

    @property
    def count(self) -> int:
        return len(self.names)

    def index_of(self, name: str) -> int:
        return self._index[name]

    def check(self, name: str, value) -> tuple[bool, str, float]:
        """(ok, reason, normalized value) for storing value into name (no side effects)."""
        d = self.defs.get(name)
        if d is None:
            return False, "unknown parameter", float("nan")
        try:
            v = float(value)
        except (TypeError, ValueError):
            return False, f"not a number: {value!r}", float("nan")
        if not math.isfinite(v):
            return False, f"{name}: value {v} is not finite", v
        if d.is_int:
            if abs(v - round(v)) > 1e-6:
                return False, f"{name}: integer parameter, got {v}", v
            v = int(round(v))
        else:
            v = _f32(v)
        if d.lo is not None and v < d.lo - 1e-9 * max(1.0, abs(d.lo)):
            return False, f"{name}: {v} below minimum {d.lo}", v
        if d.hi is not None and v > d.hi + 1e-9 * max(1.0, abs(d.hi)):
            return False, f"{name}: {v} above maximum {d.hi}", v
        return True, "", v

    def set(self, name: str, value, *, notify: bool = True) -> tuple[bool, str]:
        """Store value (range/type checked); calls on_change.  Returns (ok, reason)."""
        ok, why, v = self.check(name, value)
        if not ok:
            return False, why
        old = self._values[name]
        self._values[name] = v
        if notify and self.on_change is not None:
            try:
                self.on_change(name, v)
            except ValueError as exc:
                self._values[name] = old
                return False, str(exc)
        return True, ""

    def set_default(self, name: str, value) -> None:
        """Change a value without checks or notification (values the airframe derives at boot)."""
        d = self.defs[name]
        self._values[name] = int(round(value)) if d.is_int else _f32(value)

    # -- wire ---------------------------------------------------------------------------------------
    def wire_value(self, name: str) -> float:
        d = self.defs[name]
        v = self._values[name]
        if d.is_int and self.encoding == "bytewise":
            return int_to_bytewise(int(v))
        return float(v)

    def decode_wire(self, name: str, wire: float, sent_type: int):
        """The value a PARAM_SET carries for parameter name (per this table's encoding)."""
        d = self.defs[name]
        if self.encoding == "bytewise" and sent_type in _INT_TYPES and d.is_int:
            return bytewise_to_int(wire)
        return float(wire)

    def value_message(self, name: str):
        d = self.defs[name]
        return mav.MAVLink_param_value_message(name.encode("ascii"), self.wire_value(name), d.ptype, self.count,
                                               self._index[name])

    # -- protocol -------------------------------------------------------------------------------------
    def _targets_us(self, msg, sysid: int, compid: int) -> bool:
        ts, tc = int(msg.target_system), int(msg.target_component)
        sys_ok = ts == sysid or (self.accept_broadcast and ts == 0)
        return sys_ok and tc in (compid, 0)

    def handle(self, msg, source: Source, sysid: int, compid: int, statustext) -> Outcome | None:
        """Answer a PARAM_* message (None if msg is not one).  ``statustext(severity, text)`` builds a Reply."""
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return None
        if not self._targets_us(msg, sysid, compid):
            return Outcome(rejected=f"{kind} for {msg.target_system}/{msg.target_component}, not us")
        if kind == "PARAM_REQUEST_LIST":
            return Outcome(replies=[Reply(self.value_message(n), source.link) for n in self.names])
        if kind == "PARAM_REQUEST_READ":
            idx = int(msg.param_index)
            if idx >= 0:
                if idx >= self.count:
                    return Outcome(rejected=f"PARAM_REQUEST_READ: no parameter with index {idx}")
                name = self.names[idx]
            else:
                name = _name_of(msg.param_id)
                if name not in self._values:
                    return Outcome(rejected=f"PARAM_REQUEST_READ: unknown parameter {name!r}")
            return Outcome(replies=[Reply(self.value_message(name), source.link)])
        # PARAM_SET
        name = _name_of(msg.param_id)
        if name == "_HASH_CHECK":
            return Outcome(rejected="PARAM_SET _HASH_CHECK ignored (no param hash emulated)")
        d = self.defs.get(name)
        if d is None:
            return Outcome(rejected=f"PARAM_SET: unknown parameter {name!r}")
        sent_type = int(msg.param_type)
        if self.strict_types and sent_type != d.ptype:
            return Outcome(rejected=f"PARAM_SET {name}: type {_TYPE_NAMES.get(sent_type, sent_type)} does not "
                                    f"match {_TYPE_NAMES[d.ptype]}")
        value = self.decode_wire(name, float(msg.param_value), sent_type)
        ok, why = self.set(name, value)
        if not ok:
            return Outcome(replies=[Reply(self.value_message(name), None), statustext(mav.MAV_SEVERITY_WARNING,
                                                                                        f"Param rejected: {why}")],
                           rejected=f"PARAM_SET refused: {why}")
        return Outcome(replies=[Reply(self.value_message(name), None)])


# =================================================================================================
# the tables
# =================================================================================================
def _rate_params(vehicle):
    rp = vehicle.rate_params
    if rp is None:
        raise ValueError(f"{vehicle.params.name}: the autopilot personalities need a vehicle with motors "
                         "(the ideal plant has no rate loop)")
    return rp


RATE_LOOP_PARAMS = (
    "MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_ROLLRATE_FF", "MC_ROLLRATE_K",
    "MC_PITCHRATE_P", "MC_PITCHRATE_I", "MC_PITCHRATE_D", "MC_PITCHRATE_FF", "MC_PITCHRATE_K",
    "MC_YAWRATE_P", "MC_YAWRATE_I", "MC_YAWRATE_D", "MC_YAWRATE_FF", "MC_YAWRATE_K",
    "MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM", "IMU_GYRO_RATEMAX", "IMU_GYRO_CUTOFF", "IMU_DGYRO_CUTOFF",
    "THR_MDL_FAC",
)

_RL = "emulated rate loop (SimVehicle.rate_controller)"
_NAV = "navigator (autopilot position modes)"


def px4_param_defs(vehicle) -> list[ParamDef]:
    """PX4's table, alphabetical like PX4's parameter list; airframe-derived defaults read from vehicle."""
    rp = _rate_params(vehicle)
    hover = vehicle.hover_throttle()
    axes = (("ROLL", 0), ("PITCH", 1), ("YAW", 2))
    defs = [
        ParamDef("BAT1_CAPACITY", REAL32, 10000.0, -1.0, 100000.0, "battery model: capacity", "mAh"),
        ParamDef("BAT1_N_CELLS", INT32, 4, 1, 50, "battery model: cells in series"),
        ParamDef("BAT1_R_INTERNAL", REAL32, 0.015, -1.0, 0.2, "battery model: pack resistance (voltage sag)", "Ohm"),
        ParamDef("BAT1_V_CHARGED", REAL32, 4.2, 3.5, 4.4, "battery model: full cell voltage", "V"),
        ParamDef("BAT1_V_EMPTY", REAL32, 3.5, 2.5, 4.0, "battery model: empty cell voltage", "V"),
        ParamDef("COM_ARM_WO_GPS", INT32, 1, 0, 1, "arming checks (position is always valid in the mock)"),
        ParamDef("COM_DISARM_LAND", REAL32, 2.0, -1.0, 20.0, "auto-disarm this long after landing (<= 0: off)",
                 "s"),
        ParamDef("COM_DISARM_PRFLT", REAL32, 10.0, -1.0, 20.0,
                 "auto-disarm when armed but not taken off for this long (<= 0: off)", "s"),
        ParamDef("COM_OBL_RC_ACT", INT32, 0, 0, 7,
                 "offboard-loss action: 0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, "
                 "6 Terminate, 7 Disarm"),
        ParamDef("COM_OF_LOSS_T", REAL32, 0.5, 0.0, 60.0, "offboard signal timeout (0.5 on the real SIH)", "s"),
        ParamDef("COM_RCL_EXCEPT", INT32, 0, 0, 31,
                 "RC-loss exceptions (stored; the mock's RC never fails, see docs/mock.md)"),
        ParamDef("COM_RC_IN_MODE", INT32, 3, 0, 8,
                 "4 = no manual control: manual modes refused, offboard-loss fallbacks 0-2 become Hold"),
        ParamDef("IMU_DGYRO_CUTOFF", REAL32, rp.dgyro_cutoff_hz, 0.0, 1000.0, _RL + ": D-term low-pass", "Hz"),
        ParamDef("IMU_GYRO_CUTOFF", REAL32, rp.gyro_cutoff_hz, 0.0, 1000.0, _RL + ": gyro low-pass", "Hz"),
        ParamDef("IMU_GYRO_RATEMAX", INT32, int(round(rp.rate_hz)), 50, 2000, _RL + ": loop rate", "Hz"),
        ParamDef("MAV_COMP_ID", INT32, 1, 1, 250, "stored (reboot required; the constructor's compid is used)"),
        ParamDef("MAV_FWDEXTSP", INT32, 1, 0, 1, "0: drop SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED"),
        ParamDef("MAV_SYS_ID", INT32, 1, 1, 250, "stored (reboot required; the constructor's sysid is used)"),
        ParamDef("MAV_TYPE", INT32, 2, 0, 43, "HEARTBEAT type; non-multicopter types get no offboard thrust"),
    ]
    for ax, j in axes:
        att_p = (4.0, 4.0, 2.8)[j]
        defs.append(ParamDef(f"MC_{ax}_P", REAL32, att_p, 0.0, 12.0,
                             "attitude P (offboard attitude setpoints, navigator, Stabilized)", "1/s"))
        rmax = (220.0, 220.0, 200.0)[j]
        defs.append(ParamDef(f"MC_{ax}RATE_MAX", REAL32, rmax, 0.0, 1800.0,
                             "rate limit of the autopilot's own attitude control (not offboard rates)", "deg/s"))
        defs += [
            ParamDef(f"MC_{ax}RATE_P", REAL32, rp.p[j], 0.0, 0.6 if j == 2 else 0.5, _RL + ": P"),
            ParamDef(f"MC_{ax}RATE_I", REAL32, rp.i[j], 0.0, 10.0, _RL + ": I"),
            ParamDef(f"MC_{ax}RATE_D", REAL32, rp.d[j], 0.0, 0.01 if j < 2 else 0.1, _RL + ": D (on measurement)"),
            ParamDef(f"MC_{ax}RATE_FF", REAL32, rp.ff[j], 0.0, 1.5, _RL + ": feed-forward"),
            ParamDef(f"MC_{ax}RATE_K", REAL32, rp.k[j], 0.01, 5.0, _RL + ": global gain K"),
        ]
    defs += [
        ParamDef("MC_PR_INT_LIM", REAL32, rp.int_lim[1], 0.0, 1.0, _RL + ": pitch integrator limit"),
        ParamDef("MC_RR_INT_LIM", REAL32, rp.int_lim[0], 0.0, 1.0, _RL + ": roll integrator limit"),
        ParamDef("MC_YR_INT_LIM", REAL32, rp.int_lim[2], 0.0, 1.0, _RL + ": yaw integrator limit"),
        ParamDef("MIS_TAKEOFF_ALT", REAL32, 2.5, 0.0, 80.0, "AUTO.TAKEOFF altitude above home", "m"),
        ParamDef("MPC_ACC_DOWN_MAX", REAL32, 3.0, 2.0, 15.0, _NAV + ": downward acceleration limit", "m/s^2"),
        ParamDef("MPC_ACC_HOR", REAL32, 3.0, 2.0, 15.0, _NAV + ": horizontal acceleration of the reference",
                 "m/s^2"),
        ParamDef("MPC_ACC_UP_MAX", REAL32, 4.0, 2.0, 15.0, _NAV + ": upward acceleration limit", "m/s^2"),
        ParamDef("MPC_LAND_SPEED", REAL32, 0.7, 0.2, 10.0, "AUTO.LAND / RTL descent speed", "m/s"),
        ParamDef("MPC_THR_HOVER", REAL32, hover, 0.05, 0.95,
                 _NAV + ": hover thrust of its thrust model; Stabilized/Acro centre throttle"),
        ParamDef("MPC_THR_MIN", REAL32, 0.12, 0.05, 0.5, _NAV + ": minimum collective in flight"),
        ParamDef("MPC_TILTMAX_AIR", REAL32, 45.0, 20.0, 89.0, _NAV + ": tilt limit", "deg"),
        ParamDef("MPC_TKO_SPEED", REAL32, 1.5, 0.5, 5.0, "AUTO.TAKEOFF climb speed", "m/s"),
        ParamDef("MPC_XY_CRUISE", REAL32, 5.0, 0.5, 20.0, _NAV + ": horizontal speed of RTL", "m/s"),
        ParamDef("MPC_XY_P", REAL32, 0.95, 0.0, 2.0, _NAV + ": horizontal position P", "1/s"),
        ParamDef("MPC_XY_VEL_D_ACC", REAL32, 0.2, 0.0, 2.0, _NAV + ": horizontal velocity D"),
        ParamDef("MPC_XY_VEL_I_ACC", REAL32, 0.4, 0.0, 60.0, _NAV + ": horizontal velocity I"),
        ParamDef("MPC_XY_VEL_MAX", REAL32, 12.0, 0.0, 20.0, _NAV + ": offboard position setpoint speed", "m/s"),
        ParamDef("MPC_XY_VEL_P_ACC", REAL32, 1.8, 1.2, 5.0, _NAV + ": horizontal velocity P"),
        ParamDef("MPC_Z_P", REAL32, 1.0, 0.1, 1.5, _NAV + ": vertical position P", "1/s"),
        ParamDef("MPC_Z_VEL_I_ACC", REAL32, 2.0, 0.2, 3.0, _NAV + ": vertical velocity I"),
        ParamDef("MPC_Z_VEL_MAX_DN", REAL32, 1.5, 0.5, 4.0, _NAV + ": descent speed limit", "m/s"),
        ParamDef("MPC_Z_VEL_MAX_UP", REAL32, 3.0, 0.5, 8.0, _NAV + ": climb speed limit", "m/s"),
        ParamDef("MPC_Z_VEL_P_ACC", REAL32, 4.0, 2.0, 15.0, _NAV + ": vertical velocity P"),
        ParamDef("NAV_DLL_ACT", INT32, 0, 0, 6, "stored (GCS-link loss is not emulated)"),
        ParamDef("NAV_RCL_ACT", INT32, 2, 0, 6, "stored (the mock's RC never fails, see docs/mock.md)"),
        ParamDef("RTL_DESCEND_ALT", REAL32, 30.0, 2.0, 100.0, "AUTO.RTL: descend to this height before landing",
                 "m"),
        ParamDef("RTL_RETURN_ALT", REAL32, 60.0, 0.0, 150.0, "AUTO.RTL: minimum return height above home", "m"),
        ParamDef("SYS_AUTOSTART", INT32, 4001, 0, 9999999, "stored (airframe id: generic quadrotor)"),
        ParamDef("THR_MDL_FAC", REAL32, rp.thr_mdl_fac, 0.0, 1.0, _RL + ": believed motor curve"),
    ]
    defs.sort(key=lambda d: d.name)
    return defs


def ardupilot_param_defs(vehicle) -> list[ParamDef]:
    """ArduCopter's table (declaration order, like AP_Param); ArduPilot's own integer widths."""
    rp = _rate_params(vehicle)
    hover = vehicle.hover_throttle()
    return [
        ParamDef("SYSID_THISMAV", INT16, 1, 1, 255, "stored (the constructor's sysid is used)"),
        ParamDef("FRAME_CLASS", INT8, 1, 0, 15, "stored (1 = quad)"),
        ParamDef("ARMING_CHECK", INT32, 1, 0, 0x7FFFFFFF, "0 skips the pre-arm checks"),
        ParamDef("DISARM_DELAY", INT16, 10, 0, 127, "auto-disarm when landed this long (0: off)", "s"),
        ParamDef("ANGLE_MAX", INT16, 3000, 1000, 8000, "navigator tilt limit", "cdeg"),
        ParamDef("GUID_OPTIONS", INT32, 0, 0, 255, "bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust, not climb rate"),
        ParamDef("GUID_TIMEOUT", REAL32, 3.0, 0.1, 5.0, "GUIDED setpoint timeout (angle/velocity control)", "s"),
        ParamDef("MOT_THST_HOVER", REAL32, hover, 0.125, 0.6875, "navigator: hover throttle of its thrust model"),
        ParamDef("MOT_THST_EXPO", REAL32, rp.thr_mdl_fac, -1.0, 1.0,
                 "believed motor curve (same effect as PX4's THR_MDL_FAC on the emulated motors)"),
        ParamDef("WPNAV_SPEED", REAL32, 1000.0, 20.0, 2000.0, "RTL horizontal speed", "cm/s"),
        ParamDef("WPNAV_SPEED_UP", REAL32, 250.0, 10.0, 1000.0, "climb speed: NAV_TAKEOFF, thrust > 0.5 climb rate",
                 "cm/s"),
        ParamDef("WPNAV_SPEED_DN", REAL32, 150.0, 10.0, 500.0, "descent speed: thrust < 0.5 climb rate, LAND high",
                 "cm/s"),
        ParamDef("LAND_SPEED", INT16, 50, 30, 200, "LAND final descent speed", "cm/s"),
        ParamDef("LAND_ALT_LOW", INT16, 1000, 100, 10000, "LAND: below this height descend at LAND_SPEED", "cm"),
        ParamDef("RTL_ALT", INT32, 1500, 30, 300000, "RTL return height above home", "cm"),
        ParamDef("ATC_ANG_RLL_P", REAL32, 4.5, 0.0, 12.0, "attitude P (GUIDED angle control, navigator)"),
        ParamDef("ATC_ANG_PIT_P", REAL32, 4.5, 0.0, 12.0, "attitude P (GUIDED angle control, navigator)"),
        ParamDef("ATC_ANG_YAW_P", REAL32, 4.5, 0.0, 12.0, "attitude P (GUIDED angle control, navigator)"),
        # GUIDED body-rate input shaping, defaults read from the real ArduCopter SITL (PARAM_REQUEST_READ)
        ParamDef("ATC_ACCEL_R_MAX", REAL32, 110000.0, 0.0, 180000.0, "roll rate-target acceleration limit (0 off)",
                 "cdeg/s^2"),
        ParamDef("ATC_ACCEL_P_MAX", REAL32, 110000.0, 0.0, 180000.0, "pitch rate-target acceleration limit (0 off)",
                 "cdeg/s^2"),
        ParamDef("ATC_ACCEL_Y_MAX", REAL32, 27000.0, 0.0, 72000.0, "yaw rate-target acceleration limit (0 off)",
                 "cdeg/s^2"),
        ParamDef("ATC_RATE_R_MAX", REAL32, 0.0, 0.0, 1080.0, "roll rate-target limit (0 off)", "deg/s"),
        ParamDef("ATC_RATE_P_MAX", REAL32, 0.0, 0.0, 1080.0, "pitch rate-target limit (0 off)", "deg/s"),
        ParamDef("ATC_RATE_Y_MAX", REAL32, 0.0, 0.0, 1080.0, "yaw rate-target limit (0 off)", "deg/s"),
        ParamDef("ATC_INPUT_TC", REAL32, 0.15, 0.0, 1.0, "input time constant of the rate-target shaping", "s"),
        ParamDef("PSC_VELZ_P", REAL32, 5.0, 1.0, 8.0, "vertical velocity P of the climb-rate controller"),
        ParamDef("BATT_CAPACITY", INT32, 10000, 0, 1000000, "battery model: capacity", "mAh"),
    ]


# =================================================================================================
# writing the vehicle's emulated rate loop
# =================================================================================================
def apply_rate_loop(vehicle, table: ParamTable) -> None:
    """Push the MC_*RATE_*, *_INT_LIM, IMU_* and THR_MDL_FAC values of a PX4 table into the vehicle.

    Rebuilds the vehicle's :class:`RateLoopParams` and rewrites the gain constants of its rate controller in
    place (integrator and filter state are kept, as when PX4 applies a parameter update in flight).
    """
    rp = _rate_params(vehicle)
    v = table
    axes = ("ROLL", "PITCH", "YAW")
    new = dataclasses.replace(
        rp,
        p=tuple(float(v[f"MC_{a}RATE_P"]) for a in axes),
        i=tuple(float(v[f"MC_{a}RATE_I"]) for a in axes),
        d=tuple(float(v[f"MC_{a}RATE_D"]) for a in axes),
        ff=tuple(float(v[f"MC_{a}RATE_FF"]) for a in axes),
        k=tuple(float(v[f"MC_{a}RATE_K"]) for a in axes),
        int_lim=(float(v["MC_RR_INT_LIM"]), float(v["MC_PR_INT_LIM"]), float(v["MC_YR_INT_LIM"])),
        rate_hz=float(v["IMU_GYRO_RATEMAX"]),
        gyro_cutoff_hz=float(v["IMU_GYRO_CUTOFF"]),
        dgyro_cutoff_hz=float(v["IMU_DGYRO_CUTOFF"]),
        thr_mdl_fac=float(v["THR_MDL_FAC"]),
    )
    set_rate_loop(vehicle, new)


def set_rate_loop(vehicle, new) -> None:
    """Install RateLoopParams ``new`` into a running SimVehicle (gains, rate, filters, believed curve)."""
    vehicle.set_rate_loop(new)


__all__ = ["ParamDef", "ParamTable", "px4_param_defs", "ardupilot_param_defs", "apply_rate_loop", "set_rate_loop",
           "RATE_LOOP_PARAMS", "INT8", "INT16", "INT32", "REAL32", "int_to_bytewise", "bytewise_to_int"]
