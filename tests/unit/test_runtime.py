"""The runtime without a network: the fixed-rate loop's clock, lockstep stepping, safety, the flight plan and
the autopilot profiles."""

from __future__ import annotations

import asyncio
import math
import selectors
import time

import numpy as np
import pytest

from offboard.control.base import Command, ControllerSetup
from offboard.control.thrust_model import ThrustModel
from offboard.link.profiles import ARDUPILOT, PX4
from offboard.runtime.loop import COL_PLAN, FLY, ControlLoop
from offboard.runtime.plan import BrakeToRest, build_plan
from offboard.runtime.safety import (SafetyLimits, check_envelope, check_plan, check_state, clamp_command)
from offboard.scenario import load_scenario
from offboard.state import Reference, VehicleState
from offboard.trajectory import Hover, join_section, make_trajectory


class FakeVehicle:
    def __init__(self, clock=time.monotonic):
        self.clock = clock
        self.state = VehicleState.make(t=0.0, p=(0, 0, -2))
        self.state_rx = clock()
        self.sent = []

    def send_setpoint(self, rates, thrust_n, tm):
        self.sent.append((self.clock(), np.array(rates), thrust_n))
        return True


class SlowController:
    """A stand-in controller whose update takes `cost_s` (a busy wait) -- a sleep(dt) loop would drift."""

    def __init__(self, cost_s=0.0, out=(0.1, -0.2, 0.0), thrust=20.0):
        self.setup = ControllerSetup(output="rates", rate_hz=250.0, nominal_mass_kg=2.0)
        self.cost_s = cost_s
        self.out = out
        self.thrust = thrust
        self.m_hat = 2.0
        self.resets = 0

    def reset(self, state):
        self.resets += 1

    def update(self, t, state, ref):
        t_end = time.perf_counter() + self.cost_s
        while time.perf_counter() < t_end:
            pass
        return Command.make(t, self.thrust, rates=self.out)


TM = ThrustModel(100.0)


def _run(loop, seconds):
    async def main():
        stop = asyncio.Event()
        task = asyncio.ensure_future(loop.run(stop))
        await asyncio.sleep(seconds)
        stop.set()
        await task
    asyncio.run(main())


class VirtualTime:
    """An asyncio event loop on a virtual clock: a timer wait advances the clock instead of sleeping, so a
    real-time loop runs exactly as on an ideal machine, as fast as the CPU allows -- the law "deadlines sit on
    the grid t_start + k / rate whatever a step costs" is tested without measuring this machine (its real-time
    figures are tools/bench/loop.py's job)."""

    def __init__(self, t0: float = 1000.0):
        self.now = t0
        outer = self

        class Selector:
            def __init__(self):
                self.real = selectors.DefaultSelector()

            def select(self, timeout=None):
                if timeout is not None and timeout > 0:
                    outer.now += timeout  # nothing to do until the next timer: jump to it
                return self.real.select(0)

            def __getattr__(self, name):
                return getattr(self.real, name)

        self.loop = asyncio.SelectorEventLoop(Selector())
        self.loop.time = lambda: outer.now

    def clock(self) -> float:
        return self.now

    def advance(self, dt: float) -> None:
        self.now += dt

    def run(self, coro):
        try:
            return self.loop.run_until_complete(coro)
        finally:
            self.loop.close()


def test_real_time_loop_keeps_its_rate_without_drift_despite_a_slow_step():
    vt = VirtualTime()

    class CostlyController(SlowController):
        def update(self, t, state, ref):
            vt.advance(0.0015)  # 1.5 ms of a 4 ms period: sleep(dt) after the work would run at 182 Hz
            return Command.make(t, self.thrust, rates=self.out)

    class Fresh(FakeVehicle):
        @property
        def state_rx(self):
            return vt.clock()

        @state_rx.setter
        def state_rx(self, v):
            pass

    veh = Fresh(clock=vt.clock)
    loop = ControlLoop(veh, CostlyController(), TM, SafetyLimits(), rate_hz=250.0, clock=vt.clock,
                       trigger="timer")
    loop.fly(Hover([0, 0, -2]))

    async def main():
        stop = asyncio.Event()
        task = asyncio.ensure_future(loop.run(stop))
        await asyncio.sleep(2.0)
        stop.set()
        await task

    vt.run(main())
    st = loop.stats
    ticks = np.array(st.tick_t)
    # every tick on the deadline grid t_start + k / 250 (the step's 1.5 ms never shifts the next deadline)
    k = np.round((ticks - ticks[0]) / 0.004)
    assert np.all(np.diff(k) == 1)
    assert np.allclose(ticks - ticks[0], k * 0.004, atol=1e-6)
    assert np.max(np.abs(st.lateness)) < 1e-6
    assert 499 <= len(ticks) <= 501 and st.overruns == 0 and st.skipped == 0  # sleep(dt)-after-work: 363
    sent_t = np.array([s[0] for s in veh.sent])
    assert np.allclose(np.diff(sent_t), 0.004, atol=1e-6)  # each setpoint 1.5 ms after its tick, every 4 ms
    assert st.summary()["period_ms"]["p50"] == pytest.approx(4.0, abs=1e-3)


def test_state_triggered_loop_answers_each_state_at_once_merges_a_faster_stream_and_keeps_alive():
    clock = [10.0]
    veh = FakeVehicle(clock=lambda: clock[0])
    loop = ControlLoop(veh, SlowController(), TM, SafetyLimits(), rate_hz=250.0, clock=lambda: clock[0])
    assert loop.trigger == "state"

    def new_state(dt):
        clock[0] += dt
        veh.state = VehicleState.make(t=clock[0] - 10.0, p=(0, 0, -2))
        veh.state_rx = clock[0]
        loop.on_state_batch()

    async def main():
        stop = asyncio.Event()
        task = asyncio.ensure_future(loop.run(stop))
        await asyncio.sleep(0)
        loop.fly(Hover([0, 0, -2]))
        # a 250 Hz stream: every state is answered inside its receive callback, none waits
        for _ in range(50):
            n = len(veh.sent)
            new_state(0.004)
            assert len(veh.sent) == n + 1 and veh.sent[-1][0] == clock[0]
        assert loop.stats.deferred_steps == 0
        # a 1 kHz stream for 0.2 s: the bucket holds the steps to 1.25 x 250 / s (+ the burst of 3)
        n0, t0 = len(veh.sent), clock[0]
        for _ in range(200):
            new_state(0.001)
        assert len(veh.sent) - n0 <= 1.25 * 250 * (clock[0] - t0) + 3
        assert loop.stats.deferred_steps >= 1
        # no new state: keepalive steps on the newest one (bounded wait, no timing asserted)
        k0 = loop.stats.keepalive_steps
        for _ in range(500):
            await asyncio.sleep(0.01)
            if loop.stats.keepalive_steps > k0:
                break
        stop.set()
        await task
    asyncio.run(main())
    st = loop.stats
    assert st.keepalive_steps >= 1
    s = st.summary()
    assert s["trigger"] == "state" and s["deferred_steps"] == st.deferred_steps
    # answered at once: the setpoint left at the state's receive time (the fake clock does not move in a step)
    assert s["state_to_setpoint_latency_ms"]["max"] == 0.0 and s["period_jitter_ms"]["max"] < 1e-9


def test_lockstep_loop_steps_once_per_state_batch_on_vehicle_time():
    veh = FakeVehicle()
    ctl = SlowController()
    loop = ControlLoop(veh, ctl, TM, SafetyLimits(), rate_hz=250.0, lockstep=True)

    async def main():
        stop = asyncio.Event()
        task = asyncio.ensure_future(loop.run(stop))
        await asyncio.sleep(0.01)
        loop.fly(Hover([0, 0, -2]))
        for k in range(1, 51):
            veh.state = VehicleState.make(t=k * 0.004, p=(0, 0, -2))
            veh.state_rx = time.monotonic()
            loop.on_state_batch()
            loop.on_state_batch()  # two datagrams before the loop ran: still one step
            await asyncio.sleep(0.002)
        stop.set()
        await task
    asyncio.run(main())
    assert len(veh.sent) == 50
    rows = loop.log_array()
    assert rows[-1, 0] == pytest.approx(0.2)  # t = the state's vehicle time
    assert rows[-1, 1] == pytest.approx(0.2 - 0.0)  # plan time from fly() at vehicle time 0
    assert loop.stats.summary()["mode"] == "lockstep"


def test_stale_state_stops_the_setpoints_and_is_reported_once():
    clock = [100.0]
    veh = FakeVehicle(clock=lambda: clock[0])
    faults = []
    loop = ControlLoop(veh, SlowController(), TM, SafetyLimits(stale_s=0.1), rate_hz=250.0,
                       clock=lambda: clock[0], on_fault=faults.append)
    loop.fly(Hover([0, 0, -2]))
    veh.state_rx = 100.0
    for k in range(10):
        clock[0] = 100.0 + 0.004 * k
        loop._step(clock[0])
    assert len(veh.sent) == 10 and not faults
    for k in range(10):
        clock[0] = 100.5 + 0.004 * k
        loop._step(clock[0])
    assert len(veh.sent) == 10  # nothing sent blind
    assert len(faults) == 1 and faults[0].kind == "stale" and faults[0].blind


def test_nonfinite_command_never_reaches_the_link():
    veh = FakeVehicle()
    veh.state_rx = math.inf  # always fresh for the check below
    loop = ControlLoop(veh, SlowController(out=(math.nan, 0.0, 0.0)), TM, SafetyLimits(stale_s=1e9), rate_hz=250.0)
    loop.fly(Hover([0, 0, -2]))
    loop._step(time.monotonic())
    _, rates, thrust = veh.sent[-1]
    assert np.all(rates == 0.0) and thrust == pytest.approx(2.0 * 9.80665)
    assert loop.stats.replaced == 1


def test_safety_checks_and_clamps():
    lim = SafetyLimits(stale_s=0.1, fence_radius_m=10, ceiling_m=5, max_error_m=1, rate_max_rad_s=(1, 2, 0.5),
                       thrust_n=(2.0, 50.0))
    st = VehicleState.make(p=(0, 0, -1))
    assert check_state(st, 0.05, lim) is None
    assert check_state(st, 0.2, lim).kind == "stale"
    assert check_state(None, 0.0, lim).kind == "stale"
    bad = VehicleState.make(p=(0, 0, -1))
    bad.v[0] = math.nan
    assert check_state(bad, 0.0, lim).kind == "nan"
    home = np.array([0.0, 0.0, 0.0])
    assert check_envelope([11, 0, -1], home, None, lim).kind == "geofence"
    assert check_envelope([0, 0, -6], home, None, lim).kind == "ceiling"
    assert check_envelope([0, 0, -1], home, [0, 1.5, -1], lim).kind == "tracking"
    assert check_envelope([0, 0, -1], home, [0, 0.5, -1], lim) is None
    r, t, clamped, replaced = clamp_command([3.0, -3.0, 0.1], 80.0, lim, 20.0)
    assert r.tolist() == [1.0, -2.0, 0.1] and t == 50.0 and clamped and not replaced
    r, t, clamped, replaced = clamp_command([0.1, 0.0, 0.0], 1.0, lim, 20.0)
    assert t == 2.0 and clamped
    r, t, _, replaced = clamp_command([0.1, math.inf, 0.0], 10.0, lim, 20.0)
    assert replaced and r.tolist() == [0, 0, 0] and t == 20.0
    pts = np.array([[0, 0, 0], [0, 0, -4.9]])
    assert "ceiling" in check_plan(pts, home, lim)
    assert check_plan(np.array([[0, 0, 0], [0, 8.0, -1]]), home, lim) is None
    assert "below" in check_plan(np.array([[0, 0, 0.5]]), home, lim)


def test_flight_plan_is_smooth_from_the_ground_to_the_hand_back_point():
    sc = load_scenario("configs/paper_realistic.yaml")
    tsec = sc.mission.section("trajectory")
    plan = build_plan(make_trajectory(tsec), 20.0, [0, 0, 0], 0.0, on_ground=True, start=sc.initial.p,
                      join=join_section(tsec), home=[0, 0, 0])
    names = [s.name for s in plan.segments]
    assert names == ["climb", "transfer", "settle", "mission", "brake", "return", "hover"]
    dt = 0.002
    R = [plan.sample(t) for t in np.arange(0.0, plan.duration + 0.5, dt)]
    P = np.array([r.p for r in R])
    V = np.array([r.v for r in R])
    A = np.array([r.a for r in R])
    assert np.max(np.abs(np.diff(P, axis=0) / dt - V[:-1])) < 0.05  # v is the derivative of p everywhere
    assert np.max(np.abs(np.diff(V, axis=0) / dt - A[:-1])) < 0.1
    assert np.max(np.linalg.norm(np.diff(A, axis=0), axis=1)) < 0.1  # no jump in acceleration at any join
    assert P[0] == pytest.approx([0, 0, 0]) and np.linalg.norm(V[0]) == 0.0
    assert P[-1] == pytest.approx([0, 0, -2.5]) and np.linalg.norm(V[-1]) < 1e-9  # 2.5 m above home, at rest
    m = plan.segment("mission")
    assert plan.sample(m.start).p == pytest.approx(sc.initial.p)  # the mission starts where the sim starts


def test_brake_matches_every_derivative_and_ends_at_rest():
    r0 = Reference([1, 2, -3], [3, -1, 0.5], [2, 0, -1], [5, 1, 0], [0, 3, 0], yaw=0.3, yaw_rate=0.2)
    b = BrakeToRest(r0, 3.0)
    s = b.sample(0.0)
    np.testing.assert_allclose(s.d, r0.d, atol=1e-9)
    assert s.yaw == pytest.approx(0.3) and s.yaw_rate == pytest.approx(0.2)
    e = b._eval(3.0)
    np.testing.assert_allclose(e.d[1:], 0.0, atol=1e-9)
    assert e.yaw_rate == pytest.approx(0.0, abs=1e-9)


def test_autopilot_profiles_encode_and_decode_modes():
    assert PX4.mode_name(393216) == "OFFBOARD" and PX4.mode_name(100925440) == "AUTO.LAND"
    assert PX4.mode_name(50593792) == "AUTO.LOITER"
    assert PX4.set_mode_params("OFFBOARD") == (1.0, 6.0, 0.0)  # never the packed word
    assert PX4.set_mode_params("AUTO.LAND") == (1.0, 4.0, 6.0)
    assert ARDUPILOT.mode_name(4) == "GUIDED" and ARDUPILOT.mode_name(20) == "GUIDED_NOGPS"
    assert ARDUPILOT.set_mode_params("LAND") == (1.0, 9.0, 0.0)
    assert ARDUPILOT.in_control("GUIDED_NOGPS") and not PX4.in_control("AUTO.LOITER")
    with pytest.raises(ValueError, match="unknown mode"):
        PX4.set_mode_params("GUIDED")


def test_loop_reports_fly_mode_and_segment():
    veh = FakeVehicle()
    veh.state_rx = math.inf
    loop = ControlLoop(veh, SlowController(), TM, SafetyLimits(stale_s=1e9), rate_hz=250.0)
    plan = build_plan(Hover([0, 0, -2]), 2.0, [0, 0, -2], 0.0, on_ground=False, return_alt_m=None)
    pid = loop.fly(plan)
    loop._step(time.monotonic())
    assert loop.mode == FLY and loop.segment == "mission" and pid == 1
    assert loop.log_array()[0, COL_PLAN] == 1  # the plan id column


def test_hold_mode_streams_zero_rates_with_the_last_thrust_and_does_not_run_the_controller():
    """During the hand-back transition the controller must not keep adapting on a vehicle the autopilot is
    taking over (seen before: m_hat winding from 3.5 to 4.6 kg while AUTO.LAND descended)."""
    veh = FakeVehicle()
    ctl = SlowController(cost_s=0.0)
    loop = ControlLoop(veh, ctl, TM, SafetyLimits(), rate_hz=250.0)
    loop.fly(Hover([0, 0, -2]))
    calls = []
    ctl.update = lambda t, st, ref, _u=ctl.update: calls.append(t) or _u(t, st, ref)
    veh.state_rx = veh.clock()
    loop._step(loop.now())
    assert len(calls) == 1 and loop.last_thrust_n == pytest.approx(20.0)
    loop.hold()
    for _ in range(5):
        veh.state_rx = veh.clock()
        loop._step(loop.now())
    assert len(calls) == 1  # the controller did not run
    _, rates, thrust_n = veh.sent[-1]
    assert len(veh.sent) == 6 and np.all(rates == 0.0) and thrust_n == pytest.approx(20.0)
