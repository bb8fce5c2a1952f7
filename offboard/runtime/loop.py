"""The control loop: newest state -> Controller.update -> clamps -> SET_ATTITUDE_TARGET.

Three ways to step, one step:

* **real time, state-triggered** (default, ``trigger="state"``): a step runs as soon as a datagram has produced
  a new state -- inside the link's receive callback, no task switch, no timer between the state and its
  setpoint.  The step rate is held at ``rate_hz`` by a token bucket (``rate_hz`` tokens per second, at most
  ``burst`` in hand; a step takes one): states faster than the rate are merged (the newest is used once a
  token is there), and when no new state has come ``keepalive_periods`` periods after the last step, a
  *keepalive* step runs on the newest state (predicted forward by its age when prediction is on) and then
  one each period until a state comes.  So setpoints follow each state at once, their stream never exceeds
  ``rate_hz`` on average nor ``burst`` back to back, never stops while the state is late (the stale check
  still applies), and the controllers, which integrate their adaptation with the nominal dt = 1/rate_hz,
  see rate_hz steps per second whatever the autopilot's state rate (PX4 streams ODOMETRY at its estimator
  rate, ~half of 250 Hz on the real SITL).
* **real time, fixed timer** (``trigger="timer"``: the former behaviour): ticks at ``rate_hz`` on deadlines of
  the loop's clock (``time.monotonic``): deadline k is ``t_start + k / rate_hz`` -- never ``sleep(dt)`` after
  the work, so nothing drifts.  The asyncio sleep wakes up to ~1 ms late (the event loop's timer
  resolution); ``spin_s`` busy-waits the last part for a tighter period (it costs that much CPU per tick).  A
  tick that ends after the next deadline is an *overrun*; deadlines already missed are skipped (counted).
* **lockstep** (the bundled mock's lockstep mode): one step per received state batch, on *vehicle* time (the
  state's timestamp); the setpoint is the answer the mock waits for before it advances its physics.

The link callbacks only store the newest state (offboard/link/vehicle.py), so I/O never blocks a step and a
step never waits for I/O.  What a step sends is decided by the flight sequence through ``idle()``,
``fly(plan)``, ``keepalive()`` and ``silent()``; safety (offboard/runtime/safety.py) is checked on every
step and a fault is reported once to ``on_fault``.  The setpoint leaves first; the step's log row, envelope
check and statistics are written after it.

Measured (``LoopStats``, see ``summary()``): state-to-setpoint latency (a new state's datagram received ->
the first setpoint computed from it handed to the socket; keepalive steps and timer ticks on a state already
used are not answers to it and not counted), the state age at the step, compute and thread CPU time per step, the
prediction horizon; the period: in state-triggered mode the *period jitter* is, for consecutive steps on
consecutive new states, |(interval between the two setpoints) - (interval between the two states'
arrivals)| -- the timing noise the loop adds to the state stream, 0 for a loop that answers every state
after the same delay (the stream's own jitter is the link's and the autopilot's, reported as
``state_interval_ms``); in timer mode it is |tick period - 1/rate_hz|, with tick lateness, overruns and
skipped ticks.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import math
import time

import numpy as np

from offboard.control.base import REC_E, REC_LEN, REC_MHAT, REC_THRUST, Controller
from offboard.control.thrust_model import ThrustModel
from offboard.runtime.safety import Fault, SafetyLimits, check_envelope, check_state, clamp_command
from offboard.state import Reference, VehicleState

log = logging.getLogger("offboard.loop")

IDLE, FLY, HOLD, KEEPALIVE, SILENT, LIFTOFF = "idle", "fly", "hold", "keepalive", "silent", "liftoff"
TRIGGERS = ("state", "timer")

# one log row per FLY step: t, t_plan, segment index, state (13), p_ref (3), yaw_ref, e_true (3), record,
# normalized thrust, state age, latency, clamped
COL_T, COL_TPLAN, COL_SEG = 0, 1, 2
COL_STATE = slice(3, 16)
COL_PREF = slice(16, 19)
COL_YAWREF = 19
COL_ETRUE = slice(20, 23)
COL_REC = slice(23, 23 + REC_LEN)
_AFTER = 23 + REC_LEN
COL_U, COL_AGE, COL_LAT, COL_CLAMP, COL_PLAN = _AFTER, _AFTER + 1, _AFTER + 2, _AFTER + 3, _AFTER + 4
# for `offboard replay`: the reference the controller was given (p, v, a, j, s, yaw, yaw rate, yaw acc: 18),
# the vehicle time of the state it used [s], and this setpoint's index among every SET_ATTITUDE_TARGET sent
# (-1: not sent), which pairs the step with its frame in flight.tlog
COL_REFUSED = slice(_AFTER + 5, _AFTER + 23)
COL_TSTATE, COL_TXSEQ = _AFTER + 23, _AFTER + 24
COL_PREDICT = _AFTER + 25  # the prediction horizon of this step [s] (fixed, or the link's delay estimate)
ROW_LEN = _AFTER + 26


def safe_command(cmd, m_hat_prev: float, gravity_m_s2: float, limits):
    """What leaves for a controller's Command: (rates [rad/s], thrust [N], m_hat [kg], clamped, replaced) --
    clamped into ``limits``; a non-finite command replaced by zero rates and the hover thrust of the newest
    valid mass estimate (``m_hat_prev`` when this command has none: a controller without an estimate reports 0)."""
    rec = cmd.rec
    rates = cmd.rates if cmd.rates is not None else np.zeros(3)
    m_hat = float(rec[REC_MHAT])
    if not (m_hat > 0.0 and math.isfinite(m_hat)):
        m_hat = m_hat_prev
    r, thrust, clamped, replaced = clamp_command(rates, float(rec[REC_THRUST]), limits, m_hat * gravity_m_s2)
    return r, thrust, m_hat, clamped, replaced


def predict_state(state: VehicleState, tau: float) -> VehicleState:
    """The state `tau` [s] ahead, at constant velocity and body rates (latency compensation): p + v tau, and the
    attitude turned by w tau about the body axis, q (x) [sin(|w| tau / 2) w / |w|, cos(|w| tau / 2)] (scalar-last
    Hamilton product, written out: this runs on every control step)."""
    wx, wy, wz = float(state.w[0]), float(state.w[1]), float(state.w[2])
    n = math.sqrt(wx * wx + wy * wy + wz * wz)
    x, y, z, w = (float(c) for c in state.q)
    if n * tau > 1e-15:
        h = 0.5 * n * tau
        k = math.sin(h) / n
        bx, by, bz, bw = wx * k, wy * k, wz * k, math.cos(h)
        q = np.array((w * bx + x * bw + y * bz - z * by, w * by - x * bz + y * bw + z * bx,
                      w * bz + x * by - y * bx + z * bw, w * bw - x * bx - y * by - z * bz))
    else:
        q = state.q.copy()
    return VehicleState(state.t + tau, state.p + state.v * tau, state.v, q, state.w)


def _pct(xs, q) -> float | None:
    if not len(xs):
        return None
    return float(np.percentile(np.asarray(xs), q))


class LoopStats:
    """Timing of the loop (seconds in the arrays, milliseconds / microseconds in the summary)."""

    def __init__(self, rate_hz: float, lockstep: bool, trigger: str = "timer"):
        self.rate_hz = rate_hz
        self.lockstep = lockstep
        self.trigger = trigger
        self.jitter: list[float] = []  # state-triggered: |d(send) - d(rx)| of consecutive new-state steps
        self.state_interval: list[float] = []  # between the arrivals of consecutive stepped states
        self.keepalive_lateness: list[float] = []
        self.keepalive_steps = 0
        self.deferred_steps = 0  # a new state waited for a token
        self.lateness: list[float] = []
        self.predict: list[float] = []
        self.tick_t: list[float] = []
        self.period: list[float] = []
        self.age: list[float] = []
        self.latency: list[float] = []
        self.compute: list[float] = []
        self.cpu: list[float] = []
        self.steps = 0
        self.setpoints = 0
        self.overruns = 0
        self.skipped = 0
        self.reused_state = 0
        self.clamped = 0
        self.replaced = 0
        self.wall_start: float | None = None
        self.wall_end: float | None = None

    def summary(self) -> dict:
        ms = 1e3
        wall = (self.wall_end or 0.0) - (self.wall_start or 0.0)

        def q(xs, scale):
            return {"p50": _scale(_pct(xs, 50), scale), "p99": _scale(_pct(xs, 99), scale),
                    "max": _scale(max(xs) if xs else None, scale)}

        state_trig = not self.lockstep and self.trigger == "state"
        out = {
            "mode": "lockstep" if self.lockstep else f"real time, {'state-triggered' if state_trig else 'fixed timer'}",
            "trigger": None if self.lockstep else self.trigger,
            "rate_hz": self.rate_hz,
            "steps": self.steps,
            "setpoints_sent": self.setpoints,
            "achieved_rate_hz": self.steps / wall if wall > 0 and not self.lockstep else None,
            "overruns": self.overruns,
            "skipped_ticks": self.skipped,
            "ticks_without_new_state": self.reused_state,
            "commands_clamped": self.clamped,
            "commands_replaced_nonfinite": self.replaced,
            "state_age_ms": q(self.age, ms),
            "state_to_setpoint_latency_ms": q(self.latency, ms),
            "compute_us": q(self.compute, 1e6),
            "cpu_per_step_us": q(self.cpu, 1e6),
            "predict_ms": q(self.predict, ms),
        }
        if state_trig:
            out["period_ms"] = q(self.period, ms)
            out["period_jitter_ms"] = q(self.jitter, ms)
            out["state_interval_ms"] = q(self.state_interval, ms)
            out["keepalive_steps"] = self.keepalive_steps
            out["keepalive_lateness_ms"] = q(self.keepalive_lateness, ms)
            out["deferred_steps"] = self.deferred_steps
        elif not self.lockstep:
            out["period_ms"] = q(self.period, ms)
            out["period_jitter_ms"] = q([abs(p - 1.0 / self.rate_hz) for p in self.period], ms)
            out["tick_lateness_ms"] = q(self.lateness, ms)
        return out


def _scale(x, k):
    return None if x is None else x * k


class ControlLoop:
    """See the module docstring.

    vehicle: the backend (``state``, ``state_rx``, ``send_setpoint``; offboard/link/vehicle.py);
    controller: owned here (``reset`` / ``update``); limits: safety limits and clamps; home: NED position the
    geofence is centred on (set by the sequence once known).
    """

    def __init__(self, vehicle, controller: Controller, thrust_model: ThrustModel, limits: SafetyLimits, *,
                 rate_hz: float = 250.0, lockstep: bool = False, clock=time.monotonic, spin_s: float = 0.0,
                 on_fault=None, lockstep_wall_stale_s: float = 2.0, predict_s: float | str = 0.0,
                 trigger: str = "state", burst: float = 3.0, keepalive_periods: float = 1.5,
                 max_rate_factor: float = 1.25):
        if not rate_hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate_hz}")
        if trigger not in TRIGGERS:
            raise ValueError(f"trigger must be one of {TRIGGERS}, got {trigger!r}")
        if not (burst >= 1.0 and keepalive_periods >= 1.0 and max_rate_factor >= 1.0):
            raise ValueError(f"burst, keepalive_periods and max_rate_factor must be >= 1, got {burst!r}, "
                             f"{keepalive_periods!r}, {max_rate_factor!r}")
        self.max_rate_hz = float(rate_hz) * float(max_rate_factor)
        self.trigger = trigger
        self.burst = float(burst)
        self.keepalive_periods = float(keepalive_periods)
        self.vehicle = vehicle
        self.controller = controller
        self.thrust_model = thrust_model
        self.limits = limits
        self.rate_hz = float(rate_hz)
        self.period = 1.0 / self.rate_hz
        self.lockstep = lockstep
        self.clock = clock
        self.spin_s = float(spin_s)
        self.on_fault = on_fault
        self.lockstep_wall_stale_s = lockstep_wall_stale_s
        # latency compensation: control the state this far ahead [s], or "auto": by the link's delay estimate
        # (vehicle.delay, offboard/link/delay.py), per step
        self.predict_auto = predict_s == "auto"
        self.predict_s = 0.0 if self.predict_auto else float(predict_s)
        if not (math.isfinite(self.predict_s) and 0.0 <= self.predict_s <= 1.0):
            raise ValueError(f"prediction must be 'auto' or 0..1000 ms, got {predict_s!r} s")
        self.delay = getattr(vehicle, "delay", None) if self.predict_auto else None
        if hasattr(vehicle, "time_base"):  # TIMESYNC round trips on the loop's time base
            vehicle.time_base = self.now if lockstep else clock
        # with "auto" the loop sends the TIMESYNC requests (10 Hz of its time base), each right behind a
        # setpoint: it then queues on the uplink exactly as a setpoint does, and in lockstep it is stamped with
        # the state the simulator holds for (a request sent between steps would be timed a period early)
        self.timesync_period_s = 0.1
        self._ts_next = -math.inf
        self._ts_due = False
        if self.delay is not None and hasattr(vehicle, "timesync_by_loop"):
            vehicle.timesync_by_loop = True
        else:
            self._ts_next = math.inf
        self.last_predict_s = 0.0
        self.stats = LoopStats(self.rate_hz, lockstep, trigger)
        # state-triggered real time
        self._running = False
        self._tokens = self.burst
        self._t_tokens = 0.0
        self._deferred = None  # the TimerHandle of a state step that waits for a token
        self._last_step_t = -math.inf
        self._last_state_step = None  # (send time, rx) of the last step on a new state
        self._aio = None
        self._ka_handle = None  # the keepalive TimerHandle, re-armed by every step
        self._ka_due = 0.0
        self._sent_at = None  # loop clock when the step's setpoint left (None: nothing sent)
        self.mode = IDLE
        self.plan = None
        self.plan_id = 0  # each fly() is a new plan (its rows carry the id)
        self.t0 = 0.0
        self.home = None
        self.fault: Fault | None = None
        self.check_envelope = True
        self._buf = np.empty((4096, ROW_LEN))  # grown by doubling: one array, not one object per step
        self._n = 0
        self.log_enabled = True
        self.last_rates = np.zeros(3)
        self.last_thrust_n = 0.0
        self.last_error_m = math.nan
        self.last_t_plan = math.nan
        self.segment = ""
        self.m_hat = getattr(controller, "m_hat", controller.setup.nominal_mass_kg)
        self._batch = asyncio.Event()
        self._prev_state_t: float | None = None
        self._prev_used = None
        self._last_tick = None
        self._flew = False  # once flown, a stale state is reported in any mode
        self._hover_n = controller.setup.nominal_mass_kg * controller.setup.gravity_m_s2
        # the autopilot's own position controller flies (offboard/control/autopilot_position.py): FLY and HOLD
        # send the reference as a position target instead of rates + thrust
        self._targets = bool(getattr(controller, "sends_position_target", False))
        self.last_target = None

    # -- what to send (called by the flight sequence) -----------------------------------------------------
    def now(self) -> float:
        """The loop's time base: vehicle time of the newest state in lockstep, the loop clock otherwise."""
        if self.lockstep:
            st = self.vehicle.state
            return st.t if st is not None else 0.0
        return self.clock()

    def idle(self) -> None:
        """Zero rates, zero thrust (on the ground, before and right after arming)."""
        self.mode = IDLE

    def fly(self, plan, *, reset: bool = True, t0: float | None = None) -> int:
        """Track `plan` (a Trajectory in plan time) from now (or from loop time t0); returns the plan's id."""
        if reset:
            st = self.vehicle.state
            self.controller.reset(st)
        self.plan = plan
        self.plan_id += 1
        self.t0 = self.now() if t0 is None else t0
        self.mode = FLY
        return self.plan_id

    def liftoff(self, phase) -> None:
        """Fly a lift-off phase (offboard/runtime/liftoff.py: level rates, thrust ramp) until the sequence calls fly()."""
        self.lift = phase
        self.mode = LIFTOFF

    def hold(self) -> None:
        """While the autopilot takes over (hand-back requested, not yet confirmed): stop the controller -- no
        adaptation on a vehicle the autopilot is about to fly -- and stream zero rates with the last thrust,
        which holds the (near-level, hovering) attitude of the hand-back point for the transition."""
        self.mode = HOLD

    def keepalive(self) -> None:
        """After the hand-back: in lockstep keep answering each state with the last setpoint (the mock waits
        for one; the autopilot ignores it outside OFFBOARD/GUIDED); in real time send nothing."""
        self.mode = KEEPALIVE

    def silent(self) -> None:
        self.mode = SILENT

    def on_state_batch(self) -> None:
        """The backend's hook: a datagram produced a new state.  Lockstep: wakes the loop; state-triggered
        real time: steps now (a token in hand) or as soon as the bucket has one."""
        if self.lockstep or self.trigger != "state":
            self._batch.set()
            return
        if not self._running or self._deferred is not None or self.vehicle.state is self._prev_used:
            return  # not running, a step is already due (it will take the newest state), or no new state
        now = self.clock()
        self._refill(now)
        if self._tokens >= 1.0:
            self._guarded_step(now, False)
        else:
            self.stats.deferred_steps += 1
            wait = (1.0 - self._tokens) / self.max_rate_hz
            self._deferred = asyncio.get_running_loop().call_later(wait, self._deferred_step)

    def _refill(self, now: float) -> None:
        self._tokens = min(self.burst, self._tokens + (now - self._t_tokens) * self.max_rate_hz)
        self._t_tokens = now

    def _deferred_step(self) -> None:
        self._deferred = None
        if self._running:
            now = self.clock()
            self._refill(now)
            self._guarded_step(now, False)

    def _guarded_step(self, now: float, keepalive: bool) -> None:
        """One state-triggered (or keepalive) step, from a callback: an exception is logged, never raised into
        the event loop's receive path."""
        self._tokens = max(0.0, self._tokens - 1.0)
        self._last_step_t = now
        new_state = self.vehicle.state is not self._prev_used
        try:
            self._step(now)
        except Exception:  # noqa: BLE001 - the link keeps running; the fault reaches the sequence
            log.exception("control step failed")
            self._report(Fault("internal", "control step failed (see events.log)", True))
        st = self.stats
        if keepalive:
            st.keepalive_steps += 1
        elif new_state and self._sent_at is not None:
            rx = self.vehicle.state_rx
            prev = self._last_state_step
            if prev is not None:
                st.jitter.append(abs((self._sent_at - prev[0]) - (rx - prev[1])))
                st.state_interval.append(rx - prev[1])
            self._last_state_step = (self._sent_at, rx)
        if self._last_tick is not None:
            st.period.append(now - self._last_tick)
        self._last_tick = now
        st.tick_t.append(now)
        if self._running:
            self._arm_keepalive(now, keepalive)

    # -- running --------------------------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> None:
        self.stats.wall_start = time.monotonic()
        frozen = not self.lockstep
        if frozen:  # what exists now is never traversed by the collector again: shorter GC pauses in flight
            gc.collect()
            gc.freeze()
        try:
            if self.lockstep:
                await self._run_lockstep(stop)
            elif self.trigger == "state":
                await self._run_state_triggered(stop)
            else:
                await self._run_realtime(stop)
        finally:
            self._running = False
            if self._deferred is not None:
                self._deferred.cancel()
                self._deferred = None
            self.stats.wall_end = time.monotonic()
            if frozen:
                gc.unfreeze()

    async def _run_state_triggered(self, stop: asyncio.Event) -> None:
        """The steps on new states run in on_state_batch(); the keepalive steps on a timer re-armed by every
        step (one TimerHandle, no task switch)."""
        self._aio = asyncio.get_running_loop()
        self._t_tokens = self.clock()
        self._running = True
        self._arm_keepalive(self.clock(), False)
        try:
            await stop.wait()
        finally:
            self._running = False
            if self._ka_handle is not None:
                self._ka_handle.cancel()
                self._ka_handle = None

    def _arm_keepalive(self, now: float, after_keepalive: bool) -> None:
        if self._ka_handle is not None:
            self._ka_handle.cancel()
        wait = self.period if after_keepalive else self.keepalive_periods * self.period
        self._ka_due = now + wait
        self._ka_handle = self._aio.call_later(wait, self._keepalive_step)

    def _keepalive_step(self) -> None:
        self._ka_handle = None
        if not self._running:
            return
        now = self.clock()
        self.stats.keepalive_lateness.append(now - self._ka_due)
        self._refill(now)
        self._guarded_step(now, True)

    async def _run_lockstep(self, stop: asyncio.Event) -> None:
        last_batch_wall = time.monotonic()
        while not stop.is_set():
            try:
                await asyncio.wait_for(self._batch.wait(), 0.1)
            except asyncio.TimeoutError:
                quiet = time.monotonic() - last_batch_wall
                if quiet > self.lockstep_wall_stale_s and self.vehicle.state is not None:
                    self._report(Fault("stale", f"no state for {quiet:.1f} s of wall time (lockstep)", True))
                continue
            self._batch.clear()
            last_batch_wall = time.monotonic()
            self._step(self.clock())

    async def _run_realtime(self, stop: asyncio.Event) -> None:
        clock = self.clock
        period = self.period
        spin = self.spin_s
        k = 0
        t_start = clock() + period
        while not stop.is_set():
            deadline = t_start + k * period
            delay = deadline - clock()
            # always yield once: the link's callbacks run here, even when the loop is late
            await asyncio.sleep(delay - spin if delay > spin else 0.0)
            while spin > 0 and clock() < deadline:
                pass
            now = clock()
            st = self.stats
            st.lateness.append(now - deadline)
            st.tick_t.append(now)
            if self._last_tick is not None:
                st.period.append(now - self._last_tick)
            self._last_tick = now
            self._step(now)
            end = clock()
            k += 1
            nxt = t_start + k * period
            if end > nxt:
                st.overruns += 1
                missed = int((end - nxt) / period)
                if missed > 0:
                    st.skipped += missed
                    k += missed

    # -- one step -------------------------------------------------------------------------------------------
    def _report(self, fault: Fault) -> None:
        if self.fault is None or self.fault.kind != fault.kind:
            self.fault = fault
            if self.on_fault is not None:
                self.on_fault(fault)

    def clear_fault(self) -> None:
        self.fault = None

    def _step(self, now: float) -> None:
        c0 = time.perf_counter()
        cpu0 = time.thread_time()
        v = self.vehicle
        state = v.state
        rx = v.state_rx
        stats = self.stats
        stats.steps += 1
        prev_used = self._prev_used
        if state is not None and state is prev_used:
            stats.reused_state += 1
        if self.lockstep:
            gap = 0.0 if self._prev_state_t is None or state is None else state.t - self._prev_state_t
            age_check = gap
            t = state.t if state is not None else 0.0
        else:
            age_check = now - rx
            t = now
        if state is not None:
            self._prev_state_t = state.t
        self._prev_used = state
        if state is not None:
            stats.age.append(now - rx)
        fault = check_state(state, age_check, self.limits)
        if fault is not None and self.lockstep and fault.kind == "stale" and state is not None:
            # in lockstep a gap is seen when the state comes back: the state in hand is fresh
            fault = Fault("stale", f"no state for {age_check:.3f} s of vehicle time (limit "
                                   f"{self.limits.stale_s:g} s)", False)
        blind = False
        if fault is not None:
            if self.mode == FLY or self._flew:
                self._report(fault)
            blind = fault.blind
        sent = False
        self._sent_at = None
        self._ts_due = (t if self.lockstep else now) >= self._ts_next and v.found
        if self.mode == FLY:
            if not blind:  # a blind setpoint is worse than the autopilot's own failsafe
                sent = self._fly_step(t, now, state, rx)
        elif self.mode == LIFTOFF:
            self._flew = True
            if not blind:
                sent = self._send(*self.lift.step(t, state))
        elif self.mode == IDLE:  # needs no state
            sent = self._send(np.zeros(3), 0.0)
        elif self.mode == HOLD:
            if self._targets:  # hover at the last target (None: an empty target, the lockstep answer)
                last = self.last_target
                sent = self._send_target(None if last is None else Reference.hover(last.p, last.yaw))
            else:
                sent = self._send(np.zeros(3), self.last_thrust_n)
        elif self.mode == KEEPALIVE and self.lockstep:
            sent = self._send(self.last_rates, self.last_thrust_n)
        if sent:
            stats.setpoints += 1
            if state is not None and state is not prev_used:  # the answer to a new state (not a keepalive)
                stats.latency.append(self._sent_at - rx)
            if self._ts_due:
                self._ts_next = (t if self.lockstep else now) + self.timesync_period_s
        stats.compute.append(time.perf_counter() - c0)
        stats.cpu.append(time.thread_time() - cpu0)

    def _send(self, rates, thrust_n) -> bool:
        self.last_rates = np.asarray(rates, dtype=float)
        self.last_thrust_n = float(thrust_n)
        try:
            if self._ts_due:
                ok = bool(self.vehicle.send_setpoint(self.last_rates, self.last_thrust_n, self.thrust_model,
                                                     timesync=True))
            else:
                ok = bool(self.vehicle.send_setpoint(self.last_rates, self.last_thrust_n, self.thrust_model))
        except ValueError:
            return False
        if ok:
            self._sent_at = self.clock()
        return ok

    def _send_target(self, ref) -> bool:
        self.last_target = ref
        try:
            ok = bool(self.vehicle.send_position_target(ref))
        except ValueError:
            return False
        if ok:
            self._sent_at = self.clock()  # the state-to-setpoint latency of a position target, as of a setpoint
        return ok

    def _fly_step(self, t: float, now: float, state, rx: float) -> bool:
        self._flew = True
        tp = t - self.t0
        measured = state
        tau = self.predict_s
        if self.delay is not None:
            # (D3): t is the loop's time base (the TIMESYNC clock); in lockstep the state arrived at its own t
            tau = self.delay.delay(t, state.t, state.t if self.lockstep else rx)
        self.last_predict_s = tau
        self.stats.predict.append(tau)
        if tau > 0.0:
            state = predict_state(state, tau)
            tp += tau
            t += tau
        ref: Reference = self.plan.sample(tp)
        cmd = self.controller.update(t, state, ref)
        rec = cmd.rec
        r, thrust, self.m_hat, clamped, replaced = safe_command(cmd, self.m_hat, self.controller.setup.gravity_m_s2,
                                                                self.limits)
        self._hover_n = self.m_hat * self.controller.setup.gravity_m_s2
        st = self.stats
        st.clamped += clamped
        st.replaced += replaced
        sent = self._send_target(ref) if self._targets else self._send(r, thrust)
        # the true tracking error: the state against the reference at the state's own time
        if self.lockstep and tau == 0.0:
            e_true = np.asarray(rec[REC_E], dtype=float)
            p_ref = ref.p
        else:
            t_state = measured.t if self.lockstep else rx
            p_ref = self.plan.sample(t_state - self.t0).p
            e_true = measured.p - p_ref
        err = float(np.linalg.norm(e_true))
        self.last_error_m = err
        self.last_t_plan = tp - tau
        seg_i = self.plan.segment_index(tp - tau) if hasattr(self.plan, "segment_index") else 0
        if hasattr(self.plan, "segments"):
            self.segment = self.plan.segments[seg_i].name
        if self.check_envelope and self.home is not None:
            f = check_envelope(measured.p, self.home, p_ref, self.limits)
            if f is not None:
                self._report(f)
        if self.log_enabled:
            if self._n == len(self._buf):
                self._buf = np.concatenate([self._buf, np.empty_like(self._buf)])
            row = self._buf[self._n]
            self._n += 1
            row[COL_T] = t - tau
            row[COL_TPLAN] = tp - tau
            row[COL_SEG] = seg_i
            row[3:6] = measured.p
            row[6:9] = measured.v
            row[9:13] = measured.q
            row[13:16] = measured.w
            row[COL_PREF] = p_ref
            row[COL_YAWREF] = ref.yaw
            row[COL_ETRUE] = e_true
            row[COL_REC] = rec[:REC_LEN]
            row[COL_U] = self.thrust_model.to_normalized(thrust)
            row[COL_AGE] = now - rx
            row[COL_LAT] = self._sent_at - rx if sent else math.nan
            row[COL_CLAMP] = 1.0 if clamped else 0.0
            row[COL_PLAN] = self.plan_id
            ru = row[COL_REFUSED]
            ru[0:15] = ref.d.reshape(15)
            ru[15], ru[16], ru[17] = ref.yaw, ref.yaw_rate, ref.yaw_acc
            row[COL_TSTATE] = measured.t
            row[COL_TXSEQ] = self.stats.setpoints if sent else -1  # (counted after this step)
            row[COL_PREDICT] = tau
        return sent

    def log_array(self) -> np.ndarray:
        return self._buf[:self._n].copy()


__all__ = ["ControlLoop", "LoopStats", "IDLE", "FLY", "HOLD", "KEEPALIVE", "SILENT", "ROW_LEN", "COL_T", "COL_TPLAN",
           "COL_SEG", "COL_STATE", "COL_PREF", "COL_YAWREF", "COL_ETRUE", "COL_REC", "COL_U", "COL_AGE",
           "COL_LAT", "COL_CLAMP", "COL_PLAN", "COL_REFUSED", "COL_TSTATE", "COL_TXSEQ", "COL_PREDICT"]
