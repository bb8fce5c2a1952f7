"""MockServer: the MAVLink face of the mock -- UDP links, the simulation clock, lockstep, faults and the tlog.

The autopilot personality (sitl_mock/autopilot, see ``base.py``) is a pure state machine; this module owns
everything with a socket or a clock:

Links (``LinkSpec``).  By default PX4 SITL's two UDP links (``px4-rc.mavlink``):

=========  ===============================  ===============================================================
link       listens on (127.0.0.1)           sends to
=========  ===============================  ===============================================================
offboard   14580 + N                        127.0.0.1:14540 + N (14549 for N > 9), the MAVSDK / API port
gcs        18570 + N                        127.0.0.1:14550 (not shifted, as PX4: QGC sees every instance)
=========  ===============================  ===============================================================

N is ``--instance`` (PX4's ``-i``), which also sets the system id to N + 1 as PX4's rcS does.  As PX4, a link
replies to the address it last received from (so a GCS elsewhere that talks to 18570 gets the traffic).
``--link URL`` (repeatable) replaces the defaults: ``udpin://HOST:PORT`` listens and replies to the last
sender (silent until someone talks), ``udpout://HOST:PORT`` sends to a fixed peer from an ephemeral port,
``udp://[BIND_HOST:]PORT@HOST:PORT`` does both (PX4's own behaviour).  Each link has its own pymavlink packer
(the vehicle's sysid/compid, MAVLink 2, own sequence numbers), parser, stream table (the personality's
``default_streams()``, changed by ``Outcome.intervals``) and a HEARTBEAT at 1 Hz of vehicle time (and at
least once per wall second, so discovery works while a lockstep simulation is stalled or slowed down).

Input.  Each datagram is parsed on its own (bytes left over at its end are a truncated frame and are
discarded, never joined with the next datagram).  Garbage, truncated frames, bad CRCs, bad lengths and
unknown message ids are dropped and counted under ``rejections`` (with a log line the first time); so are
messages the personality refuses (``Outcome.rejected``).  Nothing a peer sends can raise out of the server.

Time.  ``k`` physics steps of ``1 / physics_hz`` since boot; vehicle time ``now = k / physics_hz``.  The
simulation runs in *ticks*: ``autopilot.step(now)`` then ``vehicle.advance`` to the next tick boundary, then
delayed datagrams due and the telemetry due are sent.  Ticks are a whole number of physics steps, the same
every time, at least as often as the rate loop runs (400 Hz rate loop on 1 kHz physics: 2 steps, 500 Hz; an
ideal plant: every step); in lockstep one tick is one lockstep period.  Fault event times and the duration's
end split a tick.  The rate loop and physics themselves run inside ``SimVehicle.advance``.  Datagrams arriving between ticks are handled at the current ``now``.

* real time (default): the clock is paced by the wall clock times ``speed``;
* lockstep: the simulation advances one lockstep period (default 4 ms) at a time; after a period in which a
  state message (ATTITUDE_QUATERNION or ODOMETRY; LOCAL_POSITION_NED and the rest go along as due) went out on
  the lockstep link (link 0 by default), it waits until that link delivers a setpoint message (SET_ATTITUDE_TARGET,
  SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ACTUATOR_CONTROL_TARGET) or ``lockstep_timeout_s`` of wall
  time passes.  A controller that answers each state batch with datagrams whose last one is a setpoint is
  served at exactly the vehicle time the state was sent for, so the same seed gives the same flight, bit for
  bit.

Embedding: ``MockServer(config).start_in_thread()`` runs it on its own event loop in a daemon thread (and as a
context manager); ``stop()`` ends it; ``call(fn)`` runs ``fn()`` on the server's thread and returns its
result.  ``run()`` is the blocking CLI entry.  ``simulate(duration_s)`` runs the simulation alone, without
sockets (benchmarks, tests of the time base).
"""

from __future__ import annotations

import dataclasses

import asyncio
import collections
import heapq
import inspect
import itertools
import logging
import math
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from flightdata.state import VehicleState
from sitl_mock.autopilot.base import Outcome, Source
from sitl_mock.link_faults import DOWN, UP, FaultChannel, LinkFaults, VehicleFaults, apply_event
from sitl_mock.params import VehicleParams, load_vehicle
from sitl_mock.estimator import EstimatorModel
from sitl_mock.tlog import TlogWriter
from sitl_mock.vehicle import SimVehicle

log = logging.getLogger("sitl_mock")

HEARTBEAT_ID = mavlink.MAVLINK_MSG_ID_HEARTBEAT
STATUSTEXT_ID = mavlink.MAVLINK_MSG_ID_STATUSTEXT
#: the state messages a controller answers in lockstep (LOCAL_POSITION_NED etc. ride along as due)
STATE_MSG_IDS = frozenset({mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mavlink.MAVLINK_MSG_ID_ODOMETRY})
#: setpoint messages: any of them answers a state message in lockstep
SETPOINT_MSG_IDS = frozenset({
    mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
    mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT, mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
})

#: the largest datagram the server sends (frames of one tick are batched up to this, like PX4's UDP buffer)
DATAGRAM_MAX = 1400

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_VEHICLE = "configs/vehicles/paper_airframe.yaml"


def resolve_config_path(path: str | Path) -> Path:
    """A vehicle YAML path as given, else relative to the repository/package root; FileNotFoundError naming
    the places tried."""
    p = Path(path).expanduser()
    tried = [p]
    if p.is_file():
        return p
    if not p.is_absolute():
        for base in (REPO_ROOT, Path(__file__).resolve().parent):
            q = base / p
            tried.append(q)
            if q.is_file():
                return q
    raise FileNotFoundError(f"vehicle config not found: {path} (tried {', '.join(str(t) for t in tried)})")


# =================================================================================================
# links
# =================================================================================================
@dataclass(frozen=True)
class LinkSpec:
    """One UDP link.  bind: local (host, port) to listen on (port 0: ephemeral); remote: where to send before
    anyone has talked to us (None: nowhere); follow_sender: reply to the address we last received from."""

    name: str
    bind: tuple[str, int]
    remote: tuple[str, int] | None = None
    follow_sender: bool = True
    url: str = ""
    mode: str = "onboard"  # PX4 mavlink mode of the link: its default streams ("onboard" or "normal")

    @classmethod
    def parse(cls, url: str, name: str | None = None) -> "LinkSpec":
        """``udpin://HOST:PORT``, ``udpout://HOST:PORT`` or ``udp://[BIND_HOST:]PORT@HOST:PORT``, optionally
        followed by ``?mode=onboard|normal`` (PX4's ``mavlink start -m``: which default streams the link gets;
        default onboard); ValueError with the reason otherwise."""
        u = url.strip()
        mode = "onboard"
        if "?" in u:
            u, query = u.split("?", 1)
            for item in query.split("&"):
                key, _, val = item.partition("=")
                if key != "mode" or val not in ("onboard", "normal"):
                    raise ValueError(f"{url!r}: unknown option {item!r} (only mode=onboard or mode=normal)")
                mode = val
        spec = cls._parse_addr(u, url, name)
        return cls(spec.name, spec.bind, spec.remote, spec.follow_sender, url, mode)

    @classmethod
    def _parse_addr(cls, u: str, url: str, name: str | None) -> "LinkSpec":
        for short in ("udpin:", "udpout:"):  # also accept pymavlink's "udpin:HOST:PORT"
            if u.startswith(short) and not u.startswith(short + "//"):
                u = short + "//" + u[len(short):]
        if "://" not in u:
            raise ValueError(f"{url!r}: expected udpin://HOST:PORT, udpout://HOST:PORT or udp://PORT@HOST:PORT")
        scheme, rest = u.split("://", 1)
        scheme = scheme.lower()
        if scheme == "udpin":
            return cls(name or f"udpin:{rest}", _hostport(rest, url, default_host="0.0.0.0"), None, True, url)
        if scheme == "udpout":
            return cls(name or f"udpout:{rest}", ("0.0.0.0", 0), _hostport(rest, url, need_host=True), False, url)
        if scheme == "udp":
            if "@" not in rest:
                raise ValueError(f"{url!r}: udp:// needs [BIND_HOST:]PORT@HOST:PORT (use udpin:// or udpout:// "
                                 "for one direction)")
            local, remote = rest.split("@", 1)
            return cls(name or f"udp:{rest}", _hostport(local, url, default_host="0.0.0.0"),
                       _hostport(remote, url, need_host=True), True, url)
        raise ValueError(f"{url!r}: unknown scheme {scheme!r} (udpin, udpout or udp)")


def _hostport(s: str, url: str, default_host: str | None = None, need_host: bool = False) -> tuple[str, int]:
    s = s.strip().rstrip("/")
    if ":" in s:
        host, port_s = s.rsplit(":", 1)
    else:
        host, port_s = "", s
    host = host.strip("[]")
    if not host:
        if need_host or default_host is None:
            raise ValueError(f"{url!r}: missing host in {s!r}")
        host = default_host
    try:
        port = int(port_s)
    except ValueError:
        raise ValueError(f"{url!r}: bad port {port_s!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"{url!r}: port {port} out of range 0..65535")
    return host, port


def px4_default_links(instance: int = 0) -> list[LinkSpec]:
    """PX4 SITL's offboard (API) and GCS links for ``px4 -i instance`` (px4-rc.mavlink), on loopback (PX4 SITL
    binds every interface; the mock is a local test vehicle: ``--link udp://0.0.0.0:14580@HOST:14540`` exposes it)."""
    n = int(instance)
    if n < 0:
        raise ValueError(f"instance must be >= 0, got {instance}")
    api_remote = 14540 + n if n <= 9 else 14549
    return [
        LinkSpec("offboard", ("127.0.0.1", 14580 + n), ("127.0.0.1", api_remote), True, "px4 offboard", "onboard"),
        LinkSpec("gcs", ("127.0.0.1", 18570 + n), ("127.0.0.1", 14550), True, "px4 gcs", "normal"),
    ]


def _frame_ids(data: bytes) -> list[int]:
    """Message ids of the frames in a datagram, read from their headers only (no CRC check)."""
    ids = []
    i, n = 0, len(data)
    while i < n:
        b = data[i]
        if b == 0xFD and i + 10 <= n:
            ids.append(data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16))
            i += 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif b == 0xFE and i + 6 <= n:
            ids.append(data[i + 5])
            i += 8 + data[i + 1]
        else:
            break
    return ids


class _Link:
    """Run-time state of one link."""

    def __init__(self, index: int, spec: LinkSpec, sysid: int, compid: int):
        self.index = index
        self.spec = spec
        self.transport: asyncio.DatagramTransport | None = None
        self.local: tuple[str, int] | None = None
        self.peer: tuple[str, int] | None = None
        self.packer = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.intervals: dict[int, float] = {}  # msg id -> period [s]
        self.next_due: dict[int, float] = {}
        self.next_hb = 0.0
        self.last_hb_wall = -math.inf
        self.up: FaultChannel | None = None
        self.down: FaultChannel | None = None
        self.outbox: list[bytes] = []
        self.out_len = 0
        self.out_state = False
        self.rx_datagrams = 0
        self.tx_datagrams = 0
        self.rx_msgs = 0
        self.tx_msgs = 0
        self.rx_by_id: collections.Counter = collections.Counter()
        self.tx_by_id: collections.Counter = collections.Counter()

    def info(self) -> dict:
        return {"index": self.index, "name": self.spec.name, "local": self.local, "peer": self.peer,
                "rx_datagrams": self.rx_datagrams, "rx_msgs": self.rx_msgs, "tx_datagrams": self.tx_datagrams,
                "tx_msgs": self.tx_msgs}


class _Proto(asyncio.DatagramProtocol):
    def __init__(self, server: "MockServer", link: _Link):
        self.server = server
        self.link = link

    def connection_made(self, transport):
        self.link.transport = transport

    def datagram_received(self, data, addr):
        try:
            self.server._on_datagram(self.link, data, addr)
        except Exception:  # never let a peer take the server down
            self.server._reject(self.link, "internal", "exception while handling a datagram", exc_info=True)

    def error_received(self, exc):
        self.server._count_socket_error(self.link, exc)


# =================================================================================================
# configuration
# =================================================================================================
@dataclass
class ServerConfig:
    """Everything a MockServer needs.  See the module docstring and docs/mock.md."""

    vehicle: str | Path | VehicleParams = DEFAULT_VEHICLE
    personality: str = "px4"
    instance: int = 0
    links: list | None = None  # LinkSpec or URL strings; None: PX4's defaults for `instance`
    speed: float = 1.0
    lockstep: bool = False
    lockstep_timeout_s: float = 0.5
    lockstep_period_s: float = 0.004
    lockstep_link: int = 0
    seed: int = 0
    link_faults: LinkFaults = field(default_factory=LinkFaults)
    vehicle_faults: VehicleFaults = field(default_factory=VehicleFaults)
    log_path: str | Path | None = None
    params: dict = field(default_factory=dict)
    home: tuple[float, float, float] | None = None
    duration_s: float | None = None
    sysid: int | None = None  # None: MAV_SYS_ID from params, else instance + 1 (PX4 SITL's rcS)
    compid: int = 1
    initial_state: VehicleState | None = None  # None: at rest on the ground below the origin
    autopilot_factory: Callable | None = None  # (vehicle, sysid=, compid=, params=) -> Autopilot
    autopilot_hz: float | None = None  # None: the rate-loop rate (physics rate on an ideal plant); lockstep: its rate
    status_interval_s: float = 10.0  # wall seconds between summary log lines (0: never)
    trace_states: bool = False  # record (now, true state vector) after every tick in MockServer.trace
    # what the autopilot's estimator publishes (sitl_mock/estimator.py): None = the personality's measured one
    # (EstimatorModel.for_personality: PX4 SIH's EKF2, ArduCopter SITL's EKF3) with the vehicle file's
    # `estimator:` values over it;
    # EstimatorModel.ideal() gives the state as it is at every step
    estimator: EstimatorModel | None = None

    def validate(self) -> None:
        def bad(name, why):
            raise ValueError(f"{name}: {why}")
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed) and self.speed > 0):
            bad("speed", f"must be a finite number > 0, got {self.speed!r}")
        if not self.lockstep_timeout_s > 0:
            bad("lockstep_timeout_s", f"must be > 0, got {self.lockstep_timeout_s!r}")
        if not (math.isfinite(self.lockstep_period_s) and self.lockstep_period_s > 0):
            bad("lockstep_period_s", f"must be > 0, got {self.lockstep_period_s!r}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s >= 0):
            bad("duration_s", f"must be >= 0, got {self.duration_s!r}")
        if not (isinstance(self.instance, int) and self.instance >= 0):
            bad("instance", f"must be an integer >= 0, got {self.instance!r}")
        if self.personality not in ("px4", "ardupilot") and self.autopilot_factory is None:
            bad("personality", f"must be px4 or ardupilot, got {self.personality!r}")
        if self.home is not None:
            lat, lon, alt = self.home
            if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
                bad("home", f"need lat in [-90, 90], lon in [-180, 180], finite alt; got {self.home!r}")


def _default_factory(cfg: ServerConfig):
    def make(vehicle, sysid, compid, params):
        from sitl_mock.autopilot import make_autopilot
        kw: dict[str, Any] = {"sysid": sysid, "compid": compid, "params": dict(params)}
        model = cfg.estimator
        if model is None:
            model = EstimatorModel.measured(cfg.personality, vehicle.params.estimator)
        if model is not None:
            model = dataclasses.replace(model, seed=model.seed + cfg.seed)
            kw["estimator"] = model
            if cfg.personality == "ardupilot":
                kw["position_ready_s"] = model.boot_s
        if cfg.home is not None:
            try:
                return make_autopilot(cfg.personality, vehicle, home=tuple(cfg.home), **kw)
            except TypeError as e:
                if "home" not in str(e):
                    raise
                log.warning("--home given but the %s personality takes no home: ignored", cfg.personality)
        return make_autopilot(cfg.personality, vehicle, **kw)
    return make


# =================================================================================================
# the server
# =================================================================================================
class MockServer:
    """The MAVLink mock vehicle.  See the module docstring."""

    def __init__(self, config: ServerConfig | None = None, **overrides):
        cfg = config if config is not None else ServerConfig()
        if overrides:
            cfg = ServerConfig(**{**cfg.__dict__, **overrides})
        cfg.validate()
        self.config = cfg
        # vehicle
        vp = cfg.vehicle
        if not isinstance(vp, VehicleParams):
            vp = load_vehicle(resolve_config_path(vp))
        self.vehicle_params = vp
        vf = cfg.vehicle_faults
        initial = cfg.initial_state
        if initial is None:
            z = vp.ground_z_m if vp.ground_z_m is not None else 0.0
            initial = VehicleState.make(p=(0.0, 0.0, z))
        self.vehicle = SimVehicle(vp, initial, wind=vf.initial_wind(cfg.seed), sensor_noise=vf.sensor_noise,
                                  seed=cfg.seed)
        self.physics_hz = float(vp.physics_hz)
        # autopilot
        params = dict(cfg.params)
        sysid = cfg.sysid
        if sysid is None:
            sysid = int(params["MAV_SYS_ID"]) if "MAV_SYS_ID" in params else cfg.instance + 1
        if not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be 1..255, got {sysid}")
        factory = cfg.autopilot_factory or _default_factory(cfg)
        self.autopilot = factory(self.vehicle, sysid=sysid, compid=cfg.compid, params=params)
        self.sysid = int(self.autopilot.sysid)
        self.compid = int(self.autopilot.compid)
        # time base
        self._period_steps = max(1, int(round(cfg.lockstep_period_s * self.physics_hz)))
        if cfg.autopilot_hz is not None:
            ap_hz = float(cfg.autopilot_hz)
        elif cfg.lockstep:  # one step per lockstep period: setpoints only change at its boundaries anyway
            ap_hz = self.physics_hz / self._period_steps
        elif vp.motors is not None:
            ap_hz = float((vp.rate_loop.rate_hz if vp.rate_loop is not None else 400.0))
        else:
            ap_hz = self.physics_hz
        # uniform ticks of whole physics steps, at least as often as ap_hz (400 Hz on 1 kHz physics: 2 steps):
        # a personality's controllers see a constant step
        self._tick_steps = max(1, int(math.floor(self.physics_hz / min(ap_hz, self.physics_hz) + 1e-9)))
        self.autopilot_hz = self.physics_hz / self._tick_steps
        self._k = 0
        if abs(self._period_steps / self.physics_hz - cfg.lockstep_period_s) > 1e-9 and cfg.lockstep:
            log.warning("lockstep period %.6f s is not a whole number of %.0f Hz physics steps: using %.6f s",
                        cfg.lockstep_period_s, self.physics_hz, self._period_steps / self.physics_hz)
        self._end_step = None if cfg.duration_s is None else int(math.ceil(cfg.duration_s * self.physics_hz - 1e-9))
        self._events = [(int(math.ceil(t * self.physics_hz - 1e-9)), i, e) for t, i, e in vf.scheduled()]
        # links
        specs = cfg.links if cfg.links is not None else px4_default_links(cfg.instance)
        specs = [s if isinstance(s, LinkSpec) else LinkSpec.parse(str(s)) for s in specs]
        if not specs:
            raise ValueError("no links")
        self.links = [_Link(i, s, self.sysid, self.compid) for i, s in enumerate(specs)]
        for ln in self.links:
            ln.intervals = self._default_intervals(ln.spec.mode)
            ln.next_due = {m: 0.0 for m in ln.intervals}
            ln.up, ln.down = cfg.link_faults.channels(cfg.seed, ln.index)
        if cfg.lockstep and not 0 <= cfg.lockstep_link < len(self.links):
            raise ValueError(f"lockstep_link {cfg.lockstep_link} out of range (0..{len(self.links) - 1})")
        # bookkeeping
        self.rejections: collections.Counter = collections.Counter()
        self.rejection_log: collections.deque = collections.deque(maxlen=500)
        self._rejection_keys_logged: set = set()
        self.socket_errors = 0
        self.lockstep_timeouts = 0
        self.lockstep_waits = 0
        self.ticks = 0
        self.trace: list = []
        self._pending: list = []  # heap of (due, seq, direction, link index, data, addr)
        self._seq = itertools.count()
        self._tele_cache: dict = {}
        self._last_hb_state = None
        self._crash_logged = False
        self._nonfinite_logged = False
        self._tlog: TlogWriter | None = None
        self._boot_unix = time.time()
        self._wall0 = time.monotonic()
        # lockstep hand-shake
        self._state_on_wire = False
        self._answer: asyncio.Future | None = None
        self._first_rx: asyncio.Future | None = None
        # threading
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._start_error: BaseException | None = None
        self._stop_req: asyncio.Event | None = None
        self._done = False
        self._running = False
        self._start_signal: list[int] = []  # SIGINT/SIGTERM numbers received while starting (run())

    # ---------------------------------------------------------------------------------------------
    # public read-only views
    # ---------------------------------------------------------------------------------------------
    @property
    def now(self) -> float:
        """Vehicle time [s] since boot."""
        return self._k / self.physics_hz

    @property
    def steps(self) -> int:
        return self._k

    @property
    def running(self) -> bool:
        return self._running

    def link_info(self) -> list[dict]:
        return [ln.info() for ln in self.links]

    def local_port(self, link: int = 0) -> int:
        """The UDP port link ``link`` is bound to (useful with port 0)."""
        loc = self.links[link].local
        if loc is None:
            raise RuntimeError("server not started")
        return loc[1]

    def stats(self) -> dict:
        """Counters (a snapshot; call through ``call()`` from another thread for a consistent one)."""
        return {
            "vehicle_time_s": self.now, "ticks": self.ticks, "links": self.link_info(),
            "rejections": dict(self.rejections), "socket_errors": self.socket_errors,
            "lockstep_waits": self.lockstep_waits, "lockstep_timeouts": self.lockstep_timeouts,
            "faults": {f"{ln.index}:{d}": ch.counts.__dict__.copy()
                       for ln in self.links for d, ch in ((UP, ln.up), (DOWN, ln.down)) if ch is not None},
        }

    # ---------------------------------------------------------------------------------------------
    # time base and simulation core (no I/O except through _send)
    # ---------------------------------------------------------------------------------------------
    def _default_streams(self, mode: str) -> dict:
        """The personality's default rates for a link of this PX4 mavlink mode (if it distinguishes them)."""
        fn = self.autopilot.default_streams
        try:
            takes_mode = len(inspect.signature(fn).parameters) >= 1
        except (TypeError, ValueError):
            takes_mode = False
        return dict(fn(mode) if takes_mode else fn())

    def _default_intervals(self, mode: str) -> dict[int, float]:
        out = {}
        for mid, hz in self._default_streams(mode).items():
            if hz and hz > 0 and int(mid) != HEARTBEAT_ID:
                out[int(mid)] = 1.0 / float(hz)
        return out

    def _next_boundary(self, k: int) -> int:
        n = self._tick_steps
        b = (k // n + 1) * n
        if self.config.lockstep:
            p = self._period_steps
            b = min(b, (k // p + 1) * p)
        if self._events and self._events[0][0] > k:
            b = min(b, self._events[0][0])
        if self._end_step is not None and self._end_step > k:
            b = min(b, self._end_step)
        return b

    def _tick(self) -> None:
        """One tick: due faults, autopilot.step(now), physics to the next boundary, then output."""
        k = self._k
        hz = self.physics_hz
        now = k / hz
        while self._events and self._events[0][0] <= k:
            _, idx, ev = self._events.pop(0)
            try:
                msg = apply_event(ev, self.vehicle, self.autopilot, self.config.seed, idx)
            except Exception as e:  # a bad fault must not kill the simulation
                msg = f"fault {ev!r} failed: {e}"
            log.info("t=%.3f s fault: %s", now, msg)
        try:
            out = self.autopilot.step(now)
        except Exception as e:  # a personality bug must not stop the vehicle's heartbeat
            out = None
            self._reject(None, "autopilot step error", repr(e), level=logging.ERROR, exc_info=True)
        self._apply_outcome(out, now)
        b = self._next_boundary(k)
        self.vehicle.advance((b - k) / hz)
        self._k = b
        now = b / hz
        self.ticks += 1
        if self._pending:
            self._flush_pending(now)
        if self._running:
            self._emit(now)
            self._flush_out(now)
        if self.config.trace_states:
            self.trace.append((now, np.array(self.vehicle.plant._x[0:13], copy=True)))
        if (self.ticks & 15) == 0:
            self._watch(now)
        if self._end_step is not None and b >= self._end_step:
            self._done = True

    def simulate(self, duration_s: float) -> float:
        """Run the simulation alone (no sockets, no telemetry) for duration_s of vehicle time; returns wall s."""
        end = self._k + int(round(duration_s * self.physics_hz))
        saved_end, self._end_step = self._end_step, end if self._end_step is None else min(end, self._end_step)
        t0 = time.perf_counter()
        try:
            while self._k < end and not self._done:
                self._tick()
        finally:
            self._end_step = saved_end
            if saved_end is None or self._k < saved_end:
                self._done = False
        return time.perf_counter() - t0

    def _watch(self, now: float) -> None:
        """Log mode / arming / status changes, a crash, a non-finite state."""
        try:
            hb = self.autopilot.heartbeat(now)
        except Exception:
            log.exception("autopilot.heartbeat failed")
            return
        key = (hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, hb.custom_mode, hb.system_status)
        if key != self._last_hb_state:
            prev = self._last_hb_state
            self._last_hb_state = key
            mode = _mode_name(hb)
            armed = "ARMED" if key[0] else "disarmed"
            if prev is None:
                log.info("t=%.3f s %s, mode %s, status %s", now, armed, mode, _state_name(hb.system_status))
            else:
                if key[0] != prev[0]:
                    log.info("t=%.3f s %s", now, armed)
                if key[1] != prev[1]:
                    log.info("t=%.3f s mode -> %s", now, mode)
                if key[2] != prev[2]:
                    log.info("t=%.3f s system status -> %s", now, _state_name(hb.system_status))
        if not self._crash_logged and self.vehicle.crashed:
            self._crash_logged = True
            log.warning("t=%.3f s the vehicle CRASHED (hard touchdown or tipped over)", now)
        if not self._nonfinite_logged and not np.all(np.isfinite(self.vehicle.plant._x[0:13])):
            self._nonfinite_logged = True
            log.error("t=%.3f s the vehicle state is not finite: a NaN/inf reached the physics", now)

    # ---------------------------------------------------------------------------------------------
    # output
    # ---------------------------------------------------------------------------------------------
    def _emit(self, now: float) -> None:
        cache = self._tele_cache
        cache.clear()
        hb = None
        for ln in self.links:
            if ln.peer is None:
                continue
            if now >= ln.next_hb - 1e-6:
                if hb is None:
                    hb = self._heartbeat(now)
                self._send(ln, hb, now)
                ln.last_hb_wall = time.monotonic()
                ln.next_hb += 1.0
                if ln.next_hb <= now:
                    ln.next_hb = now + 1.0
            drop = None
            for mid, due in ln.next_due.items():
                if now < due - 1e-6:
                    continue
                msg = cache.get(mid)
                if msg is None:
                    try:
                        msg = self.autopilot.telemetry(mid, now)
                    except Exception as e:
                        msg = None
                        self._reject(None, f"autopilot telemetry error: {mid}", repr(e), level=logging.ERROR,
                                     exc_info=True)
                    if msg is None:
                        drop = (drop or []) + [mid]
                        continue
                    cache[mid] = msg
                self._send(ln, msg, now)
                nxt = due + ln.intervals[mid]
                ln.next_due[mid] = nxt if nxt > now else now + ln.intervals[mid]
            if drop:
                for mid in drop:
                    del ln.next_due[mid]
                    ln.intervals.pop(mid, None)
                    log.debug("link %s: the autopilot cannot build message %d: stream dropped", ln.spec.name, mid)

    def _heartbeat(self, now: float):
        try:
            return self.autopilot.heartbeat(now)
        except Exception as e:  # keep heartbeating whatever the personality does
            self._reject(None, "autopilot heartbeat error", repr(e), level=logging.ERROR, exc_info=True)
            return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                                     mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0,
                                                     mavlink.MAV_STATE_CRITICAL, 3)

    def _send(self, ln: _Link, msg, now: float, faults: bool = True) -> None:
        """Pack msg for link ln and queue it; ``_flush_out`` sends each link's queue as one datagram (as PX4
        fills a network buffer per mavlink iteration), through the downlink faults.  faults=False: now, raw."""
        if ln.peer is None or ln.transport is None:
            return
        p = ln.packer
        try:
            frame = msg.pack(p)
        except Exception as e:
            log.error("cannot pack %s for link %s: %s", getattr(msg, "get_type", lambda: msg)(), ln.spec.name, e)
            return
        p.seq = (p.seq + 1) & 0xFF
        ln.tx_msgs += 1
        mid = msg.get_msgId()
        ln.tx_by_id[mid] += 1
        if self._tlog is not None:
            self._tlog.write(frame, self._boot_unix + now)
        if mid == STATUSTEXT_ID:
            text = msg.text.decode(errors="replace") if isinstance(msg.text, bytes) else str(msg.text)
            key = (text, round(now, 3))
            if key != getattr(self, "_last_statustext", None):
                self._last_statustext = key
                log.info("t=%.3f s autopilot says: %s", now, text.rstrip("\x00"))
        if not faults:
            self._wire(ln, frame, ln.peer, mid in STATE_MSG_IDS)
            return
        if ln.out_len + len(frame) > DATAGRAM_MAX:
            self._flush_link(ln, now)
        ln.outbox.append(frame)
        ln.out_len += len(frame)
        if mid in STATE_MSG_IDS:
            ln.out_state = True

    def _flush_out(self, now: float) -> None:
        for ln in self.links:
            if ln.outbox:
                self._flush_link(ln, now)

    def _flush_link(self, ln: _Link, now: float) -> None:
        data = ln.outbox[0] if len(ln.outbox) == 1 else b"".join(ln.outbox)
        state = ln.out_state
        ln.outbox.clear()
        ln.out_len = 0
        ln.out_state = False
        if ln.peer is None or ln.transport is None:
            return
        if ln.down is None:
            self._wire(ln, data, ln.peer, state)
            return
        for due, d in ln.down.process(data, now):
            if due <= now:
                self._wire(ln, d, ln.peer, state)
            else:
                heapq.heappush(self._pending, (due, next(self._seq), DOWN, ln.index, d, ln.peer, state))

    def _wire(self, ln: _Link, data: bytes, addr, state: bool = False) -> None:
        try:
            ln.transport.sendto(data, addr)
        except Exception as e:  # closed transport, unreachable address
            self._count_socket_error(ln, e)
            return
        ln.tx_datagrams += 1
        if state and self.config.lockstep and ln.index == self.config.lockstep_link:
            self._state_on_wire = True

    def _flush_pending(self, now: float) -> None:
        pend = self._pending
        while pend and pend[0][0] <= now + 1e-12:
            _, _, direction, li, data, addr, state = heapq.heappop(pend)
            ln = self.links[li]
            if direction == DOWN:
                if ln.transport is not None:
                    self._wire(ln, data, addr, state)
            else:
                self._deliver_up(ln, data, addr, now)

    def _apply_outcome(self, out: Outcome | None, now: float, ln: _Link | None = None, msg=None) -> None:
        if out is None:
            return
        for iv in out.intervals:
            self._set_interval(iv.link, iv.msg_id, iv.interval_us, now)
        for r in out.replies:
            if r.link is None:
                for target in self.links:
                    self._send(target, r.msg, now)
            elif 0 <= r.link < len(self.links):
                self._send(self.links[r.link], r.msg, now)
        if out.rejected:
            what = msg.get_type() if msg is not None else "step"
            self._reject(ln, f"autopilot: {what}", str(out.rejected), level=logging.INFO)

    def _set_interval(self, li: int, mid: int, interval_us: float, now: float) -> None:
        if not 0 <= li < len(self.links):
            return
        ln = self.links[li]
        mid = int(mid)
        if interval_us is None or interval_us < 0:
            ln.intervals.pop(mid, None)
            ln.next_due.pop(mid, None)
            log.debug("link %s: stream %d stopped", ln.spec.name, mid)
            return
        if interval_us == 0:
            hz = self._default_streams(ln.spec.mode).get(mid, 0)
            if not hz or hz <= 0:
                ln.intervals.pop(mid, None)
                ln.next_due.pop(mid, None)
                return
            period = 1.0 / float(hz)
        else:
            period = float(interval_us) * 1e-6
        if mid == HEARTBEAT_ID or not math.isfinite(period) or period <= 0:
            return
        ln.intervals[mid] = period
        ln.next_due[mid] = now + period if mid in ln.next_due else now
        log.debug("link %s: message %d every %.4f s", ln.spec.name, mid, period)

    # ---------------------------------------------------------------------------------------------
    # input
    # ---------------------------------------------------------------------------------------------
    def _on_datagram(self, ln: _Link, data: bytes, addr) -> None:
        ln.rx_datagrams += 1
        now = self.now
        if self._first_rx is not None and ln.index == self.config.lockstep_link and not self._first_rx.done():
            self._first_rx.set_result(True)
        if self._answer is not None and ln.index == self.config.lockstep_link and not self._answer.done():
            if any(i in SETPOINT_MSG_IDS for i in _frame_ids(data)):
                self._answer.set_result(True)
        if ln.up is not None:
            for due, d in ln.up.process(data, now):
                if due <= now:
                    self._deliver_up(ln, d, addr, now)
                else:
                    heapq.heappush(self._pending, (due, next(self._seq), UP, ln.index, d, addr, False))
        else:
            self._deliver_up(ln, data, addr, now)
        self._flush_out(now)

    def _deliver_up(self, ln: _Link, data: bytes, addr, now: float) -> None:
        if ln.spec.follow_sender and addr != ln.peer:
            log.info("link %s: peer %s:%d", ln.spec.name, addr[0], addr[1])
            ln.peer = addr
        parser = ln.parser
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception as e:  # robust parsing should not raise; be sure
            msgs = []
            self._reject(ln, "parser error", str(e))
        left = parser.buf_len()
        if left:
            self._reject(ln, "truncated frame", f"{left} bytes left at the end of a {len(data)}-byte datagram")
        # one datagram, one parse: never join a leftover with the next datagram
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        for m in msgs:
            if isinstance(m, mavlink.MAVLink_bad_data):
                reason = str(m.reason)
                if "CRC" in reason:
                    cat = "bad CRC"
                elif "prefix" in reason:
                    cat = "garbage bytes"
                elif "length" in reason:
                    cat = "bad length"
                elif "signature" in reason:
                    cat = "bad signature"
                else:
                    cat = "bad frame"
                self._reject(ln, cat, f"{reason} ({len(m.data)} bytes)")
                continue
            if isinstance(m, mavlink.MAVLink_unknown):
                self._reject(ln, "unknown message id", m.get_type())
                continue
            ln.rx_msgs += 1
            mid = m.get_msgId()
            ln.rx_by_id[mid] += 1
            if self._tlog is not None:
                self._tlog.write(bytes(m.get_msgbuf()), self._boot_unix + now)
            try:
                src = Source(ln.index, m.get_srcSystem(), m.get_srcComponent())
                out = self.autopilot.handle(m, now, src)
            except Exception as e:
                self._reject(ln, f"autopilot error: {m.get_type()}", repr(e), level=logging.ERROR, exc_info=True)
                continue
            self._apply_outcome(out, now, ln, m)

    def _reject(self, ln: _Link | None, category: str, detail: str, level: int = logging.WARNING,
                exc_info: bool = False) -> None:
        key = category if len(self.rejections) < 200 or category in self.rejections else "other"
        self.rejections[key] += 1
        name = ln.spec.name if ln is not None else "-"
        self.rejection_log.append((self.now, name, category, detail))
        if key not in self._rejection_keys_logged:
            self._rejection_keys_logged.add(key)
            every = self.config.status_interval_s
            log.log(level, "t=%.3f s link %s: rejected (%s): %s  [further ones are counted%s]", self.now, name,
                    category, detail, f", summary every {every:g} s" if every and every > 0 else "",
                    exc_info=exc_info)
        else:
            log.debug("t=%.3f s link %s: rejected (%s): %s", self.now, name, category, detail)

    def _count_socket_error(self, ln: _Link, exc) -> None:
        self.socket_errors += 1
        if self.socket_errors == 1:
            log.info("link %s: socket error %s (peer not listening?) - further ones counted", ln.spec.name, exc)

    # ---------------------------------------------------------------------------------------------
    # asyncio service
    # ---------------------------------------------------------------------------------------------
    async def serve(self) -> None:
        """Open the links and run until stop() or the configured duration."""
        loop = asyncio.get_running_loop()
        self._loop = loop
        self._stop_req = asyncio.Event()
        try:
            from sitl_mock.warmup import warm_up

            warm_up(self.vehicle_params, self.config.personality)  # no JIT compile once the clock runs
            if self._start_signal:  # a start-up signal whose exception the compiler swallowed (run())
                raise _StartInterrupted(self._start_signal[0])
            await self._open()
        except BaseException as e:
            self._start_error = e
            self._close_links()
            self._ready.set()
            raise
        cfg = self.config
        if cfg.log_path is not None:
            self._tlog = TlogWriter(cfg.log_path)
            log.info("logging all traffic to %s", cfg.log_path)
        self._boot_unix = time.time() - self.now
        self._running = True
        self._ready.set()
        mode = (f"lockstep ({self._period_steps / self.physics_hz * 1e3:g} ms period, timeout "
                f"{cfg.lockstep_timeout_s:g} s, on link {self.links[cfg.lockstep_link].spec.name})"
                if cfg.lockstep else f"real time x{cfg.speed:g}")
        log.info("%s personality, sysid %d compid %d, vehicle %s, %s, seed %d%s",
                 getattr(self.autopilot, "name", cfg.personality), self.sysid, self.compid,
                 self.vehicle_params.name, mode, cfg.seed,
                 f", for {cfg.duration_s:g} s" if cfg.duration_s is not None else "")
        if cfg.link_faults.active:
            log.info("link faults: up %s; down %s", cfg.link_faults.up, cfg.link_faults.down)
        for t, _, ev in self.config.vehicle_faults.scheduled():
            log.info("scheduled fault at t=%.3f s: %s", t, ev)
        sim = asyncio.ensure_future(self._run_lockstep() if cfg.lockstep else self._run_realtime())
        aux = [asyncio.ensure_future(self._keepalive())]
        if cfg.status_interval_s and cfg.status_interval_s > 0:
            aux.append(asyncio.ensure_future(self._status()))
        stop = asyncio.ensure_future(self._stop_req.wait())
        try:
            await asyncio.wait([sim, stop], return_when=asyncio.FIRST_COMPLETED)
            if sim.done() and sim.exception() is not None:
                raise sim.exception()
        finally:
            self._running = False
            for t in (sim, stop, *aux):
                t.cancel()
            await asyncio.gather(sim, stop, *aux, return_exceptions=True)
            self._close_links()
            if self._tlog is not None:
                self._tlog.close()
                log.info("tlog %s: %d frames", cfg.log_path, self._tlog.records)
            log.info("stopped at t=%.3f s (%d ticks); %s", self.now, self.ticks, self._summary())

    async def _open(self) -> None:
        loop = asyncio.get_running_loop()
        for ln in self.links:
            host, port = ln.spec.bind
            try:
                transport, _ = await loop.create_datagram_endpoint(
                    lambda ln=ln: _Proto(self, ln), local_addr=(host, port), family=socket.AF_INET)
            except OSError as e:
                raise OSError(e.errno, f"link {ln.spec.name}: cannot listen on udp {host}:{port}: {e.strerror} "
                                       "(another sitl-mock or PX4 SITL running? try --instance N)") from None
            ln.transport = transport
            ln.local = transport.get_extra_info("sockname")[:2]
            if ln.spec.remote is not None:
                rh, rp = ln.spec.remote
                try:
                    ln.peer = (socket.gethostbyname(rh), rp)
                except OSError as e:
                    raise OSError(f"link {ln.spec.name}: cannot resolve {rh}: {e}") from None
            log.info("link %s: listening on udp %s:%d%s", ln.spec.name, ln.local[0], ln.local[1],
                     f", sending to {ln.peer[0]}:{ln.peer[1]}" + (" until a peer talks" if ln.spec.follow_sender
                                                                 else "") if ln.peer else
                     ", replying to whoever sends")

    def _close_links(self) -> None:
        for ln in self.links:
            if ln.transport is not None:
                ln.transport.close()
                ln.transport = None

    async def _run_realtime(self) -> None:
        speed = float(self.config.speed)
        wall0, sim0 = time.monotonic(), self.now
        behind_logged = False
        while not self._done:
            wall = time.monotonic()
            target = sim0 + (wall - wall0) * speed
            deadline = wall + 0.02
            n = 0
            while self.now < target - 1e-12 and not self._done:
                self._tick()
                n += 1
                if (n & 7) == 0 and time.monotonic() > deadline:
                    break
            if self._done:
                break
            lag = target - self.now
            if lag > max(0.2 * speed, 0.05):
                if not behind_logged:
                    behind_logged = True
                    log.warning("t=%.3f s cannot keep up with --speed %g: %.3f s of vehicle time behind; "
                                "slowing down", self.now, speed, lag)
                wall0, sim0 = time.monotonic(), self.now
            nxt = self._next_boundary(self._k) / self.physics_hz
            await asyncio.sleep(max(0.0, wall0 + (nxt - sim0) / speed - time.monotonic()))

    async def _run_lockstep(self) -> None:
        loop = asyncio.get_running_loop()
        cfg = self.config
        p = self._period_steps
        timeout = float(cfg.lockstep_timeout_s)
        ln = self.links[cfg.lockstep_link]
        if ln.rx_datagrams == 0:
            # hold the clock until the controller is there, so that a run does not depend on when it connects
            log.info("lockstep: holding at t=%.3f s until a client talks on link %s", self.now, ln.spec.name)
            self._first_rx = loop.create_future()
            try:
                await self._first_rx
            finally:
                self._first_rx = None
            log.info("lockstep: client on link %s, starting", ln.spec.name)
        # the state at the current time, for the controller's first answer
        self._state_on_wire = False
        self._answer = loop.create_future()
        self._emit(self.now)
        self._flush_out(self.now)
        if self._state_on_wire:
            await self._await_answer(loop, timeout)
        while not self._done:
            self._state_on_wire = False
            self._answer = loop.create_future()
            end = (self._k // p + 1) * p
            while self._k < end and not self._done:
                self._tick()
            if self._done:
                break
            if self._state_on_wire:
                await self._await_answer(loop, timeout)
            else:
                await asyncio.sleep(0)
        self._answer = None

    async def _await_answer(self, loop, timeout: float) -> None:
        self.lockstep_waits += 1
        fut = self._answer
        if fut.done():
            return
        handle = loop.call_later(timeout, _resolve, fut, False)
        try:
            answered = await fut
        finally:
            handle.cancel()
        if not answered:
            self.lockstep_timeouts += 1
            if self.lockstep_timeouts == 1:
                log.info("t=%.3f s lockstep: no setpoint within %g s of the state: advancing "
                         "(further timeouts counted)", self.now, timeout)

    async def _keepalive(self) -> None:
        """A HEARTBEAT at least every wall second on every link (a stalled or slow simulation stays
        discoverable).  These bypass the link faults so that lockstep runs stay reproducible."""
        while True:
            await asyncio.sleep(0.25)
            wall = time.monotonic()
            hb = None
            for ln in self.links:
                if ln.peer is not None and wall - ln.last_hb_wall > 1.0:
                    if hb is None:
                        hb = self._heartbeat(self.now)
                    self._send(ln, hb, self.now, faults=False)
                    ln.last_hb_wall = wall

    async def _status(self) -> None:
        last = None
        while True:
            await asyncio.sleep(self.config.status_interval_s)
            s = self._summary()
            if s != last:
                last = s
                log.info("t=%.3f s %s", self.now, s)

    def _summary(self) -> str:
        rx = sum(ln.rx_msgs for ln in self.links)
        tx = sum(ln.tx_msgs for ln in self.links)
        parts = [f"rx {rx} msgs, tx {tx} msgs"]
        if self.rejections:
            parts.append("rejected: " + ", ".join(f"{k}={v}" for k, v in sorted(self.rejections.items())))
        if self.config.lockstep:
            parts.append(f"lockstep waits {self.lockstep_waits}, timeouts {self.lockstep_timeouts}")
        if self.socket_errors:
            parts.append(f"socket errors {self.socket_errors}")
        return "; ".join(parts)

    # ---------------------------------------------------------------------------------------------
    # threads and the CLI
    # ---------------------------------------------------------------------------------------------
    def start_in_thread(self, timeout: float = 15.0) -> "MockServer":
        """Run the server on its own event loop in a daemon thread; returns once the links are open."""
        if self._thread is not None:
            raise RuntimeError("already started")
        self._thread = threading.Thread(target=self._thread_main, name="sitl-mock", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError("sitl-mock did not start")
        if self._start_error is not None:
            self._thread.join(5.0)
            raise self._start_error
        return self

    def _thread_main(self) -> None:
        loop = asyncio.new_event_loop()
        try:
            loop.run_until_complete(self.serve())
        except BaseException as e:  # reported by start_in_thread / logged
            if self._start_error is None:
                self._start_error = e
                log.exception("sitl-mock stopped with an error")
        finally:
            self._ready.set()
            try:
                loop.run_until_complete(loop.shutdown_asyncgens())
            finally:
                loop.close()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop a server started with start_in_thread() (or serve() on another loop); idempotent."""
        loop, ev = self._loop, self._stop_req
        if loop is not None and ev is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(ev.set)
            except RuntimeError:
                pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
            if self._thread.is_alive():
                raise TimeoutError("sitl-mock thread did not stop")

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for a threaded server to finish (e.g. its duration); True if it did."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def call(self, fn: Callable, timeout: float = 10.0):
        """Run fn() on the server's loop thread (consistent reads of the vehicle/autopilot) and return its
        result; runs it directly when the server is not running in a thread."""
        loop = self._loop
        if loop is None or not self._running or self._thread is None or self._thread is threading.current_thread():
            return fn()

        async def _c():
            return fn()
        return asyncio.run_coroutine_threadsafe(_c(), loop).result(timeout)

    def run(self) -> int:
        """Blocking: serve until Ctrl-C, SIGTERM or the duration.  Returns a process exit code.

        A signal is honoured at every moment: while the server starts (warm-up, opening the links: blocking
        work during which an event-loop handler would not run, and ``_stop_req`` may not exist yet) it stops the
        start at once (exit code 130 / 143); once serving, it asks for the orderly stop."""
        import signal

        start_signal = self._start_signal  # (serve() reads it too)
        start_signal.clear()

        def on_signal(signum, frame):
            loop, ev = self._loop, self._stop_req
            if self._running and loop is not None and ev is not None and not loop.is_closed():
                loop.call_soon_threadsafe(ev.set)
            else:
                start_signal.append(int(signum))
                raise _StartInterrupted(signum)

        # The signal's exception can land in a C callback of the JIT compiler (llvmlite's object-cache notify),
        # which cannot raise: Python reports it as "unraisable" with a traceback and goes on.  The signal is
        # remembered; serve() acts on it after the warm-up.  Only that report is silenced.
        default_hook = sys.unraisablehook

        def quiet_start_signal(unraisable):
            if not isinstance(unraisable.exc_value, _StartInterrupted):
                default_hook(unraisable)

        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old[sig] = signal.signal(sig, on_signal)
            except (ValueError, OSError):  # not the main thread
                pass
        log.info("starting: warming up the numeric kernels, then opening the links (Ctrl-C stops it)")
        sys.unraisablehook = quiet_start_signal
        try:
            asyncio.run(self.serve())
        except BaseException as e:
            # a start-up signal decides the exit, also when its exception, raised in the middle of the warm-up,
            # made the code it interrupted fail in its own clean-up (numba stopped mid-compile: "no compiled
            # object yet") and that error replaced it
            if start_signal:
                self._close_links()
                return 128 + start_signal[0]
            if not isinstance(e, KeyboardInterrupt):
                raise
        finally:
            sys.unraisablehook = default_hook
            for sig, h in old.items():
                signal.signal(sig, h)
        return 0

    def __enter__(self) -> "MockServer":
        """``with MockServer(cfg) as srv`` starts it; ``with MockServer(cfg).start_in_thread(...) as srv`` (a
        longer start timeout) uses the running one."""
        return self if self._thread is not None else self.start_in_thread()

    def __exit__(self, *exc) -> None:
        self.stop()


class _StartInterrupted(KeyboardInterrupt):
    """SIGINT / SIGTERM while the server was still starting (MockServer.run; the signal number is its arg)."""


def _resolve(fut: asyncio.Future, value) -> None:
    if not fut.done():
        fut.set_result(value)


def _mode_name(hb) -> str:
    try:
        from pymavlink import mavutil
        return mavutil.mode_string_v10(hb)
    except Exception:
        return f"custom_mode {hb.custom_mode:#x}"


def _state_name(s: int) -> str:
    e = mavlink.enums.get("MAV_STATE", {})
    return e[s].name.replace("MAV_STATE_", "") if s in e else str(s)


__all__ = ["MockServer", "ServerConfig", "LinkSpec", "px4_default_links", "resolve_config_path",
           "STATE_MSG_IDS", "SETPOINT_MSG_IDS", "DEFAULT_VEHICLE"]
