"""Hostile input over real UDP: random bytes, truncated and CRC-corrupted frames, unknown message ids, MAVLink 1,
NaN/inf in setpoints and commands.  The mock must keep running and heartbeating, drop each bad frame, never
let a NaN reach the physics, and say in its counters and log what it rejected."""

from __future__ import annotations

import logging
import math
import random
import socket
import time

import numpy as np

from _mock_helpers import autopilot_factory, connect, free_udp_port, mavlink, recv, state_vector
from sitl_mock.server import MockServer, ServerConfig


def _cfg(**kw):
    # the ideal estimator: these tests are about the parser and the vehicle's safety; a 600-datagram burst
    # into a UDP socket buffer was seen to overflow it on a loaded 2-core machine with the (costlier) SIH
    # estimator model, which decides nothing about bad input (issue-12 notes)
    from sitl_mock.estimator import EstimatorModel
    kw.setdefault("estimator", EstimatorModel.ideal())
    return ServerConfig(links=[f"udpin://127.0.0.1:{free_udp_port()}"], autopilot_factory=autopilot_factory(),
                        status_interval_s=0, **kw)


class RawClient:
    """A plain UDP socket plus a pymavlink packer: sends exactly the bytes we say."""

    def __init__(self, port: int, sysid=255, compid=190):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.addr = ("127.0.0.1", port)
        self.v2 = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def frame(self, msg, v1=False) -> bytes:
        b = msg.pack(self.v2, force_mavlink1=v1)
        self.v2.seq = (self.v2.seq + 1) & 0xFF
        return b

    def send(self, data: bytes):
        self.sock.sendto(data, self.addr)

    def recv_msgs(self, seconds: float):
        out = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data, _ = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            out += [m for m in (self.parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]
        return out

    def close(self):
        self.sock.close()


def _heartbeat():
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def _arm(p1=1.0):
    return mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, p1, 0, 0, 0, 0, 0, 0)


def test_garbage_truncated_corrupted_unknown_frames_are_dropped_and_counted(caplog):
    caplog.set_level(logging.INFO, logger="sitl_mock")
    rng = random.Random(1234)
    with MockServer(_cfg()) as srv:
        c = RawClient(srv.local_port())
        c.send(c.frame(_heartbeat()))
        assert any(m.get_type() == "HEARTBEAT" for m in c.recv_msgs(1.5))
        good = c.frame(_arm(0.0))  # a harmless, valid command (disarm while disarmed: ACCEPTED)
        # 1. random bytes (also ones starting with the MAVLink 1 / 2 markers)
        for i in range(300):
            n = rng.randrange(1, 300)
            junk = bytes(rng.randrange(256) for _ in range(n))
            if i % 3 == 1:
                junk = b"\xfd" + junk
            elif i % 3 == 2:
                junk = b"\xfe" + junk
            c.send(junk)
        # 2. truncated frames, every length
        for cut in range(1, len(good)):
            c.send(good[:cut])
        # 3. CRC-corrupted: a flipped CRC byte, a flipped payload byte
        c.send(good[:-1] + bytes([good[-1] ^ 0x5A]))
        c.send(good[:12] + bytes([good[12] ^ 0x01]) + good[13:])
        # 4. an unknown message id (a well-formed MAVLink 2 frame with msgid 42000)
        hdr = bytes([0xFD, 4, 0, 0, 7, 255, 190]) + (42000).to_bytes(3, "little")
        c.send(hdr + b"\x01\x02\x03\x04" + b"\x00\x00")
        # 5. a length byte that lies, and a valid frame followed by garbage in one datagram
        c.send(bytes([good[0], 200]) + good[2:])
        c.send(good + b"\x13\x37garbage")
        # 6. nothing of that stops the mock: it still heartbeats and answers a valid command, in MAVLink 1 too
        c.send(c.frame(_arm(0.0), v1=True))
        msgs = c.recv_msgs(1.6)
        stats = srv.call(srv.stats)
        x = srv.call(lambda: state_vector(srv))
        running = srv.running
        c.close()
    kinds = [m.get_type() for m in msgs]
    assert "HEARTBEAT" in kinds, "the mock stopped heartbeating"
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM]
    assert len(acks) >= 2, kinds  # the frame before the garbage and the MAVLink 1 one
    assert running and np.all(np.isfinite(x))
    rej = stats["rejections"]
    for cat in ("garbage bytes", "truncated frame", "bad CRC", "unknown message id"):
        assert rej.get(cat, 0) > 0, (cat, rej)
    assert rej["truncated frame"] >= len(good) - 10  # (a few 1-2 byte cuts parse as bad prefixes)
    assert sum(rej.values()) > 300
    # the log names each kind of rejection once, and nothing raised
    text = caplog.text
    assert "rejected (bad CRC)" in text and "rejected (unknown message id)" in text
    assert "Traceback" not in text and "exception" not in text.lower()


def _stream(c, seconds, thrust, rates=(0.0, 0.0, 0.0), hz=50.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        c.mav.set_attitude_target_send(0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], *rates, thrust)
        time.sleep(1.0 / hz)


def test_nan_and_inf_setpoints_and_commands_are_refused(caplog):
    caplog.set_level(logging.INFO, logger="sitl_mock")
    nan, inf = float("nan"), float("inf")
    with MockServer(_cfg()) as srv:
        c = connect(f"udpout:127.0.0.1:{srv.local_port()}")
        c.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert recv(c, "HEARTBEAT", 3.0) is not None
        # a valid offboard session first: stream, switch, arm, hover-ish thrust
        hover = srv.call(srv.vehicle.hover_throttle)
        _stream(c, 1.2, hover)
        c.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        c.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        # keep streaming until the 1 Hz HEARTBEAT says armed in OFFBOARD: a pause in the stream longer than
        # COM_OF_LOSS_T (0.5 s) before that heartbeat is a legitimate offboard-loss failsafe, not bad input
        hb, end = None, time.monotonic() + 3.0
        while hb is None and time.monotonic() < end:
            _stream(c, 0.05, hover + 0.1)
            hb = recv(c, "HEARTBEAT", 0.01, cond=lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert hb is not None and hb.custom_mode == 6 << 16, hb
        before = dict(srv.call(srv.stats)["rejections"])
        # now poison: NaN / inf in every field that matters, interleaved with nothing valid
        bad = [(nan, 0, 0, hover), (0, inf, 0, hover), (0, 0, -inf, hover), (0, 0, 0, nan), (0, 0, 0, inf),
               (nan, nan, nan, nan)]
        for _ in range(10):
            for r, p, y, t in bad:
                c.mav.set_attitude_target_send(0, 1, 1, 128, [1.0, 0.0, 0.0, 0.0], r, p, y, t)
            c.mav.set_attitude_target_send(0, 1, 1, 0, [nan, 0.0, 0.0, 0.0], 0, 0, 0, hover)  # attitude q NaN
            time.sleep(0.02)
        c.mav.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, 0, 0, 0, 0, 0, 0)
        ack = recv(c, "COMMAND_ACK", 2.0, cond=lambda m: m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        c.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, nan, inf, 0, 0, 0, 0, 0)
        ack_mode = recv(c, "COMMAND_ACK", 2.0, cond=lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
        xs = []
        for _ in range(10):
            xs.append(srv.call(lambda: state_vector(srv)))
            time.sleep(0.05)
        after = dict(srv.call(srv.stats)["rejections"])
        log = list(srv.rejection_log)
        assert recv(c, "HEARTBEAT", 2.0) is not None, "the mock stopped heartbeating"
        armed = srv.call(lambda: srv.autopilot.armed)
        c.close()
    assert all(np.all(np.isfinite(x)) for x in xs), "a NaN reached the physics"
    assert armed, "a NaN disarm command must not disarm"
    assert ack is not None and ack.result != mavlink.MAV_RESULT_ACCEPTED
    assert ack_mode is not None and ack_mode.result != mavlink.MAV_RESULT_ACCEPTED
    new = {k: after.get(k, 0) - before.get(k, 0) for k in after}
    assert new.get("autopilot: SET_ATTITUDE_TARGET", 0) >= 70, new  # 7 poisoned setpoints x 10
    assert new.get("autopilot: COMMAND_LONG", 0) >= 2, new
    reasons = " ".join(d for _, _, cat, d in log if cat.startswith("autopilot"))
    assert "non-finite" in reasons or "invalid quaternion" in reasons, reasons
    assert "rejected (autopilot: SET_ATTITUDE_TARGET)" in caplog.text
    assert not any(math.isnan(v) for v in xs[-1])
