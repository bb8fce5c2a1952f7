"""Start-up on a real estimator (issue 10): the estimate health verdict, local-frame resets, re-anchoring the
reference on a reset, waiting for a converged estimate and anchoring the plan at the state at arming.

The numbers come from real PX4 v1.15 SIH (docs/real_autopilots.md): before GPS it reports ESTIMATOR_STATUS flags
0xe4 (constant-position mode) while its position drifts tens of metres, then 0x37f with a 0.8 m^2 horizontal
variance that falls to ~0.04 m^2 within 5 s; its ODOMETRY reset_counter went 3 -> 7 at the GPS fusion.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from offboard.control.thrust_model import ThrustModel
from offboard.link.estimator import EstimatorHealth, FrameReset, FrameResetDetector
from offboard.link.frames import to_mavlink_quat
from offboard.link.profiles import PX4
from offboard.link.vehicle import MavlinkVehicle
from offboard.runtime.loop import ControlLoop
from offboard.runtime.plan import build_plan
from offboard.runtime.safety import SafetyLimits
from offboard.runtime.sequence import FlightSequence, SequenceOptions
from offboard.state import VehicleState
from offboard.trajectory import Hover

from test_runtime import SlowController

NAN_COV = [float("nan")] * 21


def _cov(var):
    c = list(NAN_COV)
    c[0] = c[6] = var
    return c


# ---- the verdict ---------------------------------------------------------------------------------------
def test_px4_boot_sequence_is_ready_only_once_aided_converged_and_held():
    h = EstimatorHealth(hold_s=2.0, max_pos_var_m2=0.1)
    assert h.verdict(0.0).ready is None  # nothing said yet
    h.on_status("ESTIMATOR_STATUS", 0xE4, 1.0)
    v = h.verdict(1.0)
    assert v.ready is False and "constant-position" in v.why and "horizontal position" in v.why
    h.on_status("ESTIMATOR_STATUS", 0x37F, 35.0)  # aided, all positions valid ...
    h.on_odometry(0, _cov(0.81), 35.0)  # ... but the variance is still large
    assert h.verdict(36.0).ready is False and "not converged" in h.verdict(36.0).why
    h.on_odometry(0, _cov(0.047), 40.0)
    assert h.verdict(41.0).ready is False  # good for 1 s ...
    # ... of 30: a GPS-grade variance (0.047 m^2 > 0.01) holds for gps_hold_s, EKF2 is still converging
    assert h.verdict(42.1).ready is False and "still converging" in h.verdict(42.1).why
    assert h.verdict(69.9).ready is False
    assert h.verdict(70.1).ready is True
    h.on_status("ESTIMATOR_STATUS", 0x37F | 1024, 71.0)  # GPS glitch
    assert h.verdict(80.0).ready is False and "GPS glitch" in h.verdict(80.0).why
    h.on_status("ESTIMATOR_STATUS", 0x37F, 81.0)
    h.on_odometry(-1, _cov(0.04), 81.0)
    assert h.verdict(90.0).ready is False and "quality -1" in h.verdict(90.0).why


def test_a_tight_estimate_is_held_only_hold_s():
    """An estimate whose variance is already tight (the mock's 1e-4 m^2, motion capture, RTK) waits hold_s."""
    h = EstimatorHealth(hold_s=2.0, max_pos_var_m2=0.1)
    h.on_status("ESTIMATOR_STATUS", 0x37F, 10.0)
    h.on_odometry(0, _cov(1e-4), 10.0)
    assert h.verdict(11.9).ready is False and h.verdict(12.1).ready is True
    h.on_odometry(0, _cov(0.02), 12.2)  # loosened: GPS-grade again, the longer hold applies from the start
    assert h.verdict(13.0).ready is False and h.verdict(40.1).ready is True


def test_ardupilot_ekf_flags_before_and_after_gps():
    h = EstimatorHealth(hold_s=1.0)
    h.on_status("EKF_STATUS_REPORT", 0x400, 4.4)
    assert h.verdict(5.0).ready is False and "not initialised" in h.verdict(5.0).why
    h.on_status("EKF_STATUS_REPORT", 0xA7, 7.0)  # attitude, velocities, vertical, constant-position mode
    assert h.verdict(20.0).ready is False
    h.on_status("EKF_STATUS_REPORT", 0x33F, 42.6)
    assert h.verdict(43.0).ready is False and h.verdict(43.7).ready is True


# ---- resets ----------------------------------------------------------------------------------------------
def test_reset_counter_change_reports_the_jump_beyond_the_motion():
    d = FrameResetDetector()
    assert d.update(0.00, [0, 0, -2], [1, 0, 0], 3) is None
    assert d.update(0.02, [0.02, 0, -2], [1, 0, 0], 3) is None
    r = d.update(0.04, [0.04 + 1.5, -22.0, -2.0], [1, 0, 0], 7)
    assert r is not None and "3 -> 7" in r.why
    np.testing.assert_allclose(r.delta, [1.5, -22.0, 0.0], atol=1e-9)


def test_a_step_without_a_counter_is_a_reset_motion_and_gaps_are_not():
    d = FrameResetDetector(jump_m=0.3, max_dt_s=0.25)
    t, p, v = 0.0, np.array([0.0, 0.0, -2.0]), np.array([5.0, 0.0, 0.0])
    d.update(t, p, v)
    for _ in range(50):  # 5 m/s, 50 Hz: 0.1 m per sample is motion, not a jump
        t += 0.02
        p = p + v * 0.02
        assert d.update(t, p, v) is None
    r = d.update(t + 0.02, p + v * 0.02 + [0.0, 0.8, 0.0], v)
    assert r is not None and "step" in r.why
    np.testing.assert_allclose(r.delta, [0.0, 0.8, 0.0], atol=1e-9)
    assert d.update(t + 2.0, p + [3.0, 0, 0], v) is None  # a 2 s gap: stale state, not a jump


# ---- re-anchoring in the loop ----------------------------------------------------------------------------
def _odometry(t, p, v, reset_counter, q=(0.0, 0.0, 0.0, 1.0)):
    return mavlink2.MAVLink_odometry_message(
        int(t * 1e6), 1, 1, *[float(x) for x in p], to_mavlink_quat(q), *[float(x) for x in v], 0.0, 0.0, 0.0,
        _cov(0.04), NAN_COV, reset_counter, 4, 0)


def _heartbeat():
    return _with_src(mavlink2.MAVLink_heartbeat_message(2, 12, 128 | 1, 6 << 16, 4, 3))


def _with_src(msg):
    msg._header = mavlink2.MAVLink_header(msg.get_msgId(), srcSystem=1, srcComponent=1)
    return msg


def _hover_flight(reanchor: bool, jump=(1.5, -22.0, 0.0)):
    """A vehicle hovering at its plan's point; at t = 1 s its estimator resets (the frame jumps by `jump`) and
    the state keeps reporting the same physical hover in the new frame.  Returns (faults, loop, seq)."""
    faults = []

    async def main():
        veh = MavlinkVehicle("udpin://127.0.0.1:9", profile=PX4)  # never opened
        veh._loop = asyncio.get_running_loop()
        veh._changed = asyncio.Event()
        veh._on_message(_heartbeat(), 0.0)
        ctl = SlowController()
        loop = ControlLoop(veh, ctl, ThrustModel(100.0), SafetyLimits(stale_s=1.0, max_error_m=3.0), lockstep=True)
        loop.on_fault = faults.append
        seq = FlightSequence(veh, loop, None, loop.limits)
        if not reanchor:
            veh.on_frame_reset = None
        p0 = np.array([0.0, 0.0, -2.5])
        veh._on_message(_with_src(_odometry(0.0, p0, [0, 0, 0], 3)), 0.0)
        plan = build_plan(Hover(p0, 0.0), 5.0, p0, 0.0, on_ground=False, home=p0 + [0, 0, 2.5], return_alt_m=None)
        seq.plan, seq.home = plan, p0 + [0, 0, 2.5]
        loop.home = seq.home
        loop.fly(plan)
        for k in range(1, 150):
            t = 0.02 * k
            p = p0 + (np.asarray(jump) if t >= 1.0 else 0.0)
            veh._on_message(_with_src(_odometry(t, p, [0, 0, 0], 7 if t >= 1.0 else 3)), t)
            loop._step(t)
        return loop, seq

    loop, seq = asyncio.run(main())
    return faults, loop, seq


def test_an_estimator_reset_re_anchors_the_reference_and_does_not_trip_the_tracking_failsafe():
    faults, loop, seq = _hover_flight(reanchor=True)
    assert faults == []
    assert len(seq.resets) == 1
    np.testing.assert_allclose(seq.plan.offset, [1.5, -22.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(loop.home, [1.5, -22.0, 0.0], atol=1e-9)
    assert loop.last_error_m < 1e-9  # the hover point moved with the frame
    assert any("estimator reset (ODOMETRY reset_counter 3 -> 7)" in e["text"] for e in seq.events)


def test_without_re_anchoring_the_same_reset_trips_the_tracking_failsafe():
    faults, _, _ = _hover_flight(reanchor=False)
    assert [f.kind for f in faults][:1] == ["tracking"]  # |e| = 22.05 m: the failure of issue 10


# ---- waiting for the estimate and anchoring at arming -----------------------------------------------------
class _Vehicle:
    """Just what the sequence's estimate wait and anchoring read."""

    backend = "fake"
    profile = PX4

    def __init__(self):
        self.estimator = EstimatorHealth(hold_s=0.3, gps_hold_s=0.6)
        self.clock = time.monotonic
        self.state = None
        self.statustexts = []
        self.on_frame_reset = None

    async def changed(self, timeout):
        await asyncio.sleep(min(timeout, 0.02))


class _Loop:
    rate_hz = 250.0
    home = None

    def now(self):
        return time.monotonic()


def test_the_start_up_waits_for_a_converged_estimate_and_says_what_is_missing():
    veh = _Vehicle()
    said = []
    seq = FlightSequence(veh, _Loop(), None, SafetyLimits(),
                         SequenceOptions(estimate_wait_s=5.0, estimate_report_s=0.2), say=said.append)

    async def boot():
        veh.estimator.on_status("ESTIMATOR_STATUS", 0xE4, time.monotonic())
        await asyncio.sleep(0.5)
        veh.state = VehicleState.make(p=(0.0, -60.0, 1.9))
        veh.estimator.on_status("ESTIMATOR_STATUS", 0x37F, time.monotonic())
        veh.estimator.on_odometry(0, _cov(0.8), time.monotonic())
        await asyncio.sleep(0.4)
        veh.estimator.on_odometry(0, _cov(0.04), time.monotonic())

    async def main():
        t0 = time.monotonic()
        task = asyncio.ensure_future(boot())
        await seq._wait_estimate()
        await task
        return time.monotonic() - t0

    waited = asyncio.run(main())
    assert waited >= 0.5 + 0.4 + 0.6 - 0.05  # aided, converged, held (GPS-grade variance: gps_hold_s)
    text = " | ".join(said)
    assert "constant-position" in text and "not converged" in text and "still converging" in text
    assert said[-1].startswith("estimate valid and converged")


def test_the_plan_is_anchored_at_the_state_at_arming_not_at_connect():
    veh = _Vehicle()
    loop = _Loop()
    made = []

    def make_plan(p, yaw, on_ground, home):
        made.append((np.array(p), np.array(home)))
        return build_plan(Hover(np.asarray(home) + [0, 0, -2.5], yaw), 2.0, p, yaw, on_ground=on_ground,
                          home=home, return_alt_m=None)

    seq = FlightSequence(veh, loop, make_plan, SafetyLimits(), say=lambda s: None)
    seq.home = np.array([0.0, 0.0, 0.0])  # the provisional plan's home (connect)
    veh.state = VehicleState.make(p=(0.4, -1.2, 1.7))  # where the converged estimate has the vehicle at arming
    asyncio.run(seq._anchor())
    np.testing.assert_allclose(made[-1][0], [0.4, -1.2, 1.7])
    np.testing.assert_allclose(seq.home, [0.4, -1.2, 1.7])
    np.testing.assert_allclose(seq.plan.sample(0.0).p, [0.4, -1.2, 1.7], atol=1e-9)
    np.testing.assert_allclose(loop.home, [0.4, -1.2, 1.7])


def test_a_reset_while_the_plan_is_built_is_applied_to_the_new_plan():
    veh = _Vehicle()
    loop = _Loop()
    seq = FlightSequence(veh, loop, None, SafetyLimits(), say=lambda s: None)
    veh.state = VehicleState.make(p=(0.0, 0.0, 0.0))

    def make_plan(p, yaw, on_ground, home):
        seq.on_frame_reset(FrameReset(0.0, np.array([0.0, 2.0, 0.0]), "test"))  # arrives mid-build
        return build_plan(Hover(np.asarray(home) + [0, 0, -2.5], yaw), 2.0, p, yaw, on_ground=on_ground,
                          home=home, return_alt_m=None)

    seq.make_plan = make_plan
    seq.plan = build_plan(Hover([0, 0, -2.5], 0.0), 2.0, [0, 0, 0], 0.0, on_ground=True, return_alt_m=None)
    seq.home = np.zeros(3)
    asyncio.run(seq._anchor())
    np.testing.assert_allclose(seq.plan.sample(0.0).p, [0.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(seq.home, [0.0, 2.0, 0.0])


def test_in_lockstep_the_estimate_hold_is_counted_in_vehicle_time_not_host_time():
    """A lockstep mock runs many times faster than the host clock: a 2 s hold counted on the host clock let the
    vehicle sit 30 s on the ground on a fast machine and 5 s on a slow one (flights then differed by machine)."""
    veh = MavlinkVehicle("udpin://127.0.0.1:9", profile=PX4)  # never opened
    veh._changed = asyncio.Event()
    veh._on_message(_heartbeat(), 0.0)
    t_vehicle = [0.0]
    veh.status_clock = lambda: t_vehicle[0]
    for k in range(31):  # 3 vehicle seconds of ESTIMATOR_STATUS at 10 Hz, all received within one host instant
        t_vehicle[0] = 0.1 * k
        veh._on_message(_with_src(mavlink2.MAVLink_estimator_status_message(
            int(t_vehicle[0] * 1e6), 0x37F, 0, 0, 0, 0, 0, 0, 0, 0)), 1000.0)
        ready = veh.estimate_verdict().ready
        assert ready is (t_vehicle[0] >= 2.0 - 1e-9), (t_vehicle[0], veh.estimate_verdict().why)


# ---- the hand-back ----------------------------------------------------------------------------------------
class _HandbackVehicle(_Vehicle):
    """PX4 that lands and disarms in AUTO.LAND but whose HEARTBEATs showing it are lost: after the disarm it
    reports OFFBOARD again (PX4 v1.15 returns to the last armable user mode), and every DO_SET_MODE is ACCEPTED."""

    def __init__(self):
        super().__init__()
        self.mode, self.armed, self.on_ground, self.requests = "OFFBOARD", True, False, 0

    async def set_mode(self, mode):
        self.requests += 1
        if self.requests == 2:  # the vehicle landed and disarmed while the first answer was being waited for
            self.armed, self.on_ground = False, True
        return 0  # MAV_RESULT_ACCEPTED


class _HoldLoop(_Loop):
    mode = "fly"

    def hold(self):
        self.mode = "hold"

    def keepalive(self):
        self.mode = "keepalive"


def test_the_hand_back_to_land_stops_asking_once_the_vehicle_is_down_and_disarmed():
    """A lossy link: AUTO.LAND is never confirmed by HEARTBEAT, and PX4 shows OFFBOARD after it disarmed.  The
    sequence must not keep asking to land a vehicle that is down (a late request lands it in AUTO.LAND and
    leaves the user a mode they did not choose), nor report the hand-back as failed."""
    veh, said = _HandbackVehicle(), []
    seq = FlightSequence(veh, _HoldLoop(), None, SafetyLimits(),
                         SequenceOptions(confirm_s=0.05, retry_s=0.01, handback_tries=10), say=said.append)
    asyncio.run(seq._handback("land", "mission complete"))
    assert seq.handed_back_to == "AUTO.LAND"
    assert veh.requests == 2, said  # asked again once, then saw it down and stopped
    assert any("not needed any more: landed and disarmed" in s for s in said)
