"""Compile the mock's numeric kernels before its clock starts.

numba compiles a kernel on its first call (and caches it next to the sources, so this is slow only on a
fresh checkout). A compile in the middle of a run would freeze the simulated vehicle for seconds of wall
time -- a stale-telemetry failsafe in a real-time or lockstep flight -- so the server runs a throwaway copy
of its vehicle and personality for a few ticks first, through the same code paths (rates and torque
commands, the navigator, the telemetry builders).
"""

from __future__ import annotations

import numpy as np

from flightdata.state import VehicleState
from sitl_mock.params import VehicleParams
from sitl_mock.vehicle import SimVehicle


def warm_up(params: VehicleParams, personality: str = "px4") -> None:
    """Run a throwaway vehicle + autopilot for a few simulated milliseconds (no sockets, no effect)."""
    from sitl_mock.autopilot import make_autopilot

    z = params.ground_z_m if params.ground_z_m is not None else 0.0
    for initial in (VehicleState.make(p=(0.0, 0.0, z)), VehicleState.make(p=(0.0, 0.0, z - 3.0))):
        veh = SimVehicle(params, initial)
        ap = make_autopilot(personality, veh)
        dt = 1.0 / params.physics_hz
        for k in range(12):
            ap.step(k * dt)
            veh.advance(dt)
        ids = set(ap.default_streams())
        telem = getattr(ap, "telem", None)
        if telem is not None:  # what a client may ask for (ArduPilot streams nothing unasked)
            ids |= set(telem.ids())
        for msg_id in sorted(ids):
            ap.telemetry(msg_id, 12 * dt)
        if params.motors is not None:
            veh.command_rates(np.zeros(3), 0.3)
            veh.advance(5 * dt)
        veh.command_torque(params.mass_kg * params.gravity_m_s2, np.zeros(3))
        veh.advance(5 * dt)
