"""PX4 personality: TIMESYNC, message intervals, REQUEST_MESSAGE, parameters, telemetry content."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav

from _harness import COMPANION, GCS, GROUND_Z, Sim, ack_of, float_bits, packs
from sitl_mock.autopilot import SetInterval
from sitl_mock.autopilot.params import bytewise_to_int
from sitl_mock.rate_control import RC_P

ACCEPTED, TEMP_REJ, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4


# -- TIMESYNC ---------------------------------------------------------------------------------------------
def test_timesync_reply_format():
    sim = Sim()
    sim.run(1.234)
    out = sim.send(mav.MAVLink_timesync_message(0, 987654321), COMPANION)
    (r,) = out.replies
    assert r.link == COMPANION.link
    assert r.msg.get_type() == "TIMESYNC"
    assert r.msg.tc1 == int(sim.t * 1e9) and r.msg.tc1 > 1_000_000_000  # ns since boot
    assert r.msg.ts1 == 987654321
    out = sim.send(mav.MAVLink_timesync_message(5, 987654321), COMPANION)  # a reply to our request
    assert not out.replies and out.rejected is None  # not answered, and not counted as bad input


# -- message intervals ------------------------------------------------------------------------------------
def test_set_message_interval_effects():
    sim = Sim()
    out = sim.command(511, 31, 20000, source=COMPANION)
    assert ack_of(out).result == ACCEPTED
    assert out.intervals == [SetInterval(COMPANION.link, 31, 20000.0)]
    out = sim.command(511, 32, -1)
    assert out.intervals == [SetInterval(GCS.link, 32, -1.0)]
    out = sim.command(511, 331, 0, float("nan"), float("nan"), 0, 0, float("nan"))  # NaN = unset: fine
    assert ack_of(out).result == ACCEPTED and out.intervals == [SetInterval(GCS.link, 331, 0.0)]
    # GET_MESSAGE_INTERVAL reports what was set (default otherwise)
    rep = [r.msg for r in sim.command(510, 31, source=COMPANION).replies if r.msg.get_type() == "MESSAGE_INTERVAL"]
    assert rep[0].interval_us == 20000
    rep = [r.msg for r in sim.command(510, 30).replies if r.msg.get_type() == "MESSAGE_INTERVAL"]
    assert rep[0].interval_us == 10000  # ATTITUDE 100 Hz on the onboard profile


@pytest.mark.parametrize("params", [
    (0, 100000),  # HEARTBEAT
    (77, 100000),  # COMMAND_ACK is no stream
    (4242, 100000),  # unknown id
    (31, 20000, 1),  # param3
    (31, 20000, 0, 2),  # param4
    (31, 20000, 0, 0, 0, 0, 1),  # param7 (response target)
])
def test_set_message_interval_failed_cases(params):
    sim = Sim()
    out = sim.command(511, *params)
    assert ack_of(out).result == FAILED and out.intervals == []


# -- REQUEST_MESSAGE ----------------------------------------------------------------------------------------
def test_request_message_autopilot_version_and_home():
    sim = Sim()
    out = sim.command(512, 148)
    assert ack_of(out).result == ACCEPTED
    (av,) = [r.msg for r in out.replies if r.msg.get_type() == "AUTOPILOT_VERSION"]
    for bit in (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE):
        assert av.capabilities & bit
    assert out.replies[-1].msg.get_type() == "COMMAND_ACK"  # message first, then the ACK
    out = sim.command(512, 242)
    (home,) = [r.msg for r in out.replies if r.msg.get_type() == "HOME_POSITION"]
    assert home.z == pytest.approx(GROUND_Z) and home.latitude == pytest.approx(473977420, abs=2)
    assert ack_of(sim.command(410)).result == ACCEPTED
    out = sim.command(512, 4242)
    assert ack_of(out).result == DENIED and len(out.replies) == 1
    out = sim.command(512, 31, 0, 0, 0, 0, 0, 2)  # response target 2: broadcast
    assert [r.link for r in out.replies if r.msg.get_type() == "ATTITUDE_QUATERNION"] == [None]


def test_every_telemetry_message_packs():
    sim = Sim()
    sim.command(400, 1)
    sim.run(0.1)
    ids = set(sim.ap.default_streams()) | set(sim.ap.default_streams("normal")) | {148, 242, 300}
    for i in ids:
        msg = sim.ap.telemetry(i, sim.t)
        assert msg is not None, i
        assert len(packs(msg)) > 10, i
    assert sim.ap.telemetry(4242, sim.t) is None


# -- telemetry content --------------------------------------------------------------------------------------
def test_state_messages():
    sim = Sim(airborne=True)
    sim.run(0.5)
    s = sim.state
    od = sim.ap.telemetry(331, sim.t)
    assert od.frame_id == mav.MAV_FRAME_LOCAL_NED and od.child_frame_id == mav.MAV_FRAME_LOCAL_NED
    assert od.estimator_type == mav.MAV_ESTIMATOR_TYPE_AUTOPILOT
    assert od.q[0] == pytest.approx(s.q[3], abs=1e-6) and od.z == pytest.approx(s.p[2], abs=1e-6)
    aq = sim.ap.telemetry(31, sim.t)
    assert aq.q1 == pytest.approx(s.q[3], abs=1e-6) and aq.q2 == pytest.approx(s.q[0], abs=1e-6)
    imu = sim.ap.telemetry(105, sim.t)
    assert imu.zacc == pytest.approx(-9.8, abs=0.3) and abs(imu.xacc) < 0.3  # specific force in hover
    assert imu.fields_updated & 0b111111
    assert sim.ap.telemetry(245, sim.t).landed_state == mav.MAV_LANDED_STATE_IN_AIR
    lp = sim.ap.telemetry(32, sim.t)
    assert lp.z == pytest.approx(s.p[2], abs=1e-6)
    gp = sim.ap.telemetry(33, sim.t)
    assert gp.relative_alt == pytest.approx(3000, abs=30)
    assert Sim().ap.telemetry(245, 0.0).landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_battery_sags_with_load_and_fault_hook():
    sim = Sim()
    v_idle = sim.ap.telemetry(147, sim.t).voltages[0]
    sim2 = Sim(airborne=True)
    sim2.run(1.0)
    b = sim2.ap.telemetry(147, sim2.t)
    assert b.voltages[0] < v_idle and b.current_battery > 1000  # > 10 A in hover
    assert b.voltages[4] == 65535 and b.battery_remaining <= 100
    sim2.ap.set_battery_sag(2.0)
    sim2.run(0.01)
    assert sum(sim2.ap.telemetry(147, sim2.t).voltages[:4]) < sum(b.voltages[:4]) - 1900
    assert sim2.ap.telemetry(1, sim2.t).voltage_battery < 16800 - 2000


# -- parameters -------------------------------------------------------------------------------------------
def _values(out):
    return [r.msg for r in out.replies if r.msg.get_type() == "PARAM_VALUE"]


def _name(pv):
    return pv.param_id if isinstance(pv.param_id, str) else pv.param_id.decode()


def test_param_request_list():
    sim = Sim()
    vals = _values(sim.send(mav.MAVLink_param_request_list_message(1, 1)))
    n = vals[0].param_count
    assert n == len(vals) and n > 60
    assert [v.param_index for v in vals] == list(range(n))
    names = [_name(v) for v in vals]
    for need in ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "THR_MDL_FAC", "MC_ROLLRATE_P", "MAV_TYPE",
                 "MIS_TAKEOFF_ALT", "IMU_GYRO_RATEMAX", "MAV_FWDEXTSP", "COM_DISARM_LAND", "MC_YR_INT_LIM"):
        assert need in names
    assert names == sorted(names)
    assert not sim.send(mav.MAVLink_param_request_list_message(0, 1)).replies  # PX4 wants its own sysid


def test_param_read_by_name_and_index_and_types():
    sim = Sim()
    (pv,) = _values(sim.send(mav.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1)))
    assert pv.param_value == pytest.approx(0.5) and pv.param_type == mav.MAV_PARAM_TYPE_REAL32  # as the real SIH
    (pv,) = _values(sim.send(mav.MAVLink_param_request_read_message(1, 1, b"MAV_TYPE", -1)))
    assert pv.param_type == mav.MAV_PARAM_TYPE_INT32 and bytewise_to_int(pv.param_value) == 2
    (hover,) = _values(sim.send(mav.MAVLink_param_request_read_message(1, 1, b"MPC_THR_HOVER", -1)))
    assert hover.param_value == pytest.approx(sim.vehicle.hover_throttle(), abs=1e-6)
    (by_idx,) = _values(sim.send(mav.MAVLink_param_request_read_message(1, 1, b"", hover.param_index)))
    assert _name(by_idx) == "MPC_THR_HOVER"
    out = sim.send(mav.MAVLink_param_request_read_message(1, 1, b"NO_SUCH_PARAM", -1))
    assert not out.replies and out.rejected


def test_param_set_echo_and_errors():
    sim = Sim()
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.8, mav.MAV_PARAM_TYPE_REAL32))
    (pv,) = _values(out)
    assert pv.param_value == pytest.approx(0.8) and out.replies[0].link is None  # broadcast echo
    assert sim.ap.params["COM_OF_LOSS_T"] == pytest.approx(0.8)
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", float_bits(4), mav.MAV_PARAM_TYPE_INT32))
    assert bytewise_to_int(_values(out)[0].param_value) == 4 and sim.ap.params["COM_OBL_RC_ACT"] == 4
    # wrong type: PX4 answers nothing and keeps the value
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", 5.0, mav.MAV_PARAM_TYPE_REAL32))
    assert not out.replies and sim.ap.params["COM_OBL_RC_ACT"] == 4
    # unknown name: nothing
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, mav.MAV_PARAM_TYPE_REAL32))
    assert not out.replies and out.rejected
    # out of range / NaN: refused, the current value re-sent, a STATUSTEXT says why
    for bad in (float_bits(9), ):
        out = sim.send(mav.MAVLink_param_set_message(1, 1, b"COM_OBL_RC_ACT", bad, mav.MAV_PARAM_TYPE_INT32))
        assert bytewise_to_int(_values(out)[0].param_value) == 4 and out.rejected
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"MC_ROLLRATE_P", float("nan"), mav.MAV_PARAM_TYPE_REAL32))
    assert math.isfinite(_values(out)[0].param_value) and any(r.msg.get_type() == "STATUSTEXT" for r in out.replies)


def test_param_overrides_at_construction():
    sim = Sim(params={"COM_OF_LOSS_T": 0.3, "MC_ROLLRATE_K": 1.5})
    assert sim.ap.params["COM_OF_LOSS_T"] == pytest.approx(0.3)
    assert sim.vehicle.rate_params.k[0] == pytest.approx(1.5)
    with pytest.raises(ValueError):
        Sim(params={"NO_SUCH_PARAM": 1})
    with pytest.raises(ValueError):
        Sim(params={"COM_OBL_RC_ACT": 11})


def _roll_response(sim, h):
    from _harness import enter_offboard, rates_setpoint
    enter_offboard(sim, thrust=h)
    sim.stop_streams()
    sim.stream(lambda s: rates_setpoint(roll=1.0, thrust=h + 0.05), 100.0)
    sim.run(0.06)
    return float(sim.state.w[0])


def test_setting_mc_rollrate_p_changes_the_rate_loop():
    sim = Sim()
    k = sim.vehicle.rate_params.k[0]
    p0 = sim.vehicle.rate_controller.rc[RC_P]
    out = sim.send(mav.MAVLink_param_set_message(1, 1, b"MC_ROLLRATE_P", 0.05, mav.MAV_PARAM_TYPE_REAL32))
    assert _values(out)[0].param_value == pytest.approx(0.05)
    assert sim.vehicle.rate_params.p[0] == pytest.approx(0.05)
    assert sim.vehicle.rate_controller.rc[RC_P] == pytest.approx(k * 0.05) and p0 != pytest.approx(k * 0.05)
    h = sim.vehicle.hover_throttle()
    soft = _roll_response(sim, h)
    stiff = _roll_response(Sim(), h)
    assert soft < 0.7 * stiff  # a softer P: the rate builds up more slowly
