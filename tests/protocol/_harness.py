"""A socket-free driver for the autopilot state machines: pymavlink message objects in, vehicle time stepped
as the server does it (``step(now)`` then ``vehicle.advance(dt)``), every reply recorded."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

from offboard.math.rotations import quat_from_euler, quat_to_euler, tilt_angle
from offboard.state import VehicleState
from sitl_mock.autopilot import Source, make_autopilot
from sitl_mock.params import load_vehicle
from sitl_mock.vehicle import SimVehicle

ROOT = Path(__file__).resolve().parents[2]
AIRFRAME = load_vehicle(ROOT / "configs" / "vehicles" / "paper_airframe.yaml")
GROUND_Z = AIRFRAME.ground_z_m  # 0.0: the local frame's origin is on the ground
GCS = Source(link=0, sysid=255, compid=190)
COMPANION = Source(link=1, sysid=1, compid=195)


def float_bits(i: int) -> float:
    """An int32 carried bytewise in a float (PX4's INT32 parameter encoding)."""
    return struct.unpack("<f", struct.pack("<i", int(i)))[0]


class Sim:
    """One vehicle + one autopilot.  ``airborne``: start 3 m above the ground (the autopilot then boots armed
    in its hold mode); ``dt``: the step period (the physics runs at 1 kHz inside advance())."""

    def __init__(self, personality: str = "px4", *, airborne: bool = False, dt: float = 0.002, attitude=None,
                 **kw):
        z = GROUND_Z - 3.0 if airborne else GROUND_Z
        q = (0.0, 0.0, 0.0, 1.0) if attitude is None else quat_from_euler(*attitude)
        self.vehicle = SimVehicle(AIRFRAME, VehicleState.make(p=(0.0, 0.0, z), q=q))
        self.ap = make_autopilot(personality, self.vehicle, **kw)
        self.t = 0.0
        self.dt = dt
        self.log: list[tuple[float, object, int | None]] = []  # (time, message, link) of every reply
        self.intervals = []
        self.rejected: list[str] = []
        self._streams: list[list] = []  # [period, next_time, factory, source]

    # -- messages -----------------------------------------------------------------------------------
    def _record(self, out):
        for r in out.replies:
            self.log.append((self.t, r.msg, r.link))
        self.intervals.extend(out.intervals)
        if out.rejected:
            self.rejected.append(out.rejected)
        return out

    def send(self, msg, source: Source = GCS):
        return self._record(self.ap.handle(msg, self.t, source))

    def command(self, command: int, *params, target=(1, 1), source: Source = GCS, use_int: bool = False):
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        if use_int:
            msg = mav.MAVLink_command_int_message(target[0], target[1], 0, command, 0, 0, p[0], p[1], p[2], p[3],
                                                  int(p[4]), int(p[5]), p[6])
        else:
            msg = mav.MAVLink_command_long_message(target[0], target[1], command, 0, *p)
        return self.send(msg, source)

    def stream(self, factory, hz: float, source: Source = COMPANION) -> None:
        """Send factory(sim) every 1/hz while running (until stop_streams())."""
        self._streams.append([1.0 / hz, self.t, factory, source])

    def stop_streams(self) -> None:
        self._streams = []

    def run(self, seconds: float, until=None) -> bool:
        """Advance vehicle time; returns True as soon as until(sim) holds (False if it never did)."""
        n = int(round(seconds / self.dt))
        for _ in range(n):
            for s in self._streams:
                if self.t >= s[1] - 1e-9:
                    self.send(s[2](self), s[3])
                    s[1] += s[0]
            self._record(self.ap.step(self.t))
            self.vehicle.advance(self.dt)
            self.t += self.dt
            if until is not None and until(self):
                return True
        return until is None

    # -- views ----------------------------------------------------------------------------------------
    @property
    def state(self) -> VehicleState:
        return self.vehicle.true_state()

    @property
    def height(self) -> float:
        return GROUND_Z - float(self.state.p[2])

    @property
    def euler(self):
        return quat_to_euler(self.state.q)

    @property
    def tilt_deg(self) -> float:
        return math.degrees(float(tilt_angle(self.state.q)))

    def heartbeat(self):
        return self.ap.heartbeat(self.t)

    def messages(self, kind: str, since: float = -1.0):
        return [m for (t, m, _) in self.log if m.get_type() == kind and t >= since]

    def statustexts(self, since: float = -1.0) -> list[str]:
        return [m.text if isinstance(m.text, str) else m.text.decode() for m in self.messages("STATUSTEXT", since)]


def ack_of(out, command: int | None = None):
    """The COMMAND_ACK in an Outcome (None if there is none)."""
    acks = [r.msg for r in out.replies if r.msg.get_type() == "COMMAND_ACK"]
    if command is not None:
        acks = [a for a in acks if a.command == command]
    assert len(acks) <= 1
    return acks[0] if acks else None


def rates_setpoint(roll=0.0, pitch=0.0, yaw=0.0, thrust=0.5, mask=128, target=(1, 1), q=(1.0, 0.0, 0.0, 0.0)):
    return mav.MAVLink_set_attitude_target_message(0, target[0], target[1], mask, list(q), roll, pitch, yaw, thrust)


def attitude_setpoint(roll=0.0, pitch=0.0, yaw=0.0, thrust=0.5, mask=0, target=(1, 1)):
    x, y, z, w = quat_from_euler(roll, pitch, yaw)
    return mav.MAVLink_set_attitude_target_message(0, target[0], target[1], mask, [w, x, y, z], 0.0, 0.0, 0.0,
                                                   thrust)


def enter_offboard(sim: Sim, thrust: float | None = None, arm: bool = True, seconds: float = 1.2):
    """Stream hover body-rate setpoints at 20 Hz for `seconds`, switch to OFFBOARD, arm; keeps streaming."""
    h = sim.vehicle.hover_throttle() if thrust is None else thrust
    sim.stream(lambda s: rates_setpoint(thrust=h), 20.0)
    sim.run(seconds)
    out = sim.command(176, 1, 6, 0)
    assert ack_of(out).result == mav.MAV_RESULT_ACCEPTED
    if arm:
        assert ack_of(sim.command(400, 1)).result == mav.MAV_RESULT_ACCEPTED
    return h


def packs(msg) -> bytes:
    """The message packed as the server would (a MAVLink 2 frame from 1/1)."""
    return msg.pack(mav.MAVLink(None, srcSystem=1, srcComponent=1))


__all__ = ["Sim", "ack_of", "rates_setpoint", "attitude_setpoint", "enter_offboard", "packs", "float_bits", "GCS",
           "COMPANION", "GROUND_Z", "AIRFRAME", "np"]
