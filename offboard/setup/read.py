"""The I/O half of ``offboard setup``: find the autopilot on an open link and read its parameter set.

Uses the vehicle backend's own parameter machinery (:meth:`offboard.link.vehicle.MavlinkVehicle.get_param`,
PARAM_REQUEST_READ with resends; PX4's bytewise integers decoded at the link boundary).  The rules that turn
the values into a scenario are pure (:mod:`offboard.setup.rules`).
"""

from __future__ import annotations

import asyncio
import time

from offboard.link.vehicle import LinkTimeout
from offboard.setup.params import specs


class SetupError(RuntimeError):
    """The vehicle could not be set up from (no autopilot, or not PX4/ArduPilot)."""


async def wait_for_autopilot(vehicle, timeout_s: float = 30.0) -> str:
    """Wait for the autopilot's HEARTBEAT; returns its profile name ("px4" or "ardupilot")."""
    end = time.monotonic() + timeout_s
    while not vehicle.found:
        left = end - time.monotonic()
        if left <= 0:
            raise SetupError(f"no autopilot HEARTBEAT on {vehicle.url} within {timeout_s:g} s")
        await vehicle.changed(min(left, 0.5))
    prof = vehicle.profile
    if prof is None or prof.name not in ("px4", "ardupilot"):
        raise SetupError(f"autopilot type {vehicle.heartbeat.autopilot} is neither PX4 (12) nor ArduPilot (3): "
                         "cannot set up from its parameters")
    return prof.name


async def read_params(vehicle, autopilot: str, *, timeout_s: float = 0.7, resends: int = 2,
                      parallel: int = 6) -> dict:
    """Every parameter of :func:`offboard.setup.params.specs` (autopilot) that the autopilot answers:
    ``{name: value}``.  Missing ones are left out (the rules then use the stock value and say so)."""
    sem = asyncio.Semaphore(parallel)
    out: dict = {}

    async def one(name: str):
        async with sem:
            try:
                out[name] = await vehicle.get_param(name, timeout=timeout_s, resends=resends)
            except LinkTimeout:
                pass

    await asyncio.gather(*(one(s.name) for s in specs(autopilot)))
    return {s.name: out[s.name] for s in specs(autopilot) if s.name in out}


async def params_from_vehicle(vehicle, *, timeout_s: float = 30.0) -> tuple[str, dict]:
    """(autopilot name, parameters) from an open vehicle.  Our HEARTBEAT runs meanwhile (an autopilot behind a
    ``udpout://`` or serial link learns of us from it)."""
    stop = asyncio.Event()
    services = asyncio.ensure_future(vehicle.run_services(stop, timesync_hz=0))
    try:
        autopilot = await wait_for_autopilot(vehicle, timeout_s)
        params = await read_params(vehicle, autopilot)
    finally:
        stop.set()
        await services
    if not params:
        raise SetupError(f"the {autopilot} autopilot on {vehicle.url} answered none of its parameters "
                         f"({', '.join(s.name for s in specs(autopilot)[:3])}, ...)")
    return autopilot, params


__all__ = ["SetupError", "wait_for_autopilot", "read_params", "params_from_vehicle"]
