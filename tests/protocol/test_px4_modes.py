"""PX4 personality: DO_SET_MODE, the offboard-signal requirement, command targeting, HEARTBEAT encoding."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import Sim, ack_of, rates_setpoint

OFFBOARD = 393216  # 6 << 16
HOLD = 50593792  # (4 << 16) | (3 << 24)
POSCTL = 196608
ACCEPTED, TEMP_REJ, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4


def test_offboard_without_stream_disarmed_is_accepted_but_arming_is_refused():
    """PX4 v1.15 (measured on the real SIH): disarmed, DO_SET_MODE(OFFBOARD) is the user's intention and is
    ACCEPTED without a setpoint stream; arming there is TEMPORARILY_REJECTED until a setpoint arrives."""
    sim = Sim()
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == OFFBOARD
    out = sim.command(400, 1)
    assert ack_of(out).result == TEMP_REJ and not sim.ap.armed
    assert "no offboard signal" in out.rejected
    sim.send(rates_setpoint(thrust=0.0))
    sim.run(0.05)
    assert ack_of(sim.command(400, 1)).result == ACCEPTED


def test_offboard_refused_without_stream_when_flying():
    sim = Sim(airborne=True)  # armed in Hold
    out = sim.command(176, 1, 6, 0)
    assert ack_of(out).result == TEMP_REJ
    assert "Switching to Offboard is currently not possible" in sim.statustexts()
    assert sim.heartbeat().custom_mode == HOLD
    assert out.rejected


def test_offboard_accepted_after_a_single_setpoint_younger_than_com_of_loss_t():
    sim = Sim(airborne=True)
    sim.send(rates_setpoint(thrust=0.0))
    sim.run(0.55)  # older than COM_OF_LOSS_T (0.5 s on the real SIH): no signal
    assert ack_of(sim.command(176, 1, 6, 0)).result == TEMP_REJ
    h = sim.vehicle.hover_throttle()
    sim.send(rates_setpoint(thrust=h))  # ONE fresh setpoint is enough on PX4 v1.15 (MAVSDK's usual flow)
    sim.run(0.05)
    out = sim.command(176, 1, 6, 0)
    assert ack_of(out).result == ACCEPTED
    hb = sim.heartbeat()
    assert hb.custom_mode == OFFBOARD
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.base_mode == 1 | mav.MAV_MODE_FLAG_SAFETY_ARMED  # body-rate offboard: no STABILIZE/GUIDED/AUTO


def test_offboard_signal_is_the_age_of_the_last_setpoint_against_com_of_loss_t():
    sim = Sim(airborne=True, params={"COM_OF_LOSS_T": 1.0})
    sim.send(rates_setpoint(thrust=0.0))
    sim.run(1.1)
    assert ack_of(sim.command(176, 1, 6, 0)).result == TEMP_REJ  # 1.1 s old > 1 s
    sim.send(rates_setpoint(thrust=0.0))
    sim.run(0.9)
    assert ack_of(sim.command(176, 1, 6, 0)).result == ACCEPTED  # 0.9 s old


def test_packed_custom_mode_in_param2_acks_accepted_and_changes_nothing():
    sim = Sim()
    sim.stream(lambda s: rates_setpoint(thrust=0.0), 20.0)
    sim.run(1.5)
    out = sim.command(176, 1, OFFBOARD, 0)
    assert ack_of(out).result == ACCEPTED
    assert sim.heartbeat().custom_mode == HOLD


def test_other_modes_and_sub_modes():
    sim = Sim()
    assert ack_of(sim.command(176, 1, 3, 0)).result == ACCEPTED
    assert sim.heartbeat().custom_mode == POSCTL
    assert ack_of(sim.command(176, 1, 4, 6)).result == ACCEPTED  # AUTO.LAND
    assert sim.heartbeat().custom_mode == (4 << 16) | (6 << 24)
    # AUTO with sub 0 is MISSION, which needs a mission: refused
    assert ack_of(sim.command(176, 1, 4, 0)).result == TEMP_REJ
    assert "Switching to Mission is currently not possible" in sim.statustexts()
    # an unknown AUTO sub-mode
    assert ack_of(sim.command(176, 1, 4, 7)).result == TEMP_REJ
    assert "Unsupported auto mode" in sim.statustexts()
    # SET_MODE (#11) goes the same way and is ACKed as DO_SET_MODE
    out = sim.send(mav.MAVLink_set_mode_message(1, 1, HOLD))
    assert ack_of(out, 176).result == ACCEPTED and sim.heartbeat().custom_mode == HOLD


def test_manual_modes_need_manual_control():
    sim = Sim(manual_control=False)
    assert ack_of(sim.command(176, 1, 3, 0)).result == TEMP_REJ
    assert "Switching to Position is currently not possible" in sim.statustexts()
    sim2 = Sim(params={"COM_RC_IN_MODE": 4})
    assert ack_of(sim2.command(176, 1, 2, 0)).result == TEMP_REJ


def test_commands_for_another_system_or_broadcast_are_ignored_without_ack():
    sim = Sim()
    for target in ((2, 1), (0, 1), (0, 0), (1, 7)):
        out = sim.command(400, 1, target=target)
        assert ack_of(out) is None and out.rejected, target
        assert not sim.ap.armed
    # our own sysid+compid as the sender: dropped
    from sitl_mock.autopilot import Source
    out = sim.command(400, 1, source=Source(0, 1, 1))
    assert ack_of(out) is None and out.rejected
    # target_component 0 is fine
    assert ack_of(sim.command(400, 1, target=(1, 0))).result == ACCEPTED


def test_broadcast_allowed_for_capabilities_and_protocol_version():
    sim = Sim()
    out = sim.command(520, 1, target=(0, 0))
    assert ack_of(out).result == ACCEPTED
    assert any(r.msg.get_type() == "AUTOPILOT_VERSION" for r in out.replies)
    out = sim.command(519, 1, target=(0, 0))
    assert ack_of(out).result == ACCEPTED
    assert any(r.msg.get_type() == "PROTOCOL_VERSION" for r in out.replies)


def test_unknown_command_unsupported_and_command_int():
    sim = Sim()
    assert ack_of(sim.command(31000)).result == UNSUPPORTED
    out = sim.command(176, 1, 3, 0, use_int=True)  # COMMAND_INT is handled like COMMAND_LONG
    assert ack_of(out).result == ACCEPTED and sim.heartbeat().custom_mode == POSCTL


def test_non_finite_command_params_are_refused():
    sim = Sim()
    out = sim.command(176, 1, float("nan"), 0)
    assert ack_of(out).result == DENIED and out.rejected
    out = sim.command(400, float("inf"))
    assert ack_of(out).result == DENIED and not sim.ap.armed
    out = sim.command(22, 0, 0, 0, 0, 0, 0, float("inf"))
    assert ack_of(out).result == DENIED and sim.heartbeat().custom_mode == HOLD
    assert sim.state.is_finite()


@pytest.mark.parametrize("mode,bits", [((3, 0), 64 | 16), ((4, 3), 4 | 8 | 16), ((5, 0), 64)])
def test_heartbeat_base_mode_bits(mode, bits):
    sim = Sim()
    assert ack_of(sim.command(176, 1, *mode)).result == ACCEPTED
    hb = sim.heartbeat()
    assert hb.base_mode == 1 | bits
    assert hb.type == 2 and hb.autopilot == 12 and hb.system_status == mav.MAV_STATE_STANDBY
    assert ack_of(sim.command(400, 1)).result == ACCEPTED
    hb = sim.heartbeat()
    assert hb.base_mode == 1 | 128 | bits and hb.system_status == mav.MAV_STATE_ACTIVE


def test_mav_type_parameter_drives_heartbeat():
    assert Sim(params={"MAV_TYPE": 13}).heartbeat().type == 13
