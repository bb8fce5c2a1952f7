"""The MAVSDK backend (PX4 only): the same vehicle interface as :class:`offboard.link.vehicle.MavlinkVehicle`,
with MAVSDK 4.x (the native binding, no gRPC) owning the link.

MAVSDK's callbacks run on its own threads; each one only hands its value to the event loop
(``call_soon_threadsafe``), where it is stored -- the control loop never waits on MAVSDK.  The state is
assembled from ``position_velocity_ned`` (LOCAL_POSITION_NED) and ``attitude_quaternion`` +
``attitude_angular_velocity_body`` (ATTITUDE_QUATERNION), stamped with the quaternion's time; MAVSDK 4.1's
``odometry`` cannot decode PX4's ODOMETRY (its frame enum lacks LOCAL_NED).  Setpoints go out through
``Offboard.set_attitude_rate`` (degrees/s, normalized thrust from our thrust model); mode changes through
``Offboard.start`` (DO_SET_MODE OFFBOARD), ``Action.land`` / ``Action.hold`` and ``Action.arm``, each run in an
executor because they wait for the ACK.

Limits compared with the pymavlink backend: real time only (MAVSDK re-sends the last setpoint at 20 Hz on its
own, which a lockstep simulator would take as answers), no tlog of the traffic (MAVSDK owns the socket), no
TIMESYNC statistics, PX4 only (its Offboard plugin speaks PX4 modes), and after a hand-back MAVSDK may keep
re-sending the last setpoint (ignored by PX4 outside OFFBOARD).
"""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np

from offboard.control.thrust_model import ThrustModel
from offboard.link.frames import from_mavlink_quat
from offboard.link.profiles import PX4
from offboard.link.transport import LinkStats
from offboard.link.vehicle import MAV_RESULT_NAMES, LinkTimeout, StatusText, TimesyncStats, VehicleEvents
from offboard.state import VehicleState

_MODES = {"READY": "AUTO.READY", "TAKEOFF": "AUTO.TAKEOFF", "HOLD": "AUTO.LOITER", "MISSION": "AUTO.MISSION",
          "RETURN_TO_LAUNCH": "AUTO.RTL", "LAND": "AUTO.LAND", "OFFBOARD": "OFFBOARD", "MANUAL": "MANUAL",
          "ALTCTL": "ALTCTL", "POSCTL": "POSCTL", "ACRO": "ACRO", "STABILIZED": "STABILIZED"}
_SEVERITY = {"EMERGENCY": 0, "ALERT": 1, "CRITICAL": 2, "ERROR": 3, "WARNING": 4, "NOTICE": 5, "INFO": 6,
             "DEBUG": 7}


class _Source:
    """Stands in for StateAssembler's reporting fields."""

    source = "ATTITUDE_QUATERNION+LOCAL_POSITION_NED (MAVSDK)"

    def __init__(self):
        self.rejected: dict = {}


class MavsdkVehicle(VehicleEvents):
    """A PX4 vehicle through MAVSDK (see the module docstring)."""

    backend = "mavsdk"

    def __init__(self, url: str, *, clock=time.monotonic, on_statustext=None, on_state_batch=None, **_ignored):
        try:
            import mavsdk  # noqa: F401
        except ImportError:
            raise ImportError("the MAVSDK backend needs `pip install mavsdk==4.1.0`") from None
        self.url = url
        self.clock = clock
        self.profile = PX4
        self.on_statustext = on_statustext
        self.on_state_batch = on_state_batch
        self.answer_any_state = False
        self.assembler = _Source()
        self.stats = LinkStats()
        self.timesync = TimesyncStats()
        self.states = 0
        self.state_batches = 0  # one state per batch here
        self.statustexts: list[StatusText] = []
        self.target_system: int | None = None
        self.target_component = 1
        self.heartbeat = None
        self.home = None
        self.landed_state: int | None = None
        self._mode: str | None = None
        self._armed = False
        self._state: VehicleState | None = None
        self._state_rx = -math.inf
        self._pv = None
        self._w = np.zeros(3)
        self._subs: list = []
        self._mavsdk = None
        self._changed: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._tm: ThrustModel | None = None

    # -- life cycle ---------------------------------------------------------------------------------------
    async def open(self) -> "MavsdkVehicle":
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        self._loop = asyncio.get_running_loop()
        self._changed = asyncio.Event()
        cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        self._mavsdk = Mavsdk(cfg)
        await self._mavsdk.add_any_connection(self.url)
        self._discover = asyncio.ensure_future(self._find(TelemetryAsync, ActionAsync, OffboardAsync))
        return self

    async def _find(self, TelemetryAsync, ActionAsync, OffboardAsync) -> None:
        system = None
        while system is None:
            system = await self._mavsdk.first_autopilot(timeout_s=1.0)
        self._system = system
        self._plugins = (TelemetryAsync(system), ActionAsync(system), OffboardAsync(system))  # kept alive: their
        self.tel, self.act, self.off = (p._plugin for p in self._plugins)  # finalizers destroy the plugins
        post = self._loop.call_soon_threadsafe
        t = self.tel
        self._subs = [
            (t.unsubscribe_flight_mode, t.subscribe_flight_mode(lambda v, _: post(self._on_mode, v))),
            (t.unsubscribe_armed, t.subscribe_armed(lambda v, _: post(self._on_armed, v))),
            (t.unsubscribe_landed_state, t.subscribe_landed_state(lambda v, _: post(self._on_landed, v))),
            (t.unsubscribe_status_text, t.subscribe_status_text(lambda v, _: post(self._on_text, v))),
            (t.unsubscribe_position_velocity_ned,
             t.subscribe_position_velocity_ned(lambda v, _: post(self._on_pv, v, self.clock()))),
            (t.unsubscribe_attitude_angular_velocity_body,
             t.subscribe_attitude_angular_velocity_body(lambda v, _: post(self._on_w, v))),
            (t.unsubscribe_attitude_quaternion,
             t.subscribe_attitude_quaternion(lambda v, _: post(self._on_q, v, self.clock()))),
        ]
        self.target_system = 1
        self._changed.set()

    async def close(self) -> None:
        if getattr(self, "_discover", None) is not None and not self._discover.done():
            self._discover.cancel()
        for unsub, handle in self._subs:
            try:
                unsub(handle)
            except Exception:  # noqa: BLE001
                pass
        self._subs = []
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

    # -- stored values (on the event loop) ----------------------------------------------------------------
    def _touch(self):
        self.stats.rx_messages += 1
        self._changed.set()

    def _on_mode(self, v):
        self._mode = _MODES.get(v.name, v.name)
        self.heartbeat = True
        self._touch()

    def _on_armed(self, v):
        self._armed = bool(v)
        self._touch()

    def _on_landed(self, v):
        self.landed_state = {"ON_GROUND": 1, "IN_AIR": 2, "TAKING_OFF": 3, "LANDING": 4}.get(v.name)
        self._touch()

    def _on_text(self, v):
        st = StatusText(self.clock(), _SEVERITY.get(v.type.name, 6), v.text)
        self.statustexts.append(st)
        if self.on_statustext is not None:
            self.on_statustext(st)
        self._touch()

    def _on_pv(self, v, t_rx):
        self._pv = (np.array([v.position.north_m, v.position.east_m, v.position.down_m]),
                    np.array([v.velocity.north_m_s, v.velocity.east_m_s, v.velocity.down_m_s]))
        self.stats.rx_messages += 1

    def _on_w(self, v):
        self._w = np.array([v.roll_rad_s, v.pitch_rad_s, v.yaw_rad_s])

    def _on_q(self, v, t_rx):
        self.stats.rx_messages += 1
        if self._pv is None:
            return
        vals = (v.w, v.x, v.y, v.z, *self._pv[0], *self._pv[1], *self._w)
        if not all(math.isfinite(float(x)) for x in vals):
            self.assembler.rejected["non-finite"] = self.assembler.rejected.get("non-finite", 0) + 1
            return
        q = from_mavlink_quat((v.w, v.x, v.y, v.z))
        self._state = VehicleState(v.timestamp_us * 1e-6, self._pv[0].copy(), self._pv[1].copy(), q, self._w.copy())
        self._state_rx = t_rx
        self.states += 1
        self.state_batches += 1
        if self.on_state_batch is not None:
            self.on_state_batch()

    # -- the interface ------------------------------------------------------------------------------------
    @property
    def found(self) -> bool:
        return self.heartbeat is not None

    @property
    def mode(self):
        return self._mode

    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def state(self):
        return self._state

    @property
    def state_rx(self) -> float:
        return self._state_rx

    def send_setpoint(self, rates, thrust_n: float, thrust_model: ThrustModel) -> bool:
        if not hasattr(self, "off"):
            return False
        from mavsdk.plugins.offboard import AttitudeRate

        r = [math.degrees(float(x)) for x in rates]
        if not all(math.isfinite(x) for x in (*r, thrust_n)):
            raise ValueError(f"refusing to send a non-finite setpoint: rates {r} deg/s, thrust {thrust_n} N")
        try:
            self.off.set_attitude_rate(AttitudeRate(r[0], r[1], r[2], thrust_model.to_normalized(thrust_n)))
        except Exception:  # noqa: BLE001
            self.stats.tx_errors += 1
            return False
        self.stats.tx_messages += 1
        return True

    async def run_services(self, stop: asyncio.Event, **_):
        await stop.wait()  # MAVSDK sends its own HEARTBEAT

    async def _call(self, fn) -> int:
        try:
            await self._loop.run_in_executor(None, fn)
            return 0
        except Exception as exc:  # noqa: BLE001 - MAVSDK raises ActionError/OffboardError with a reason
            name = getattr(getattr(exc, "_result", None), "result", None)
            self.statustexts.append(StatusText(self.clock(), 4, f"MAVSDK: {exc}"))
            return 4 if name is None else 1

    async def set_mode(self, mode: str, **_) -> int:
        if not hasattr(self, "off"):
            raise LinkTimeout("no autopilot found yet")
        fn = {"OFFBOARD": self.off.start, "AUTO.LAND": self.act.land, "AUTO.LOITER": self.act.hold}.get(mode)
        if fn is None:
            raise ValueError(f"the MAVSDK backend cannot request mode {mode}")
        return await self._call(fn)

    def set_mode_nowait(self, mode: str) -> None:
        fn = {"AUTO.LAND": getattr(self, "act", None) and self.act.land_async,
              "AUTO.LOITER": getattr(self, "act", None) and self.act.hold_async}.get(mode)
        if fn:
            try:
                fn(lambda *a: None)
            except Exception:  # noqa: BLE001
                pass

    async def arm(self, arm: bool = True, **_) -> int:
        return await self._call(self.act.arm if arm else self.act.disarm)

    async def set_message_interval(self, msg_id: int, rate_hz: float, **_) -> int:
        from offboard.link.profiles import ODOMETRY

        if msg_id == ODOMETRY and rate_hz > 0:  # our state: LOCAL_POSITION_NED + ATTITUDE_QUATERNION here
            a = await self._call(lambda: self.tel.set_rate_position_velocity_ned(rate_hz))
            b = await self._call(lambda: self.tel.set_rate_attitude_quaternion(rate_hz))
            return a or b
        return 0  # the other streams are MAVSDK's business

    async def command(self, command: int, *params, **_) -> int:
        raise LinkTimeout("raw commands are not available through the MAVSDK backend")

    async def get_param(self, name: str, **_) -> float:
        raise LinkTimeout("parameters are not read through the MAVSDK backend (PX4 only)")

    async def set_param(self, name: str, value: float, **_) -> float:
        raise LinkTimeout("parameters are not set through the MAVSDK backend (PX4 only)")

    def result_name(self, result: int) -> str:
        return MAV_RESULT_NAMES.get(int(result), str(result))


__all__ = ["MavsdkVehicle"]
