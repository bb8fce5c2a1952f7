"""PX4 personality: COMPONENT_ARM_DISARM results, preflight refusals with STATUSTEXT, force, auto-disarm."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mav

from _harness import Sim, ack_of, enter_offboard, rates_setpoint

ACCEPTED, TEMP_REJ, DENIED, UNSUPPORTED = 0, 1, 2, 3


def test_arm_and_disarm_on_the_ground():
    sim = Sim()
    out = sim.command(400, 1)
    assert ack_of(out).result == ACCEPTED and sim.ap.armed
    assert ack_of(out).target_system == 255 and ack_of(out).target_component == 190
    assert sim.heartbeat().base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert ack_of(sim.command(400, 1)).result == ACCEPTED  # already armed: NOT_CHANGED -> ACCEPTED
    assert ack_of(sim.command(400, 0.6)).result == ACCEPTED  # lroundf(0.6) = 1
    sim.run(0.5)
    assert sim.height < 0.01  # armed in Hold on the ground: idle, stays down
    assert ack_of(sim.command(400, 0)).result == ACCEPTED and not sim.ap.armed
    assert not sim.heartbeat().base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED


def test_other_arm_values_are_unsupported():
    sim = Sim()
    out = sim.command(400, 2)
    assert ack_of(out).result == UNSUPPORTED and not sim.ap.armed
    assert any("Unsupported ARM_DISARM" in t for t in sim.statustexts())


def test_arming_refused_in_land_mode_even_with_21196():
    sim = Sim()
    assert ack_of(sim.command(176, 1, 4, 6)).result == ACCEPTED
    out = sim.command(400, 1, 21196)  # over MAVLink the force magic does not skip the checks
    assert ack_of(out).result == TEMP_REJ and not sim.ap.armed
    assert any(t.startswith("Arming denied") for t in sim.statustexts())
    assert out.rejected


def test_arming_refused_when_tilted():
    sim = Sim(attitude=(math.radians(60.0), 0.0, 0.0))
    out = sim.command(400, 1)
    assert ack_of(out).result == TEMP_REJ
    assert "Arming denied: vehicle not level" in sim.statustexts()


def test_arming_refused_in_offboard_after_the_stream_stopped():
    sim = Sim()
    enter_offboard(sim, thrust=0.0, arm=False)
    sim.stop_streams()
    sim.run(1.5)
    out = sim.command(400, 1)
    assert ack_of(out).result == TEMP_REJ
    assert "Arming denied: no offboard signal" in sim.statustexts()


def test_disarm_in_flight_needs_force():
    sim = Sim(airborne=True)
    assert sim.ap.armed and not sim.vehicle.on_ground
    out = sim.command(400, 0)
    assert ack_of(out).result == TEMP_REJ and sim.ap.armed
    assert "Disarming denied: not landed" in sim.statustexts()
    out = sim.command(400, 0, 21196)
    assert ack_of(out).result == ACCEPTED and not sim.ap.armed
    sim.run(0.2)
    assert np.all(sim.vehicle.motor_command_n == 0.0)  # motors off: the vehicle falls
    assert sim.state.v[2] > 1.0


def test_preflight_auto_disarm():
    sim = Sim(params={"COM_DISARM_PRFLT": 2.0})
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    sim.run(1.8)
    assert sim.ap.armed
    sim.run(0.4)
    assert not sim.ap.armed
    assert "Disarmed by auto preflight disarming" in sim.statustexts()


def test_offboard_arm_with_stream_and_sys_status_prearm_bit():
    sim = Sim()
    enter_offboard(sim, thrust=0.0, arm=False)
    st = sim.ap.telemetry(1, sim.t)
    assert st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    sim.send(rates_setpoint(thrust=0.0))
    assert sim.heartbeat().base_mode == 129
