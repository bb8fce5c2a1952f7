"""The flight sequence: a small state machine from connecting to handing the vehicle back.

    connect -> configure -> preflight (estimate, state rate) -> prestream -> mode -> arm -> anchor -> fly (plan) -> handback
      -> landing -> done
                                 any refusal: bounded retries, then "refused" with the reason
                  a fault, SIGINT/SIGTERM: -> failsafe/abort -> hold (or silence) -> handback -> landing -> done

Per autopilot (offboard/link/profiles.py):

* **PX4**: stream setpoints first (the stream must run > 2 Hz for more than a second), DO_SET_MODE(1, 6, 0)
  confirmed by HEARTBEAT.custom_mode (never by the ACK alone), arm, the controller flies the take-off and the
  mission, then AUTO.LAND (or AUTO.LOITER) confirmed by HEARTBEAT, and the vehicle disarms on the ground.
* **ArduPilot**: read GUID_OPTIONS and refuse to fly unless bit 3 ("SetAttitudeTarget interprets Thrust As
  Thrust") is set -- or set it when told to; GUIDED (or GUIDED_NOGPS), arm (PreArm refusals such as "Need
  Position Estimate" are retried, bounded), the same flight, then LAND (or LOITER).

Start-up on a real estimator: before planning, the sequence waits (``estimate_wait_s``, telling the user what is
missing every few seconds) for a valid, converged estimate -- PX4 ESTIMATOR_STATUS / ArduPilot EKF_STATUS_REPORT
flags, ODOMETRY quality and position variance (offboard/link/estimator.py) -- and for the first state (ArduCopter
sends no LOCAL_POSITION_NED before its EKF has an origin).  An autopilot that reports no estimator status is
flown on its own arming checks.  The plan checked before arming is provisional: it is rebuilt (anchored) from
the state at arming, with home = the take-off point, because the local frame moves while the estimator
converges.  An estimator reset during the flight (ODOMETRY reset_counter, or a position step no vehicle makes)
shifts the reference and home with the frame (``FlightPlan.shift``) and is logged; the tracking failsafe never
sees the jump.

Every request is retried a bounded number of times with the autopilot's own words (its STATUSTEXT) in the
message; every wait has a vehicle-time limit and a wall-time cap, so nothing hangs silently.  The vehicle is
never left in OFFBOARD/GUIDED without setpoints: the stream stops only after the hand-back mode is confirmed
(or when the state is stale, when a blind setpoint would be worse than the autopilot's own failsafe).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from offboard.link.profiles import GUID_OPTIONS_THRUST_AS_THRUST, PX4
from offboard.link.vehicle import LinkTimeout
from offboard.math.rotations import quat_to_euler
from offboard.runtime.liftoff import Liftoff
from offboard.runtime.safety import Fault, check_plan
from offboard.trajectory import Hover

log = logging.getLogger("offboard.sequence")

ACCEPTED = 0
ESTIMATOR_STATUS = 230
EKF_STATUS_REPORT = 193
GPS_GLOBAL_ORIGIN = 49
EXTENDED_SYS_STATE = 245
HOME_POSITION = 242
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_NAV_TAKEOFF = 22


class SequenceError(Exception):
    """A refusal or a failure that ends the flight; the message says what and why."""


class _Stop(Exception):
    """A fault or an abort request interrupted the sequence."""


@dataclass
class SequenceOptions:
    """end / on_fault: 'land' or 'hold' (the hand-back mode at the end and after a fault or SIGINT);
    *_tries: bounded retries; times in vehicle seconds unless named *_wall_s."""

    end: str = "land"
    on_fault: str = "land"
    lockstep: bool = False
    mode_tries: int = 5
    arm_tries: int = 30
    arm_retry_s: float = 2.0
    confirm_s: float = 3.0
    retry_s: float = 1.0
    handback_tries: int = 10
    set_guid_options: bool = False
    guided_nogps: bool = False
    discover_wall_s: float = 15.0
    first_state_wall_s: float = 10.0
    land_timeout_s: float = 120.0
    disarm_after_landed_s: float = 5.0
    prestream_s: float | None = None
    estimate_wait_s: float = 120.0  # PX4 SIH needs ~37 s from boot, ArduCopter ~43 s
    estimate_report_s: float = 5.0  # how often the wait says what is still missing
    no_status_s: float = 2.0  # no estimator status this long after asking: rely on the arming checks
    liftoff: bool = True  # from the ground: level rates + thrust ramp until airborne (runtime/liftoff.py)
    #: the slowest state stream the controller is flown on [Hz] (vehicle time): PX4's default ODOMETRY stream
    #: (~30 Hz, what a lost or refused SET_MESSAGE_INTERVAL leaves) limit-cycles the attitude under 10 % packet
    #: loss (docs/realtime.md, "State rate"); real PX4 SIH sends ~124 Hz when 250 Hz is asked, ArduCopter ~170 Hz
    min_state_hz: float = 50.0
    state_rate_window_s: float = 1.0  # the state rate is measured over at least this long
    state_rate_tries: int = 3  # measurements (each after asking for the streams again) before refusing

    def __post_init__(self):
        for name in ("end", "on_fault"):
            if getattr(self, name) not in ("land", "hold"):
                raise ValueError(f"{name} must be 'land' or 'hold', got {getattr(self, name)!r}")


class FlightSequence:
    """Drives one flight (see the module docstring).

    vehicle: the backend (offboard/link/vehicle.py); loop: the ControlLoop; make_plan(p, yaw, on_ground, home)
    -> FlightPlan; limits: the SafetyLimits (for the plan check); say(text): user-visible messages.
    """

    def __init__(self, vehicle, loop, make_plan, limits, options: SequenceOptions | None = None, say=None):
        self.vehicle = vehicle
        self.loop = loop
        self.make_plan = make_plan
        self.limits = limits
        self.opt = options or SequenceOptions()
        self._say = say or (lambda text: None)
        self.phase = "connect"
        self.events: list[dict] = []
        self.plan = None
        self.home = None
        self.fault: Fault | None = None
        self.faults: list[Fault] = []
        self.abort_reason: str | None = None
        self.outcome = "running"
        self.failure: str | None = None
        self.handed_back_to: str | None = None
        self.final_mode: str | None = None
        self.final_armed: bool | None = None
        self.t_plan_start: float | None = None
        self.plan_id: int | None = None  # the loop's id of the flight plan (other ids: holds)
        self._wake = asyncio.Event()
        self._in_flight = False  # we may have the vehicle in OFFBOARD/GUIDED: a hand-back is owed
        self._airborne_start = False
        self._force_exit = False
        self.resets: list = []  # FrameReset (offboard/link/estimator.py) seen while we had a plan
        self.estimate_wait_s: float | None = None  # how long the start-up waited for the estimate
        self.state_rate_hz: float | None = None  # the state rate measured before take-off [Hz, vehicle time]
        self._rate_mark: tuple[float, int] | None = None
        if hasattr(vehicle, "on_frame_reset"):
            vehicle.on_frame_reset = self.on_frame_reset

    # -- reporting ------------------------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.events.append({"t_wall": time.time(), "t": self.loop.now(), "phase": self.phase, "text": text})
        log.info("%s", text)
        self._say(text)

    def _enter(self, phase: str) -> None:
        self.phase = phase
        self.events.append({"t_wall": time.time(), "t": self.loop.now(), "phase": phase, "text": f"-> {phase}"})

    # -- external events ----------------------------------------------------------------------------------
    def on_fault(self, fault: Fault) -> None:
        """A fault seen by the loop or the sequence: the first one ends the flight, every one is reported."""
        if any(f.kind == fault.kind for f in self.faults):
            return
        self.faults.append(fault)
        if self.fault is None:
            self.fault = fault
            self._wake.set()
        else:
            self.say(f"also: {fault}")

    def on_frame_reset(self, reset) -> None:
        """The autopilot's local frame jumped by reset.delta (called in the receive path, before the loop steps on
        the jumped state): move the reference and home with it -- the vehicle did not move -- and log it."""
        self.resets.append(reset)
        if self.plan is None:
            return
        self.plan.shift(reset.delta)
        if self.home is not None:
            self.home = self.home + reset.delta
            self.loop.home = self.home
        self.say(f"estimator reset ({reset.why}): local frame moved by {np.round(reset.delta, 3).tolist()} m; "
                 "reference and home re-anchored")

    def request_abort(self, reason: str) -> None:
        if self.abort_reason is None:
            self.abort_reason = reason
            self._wake.set()
        else:
            self._force_exit = True
            self._wake.set()

    def _interrupted(self) -> bool:
        return self.fault is not None or self.abort_reason is not None

    def _check(self) -> None:
        if self._interrupted():
            raise _Stop()

    # -- waiting --------------------------------------------------------------------------------------------
    async def _wait(self, pred, timeout_s: float, *, interruptible: bool = True, wall_s: float | None = None):
        """Wait until pred() holds, for timeout_s of loop time (vehicle time in lockstep) and at most wall_s
        of wall time (default 3 x timeout + 5 s); True if it held."""
        t_end = self.loop.now() + timeout_s
        wall_end = time.monotonic() + (3.0 * timeout_s + 5.0 if wall_s is None else wall_s)
        while True:
            if pred():
                return True
            if interruptible:
                self._check()
            if self._force_exit:
                raise _Stop()
            if self.loop.now() >= t_end or time.monotonic() >= wall_end:
                return bool(pred())
            await self.vehicle.changed(0.05)

    async def _sleep(self, dt: float, *, interruptible: bool = True) -> None:
        await self._wait(lambda: False, dt, interruptible=interruptible)

    def _last_text(self, since: int) -> str:
        texts = self.vehicle.statustexts[since:]
        return f' ("{texts[-1].text}")' if texts else ""

    # -- the sequence ---------------------------------------------------------------------------------------
    async def run(self) -> str:
        try:
            try:
                await self._connect()
                await self._configure()
                await self._preflight()
                await self._prestream()
                await self._take_control()
                await self._anchor()
                await self._fly()
                await self._handback(self.opt.end, "mission complete")
                await self._landing()
                self.outcome = "completed"
            except _Stop:
                await self._safe_end()
            except SequenceError as exc:
                self.failure = str(exc)
                self.say(f"REFUSED: {exc}")
                self.outcome = "refused"
                if self._in_flight:
                    await self._safe_end(refused=True)
        except _Stop:
            self.say("forced exit: hand-back requested without waiting for confirmation")
            self._last_ditch()
            self.outcome = self.outcome if self.outcome != "running" else "aborted"
        finally:
            self.final_mode = self.vehicle.mode
            self.final_armed = self.vehicle.armed
            self._enter("done")
        return self.outcome

    async def _connect(self) -> None:
        self._enter("connect")
        v = self.vehicle
        if not await self._wait(lambda: v.found, self.opt.discover_wall_s, wall_s=self.opt.discover_wall_s):
            raise SequenceError(f"no HEARTBEAT from an autopilot on {v.url} within {self.opt.discover_wall_s:g} s "
                                "(is it running, and does it send to this address?)")
        if v.profile is None:
            raise SequenceError(f"autopilot type {v.heartbeat.autopilot} is neither PX4 (12) nor ArduPilot (3)")
        b = self._baseline
        if b is not None and b.autopilot != v.profile.name:
            raise SequenceError(f"--controller {b.name} is {b.autopilot}'s own position controller, but this "
                                f"autopilot is {v.profile.name}: use --controller {v.profile.name}")
        self.say(f"connected to {v.profile.name} (system {v.target_system}, component {v.target_component}), "
                 f"mode {v.mode}, {'armed' if v.armed else 'disarmed'}")

    async def _configure(self) -> None:
        self._enter("configure")
        v, p = self.vehicle, self.vehicle.profile
        rate = self.loop.rate_hz
        await self._ask_state_streams(rate)
        # one state source: in lockstep the others would make the mock wait for answers we owe; in real time
        # they only cost parsing (the rates are per link: nobody else listens to ours)
        for mid in p.other_state_streams:
            try:
                await v.set_message_interval(mid, -1)
            except LinkTimeout:
                pass
        status = ESTIMATOR_STATUS if p is PX4 else EKF_STATUS_REPORT
        for mid, hz in ((EXTENDED_SYS_STATE, 5.0), (status, 5.0)):
            try:
                await v.set_message_interval(mid, hz)
            except LinkTimeout:
                pass
        for mid in (HOME_POSITION, GPS_GLOBAL_ORIGIN):
            try:
                await v.command(MAV_CMD_REQUEST_MESSAGE, float(mid), timeout=0.5, resends=1)
            except LinkTimeout:
                pass
        if not await self._wait(lambda: v.state is not None or self._estimate().ready is False,
                                self.opt.first_state_wall_s, wall_s=self.opt.first_state_wall_s):
            names = " + ".join(str(m) for m in p.state_streams)
            raise SequenceError(f"no vehicle state (message {names}) within {self.opt.first_state_wall_s:g} s"
                                f"{'; rejected: ' + str(v.assembler.rejected) if v.assembler.rejected else ''}")
        v.answer_any_state = False
        self._rate_mark = (self.loop.now(), v.state_batches)
        self.say(f"state from {v.assembler.source or ' + '.join(str(m) for m in p.state_streams)} at {rate:g} Hz "
                 "requested")

    def _estimate(self):
        """The estimator's verdict now (offboard/link/estimator.py); None-ready for a backend without one."""
        v = self.vehicle
        est = getattr(v, "estimator", None)
        if est is None:
            from offboard.link.estimator import Verdict

            return Verdict(None, f"the {v.backend} backend does not report estimator status")
        if hasattr(v, "estimate_verdict"):
            return v.estimate_verdict()
        return est.verdict(getattr(v, "clock", time.monotonic)())

    async def _wait_estimate(self) -> None:
        """Wait for a valid, converged estimate and a state (see the module docstring); say so on the terminal."""
        v = self.vehicle
        t0 = self.loop.now()
        wall0 = time.monotonic()
        last_say, last_why = -math.inf, None
        while True:
            self._check()
            vd = self._estimate()
            waited = self.loop.now() - t0
            if v.state is not None and vd.ready:
                self.estimate_wait_s = waited
                self.say(f"estimate valid and converged{f' after waiting {waited:.1f} s' if waited > 0.5 else ''}: "
                         f"{vd.why}")
                return
            if vd.ready is None and v.state is not None and waited >= self.opt.no_status_s:
                self.estimate_wait_s = waited
                self.say(f"{vd.why}: relying on its arming checks for the estimate")
                return
            if waited >= self.opt.estimate_wait_s or time.monotonic() - wall0 > 1.5 * self.opt.estimate_wait_s + 5:
                what = vd.why if v.state is not None or vd.ready is False else "no vehicle state"
                if v.state is None:
                    what += f"; no state ({' + '.join(str(m) for m in v.profile.state_streams)}) yet"
                raise SequenceError(f"no valid, converged estimate within {self.opt.estimate_wait_s:g} s: {what}")
            if vd.ready is not None or v.state is None:
                why = vd.why + ("" if v.state is not None else "; no local position yet")
                key = (vd.key, v.state is None)
                if waited - last_say >= self.opt.estimate_report_s or (key != last_why and waited - last_say >= 1.0):
                    self.say(f"waiting for a valid, converged estimate ({waited:.0f} s): {why}")
                    last_say, last_why = waited, key
            await v.changed(0.1)

    async def _check_state_rate(self) -> None:
        """Measure the rate new states arrive at (over the time since the streams were configured, at least
        ``state_rate_window_s``); below ``min_state_hz`` ask for the streams again and measure again, at most
        ``state_rate_tries`` times, then refuse to take off: a lost or refused SET_MESSAGE_INTERVAL leaves the
        autopilot's default stream (PX4: ODOMETRY at ~30 Hz), too slow for the attitude gains."""
        v, p = self.vehicle, self.vehicle.profile
        asked = self.loop.rate_hz
        need = min(self.opt.min_state_hz, asked)
        names = v.assembler.source or " + ".join(str(m) for m in p.state_streams)
        t0, n0 = self._rate_mark if self._rate_mark is not None else (self.loop.now(), v.state_batches)
        for attempt in range(1, self.opt.state_rate_tries + 1):
            left = t0 + self.opt.state_rate_window_s - self.loop.now()
            if left > 0:
                await self._sleep(left)
            dt = self.loop.now() - t0
            hz = self.state_rate_hz = (v.state_batches - n0) / dt if dt > 0 else 0.0
            if hz >= need:
                self.say(f"state at {hz:.0f} Hz ({asked:g} Hz asked, over {dt:.1f} s)")
                return
            if attempt == self.opt.state_rate_tries:
                break
            self.say(f"warning: the state ({names}) arrives at {hz:.0f} Hz, {asked:g} Hz asked and at least "
                     f"{need:g} Hz needed: asking again ({attempt}/{self.opt.state_rate_tries - 1})")
            await self._ask_state_streams(asked)
            await self._sleep(0.1)  # the new interval takes effect, then a fresh measurement
            t0, n0 = self.loop.now(), v.state_batches
        raise SequenceError(f"the state ({names}) arrives at {self.state_rate_hz:.0f} Hz after asking {self.opt.state_rate_tries} "
                            f"times for {asked:g} Hz; the controller needs at least {need:g} Hz (a link whose data "
                            "rate caps the streams? PX4: MAV_<n>_RATE; ArduPilot: SERIALn_BAUD)")

    async def _ask_state_streams(self, rate_hz: float) -> None:
        """SET_MESSAGE_INTERVAL for each of the profile's state streams; a refusal or silence is said, not raised
        (the state rate check before take-off decides)."""
        v = self.vehicle
        for mid in v.profile.state_streams:
            try:
                res = await v.set_message_interval(mid, rate_hz)
            except LinkTimeout:
                res = None
            if res != ACCEPTED:
                self.say(f"warning: SET_MESSAGE_INTERVAL({mid}, {rate_hz:g} Hz) -> "
                         f"{'no answer' if res is None else v.result_name(res)}")

    @property
    def _baseline(self):
        """The autopilot-position baseline flying (offboard/control/autopilot_position.py), or None."""
        ctl = getattr(self.loop, "controller", None)
        return ctl if getattr(ctl, "sends_position_target", False) else None

    async def _takeoff_command(self) -> float | None:
        """ArduCopter GUIDED keeps a landed vehicle on the ground under position targets: take off with
        MAV_CMD_NAV_TAKEOFF to the plan's climb height (no setpoints meanwhile), then the plan goes on from the
        end of its climb.  Returns that plan time [s], or None when there is nothing to climb."""
        climb = self.plan.segment("climb")
        if climb is None or self._airborne_start:
            return None
        v = self.vehicle
        top = self.plan.sample(climb.start + climb.duration).p
        height = float(self.home[2] - top[2])
        if self.opt.lockstep:  # the bundled mock waits for an answer to every state: an empty position target
            self.loop.last_target = None
            self.loop.hold()
        else:  # no setpoint at all while the autopilot takes off (a target now could keep it on the ground)
            self.loop.silent()
        mark = len(v.statustexts)
        try:
            res = await v.command(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0, height)
        except LinkTimeout:
            res = None
        if res != ACCEPTED:
            raise SequenceError(f"MAV_CMD_NAV_TAKEOFF to {height:.1f} m: "
                                f"{'no COMMAND_ACK' if res is None else v.result_name(res)}{self._last_text(mark)}")
        self.say(f"take-off by the autopilot (MAV_CMD_NAV_TAKEOFF, {height:.1f} m)")
        ok = await self._wait(lambda: v.state is not None and self.home[2] - v.state.p[2] >= height - 0.15,
                              climb.duration + 15.0)
        if not ok:
            raise SequenceError(f"the take-off did not reach {height:.1f} m within {climb.duration + 15.0:.0f} s")
        return climb.start + climb.duration

    async def _liftoff(self) -> float | None:
        """Level rates and a thrust ramp until the estimate is off the ground (offboard/runtime/liftoff.py),
        then the plan time at which its climb reference is at the vehicle's height (None: no climb)."""
        climb = self.plan.segment("climb")
        if climb is None:
            return None
        v, loop = self.vehicle, self.loop
        setup = loop.controller.setup
        hover_n = setup.nominal_mass_kg * setup.gravity_m_s2
        t_max = min(float(loop.limits.thrust_n[1]), loop.thrust_model.to_newtons(1.0))
        phase = Liftoff(loop.now(), v.state.p, hover_n, t_max)
        self._enter("liftoff")
        loop.liftoff(phase)
        while not phase.airborne:
            self._check()
            if phase.timed_out(loop.now()):
                raise SequenceError(f"did not leave the ground within {phase.opt.timeout_s:.0f} s of the thrust ramp "
                                    f"(reached {phase.last_thrust_n:.1f} N of {t_max:.1f} N)")
            await v.changed(0.05)
        z = float(v.state.p[2])
        t_skip = climb.start
        for t in np.linspace(climb.start, climb.start + climb.duration, 200):
            if self.plan.sample(t).p[2] > z:
                t_skip = float(t)
            else:
                break
        self.say(f"off the ground at {phase.thrust_at_liftoff:.1f} N ({phase.thrust_at_liftoff / hover_n:.2f} x the "
                 f"hover thrust guess); the plan goes on {t_skip - climb.start:.2f} s into its climb")
        return t_skip

    def _on_ground(self) -> bool:
        v = self.vehicle
        og = v.on_ground
        if og is None:
            return not v.armed
        return og

    async def _preflight(self) -> None:
        self._enter("preflight")
        v = self.vehicle
        await self._wait_estimate()
        await self._check_state_rate()
        await self._wait(lambda: v.landed_state is not None and v.home is not None, 2.0, wall_s=3.0)
        st = v.state
        on_ground = self._on_ground()
        self._airborne_start = not on_ground
        if on_ground:
            home = st.p.copy()  # the take-off point (HOME_POSITION lags the estimate while it converges)
        elif v.home is not None:
            home = np.array(v.home, dtype=float)
        else:
            raise SequenceError("the vehicle is flying and sent no HOME_POSITION: cannot place the mission")
        self.home = home
        self.loop.home = home
        yaw = float(quat_to_euler(st.q)[2])
        # off the event loop: building and checking a plan takes ~0.2 s, the control loop keeps its rate
        self.plan = await asyncio.to_thread(self.make_plan, st.p.copy(), yaw, on_ground, home)
        why = await asyncio.to_thread(lambda: check_plan(self.plan.points(), home, self.limits))
        if why:
            raise SequenceError(why)
        segs = ", ".join(f"{s.name} {s.duration:.1f} s" for s in self.plan.segments)
        self.say(f"plan: {segs} (total {self.plan.duration:.1f} s); home {np.round(home, 2).tolist()}, "
                 f"{'on the ground' if on_ground else 'airborne'} (re-anchored at the state at arming)")
        p = v.profile
        if self._baseline is not None:
            self.say(f"the {p.name} position controller flies the plan (SET_POSITION_TARGET_LOCAL_NED: position, "
                     "velocity, acceleration, yaw): the baseline")
        elif p.thrust_param == "GUID_OPTIONS":
            await self._check_guid_options()

    async def _check_guid_options(self) -> None:
        v = self.vehicle
        try:
            val = int(round(await v.get_param("GUID_OPTIONS")))
        except LinkTimeout:
            raise SequenceError("ArduPilot did not answer a read of GUID_OPTIONS") from None
        if val & GUID_OPTIONS_THRUST_AS_THRUST:
            self.say(f"GUID_OPTIONS = {val}: bit 3 set, SET_ATTITUDE_TARGET thrust is thrust")
            return
        if not self.opt.set_guid_options:
            raise SequenceError(
                f"ArduPilot GUID_OPTIONS = {val}: bit 3 (value 8, 'SetAttitudeTarget interprets Thrust As Thrust') "
                "is not set, so ArduPilot would read our thrust as a climb-rate demand. Set GUID_OPTIONS to "
                f"{val | GUID_OPTIONS_THRUST_AS_THRUST} on the vehicle, or run with --set-guid-options")
        new = val | GUID_OPTIONS_THRUST_AS_THRUST
        try:
            got = int(round(await v.set_param("GUID_OPTIONS", float(new))))
        except LinkTimeout:
            raise SequenceError("ArduPilot did not confirm setting GUID_OPTIONS") from None
        if not got & GUID_OPTIONS_THRUST_AS_THRUST:
            raise SequenceError(f"ArduPilot kept GUID_OPTIONS = {got} after we set {new}")
        self.say(f"GUID_OPTIONS {val} -> {got} (bit 3: thrust is thrust)")

    async def _prestream(self) -> None:
        self._enter("prestream")
        v = self.vehicle
        if self._airborne_start:
            st = v.state
            self.loop.fly(Hover(st.p.copy(), float(quat_to_euler(st.q)[2])), reset=True)
        else:
            self.loop.idle()
        dt = self.opt.prestream_s if self.opt.prestream_s is not None else v.profile.prestream_s
        await self._sleep(dt)

    def _control_mode(self) -> str:
        p = self.vehicle.profile
        if p is not PX4 and self.opt.guided_nogps:
            return "GUIDED_NOGPS"
        return p.control_mode

    async def _request_mode(self, mode: str, tries: int, *, interruptible: bool = True, done=None) -> None:
        """Ask for ``mode`` until HEARTBEAT shows it (``tries`` requests); ``done()`` true ends it too: what the
        mode was asked for has happened (a hand-back to land: the vehicle is down and disarmed)."""
        v = self.vehicle
        why = ""
        needed = (lambda: True) if done is None else (lambda: not done())

        def not_needed() -> None:
            self.say(f"mode {mode} not confirmed, but not needed any more: landed and disarmed (now {v.mode})")

        for i in range(tries):
            if v.mode == mode:
                return
            if not needed():
                return not_needed()
            mark = len(v.statustexts)
            try:
                res = await v.set_mode(mode)
            except LinkTimeout:
                res = None
            if res == ACCEPTED:
                if await self._wait(lambda: v.mode == mode or not needed(), self.opt.confirm_s,
                                    interruptible=interruptible):
                    if v.mode == mode:
                        self.say(f"mode {mode} confirmed by HEARTBEAT")
                    else:
                        not_needed()
                    return
                why = f"ACCEPTED, but HEARTBEAT still shows {v.mode}{self._last_text(mark)}"
            else:
                why = ("no COMMAND_ACK" if res is None else v.result_name(res)) + self._last_text(mark)
            self.say(f"mode {mode} not entered: {why}; retry {i + 1}/{tries}")
            await self._sleep(self.opt.retry_s, interruptible=interruptible)
        raise SequenceError(f"mode {mode} not entered after {tries} requests: {why}")

    async def _take_control(self) -> None:
        self._enter("mode")
        self._in_flight = True
        await self._request_mode(self._control_mode(), self.opt.mode_tries)
        self._check()
        if not self.vehicle.armed:
            self._enter("arm")
            await self._arm()

    async def _arm(self) -> None:
        v = self.vehicle
        why = ""
        for i in range(self.opt.arm_tries):
            mark = len(v.statustexts)
            try:
                res = await v.arm(True)
            except LinkTimeout:
                res = None
            if res == ACCEPTED:
                if await self._wait(lambda: v.armed, self.opt.confirm_s):
                    self.say("armed (confirmed by HEARTBEAT)")
                    return
                why = f"ACCEPTED, but HEARTBEAT shows disarmed{self._last_text(mark)}"
            else:
                why = ("no COMMAND_ACK" if res is None else v.result_name(res)) + self._last_text(mark)
            if v.mode != self._control_mode():
                raise SequenceError(f"the vehicle left {self._control_mode()} (now {v.mode}) while arming: {why}")
            self.say(f"arming refused: {why}; retry {i + 1}/{self.opt.arm_tries}")
            await self._sleep(self.opt.arm_retry_s)
        raise SequenceError(f"arming refused {self.opt.arm_tries} times: {why}")

    async def _anchor(self) -> None:
        """Rebuild the plan from the state at arming (or at taking control, airborne): the estimate at connect is
        not where the vehicle is in the local frame by then (the frame moves while the estimator converges)."""
        self._enter("anchor")
        v = self.vehicle
        st = v.state
        on_ground = not self._airborne_start
        home = st.p.copy() if on_ground else self.home
        yaw = float(quat_to_euler(st.q)[2])
        n0 = len(self.resets)
        plan = await asyncio.to_thread(self.make_plan, st.p.copy(), yaw, on_ground, home)
        why = await asyncio.to_thread(lambda: check_plan(plan.points(), home, self.limits))
        if why:
            raise SequenceError(why)
        for r in self.resets[n0:]:  # a reset while the plan was being built: the state above is pre-reset
            plan.shift(r.delta)
            home = home + r.delta
        moved = float(np.linalg.norm(home - self.home)) if self.home is not None else 0.0
        self.plan, self.home = plan, home
        self.loop.home = home
        self.say(f"plan anchored at the state at {'arming' if on_ground else 'taking control'}: p "
                 f"{np.round(st.p, 2).tolist()} m, yaw {np.degrees(yaw):.1f} deg; home {np.round(home, 2).tolist()}"
                 f"{f' (the estimate moved {moved:.2f} m since the check)' if moved > 0.01 else ''}")

    async def _fly(self) -> None:
        self._enter("fly")
        v, loop, plan = self.vehicle, self.loop, self.plan
        t_skip = await self._takeoff_command() if self._baseline is not None and self._baseline.takeoff_command \
            else None
        if t_skip is None and self._baseline is None and self.opt.liftoff and not self._airborne_start:
            t_skip = await self._liftoff()
            self._enter("fly")
        self.plan_id = loop.fly(plan, reset=True, t0=None if t_skip is None else loop.now() - t_skip)
        self.t_plan_start = loop.t0
        self.say(f"flying the plan ({plan.duration:.1f} s)")
        mode = self._control_mode()
        while loop.now() - loop.t0 < plan.duration:
            self._check()
            if v.mode != mode:  # a failsafe, the pilot or a GCS took over: do not fight it, hand back
                self.on_fault(Fault("mode", f"the autopilot left {mode} (now {v.mode})", False))
                self._check()
            await v.changed(0.05)
            if self._force_exit:
                raise _Stop()

    async def _handback(self, how: str, why: str) -> None:
        self._enter("handback")
        mode = self.vehicle.profile.handback[how]
        self.say(f"{why}: handing back ({mode})")
        held = self.loop.mode == "fly"
        if held:
            self.loop.hold()
        v = self.vehicle
        # PX4 returns to the last armable user mode (OFFBOARD) once AUTO.LAND has disarmed: a request still being
        # retried then (lost answers) must not land a vehicle that is already down
        down = (lambda: v.armed is False and v.on_ground is not False) if mode == v.profile.handback["land"] else None
        try:
            await self._request_mode(mode, self.opt.handback_tries, interruptible=False, done=down)
        except SequenceError:
            if held and self.vehicle.state is not None:  # refused: we are still the ones flying it
                st = self.vehicle.state
                self.loop.fly(Hover(st.p.copy(), float(quat_to_euler(st.q)[2])), reset=False)
            raise
        self.handed_back_to = mode
        self._in_flight = False
        self.loop.keepalive()

    async def _landing(self) -> None:
        v = self.vehicle
        if self.handed_back_to != v.profile.handback["land"]:
            return
        self._enter("landing")
        if not v.armed:
            self.say("disarmed")
            return
        landed_at = None
        t_end = self.loop.now() + self.opt.land_timeout_s
        wall_end = time.monotonic() + 3.0 * self.opt.land_timeout_s + 10.0
        sent_disarm = False
        while v.armed:
            if self._force_exit:
                raise _Stop()
            if self.loop.now() > t_end or time.monotonic() > wall_end:
                raise SequenceError(f"the vehicle did not land and disarm within {self.opt.land_timeout_s:g} s "
                                    f"(it is in {v.mode}, {'armed' if v.armed else 'disarmed'})")
            if v.on_ground:
                landed_at = self.loop.now() if landed_at is None else landed_at
                if not sent_disarm and self.loop.now() - landed_at > self.opt.disarm_after_landed_s:
                    self.say("landed but still armed: disarming")
                    sent_disarm = True
                    try:
                        await v.arm(False)
                    except LinkTimeout:
                        pass
            else:
                landed_at = None
            await v.changed(0.1)
        self.say("landed and disarmed")

    async def _safe_end(self, refused: bool = False) -> None:
        v = self.vehicle
        if self.fault is not None:
            self._enter("failsafe")
            self.outcome = "failsafe" if not refused else self.outcome
            self.say(f"FAILSAFE: {self.fault}")
            how = self.opt.on_fault
        elif self.abort_reason is not None:
            self._enter("abort")
            self.outcome = "aborted" if not refused else self.outcome
            self.say(f"interrupted ({self.abort_reason}): controlled hand-back")
            how = self.opt.on_fault
        else:
            how = self.opt.on_fault
        if v.profile is None or (not self._in_flight and not v.profile.in_control(v.mode or "")):
            self.loop.keepalive()  # nothing of ours to hand back
            return
        if self.fault is not None and self.fault.blind:
            self.loop.silent()  # no state: the autopilot's own failsafe flies better than a blind setpoint
        elif v.state is not None:
            st = v.state
            self.loop.fly(Hover(st.p.copy(), float(quat_to_euler(st.q)[2])), reset=False)
            self.loop.check_envelope = False
        if not v.armed and self._on_ground():
            how = "hold"  # disarmed in OFFBOARD/GUIDED: switch to a mode that is not ours, nothing to land
        try:
            await self._handback(how, "failsafe" if self.fault else "abort")
        except SequenceError as exc:
            self.failure = (self.failure + "; " if self.failure else "") + f"hand-back failed: {exc}"
            self.say(f"hand-back failed: {exc}")
            return
        try:
            await self._landing()
        except SequenceError as exc:
            self.failure = (self.failure + "; " if self.failure else "") + str(exc)
            self.say(str(exc))

    def _last_ditch(self) -> None:
        v = self.vehicle
        if v.profile is None:
            return
        mode = v.profile.handback[self.opt.on_fault]
        for _ in range(3):
            v.set_mode_nowait(mode)


__all__ = ["FlightSequence", "SequenceOptions", "SequenceError"]
