"""PX4 personality: the autopilot's own modes -- AUTO.TAKEOFF, Hold, AUTO.LAND with land detection and
auto-disarm, AUTO.RTL."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import Sim, ack_of

ACCEPTED = 0
TAKEOFF, HOLD, LAND = (4 << 16) | (2 << 24), (4 << 16) | (3 << 24), (4 << 16) | (6 << 24)


def _takeoff(sim, alt_param=float("nan")):
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    assert ack_of(sim.command(22, 0, 0, 0, float("nan"), float("nan"), float("nan"), alt_param)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == TAKEOFF


def test_auto_takeoff_reaches_mis_takeoff_alt_then_holds():
    sim = Sim()
    _takeoff(sim)
    sim.run(0.5)
    assert sim.ap.telemetry(245, sim.t).landed_state == mav.MAV_LANDED_STATE_TAKEOFF
    assert sim.run(6.0, until=lambda s: s.heartbeat().custom_mode == HOLD)
    assert sim.height == pytest.approx(2.5, abs=0.3)
    sim.run(2.0)
    assert sim.height == pytest.approx(2.5, abs=0.1)
    assert np.linalg.norm(sim.state.p[:2]) < 0.05 and sim.ap.armed
    assert sim.ap.telemetry(245, sim.t).landed_state == mav.MAV_LANDED_STATE_IN_AIR


def test_takeoff_altitude_parameter_and_amsl_command():
    sim = Sim(params={"MIS_TAKEOFF_ALT": 4.0})
    home_amsl = sim.ap.geo.alt(sim.ap.home)
    _takeoff(sim, home_amsl + 1.0)  # below MIS_TAKEOFF_ALT: the minimum is used
    assert any("minimum takeoff altitude" in t for t in sim.statustexts())
    assert sim.run(8.0, until=lambda s: s.heartbeat().custom_mode == HOLD)
    assert sim.height == pytest.approx(4.0, abs=0.3)


def test_auto_land_lands_detects_landing_and_disarms():
    sim = Sim(airborne=True)
    assert ack_of(sim.command(21)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == LAND
    sim.run(1.5)
    assert sim.state.v[2] == pytest.approx(0.7, abs=0.1)  # MPC_LAND_SPEED
    assert sim.ap.telemetry(245, sim.t).landed_state == mav.MAV_LANDED_STATE_LANDING
    assert sim.run(8.0, until=lambda s: s.vehicle.on_ground)
    t_touch = sim.t
    assert sim.run(6.0, until=lambda s: not s.ap.armed)
    assert 2.5 <= sim.t - t_touch <= 4.5  # ~1 s land detection + COM_DISARM_LAND 2 s
    assert "Disarmed by landing" in sim.statustexts()
    assert sim.ap.telemetry(245, sim.t).landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    assert not sim.vehicle.crashed
    # disarmed, PX4 returns to the last user-selected mode that allows arming (Commander UserModeIntention;
    # the real SIH: tests/conformance/test_20_flight.py): here the Hold it was started in
    assert sim.heartbeat().custom_mode == HOLD


def test_rtl_returns_home_and_lands():
    sim = Sim(params={"RTL_RETURN_ALT": 4.0, "RTL_DESCEND_ALT": 3.0})
    _takeoff(sim)
    sim.run(5.0)
    sp = mav.MAVLink_set_position_target_local_ned_message  # fly away in offboard, then return
    target = sim.state.p + np.array([4.0, 3.0, 0.0])
    sim.stream(lambda s: sp(0, 1, 1, 1, 0b0000_1111_1111_1000, *target, 0, 0, 0, 0, 0, 0, 0, 0), 20.0)
    sim.run(1.2)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    sim.run(4.0)
    assert np.linalg.norm(sim.state.p[:2] - target[:2]) < 0.3
    assert ack_of(sim.command(20)).result == ACCEPTED
    sim.stop_streams()
    assert sim.run(25.0, until=lambda s: not s.ap.armed)
    assert np.linalg.norm(sim.state.p[:2]) < 0.3 and sim.vehicle.on_ground and not sim.vehicle.crashed
