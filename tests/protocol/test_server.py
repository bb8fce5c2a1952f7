"""The mock's MAVLink server over real loopback UDP: ports, heartbeat, commands, per-link streams, lockstep,
link faults, the tlog.  Every test bounds its waits and stops its server."""

from __future__ import annotations

import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from _mock_helpers import (
    autopilot_factory, connect, fake_factory, free_udp_port, mavlink, mavutil, recv,
)
from sitl_mock.link_faults import LinkFaults, LinkFaultSpec, VehicleFaults, WindChange
from sitl_mock.plant import SensorNoise
from sitl_mock.server import MockServer, ServerConfig, px4_default_links


def _udpin_cfg(n_links=1, **kw) -> ServerConfig:
    links = [f"udpin://127.0.0.1:{free_udp_port()}" for _ in range(n_links)]
    kw.setdefault("autopilot_factory", autopilot_factory())
    kw.setdefault("status_interval_s", 0)
    return ServerConfig(links=links, **kw)


def _client(srv, link=0, sysid=255, compid=190):
    c = connect(f"udpout:127.0.0.1:{srv.local_port(link)}", sysid, compid)
    c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return c


# ---------------------------------------------------------------------------------------------------------
# ports and heartbeat
# ---------------------------------------------------------------------------------------------------------
def test_px4_default_ports_follow_px4_rc_mavlink():
    off, gcs = px4_default_links(0)
    assert (off.bind[1], off.remote) == (14580, ("127.0.0.1", 14540))
    assert (gcs.bind[1], gcs.remote) == (18570, ("127.0.0.1", 14550))
    off3, gcs3 = px4_default_links(3)
    assert (off3.bind[1], off3.remote[1], gcs3.bind[1], gcs3.remote[1]) == (14583, 14543, 18573, 14550)
    assert px4_default_links(12)[0].remote[1] == 14549  # PX4: one API port for instances above 9


@pytest.mark.fixed_ports
def test_heartbeat_at_1hz_from_compid_1_on_the_default_ports():
    api = connect("udpin:127.0.0.1:14540")
    gcs = connect("udpin:127.0.0.1:14550")
    try:
        with MockServer(ServerConfig(autopilot_factory=autopilot_factory(), status_interval_s=0)) as srv:
            assert [ln["local"][1] for ln in srv.link_info()] == [14580, 18570]
            times = []
            first = None
            deadline = time.monotonic() + 8
            while len(times) < 4 and time.monotonic() < deadline:
                hb = recv(api, "HEARTBEAT", 2.0)
                assert hb is not None, "no HEARTBEAT on udp 14540"
                first = first or hb
                times.append(time.monotonic())
            g = recv(gcs, "HEARTBEAT", 3.0)
            # both links talk from the ports PX4 listens on, so clients reply there
            assert {a[1] for a in api.clients} == {14580}
            assert g is not None and {a[1] for a in gcs.clients} == {18570}
    finally:
        api.close()
        gcs.close()
    assert first.get_srcSystem() == 1 and first.get_srcComponent() == 1
    assert first.autopilot in (mavlink.MAV_AUTOPILOT_PX4,) and first.type == mavlink.MAV_TYPE_QUADROTOR
    gaps = np.diff(times)
    assert len(gaps) == 3 and all(0.8 < gp < 1.2 for gp in gaps), gaps


def test_instance_shifts_ports_and_sysid():
    api = connect("udpin:127.0.0.1:14542")
    try:
        with MockServer(ServerConfig(instance=2, autopilot_factory=autopilot_factory(), status_interval_s=0)) as srv:
            assert [ln["local"][1] for ln in srv.link_info()] == [14582, 18572]
            hb = recv(api, "HEARTBEAT", 3.0)
            assert hb is not None
            assert {a[1] for a in api.clients} == {14582}
    finally:
        api.close()
    assert hb.get_srcSystem() == 3 and hb.get_srcComponent() == 1  # PX4 rcS: MAV_SYS_ID = instance + 1


def test_udpin_link_replies_to_the_last_sender():
    with MockServer(_udpin_cfg()) as srv:
        a = _client(srv)
        assert recv(a, "HEARTBEAT", 3.0) is not None
        b = _client(srv)  # a second client takes the link over, as with PX4
        assert recv(b, "HEARTBEAT", 3.0) is not None
        assert srv.call(lambda: srv.links[0].peer)[1] == b.port.getsockname()[1]
        a.close()
        b.close()


# ---------------------------------------------------------------------------------------------------------
# commands and streams
# ---------------------------------------------------------------------------------------------------------
def _command(c, cmd, *params, timeout=3.0, target=1):
    p = list(params) + [0.0] * (7 - len(params))
    c.mav.command_long_send(target, 1, cmd, 0, *p)
    return recv(c, "COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)


def test_pymavlink_client_arms_and_disarms_with_acks():
    with MockServer(_udpin_cfg()) as srv:
        c = _client(srv)
        assert recv(c, "HEARTBEAT", 3.0) is not None
        ack = _command(c, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # during the estimator's boot phase
        assert ack is not None and ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED, ack
        deadline = time.monotonic() + 5.0
        boot_s = srv.call(lambda: srv.autopilot.estimator.m.boot_s)
        while srv.now < boot_s + 0.05 and time.monotonic() < deadline:
            time.sleep(0.05)
        ack = _command(c, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # GPS fused: arming possible
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.target_system == 255 and ack.target_component == 190
        hb = recv(c, "HEARTBEAT", 3.0, cond=lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None, "HEARTBEAT never showed SAFETY_ARMED"
        ack = _command(c, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        hb = recv(c, "HEARTBEAT", 3.0, cond=lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None
        c.close()


def _stream_rate(c, msg_type, seconds):
    """Rate [Hz] of msg_type in vehicle time (time_boot_ms), over `seconds` of wall time or what is buffered."""
    t_end = time.monotonic() + seconds
    ms = []
    while time.monotonic() < t_end:
        m = c.recv_match(type=msg_type, blocking=True, timeout=0.1)
        if m is not None:
            ms.append(m.time_boot_ms)
    assert len(ms) > 5, ms
    return (len(ms) - 1) / ((ms[-1] - ms[0]) * 1e-3)


def test_set_message_interval_changes_the_rate_on_that_link_only():
    with MockServer(_udpin_cfg(n_links=2)) as srv:
        a, b = _client(srv, 0), _client(srv, 1)
        assert recv(a, "HEARTBEAT", 3.0) and recv(b, "HEARTBEAT", 3.0)
        default_hz = srv.call(lambda: srv.links[1].intervals.get(31))
        assert default_hz, "ATTITUDE_QUATERNION is not streamed by default"
        default_hz = 1.0 / default_hz
        ack = _command(a, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 31, 1e6 / 100.0)  # 100 Hz on link 0
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        time.sleep(0.1)
        for c in (a, b):  # drain what was sent before the change
            while c.recv_match(blocking=False) is not None:
                pass
        ra = _stream_rate(a, "ATTITUDE_QUATERNION", 1.0)
        rb = _stream_rate(b, "ATTITUDE_QUATERNION", 0.3)  # link 1's backlog of the same second, and more
        a.close()
        b.close()
    assert abs(ra - 100.0) < 5.0, ra
    assert abs(rb - default_hz) < 0.1 * default_hz, (rb, default_hz)


# ---------------------------------------------------------------------------------------------------------
# lockstep
# ---------------------------------------------------------------------------------------------------------
def _set_state_rate(c, hz=250.0) -> int:
    """State at 250 Hz, then answer the state a lockstep server sent while we waited for the ACKs, if it got
    here (the server waits for that answer; mavutil keeps the last message of each type in c.messages).
    Returns the time_boot_ms answered (-1: none)."""
    for mid in (31, 32):
        ack = _command(c, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    return _kick(c)


def _kick(c) -> int:
    m = c.messages.get("ATTITUDE_QUATERNION")
    if m is None:
        return -1
    _answer(c, m.time_boot_ms)
    return m.time_boot_ms


def _answer(c, t_ms, roll_rate=0.0, thrust=0.0):
    c.mav.set_attitude_target_send(t_ms, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], roll_rate, 0.0, 0.0, thrust)


def test_lockstep_time_advances_only_when_the_client_answers():
    with MockServer(_udpin_cfg(lockstep=True, lockstep_timeout_s=30.0)) as srv:
        c = _client(srv)
        _set_state_rate(c)
        q = recv(c, "ATTITUDE_QUATERNION", 3.0)
        assert q is not None
        t_wait = srv.now
        time.sleep(0.4)  # no answer: the clock stands still (timeout 30 s)
        assert srv.now == t_wait
        assert recv(c, "ATTITUDE_QUATERNION", 0.3, cond=lambda m: m.time_boot_ms > q.time_boot_ms) is None
        seen = [q.time_boot_ms]
        for _ in range(50):
            _answer(c, seen[-1])
            m = recv(c, "ATTITUDE_QUATERNION", 3.0, cond=lambda m: m.time_boot_ms > seen[-1])
            assert m is not None
            seen.append(m.time_boot_ms)
        assert np.all(np.diff(seen) == 4), np.diff(seen)  # one 4 ms period per answer
        assert srv.lockstep_timeouts == 0
        c.close()


def test_lockstep_times_out_without_answers():
    with MockServer(_udpin_cfg(lockstep=True, lockstep_timeout_s=0.1)) as srv:
        c = _client(srv)
        _set_state_rate(c)
        assert recv(c, "ATTITUDE_QUATERNION", 3.0) is not None
        t0, w0 = srv.now, time.monotonic()
        time.sleep(1.0)
        dt_sim = srv.now - t0
        dt_wall = time.monotonic() - w0
        c.close()
    periods = dt_sim / 0.004
    assert 0.5 * dt_wall / 0.1 < periods < 1.5 * dt_wall / 0.1 + 1, (periods, dt_wall)


def _lockstep_flight(seed: int, answers: int = 650):
    """A deterministic offboard controller in lockstep: stream setpoints, switch to OFFBOARD and arm at 1.1 s
    (PX4 wants > 1 s of setpoints first), climb, then roll against the gyro.  Every action is sent in answer
    to a state, with the setpoint last.  Returns what it received and the server's true-state trace."""
    vf = VehicleFaults(SensorNoise(0.02, 0.02, 0.002, 0.01, (0.003, -0.002, 0.001), seed=seed),
                       (WindChange(0.0, (2.0, -1.0, 0.0), (0.8, 0.8, 0.3), 1.0),))
    cfg = _udpin_cfg(lockstep=True, lockstep_timeout_s=5.0, seed=seed, vehicle_faults=vf, trace_states=True)
    states = []
    with MockServer(cfg) as srv:
        c = _client(srv)
        last = _set_state_rate(c)
        n = 0
        switched = False
        deadline = time.monotonic() + 60
        while n < answers and time.monotonic() < deadline:
            m = c.recv_match(type=["ATTITUDE_QUATERNION", "LOCAL_POSITION_NED"], blocking=True, timeout=3.0)
            assert m is not None, "lockstep stalled"
            states.append((m.get_type(), m.get_payload()))
            if m.get_type() != "ATTITUDE_QUATERNION" or m.time_boot_ms <= last:
                continue
            last = t = m.time_boot_ms
            if t >= 1100 and not switched:
                switched = True
                c.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
                c.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            thrust = 0.0 if t < 1100 else (0.8 if t < 2000 else 0.6)
            _answer(c, t, roll_rate=(0.3 - 0.5 * m.rollspeed) if t >= 2000 else 0.0, thrust=thrust)
            n += 1
        trace = srv.call(lambda: [(t, x.tobytes()) for t, x in srv.trace])
        hb = srv.call(lambda: srv.autopilot.heartbeat(srv.now))
        timeouts = srv.lockstep_timeouts
        c.close()
    assert n == answers
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 6 << 16, hb
    return states, trace, timeouts


def test_lockstep_same_seed_same_flight_bit_for_bit():
    a, ta, to_a = _lockstep_flight(seed=5)
    b, tb, to_b = _lockstep_flight(seed=5)
    c, tc, _ = _lockstep_flight(seed=6)
    assert to_a == to_b == 0
    n = min(len(ta), len(tb))
    assert n >= 650  # one tick per 4 ms lockstep period
    assert ta[:n] == tb[:n]  # the true state after every tick, bit for bit
    assert a[:len(b)] == b[:len(a)] and len(a) > 1000  # and what the controller received
    assert tc[:n] != ta[:n]  # the comparison can fail: another seed, another flight
    x0, x = np.frombuffer(ta[0][1]), np.frombuffer(ta[n - 1][1])
    assert np.all(np.isfinite(x)) and x[2] < x0[2] - 0.5, "the vehicle should have climbed"
    assert abs(x[10]) > 0.05, "and be rolling"


# ---------------------------------------------------------------------------------------------------------
# link faults
# ---------------------------------------------------------------------------------------------------------
def test_downlink_loss_10_percent_is_measured():
    faults = LinkFaults(down=LinkFaultSpec(loss=0.10))
    cfg = _udpin_cfg(lockstep=True, lockstep_timeout_s=5.0, seed=11, link_faults=faults,
                     autopilot_factory=fake_factory)
    got = set()
    with MockServer(cfg) as srv:
        c = _client(srv)
        # the commands' ACKs are on the lossy link too: retry
        for _ in range(20):
            if _command(c, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 31, 4000, timeout=0.3):
                break
        got.add(_kick(c))
        t_end = time.monotonic() + 30
        while srv.now < 8.0 and time.monotonic() < t_end:
            m = c.recv_match(type="ATTITUDE_QUATERNION", blocking=True, timeout=0.2)
            if m is not None and m.time_boot_ms not in got:
                got.add(m.time_boot_ms)
                _answer(c, m.time_boot_ms)
        sent = srv.call(lambda: srv.links[0].tx_by_id[31])
        counts = srv.call(lambda: srv.links[0].down.counts.__dict__.copy())
        c.close()
    got.discard(-1)
    lost = 1.0 - len(got) / sent
    assert sent > 1500
    assert 0.08 < lost < 0.12, (lost, sent, counts)
    assert 0.08 < counts["dropped"] / counts["offered"] < 0.12


def test_latency_is_measured_on_the_round_trip():
    def rtts(latency_ms):
        faults = LinkFaults(up=LinkFaultSpec(latency_ms=latency_ms), down=LinkFaultSpec(latency_ms=latency_ms))
        out = []
        with MockServer(_udpin_cfg(link_faults=faults)) as srv:
            c = _client(srv)
            assert recv(c, "HEARTBEAT", 3.0) is not None
            for _ in range(8):
                t0 = time.monotonic()
                ack = _command(c, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 31, 20000, timeout=2.0)
                assert ack is not None
                out.append(time.monotonic() - t0)
            c.close()
        return statistics.median(out)

    base = rtts(0.0)
    slow = rtts(40.0)
    assert base < 0.02, base
    assert 0.075 < slow - base < 0.095, (slow, base)  # 40 ms each way


# ---------------------------------------------------------------------------------------------------------
# tlog
# ---------------------------------------------------------------------------------------------------------
def _mavlogdump() -> list[str]:
    for d in (Path(sys.executable).parent, *map(Path, os.environ.get("PATH", "").split(os.pathsep))):
        p = d / "mavlogdump.py"
        if p.is_file():
            return [sys.executable, str(p)]
    found = shutil.which("mavlogdump.py")
    if found:
        return [sys.executable, found]
    pytest.fail("pymavlink's mavlogdump.py is not installed next to the interpreter or on PATH")


def test_tlog_round_trips_through_mavutil_and_mavlogdump(tmp_path):
    path = tmp_path / "run.tlog"
    with MockServer(_udpin_cfg(log_path=path)) as srv:
        c = _client(srv)
        assert recv(c, "HEARTBEAT", 3.0) is not None
        assert _command(c, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) is not None
        assert recv(c, "ATTITUDE_QUATERNION", 2.0) is not None
        c.close()
    assert path.stat().st_size > 0
    log = mavutil.mavlink_connection(str(path), dialect="common")
    seen = {}
    t_prev = 0.0
    monotonic = True
    while True:
        m = log.recv_match()
        if m is None:
            break
        if m.get_type() == "BAD_DATA":
            pytest.fail(f"bad data in the tlog: {m}")
        seen.setdefault((m.get_srcSystem(), m.get_type()), 0)
        seen[(m.get_srcSystem(), m.get_type())] += 1
        monotonic &= m._timestamp >= t_prev - 1e-6
        t_prev = m._timestamp
    log.close()
    assert (1, "HEARTBEAT") in seen and (1, "COMMAND_ACK") in seen and (1, "ATTITUDE_QUATERNION") in seen
    assert (255, "HEARTBEAT") in seen and (255, "COMMAND_LONG") in seen  # the other direction
    assert abs(t_prev - time.time()) < 60  # UNIX time stamps
    out = subprocess.run([*_mavlogdump(), "--types", "HEARTBEAT,COMMAND_LONG,COMMAND_ACK", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "COMMAND_LONG" in out.stdout and "COMMAND_ACK" in out.stdout and "HEARTBEAT" in out.stdout
    csv = subprocess.run([*_mavlogdump(), "--format", "csv", "--types", "COMMAND_ACK", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert csv.returncode == 0 and "400" in csv.stdout


# ---------------------------------------------------------------------------------------------------------
# the time base without sockets
# ---------------------------------------------------------------------------------------------------------
def test_simulate_steps_the_autopilot_at_least_at_the_rate_loop_rate():
    srv = MockServer(_udpin_cfg(autopilot_factory=fake_factory))
    srv.simulate(1.0)
    assert srv.steps == 1000 and math.isclose(srv.now, 1.0)
    assert srv.autopilot.steps == 500  # 400 Hz rate loop on 1 kHz physics: uniform ticks of 2 steps
    assert abs(srv.vehicle.true_state().t - 1.0) < 1e-9


def test_vehicle_faults_are_applied_at_their_vehicle_time():
    from sitl_mock.link_faults import MotorLoss, PayloadDrop
    vf = VehicleFaults(None, (PayloadDrop(0.5, 2.0), MotorLoss(0.7, 3, 0.4), WindChange(0.8, (0.0, 3.0, 0.0))))
    srv = MockServer(_udpin_cfg(autopilot_factory=fake_factory, vehicle_faults=vf))
    srv.simulate(0.499)
    assert srv.vehicle.mass_kg == pytest.approx(3.5)
    srv.simulate(0.002)
    assert srv.vehicle.mass_kg == pytest.approx(2.0)
    srv.simulate(0.4)
    assert list(srv.vehicle.plant.motor_efficiency) == [1.0, 1.0, 0.4, 1.0]
    assert list(srv.vehicle.plant.wind.velocity()) == [0.0, 3.0, 0.0]
