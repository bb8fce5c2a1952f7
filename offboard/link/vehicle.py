"""The vehicle as the runtime sees it over MAVLink (the pymavlink backend).

:class:`MavlinkVehicle` wraps one :class:`~offboard.link.transport.MavlinkConnection`.  Its receive callback
only *stores* what arrives -- the newest state (through a :class:`~offboard.link.convert.StateAssembler`), the
autopilot's HEARTBEAT (mode, armed), COMMAND_ACKs, PARAM_VALUEs, EXTENDED_SYS_STATE, STATUSTEXT -- and wakes
whoever waits; it never blocks and never runs control code.  Sending is non-blocking too (one datagram).

As an onboard computer it sends HEARTBEAT (MAV_TYPE_ONBOARD_CONTROLLER, compid 191) at 1 Hz, answers the
autopilot's TIMESYNC requests and measures the link with its own (see :meth:`run_services`): each round trip
feeds ``delay`` (:class:`~offboard.link.delay.LinkDelay`), the online estimate of the state-to-actuation delay
that latency compensation predicts by.  The TIMESYNC stamps are taken on ``time_base`` (our clock; in lockstep
the control loop sets it to its own time base, the vehicle time of the newest state).

State batches: messages of one datagram are handed to us one by one; when a datagram has produced a new
state, ``on_state_batch()`` is called once: on a datagram link right after the datagram's state messages,
which the link decodes first (the rest of the datagram is decoded after the control step), on a stream link
after the whole read (``loop.call_soon``).  In lockstep the control loop runs exactly one step per batch.

The same interface (``state``, ``state_rx``, ``mode``, ``armed``, ``command``, ``set_mode``, ``send_setpoint``,
...) is what an alternative backend (MAVSDK) implements.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink2

from offboard.control.thrust_model import ThrustModel
from offboard.link.convert import BAD_CRC, NOT_HANDLED, StateAssembler, attitude_target, decode_param_value
from offboard.link.delay import LinkDelay
from offboard.link.estimator import EstimatorHealth, FrameResetDetector
from offboard.link.position_target import position_target
from offboard.link.profiles import (
    MAV_AUTOPILOT_INVALID, MAV_CMD_COMPONENT_ARM_DISARM, MAV_CMD_DO_SET_MODE, MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_MODE_FLAG_SAFETY_ARMED, AutopilotProfile, profile_for_autopilot,
)
from offboard.link.transport import MavlinkConnection

log = logging.getLogger("offboard.vehicle")

MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_TYPE_GCS = 6
MAV_STATE_ACTIVE = 4
MAV_RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED",
                    5: "IN_PROGRESS", 6: "CANCELLED"}
MAV_LANDED_STATE_ON_GROUND = 1
SEVERITY = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING", 5: "NOTICE", 6: "INFO",
            7: "DEBUG"}


#: the messages _on_message handles (the link decodes no other: offboard/link/transport.py), the state ones first
MAVLINK_MSG_ID_EKF_STATUS_REPORT = 193  # ardupilotmega dialect (the link parses it; common has no such id)
STATE_IDS = (mavlink2.MAVLINK_MSG_ID_ODOMETRY, mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
             mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink2.MAVLINK_MSG_ID_ATTITUDE)
HANDLED_IDS = STATE_IDS + (mavlink2.MAVLINK_MSG_ID_HEARTBEAT, mavlink2.MAVLINK_MSG_ID_COMMAND_ACK,
                           mavlink2.MAVLINK_MSG_ID_PARAM_VALUE, mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                           mavlink2.MAVLINK_MSG_ID_HOME_POSITION, mavlink2.MAVLINK_MSG_ID_STATUSTEXT,
                           mavlink2.MAVLINK_MSG_ID_TIMESYNC, mavlink2.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
                           MAVLINK_MSG_ID_EKF_STATUS_REPORT, mavlink2.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)


class LinkTimeout(Exception):
    """Nothing (or not the expected answer) came back in time."""


@dataclass
class Heartbeat:
    sysid: int
    compid: int
    autopilot: int
    mav_type: int
    base_mode: int
    custom_mode: int
    system_status: int
    t_rx: float


@dataclass
class StatusText:
    t_rx: float
    severity: int
    text: str

    def __str__(self) -> str:
        return f"{SEVERITY.get(self.severity, self.severity)}: {self.text}"


@dataclass
class TimesyncStats:
    requests: int = 0
    replies: int = 0
    answered: int = 0  # requests from the autopilot we answered
    rtt_s: list = field(default_factory=list)
    offset_s: float | None = None  # vehicle time - our clock (filtered)


class VehicleEvents:
    """What every vehicle backend shares: the landed state and a wake-up on any received message.
    Subclasses set ``landed_state`` (MAV_LANDED_STATE or None) and ``_changed`` (an asyncio.Event they set)."""

    landed_state: int | None = None

    @property
    def on_ground(self) -> bool | None:
        if self.landed_state is None:
            return None
        return self.landed_state == MAV_LANDED_STATE_ON_GROUND

    async def changed(self, timeout: float) -> None:
        """Return when anything was received (or after `timeout` wall seconds)."""
        ev = self._changed
        ev.clear()
        try:
            await asyncio.wait_for(ev.wait(), timeout)
        except asyncio.TimeoutError:
            pass


class MavlinkVehicle(VehicleEvents):
    """One autopilot over MAVLink (see the module docstring).

    url: the link (``udpin://``, ``udpout://``, ``tcp://``, ``serial://``); clock: our clock (monotonic);
    tlog: a writer with ``write(frame, t_unix)`` for every frame both ways; profile: force the autopilot
    profile instead of detecting it from the HEARTBEAT; on_statustext(StatusText): shown to the user.
    """

    backend = "pymavlink"

    def __init__(self, url: str, *, clock=time.monotonic, tlog=None, profile: AutopilotProfile | None = None,
                 sysid: int = 1, compid: int = 191, on_statustext=None, on_state_batch=None, on_frame_reset=None):
        self.url = url
        self.clock = clock
        self.conn = MavlinkConnection(url, self._on_message, sysid=sysid, compid=compid, clock=clock, tlog=tlog,
                                      wanted=HANDLED_IDS, first=STATE_IDS, on_first=self._batch_done,
                                      fast={mavlink2.MAVLINK_MSG_ID_ODOMETRY: self._odometry_frame})
        self.profile = profile
        self.assembler = StateAssembler()
        self.target_system: int | None = None
        self.target_component: int = 1
        self.heartbeat: Heartbeat | None = None
        self.heartbeats = 0
        self.landed_state: int | None = None
        self.home: tuple | None = None  # HOME_POSITION x, y, z (local NED) [m]
        self.statustexts: list[StatusText] = []
        #: estimator health (ESTIMATOR_STATUS / EKF_STATUS_REPORT / ODOMETRY quality) and local-frame resets;
        #: on_frame_reset(FrameReset) is called in the receive path, before the loop sees the jumped state
        self.estimator = EstimatorHealth()
        #: the time base of the estimator's hold time: None = the receive time (our clock, real time); lockstep
        #: sets the vehicle's time, which runs many times faster than ours there
        self.status_clock = None
        self.frame_resets = FrameResetDetector()
        self.on_frame_reset = on_frame_reset
        self.on_statustext = on_statustext
        self.on_state_batch = on_state_batch
        self.timesync = TimesyncStats()
        self.delay = LinkDelay()
        self.time_base = clock  # what TIMESYNC round trips are timed on (see the module docstring)
        #: set by a control loop that sends the TIMESYNC requests itself, right behind a setpoint (so that they
        #: queue on the uplink as a setpoint does); run_services then sends none
        self.timesync_by_loop = False
        self.states = 0
        #: datagrams that produced a new state (the rate the control loop sees new states at)
        self.state_batches = 0
        self._acks: dict[int, asyncio.Future] = {}
        self._params: dict[str, asyncio.Future] = {}
        self._changed: asyncio.Event | None = None
        self._batch_pending = False
        self._batch_new_state = False
        self._batch_any_state = False
        #: until the streams are configured, a lockstep simulator waits for an answer to every state-bearing
        #: datagram, complete state or not (the sequence clears this once one state source streams)
        self.answer_any_state = True
        self._loop: asyncio.AbstractEventLoop | None = None
        self._t0 = clock()
        self._ts_pending: dict[int, float] = {}

    # -- life cycle ---------------------------------------------------------------------------------------
    async def open(self, refused_wait_s: float = 20.0) -> "MavlinkVehicle":
        """Open the link; a TCP autopilot that is still starting (connection refused: ArduCopter SITL listens
        ~1-2 s after its start) is retried for ``refused_wait_s`` wall seconds before the error is raised."""
        self._loop = asyncio.get_running_loop()
        self._changed = asyncio.Event()
        end = time.monotonic() + refused_wait_s
        while True:
            try:
                await self.conn.open()
                return self
            except ConnectionRefusedError:
                if time.monotonic() >= end:
                    raise ConnectionRefusedError(f"{self.url}: connection refused for {refused_wait_s:g} s (is the "
                                                 "autopilot running and listening there?)") from None
                log.info("%s: connection refused, retrying (autopilot starting?)", self.url)
                await asyncio.sleep(0.5)

    async def close(self) -> None:
        await self.conn.close()

    @property
    def stats(self):
        return self.conn.stats

    # -- receiving: store, never block --------------------------------------------------------------------
    def _on_message(self, msg, t_rx: float) -> None:
        kind = msg.get_type()
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type in (MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER):
                return  # a GCS or another companion: not the autopilot
            if self.target_system is None:
                self.target_system, self.target_component = src_sys, src_comp
                if self.profile is None:
                    self.profile = profile_for_autopilot(msg.autopilot)
                log.info("autopilot found: system %d component %d, autopilot %d (%s)", src_sys, src_comp,
                         msg.autopilot, self.profile.name if self.profile else "unknown")
            if src_sys != self.target_system or src_comp != self.target_component:
                return
            self.heartbeat = Heartbeat(src_sys, src_comp, msg.autopilot, msg.type, msg.base_mode, msg.custom_mode,
                                       msg.system_status, t_rx)
            self.heartbeats += 1
        elif self.target_system is not None and src_sys != self.target_system:
            return  # another system on the link
        elif kind in ("ODOMETRY", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ATTITUDE"):
            if self._state_batch(msg.get_msgId()):
                st = self.assembler.handle(msg, t_rx)
                if st is not None:
                    self.states += 1
                    self._batch_new_state = True
                    if kind == "ODOMETRY":
                        self._watch_frame(st, t_rx, int(msg.quality), msg.pose_covariance[0],
                                          msg.pose_covariance[6], int(msg.reset_counter))
                    else:
                        self._watch_frame(st, t_rx)
            return  # the loop is woken by the batch, the sequence by the clock
        elif kind == "COMMAND_ACK":
            fut = self._acks.get(int(msg.command))
            if fut is not None and not fut.done():
                if int(msg.result) == 5:  # IN_PROGRESS: wait for the final one
                    return
                fut.set_result(int(msg.result))
        elif kind == "PARAM_VALUE":
            name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else \
                msg.param_id.decode(errors="replace").rstrip("\x00")
            fut = self._params.get(name)
            if fut is not None and not fut.done():
                fut.set_result(decode_param_value(msg.param_value, msg.param_type,
                                                  bytewise=self.profile is not None and self.profile.name == "px4"))
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = int(msg.landed_state)
        elif kind == "HOME_POSITION":
            if all(map(math.isfinite, (msg.x, msg.y, msg.z))):
                self.home = (float(msg.x), float(msg.y), float(msg.z))
        elif kind in ("ESTIMATOR_STATUS", "EKF_STATUS_REPORT"):
            self.estimator.on_status(kind, int(msg.flags), self._status_time(t_rx))
        elif kind == "GPS_GLOBAL_ORIGIN":
            self.estimator.on_origin(msg.latitude, msg.longitude, msg.altitude)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            st = StatusText(t_rx, int(msg.severity), text.rstrip("\x00"))
            self.statustexts.append(st)
            if self.on_statustext is not None:
                self.on_statustext(st)
        elif kind == "TIMESYNC":
            self._on_timesync(msg, t_rx)
        self._changed.set()

    def _status_time(self, t_rx: float) -> float:
        return t_rx if self.status_clock is None else self.status_clock()

    def estimate_verdict(self):
        """The estimator's verdict now, on the estimator's time base (offboard/link/estimator.py)."""
        return self.estimator.verdict(self.clock() if self.status_clock is None else self.status_clock())

    def _watch_frame(self, st, t_rx: float, quality: int | None = None, var_x: float = math.nan,
                     var_y: float = math.nan, reset_counter: int | None = None) -> None:
        """The estimator's health and local-frame resets, from each new state (ODOMETRY: its quality, pose
        variances [m^2] and reset counter; other sources: None)."""
        if quality is not None:
            self.estimator.on_odometry(quality, (var_x, 0.0, 0.0, 0.0, 0.0, 0.0, var_y), self._status_time(t_rx))
        r = self.frame_resets.update(st.t, st.p, st.v, reset_counter)
        if r is not None:
            log.info("local frame reset at t=%.3f s: %s, jump %s m", r.t, r.why, r.delta.round(3).tolist())
            if self.on_frame_reset is not None:
                self.on_frame_reset(r)

    def _state_batch(self, msg_id: int) -> bool:
        """A state-bearing message joins this datagram's batch; True if it is one to assemble a state from."""
        self._batch_any_state = True
        if not self._batch_pending:
            self._batch_pending = True
            self._loop.call_soon(self._batch_done)
        if msg_id == mavlink2.MAVLINK_MSG_ID_ATTITUDE:
            return False
        # one source only: never a pose from one message and an attitude from another
        return self.profile is None or msg_id in self.profile.state_streams

    def _odometry_frame(self, frame: bytes, t_rx: float):
        """The link's fast path for ODOMETRY (the raw frame; convert.StateAssembler.odometry_frame)."""
        if self.target_system is None or frame[5] != self.target_system:
            return None  # not (yet) our autopilot's: the generic path decides
        if self.profile is not None and mavlink2.MAVLINK_MSG_ID_ODOMETRY not in self.profile.state_streams:
            return None
        st = self.assembler.odometry_frame(frame, t_rx)
        if st is NOT_HANDLED:
            return None
        if st is BAD_CRC:
            return False
        self._state_batch(mavlink2.MAVLINK_MSG_ID_ODOMETRY)
        if st is not None:
            self.states += 1
            self._batch_new_state = True
            self._watch_frame(st, t_rx, *self.assembler.odometry_extra)
        return True

    def _batch_done(self) -> None:
        if not self._batch_pending:
            return
        self._batch_pending = False
        new, anything = self._batch_new_state, self._batch_any_state
        self._batch_new_state = self._batch_any_state = False
        if new:
            self.state_batches += 1
        if (new or (anything and self.answer_any_state)) and self.on_state_batch is not None:
            self.on_state_batch()
        self._changed.set()

    def _on_timesync(self, msg, t_rx: float) -> None:
        if int(msg.tc1) == 0:  # a request: answer with our time [ns], ts1 echoed
            reply = mavlink2.MAVLink_timesync_message(int((self.clock() - self._t0) * 1e9), int(msg.ts1))
            self.conn.send(reply)
            self.timesync.answered += 1
            return
        sent = self._ts_pending.pop(int(msg.ts1), None)
        if sent is None:
            return
        if self.time_base is not self.clock:
            t_rx = self.time_base()
        self.delay.add_timesync(sent, t_rx, msg.tc1 * 1e-9)
        rtt = t_rx - sent
        ts = self.timesync
        ts.replies += 1
        ts.rtt_s.append(rtt)
        if len(ts.rtt_s) > 1000:
            del ts.rtt_s[:500]
        offset = msg.tc1 * 1e-9 - (sent + 0.5 * rtt)
        ts.offset_s = offset if ts.offset_s is None else ts.offset_s + 0.2 * (offset - ts.offset_s)

    # -- the autopilot's view ------------------------------------------------------------------------------
    @property
    def found(self) -> bool:
        return self.heartbeat is not None

    @property
    def mode(self) -> str | None:
        hb = self.heartbeat
        if hb is None or self.profile is None:
            return None
        return self.profile.mode_name(hb.custom_mode, hb.base_mode)

    @property
    def armed(self) -> bool:
        hb = self.heartbeat
        return bool(hb is not None and hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def state(self):
        return self.assembler.latest

    @property
    def state_rx(self) -> float:
        return self.assembler.latest_rx


    # -- sending -------------------------------------------------------------------------------------------
    def time_boot_ms(self) -> int:
        return int((self.clock() - self._t0) * 1000)

    def send_setpoint(self, rates, thrust_n: float, thrust_model: ThrustModel, *, timesync: bool = False) -> bool:
        """SET_ATTITUDE_TARGET body rates [rad/s] + thrust [N] (normalized by `thrust_model`); with `timesync`
        a TIMESYNC request rides in the same datagram (it then meets exactly the setpoint's uplink delay)."""
        msg = attitude_target(rates, thrust_n, thrust_model, time_boot_ms=self.time_boot_ms(),
                              target_system=self.target_system or 0, target_component=self.target_component)
        if timesync:
            return self.conn.send_frames((msg, self._timesync_request()))
        return self.conn.send(msg)

    def send_position_target(self, ref) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED of a reference sample (the autopilot-position baseline)."""
        msg = position_target(ref, time_boot_ms=self.time_boot_ms(), target_system=self.target_system or 0,
                              target_component=self.target_component)
        return self.conn.send(msg)

    def send_heartbeat(self) -> None:
        self.conn.send(mavlink2.MAVLink_heartbeat_message(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                                          MAV_STATE_ACTIVE, 3))

    def _timesync_request(self):
        now = self.time_base()
        ts1 = int((self.clock() - self._t0) * 1e9) or 1
        while ts1 in self._ts_pending:
            ts1 += 1
        self._ts_pending[ts1] = now
        if len(self._ts_pending) > 20:
            self._ts_pending.pop(next(iter(self._ts_pending)))
        self.timesync.requests += 1
        return mavlink2.MAVLink_timesync_message(0, ts1)

    def send_timesync_request(self) -> None:
        self.conn.send(self._timesync_request())

    async def run_services(self, stop: asyncio.Event, *, heartbeat_hz: float = 1.0, timesync_hz: float = 10.0):
        """HEARTBEAT at 1 Hz and TIMESYNC requests at 10 Hz (the rate PX4 sends its own at) of wall time, until
        `stop` is set.  A request is 22 bytes on the wire: 10 Hz is 0.4 % of a 57600 baud radio."""
        tick_hz = max(heartbeat_hz, timesync_hz if timesync_hz > 0 else 0.0)
        period = 1.0 / tick_hz
        every_hb = max(1, round(tick_hz / heartbeat_hz))
        every_ts = max(1, round(tick_hz / timesync_hz)) if timesync_hz > 0 else 0
        n = 0
        while not stop.is_set():
            if n % every_hb == 0:
                self.send_heartbeat()
            if every_ts and n % every_ts == 0 and self.found and not self.timesync_by_loop:
                self.send_timesync_request()
            n += 1
            try:
                await asyncio.wait_for(stop.wait(), period)
            except asyncio.TimeoutError:
                pass

    def _command_msg(self, command: int, params, confirmation: int = 0):
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        return mavlink2.MAVLink_command_long_message(self.target_system or 0, self.target_component, command,
                                                     confirmation, *p[:7])

    async def _request(self, pending: dict, key, make_msg, timeout: float, resends: int, what: str):
        """Send make_msg(attempt), await the future the receive path resolves under pending[key]; resend on
        timeout; LinkTimeout(what) after 1 + resends tries."""
        for attempt in range(resends + 1):
            fut = self._loop.create_future()
            pending[key] = fut
            self.conn.send(make_msg(attempt))
            try:
                return await asyncio.wait_for(fut, timeout)
            except asyncio.TimeoutError:
                continue
            finally:
                if pending.get(key) is fut:
                    del pending[key]
        raise LinkTimeout(f"{what} after {resends + 1} tries")

    async def command(self, command: int, *params, timeout: float = 1.0, resends: int = 2) -> int:
        """COMMAND_LONG and its COMMAND_ACK result (MAV_RESULT); resent (confirmation + 1) when no ACK comes
        within `timeout` wall seconds; LinkTimeout after 1 + resends tries."""
        if self.target_system is None:
            raise LinkTimeout("no autopilot found yet")
        return await self._request(self._acks, command, lambda a: self._command_msg(command, params, a), timeout,
                                   resends, f"no COMMAND_ACK for command {command}")

    def send_command_nowait(self, command: int, *params) -> None:
        """Fire-and-forget COMMAND_LONG (used for a last-ditch hand-back)."""
        if self.target_system is not None:
            self.conn.send(self._command_msg(command, params))

    async def set_mode(self, mode: str, **kw) -> int:
        p1, p2, p3 = self.profile.set_mode_params(mode)
        return await self.command(MAV_CMD_DO_SET_MODE, p1, p2, p3, **kw)

    def set_mode_nowait(self, mode: str) -> None:
        p1, p2, p3 = self.profile.set_mode_params(mode)
        self.send_command_nowait(MAV_CMD_DO_SET_MODE, p1, p2, p3)

    async def arm(self, arm: bool = True, *, force: bool = False, **kw) -> int:
        return await self.command(MAV_CMD_COMPONENT_ARM_DISARM, 1.0 if arm else 0.0, 21196.0 if force else 0.0,
                                  **kw)

    async def set_message_interval(self, msg_id: int, rate_hz: float, **kw) -> int:
        """rate_hz > 0: that rate; 0: the autopilot's default; < 0: stop the stream."""
        interval = -1.0 if rate_hz < 0 else (0.0 if rate_hz == 0 else 1e6 / rate_hz)
        return await self.command(MAV_CMD_SET_MESSAGE_INTERVAL, float(msg_id), interval, **kw)

    async def get_param(self, name: str, *, timeout: float = 1.0, resends: int = 2) -> float:
        return await self._request(self._params, name, lambda a: mavlink2.MAVLink_param_request_read_message(
            self.target_system or 0, self.target_component, name.encode(), -1), timeout, resends,
            f"parameter {name}: no PARAM_VALUE")

    async def set_param(self, name: str, value: float, *, param_type: int = mavlink2.MAV_PARAM_TYPE_INT32,
                        timeout: float = 1.0, resends: int = 2) -> float:
        """PARAM_SET and the PARAM_VALUE echo (the value the autopilot now holds)."""
        return await self._request(self._params, name, lambda a: mavlink2.MAVLink_param_set_message(
            self.target_system or 0, self.target_component, name.encode(), float(value), param_type), timeout,
            resends, f"parameter {name}: no PARAM_VALUE after setting it")

    def result_name(self, result: int) -> str:
        return MAV_RESULT_NAMES.get(int(result), str(result))


def rtt_summary(ts: TimesyncStats) -> dict:
    r = sorted(ts.rtt_s)
    if not r:
        return {"requests": ts.requests, "replies": 0, "answered": ts.answered}
    return {"requests": ts.requests, "replies": ts.replies, "answered": ts.answered,
            "rtt_ms_p50": 1e3 * r[len(r) // 2], "rtt_ms_max": 1e3 * r[-1]}


__all__ = ["MavlinkVehicle", "Heartbeat", "StatusText", "LinkTimeout", "rtt_summary", "MAV_RESULT_NAMES"]
