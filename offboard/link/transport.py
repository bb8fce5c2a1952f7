"""Asynchronous MAVLink connections on pymavlink's codec: UDP (in/out), TCP and serial, no threads.

A :class:`MavlinkConnection` packs and sends messages and feeds every received byte into a pymavlink parser;
decoded messages go to one callback ``on_message(msg, t_rx)`` with the receive time from the clock given to
it (``time.monotonic`` by default).  Bytes that are not valid MAVLink -- garbage, a bad CRC, a truncated
frame -- are counted in ``stats`` and dropped; nothing a peer sends raises out of the connection.  Every frame
both ways can be recorded in a .tlog (``tlog=``).

Datagram links parse each datagram on its own (a frame never spans datagrams); stream links (TCP, serial)
keep the parser's buffer across reads.

The receive fast path (datagram links, when the consumer names the message ids it handles, ``wanted``): an
autopilot packs a dozen messages into one datagram (PX4 fills a buffer per mavlink iteration) and decoding
them all in pymavlink costs ~50 us each -- before the state in the same datagram reaches the control step.
So the datagram is split into frames by their headers (a few bytes each, no decode), the frames whose id is
in ``first`` (the state messages) are decoded and handed on first, then ``on_first()`` runs (the control
step), then the rest of ``wanted`` is decoded; frames nobody handles are not decoded at all (counted in
``stats.rx_skipped``, still recorded in the tlog).  Garbage between frames and truncated frames are counted
as bad input as before; a bad CRC is seen on the frames that are decoded.  Serial ports are opened with termios in raw mode and driven by the
event loop's reader (no pyserial, no thread), so a pty pair tests them.
"""

from __future__ import annotations

import asyncio
import logging
import os
import socket
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink_rx
from pymavlink.dialects.v20 import common as mavlink2

from offboard.link.urls import LinkAddress, parse_link_url

log = logging.getLogger("offboard.link")

MAV_COMP_ID_ONBOARD_COMPUTER = 191


@dataclass
class LinkStats:
    rx_messages: int = 0
    rx_bytes: int = 0
    rx_bad: int = 0  # frames dropped: bad CRC, garbage, truncated
    rx_skipped: int = 0  # frames not decoded: no consumer for their id (the fast path, see the module docstring)
    tx_messages: int = 0
    tx_errors: int = 0
    bad_reasons: dict = field(default_factory=dict)


class MavlinkConnection:
    """One MAVLink link to an autopilot (see the module docstring).

    sysid/compid: our identity (a companion computer: the vehicle's system id, compid 191).
    """

    def __init__(self, url: str, on_message, *, sysid: int = 1, compid: int = MAV_COMP_ID_ONBOARD_COMPUTER,
                 clock=time.monotonic, tlog=None, wall_clock=time.time, wanted=None, first=(), on_first=None,
                 fast=None):
        self.address: LinkAddress = parse_link_url(url)
        self.on_message = on_message
        self.sysid, self.compid = sysid, compid
        self.clock = clock
        self.wall_clock = wall_clock
        self.tlog = tlog
        self.stats = LinkStats()
        self._packer = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._parser = self._new_parser()
        self._transport = None
        self._peer = None  # udp: where to send
        self._fd = None  # serial
        self._loop: asyncio.AbstractEventLoop | None = None
        self.wanted = None if wanted is None else frozenset(int(i) for i in wanted)
        self.first = frozenset(int(i) for i in first)
        self.on_first = on_first
        #: msgid -> handler(frame, t_rx) that decodes a raw frame itself: True handled, False a bad frame
        #: (counted), None: decode it the generic way (the fast path only)
        self.fast = dict(fast or {})

    @staticmethod
    def _new_parser():
        # ardupilotmega = common + ArduPilot's own messages (EKF_STATUS_REPORT, the estimator health we wait on)
        p = mavlink_rx.MAVLink(None)
        p.robust_parsing = True
        return p

    # -- opening -------------------------------------------------------------------------------------------
    async def open(self) -> "MavlinkConnection":
        self._loop = asyncio.get_running_loop()
        a = self.address
        if a.scheme == "udpin":
            self._transport, _ = await self._loop.create_datagram_endpoint(
                lambda: _Datagrams(self), local_addr=(a.host, a.port), family=socket.AF_INET)
        elif a.scheme == "udpout":
            self._peer = (a.host, a.port)
            self._transport, _ = await self._loop.create_datagram_endpoint(
                lambda: _Datagrams(self), local_addr=("0.0.0.0", 0), family=socket.AF_INET)
        elif a.scheme == "tcp":
            self._transport, _ = await self._loop.create_connection(lambda: _Stream(self), a.host, a.port)
        else:
            self._open_serial(a)
        log.info("link %s open", a)
        return self

    def _open_serial(self, a: LinkAddress) -> None:
        import termios
        import tty

        try:
            fd = os.open(a.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise ConnectionError(f"link {a}: cannot open {a.device}: {exc.strerror}") from None
        try:
            tty.setraw(fd)
            attrs = termios.tcgetattr(fd)
            speed = getattr(termios, f"B{a.baud}", None)
            if speed is not None:
                attrs[4] = attrs[5] = speed
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except termios.error:
            pass  # a pty may refuse some settings; the bytes still flow
        self._fd = fd
        self._loop.add_reader(fd, self._serial_readable)

    def _serial_readable(self) -> None:
        try:
            data = os.read(self._fd, 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            log.warning("link %s: read failed: %s", self.address, exc)
            return
        if data:
            self._feed(data, stream=True)

    async def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        if self._fd is not None:
            self._loop.remove_reader(self._fd)
            os.close(self._fd)
            self._fd = None

    async def __aenter__(self):
        return await self.open()

    async def __aexit__(self, *exc):
        await self.close()

    @property
    def peer(self):
        """The UDP peer we send to (None for udpin until someone spoke)."""
        return self._peer

    # -- receiving ------------------------------------------------------------------------------------------
    def _feed(self, data: bytes, *, stream: bool, addr=None) -> None:
        t_rx = self.clock()
        self.stats.rx_bytes += len(data)
        if not stream and self.wanted is not None:
            if self._feed_split(data, t_rx) and addr is not None and self.address.scheme == "udpin":
                self._peer = addr
            return
        if not stream:
            self._parser = self._new_parser()  # a datagram's leftovers never join the next one
        try:
            msgs = self._parser.parse_buffer(data) or []
        except Exception as exc:  # noqa: BLE001 - a peer must never crash the link
            self._bad(f"parser error: {exc}")
            self._parser = self._new_parser()
            return
        got_valid = False
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self._bad(getattr(msg, "reason", "bad data"))
                continue
            got_valid = True
            self.stats.rx_messages += 1
            if self.tlog is not None:
                self.tlog.write(msg.get_msgbuf(), self.wall_clock())
            try:
                self.on_message(msg, t_rx)
            except Exception:  # noqa: BLE001
                log.exception("link %s: message handler failed on %s", self.address, msg.get_type())
        if got_valid and addr is not None and self.address.scheme == "udpin":
            self._peer = addr

    def _feed_split(self, data: bytes, t_rx: float) -> bool:
        """The fast path (module docstring); True if a valid frame was delivered."""
        n = len(data)
        i = 0
        firsts, rest = [], []
        wanted, first = self.wanted, self.first
        tlog = self.tlog
        t_wall = self.wall_clock() if tlog is not None else 0.0
        while i < n:
            magic = data[i]
            if magic == 0xFD:
                if i + 10 > n:
                    self._bad("truncated frame: header")
                    break
                end = i + 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
                mid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            elif magic == 0xFE:
                if i + 6 > n:
                    self._bad("truncated frame: header")
                    break
                end = i + 8 + data[i + 1]
                mid = data[i + 5]
            else:
                j = i + 1
                while j < n and data[j] not in (0xFD, 0xFE):
                    j += 1
                self._bad(f"garbage bytes: {j - i} before a frame")
                i = j
                continue
            if end > n:
                self._bad(f"truncated frame: {n - i} of {end - i} bytes")
                break
            if mid in wanted:
                (firsts if mid in first else rest).append((i, end, mid))
            else:
                self.stats.rx_skipped += 1
                self.stats.rx_messages += 1
                if tlog is not None:
                    tlog.write(data[i:end], t_wall)
            i = end
        got = self._decode(data, firsts, t_rx, t_wall)
        if firsts and self.on_first is not None:
            try:
                self.on_first()
            except Exception:  # noqa: BLE001
                log.exception("link %s: on_first failed", self.address)
        return self._decode(data, rest, t_rx, t_wall) or got

    def _decode(self, data: bytes, spans, t_rx: float, t_wall: float) -> bool:
        got = False
        fast = self.fast
        for a, b, mid in spans:
            fn = fast.get(mid)
            if fn is not None:
                frame = data[a:b]
                ok = fn(frame, t_rx)
                if ok is not None:
                    if not ok:
                        self._bad("bad CRC (fast decode)")
                        continue
                    got = True
                    self.stats.rx_messages += 1
                    if self.tlog is not None:
                        self.tlog.write(frame, t_wall)
                    continue
            try:
                msgs = self._parser.parse_buffer(data[a:b]) or []
            except Exception as exc:  # noqa: BLE001
                self._bad(f"parser error: {exc}")
                msgs = []
            if self._parser.buf_len():
                self._parser = self._new_parser()
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    self._bad(getattr(msg, "reason", "bad data"))
                    continue
                got = True
                self.stats.rx_messages += 1
                if self.tlog is not None:
                    self.tlog.write(msg.get_msgbuf(), t_wall)
                try:
                    self.on_message(msg, t_rx)
                except Exception:  # noqa: BLE001
                    log.exception("link %s: message handler failed on %s", self.address, msg.get_type())
        return got

    def _bad(self, reason: str) -> None:
        self.stats.rx_bad += 1
        key = reason.split(":")[0][:60]
        first = key not in self.stats.bad_reasons
        self.stats.bad_reasons[key] = self.stats.bad_reasons.get(key, 0) + 1
        if first:
            log.warning("link %s: dropped input (%s)", self.address, reason)

    # -- sending --------------------------------------------------------------------------------------------
    def send(self, msg) -> bool:
        """Pack and send one pymavlink message; False if there is nowhere to send it yet (udpin, no peer)."""
        try:
            frame = msg.pack(self._packer)
        except Exception as exc:  # noqa: BLE001 - a bad field must not kill the control loop
            self.stats.tx_errors += 1
            log.error("link %s: cannot pack %s: %s", self.address, msg.get_type(), exc)
            return False
        return self.send_bytes(frame)

    def send_frames(self, msgs) -> bool:
        """Pack several messages and send them as one datagram (one write on a stream link), so that they
        travel together; each frame is recorded in the tlog on its own.  False as for :meth:`send`."""
        try:
            frames = [m.pack(self._packer) for m in msgs]
        except Exception as exc:  # noqa: BLE001
            self.stats.tx_errors += 1
            log.error("link %s: cannot pack %s: %s", self.address, [m.get_type() for m in msgs], exc)
            return False
        tlog, self.tlog = self.tlog, None
        try:
            ok = self.send_bytes(b"".join(frames))
        finally:
            self.tlog = tlog
        if ok:
            self.stats.tx_messages += len(frames) - 1
            if tlog is not None:
                t = self.wall_clock()
                for f in frames:
                    tlog.write(f, t)
        return ok

    def send_bytes(self, frame: bytes) -> bool:
        try:
            if self._fd is not None:
                os.write(self._fd, frame)
            elif self.address.scheme in ("udpin", "udpout"):
                if self._peer is None or self._transport is None:
                    return False
                self._transport.sendto(frame, self._peer)
            elif self._transport is not None:
                self._transport.write(frame)
            else:
                return False
        except OSError as exc:
            self.stats.tx_errors += 1
            log.warning("link %s: send failed: %s", self.address, exc)
            return False
        self.stats.tx_messages += 1
        if self.tlog is not None:
            self.tlog.write(frame, self.wall_clock())
        return True


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, conn: MavlinkConnection):
        self.conn = conn

    def datagram_received(self, data, addr):
        self.conn._feed(data, stream=False, addr=addr)

    def error_received(self, exc):
        # ICMP port unreachable while the peer is not up yet: not an error of ours
        log.debug("link %s: %s", self.conn.address, exc)


class _Stream(asyncio.Protocol):
    def __init__(self, conn: MavlinkConnection):
        self.conn = conn

    def data_received(self, data):
        self.conn._feed(data, stream=True)

    def connection_lost(self, exc):
        log.warning("link %s: connection lost%s", self.conn.address, f": {exc}" if exc else "")
