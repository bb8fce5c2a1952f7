"""The fixed-rate control loop: newest state -> Controller.update -> clamps -> SET_ATTITUDE_TARGET.

Two clocks, one step:

* **real time** (default): ticks at ``rate_hz`` on deadlines of the loop's clock (``time.monotonic``):
  deadline k is ``t_start + k / rate_hz`` -- never ``sleep(dt)`` after the work, so nothing drifts.  The
  asyncio sleep wakes up to ~1 ms late (the event loop's timer resolution); ``spin_s`` busy-waits the last
  part for a tighter period (it costs that much CPU per tick).  A tick that ends after the next deadline is
  an *overrun*; deadlines already missed are skipped (counted), never run in a burst.
* **lockstep** (the bundled mock's lockstep mode): one step per received state batch, on *vehicle* time (the
  state's timestamp); the setpoint is the answer the mock waits for before it advances its physics.

The link callbacks only store the newest state (offboard/link/vehicle.py), so I/O never blocks a step and a
step never waits for I/O.  What a step sends is decided by the flight sequence through ``idle()``,
``fly(plan)``, ``keepalive()`` and ``silent()``; safety (offboard/runtime/safety.py) is checked on every
step and a fault is reported once to ``on_fault``.

Measured (``LoopStats``): tick lateness and period (real time), overruns and skipped ticks, state age at the
step, state-to-setpoint latency (state receive -> setpoint sent), step compute time and thread CPU time.
"""

from __future__ import annotations

import asyncio
import math
import time

import numpy as np

from offboard.control.base import REC_E, REC_LEN, REC_MHAT, REC_THRUST, Controller
from offboard.control.thrust_model import ThrustModel
from offboard.runtime.safety import Fault, SafetyLimits, check_envelope, check_state, clamp_command
from offboard.math.rotations import quat_from_axis_angle, quat_mul
from offboard.state import Reference, VehicleState

IDLE, FLY, HOLD, KEEPALIVE, SILENT, LIFTOFF = "idle", "fly", "hold", "keepalive", "silent", "liftoff"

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
ROW_LEN = _AFTER + 25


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
    attitude turned by w tau about the body axis."""
    w = state.w
    dq = quat_from_axis_angle(w, float(np.linalg.norm(w)) * tau)
    return VehicleState(state.t + tau, state.p + state.v * tau, state.v, quat_mul(state.q, dq), w)


def _pct(xs, q) -> float | None:
    if not len(xs):
        return None
    return float(np.percentile(np.asarray(xs), q))


class LoopStats:
    """Timing of the loop (seconds in the arrays, milliseconds / microseconds in the summary)."""

    def __init__(self, rate_hz: float, lockstep: bool):
        self.rate_hz = rate_hz
        self.lockstep = lockstep
        self.lateness: list[float] = []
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

        out = {
            "mode": "lockstep" if self.lockstep else "real time",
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
        }
        if not self.lockstep:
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
                 on_fault=None, lockstep_wall_stale_s: float = 2.0, predict_s: float = 0.0):
        if not rate_hz > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate_hz}")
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
        self.predict_s = float(predict_s)  # latency compensation: control the state this far ahead [s]
        self.stats = LoopStats(self.rate_hz, lockstep)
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
        """The backend's hook: a datagram produced a new state."""
        self._batch.set()

    # -- running --------------------------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> None:
        self.stats.wall_start = time.monotonic()
        try:
            if self.lockstep:
                await self._run_lockstep(stop)
            else:
                await self._run_realtime(stop)
        finally:
            self.stats.wall_end = time.monotonic()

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
        if state is not None and state is self._prev_used:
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
            if state is not None:
                stats.latency.append(self.clock() - rx)
        stats.compute.append(time.perf_counter() - c0)
        stats.cpu.append(time.thread_time() - cpu0)

    def _send(self, rates, thrust_n) -> bool:
        self.last_rates = np.asarray(rates, dtype=float)
        self.last_thrust_n = float(thrust_n)
        try:
            return bool(self.vehicle.send_setpoint(self.last_rates, self.last_thrust_n, self.thrust_model))
        except ValueError:
            return False

    def _send_target(self, ref) -> bool:
        self.last_target = ref
        try:
            return bool(self.vehicle.send_position_target(ref))
        except ValueError:
            return False

    def _fly_step(self, t: float, now: float, state, rx: float) -> bool:
        self._flew = True
        tp = t - self.t0
        measured = state
        if self.predict_s > 0.0:
            state = predict_state(state, self.predict_s)
            tp += self.predict_s
            t += self.predict_s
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
        if self.lockstep and self.predict_s == 0.0:
            e_true = np.asarray(rec[REC_E], dtype=float)
            p_ref = ref.p
        else:
            t_state = measured.t if self.lockstep else rx
            p_ref = self.plan.sample(t_state - self.t0).p
            e_true = measured.p - p_ref
        err = float(np.linalg.norm(e_true))
        self.last_error_m = err
        self.last_t_plan = tp - self.predict_s
        seg_i = self.plan.segment_index(tp - self.predict_s) if hasattr(self.plan, "segment_index") else 0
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
            row[COL_T] = t - self.predict_s
            row[COL_TPLAN] = tp - self.predict_s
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
            row[COL_LAT] = self.clock() - rx
            row[COL_CLAMP] = 1.0 if clamped else 0.0
            row[COL_PLAN] = self.plan_id
            ru = row[COL_REFUSED]
            ru[0:15] = ref.d.reshape(15)
            ru[15], ru[16], ru[17] = ref.yaw, ref.yaw_rate, ref.yaw_acc
            row[COL_TSTATE] = measured.t
            row[COL_TXSEQ] = self.stats.setpoints if sent else -1  # (counted after this step)
        return sent

    def log_array(self) -> np.ndarray:
        return self._buf[:self._n].copy()


__all__ = ["ControlLoop", "LoopStats", "IDLE", "FLY", "HOLD", "KEEPALIVE", "SILENT", "ROW_LEN", "COL_T", "COL_TPLAN",
           "COL_SEG", "COL_STATE", "COL_PREF", "COL_YAWREF", "COL_ETRUE", "COL_REC", "COL_U", "COL_AGE",
           "COL_LAT", "COL_CLAMP", "COL_PLAN", "COL_REFUSED", "COL_TSTATE", "COL_TXSEQ"]
