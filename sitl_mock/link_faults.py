"""Seeded faults for the mock: per-direction link faults on datagrams, and vehicle faults in vehicle time.

Link faults (:class:`LinkFaultSpec`, applied by one :class:`FaultChannel` per link and direction):

* ``loss``: probability that a datagram is dropped;
* ``latency_ms`` + ``jitter_ms``: each datagram is delivered ``latency + U(-jitter, +jitter)`` (clipped at 0)
  of *vehicle* time after it was offered, never before the datagram offered just before it (jitter alone
  keeps the order, as a queueing network path does);
* ``duplicate``: probability that a datagram is delivered twice;
* ``reorder``: probability that a datagram is held back by an extra ``reorder_delay_ms`` (default 20 ms), so
  that the datagrams offered after it overtake it;
* ``corrupt``: probability that ``corrupt_bytes`` random bytes of the datagram are XOR-ed with a random
  non-zero value (the receiver's CRC check then rejects the frame, or a length byte is hit and it is
  truncated).

Delays are in vehicle time so that a fault means the same thing in real time, at ``--speed X`` and in
lockstep (the server delivers a delayed datagram when the simulation clock reaches its due time).  Every
datagram draws the same number of uniforms from the channel's generator whatever happens to it, and the
corrupted positions come from a second generator, so a given seed gives the same decisions for the same
sequence of datagrams, and turning one fault on does not change which datagrams another fault hits.

Vehicle faults (:class:`VehicleFaults`): sensor noise and gyro bias from boot (a
:class:`sitl_mock.plant.SensorNoise` given to the SimVehicle), and events scheduled in vehicle time --
:class:`WindChange` (the wind becomes a new mean + Gauss-Markov gusts at t), :class:`PayloadDrop` (the mass
steps to a new value), :class:`MotorLoss` (motor i's efficiency steps to e) and :class:`BatterySag` (an extra
voltage drop handed to the autopilot's battery model through ``set_battery_sag(volts)`` when the personality
has one; otherwise the server logs that it cannot apply it; a later sag replaces an earlier one, 0 clears).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

import numpy as np

from sitl_mock.plant import SensorNoise, Wind

UP = "up"  # client -> vehicle
DOWN = "down"  # vehicle -> client


# =================================================================================================
# link faults
# =================================================================================================
@dataclass(frozen=True)
class LinkFaultSpec:
    """The faults of one direction of a link (see the module docstring)."""

    loss: float = 0.0
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay_ms: float = 20.0
    corrupt: float = 0.0
    corrupt_bytes: int = 1
    outages: tuple = ()  # ((start_s, duration_s), ...) of vehicle time in which every datagram is dropped

    def __post_init__(self):
        for w in self.outages:
            if not (len(w) == 2 and all(isinstance(x, (int, float)) and math.isfinite(x) for x in w)
                    and w[0] >= 0.0 and w[1] > 0.0):
                raise ValueError(f"an outage is (start_s >= 0, duration_s > 0), got {w!r}")
        for name in ("loss", "duplicate", "reorder", "corrupt"):
            p = getattr(self, name)
            if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
                raise ValueError(f"{name} must be a probability in [0, 1], got {p!r}")
        for name in ("latency_ms", "jitter_ms", "reorder_delay_ms"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")
        if not (isinstance(self.corrupt_bytes, int) and self.corrupt_bytes >= 1):
            raise ValueError(f"corrupt_bytes must be an integer >= 1, got {self.corrupt_bytes!r}")

    @property
    def active(self) -> bool:
        return bool(self.loss or self.latency_ms or self.jitter_ms or self.duplicate or self.reorder
                    or self.corrupt or self.outages)


@dataclass
class ChannelCounts:
    offered: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    corrupted: int = 0
    delivered: int = 0
    outage: int = 0  # of the dropped, those dropped by an outage window


class FaultChannel:
    """One direction of one link: turns an offered datagram into its deliveries ``[(due_time_s, bytes)]``."""

    def __init__(self, spec: LinkFaultSpec, seed: int = 0, link: int = 0, direction: str = UP):
        self.spec = spec
        self._rng = random.Random(f"sitl_mock/link/{int(seed)}/{int(link)}/{direction}")
        self._rng_bytes = random.Random(f"sitl_mock/link/{int(seed)}/{int(link)}/{direction}/bytes")
        self._last_due = -math.inf
        self.counts = ChannelCounts()

    def process(self, data: bytes, now: float) -> list[tuple[float, bytes]]:
        s = self.spec
        r = self._rng.random
        u_loss, u_corrupt, u_dup, u_reorder, u_jit = r(), r(), r(), r(), r()
        c = self.counts
        c.offered += 1
        for t0, dur in s.outages:
            if t0 <= now < t0 + dur:
                c.dropped += 1
                c.outage += 1
                return []
        if u_loss < s.loss:
            c.dropped += 1
            return []
        if u_corrupt < s.corrupt and data:
            buf = bytearray(data)
            rb = self._rng_bytes
            for _ in range(s.corrupt_bytes):
                i = rb.randrange(len(buf))
                buf[i] ^= rb.randrange(1, 256)
            data = bytes(buf)
            c.corrupted += 1
        delay = (s.latency_ms + s.jitter_ms * (2.0 * u_jit - 1.0)) * 1e-3
        due = max(now + max(delay, 0.0), self._last_due)
        if u_reorder < s.reorder:
            c.reordered += 1
            due_here = due + s.reorder_delay_ms * 1e-3  # later datagrams keep `due` and overtake this one
        else:
            self._last_due = due
            due_here = due
        out = [(due_here, data)]
        if u_dup < s.duplicate:
            c.duplicated += 1
            out.append((due_here, data))
        c.delivered += len(out)
        return out


@dataclass(frozen=True)
class LinkFaults:
    """Faults of both directions, applied to every link (each link and direction has its own generator)."""

    up: LinkFaultSpec = field(default_factory=LinkFaultSpec)
    down: LinkFaultSpec = field(default_factory=LinkFaultSpec)

    @property
    def active(self) -> bool:
        return self.up.active or self.down.active

    def channels(self, seed: int, link: int) -> tuple[FaultChannel | None, FaultChannel | None]:
        """(uplink, downlink) channels for a link; None where that direction has no fault."""
        return (FaultChannel(self.up, seed, link, UP) if self.up.active else None,
                FaultChannel(self.down, seed, link, DOWN) if self.down.active else None)


# =================================================================================================
# vehicle faults
# =================================================================================================
@dataclass(frozen=True)
class WindChange:
    """At ``t_s`` the wind becomes ``mean_m_s`` (NED) plus gusts of ``gust_std_m_s`` and ``gust_tau_s``."""

    t_s: float
    mean_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_tau_s: float = 2.0

    def make_wind(self, seed: int, index: int) -> Wind:
        return Wind(self.mean_m_s, self.gust_std_m_s, self.gust_tau_s, seed=[int(seed), 7919, int(index)])


@dataclass(frozen=True)
class PayloadDrop:
    """At ``t_s`` the true mass steps to ``mass_kg`` (drop: lighter; pick-up: heavier)."""

    t_s: float
    mass_kg: float


@dataclass(frozen=True)
class MotorLoss:
    """At ``t_s`` motor ``motor`` (1..4, PX4 numbering, sitl_mock/mixer.py) delivers ``efficiency`` of its thrust."""

    t_s: float
    motor: int
    efficiency: float


@dataclass(frozen=True)
class BatterySag:
    """At ``t_s`` the battery voltage drops by ``volts`` (handed to the autopilot's battery model)."""

    t_s: float
    volts: float


FaultEvent = WindChange | PayloadDrop | MotorLoss | BatterySag


@dataclass(frozen=True)
class VehicleFaults:
    """Sensor noise from boot and vehicle-time events (applied by the server at the first physics step >= t)."""

    sensor_noise: SensorNoise | None = None
    events: tuple = ()

    def __post_init__(self):
        for e in self.events:
            if not isinstance(e, (WindChange, PayloadDrop, MotorLoss, BatterySag)):
                raise TypeError(f"not a vehicle fault event: {e!r}")
            if not (math.isfinite(e.t_s) and e.t_s >= 0):
                raise ValueError(f"fault time must be >= 0, got {e.t_s!r} in {e!r}")
            if isinstance(e, PayloadDrop) and not (math.isfinite(e.mass_kg) and e.mass_kg > 0):
                raise ValueError(f"payload drop: mass must be > 0 kg, got {e.mass_kg!r}")
            if isinstance(e, MotorLoss):
                if e.motor not in (1, 2, 3, 4):
                    raise ValueError(f"motor loss: motor must be 1..4, got {e.motor!r}")
                if not 0.0 <= e.efficiency <= 1.0:
                    raise ValueError(f"motor loss: efficiency must be in [0, 1], got {e.efficiency!r}")
            if isinstance(e, BatterySag) and not (math.isfinite(e.volts) and e.volts >= 0):
                raise ValueError(f"battery sag: volts must be >= 0, got {e.volts!r}")
            if isinstance(e, WindChange):
                if any(not math.isfinite(x) for x in (*e.mean_m_s, *e.gust_std_m_s)) or min(e.gust_std_m_s) < 0:
                    raise ValueError(f"wind: mean must be finite and gust std >= 0 in {e!r}")
                if not e.gust_tau_s > 0:
                    raise ValueError(f"wind: gust time constant must be > 0 in {e!r}")

    def initial_wind(self, seed: int) -> Wind | None:
        """The wind from boot: the WindChange at t = 0, if any (the last one given wins)."""
        w = None
        for i, e in enumerate(self.events):
            if isinstance(e, WindChange) and e.t_s == 0.0:
                w = e.make_wind(seed, i)
        return w

    def scheduled(self) -> list[tuple[float, int, object]]:
        """(t, index, event) for the events after boot, in time order (stable for equal times)."""
        return sorted(((e.t_s, i, e) for i, e in enumerate(self.events)
                       if not (isinstance(e, WindChange) and e.t_s == 0.0)), key=lambda x: (x[0], x[1]))


def apply_event(event, vehicle, autopilot, seed: int, index: int) -> str:
    """Apply one vehicle fault now; returns a log line (what was done, or why it could not be)."""
    if isinstance(event, PayloadDrop):
        old = vehicle.mass_kg
        vehicle.set_mass(event.mass_kg)
        return f"payload change: mass {old:.3f} kg -> {event.mass_kg:.3f} kg"
    if isinstance(event, MotorLoss):
        plant = vehicle.plant
        eff = np.array(plant.motor_efficiency, dtype=float)
        eff[event.motor - 1] = event.efficiency
        vehicle.set_motor_efficiency(eff)
        return f"motor {event.motor} efficiency -> {event.efficiency:.2f}"
    if isinstance(event, WindChange):
        vehicle.set_wind(event.make_wind(seed, index))
        return (f"wind -> mean {tuple(round(x, 2) for x in event.mean_m_s)} m/s, gust std "
                f"{tuple(round(x, 2) for x in event.gust_std_m_s)} m/s, tau {event.gust_tau_s:g} s")
    if isinstance(event, BatterySag):
        hook = getattr(autopilot, "set_battery_sag", None)
        if callable(hook):
            hook(event.volts)
            return f"battery sag: pack voltage -{event.volts:.2f} V"
        return (f"battery sag of {event.volts:.2f} V NOT applied: the {getattr(autopilot, 'name', '?')} "
                "personality has no battery model hook (set_battery_sag)")
    raise TypeError(f"not a vehicle fault event: {event!r}")


__all__ = [
    "UP", "DOWN", "LinkFaultSpec", "FaultChannel", "LinkFaults", "ChannelCounts",
    "WindChange", "PayloadDrop", "MotorLoss", "BatterySag", "VehicleFaults", "apply_event",
]
