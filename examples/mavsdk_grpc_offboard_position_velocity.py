#!/usr/bin/env python3
"""Stock MAVSDK-Python offboard example for the gRPC API (MAVSDK-Python 2.x, whose wheel bundles
``mavsdk_server``): position then velocity setpoints in NED.  It knows nothing about the bundled mock and runs
unchanged against real PX4 SITL and ``sitl-mock``.  It needs its own environment, because the 4.x binding the
project pins shares the import name ``mavsdk``:

    python -m venv /tmp/mavsdk2 && /tmp/mavsdk2/bin/pip install "mavsdk>=2,<3"
    /tmp/mavsdk2/bin/python examples/mavsdk_grpc_offboard_position_velocity.py [udp://127.0.0.1:14540]

(MAVSDK 2.x spells a listening UDP connection ``udp://HOST:PORT``; 3.x and later ``udpin://``.)
Flow: connect, wait until global/local position and home are ok, arm, set ONE setpoint, offboard.start(), fly,
offboard.stop(), land, wait for disarm.  Exit status 0 when it landed and disarmed.
"""

import asyncio
import sys

from mavsdk import System
from mavsdk.offboard import OffboardError, PositionNedYaw, VelocityNedYaw


async def run(url: str) -> int:
    drone = System()
    await drone.connect(system_address=url)

    print(f"-- waiting for an autopilot on {url}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break

    print("-- waiting for global position estimate and home")
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok and health.is_local_position_ok:
            break

    print("-- arming")
    await drone.action.arm()

    print("-- setting the initial setpoint")
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))

    print("-- starting offboard")
    try:
        await drone.offboard.start()
    except OffboardError as error:
        print(f"starting offboard mode failed: {error._result.result}")
        await drone.action.disarm()
        return 1

    print("-- go 0 m north, 0 m east, -5 m down")
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
    await asyncio.sleep(8)

    print("-- go 5 m north, 0 m east, -5 m down, yaw 90 deg")
    await drone.offboard.set_position_ned(PositionNedYaw(5.0, 0.0, -5.0, 90.0))
    await asyncio.sleep(6)

    print("-- velocity: 1 m/s east")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))
    await asyncio.sleep(3)

    print("-- velocity: 0.5 m/s up")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -0.5, 90.0))
    await asyncio.sleep(2)

    print("-- velocity: stop")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 90.0))
    await asyncio.sleep(2)

    print("-- stopping offboard")
    try:
        await drone.offboard.stop()
    except OffboardError as error:
        print(f"stopping offboard mode failed: {error._result.result}")

    print("-- landing")
    await drone.action.land()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    print("-- landed and disarmed")
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(run(sys.argv[1] if len(sys.argv) > 1 else "udp://127.0.0.1:14540")))
