"""The MAVLink boundary: URLs, asyncio transports over real loopback sockets and a pty, state assembly and the
setpoint encoding (w-first quaternions, normalized thrust) -- all the places that know MAVLink."""

import asyncio
import math
import os
import random

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from offboard.control.thrust_model import ThrustModel
from offboard.link.convert import StateAssembler, attitude_target, decode_attitude_target
from offboard.link.frames import to_mavlink_quat
from offboard.link.transport import MavlinkConnection
from offboard.link.urls import LinkUrlError, parse_link_url
from offboard.math.rotations import quat_from_euler, rot_bi

VEHICLE = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


def hb():
    return mavlink2.MAVLink_heartbeat_message(2, 12, 129, 393216, 4, 3)


def free_port():
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("url, expect", [
    ("udpin://0.0.0.0:14540", ("udpin", "0.0.0.0", 14540)),
    ("udpin://:14540", ("udpin", "0.0.0.0", 14540)),
    ("udpout://127.0.0.1:14580", ("udpout", "127.0.0.1", 14580)),
    ("tcp://localhost:5760", ("tcp", "localhost", 5760)),
])
def test_parse_network_urls(url, expect):
    a = parse_link_url(url)
    assert (a.scheme, a.host, a.port) == expect


def test_parse_serial_url_and_errors():
    a = parse_link_url("serial:///dev/ttyAMA0:921600")
    assert (a.device, a.baud) == ("/dev/ttyAMA0", 921600)
    for bad, why in [("udp://1.2.3.4:5", "udpin://"), ("udpin://host", "PORT"), ("serial:///dev/tty:1234", "baud"),
                     ("14540", "SCHEME"), ("udpout://h:70000", "1..65535")]:
        with pytest.raises(LinkUrlError, match=why) as exc:
            parse_link_url(bad)
        assert bad in str(exc.value)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 10.0))


def test_udp_out_and_in_talk_and_udpin_answers_the_last_sender():
    async def main():
        port = free_port()
        got_a, got_b = [], []
        b = await MavlinkConnection(f"udpin://127.0.0.1:{port}", lambda m, t: got_b.append(m), compid=1).open()
        a = await MavlinkConnection(f"udpout://127.0.0.1:{port}", lambda m, t: got_a.append(m)).open()
        assert not b.send(hb())  # udpin: nobody to answer yet
        assert a.send(hb())
        for _ in range(100):
            if got_b:
                break
            await asyncio.sleep(0.01)
        assert got_b[0].get_type() == "HEARTBEAT" and got_b[0].get_srcComponent() == 191
        assert b.send(hb())  # now it knows the peer
        for _ in range(100):
            if got_a:
                break
            await asyncio.sleep(0.01)
        assert got_a and got_a[0].get_srcComponent() == 1
        await a.close()
        await b.close()

    run(main())


def test_bad_input_is_counted_and_dropped_never_raised():
    async def main():
        port = free_port()
        got = []
        b = await MavlinkConnection(f"udpin://127.0.0.1:{port}", lambda m, t: got.append(m)).open()
        loop = asyncio.get_running_loop()
        tx, _ = await loop.create_datagram_endpoint(asyncio.DatagramProtocol, remote_addr=("127.0.0.1", port))
        rng = random.Random(1)
        good = hb().pack(VEHICLE)
        corrupt = bytearray(good)
        corrupt[-1] ^= 0xFF
        for payload in [bytes(rng.randrange(256) for _ in range(64)), good[:7], bytes(corrupt), b"\xfd" * 30, good]:
            tx.sendto(payload)
        for _ in range(100):
            if got:
                break
            await asyncio.sleep(0.01)
        assert [m.get_type() for m in got] == ["HEARTBEAT"]
        assert b.stats.rx_bad >= 2 and b.stats.bad_reasons
        tx.close()
        await b.close()

    run(main())


def test_tcp_stream_reassembles_split_frames():
    async def main():
        got = []
        frame = hb().pack(VEHICLE)

        async def serve(reader, writer):
            writer.write(frame[:5])
            await writer.drain()
            await asyncio.sleep(0.05)
            writer.write(frame[5:] + frame)
            await writer.drain()
            await reader.read(100)
            writer.close()

        server = await asyncio.start_server(serve, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        c = await MavlinkConnection(f"tcp://127.0.0.1:{port}", lambda m, t: got.append(m)).open()
        for _ in range(100):
            if len(got) == 2:
                break
            await asyncio.sleep(0.01)
        assert [m.get_type() for m in got] == ["HEARTBEAT", "HEARTBEAT"]
        assert c.send(hb())
        await c.close()
        server.close()

    run(main())


def test_serial_over_a_pty_pair():
    async def main():
        master, slave = os.openpty()
        got = []
        c = await MavlinkConnection(f"serial://{os.ttyname(slave)}:921600", lambda m, t: got.append(m)).open()
        os.write(master, hb().pack(VEHICLE))
        for _ in range(100):
            if got:
                break
            await asyncio.sleep(0.01)
        assert got and got[0].get_type() == "HEARTBEAT"
        assert c.send(hb())
        await asyncio.sleep(0.05)
        data = os.read(master, 1024)
        parser = mavlink2.MAVLink(None)
        assert parser.parse_buffer(data)[0].get_type() == "HEARTBEAT"
        await c.close()
        os.close(master)
        os.close(slave)

    run(main())


def test_serial_open_failure_names_the_device():
    async def main():
        with pytest.raises(ConnectionError, match="/dev/does-not-exist"):
            await MavlinkConnection("serial:///dev/does-not-exist:57600", lambda m, t: None).open()

    run(main())


def odometry(q, v=(1.0, 2.0, 3.0), child=1, t_us=2_000_000):
    return mavlink2.MAVLink_odometry_message(t_us, 1, child, 1.0, -2.0, -3.0, to_mavlink_quat(q), *v, 0.1, 0.2,
                                             0.3, [math.nan] * 21, [math.nan] * 21, 0, 1)


def test_state_from_odometry_is_scalar_last_ned():
    q = quat_from_euler(0.1, -0.2, 0.3)
    st = StateAssembler().handle(odometry(q), t_rx=5.0)
    np.testing.assert_allclose(st.q, q, atol=1e-6)  # float32 on the wire
    np.testing.assert_allclose(st.p, [1, -2, -3])
    np.testing.assert_allclose(st.v, [1, 2, 3])
    np.testing.assert_allclose(st.w, [0.1, 0.2, 0.3], atol=1e-7)
    assert st.t == pytest.approx(2.0)


def test_body_frame_odometry_velocity_is_rotated_to_ned():
    q = quat_from_euler(0.0, 0.0, math.pi / 2)
    st = StateAssembler().handle(odometry(q, v=(1.0, 0.0, 0.0), child=12), 0.0)
    np.testing.assert_allclose(st.v, rot_bi(q) @ [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(st.v, [0, 1, 0], atol=1e-6)


def test_attitude_plus_position_are_combined_and_bad_samples_rejected():
    sa = StateAssembler()
    q = quat_from_euler(0.2, 0.0, 0.0)
    w, x, y, z = to_mavlink_quat(q)
    att = mavlink2.MAVLink_attitude_quaternion_message(1000, w, x, y, z, 0.5, 0.0, 0.0)
    assert sa.handle(att, 1.0) is None  # no position yet
    pos = mavlink2.MAVLink_local_position_ned_message(1010, 1.0, 2.0, -3.0, 0.1, 0.0, 0.0)
    st = sa.handle(pos, 1.01)
    assert st is not None and sa.source.startswith("ATTITUDE_QUATERNION")
    np.testing.assert_allclose(st.p, [1, 2, -3]) and np.testing.assert_allclose(st.q, q, atol=1e-6)
    assert sa.handle(mavlink2.MAVLink_local_position_ned_message(1020, math.nan, 0, 0, 0, 0, 0), 1.02) is None
    assert sa.handle(mavlink2.MAVLink_attitude_quaternion_message(1030, 0, 0, 0, 0, 0, 0, 0), 1.03) is None
    assert sa.handle(odometry(q, child=99), 1.04) is None
    assert set(sa.rejected) == {"LOCAL_POSITION_NED: non-finite field", "ATTITUDE_QUATERNION: not a unit quaternion",
                                "ODOMETRY: child_frame_id 99 (need LOCAL_NED or BODY_FRD)"}
    assert sa.latest is st and sa.age(2.01) == pytest.approx(1.0)
    # attitude and position 0.2 s apart are not combined
    assert sa.handle(mavlink2.MAVLink_local_position_ned_message(1300, 0, 0, 0, 0, 0, 0), 1.3) is None


def test_attitude_target_encoding():
    tm = ThrustModel(100.0)
    m = attitude_target([0.1, -0.2, 0.3], 40.0, tm, time_boot_ms=1234, target_system=1, target_component=1)
    assert m.type_mask == 128 and list(m.q) == [1.0, 0.0, 0.0, 0.0]
    assert m.thrust == pytest.approx(0.4) and (m.body_roll_rate, m.body_pitch_rate) == (0.1, -0.2)
    frame = m.pack(mavlink2.MAVLink(None, srcSystem=1, srcComponent=191))
    back = mavlink2.MAVLink(None).parse_buffer(frame)[0]
    q, rates, thrust = decode_attitude_target(back)
    assert q is None and thrust == pytest.approx(0.4)
    np.testing.assert_allclose(rates, [0.1, -0.2, 0.3], atol=1e-7)
    with pytest.raises(ValueError, match="non-finite"):
        attitude_target([math.nan, 0, 0], 40.0, tm, time_boot_ms=0, target_system=1)
    assert attitude_target([0, 0, 0], 1e4, tm, time_boot_ms=0, target_system=1).thrust == 1.0


def test_fast_path_hands_the_state_on_first_skips_unhandled_frames_and_still_counts_bad_input():
    """A PX4-like datagram: telemetry, garbage, a STATUSTEXT, the ODOMETRY, a HEARTBEAT, a corrupt HEARTBEAT and a
    truncated tail.  The ODOMETRY is decoded and handed on first, then on_first() (the control step), then the
    handled rest in order; HIGHRES_IMU is never decoded; garbage, the bad CRC and the truncation are counted."""
    nan = float("nan")
    odo = mavlink2.MAVLink_odometry_message(1000, 1, 1, 1.0, 2.0, -3.0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [nan] * 21,
                                            [nan] * 21, 0, 0, 0).pack(VEHICLE)
    imu = mavlink2.MAVLink_highres_imu_message(1000, *([0.0] * 13), 0).pack(VEHICLE)
    txt = mavlink2.MAVLink_statustext_message(6, b"hello").pack(VEHICLE)
    beat = hb().pack(VEHICLE)
    bad = bytearray(beat)
    bad[-1] ^= 0xFF
    datagram = imu + b"\x01\x02\x03" + txt + odo + beat + bytes(bad) + odo[:20]
    order = []
    tlog = []

    class Tlog:
        def write(self, frame, t):
            tlog.append(bytes(frame))
    conn = MavlinkConnection("udpin://127.0.0.1:9", lambda m, t: order.append(m.get_type()), tlog=Tlog(),
                             wanted={331, 0, 253}, first={331}, on_first=lambda: order.append("STEP"))
    conn._feed(datagram, stream=False)
    assert order == ["ODOMETRY", "STEP", "STATUSTEXT", "HEARTBEAT"]
    st = conn.stats
    assert st.rx_skipped == 1 and st.rx_messages == 4  # HIGHRES_IMU counted as received, not decoded
    assert st.rx_bad == 3, st.bad_reasons  # garbage, the bad CRC, the truncated tail
    assert imu in tlog and odo in tlog  # the tlog still holds every valid frame
    # the full decode (no `wanted`) sees the same messages, in wire order
    full = []
    MavlinkConnection("udpin://127.0.0.1:9", lambda m, t: full.append(m.get_type()))._feed(datagram, stream=False)
    assert full == ["HIGHRES_IMU", "STATUSTEXT", "ODOMETRY", "HEARTBEAT"]


def test_odometry_from_its_raw_frame_equals_the_generic_decode_and_checks_the_crc():
    from offboard.link.convert import BAD_CRC, NOT_HANDLED

    nan = float("nan")
    q = to_mavlink_quat(quat_from_euler(0.1, -0.2, 0.3))
    for child, v in ((1, (0.5, -0.25, 0.125)), (12, (1.0, 0.0, -0.5))):
        msg = mavlink2.MAVLink_odometry_message(123456789, 1, child, 1.5, -2.5, -3.0, q, *v, 0.01, -0.02, 0.03,
                                                [nan] * 21, [0.0] * 21, 0, 0, 0)
        frame = bytes(msg.pack(VEHICLE))
        a, b = StateAssembler(), StateAssembler()
        ref = a.handle(mavlink2.MAVLink(None).parse_buffer(frame)[0], 7.0)
        got = b.odometry_frame(frame, 7.0)
        assert got.t == ref.t == pytest.approx(123.456789)
        for k in ("p", "v", "q", "w"):
            np.testing.assert_allclose(getattr(got, k), getattr(ref, k), rtol=0, atol=1e-12)
        assert b.latest is got and b.latest_rx == 7.0 and b.source == "ODOMETRY"
    bad = bytearray(frame)
    bad[20] ^= 0x10
    assert StateAssembler().odometry_frame(bytes(bad), 0.0) is BAD_CRC
    assert len(frame) < 12 + mavlink2.MAVLink_odometry_message.unpacker.size  # the trailing zeros were dropped
    zeros = bytes(mavlink2.MAVLink_odometry_message(0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [0.0] * 21,
                                                    [0.0] * 21, 0, 0, 0).pack(VEHICLE))
    sa = StateAssembler()
    assert sa.odometry_frame(zeros, 0.0) is None and "frame_id 0" in " ".join(sa.rejected)  # padded, then read
    badframe = bytes(mavlink2.MAVLink_odometry_message(0, 9, 1, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0, 0, 0, [0.0] * 21,
                                                       [0.0] * 21, 0, 0, 0).pack(VEHICLE))
    sa = StateAssembler()
    assert sa.odometry_frame(badframe, 0.0) is None and "frame_id 9" in " ".join(sa.rejected)
    assert StateAssembler().odometry_frame(b"\xfe" + frame[1:], 0.0) is NOT_HANDLED  # not a MAVLink 2 frame


def test_every_message_the_vehicle_handles_is_decoded_by_the_fast_receive_path():
    """The link decodes only the ids the vehicle names (HANDLED_IDS): a message kind _on_message handles but
    HANDLED_IDS lacks is dropped undecoded -- ESTIMATOR_STATUS / EKF_STATUS_REPORT once were, and the app then
    said "the autopilot sends neither" and armed into a boot-phase estimate."""
    import inspect
    import re as _re

    from pymavlink.dialects.v20 import ardupilotmega as apm

    from offboard.link import vehicle as V

    src = inspect.getsource(V.MavlinkVehicle._on_message)
    kinds = set(_re.findall(r'kind == "([A-Z_0-9]+)"', src))
    for group in _re.findall(r"kind in \(([^)]*)\)", src):
        kinds |= set(_re.findall(r'"([A-Z_0-9]+)"', group))
    assert {"ESTIMATOR_STATUS", "EKF_STATUS_REPORT", "HEARTBEAT", "ODOMETRY"} <= kinds
    missing = [k for k in sorted(kinds) if getattr(apm, f"MAVLINK_MSG_ID_{k}") not in V.HANDLED_IDS]
    assert not missing, f"handled by _on_message but never decoded: {missing}"
