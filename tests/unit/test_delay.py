"""The link delay estimator (offboard/link/delay.py) and how the loop predicts by it, without a network."""

from __future__ import annotations

import random

import numpy as np
import pytest

from offboard.link.delay import LinkDelay
from offboard.runtime.loop import ControlLoop
from offboard.runtime.safety import SafetyLimits
from offboard.state import VehicleState
from offboard.trajectory import Hover

from test_runtime import TM, FakeVehicle, SlowController


def _link(est, *, offset, up, down, rate=1.0, n=40, period=0.1, jitter=0.0, seed=1, t0=5.0):
    """Feed `n` TIMESYNC round trips of a link whose vehicle clock is offset + rate * ours; returns the true
    state-to-actuation delay of a state received now (stamped down earlier, sent on at once)."""
    rng = random.Random(seed)
    for k in range(n):
        sent = t0 + k * period
        u = up + jitter * (2 * rng.random() - 1)
        d = down + jitter * (2 * rng.random() - 1)
        tc1 = offset + rate * (sent + u)
        est.add_timesync(sent, sent + u + d, tc1)
    return sent


@pytest.mark.parametrize("up,down", [(0.02, 0.02), (0.005, 0.035), (0.03, 0.001)])
def test_delay_is_uplink_plus_state_age_whatever_the_clock_offset_and_asymmetry(up, down):
    est = LinkDelay()
    offset = 1234.567  # the vehicle booted long before us
    now = _link(est, offset=offset, up=up, down=down)
    assert est.ready
    # a state sampled at vehicle time T arrives `down` later; its setpoint, sent at once, arrives `up` after that
    t_state = offset + (now - down)
    assert est.delay(now, t_state) == pytest.approx(up + down, abs=1e-9)
    # a state that waited 3 ms more in our hands is 3 ms older when its setpoint lands
    assert est.delay(now + 0.003, t_state) == pytest.approx(up + down + 0.003, abs=1e-9)
    assert est.summary()["rtt_ms"] == pytest.approx((up + down) * 1e3, abs=1e-6)


def test_a_vehicle_clock_at_another_rate_is_fitted():
    est = LinkDelay()
    rate = 0.9  # a SITL vehicle running at 90 % of real time
    now = _link(est, offset=10.0, up=0.02, down=0.02, rate=rate)
    assert est.summary()["clock_rate"] == pytest.approx(rate, rel=1e-6)
    later = now + 1.0  # 1 s after the last round trip: a rate-1 model would be 100 ms off
    t_state = 10.0 + rate * (later - 0.02)
    assert est.delay(later, t_state) == pytest.approx(rate * 0.04, abs=1e-6)


def test_jitter_is_averaged_and_late_replies_are_not_used():
    est = LinkDelay()
    now = _link(est, offset=0.0, up=0.02, down=0.02, jitter=0.005, n=32)
    assert est.delay(now, now - 0.02) == pytest.approx(0.04, abs=0.003)
    for k in range(10):  # replies stuck 300 ms in a queue: rejected by their round trip
        est.add_timesync(now + 0.1 * k, now + 0.1 * k + 0.34, now + 0.1 * k + 0.32)
    assert est.delay(now, now - 0.02) == pytest.approx(0.04, abs=0.003)
    assert not est.add_timesync(now, now + 0.6, now + 0.3)  # beyond max_rtt_s
    assert not est.add_timesync(now, now - 0.001, now)  # a reply before its request


def test_no_estimate_means_no_prediction_and_a_wild_one_is_clipped():
    est = LinkDelay(min_samples=3, max_delay_s=0.25)  # (the default is 0.15 s)
    assert not est.ready and est.delay(1.0, 0.5) == 0.0
    est.add_timesync(0.0, 0.01, 0.005)
    est.add_timesync(0.1, 0.11, 0.105)
    assert est.delay(0.2, 0.19) == 0.0  # two samples: not yet
    est.add_timesync(0.2, 0.21, 0.205)
    assert est.delay(0.2, 0.195) == pytest.approx(0.01)
    assert est.delay(0.2, -5.0) == 0.25 and est.clipped == 1  # a state 5 s old: at most max_delay_s


class DelayVehicle(FakeVehicle):
    """A FakeVehicle with the link's delay estimator, fed 40 ms round trips, 20 ms uplink, clock offset 100 s."""

    def __init__(self):
        super().__init__()
        self.delay = LinkDelay()
        self.time_base = None
        self.timesync_by_loop = False
        self.found = True
        self.timesync_flags = []
        _link(self.delay, offset=100.0, up=0.02, down=0.02, t0=-5.0, n=40)

    def send_setpoint(self, rates, thrust_n, tm, timesync=False):
        self.timesync_flags.append(timesync)
        return super().send_setpoint(rates, thrust_n, tm)


def test_auto_prediction_uses_the_estimate_per_step_and_zero_turns_it_off():
    veh = DelayVehicle()
    loop = ControlLoop(veh, SlowController(), TM, SafetyLimits(), rate_hz=250.0, predict_s="auto",
                       clock=lambda: 1.0)
    assert veh.timesync_by_loop and veh.time_base is loop.clock
    loop.fly(Hover([0, 0, -2]), t0=0.0)
    # a state sampled 20 ms before "now" (vehicle clock 100 + t), moving north at 1 m/s
    veh.state = VehicleState.make(t=100.0 + 1.0 - 0.02, p=(0, 0, -2), v=(1.0, 0, 0))
    veh.state_rx = 1.0
    loop._step(1.0)
    assert loop.last_predict_s == pytest.approx(0.04, abs=1e-6)
    assert loop.stats.predict[-1] == pytest.approx(0.04, abs=1e-6)
    row = loop.log_array()[-1]
    from offboard.runtime.loop import COL_PREDICT, COL_T

    assert row[COL_PREDICT] == pytest.approx(0.04, abs=1e-6) and row[COL_T] == pytest.approx(1.0)
    assert veh.timesync_flags == [True]  # the first setpoint carries a TIMESYNC request, the next 0.1 s none
    loop._step(1.0)
    assert veh.timesync_flags == [True, False]
    off = ControlLoop(DelayVehicle(), SlowController(), TM, SafetyLimits(), predict_s=0.0)
    assert off.delay is None and not off.vehicle.timesync_by_loop
    fixed = ControlLoop(DelayVehicle(), SlowController(), TM, SafetyLimits(), predict_s=0.03)
    assert fixed.delay is None and fixed.predict_s == 0.03
    with pytest.raises(ValueError):
        ControlLoop(DelayVehicle(), SlowController(), TM, SafetyLimits(), predict_s=-0.01)


def test_predict_ms_option_parsing():
    from offboard.config import ConfigError
    from offboard.runtime.app import _predict_s

    assert _predict_s("auto") == "auto" and _predict_s("AUTO ") == "auto"
    assert _predict_s("40") == pytest.approx(0.04) and _predict_s(0) == 0.0
    for bad in ("soon", "-5", "nan", 5000):
        with pytest.raises(ConfigError, match="--predict-ms"):
            _predict_s(bad)


def test_predict_state_turns_the_attitude_by_the_body_rates_and_moves_at_constant_velocity():
    from offboard.math.rotations import quat_from_axis_angle, quat_from_euler, quat_mul
    from offboard.runtime.loop import predict_state

    st = VehicleState.make(t=1.0, p=(1, 2, 3), v=(0.5, -1.0, 0.2), q=quat_from_euler(0.1, 0.2, 0.3),
                           w=(0.3, -0.7, 1.1))
    got = predict_state(st, 0.04)
    w = np.asarray(st.w)
    want_q = quat_mul(st.q, quat_from_axis_angle(w, float(np.linalg.norm(w)) * 0.04))  # body-axis turn: q (x) dq
    np.testing.assert_allclose(got.q, want_q, atol=1e-15)
    np.testing.assert_allclose(got.p, [1.02, 1.96, 3.008], atol=1e-15)
    assert got.t == pytest.approx(1.04) and got.v is st.v
    still = predict_state(VehicleState.make(q=st.q), 0.04)
    np.testing.assert_array_equal(still.q, st.q)


def test_priority_is_raised_only_where_permitted_and_off_the_simulators_machine():
    import os

    from offboard.runtime.priority import on_this_machine, raise_priority

    assert on_this_machine("udpout://127.0.0.1:14550") and on_this_machine("tcp://localhost:5760")
    assert on_this_machine("udpin://127.0.0.1:14541")
    assert not on_this_machine("udpin://0.0.0.0:14540") and not on_this_machine("udpin://192.168.1.5:14540")
    assert not on_this_machine("serial:///dev/ttyUSB0:921600")
    before = (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0))
    text, restore = raise_priority("auto")
    assert any(w in text for w in ("SCHED_FIFO priority 10", "nice -10", "normal priority"))
    restore()
    assert (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0)) == before  # always undone
    assert raise_priority(0)[0].startswith("normal priority")


def test_a_stalling_vehicle_clock_does_not_throw_single_steps_far_ahead():
    est = LinkDelay(state_window=25)
    now = _link(est, offset=0.0, up=0.02, down=0.02)
    taus = []
    for k in range(40):  # states 20 ms old on arrival; every 10th stamped 150 ms late (the simulator stalled)
        t_rx = now + 0.004 * k
        t_state = t_rx - 0.02 - (0.15 if k % 10 == 5 else 0.0)
        taus.append(est.delay(t_rx + 0.0003, t_state, t_rx))
    assert max(taus) == pytest.approx(0.0403, abs=1e-6)  # the lower quartile of the link's part: spikes outvoted
    # a keepalive step 6 ms after the newest state arrived predicts by that much more, a late state by 10 ms more
    assert est.delay(t_rx + 0.006, t_state, t_rx) == pytest.approx(0.046, abs=1e-6)
    assert est.delay(t_rx + 0.3, t_state, t_rx) == pytest.approx(0.05, abs=1e-6)
    # a clock "rate" 30 % off is a stall, not a clock: the fit keeps 1
    est2 = LinkDelay()
    _link(est2, offset=0.0, up=0.02, down=0.02, rate=0.7)
    assert est2.summary()["clock_rate"] == 1.0
