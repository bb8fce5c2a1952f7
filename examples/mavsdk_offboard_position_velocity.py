#!/usr/bin/env python3
"""Stock MAVSDK-Python offboard example (the 4.x native binding, ``pip install mavsdk==4.1.0``): position
then velocity setpoints in NED.  Nothing in it knows about the bundled mock: it runs unchanged against real
PX4 SITL and against ``sitl-mock``.

    python examples/mavsdk_offboard_position_velocity.py [udpin://0.0.0.0:14540]

The flow is MAVSDK's usual one: connect, wait until the vehicle is healthy enough to arm (global and local
position ok), arm, set ONE setpoint, ``offboard.start()``, fly, ``offboard.stop()``, land, wait for disarm.
Exit status 0 when it landed and disarmed.
"""

import asyncio
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, PositionNedYaw, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def run(url: str) -> int:
    config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        print(f"-- waiting for an autopilot on {url}")
        system = await mavsdk.first_autopilot(timeout_s=30.0)
        if system is None:
            print("no autopilot found")
            return 1
        telemetry, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)

        print("-- waiting for global position estimate and home")
        async for health in telemetry.subscribe_health():
            if health.is_global_position_ok and health.is_home_position_ok and health.is_local_position_ok:
                break

        print("-- arming")
        await action.arm()

        print("-- setting the initial setpoint")
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))

        print("-- starting offboard")
        try:
            await offboard.start()
        except OffboardError as error:
            print(f"starting offboard mode failed: {error}")
            await action.disarm()
            return 1

        print("-- go 0 m north, 0 m east, -5 m down")
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
        await asyncio.sleep(8)

        print("-- go 5 m north, 0 m east, -5 m down, yaw 90 deg")
        await offboard.set_position_ned(PositionNedYaw(5.0, 0.0, -5.0, 90.0))
        await asyncio.sleep(6)

        print("-- velocity: 1 m/s east")
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))
        await asyncio.sleep(3)

        print("-- velocity: 0.5 m/s up")
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -0.5, 90.0))
        await asyncio.sleep(2)

        print("-- velocity: stop")
        await offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 90.0))
        await asyncio.sleep(2)

        print("-- stopping offboard")
        try:
            await offboard.stop()
        except OffboardError as error:
            print(f"stopping offboard mode failed: {error}")

        print("-- landing")
        await action.land()
        async for armed in telemetry.subscribe_armed():
            if not armed:
                break
        print("-- landed and disarmed")
        return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(run(sys.argv[1] if len(sys.argv) > 1 else "udpin://0.0.0.0:14540")))
